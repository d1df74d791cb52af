//! Gait optimisation end to end: gaits 1 and 2 end at feasible gaits at 2.2 km/h for
//! crossed and revolute knees (converged, and a restart stops at once, but for gait 2
//! revolute, which may need the restart from its projected last iterate); no cliff of the
//! evaluation next to any optimum; finite-difference derivatives of the gait NLP agree
//! with an independent stencil.

use fbknee_core::gait::optimize::{optimize, optimize_chart, AtRestFirst, OptimizeSettings};
use fbknee_core::gait::problem::GaitProblem;
use fbknee_core::gait::{initial::initial_guess, kmh_to_mps, Gait, GaitKind};
use fbknee_core::optim::{Derivatives, Nlp, Status, Values};
use fbknee_core::{HeelStrike, KneeKind, Model};

/// Optimises at 2.2 km/h from the built-in start (one start) and checks the result.
/// `converges`: the run must end `Converged`, and a restart from its chart must stop at
/// once at the same C_W (a converged point is a KKT point, whatever the Hessian model);
/// otherwise it may also use up its iterations, but must still end feasible.
fn run(kind: GaitKind, knee: KneeKind, converges: bool) {
    run_model(&Model::with_knee(knee), kind, converges);
}

/// [`run`] on the given model (its knee kind from the model); returns the result.
fn run_model(
    model: &Model,
    kind: GaitKind,
    converges: bool,
) -> fbknee_core::gait::optimize::OptimizeResult {
    let knee = model.knee.kind;
    let g = Gait::new(model, kind, kmh_to_mps(2.2)).unwrap();
    // at the samples only: a restart from a refined optimum first leaves it (the points
    // between the samples are not in the restart's NLP), so the restart checks below are
    // the SQP's; `refinement_holds_between_the_samples` checks the refinement
    let unrefined = OptimizeSettings {
        refine: false,
        ..OptimizeSettings::default()
    };
    let r = optimize(&g, None, &unrefined).unwrap();
    println!(
        "gait {} {knee}: {:?} C_W = {:.3} iterations {} max violation {:.2e} d = {:.4} T = {:.4} ({:.2} s)",
        kind.number(),
        r.status,
        r.criterion,
        r.log.len(),
        r.record.max_violation,
        r.record.step_length,
        r.record.duration,
        r.elapsed_s
    );
    if converges {
        assert_eq!(r.status, Status::Converged, "{kind:?} {knee}");
        let again = optimize_chart(&g, &r.chart, &unrefined).unwrap();
        assert_eq!(again.status, Status::Converged, "{kind:?} {knee} restarted");
        assert!(
            again.iterations <= 2 && (again.criterion - r.criterion).abs() <= 1e-6 * r.criterion,
            "{kind:?} {knee} restarted: {} iterations, C_W {} vs {}",
            again.iterations,
            again.criterion,
            r.criterion
        );
    } else if r.status == Status::Converged {
        // Converged in a restart from a projected point, where the steps vanish but the
        // stationarity measure scatters with the finite-difference noise times multipliers
        // of 1e6: a restart from there finds nothing better.
        let settings = OptimizeSettings {
            sqp: fbknee_core::optim::SqpSettings {
                max_iterations: 20,
                ..OptimizeSettings::default().sqp
            },
            ..unrefined.clone()
        };
        let again = optimize_chart(&g, &r.chart, &settings).unwrap();
        assert!(
            again.feasible && again.criterion >= r.criterion * (1.0 - 1e-6),
            "{kind:?} {knee} restarted: {:?} after {} iterations, C_W {} vs {}",
            again.status,
            again.iterations,
            again.criterion,
            r.criterion
        );
    } else {
        assert_eq!(r.status, Status::MaxIterations, "{kind:?} {knee}");
    }
    // Every iterate of every start, and each start point, had its derivative pass.
    let iterates: usize = r.starts.iter().map(|s| s.iterations + 1).sum();
    assert!(
        r.derivative_evaluations >= iterates,
        "{} derivative passes for {iterates} iterates",
        r.derivative_evaluations
    );
    // The start's summary describes the returned point (its best one if not converged).
    let kept = &r.starts[r.kept_start];
    assert!((kept.criterion - r.criterion).abs() <= 1e-9 * r.criterion);
    assert!(kept.max_violation <= 1e-6);
    assert!(
        r.feasible && r.record.max_violation <= 1e-6,
        "{kind:?} {knee}: {}",
        r.record.max_violation
    );
    // Much cheaper than the start.
    let start = g
        .evaluate(&initial_guess(&g).unwrap(), false)
        .unwrap()
        .criterion;
    assert!(r.criterion < start, "{} vs start {start}", r.criterion);
    // The chart reproduces the optimum; so do the public parameters, unless a knee ends
    // just beyond its flexion of maximum reach, which they read as the smaller flexion
    // of the same leg length (SPEC §9): then only that chart entry differs, mirrored.
    let prob = GaitProblem::new(g.clone()).unwrap();
    // The returned point is at least as good as every feasible iterate of the kept run
    // (better when a non-converged run's last iterate was projected onto the constraints).
    let cw = |it: &fbknee_core::optim::IterationRecord| it.objective * prob.criterion_scale();
    let best_feasible_cw = |log: &[fbknee_core::optim::IterationRecord]| {
        log.iter()
            .filter(|it| it.max_violation <= 1e-6)
            .map(cw)
            .fold(f64::INFINITY, f64::min)
    };
    let best_logged = best_feasible_cw(&r.log);
    // (A converged run returns its last iterate, which the filter may have reached by
    // trading an increase of C_W within the tolerances for a lower violation.)
    let slack = if r.status == Status::Converged {
        1e-6
    } else {
        1e-9
    };
    assert!(
        r.criterion <= best_logged * (1.0 + slack),
        "{kind:?} {knee}: {} vs best feasible iterate {best_logged}",
        r.criterion
    );
    // One record per pass of the SQP (a failed line search adds a record at the same
    // iteration), the last at the run's iteration count (or one below it when the run
    // stopped on a stalled step, whose end point has no record).
    assert!(r.log.windows(2).all(|w| w[0].iteration <= w[1].iteration));
    let last_logged = r.log.last().unwrap().iteration;
    assert!(last_logged == r.iterations || last_logged + 1 == r.iterations);
    // A restart from the projected last iterate continues the log from its iteration on.
    let main_end = match r.restart_iteration {
        Some(k) => r.log.iter().position(|it| it.iteration == k).unwrap(),
        None => r.log.len(),
    };
    let main_log = &r.log[..main_end];
    let best_main = best_feasible_cw(main_log);
    let last = main_log.last().unwrap();
    let last_cw = cw(last);
    let projected = r.restart_iteration.is_some()
        || (r.status != Status::Converged
            && last.max_violation > 1e-6
            && last.max_violation <= 1e-2
            && last_cw < best_main);
    if projected {
        // the nearly feasible last iterate was projected: a feasible point near its C_W
        assert!(last.max_violation > 1e-6 && last.max_violation <= 1e-2);
        assert!(
            r.criterion < best_main && r.criterion <= 1.05 * last_cw,
            "{kind:?} {knee}: {} (last iterate {last_cw} at {:.1e}, best feasible {best_main})",
            r.criterion,
            last.max_violation
        );
    }
    if let Some(k) = r.restart_iteration {
        // The restart from the projected point (one iteration after the main run's
        // count) was kept: it converged no worse, or returned a lower feasible point.
        assert!(k == last.iteration + 1 || k == last.iteration + 2);
        let start = &r.log[main_end];
        let start_cw = cw(start);
        assert!(start.max_violation <= 1e-6 && start_cw < best_main);
        assert!(
            (r.status == Status::Converged && r.criterion <= start_cw * (1.0 + 1e-6))
                || r.criterion < start_cw,
            "{kind:?} {knee}: restart ended at {} ({:?}) from {start_cw}",
            r.criterion,
            r.status
        );
    }
    // No cliff next to the optimum: along every chart variable, the constraints 1e-4 away
    // follow their finite-difference Jacobian (a discontinuity of the evaluation, like the
    // rear foot chart's old jump to its other solution, would leave residuals of 1e4).
    let y = prob.to_scaled(&r.chart);
    let mut d = Derivatives::new(prob.n(), 0, prob.n_ineq());
    prob.derivatives(&y, &mut d).unwrap();
    let mut v0 = Values::new(0, prob.n_ineq());
    prob.evaluate(&y, &mut v0).unwrap();
    let mut v = Values::new(0, prob.n_ineq());
    let mut probed = 0;
    for j in 0..prob.n() {
        for s in [-1e-4, 1e-4] {
            let t = s * y[j].abs().max(1.0);
            let mut yt = y.clone();
            yt[j] += t;
            if prob.evaluate(&yt, &mut v).is_err() {
                continue;
            }
            probed += 1;
            let worst = (0..prob.n_ineq())
                .map(|i| (v.ineq[i] - v0.ineq[i] - t * d.jac_ineq[(i, j)]).abs())
                .fold(0.0, f64::max);
            assert!(
                worst < 1e-2,
                "{kind:?} {knee}: a step of {t:e} in {} leaves a residual {worst:e}",
                prob.chart_names()[j]
            );
        }
    }
    assert!(
        probed >= prob.n(),
        "{kind:?} {knee}: only {probed} probes evaluated"
    );
    let ec = prob.evaluate_chart(&r.chart, false).unwrap();
    assert!((ec.criterion - r.criterion).abs() < 1e-9 * r.criterion);
    let e = g.evaluate(&r.params, false).unwrap();
    let same = (e.criterion - r.criterion).abs() < 1e-6 * r.criterion;
    assert_eq!(
        same, r.params_reproduce,
        "{} vs {}",
        e.criterion, r.criterion
    );
    if !same {
        let (ts, _) = g.leg().max_reach();
        let z2 = prob.chart_from_params(&r.params).unwrap();
        let mut differ = 0;
        for (i, (a, b)) in r.chart.iter().zip(&z2).enumerate() {
            if (a - b).abs() > 1e-9 {
                differ += 1;
                let name = prob.chart_names()[i];
                assert!(
                    name.starts_with("theta") && *a > ts && *b < ts,
                    "{name}: {a} vs {b}"
                );
            }
        }
        assert!(differ >= 1);
    }
    r
}

