//! The hybrid simulation's invariants (docs/SIMULATE.md): energy in a passive phase,
//! bounded constraint drift, the simulated impact equal to `impact.rs`'s map, the optimised
//! gait followed to integration accuracy under its exact feed-forward with zero gains, the
//! touchdown time found to root-finding tolerance, typed errors for bad input; and the
//! closed loop (computed torque): steps walked, a stable fixed point at the optimum, pushes.

mod common;

use fbknee_core::dynamics::{Biped, Contact};
use fbknee_core::gait::{relabel, Gait, GaitKind};
use fbknee_core::report::record::GaitResult;
use fbknee_core::simulate::integrator::Integrator;
use fbknee_core::simulate::{simulate, ControllerSettings, SimRequest, SimSettings, Simulator};
use fbknee_core::{Error, KneeKind, Model};

/// The optimum of `tests/data/optima_fc96b3f.json` (gait, knee) at 2.2 km/h, evaluated
/// with its record: a result as `report::record::result_from_json` reads it.
fn optimum(gait: u8, knee: &str) -> GaitResult {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/optima_fc96b3f.json"
    );
    let all: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let row = all
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["gait"] == gait && r["knee"] == knee)
        .expect("optimum in the fixture");
    let kind = match knee {
        "crossed" => KneeKind::Crossed,
        _ => KneeKind::Revolute,
    };
    let model = Model::with_knee(kind);
    let g = Gait::new(&model, GaitKind::from_number(gait).unwrap(), 2.2 / 3.6).unwrap();
    let record = g
        .evaluate(&common::vec_of(&row["params"]), true)
        .unwrap()
        .record
        .unwrap();
    GaitResult {
        gait,
        knee: knee.into(),
        speed_kmh: 2.2,
        model,
        record,
    }
}

/// Exact feed-forward, zero gains, no saturation; only phase starts and events recorded.
fn open_loop() -> SimSettings {
    SimSettings {
        controller: ControllerSettings {
            kp: 0.0,
            kd: 0.0,
            motor_limits: false,
            ..ControllerSettings::default()
        },
        record_dt: 1.0,
        ..SimSettings::default()
    }
}

fn computed_torque() -> SimSettings {
    SimSettings {
        controller: ControllerSettings {
            computed_torque: true,
            ..ControllerSettings::default()
        },
        ..SimSettings::default()
    }
}

