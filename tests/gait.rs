//! Gaits: cyclicity on random assemblable parameters, Newton's balance on every sample,
//! convergence of C_W with the samples per phase, the paper's vectors, bad parameters.

mod common;

use common::Rng;
use fbknee_core::gait::paper::{paper_gait2_literal, paper_gait2_params, PAPER_GAIT1, PAPER_GAIT2};
use fbknee_core::gait::{initial::initial_guess, kmh_to_mps, relabel, Gait, GaitKind};
use fbknee_core::{Error, KneeKind, Model};

fn gait(kind: GaitKind, knee: KneeKind) -> Gait {
    Gait::new(&Model::with_knee(knee), kind, kmh_to_mps(2.2)).unwrap()
}

/// The names of a gait's constraint rows at `p`.
fn row_names(g: &Gait, p: &[f64]) -> Vec<String> {
    g.constraint_names(p)
        .unwrap()
        .into_iter()
        .map(|c| c.name)
        .collect()
}

/// Random parameter vectors near the built-in start that assemble.
fn random_params(g: &Gait, rng: &mut Rng, count: usize) -> Vec<Vec<f64>> {
    let p0 = initial_guess(g).unwrap();
    let mut out = Vec::new();
    let mut tries = 0;
    while out.len() < count && tries < 50 * count {
        tries += 1;
        let p: Vec<f64> = p0
            .iter()
            .zip(g.parameter_names())
            .map(|(v, name)| {
                let scale = if name.starts_with("qd") {
                    0.3
                } else if name.starts_with('d') && name.len() == 2 {
                    5.0
                } else {
                    0.02
                };
                v + rng.uniform(-scale, scale)
            })
            .collect();
        if g.evaluate(&p, false).is_ok() {
            out.push(p);
        }
    }
    assert!(out.len() == count, "only {} assemblable vectors", out.len());
    out
}

#[test]
fn initial_guesses_evaluate_for_every_gait_and_knee() {
    for kind in [GaitKind::One, GaitKind::Two] {
        for knee in KneeKind::ALL {
            let g = gait(kind, knee);
            let p = initial_guess(&g).unwrap();
            let e = g.evaluate(&p, true).unwrap();
            assert!(e.criterion.is_finite() && e.criterion > 0.0);
            let r = e.record.unwrap();
            assert_eq!(r.constraints.len(), r.constraint_info.len());
            assert_eq!(e.constraints, r.constraints);
        }
    }
}

#[test]
fn gaits_are_cyclic() {
    let mut rng = Rng(17);
    for kind in [GaitKind::One, GaitKind::Two] {
        for knee in KneeKind::ALL {
            let g = gait(kind, knee);
            let b = g.biped();
            for p in random_params(&g, &mut rng, 5) {
                let r = g.evaluate(&p, true).unwrap().record.unwrap();
                let last = r.impacts.last().unwrap();
                let x_next = relabel(b, &last.x, r.step_length);
                let xd_next = relabel(b, &last.impact.xd_plus, 0.0);
                let first = &r.samples[0];
                for i in 0..b.n() {
                    assert!(
                        (first.x[i] - x_next[i]).abs() < 1e-10,
                        "{kind:?} {knee} x[{i}]: {} vs {}",
                        first.x[i],
                        x_next[i]
                    );
                    assert!(
                        (first.xd[i] - xd_next[i]).abs() < 1e-10,
                        "{kind:?} {knee} xd[{i}]: {} vs {}",
                        first.xd[i],
                        xd_next[i]
                    );
                }
                // Phases join: the first single-support sample of gait 2 is the toe impact's outcome.
                if kind == GaitKind::Two {
                    let toe = &r.impacts[0];
                    let ss0 = r.samples.iter().find(|s| s.phase == "ss").unwrap();
                    for i in 0..b.n() {
                        assert!((ss0.x[i] - toe.x[i]).abs() < 1e-10);
                        assert!((ss0.xd[i] - toe.impact.xd_plus[i]).abs() < 1e-10);
                    }
                }
            }
        }
    }
}