#[test]
fn gait1_crossed_converges_feasible() {
    run(GaitKind::One, KneeKind::Crossed, true);
}

#[test]
fn gait1_revolute_converges_feasible() {
    run(GaitKind::One, KneeKind::Revolute, true);
}

#[test]
fn gait2_crossed_converges_feasible() {
    run(GaitKind::Two, KneeKind::Crossed, true);
}

#[test]
fn gait2_crossed_at_rest_heel_strike_converges_to_a_gait_feasible_for_the_impact_rows() {
    // run.heel_strike = at_rest: the landing heel's velocity is held at zero instead of
    // SPEC §10's seven impulse rows (docs/MODEL.md). Its optimum must be a feasible gait of
    // the impact formulation too (at v = 0 every impulse vanishes), at the same C_W.
    let mut model = Model::with_knee(KneeKind::Crossed);
    model.run.heel_strike = HeelStrike::AtRest;
    let r = run_model(&model, GaitKind::Two, true);
    let g_rest = Gait::new(&model, GaitKind::Two, kmh_to_mps(2.2)).unwrap();
    let impact = crossed_gait2_on_spec_rows();
    let p_rest = GaitProblem::new(g_rest).unwrap();
    let p_imp = GaitProblem::new(impact).unwrap();
    assert_eq!(p_imp.n_ineq(), p_rest.n_ineq() + 3);
    let (e, worst) = worst_at(&p_imp, &r.chart);
    assert!(
        worst <= 1e-6,
        "impact rows at the at-rest optimum: {worst:e}"
    );
    assert!((e.criterion - r.criterion).abs() <= 1e-12 * r.criterion);
    // the landing heel is at rest: the impulses of the heel strike vanish
    let heel = r.record.impacts.iter().find(|i| i.name == "heel").unwrap();
    for c in &heel.impact.contacts {
        assert!(c.impulse.iter().all(|v| v.abs() <= 1e-4), "{:?}", c.impulse);
    }
}

