//! Four-bar knee: the reference table, loop closure, derivatives against finite
//! differences, the Freudenstein relation, singularities, motor inversion, validation.

mod common;

use common::{reference, vec_of};
use fbknee_core::kinematics::fourbar::{FourBar, FourBarKind, Grashof, SingularityKind};
use fbknee_core::math::{u, v};
use fbknee_core::{Error, KneeKind, Model, MotorPlace};

const KINDS: [(FourBarKind, &str); 2] = [
    (FourBarKind::Crossed, "crossed"),
    (FourBarKind::Open, "open"),
];

#[test]
fn reference_table_reproduced_to_1e9() {
    let r = reference();
    for (kind, name) in KINDS {
        let fb = FourBar::table1(kind);
        let rows = r["fourbar"][name]["table"].as_array().unwrap();
        assert_eq!(rows.len(), 6);
        for row in rows {
            let th = row["theta_deg"].as_f64().unwrap().to_radians();
            let p = fb.pose(th).unwrap();
            let close = |what: &str, got: f64, want: f64| {
                assert!(
                    (got - want).abs() < 1e-9,
                    "{name} theta={th} {what}: {got} vs {want}"
                );
            };
            close("q_bc", p.phi_b, row["q_bc"].as_f64().unwrap());
            close("q_ad", p.phi_d, row["q_ad"].as_f64().unwrap());
            close(
                "beta",
                p.beta().to_degrees(),
                row["beta_deg"].as_f64().unwrap(),
            );
            close("mu", p.mu(), row["mu"].as_f64().unwrap());
            close(
                "dalpha_dtheta",
                fb.motor(th).unwrap().d1,
                row["dalpha_dtheta"].as_f64().unwrap(),
            );
            let icr = p.icr_rel_a().unwrap();
            let want = vec_of(&row["icr_rel_A_shin_frame"]);
            close("icr.x", icr.x, want[0]);
            close("icr.y", icr.y, want[1]);
            for (what, got, key) in [
                ("K_t", p.k_t, "K_t_rel_K_s"),
                ("C", p.c_point, "C"),
                ("D", p.d_point, "D"),
            ] {
                let want = vec_of(&row[key]);
                close(what, got.x, want[0]);
                close(what, got.y, want[1]);
            }
        }
    }
}

#[test]
fn loop_closure_below_1e12_over_whole_range() {
    for (kind, _) in KINDS {
        let fb = FourBar::table1(kind);
        let (lo, hi) = fb.usable_range();
        for i in 0..=2000 {
            let th = lo + 1e-6 + (hi - lo - 2e-6) * i as f64 / 2000.0;
            let p = fb.pose(th).unwrap();
            let r = fb.loop_residual(&p);
            assert!(r.norm() < 1e-12, "{kind:?} theta {th}: residual {r:?}");
            // Every bar keeps its length.
            let (bc, ad) = match kind {
                FourBarKind::Crossed => (
                    (p.c_point - p.b_point).norm(),
                    (p.d_point - p.a_point).norm(),
                ),
                FourBarKind::Open => (
                    (p.d_point - p.b_point).norm(),
                    (p.c_point - p.a_point).norm(),
                ),
            };
            assert!((bc - fb.b).abs() < 1e-12 && (ad - fb.d).abs() < 1e-12);
            assert!(((p.d_point - p.c_point).norm() - fb.c).abs() < 1e-12);
            // Freudenstein relation holds on the loop, scaled by the lengths squared.
            assert!(
                fb.freudenstein(p.phi_b, th).abs() < 1e-15,
                "F = {}",
                fb.freudenstein(p.phi_b, th)
            );
        }
    }
}

fn rel_err(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(a.abs()).max(1e-3)
}