fn simulator(r: &GaitResult, s: SimSettings) -> Simulator {
    Simulator::new(Biped::new(&r.model).unwrap(), &r.record, s).unwrap()
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// The key invariant: the optimum's inverse-dynamics torques fed forward through our
/// forward dynamics reproduce the optimum (joint angles against the splines at every
/// integrator step, the impacts' pre-impact states, the duration), to integration accuracy.
#[test]
fn exact_feed_forward_with_zero_gains_follows_the_optimum_over_one_step() {
    for (gait, knee) in [(1, "crossed"), (1, "revolute"), (2, "revolute")] {
        let r = optimum(gait, knee);
        let sim = simulator(&r, open_loop());
        let run = sim.run(1, None).unwrap();
        assert!(run.fall.is_none(), "{gait} {knee}: {:?}", run.fall);
        let s = &run.steps[0];
        // RK4 at 2.5e-4 s: joint angles within 3e-6 rad of the optimum's splines.
        assert!(s.tracking_max < 3e-6, "{gait} {knee}: {}", s.tracking_max);
        // The pre-impact states: the trajectory's event points (phase starts and events
        // only are recorded): gait 1 [start, landing], gait 2 [start, toe, start, heel].
        let tr = &run.trajectory;
        let events: Vec<usize> = match gait {
            1 => vec![1],
            _ => vec![1, 3],
        };
        for (k, &i) in events.iter().enumerate() {
            let want = &r.record.impacts[k];
            let dx = max_abs_diff(&tr.x[i], &want.x);
            let dxd = max_abs_diff(&tr.xd[i], &want.xd_minus);
            let dt = (tr.t[i] - want.t).abs();
            eprintln!(
                "gait {gait} {knee} {}: dt {dt:e} dx {dx:e} dxd {dxd:e}",
                want.name
            );
            if want.name == "heel" {
                // Gait 2's heel lands at rest, tangentially to the ground (SPEC §9's
                // at-rest basin): its touchdown time is the square root of the tracking
                // error's effect on the heel's height, so it is looser; the state there is
                // the optimum's at the simulated time (the tracking bound above), shifted
                // in time by dt.
                assert!(dt < 2e-4 && dx < 1e-3 && dxd < 1e-2, "{gait} {knee} heel");
            } else {
                assert!(
                    dt < 1e-6 && dx < 1e-5 && dxd < 1e-4,
                    "{gait} {knee} {}",
                    want.name
                );
            }
        }
        // C_W integrated along the simulation agrees with the optimum's Simpson sum.
        let rel = (s.criterion - r.record.criterion).abs() / r.record.criterion;
        assert!(
            rel < 1e-3,
            "{gait} {knee}: C_W {} vs {}",
            s.criterion,
            r.record.criterion
        );
        // Energy balance of the step: E_end - E_start = work - impact losses.
        assert!(
            s.energy_balance_error.abs() < 1e-8 * s.energy_start,
            "{}",
            s.energy_balance_error
        );
    }
}

/// A passive robot (zero torque) in single support conserves its mechanical energy to 1e-8
/// relative over one step's duration, with its constraints held by the projection.
#[test]
fn passive_single_support_conserves_energy_over_one_step() {
    let r = optimum(1, "crossed");
    let mut s = open_loop();
    s.controller.feed_forward = false;
    for integrator in [Integrator::rk4(), Integrator::adaptive()] {
        s.integrator = match integrator {
            Integrator::Adaptive { dt_max, dt_min, .. } => Integrator::Adaptive {
                tol: 1e-10,
                dt_max,
                dt_min,
            },
            i => i,
        };
        let sim = simulator(&r, s);
        let x0 = &r.record.samples[0];
        let f = sim.flow(&x0.x, &x0.xd, r.record.duration).unwrap();
        eprintln!(
            "{}: energy {:e}, drift {:e}",
            integrator.name(),
            f.max_energy_change,
            f.max_drift
        );
        assert!(
            f.max_energy_change < 1e-8,
            "{}: {:e}",
            integrator.name(),
            f.max_energy_change
        );
        assert!(f.constraint_residual < 1e-12);
    }
}

/// Constraint drift: with the projection the residual found after any step is at rounding
/// level; without it the loops and the stance foot drift, but boundedly over one step.
#[test]
fn loop_closure_drift_is_bounded() {
    let r = optimum(1, "crossed");
    let sim = simulator(&r, open_loop());
    let run = sim.run(1, None).unwrap();
    assert!(run.steps[0].max_drift < 1e-10, "{}", run.steps[0].max_drift);
    let b = sim.biped();
    for x in &run.trajectory.x {
        assert!(b.loop_residual(x).iter().all(|v| v.abs() < 1e-12));
    }
    let mut s = open_loop();
    s.projection = false;
    let sim = simulator(&r, s);
    let x0 = &r.record.samples[0];
    let f = sim.flow(&x0.x, &x0.xd, r.record.duration).unwrap();
    eprintln!("without projection: drift {:e}", f.max_drift);
    assert!(f.max_drift < 1e-6, "{:e}", f.max_drift);
}

/// The simulation's impact is the impact module's map: its post-impact state, relabelled
/// and charted at the next step's section, equals `Biped::impact` of the pre-impact state;
/// and the touchdown lies on the ground to root-finding tolerance.
#[test]
fn simulated_impact_is_the_impact_map_and_touchdown_is_located() {
    let r = optimum(1, "crossed");
    let sim = simulator(&r, open_loop());
    let run = sim.run(1, None).unwrap();
    let b = sim.biped();
    let (x, xd) = (&run.trajectory.x[1], &run.trajectory.xd[1]);
    let imp = b
        .impact(
            x,
            xd,
            &[Contact::Flat(1)],
            &[Contact::Flat(0)],
            &mut b.data(),
        )
        .unwrap();
    let z = sim.section(&relabel(b, x, 0.0), &relabel(b, &imp.xd_plus, 0.0));
    assert!(max_abs_diff(&z, &run.sections[1]) < 1e-12);
    // ... and close to the optimum's own impact (its pre-impact state differs by the
    // integration error).
    let want = &r.record.impacts[0].impact.xd_plus;
    assert!(max_abs_diff(&imp.xd_plus, want) < 1e-4);
    // The touchdown: the swing sole point on the ground (the event located to 1e-12 s, so
    // the height is the sole's speed times that), between two integrator steps.
    let sole = b.leg_points(1).sole.position(x).y;
    assert!(sole.abs() < 1e-10, "sole height {sole:e}");
    let t = run.trajectory.t[1];
    let steps = t / 2.5e-4;
    assert!(
        (steps - steps.round()).abs() > 1e-6,
        "an event off the grid"
    );
}

#[test]
fn bad_input_is_a_typed_error() {
    let r = optimum(1, "crossed");
    let mut q = SimRequest::default();
    q.settings.controller.kp = f64::NAN;
    match simulate(&r, &q) {
        Err(Error::InvalidParameter { field, .. }) => assert_eq!(field, "kp"),
        e => panic!("{e:?}"),
    }
    let mut q = SimRequest {
        steps: 0,
        ..SimRequest::default()
    };
    assert!(matches!(
        simulate(&r, &q),
        Err(Error::InvalidParameter { .. })
    ));
    q.steps = 1;
    q.settings.integrator = Integrator::Rk4 { dt: -1.0 };
    assert!(matches!(
        simulate(&r, &q),
        Err(Error::InvalidParameter { .. })
    ));
    // A result of another model: the crossed knee's record on the revolute biped.
    let other = Biped::new(&Model::with_knee(KneeKind::Revolute)).unwrap();
    let e = Simulator::new(other, &r.record, SimSettings::default()).unwrap_err();
    assert!(matches!(e, Error::InvalidParameter { .. }), "{e:?}");
    // An edited record (a sample moved): refused, not simulated.
    let mut edited = r.clone();
    edited.record.samples[5].x[2] += 1e-3;
    assert!(simulate(&edited, &SimRequest::default()).is_err());
}

/// Computed torque walks gait 1 without falling, its fixed point is the optimum's
/// post-impact state and it is stable; a small push is survived, a large one is not.
#[test]
fn computed_torque_walks_gait_one_stably_and_survives_a_small_push() {
    let r = optimum(1, "crossed");
    let sim = simulator(&r, computed_torque());
    let run = sim.run(2, None).unwrap();
    assert!(run.fall.is_none(), "{:?}", run.fall);
    assert_eq!(run.steps_walked(), 2);
    let st = sim.stability().unwrap();
    eprintln!("multipliers {:?}", st.moduli);
    assert!(st.converged && st.distance_from_optimum < 1e-5);
    assert!(st.stable, "{:?}", st.moduli);
    assert!(sim.survives_push(1.0, 2).unwrap());
    assert!(!sim.survives_push(100.0, 2).unwrap());
}
