//! Impacts: the reference impact states, angular momentum about the landing pivot or the
//! impulse's centre of pressure, kinetic energy never increasing, zero contact velocities
//! after the impact.

mod common;

use common::{assert_close_rel, reference, vec_of, Rng};
use fbknee_core::dynamics::{Biped, Contact};
use fbknee_core::math::Vec2;
use fbknee_core::KneeKind;
use nalgebra::DVector;

#[test]
fn reference_impacts_reproduced() {
    let r = reference();
    for case in r["impact_cases"].as_array().unwrap() {
        let knee: KneeKind = case["knee"].as_str().unwrap().parse().unwrap();
        let b = Biped::default_with(knee);
        let x = vec_of(&case["x"]);
        let xdm = vec_of(&case["xd_minus"]);
        let mut d = b.data();
        let imp = b
            .impact(&x, &xdm, &[Contact::Flat(1)], &[Contact::Flat(0)], &mut d)
            .unwrap();
        let tag = format!("{knee}");
        assert_close_rel(
            &format!("{tag} xd+"),
            &imp.xd_plus,
            &vec_of(&case["xd_plus"]),
            1e-9,
        );
        assert_close_rel(
            &format!("{tag} loop"),
            &imp.loop_impulses,
            &vec_of(&case["impulse_loop"]),
            1e-9,
        );
        assert_close_rel(
            &format!("{tag} foot2"),
            &imp.contacts[0].impulse,
            &vec_of(&case["impulse_foot2_flat"]),
            1e-9,
        );
        let cop = imp.contacts[0].cop_x.unwrap();
        assert!((cop - case["impulse_cop_x_rel_ankle2"].as_f64().unwrap()).abs() < 1e-9);
        assert!((imp.kinetic[0] - case["kinetic_minus"].as_f64().unwrap()).abs() < 1e-9);
        assert!((imp.kinetic[1] - case["kinetic_plus"].as_f64().unwrap()).abs() < 1e-9);
        assert!(
            (imp.foot_vy_plus[0][0] - case["foot1_heel_vy_plus"].as_f64().unwrap()).abs() < 1e-9
        );
        assert!(
            (imp.foot_vy_plus[0][1] - case["foot1_toe_vy_plus"].as_f64().unwrap()).abs() < 1e-9
        );
        let sole2 = b.leg_points(1).sole.position(&x);
        let lm = b.angular_momentum(&x, &xdm, sole2);
        let lp = b.angular_momentum(&x, &imp.xd_plus, sole2);
        assert!((lm - case["ang_mom_about_sole2_minus"].as_f64().unwrap()).abs() < 1e-9);
        assert!((lp - case["ang_mom_about_sole2_plus"].as_f64().unwrap()).abs() < 1e-9);
        let v = &case["validity"];
        assert_eq!(
            imp.validity.normal_impulse_positive,
            v["normal_impulse_positive"].as_bool().unwrap()
        );
        assert_eq!(
            imp.validity.friction_cone,
            v["friction_cone_f0p7"].as_bool().unwrap()
        );
        assert_eq!(
            imp.validity.cop_inside_foot,
            v["cop_inside_foot2"].as_bool().unwrap()
        );
        assert_eq!(
            imp.validity.leaving_upwards,
            v["foot1_leaves_upwards"].as_bool().unwrap()
        );
        // Step length of the case (ankle to ankle).
        let a1 = b.leg_points(0).ankle.position(&x);
        let a2 = b.leg_points(1).ankle.position(&x);
        assert!(((a2 - a1).x - case["step_length_ankle_to_ankle"].as_f64().unwrap()).abs() < 1e-9);
    }
}

#[test]
fn contradictory_contact_lists_are_refused() {
    let b = Biped::default_with(KneeKind::Crossed);
    let mut d = b.data();
    let s = b
        .complete_single_support(&[0.0; 6], &[0.0; 6], &[0.0; 6])
        .unwrap();
    let xd = vec![0.0; s.x.len()];
    for (after, leaving) in [
        (vec![Contact::Flat(0)], vec![Contact::Flat(0)]),
        (
            vec![Contact::Flat(1)],
            vec![Contact::Toe(0), Contact::Toe(0)],
        ),
    ] {
        match b.impact(&s.x, &xd, &after, &leaving, &mut d) {
            Err(fbknee_core::Error::InvalidParameter { field, .. }) => assert_eq!(field, "leaving"),
            other => panic!("{other:?}"),
        }
    }
    // The paper's impacts stay allowed: a toe leaving while the other foot lands flat.
    assert!(b
        .impact(&s.x, &xd, &[Contact::Flat(1)], &[Contact::Toe(0)], &mut d)
        .is_ok());
}

#[test]
fn impact_invariants_random_states() {
    let mut rng = Rng(99);
    for knee in KneeKind::ALL {
        let b = Biped::default_with(knee);
        let mut d = b.data();
        for trial in 0..30 {
            // Any configuration and any loop-consistent velocity: project a random velocity.
            let q = [
                rng.uniform(-0.3, 0.3),
                rng.uniform(-0.3, 0.3),
                rng.uniform(0.0, 0.5),
                rng.uniform(-0.4, 0.4),
                rng.uniform(-0.6, 0.0),
                rng.uniform(-0.2, 0.2),
            ];
            let qd: Vec<f64> = (0..6).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let s = b.complete_single_support(&q, &qd, &[0.0; 6]).unwrap();
            let (x, xdm) = (s.x, s.xd);
            let lp2 = b.leg_points(1);
            let cases: [(Contact, Vec2, bool); 3] = [
                (Contact::Heel(1), lp2.heel.position(&x), false),
                (Contact::Toe(1), lp2.toe.position(&x), false),
                (Contact::Flat(1), lp2.sole.position(&x), true),
            ];
            for (c, pivot, flat) in cases {
                let imp = b
                    .impact(&x, &xdm, &[c], &[Contact::Flat(0)], &mut d)
                    .unwrap();
                // Kinetic energy never increases.
                assert!(
                    imp.kinetic[1] <= imp.kinetic[0] * (1.0 + 1e-12),
                    "{knee} {c:?} trial {trial}"
                );
                // Constrained velocities vanish after.
                let (j, _) = b.constraint_jacobian(&x, &imp.xd_plus, &[c]);
                assert!((&j * DVector::from_column_slice(&imp.xd_plus)).amax() < 1e-10);
                // Angular momentum about the pivot (or the flat impulse's CoP) is conserved.
                let p = if flat {
                    let ci = &imp.contacts[0];
                    Vec2::new(pivot.x + ci.impulse[2] / ci.impulse[1], pivot.y)
                } else {
                    pivot
                };
                let (lm, lpl) = (
                    b.angular_momentum(&x, &xdm, p),
                    b.angular_momentum(&x, &imp.xd_plus, p),
                );
                assert!(
                    (lm - lpl).abs() < 1e-9 * (1.0 + lm.abs()),
                    "{knee} {c:?}: {lm} vs {lpl}"
                );
            }
            // Both feet staying: foot 1 flat stays, foot 2 lands on its heel; energy still drops.
            let imp = b
                .impact(&x, &xdm, &[Contact::Flat(0), Contact::Heel(1)], &[], &mut d)
                .unwrap();
            assert!(imp.kinetic[1] <= imp.kinetic[0] * (1.0 + 1e-12));
            let (j, _) =
                b.constraint_jacobian(&x, &imp.xd_plus, &[Contact::Flat(0), Contact::Heel(1)]);
            assert!((&j * DVector::from_column_slice(&imp.xd_plus)).amax() < 1e-10);
        }
    }
}