/// The evaluation of `chart` on `prob` and its largest constraint value.
fn worst_at(prob: &GaitProblem, chart: &[f64]) -> (fbknee_core::gait::GaitEvaluation, f64) {
    let e = prob.evaluate_chart(chart, false).unwrap();
    let worst = e
        .constraints
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    (e, worst)
}

/// Gait 2, crossed knees, 2.2 km/h, with SPEC's heel-strike rows (the default model).
fn crossed_gait2_on_spec_rows() -> Gait {
    let g = Gait::new(
        &Model::with_knee(KneeKind::Crossed),
        GaitKind::Two,
        kmh_to_mps(2.2),
    )
    .unwrap();
    assert_eq!(g.biped().model().run.heel_strike, HeelStrike::Impact);
    g
}

#[test]
fn gait2_at_rest_first_keeps_the_at_rest_optimum_judged_on_the_impact_rows() {
    // OptimizeSettings::at_rest_first (the default) on SPEC's rows: the at-rest run, then its
    // optimum judged on the impact rows. At 2.2 km/h (crossed) the impact rows admit only
    // a landing at rest there, so the at-rest optimum is kept, unchanged, and every number
    // of the record is the impact rows'.
    let impact = crossed_gait2_on_spec_rows();
    // (at the samples only: the refinement's re-solve is a run of its own)
    let settings = OptimizeSettings {
        refine: false,
        ..OptimizeSettings::default()
    };
    assert!(settings.at_rest_first);
    let r = optimize(&impact, None, &settings).unwrap();
    assert_eq!(r.at_rest_first, Some(AtRestFirst::Certified));
    assert!(r.success && r.feasible, "{:?}", r.status);
    let rest = impact.with_heel_strike(HeelStrike::AtRest).unwrap();
    let direct = optimize(&rest, None, &settings).unwrap();
    assert_eq!(direct.at_rest_first, None);
    assert_eq!(r.chart, direct.chart);
    assert_eq!(r.iterations, direct.iterations);
    assert!((r.criterion - direct.criterion).abs() <= 1e-9 * direct.criterion);
    // the record is the impact rows': their names, their values, all satisfied
    let names = impact.constraint_names(&r.params).unwrap();
    let p_imp = GaitProblem::new(impact.clone()).unwrap();
    assert_eq!(names.len(), p_imp.n_ineq());
    assert!(names
        .iter()
        .any(|c| c.name == "heel_impact.flat1_friction+"));
    assert!(!names
        .iter()
        .any(|c| c.name.starts_with("heel_impact.heel2_v")));
    let (_, worst) = worst_at(&p_imp, &r.chart);
    assert!(
        worst <= 1e-6 && r.record.max_violation == worst,
        "{worst:e}"
    );
    let cone = r.record.heel_strike_cone.as_ref().unwrap();
    assert!(
        cone.only_at_rest && cone.largest_gap_deg < 180.0,
        "{cone:?}"
    );
    // gait 1 and the at-rest model ignore the setting
    let g1 = Gait::new(&Model::default(), GaitKind::One, kmh_to_mps(2.2)).unwrap();
    assert_eq!(optimize(&g1, None, &settings).unwrap().at_rest_first, None);
}