#[test]
fn derivatives_match_central_differences() {
    let h = 1e-5;
    for (kind, _) in KINDS {
        for motor in MotorPlace::ALL {
            let mut fb = FourBar::table1(kind);
            fb.motor = motor;
            let (lo, hi) = fb.usable_range();
            for i in 1..40 {
                let th = lo + (hi - lo) * i as f64 / 40.0;
                let (p, pp, pm) = (
                    fb.pose(th).unwrap(),
                    fb.pose(th + h).unwrap(),
                    fb.pose(th - h).unwrap(),
                );
                for k in 0..2 {
                    let (a, b) = ([pp.phi_b, pp.phi_d][k], [pm.phi_b, pm.phi_d][k]);
                    let fd = (a - b) / (2.0 * h);
                    assert!(
                        rel_err(p.dphi[k], fd) < 1e-6,
                        "dphi{k} {} vs {fd}",
                        p.dphi[k]
                    );
                    let fd2 = (pp.dphi[k] - pm.dphi[k]) / (2.0 * h);
                    assert!(
                        rel_err(p.ddphi[k], fd2) < 1e-6,
                        "ddphi{k} {} vs {fd2}",
                        p.ddphi[k]
                    );
                }
                for k in 0..2 {
                    let fd = (pp.k_t[k] - pm.k_t[k]) / (2.0 * h);
                    assert!(rel_err(p.dk_t[k], fd) < 1e-6);
                    let fd2 = (pp.dk_t[k] - pm.dk_t[k]) / (2.0 * h);
                    assert!(rel_err(p.ddk_t[k], fd2) < 1e-6);
                }
                let (m, mp, mm) = (
                    fb.motor(th).unwrap(),
                    fb.motor(th + h).unwrap(),
                    fb.motor(th - h).unwrap(),
                );
                assert!(rel_err(m.d1, (mp.angle - mm.angle) / (2.0 * h)) < 1e-6);
                assert!(rel_err(m.d2, (mp.d1 - mm.d1) / (2.0 * h)) < 1e-6);
                // d theta / d alpha and its derivative, by the inverse function.
                if m.d1.abs() > 1e-2 {
                    let fd = (mp.dtheta() - mm.dtheta()) / (mp.angle - mm.angle);
                    assert!(
                        rel_err(m.ddtheta(), fd) < 1e-5,
                        "{motor:?} {} {fd}",
                        m.ddtheta()
                    );
                    // Freudenstein's implicit derivative agrees with the loop's (default motor).
                    if motor == MotorPlace::ShinB {
                        let (fa, ft) = fb.freudenstein_partials(p.phi_b, th);
                        assert!(rel_err(-fa / ft, m.dtheta()) < 1e-9);
                    }
                }
            }
        }
    }
}

#[test]
fn singular_angles_really_are_singular() {
    for (kind, _) in KINDS {
        for motor in [
            MotorPlace::ShinB,
            MotorPlace::ShinA,
            MotorPlace::ThighC,
            MotorPlace::ThighD,
        ] {
            let mut fb = FourBar::table1(kind);
            fb.motor = motor;
            let s = fb.singularities();
            if motor == MotorPlace::ShinB {
                assert_eq!(s.len(), 2, "{kind:?}: two dead points of the default motor");
            }
            for sg in &s {
                match sg.kind {
                    SingularityKind::MotorDeadPoint => {
                        let m = fb.motor(sg.theta).unwrap();
                        // d alpha/d theta vanishes, so d theta/d alpha diverges.
                        assert!(
                            m.d1.abs() < 1e-9,
                            "{kind:?} {motor:?} {} d1 = {}",
                            sg.theta,
                            m.d1
                        );
                        assert!(m.dtheta().abs() > 1e8);
                        // Located to 1e-9 rad: the derivative changes sign across.
                        let a = fb.motor(sg.theta - 1e-9).unwrap().d1;
                        let b = fb.motor(sg.theta + 1e-9).unwrap().d1;
                        assert!(a * b <= 0.0, "sign change across {}", sg.theta);
                    }
                    SingularityKind::AssemblyLimit => {
                        panic!("Table 1 is a double rocker: no assembly limit")
                    }
                }
            }
        }
        // The default motor's dead points are where mu vanishes.
        let fb = FourBar::table1(kind);
        for sg in fb.singularities() {
            assert!(fb.pose(sg.theta).unwrap().mu() < 1e-9);
        }
    }
    // The crossed knee's usable range contains the gait's 0..100 degrees; the open one's does not.
    let (lo, hi) = FourBar::table1(FourBarKind::Crossed).usable_range();
    assert!(lo < 0.0 && hi > 100f64.to_radians(), "{lo} {hi}");
    let (_, hi) = FourBar::table1(FourBarKind::Open).usable_range();
    assert!(hi < 60f64.to_radians());
}