#[test]
fn sampled_reactions_satisfy_newtons_balance() {
    for kind in [GaitKind::One, GaitKind::Two] {
        for knee in [KneeKind::Crossed, KneeKind::Revolute] {
            let g = gait(kind, knee);
            let b = g.biped();
            let p = initial_guess(&g).unwrap();
            let r = g.evaluate(&p, true).unwrap().record.unwrap();
            let m = b.total_mass();
            let grav = b.model().gravity;
            for s in &r.samples {
                let a = b.com_acceleration(&s.x, &s.xd, &s.xdd);
                let (rx, ry) = match s.phase {
                    "ss" => (s.reaction[0], s.reaction[1]),
                    _ => (s.reaction[0] + s.reaction[2], s.reaction[1] + s.reaction[3]),
                };
                assert!(
                    (m * a.x - rx).abs() < 1e-8 * m * grav,
                    "{kind:?} {knee} t={}",
                    s.t
                );
                assert!((m * a.y - (ry - m * grav)).abs() < 1e-8 * m * grav);
            }
        }
    }
}

#[test]
fn criterion_converges_with_samples() {
    for kind in [GaitKind::One, GaitKind::Two] {
        let g0 = gait(kind, KneeKind::Crossed);
        let p = initial_guess(&g0).unwrap();
        let mut values = Vec::new();
        for n in [8, 16, 32, 64, 128] {
            let g = gait(kind, KneeKind::Crossed)
                .with_samples(n, n / 2)
                .unwrap();
            values.push((n, g.evaluate(&p, false).unwrap().criterion));
        }
        let best = values.last().unwrap().1;
        println!("{kind:?}: {values:?}");
        let errs: Vec<f64> = values[..4]
            .iter()
            .map(|(_, c)| ((c - best) / best).abs())
            .collect();
        assert!(
            errs[3] < errs[2] && errs[2] < errs[1] && errs[1] < errs[0],
            "{errs:?}"
        );
        assert!(errs[2] < 1e-3, "32 intervals within 0.1 %: {errs:?}");
    }
}