#[test]
fn gait2_at_rest_first_continues_on_the_impact_rows_from_a_point_they_reject() {
    // One iteration leaves the at-rest run short of a landing at rest: its point violates
    // the impact rows, and the result is the impact SQP continued from it.
    let impact = crossed_gait2_on_spec_rows();
    let mut settings = OptimizeSettings::default();
    settings.sqp.max_iterations = 1;
    let r = optimize(&impact, None, &settings).unwrap();
    assert_eq!(r.at_rest_first, Some(AtRestFirst::Continued));
    let plain = OptimizeSettings {
        at_rest_first: false,
        ..settings.clone()
    };
    let rest = impact.with_heel_strike(HeelStrike::AtRest).unwrap();
    let at_rest = optimize(&rest, None, &plain).unwrap();
    let (_, worst) = worst_at(&GaitProblem::new(impact.clone()).unwrap(), &at_rest.chart);
    assert!(worst > 1e-6, "{worst:e}");
    let cont = optimize_chart(&impact, &at_rest.chart, &plain).unwrap();
    assert_eq!(r.chart, cont.chart);
    assert_eq!(r.criterion, cont.criterion);
    assert_eq!(r.evaluations, at_rest.evaluations + cont.evaluations);
    assert_eq!(
        r.derivative_evaluations,
        at_rest.derivative_evaluations + cont.derivative_evaluations
    );
}

