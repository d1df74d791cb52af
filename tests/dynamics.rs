//! Closed-loop biped dynamics: the reference states, structural properties (symmetry,
//! positive definiteness, Jacobians against finite differences), energy conservation in
//! passive flight, Newton's balance, inverse ∘ forward round trips, full vs reduced model,
//! and the four-bar → revolute limit.

mod common;

use common::{assert_close_rel, reference, vec_of, Rng};
use fbknee_core::dynamics::{Biped, Contact};
use fbknee_core::kinematics::leg::FlexionBranch;
use fbknee_core::{KneeKind, Model};
use nalgebra::{DMatrix, DVector};

fn biped_for(name: &str) -> Biped {
    let kind: KneeKind = name.parse().unwrap();
    Biped::default_with(kind)
}

fn flat(m: &DMatrix<f64>) -> Vec<f64> {
    // Row-major, as numpy's ravel.
    let mut v = Vec::with_capacity(m.len());
    for r in 0..m.nrows() {
        for c in 0..m.ncols() {
            v.push(m[(r, c)]);
        }
    }
    v
}

#[test]
fn reference_single_support_states_reproduced() {
    let r = reference();
    let tol = 1e-9;
    for case in r["single_support_cases"].as_array().unwrap() {
        let knee = case["knee"].as_str().unwrap();
        let b = biped_for(knee);
        let what = |k: &str| format!("{knee}/{}: {k}", case["seed"]);
        let s = b
            .complete_single_support(
                &vec_of(&case["q6"]),
                &vec_of(&case["qd6"]),
                &vec_of(&case["qdd6"]),
            )
            .unwrap();
        assert_close_rel(&what("x"), &s.x, &vec_of(&case["x"]), tol);
        assert_close_rel(&what("xd"), &s.xd, &vec_of(&case["xd"]), tol);
        assert_close_rel(&what("xdd"), &s.xdd, &vec_of(&case["xdd"]), tol);
        let mut d = b.data();
        b.compute(&s.x, &s.xd, &mut d).unwrap();
        assert_close_rel(&what("M"), &flat(&d.mass_matrix), &vec_of(&case["M"]), tol);
        assert_close_rel(&what("h"), d.bias.as_slice(), &vec_of(&case["h"]), tol);
        assert_close_rel(
            &what("gravity"),
            d.gravity.as_slice(),
            &vec_of(&case["gravity"]),
            tol,
        );
        assert_close_rel(
            &what("D_Gamma"),
            &flat(&d.actuation),
            &vec_of(&case["D_Gamma"]),
            tol,
        );
        assert_close_rel(
            &what("J_loop"),
            &flat(&d.loop_jacobian),
            &vec_of(&case["J_loop"]),
            tol,
        );
        assert_close_rel(
            &what("Jdot_loop_xd"),
            d.loop_bias.as_slice(),
            &vec_of(&case["Jdot_loop_xd"]),
            tol,
        );
        let (jc, jcd) = b.contact_jacobian(Contact::Flat(0), &s.x, &s.xd);
        assert_close_rel(&what("J_c1"), &flat(&jc), &vec_of(&case["J_c1"]), tol);
        assert_close_rel(
            &what("Jdot_c1_xd"),
            jcd.as_slice(),
            &vec_of(&case["Jdot_c1_xd"]),
            tol,
        );
        let f = b
            .inverse_dynamics_single_support(&s.x, &s.xd, &s.xdd, &mut d)
            .unwrap();
        assert_close_rel(&what("Gamma"), &f.torques, &vec_of(&case["Gamma"]), tol);
        assert_close_rel(
            &what("f_loop"),
            &f.loop_forces,
            &vec_of(&case["f_loop"]),
            tol,
        );
        assert_close_rel(&what("r1"), &f.reaction, &vec_of(&case["r1"]), tol);
        assert_close_rel(
            &what("zmp"),
            &[f.zmp_x],
            &[case["zmp_x_rel_ankle1"].as_f64().unwrap()],
            tol,
        );
        let com = b.com(&s.x);
        assert_close_rel(&what("com"), &[com.x, com.y], &vec_of(&case["com"]), tol);
        assert_close_rel(
            &what("mass"),
            &[b.total_mass()],
            &[case["total_mass"].as_f64().unwrap()],
            tol,
        );
        assert_close_rel(
            &what("kinetic"),
            &[b.kinetic_energy(&s.x, &s.xd)],
            &[case["kinetic"].as_f64().unwrap()],
            tol,
        );
        assert_close_rel(
            &what("potential"),
            &[b.potential_energy(&s.x)],
            &[case["potential"].as_f64().unwrap()],
            tol,
        );
        let red = b.reduced_model(&s.x, &s.xd, &mut d).unwrap();
        assert_close_rel(
            &what("reduced_M"),
            &flat(&red.mass_matrix),
            &vec_of(&case["reduced_M"]),
            tol,
        );
        assert_close_rel(
            &what("reduced_h"),
            red.bias.as_slice(),
            &vec_of(&case["reduced_h"]),
            tol,
        );
    }
}

#[test]
fn reference_standing_heights() {
    let r = reference();
    for knee in ["crossed", "open", "revolute"] {
        let st = &r["standing"][knee];
        let b = biped_for(knee);
        assert!((b.total_mass() - st["total_mass"].as_f64().unwrap()).abs() < 1e-12);
        // Shin vertical, straight knee, trunk upright, both legs together.
        let s = b
            .complete_single_support(&[0.0; 6], &[0.0; 6], &[0.0; 6])
            .unwrap();
        let hip_y = s.x[b.layout().hip_y];
        let hip_x = s.x[b.layout().hip_x];
        assert!(
            (hip_y - st["hip_height_shin_vertical"].as_f64().unwrap()).abs() < 1e-12,
            "{knee} {hip_y}"
        );
        assert!((hip_x - st["hip_x_offset_shin_vertical"].as_f64().unwrap()).abs() < 1e-12);
        assert!((b.com(&s.x).y - st["com_height_shin_vertical"].as_f64().unwrap()).abs() < 1e-12);
        let top = b.trunk_top().position(&s.x).y;
        assert!((top - st["top_of_trunk_height"].as_f64().unwrap()).abs() < 1e-12);
    }
}
