//! Every record proves its physics (gait/physics.rs): the state is continuous across every
//! phase boundary and the step's energy balances, on random charts of both gaits and every
//! knee, and on the optima the search returns. The regression: gait 2's double support
//! assembled on the branch of its *end* flexion mirrors the heel strike's rear knee, a jump
//! the invariants catch.

mod common;

use common::Rng;
use fbknee_core::gait::gait2::{ds_end_from_chart, evaluate_config, heel_from_chart, Gait2Config};
use fbknee_core::gait::physics::{ENERGY_TOLERANCE, JUMP_TOLERANCE};
use fbknee_core::gait::problem::GaitProblem;
use fbknee_core::gait::{initial::initial_guess, kmh_to_mps, Gait, GaitKind, GaitRecord};
use fbknee_core::kinematics::leg::FlexionBranch;
use fbknee_core::{KneeKind, Model};

fn problem(kind: GaitKind, knee: KneeKind, samples: usize) -> GaitProblem {
    let g = Gait::new(&Model::with_knee(knee), kind, kmh_to_mps(2.2))
        .unwrap()
        .with_samples(samples, (samples / 4).max(2).next_multiple_of(2))
        .unwrap();
    GaitProblem::new(g).unwrap()
}

fn assert_physical(r: &GaitRecord, what: &str) {
    let p = r
        .physics
        .as_ref()
        .expect("every record carries its physics");
    assert!(
        p.max_position_jump <= JUMP_TOLERANCE && p.max_velocity_jump <= JUMP_TOLERANCE,
        "{what}: jumps {:e} {:e} ({:?})",
        p.max_position_jump,
        p.max_velocity_jump,
        p.failures
    );
    assert!(
        p.energy_residual_relative <= ENERGY_TOLERANCE,
        "{what}: energy residual {:e} J ({:e} relative)",
        p.energy_residual,
        p.energy_residual_relative
    );
    assert!(
        p.physical && p.failures.is_empty(),
        "{what}: {:?}",
        p.failures
    );
    // every boundary of the gait is checked
    let n = if r.gait == 2 { 4 } else { 2 };
    assert_eq!(p.boundaries.len(), n, "{what}: {:?}", p.boundaries);
    // the parts add up
    let sum: f64 = p.phases.iter().map(|ph| ph.work).sum();
    assert!((sum - p.work).abs() <= 1e-12 * p.positive_work.max(1.0));
    assert!(p.impact_losses >= -1e-12, "{what}: impacts gain energy");
}

/// 200 random charts of each gait and knee around the built-in start, a quarter of them
/// with a step-end knee moved across `theta*` (gait 2: the heel strike's stance knee, which
/// starts the double support as its rear knee): every chart that assembles is continuous
/// at every boundary and balances its energy.
#[test]
fn random_charts_prove_their_physics() {
    let mut rng = Rng(0x5eed_2026);
    for kind in [GaitKind::One, GaitKind::Two] {
        for knee in KneeKind::ALL {
            let prob = problem(kind, knee, 16);
            let g = prob.gait();
            let ts = g.leg().max_reach().0;
            let z0 = prob.chart_from_params(&initial_guess(g).unwrap()).unwrap();
            let y0 = prob.to_scaled(&z0);
            let names = prob.chart_names();
            let ends: Vec<usize> = (0..names.len())
                .filter(|&j| names[j].starts_with("theta") && names[j].ends_with("(T)"))
                .collect();
            let (mut ok, mut tried) = (0, 0);
            while ok < 200 && tried < 4000 {
                tried += 1;
                let y: Vec<f64> = y0.iter().map(|v| v + rng.uniform(-0.05, 0.05)).collect();
                let mut z = prob.from_scaled(&y);
                if ts > 0.0 && rng.next_f64() < 0.25 {
                    let j = ends[(rng.next_f64() * ends.len() as f64) as usize];
                    z[j] = 2.0 * ts - z[j];
                }
                let Ok(e) = prob.evaluate_chart(&z, true) else {
                    continue;
                };
                ok += 1;
                assert_physical(&e.record.unwrap(), &format!("{kind:?} {knee} chart {ok}"));
            }
            assert_eq!(
                ok, 200,
                "{kind:?} {knee}: only {ok} of {tried} charts assemble"
            );
        }
    }
}