#[test]
fn assembly_limit_found_for_non_grashof_linkage() {
    // Coupler longest: the thigh cannot turn fully, the branch ends where the bars align.
    let fb = FourBar::new(
        0.029,
        0.05,
        0.02,
        0.012,
        FourBarKind::Crossed,
        MotorPlace::ShinB,
    )
    .unwrap();
    assert_eq!(fb.grashof(), Grashof::TripleRocker);
    let limits: Vec<_> = fb
        .singularities()
        .into_iter()
        .filter(|s| s.kind == SingularityKind::AssemblyLimit)
        .collect();
    assert_eq!(limits.len(), 2);
    // Analytic limit: |A' - B| = b - d, i.e. cos(theta) = ((b-d)^2 - a^2 - c^2) / (2ac).
    let want = ((0.038f64 * 0.038 - 0.029 * 0.029 - 0.02 * 0.02) / (2.0 * 0.029 * 0.02)).acos();
    assert!(
        (limits[1].theta - want).abs() < 1e-9 && (limits[0].theta + want).abs() < 1e-9,
        "{limits:?} vs {want}"
    );
    for s in limits {
        // d theta / d alpha vanishes there: d alpha / d theta grows without bound.
        let inside = if fb.pose(s.theta - 1e-7).is_ok() {
            s.theta - 1e-7
        } else {
            s.theta + 1e-7
        };
        let m = fb.motor(inside).unwrap();
        assert!(m.d1.abs() > 30.0, "d1 {} near limit {}", m.d1, s.theta);
        assert!(fb.discriminant(s.theta).abs() < 1e-9);
    }
}

#[test]
fn grashof_class_of_table1() {
    assert_eq!(
        FourBar::table1(FourBarKind::Crossed).grashof(),
        Grashof::DoubleRocker
    );
    assert_eq!(
        FourBar::table1(FourBarKind::Open).grashof(),
        Grashof::DoubleRocker
    );
    let fb = FourBar::new(1.0, 1.0, 1.0, 1.0, FourBarKind::Crossed, MotorPlace::ShinB).unwrap();
    assert_eq!(fb.grashof(), Grashof::ChangePoint);
}

#[test]
fn motor_angle_round_trip() {
    for (kind, _) in KINDS {
        let fb = FourBar::table1(kind);
        let (lo, hi) = fb.usable_range();
        for i in 1..50 {
            let th = lo + (hi - lo) * i as f64 / 50.0;
            let alpha = fb.motor(th).unwrap().angle;
            let back = fb.theta_from_motor(alpha).unwrap();
            assert!(
                (back - th).abs() < 1e-10,
                "{kind:?}: {th} -> {alpha} -> {back}"
            );
        }
        assert!(matches!(
            fb.theta_from_motor(10.0),
            Err(Error::OutOfReach { .. })
        ));
        assert!(matches!(
            fb.theta_from_motor(f64::NAN),
            Err(Error::NotFinite { .. })
        ));
    }
}

#[test]
fn bar_angles_from_shin_and_thigh_are_rotation_invariant() {
    let fb = FourBar::table1(FourBarKind::Crossed);
    let p = fb.pose(0.4).unwrap();
    let (qb, qd) = fb.bar_angles(0.3, 0.7).unwrap();
    assert!((qb - 0.3 - p.phi_b).abs() < 1e-14 && (qd - 0.3 - p.phi_d).abs() < 1e-14);
    // The absolute loop of Eq. (12) closes.
    let r = u(0.3) * fb.a + v(qb) * fb.b + u(0.7) * fb.c - v(qd) * fb.d;
    assert!(r.norm() < 1e-15);
}

#[test]
fn impossible_four_bars_are_typed_errors() {
    // d too long: never closes.
    let e = FourBar::new(
        0.029,
        0.035,
        0.015,
        0.2,
        FourBarKind::Crossed,
        MotorPlace::ShinB,
    )
    .unwrap_err();
    assert!(matches!(e, Error::CannotAssemble { .. }), "{e}");
    let e = FourBar::new(
        -0.029,
        0.035,
        0.015,
        0.025,
        FourBarKind::Crossed,
        MotorPlace::ShinB,
    )
    .unwrap_err();
    assert!(
        matches!(e, Error::InvalidParameter { ref field, .. } if field == "knee.a"),
        "{e}"
    );
    let e = FourBar::new(
        0.029,
        f64::NAN,
        0.015,
        0.025,
        FourBarKind::Open,
        MotorPlace::ShinB,
    )
    .unwrap_err();
    assert!(
        matches!(e, Error::InvalidParameter { ref field, .. } if field == "knee.b"),
        "{e}"
    );
    // A non-Grashof four-bar that assembles at 0 but not over 0..100 degrees: the model refuses it.
    let mut m = Model::with_knee(KneeKind::Crossed);
    m.knee.b = 0.05;
    m.knee.c = 0.02;
    m.knee.d = 0.012;
    let e = m.validate().unwrap_err();
    assert!(matches!(e, Error::CannotAssemble { .. }), "{e}");
}