#[test]
fn paper_vectors_evaluate() {
    // Paper §6, gait 1 at 2.2 km/h, as published (Eq. (37) order is ours).
    let g = gait(GaitKind::One, KneeKind::Crossed);
    let e = g.evaluate(&PAPER_GAIT1, true).unwrap();
    let r = e.record.unwrap();
    assert!(e.criterion.is_finite() && e.criterion > 0.0);
    println!(
        "paper gait 1 (crossed): C_W = {:.1}, max violation {:.3}",
        e.criterion, r.max_violation
    );
    for (c, v) in r.worst_constraints(5) {
        println!("  {} = {v:.4}", c.name);
    }
    // Gait 1 on the revolute knee: the published hip is beyond the shorter revolute leg.
    let gr = gait(GaitKind::One, KneeKind::Revolute);
    assert!(matches!(
        gr.evaluate(&PAPER_GAIT1, false),
        Err(Error::OutOfReach { .. })
    ));

    // Gait 2: the literal Eq. (38) reading has a negative step length.
    let g2 = gait(GaitKind::Two, KneeKind::Crossed);
    let literal = paper_gait2_literal(&PAPER_GAIT2);
    assert!(matches!(
        g2.evaluate(&literal, false),
        Err(Error::InvalidParameter { .. })
    ));
    // No reading of entries 16-20 assembles: every permutation onto
    // (x_h, y_h, q_trunk, d, q_foot2), y_h from the ankle or from the ground.
    let hp = Model::default().foot.ankle_height;
    let ends: Vec<f64> = PAPER_GAIT2[15..20].to_vec();
    let mut readings = 0;
    for perm in permutations(5) {
        for from_ground in [false, true] {
            let mut p = literal;
            for (k, &i) in perm.iter().enumerate() {
                p[19 + k] = ends[i];
            }
            if from_ground {
                p[20] -= hp;
            }
            readings += 1;
            let err = g2.evaluate(&p, false).err();
            assert!(
                matches!(
                    err,
                    Some(Error::OutOfReach { .. } | Error::InvalidParameter { .. })
                ),
                "reading {:?} (y_h from the ground: {from_ground}) gave {err:?}",
                &p[19..24]
            );
        }
    }
    assert_eq!(readings, 240);
    // The documented repair (fbknee_core::gait::paper): hip, step and landing-foot angle
    // from the built-in start, every other entry the paper's.
    let p2 = paper_gait2_params(&g2, &PAPER_GAIT2).unwrap();
    let changed: Vec<usize> = (0..30).filter(|&i| p2[i] != literal[i]).collect();
    assert!(changed.iter().all(|i| (19..24).contains(i)), "{changed:?}");
    assert_eq!((p2[9], p2[12], p2[21]), (0.1306, 410.1424, -0.1824));
    let e2 = g2.evaluate(&p2, true).unwrap();
    let r2 = e2.record.unwrap();
    assert!(e2.criterion.is_finite() && e2.criterion > 0.0);
    println!(
        "paper gait 2 (crossed, hip and step repaired, d = {:.3} m): C_W = {:.1} (DS {:.1}, SS {:.1}), max violation {:.3}",
        p2[22],
        e2.criterion, r2.criterion_ds, r2.criterion_ss, r2.max_violation
    );
    for (c, v) in r2.worst_constraints(5) {
        println!("  {} = {v:.4}", c.name);
    }
    assert!(paper_gait2_params(&g, &PAPER_GAIT2).is_err());
    // Revolute knees: the repaired vector assembles on its samples, but the rear leg leaves
    // its reach between two double-support samples; the record says so instead of failing.
    let g2r = gait(GaitKind::Two, KneeKind::Revolute);
    let p2r = paper_gait2_params(&g2r, &PAPER_GAIT2).unwrap();
    let r2r = g2r.evaluate(&p2r, true).unwrap().record.unwrap();
    assert!(r2r.max_violation.is_finite());
    assert_eq!(r2r.max_violation_fine, f64::INFINITY);
    let why = r2r.fine_grid_error.as_deref().unwrap();
    assert!(why.contains("out of reach"), "{why}");
    let json = serde_json::to_value(&r2r).unwrap();
    assert!(json["max_violation_fine"].is_null());
}

/// Every permutation of `0..n` (Heap's algorithm).
fn permutations(n: usize) -> Vec<Vec<usize>> {
    fn heap(k: usize, a: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if k == 1 {
            out.push(a.clone());
            return;
        }
        for i in 0..k {
            heap(k - 1, a, out);
            let j = if k.is_multiple_of(2) { i } else { 0 };
            a.swap(j, k - 1);
        }
    }
    let mut a: Vec<usize> = (0..n).collect();
    let mut out = Vec::new();
    heap(n, &mut a, &mut out);
    out
}