/// The chart of a gait-2 step whose stance knee ends single support just on the extended
/// side of `theta*` while the double support's end flexion is on the flexed side (the
/// 224.80 basin of `fbknee optimize --gait 2` before the fix): assembled on the end's
/// branch, the first double-support sample is the mirror pose and the invariants fail;
/// assembled as the chart now does, on the heel strike's branch, it is continuous and the
/// row `ds.rear_knee_end_side` says the end flexion is on the wrong side.
#[test]
fn gait2_double_support_takes_the_heel_strikes_branch() {
    let prob = problem(GaitKind::Two, KneeKind::Crossed, 16);
    let g = prob.gait();
    let b = g.biped();
    let ts = g.leg().max_reach().0;
    assert!(ts > 0.0);
    let mut z = prob.chart_from_params(&initial_guess(g).unwrap()).unwrap();
    z[20] = ts - 0.03; // theta1(T): on the extended side of theta* = 0.0055
    z[0] = ts + 0.03; // theta_rear(T_DS): flexed
                      // the old reading: the branch of the end flexion
    let (ss_end, d) = heel_from_chart(b, z[19], z[20], z[21], z[22], z[23]).unwrap();
    let arr = |s: &[f64]| -> Vec<f64> { s.to_vec() };
    let old = Gait2Config {
        ss_end,
        d,
        ds_end: ds_end_from_chart(b, z[1], z[2], z[3], z[0], d).unwrap(),
        ds_vn: arr(&z[4..9]).try_into().unwrap(),
        t_ds: z[9],
        rx: arr(&z[10..13]).try_into().unwrap(),
        mid: arr(&z[13..19]).try_into().unwrap(),
        ss_vn: arr(&z[24..30]).try_into().unwrap(),
        branch: Some(FlexionBranch::Flexed),
        theta_rear: Some(z[0]),
    };
    let r = evaluate_config(g, &old, Vec::new(), true)
        .unwrap()
        .record
        .unwrap();
    let p = r.physics.unwrap();
    assert!(!p.physical, "the mirrored start went unnoticed");
    let jump = p
        .boundaries
        .iter()
        .find(|j| j.name == "heel_impact -> next_step")
        .unwrap();
    assert!(jump.position > 1e-3, "{jump:?}");
    assert!(p
        .failures
        .iter()
        .any(|f| f.contains("heel_impact -> next_step")));
    // the chart as read now
    let e = prob.evaluate_chart(&z, true).unwrap();
    let r = e.record.unwrap();
    assert_physical(&r, "heel strike's branch");
    let side = r
        .constraint_info
        .iter()
        .position(|c| c.name == "ds.rear_knee_end_side")
        .unwrap();
    assert!(
        r.constraints[side] > 0.0,
        "the end flexion's side is not refused"
    );
    // and on its own side the row holds
    z[0] = ts - 0.04;
    let r = prob.evaluate_chart(&z, true).unwrap().record.unwrap();
    assert_physical(&r, "both on the extended side");
    assert!(r.constraints[side] <= 0.0);
}

/// The result `fbknee optimize --gait 2` returned before the fix (commit b9cbc6d, crossed,
/// 2.2 km/h, C_W 224.80; its record without the constraint rows): read back, its own
/// samples and impacts fail the invariants (the heel strike's state is not the next
/// double support's first sample: the rear knee mirrored, kinetic energy +2.1 J), and its
/// chart read as the chart now is gives a continuous step that the row
/// `ds.rear_knee_end_side` refuses.
#[test]
fn the_old_main_jobs_optimum_fails_its_physics() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/unphysical_g2_crossed_224_80.json"
    );
    let text = std::fs::read_to_string(path).unwrap();
    let res = fbknee_core::report::record::result_from_json(path, &text).unwrap();
    let b = fbknee_core::dynamics::Biped::new(&res.model).unwrap();
    assert!(
        res.record.physics.is_none(),
        "written before the proof existed"
    );
    assert!(!res.record.is_physical());
    let p = fbknee_core::gait::physics::StepPhysics::of(&b, &res.record, None);
    println!("{p:#?}");
    assert!(!p.physical);
    let jump = p
        .boundaries
        .iter()
        .find(|j| j.name == "heel_impact -> next_step")
        .unwrap();
    // the rear knee's shin and thigh angles jump by theta* (0.0055 rad), its rate flips
    assert!(jump.position > 5e-3 && jump.velocity > 1.0, "{jump:?}");
    // every other boundary holds
    for j in p.boundaries.iter().filter(|j| j.name != jump.name) {
        assert!(j.position <= JUMP_TOLERANCE && j.velocity <= 1e-8, "{j:?}");
    }
    // a third of the step's energy from nowhere (kinetic 17.186 J after the heel strike,
    // 19.302 J at the next step's start, the mirrored pose 0.02 J lower; the quadrature on
    // the samples alone errs by 1e-3 J)
    assert!((p.closure_gap - 2.096).abs() < 0.01, "{}", p.closure_gap);
    assert!(
        (p.energy_residual - p.closure_gap).abs() < 0.01,
        "{} vs {}",
        p.energy_residual,
        p.closure_gap
    );
    assert!(p.energy_residual_relative > 0.1);
    // the same chart, read with the heel strike's branch: continuous, and refused
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let chart: Vec<f64> = v["result"]["chart"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let g = Gait::new(&res.model, GaitKind::Two, res.record.speed).unwrap();
    let prob = GaitProblem::new(g).unwrap();
    let r = prob.evaluate_chart(&chart, true).unwrap().record.unwrap();
    assert_physical(&r, "the old optimum's chart, read now");
    let side = r
        .constraint_info
        .iter()
        .position(|c| c.name == "ds.rear_knee_end_side")
        .unwrap();
    assert!(r.constraints[side] > 1e-3, "{}", r.constraints[side]);
    assert!(r.max_violation > 1e-3);
}
