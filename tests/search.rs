//! The basin-aware multistart (`gait::search`): bit-for-bit the same on 1 and 2 threads,
//! a basin table whose counts add up and whose best basin is the result, C_W no higher
//! than one default start on gait 1 (crossed and open, 2.2 km/h), typed refusals of bad
//! settings and pools. Small settings keep each test to a few seconds.

use fbknee_core::gait::optimize::{optimize, OptimizeSettings};
use fbknee_core::gait::search::{
    search, search_with_charts, SearchResult, SearchSettings, StartOrigin, StartOutcome,
};
use fbknee_core::gait::{kmh_to_mps, Gait, GaitKind};
use fbknee_core::{Error, KneeKind, Model};

fn gait1(knee: KneeKind) -> Gait {
    Gait::new(&Model::with_knee(knee), GaitKind::One, kmh_to_mps(2.2)).unwrap()
}

/// A small search: the branch starts, one longer step, 8 design points of which 1 is kept,
/// a probe of 8 iterations.
fn small() -> SearchSettings {
    SearchSettings {
        step_factors: vec![1.15],
        design_points: 8,
        design_keep: 1,
        probe_iterations: 8,
        ..SearchSettings::default()
    }
}

fn on_threads(n: usize, f: impl FnOnce() -> SearchResult + Send) -> SearchResult {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .unwrap()
        .install(f)
}

/// The basin table adds up: every finished start is in exactly one basin, the counts sum
/// to the finished starts, the best basin is the result, the certificate agrees.
fn check_table(r: &SearchResult) {
    let c = &r.certificate;
    assert_eq!(c.starts_run, r.starts.len());
    assert_eq!(
        c.starts_run,
        c.starts_finished + c.starts_cut + c.starts_failed + c.starts_unphysical
    );
    // every basin proves its physics (unless no start did)
    if c.starts_finished > 0 {
        assert!(r.basins.iter().all(|b| b.physical), "an unphysical basin");
    }
    assert_eq!(c.distinct_optima, r.basins.len());
    let reached: usize = r.basins.iter().map(|b| b.reached).sum();
    assert_eq!(
        reached, c.starts_finished,
        "basin counts vs finished starts"
    );
    for (bi, b) in r.basins.iter().enumerate() {
        assert_eq!(b.members.len(), b.reached);
        assert!(b.members.contains(&b.best_start));
        for &m in &b.members {
            assert_eq!(r.starts[m].basin, Some(bi));
            assert_eq!(r.starts[m].outcome, StartOutcome::Finished);
            // the basin's values are its best member's
            assert!(!r.starts[m].feasible || r.starts[m].criterion >= b.criterion);
        }
        assert_eq!(b.branches.len(), r.flexion_names.len());
    }
    for s in &r.starts {
        assert_eq!(s.basin.is_some(), s.outcome == StartOutcome::Finished);
    }
    // the built-in start is never cut
    assert_ne!(r.starts[0].outcome, StartOutcome::Cut);
    let best = &r.basins[0];
    assert_eq!(best.best_start, r.best_start);
    match best.refined_criterion {
        // refined between the samples: the result is that refined optimum
        Some(c) => {
            assert_eq!(c.to_bits(), r.best.criterion.to_bits());
            let f = r
                .best
                .refinement
                .as_ref()
                .expect("the refinement's account");
            assert_eq!(f.criterion_before.to_bits(), best.criterion.to_bits());
            assert_eq!(f.criterion_after.to_bits(), c.to_bits());
        }
        None => {
            assert_eq!(best.criterion.to_bits(), r.best.criterion.to_bits());
            assert_eq!(best.chart, r.best.chart);
        }
    }
    // the result proves its physics, and holds between the samples when it is feasible
    assert!(r.best.record.is_physical());
    if r.best.feasible {
        assert!(
            r.best.record.max_violation_fine <= 1e-6,
            "{:?}",
            r.best.refinement
        );
    }
    assert_eq!(c.best_reached, best.reached);
    assert_eq!(c.best_reached_once, best.reached == 1);
    // no finished feasible start is below the best
    if r.best.feasible {
        for s in r
            .starts
            .iter()
            .filter(|s| s.outcome == StartOutcome::Finished)
        {
            // (against the best basin's samples-only C_W: refinement raises the result's)
            assert!(!s.feasible || s.criterion >= best.criterion, "{s:?}");
        }
    }
    // the table prints a header and one line per basin
    assert_eq!(r.basin_table().lines().count(), 1 + r.basins.len());
}

#[test]
fn search_is_independent_of_the_thread_count() {
    let g = gait1(KneeKind::Crossed);
    let s = small();
    let a = on_threads(1, || search(&g, &s, &[]).unwrap());
    let b = on_threads(2, || search(&g, &s, &[]).unwrap());
    assert_eq!(a.best.criterion.to_bits(), b.best.criterion.to_bits());
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.best.chart), bits(&b.best.chart));
    assert_eq!(a.best.log, b.best.log);
    assert_eq!(a.best_start, b.best_start);
    assert_eq!(a.certificate, b.certificate);
    assert_eq!(a.evaluations, b.evaluations);
    // every start and basin, numbers by their bits (JSON keeps every digit)
    assert_eq!(
        serde_json::to_string(&a.starts).unwrap(),
        serde_json::to_string(&b.starts).unwrap()
    );
    assert_eq!(
        serde_json::to_string(&a.basins).unwrap(),
        serde_json::to_string(&b.basins).unwrap()
    );
    check_table(&a);
}