#[test]
fn bad_parameter_vectors_are_errors() {
    let g = gait(GaitKind::One, KneeKind::Crossed);
    let mut p = initial_guess(&g).unwrap();
    assert!(matches!(
        g.evaluate(&p[..15], false),
        Err(Error::DimensionMismatch { .. })
    ));
    p[3] = f64::NAN;
    assert!(matches!(
        g.evaluate(&p, false),
        Err(Error::NotFinite { .. })
    ));
    p[3] = 0.0;
    p[1] = 2.0; // hip 2 m above the ankle
    assert!(matches!(
        g.evaluate(&p, false),
        Err(Error::OutOfReach { .. })
    ));
    p[1] = 0.7;
    p[2] = -0.3;
    assert!(matches!(
        g.evaluate(&p, false),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(Gait::new(&Model::default(), GaitKind::One, 0.0).is_err());
    assert!(Gait::new(&Model::default(), GaitKind::One, f64::NAN).is_err());
}

#[test]
fn speeds_and_sample_counts_outside_what_a_gait_can_hold_are_refused() {
    let m = Model::default();
    let speed_error = |v: f64| match Gait::new(&m, GaitKind::One, v) {
        Err(Error::InvalidParameter { field, reason, .. }) => {
            assert_eq!(field, "speed");
            reason
        }
        other => panic!("{v}: {other:?}"),
    };
    // Slower than 1 mm/s, or faster than any step of two legs' reach lasting 0.05 s.
    assert!(speed_error(1e-300).contains("overflows"));
    let reach = Gait::new(&m, GaitKind::One, 1.0)
        .unwrap()
        .leg()
        .max_reach()
        .1;
    let max = 2.0 * reach / fbknee_core::gait::gait2::MIN_T_SS;
    assert!(speed_error(max * 1.001).contains("at most"));
    assert!(Gait::new(&m, GaitKind::One, max * 0.999).is_ok());
    assert!(Gait::new(&m, GaitKind::One, fbknee_core::gait::MIN_SPEED).is_ok());
    // Messages print huge and tiny values in exponent form, not hundreds of digits.
    assert!(speed_error(1e300).len() < 200);
    let msg = Gait::new(&m, GaitKind::One, 1e-300)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("2.7777777777777777e-301") || msg.contains("1e-300"),
        "{msg}"
    );
    // Where the start heuristic cannot build a step, the error names the speed.
    let fast = Gait::new(&m, GaitKind::Two, kmh_to_mps(100.0)).unwrap();
    match initial_guess(&fast) {
        Err(Error::InvalidParameter { field, reason, .. }) => {
            assert_eq!(field, "speed");
            assert!(reason.contains("100.00 km/h"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
    // Sample counts: the model's and a gait's, at most MAX_SAMPLES / 4 (the record's check
    // grid is 4 times finer, at most MAX_SAMPLES): one limit for both, and a gait at the
    // limit evaluates with its record.
    let max_n = fbknee_core::gait::MAX_SAMPLES / 4;
    let g = Gait::new(&m, GaitKind::One, 1.0).unwrap();
    let at_limit = g.clone().with_samples(max_n, 8).unwrap();
    let p = initial_guess(&at_limit).unwrap();
    let rec = at_limit.evaluate(&p, true).unwrap().record.unwrap();
    assert!(rec.fine_grid_error.is_none(), "{:?}", rec.fine_grid_error);
    assert!(g.clone().with_samples(max_n + 4, 8).is_err());
    assert!(g.with_samples(32, max_n + 2).is_err());
    let mut big = Model::default();
    big.run.samples_single_support = 1 << 40;
    assert!(matches!(
        big.validate(),
        Err(Error::InvalidParameter { field, .. }) if field == "run.samples_single_support"
    ));
    big.run.samples_single_support = 32;
    big.run.samples_double_support = 1 << 40;
    assert!(big.validate().is_err());
    let g2 = gait(GaitKind::Two, KneeKind::Crossed);
    let mut p2 = initial_guess(&g2).unwrap();
    p2[9] = 10.0; // T_DS longer than the step
    assert!(g2.evaluate(&p2, false).is_err());
}

/// The gait-2 chart gives the double-support end by the rear knee's flexion; the rear
/// foot angle `q_foot2` follows from the rear toe on the ground. Through a flat rear foot
/// (`q_foot2 = 0`) that map, and with it `C_W`, must stay continuous: the point beyond is
/// rejected by the constraint `ds.foot2_angle_nonpos[n]`, not by jumping to the other
/// solution (the foot turned by about -2.4 rad, `C_W` eight orders of magnitude higher),
/// a cliff the SQP used to stall against.
#[test]
fn double_support_end_is_continuous_through_a_flat_rear_foot() {
    use fbknee_core::gait::problem::GaitProblem;
    for knee in [KneeKind::Crossed, KneeKind::Revolute] {
        let g = gait(GaitKind::Two, knee);
        let prob = GaitProblem::new(g.clone()).unwrap();
        assert_eq!(prob.chart_names()[0], "theta_rear(T_DS)");
        let z0 = prob.chart_from_params(&initial_guess(&g).unwrap()).unwrap();
        let at = |th: f64| {
            let mut z = z0.clone();
            z[0] = th;
            z
        };
        let foot = |th: f64| prob.params_from_chart(&at(th)).unwrap()[0];
        // The start has the heel up; straighten the rear knee until the foot is flat.
        let (mut lo, mut hi) = (z0[0], z0[0]);
        assert!(foot(lo) < 0.0, "{knee}: {}", foot(lo));
        let step = if foot(z0[0] + 1e-3) > foot(z0[0]) {
            1e-2
        } else {
            -1e-2
        };
        for _ in 0..200 {
            hi += step;
            if foot(hi) > 0.0 {
                break;
            }
            lo = hi;
        }
        assert!(foot(hi) > 0.0, "{knee}: no flat rear foot near the start");
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if foot(mid) > 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let h = 1e-6 * step.signum();
        let (before, after) = (foot(lo - h), foot(hi + h));
        assert!(
            before <= 0.0 && after > 0.0 && (after - before).abs() < 1e-4,
            "{knee}: q_foot2 {before} -> {after}"
        );
        let names = g
            .constraint_names(&prob.params_from_chart(&at(hi + h)).unwrap())
            .unwrap();
        let n = g.settings().samples_ds;
        let row = names
            .iter()
            .position(|c| c.name == format!("ds.foot2_angle_nonpos[{n}]"))
            .unwrap();
        let (ea, eb) = (
            prob.evaluate_chart(&at(lo - h), false).unwrap(),
            prob.evaluate_chart(&at(hi + h), false).unwrap(),
        );
        assert!(
            (eb.criterion - ea.criterion).abs() < 1e-3 * ea.criterion,
            "{knee}: C_W {} -> {}",
            ea.criterion,
            eb.criterion
        );
        assert!(ea.constraints[row] <= 0.0 && eb.constraints[row] > 0.0);
        assert!((eb.constraints[row] - after).abs() < 1e-12);
    }
}

#[test]
fn at_rest_heel_strike_rows_are_the_landing_heels_velocity() {
    // run.heel_strike = at_rest replaces gait 2's seven heel-strike rows (impulse friction
    // and CoP, heel approaching) by +-v_x, +-v_y <= 0 of the landing heel's pre-impact
    // velocity, in the same place; every other row is unchanged.
    use fbknee_core::dynamics::Contact;
    use fbknee_core::HeelStrike;
    for knee in KneeKind::ALL {
        let impact = gait(GaitKind::Two, knee);
        let mut model = Model::with_knee(knee);
        model.run.heel_strike = HeelStrike::AtRest;
        let rest = Gait::new(&model, GaitKind::Two, kmh_to_mps(2.2)).unwrap();
        let p = initial_guess(&impact).unwrap();
        let ei = impact.evaluate(&p, true).unwrap();
        let er = rest.evaluate(&p, true).unwrap();
        assert_eq!(ei.criterion, er.criterion, "{knee}");
        let ni = row_names(&impact, &p);
        let nr = row_names(&rest, &p);
        assert_eq!(ni.len(), ei.constraints.len());
        assert_eq!(nr.len(), er.constraints.len());
        assert_eq!(ni.len(), nr.len() + 3, "{knee}");
        let seven = [
            "flat1_friction+",
            "flat1_friction-",
            "flat1_cop_toe",
            "flat1_cop_heel",
            "heel2_friction+",
            "heel2_friction-",
            "heel2_approaches",
        ]
        .map(|s| format!("heel_impact.{s}"));
        let four = ["heel2_vx+", "heel2_vx-", "heel2_vy+", "heel2_vy-"]
            .map(|s| format!("heel_impact.{s}"));
        let at = ni.iter().position(|n| *n == seven[0]).unwrap();
        assert_eq!(&ni[at..at + 7], &seven[..], "{knee}");
        assert_eq!(&nr[at..at + 4], &four[..], "{knee}");
        assert!(!nr.iter().any(|n| seven.contains(n)));
        // the other rows, before and after, are the same rows with the same values
        assert_eq!(&ni[..at], &nr[..at]);
        assert_eq!(&ni[at + 7..], &nr[at + 4..]);
        assert_eq!(&ei.constraints[..at], &er.constraints[..at]);
        assert_eq!(&ei.constraints[at + 7..], &er.constraints[at + 4..]);
        // the four values are the heel's velocity at the heel strike, J_heel2 xd_minus
        let rec = er.record.as_ref().unwrap();
        let heel = rec.impacts.iter().find(|i| i.name == "heel").unwrap();
        let (j, _) = rest
            .biped()
            .contact_jacobian(Contact::Heel(1), &heel.x, &heel.xd_minus);
        let v = &j * nalgebra::DVector::from_column_slice(&heel.xd_minus);
        let want = [v[0], -v[0], v[1], -v[1]];
        for (k, w) in want.iter().enumerate() {
            assert!(
                (er.constraints[at + k] - w).abs() <= 1e-12,
                "{knee}: {} vs {w}",
                er.constraints[at + k]
            );
        }
        // the built-in start lands with a real velocity, so the rows are not trivially 0
        assert!(v.norm() > 1e-3, "{knee}: {v}");
        // and the approach row of the impact formulation is that velocity's y
        assert!((ei.constraints[at + 6] - v[1]).abs() <= 1e-12);
    }
}

#[test]
fn heel_strike_cone_matches_the_impact_rows() {
    // The record's cone of gait 2: the impulses are linear in the landing heel's velocity
    // (impulse_response), and each impact row has the sign of its normal against that
    // velocity. At the built-in start (landing at ~1.5 m/s) the default model's rows admit
    // no landing velocity but zero, even with a friction coefficient of 5 (docs/MODEL.md).
    use fbknee_core::dynamics::Contact;
    for (knee, friction) in [
        (KneeKind::Crossed, 0.7),
        (KneeKind::Revolute, 0.7),
        (KneeKind::Crossed, 5.0),
        (KneeKind::Open, 5.0),
    ] {
        let mut model = Model::with_knee(knee);
        model.run.friction = friction;
        let g = Gait::new(&model, GaitKind::Two, kmh_to_mps(2.2)).unwrap();
        let p = initial_guess(&g).unwrap();
        let e = g.evaluate(&p, true).unwrap();
        let rec = e.record.as_ref().unwrap();
        let cone = rec.heel_strike_cone.as_ref().unwrap();
        let heel = rec.impacts.iter().find(|i| i.name == "heel").unwrap();
        let b = g.biped();
        let mut data = b.data();
        let after = [Contact::Flat(0), Contact::Heel(1)];
        let k = b.impulse_response(&heel.x, &after, 1, &mut data).unwrap();
        let v = nalgebra::Vector2::from(cone.heel_velocity);
        let i = &k * v;
        let got: Vec<f64> = heel
            .impact
            .contacts
            .iter()
            .flat_map(|c| c.impulse.clone())
            .collect();
        for (a, w) in i.iter().zip(&got) {
            assert!(
                (a - w).abs() <= 1e-9 * (1.0 + w.abs()),
                "{knee}: K v {a} vs {w}"
            );
        }
        let names = row_names(&g, &p);
        let at = names
            .iter()
            .position(|n| n == "heel_impact.flat1_friction+")
            .unwrap();
        let phi = v.y.atan2(v.x);
        for kk in 0..7 {
            let row = e.constraints[at + kk];
            let c = (cone.normal_directions_deg[kk].to_radians() - phi).cos();
            if row.abs() > 1e-9 && c.abs() > 1e-6 {
                assert_eq!(
                    row > 0.0,
                    c > 0.0,
                    "{knee}: row {} = {row}, cos {c}",
                    names[at + kk]
                );
            }
        }
        assert_eq!(cone.only_at_rest, cone.largest_gap_deg < 180.0);
        // the default model (any friction up to 5 here) admits only a landing at rest
        assert!(
            cone.only_at_rest,
            "{knee}: f = {friction}: gap {}",
            cone.largest_gap_deg
        );
    }
}
