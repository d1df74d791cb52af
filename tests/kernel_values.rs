//! The generic kernel at `T = f64` gives the values of the `f64`-only kernel it replaced.
//!
//! `tests/data/optima_fc96b3f.json` holds the optima (one start, defaults, 2.2 km/h: gait 1
//! crossed, open and revolute; gait 2 crossed and revolute) found by commit fc96b3f's kernel
//! with one change applied to it: `theta*`, the flexion of maximum reach, polished by Newton
//! after the golden section as the kernel now does (docs/MODEL.md; golden section alone
//! placed it up to 1.8e-8 rad off, which moved gait 1 revolute's `C_W` by 1.5e-8 relative
//! and gait 2's rear-knee fold rows by the same angle). Each optimum evaluates here to that
//! kernel's `C_W` and constraints to 1e-12 relative (in fact bit for bit).

use fbknee_core::gait::{kmh_to_mps, Gait, GaitKind};
use fbknee_core::kinematics::leg::LegGeometry;
use fbknee_core::{KneeKind, Model};

#[test]
fn todays_optima_evaluate_to_the_f64_kernels_values() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/optima_fc96b3f.json"
    ))
    .unwrap();
    let cases: serde_json::Value = serde_json::from_str(&text).unwrap();
    let cases = cases.as_array().unwrap();
    assert_eq!(cases.len(), 5);
    for c in cases {
        let knee: KneeKind = c["knee"].as_str().unwrap().parse().unwrap();
        let kind = GaitKind::from_number(c["gait"].as_u64().unwrap() as u8).unwrap();
        let model = Model::with_knee(knee);
        let speed = kmh_to_mps(c["speed_kmh"].as_f64().unwrap());
        let gait = Gait::new(&model, kind, speed).unwrap();
        let nums = |k: &str| -> Vec<f64> {
            c[k].as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect()
        };
        let (params, want_g) = (nums("params"), nums("constraints"));
        let want_c = c["criterion"].as_f64().unwrap();
        let ts = LegGeometry::new(&model).unwrap().max_reach().0;
        assert_eq!(
            ts,
            c["theta_star"].as_f64().unwrap(),
            "{kind:?} {knee}: theta*"
        );
        let e = gait.evaluate(&params, false).unwrap();
        assert!(
            (e.criterion - want_c).abs() <= 1e-12 * want_c.abs(),
            "{kind:?} {knee}: C_W {} vs {want_c}",
            e.criterion
        );
        // Rows added since fc96b3f (gait 2's `ds.rear_knee_end_side`, the double support's
        // end flexion on the heel strike's side of theta*) are not in the fixture.
        let added = ["ds.rear_knee_end_side"];
        let all_names = gait.constraint_names(&params).unwrap();
        let (names, got): (Vec<_>, Vec<f64>) = all_names
            .into_iter()
            .zip(e.constraints.iter().copied())
            .filter(|(n, _)| !added.contains(&n.name.as_str()))
            .unzip();
        assert_eq!(got.len(), want_g.len(), "{kind:?} {knee}");
        let mut worst = 0.0_f64;
        for (i, (a, b)) in got.iter().zip(&want_g).enumerate() {
            let err = (a - b).abs() / b.abs().max(1.0);
            worst = worst.max(err);
            assert!(
                err <= 1e-12,
                "{kind:?} {knee}: {} = {a} vs {b}",
                names[i].name
            );
        }
        eprintln!("{kind:?} {knee}: C_W {want_c}, worst constraint change {worst:e}");
    }
}
