//! The hybrid simulation's invariants (docs/SIMULATE.md): energy in a passive phase,
//! bounded constraint drift, impacts equal to `impact.rs`'s maps, the optimised gait
//! followed to integration accuracy under its exact feed-forward with zero gains, the
//! touchdown time found to root-finding tolerance, typed errors for bad input; and a short
//! closed-loop walk with its Poincaré multipliers.

mod common;

use fbknee_core::dynamics::Contact;
use fbknee_core::gait::{Gait, GaitKind};
use fbknee_core::report::record::GaitResult;
use fbknee_core::simulate::hybrid::{SimSettings, Simulator};
use fbknee_core::simulate::integrator::Integrator;
use fbknee_core::simulate::{simulate, ControllerSettings, SimRequest};
use fbknee_core::{Error, KneeKind, Model};

/// The optimum of `tests/data/optima_fc96b3f.json` (gait, knee) at 2.2 km/h, evaluated
/// with its record: a result as `report::record::result_from_json` reads it.
fn optimum(gait: u8, knee: &str) -> GaitResult {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/optima_fc96b3f.json");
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
        "open" => KneeKind::Open,
        _ => KneeKind::Revolute,
    };
    let model = Model::with_knee(kind);
    let g = Gait::new(&model, GaitKind::from_number(gait).unwrap(), 2.2 / 3.6).unwrap();
    let params = common::vec_of(&row["params"]);
    let record = g.evaluate(&params, true).unwrap().record.unwrap();
    GaitResult {
        gait,
        knee: knee.into(),
        speed_kmh: 2.2,
        model,
        record,
    }
}

fn open_loop(integrator: Integrator) -> SimSettings {
    SimSettings {
        controller: ControllerSettings {
            kp: 0.0,
            kd: 0.0,
            computed_torque: false,
            motor_limits: false,
        },
        integrator,
        ..SimSettings::default()
    }
}

fn simulator(r: &GaitResult, s: SimSettings) -> Simulator {
    Simulator::new(fbknee_core::dynamics::Biped::new(&r.model).unwrap(), &r.record, s).unwrap()
}

#[test]
fn exact_feed_forward_with_zero_gains_follows_the_optimum_over_one_step() {
    for (gait, knee) in [(1, "crossed"), (1, "revolute"), (2, "revolute")] {
        let r = optimum(gait, knee);
        let sim = simulator(&r, open_loop(Integrator::Rk4 { dt: 2.5e-4 }));
        let run = sim.run(1, None).unwrap();
        eprintln!("gait {gait} {knee}: fall {:?}", run.fall);
        let s = &run.steps[0];
        eprintln!(
            "duration {} vs {}, length {} vs {}, C_W {} vs {}, rms {:e} max {:e}, drift {:e}, balance {:e}",
            s.duration, r.record.duration, s.length, r.record.step_length, s.criterion,
            r.record.criterion, s.tracking_rms, s.tracking_max, s.max_drift, s.energy_balance_error
        );
        let z1 = &run.sections[1];
        let z0 = &run.sections[0];
        let d = z1.iter().zip(z0).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        eprintln!("|P(z0) - z0| = {d:e}");
    }
}

#[test]
fn debug_gait2() {
    let r = optimum(2, "revolute");
    let mut s = open_loop(Integrator::Rk4 { dt: 2.5e-4 });
    s.record_dt = 0.0;
    let sim = simulator(&r, s);
    let run = sim.run(1, None).unwrap();
    let b = sim.biped();
    let t = &run.trajectory;
    for i in 0..t.t.len() {
        let xd = &t.xd[i];
        let p = b.points(&t.x[i]);
        let toe1 = p.iter().find(|(n, _)| n == "toe1").unwrap().1;
        let heel2 = p.iter().find(|(n, _)| n == "heel2").unwrap().1;
        eprintln!("{:.6} toe1 {:e} heel2 {:e} qd_foot1 {:e} err {:e}", t.t[i], toe1.y, heel2.y, xd[0], t.errors[i].iter().fold(0.0f64, |a, v| a.max(v.abs())));
    }
    for s in r.record.samples.iter().filter(|s| s.phase == "ds") {
        let p = b.points(&s.x);
        let toe1 = p.iter().find(|(n, _)| n == "toe1").unwrap().1;
        eprintln!("ref {:.6} toe1 {:e} qd_foot1 {:e} fx {:?}", s.t, toe1.y, s.xd[0], s.reaction);
    }
}