#[test]
fn gait2_revolute_ends_feasible() {
    // One start from the built-in point crawls: the filter trades violations swinging over
    // 1e-4..3e-2 at the rear toe's friction rows for progress in C_W (docs/MODEL.md). It
    // has ended after all 300 iterations (then projected and restarted, converging at
    // 157.93) and, since the QP working set at 0.0002 and the Newton leg inverse kinematics
    // moved its path, converged after 291 at 158.50; `run` checks whichever way it ends.
    run(GaitKind::Two, KneeKind::Revolute, false);
}

#[test]
fn nlp_finite_differences_agree_with_a_five_point_stencil() {
    for kind in [GaitKind::One, GaitKind::Two] {
        let g = Gait::new(&Model::default(), kind, kmh_to_mps(2.2)).unwrap();
        let prob = GaitProblem::new(g).unwrap();
        let z = prob
            .chart_from_params(&initial_guess(prob.gait()).unwrap())
            .unwrap();
        let y0 = prob.to_scaled(&z);
        // The start and deterministic random points around it.
        let mut seed = 0x1234_5678_9abc_def0u64;
        let mut checked = 0;
        for trial in 0..4 {
            let y: Vec<f64> = y0
                .iter()
                .map(|v| {
                    seed ^= seed << 13;
                    seed ^= seed >> 7;
                    seed ^= seed << 17;
                    let r = (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                    if trial == 0 {
                        *v
                    } else {
                        v + 0.1 * r
                    }
                })
                .collect();
            if check_point(&prob, &y) {
                checked += 1;
            }
        }
        assert!(
            checked >= 3,
            "{kind:?}: only {checked} points could be evaluated"
        );
    }
}

/// Compares the NLP's derivatives with a 5-point stencil at `y`; false if `y` cannot be
/// evaluated (a random point may not assemble).
fn check_point(prob: &GaitProblem, y: &[f64]) -> bool {
    let mut v = Values::new(0, prob.n_ineq());
    let h = 1e-4;
    let mut d = Derivatives::new(prob.n(), 0, prob.n_ineq());
    if prob.derivatives(y, &mut d).is_err() {
        return false;
    }
    for j in [0, 2, 5, prob.n() - 1] {
        let mut f = [0.0; 4];
        let mut c = vec![vec![0.0; prob.n_ineq()]; 4];
        for (s, k) in [(-2.0, 0), (-1.0, 1), (1.0, 2), (2.0, 3)] {
            let mut yy = y.to_vec();
            yy[j] += s * h;
            if prob.evaluate(&yy, &mut v).is_err() {
                return false;
            }
            f[k] = v.f;
            c[k] = v.ineq.iter().copied().collect();
        }
        let stencil = |a: [f64; 4]| (a[0] - 8.0 * a[1] + 8.0 * a[2] - a[3]) / (12.0 * h);
        let gf = stencil(f);
        assert!(
            (gf - d.grad[j]).abs() <= 1e-4 * (1.0 + gf.abs()),
            "grad[{j}] {gf} vs {}",
            d.grad[j]
        );
        for i in (0..prob.n_ineq()).step_by(37) {
            let gc = stencil([c[0][i], c[1][i], c[2][i], c[3][i]]);
            assert!(
                (gc - d.jac_ineq[(i, j)]).abs() <= 1e-4 * (1.0 + gc.abs()),
                "J[{i},{j}] {gc} vs {}",
                d.jac_ineq[(i, j)]
            );
        }
    }
    true
}

/// The multistart runs its starts in parallel: the result is the same on one thread as on
/// two (each start's arithmetic does not depend on the thread; starts compare in order).
#[test]
fn multistart_is_deterministic_whatever_the_thread_count() {
    let g = Gait::new(&Model::default(), GaitKind::One, kmh_to_mps(2.2)).unwrap();
    let s = OptimizeSettings {
        starts: 3,
        ..OptimizeSettings::default()
    };
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| optimize(&g, None, &s).unwrap())
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.chart, b.chart);
    assert_eq!(a.kept_start, b.kept_start);
    assert_eq!(a.starts, b.starts);
    assert_eq!(a.evaluations, b.evaluations);
    assert_eq!(a.derivative_evaluations, b.derivative_evaluations);
    assert_eq!(a.starts.len(), 3);
}