/// Centres of mass off their segment (a shin's 5 m from its ankle on a 0.39 m shin) are
/// refused by name; the built-in model's all lie on theirs.
#[test]
fn centres_of_mass_must_lie_on_their_segments() {
    let field_of = |m: &Model| match m.validate() {
        Err(Error::InvalidParameter { field, .. }) => field,
        other => panic!("{other:?}"),
    };
    type Edit = (&'static str, fn(&mut Model));
    let edits: [Edit; 6] = [
        ("shin.com", |m| m.shin.com = 5.0),
        ("thigh.com", |m| m.thigh.com = -0.01),
        ("trunk.com", |m| m.trunk.com = 100.0),
        ("foot.com_forward", |m| m.foot.com_forward = 0.2),
        ("foot.com_forward", |m| m.foot.com_forward = -0.08),
        ("foot.com_below", |m| m.foot.com_below = 0.06),
    ];
    for (field, edit) in edits {
        let mut m = Model::default();
        edit(&mut m);
        assert_eq!(field_of(&m), field);
    }
    for knee in KneeKind::ALL {
        Model::with_knee(knee).validate().unwrap();
    }
}

/// The leg's inverse kinematics (safeguarded Newton on the leg length): for every knee
/// and flexions on both sides of the flexion of maximum reach, the length of a flexion
/// leads back to that flexion on its branch, and `SmallestNonNegative` picks the smaller
/// non-negative of the two.
#[test]
fn flexion_for_length_inverts_the_leg_length_on_each_branch() {
    use fbknee_core::kinematics::leg::{FlexionBranch, LegGeometry};
    for knee in [KneeKind::Revolute, KneeKind::Crossed, KneeKind::Open] {
        let leg = LegGeometry::new(&Model::with_knee(knee)).unwrap();
        let (ts, reach) = leg.max_reach();
        let mut checked = 0;
        // -34 to 57 degrees: inside every knee's searched range (the open knee's ends
        // near 1.02 rad)
        let mut mirrored = 0;
        for i in 0..120 {
            // cell midpoints: no sample at exactly 0, where SmallestNonNegative's choice
            // between a root at +-1e-16 and its mirror is round-off
            let th = -0.6 + 1.6 * (i as f64 + 0.5) / 120.0;
            if (th - ts).abs() < 0.02 {
                continue; // the length is flat there: the flexion is ill-conditioned
            }
            let Ok(len) = leg.length(th) else {
                continue; // outside the four-bar's range
            };
            let branch = if th < ts {
                FlexionBranch::Extended
            } else {
                FlexionBranch::Flexed
            };
            let back = leg.flexion_for_length(len, branch).unwrap();
            assert!(
                (back - th).abs() < 1e-11,
                "{knee:?} theta {th}: {back} (len {len})"
            );
            let dl = leg.length(back).unwrap() - len;
            assert!(dl.abs() < 1e-14, "{knee:?} theta {th}: length off by {dl}");
            // the other branch meets the same length at the mirror flexion
            let other = if th < ts {
                FlexionBranch::Flexed
            } else {
                FlexionBranch::Extended
            };
            if let Ok(o) = leg.flexion_for_length(len, other) {
                assert!((leg.length(o).unwrap() - len).abs() < 1e-14);
                assert!((o - ts) * (th - ts) <= 0.0, "{knee:?} {th}: {o} same side");
                let smallest = leg
                    .flexion_for_length(len, FlexionBranch::SmallestNonNegative)
                    .unwrap();
                let (lo, hi) = (th.min(o), th.max(o));
                let want = if lo >= 0.0 { lo } else { hi };
                assert!((smallest - want).abs() < 1e-11, "{knee:?} {th}: {smallest}");
                mirrored += 1;
            }
            checked += 1;
        }
        assert!(checked > 100, "{knee:?}: {checked} flexions checked");
        assert!(
            mirrored > 40,
            "{knee:?}: {mirrored} mirror flexions checked"
        );
        // at full reach: the flexion of maximum reach; beyond: a typed error
        assert!(
            (leg.flexion_for_length(reach, FlexionBranch::Flexed)
                .unwrap()
                - ts)
                .abs()
                < 1e-6
        );
        assert!(matches!(
            leg.flexion_for_length(reach * 1.001, FlexionBranch::Flexed),
            Err(Error::OutOfReach { .. })
        ));
    }
}