#[test]
fn basin_table_adds_up_with_the_cut_on() {
    // a zero margin cuts every feasible probe above the best one
    let s = SearchSettings {
        cut_margin: 0.0,
        ..small()
    };
    let r = search(&gait1(KneeKind::Open), &s, &[]).unwrap();
    check_table(&r);
    for st in r.starts.iter().filter(|s| s.outcome == StartOutcome::Cut) {
        assert!(st.feasible && st.basin.is_none(), "{st:?}");
    }
}

/// The search reaches C_W no higher than one default start (its start 0 is that start,
/// run whole as `optimize` runs it).
fn no_worse_than_one_start(knee: KneeKind) {
    let g = gait1(knee);
    let refined = optimize(&g, None, &OptimizeSettings::default()).unwrap();
    let one = optimize(
        &g,
        None,
        &OptimizeSettings {
            refine: false,
            ..OptimizeSettings::default()
        },
    )
    .unwrap();
    let r = search(&g, &small(), &[]).unwrap();
    check_table(&r);
    println!(
        "gait 1 {knee} 2.2 km/h: one start {:.4}, search {:.4} ({} basins)\n{}",
        one.criterion,
        r.best.criterion,
        r.basins.len(),
        r.basin_table()
    );
    assert!(r.best.feasible);
    // start 0 is the one default start, bit for bit
    assert_eq!(r.starts[0].criterion.to_bits(), one.criterion.to_bits());
    // at the samples (the basins), and both refined between them
    assert!(
        r.basins[0].criterion <= one.criterion,
        "{knee}: search {} vs one start {}",
        r.basins[0].criterion,
        one.criterion
    );
    assert!(
        r.best.criterion <= refined.criterion * (1.0 + 1e-6),
        "{knee}: refined search {} vs refined start {}",
        r.best.criterion,
        refined.criterion
    );
}

#[test]
fn search_no_worse_than_one_start_gait1_crossed() {
    no_worse_than_one_start(KneeKind::Crossed);
}

#[test]
fn search_no_worse_than_one_start_gait1_open() {
    no_worse_than_one_start(KneeKind::Open);
}

/// Gait 1, open knee, 2.2 km/h: the revolute knee's optimum as a chart start reaches a
/// basin well below the one every start of the open knee's own reaches (docs/SEARCH.md:
/// 67.37 against 77.28), and the certificate warns that one start found it.
#[test]
fn a_chart_pool_reaches_the_lower_open_knee_basin() {
    let open = gait1(KneeKind::Open);
    let one = optimize(&open, None, &OptimizeSettings::default()).unwrap();
    let rev = optimize(
        &gait1(KneeKind::Revolute),
        None,
        &OptimizeSettings::default(),
    )
    .unwrap();
    // Without the sibling starts, which would reach it too.
    let no_siblings = SearchSettings {
        siblings: false,
        ..small()
    };
    let r = search_with_charts(&open, &no_siblings, &[], &[rev.chart]).unwrap();
    check_table(&r);
    println!("{}", r.basin_table());
    assert!(r.best.feasible);
    assert!(
        r.best.criterion < 0.95 * one.criterion,
        "search {} vs one start {}",
        r.best.criterion,
        one.criterion
    );
    assert_eq!(r.starts[r.best_start].origin, StartOrigin::PoolChart(0));
    assert!(r.basins.len() >= 2);
}

#[test]
fn the_default_search_reaches_the_lower_open_knee_basin_from_a_sibling_knee() {
    // No pool: the revolute knee's optimum comes from the search's sibling starts.
    let open = gait1(KneeKind::Open);
    let one = optimize(&open, None, &OptimizeSettings::default()).unwrap();
    let r = search(&open, &small(), &[]).unwrap();
    check_table(&r);
    assert!(r.best.feasible);
    assert!(
        r.best.criterion < 0.95 * one.criterion,
        "search {} vs one start {}",
        r.best.criterion,
        one.criterion
    );
    assert!(
        matches!(&r.starts[r.best_start].origin, StartOrigin::Sibling(n) if n.starts_with("revolute")),
        "{:?}",
        r.starts[r.best_start].origin
    );
    assert!(r
        .starts
        .iter()
        .any(|s| s.origin == StartOrigin::Sibling("crossed / shin_b".into())));
    // Without the siblings the same search stays in the upper basin.
    let alone = search(
        &open,
        &SearchSettings {
            siblings: false,
            ..small()
        },
        &[],
    )
    .unwrap();
    assert!(alone.best.criterion > 0.99 * one.criterion);
    assert!(!alone
        .starts
        .iter()
        .any(|s| matches!(s.origin, StartOrigin::Sibling(_))));
}

#[test]
fn bad_settings_and_pools_are_refused() {
    let g = gait1(KneeKind::Revolute);
    let bad = |s: SearchSettings, pool: &[Vec<f64>]| {
        let e = search(&g, &s, pool).unwrap_err();
        assert!(matches!(e, Error::InvalidParameter { .. }), "{e}");
    };
    bad(
        SearchSettings {
            probe_iterations: 0,
            ..small()
        },
        &[],
    );
    bad(
        SearchSettings {
            design_keep: 9,
            ..small()
        },
        &[],
    );
    bad(
        SearchSettings {
            step_factors: vec![f64::NAN],
            ..small()
        },
        &[],
    );
    bad(
        SearchSettings {
            t_ds: vec![0.001],
            ..small()
        },
        &[],
    );
    bad(
        SearchSettings {
            cut_margin: -1.0,
            ..small()
        },
        &[],
    );
    bad(small(), &[vec![0.0; 3]]);
    bad(small(), &[vec![f64::INFINITY; g.n_params()]]);
    let e = search_with_charts(&g, &small(), &[], &[vec![0.0; 2]]).unwrap_err();
    assert!(matches!(e, Error::InvalidParameter { .. }), "{e}");
}