#[test]
fn an_interrupt_stops_every_start_with_its_best_point() {
    use fbknee_core::gait::optimize::optimize_interruptible;
    use fbknee_core::interrupt::Interrupt;
    let g = Gait::new(&Model::default(), GaitKind::One, kmh_to_mps(2.2)).unwrap();
    let s = OptimizeSettings {
        starts: 3,
        ..OptimizeSettings::default()
    };
    // Requested before the start: every start stops at its start point.
    let stop = Interrupt::new();
    stop.request();
    let r = optimize_interruptible(&g, None, &s, Some(&stop)).unwrap();
    assert_eq!(r.status, Status::Interrupted);
    assert!(!r.success);
    assert!(r
        .starts
        .iter()
        .all(|st| st.status == Status::Interrupted && st.iterations == 0));
    assert!(r.criterion.is_finite() && r.params.len() == g.n_params());
    // A flag never requested changes nothing.
    let full = optimize_interruptible(&g, None, &s, Some(&Interrupt::new())).unwrap();
    assert_eq!(full.status, Status::Converged);
    assert_eq!(full.chart, optimize(&g, None, &s).unwrap().chart);
}

/// The refinement between the samples (OptimizeSettings::refine, the default): where the
/// samples-only optimum violates the grid 4 times finer, the returned optimum holds there,
/// at a C_W within 0.5 % of the samples-only one; its record is the plain gait's (rows at
/// the samples only), proves its physics and re-evaluates to itself.
#[test]
fn refinement_holds_between_the_samples() {
    for (kind, knee) in [
        (GaitKind::One, KneeKind::Crossed),
        (GaitKind::One, KneeKind::Revolute),
        (GaitKind::Two, KneeKind::Revolute),
    ] {
        let g = Gait::new(&Model::with_knee(knee), kind, kmh_to_mps(2.2)).unwrap();
        let plain = OptimizeSettings {
            refine: false,
            ..OptimizeSettings::default()
        };
        let a = optimize(&g, None, &plain).unwrap();
        assert!(
            a.feasible && a.record.max_violation_fine > 1e-6,
            "{kind:?} {knee}: nothing to refine"
        );
        assert!(a.refinement.is_none());
        let r = optimize(&g, None, &OptimizeSettings::default()).unwrap();
        let f = r.refinement.as_ref().expect("refined");
        println!("{kind:?} {knee}: {f:?}");
        assert!(
            f.holds && r.feasible && r.physical,
            "{kind:?} {knee}: {f:?}"
        );
        assert!(r.record.max_violation_fine <= 1e-6);
        assert_eq!(f.criterion_before.to_bits(), a.criterion.to_bits());
        assert_eq!(f.criterion_after.to_bits(), r.criterion.to_bits());
        assert!(f.rounds >= 1 && f.points_added[0] + f.points_added[1] >= 1 && f.rows_added > 0);
        // at most 0.5 % dearer (a re-solve from a start that had not converged may end
        // lower: gait 2 revolute's one start, 172.9 -> 158.5)
        assert!(
            r.criterion <= (1.0 + 5e-3) * a.criterion,
            "{kind:?} {knee}: {} vs {}",
            r.criterion,
            a.criterion
        );
        // the record is the plain gait's at the returned chart
        assert_eq!(r.record.constraints.len(), a.record.constraints.len());
        let p = fbknee_core::gait::problem::GaitProblem::new(g.clone()).unwrap();
        let again = p.evaluate_chart(&r.chart, true).unwrap();
        assert_eq!(again.criterion.to_bits(), r.criterion.to_bits());
        assert_eq!(again.constraints, r.record.constraints);
        // and the multistart's account is the original run's
        assert_eq!(r.starts, a.starts);
    }
}
