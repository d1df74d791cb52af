//! Speed sweeps: the rows do not depend on the number of threads (bitwise), come sorted
//! with every case once, warm starts chain along a series, done cases are skipped and
//! reproduce the same continuation; the speed-range parser (inclusive stop, no drift,
//! refusals) and the spec's validation.

use std::sync::Mutex;

use fbknee_core::gait::optimize::OptimizeSettings;
use fbknee_core::gait::GaitKind;
use fbknee_core::sweep::{
    parse_speeds, run_sweep, useful_threads, SweepRow, SweepSpec, DEFAULT_SHARE_ROUNDS,
};
use fbknee_core::{KneeKind, Model};

fn spec() -> SweepSpec {
    SweepSpec {
        gaits: vec![GaitKind::One],
        // Deliberately not in sorted order: rows must come sorted anyway.
        knees: vec![KneeKind::Revolute, KneeKind::Crossed],
        speeds_kmh: parse_speeds("2.0:2.4:0.2km/h").unwrap(),
        model: Model::default(),
        settings: OptimizeSettings::default(),
        starts_gait2: None,
        warm_start: true,
        // The series alone here; the sharing pass has tests of its own below.
        share_basins: false,
        share_rounds: DEFAULT_SHARE_ROUNDS,
        search: false,
    }
}

/// Everything of a row but its wall time, as bits.
fn bits(r: &SweepRow) -> (String, Vec<u64>, Vec<u64>) {
    let head = format!(
        "{:?} {:?} {:?} {} {} {} {} {:?} {} {}",
        r.gait,
        r.knee,
        r.status,
        r.success,
        r.feasible,
        r.iterations,
        r.warm,
        r.error,
        r.origin,
        r.round
    );
    let nums = [
        r.speed_kmh,
        r.criterion,
        r.criterion_ds,
        r.criterion_ss,
        r.step_length,
        r.duration,
        r.duration_ds,
        r.max_violation,
    ];
    let mut p: Vec<u64> = r.params.iter().map(|v| v.to_bits()).collect();
    p.extend(r.chart.iter().flatten().map(|v| v.to_bits()));
    (head, nums.iter().map(|v| v.to_bits()).collect(), p)
}

fn run(spec: &SweepSpec, jobs: usize, done: &[SweepRow]) -> (Vec<SweepRow>, Vec<SweepRow>) {
    let seen = Mutex::new(Vec::new());
    let rows = run_sweep(spec, jobs, done, |r| seen.lock().unwrap().push(r.clone())).unwrap();
    (rows, seen.into_inner().unwrap())
}

#[test]
fn rows_are_bitwise_identical_whatever_the_number_of_threads() {
    let s = spec();
    let (one, seen1) = run(&s, 1, &[]);
    let (two, seen2) = run(&s, 2, &[]);
    for r in &one {
        println!(
            "gait {} {:>8} {:.1} km/h {:>10} C_W {:>9.4} d {:.4} it {:>3} warm {} {:.2} s",
            r.gait.number(),
            r.knee,
            r.speed_kmh,
            r.status,
            r.criterion,
            r.step_length,
            r.iterations,
            r.warm,
            r.elapsed_s
        );
    }
    assert_eq!(one.len(), 6);
    assert_eq!(seen1.len(), 6);
    assert_eq!(seen2.len(), 6);
    for (a, b) in one.iter().zip(&two) {
        assert_eq!(
            bits(a),
            bits(b),
            "{} {} {}",
            a.gait.number(),
            a.knee,
            a.speed_kmh
        );
    }
    // Sorted by (gait, knee in KneeKind::ALL order, speed); every case once.
    let order: Vec<(KneeKind, f64)> = one.iter().map(|r| (r.knee, r.speed_kmh)).collect();
    let expected: Vec<(KneeKind, f64)> = [KneeKind::Crossed, KneeKind::Revolute]
        .into_iter()
        .flat_map(|k| [2.0, 2.2, 2.4].map(|v| (k, v)))
        .collect();
    assert_eq!(order, expected);
    // Every row reaches the callback once, whatever the order.
    let mut cb: Vec<_> = seen2.iter().map(bits).collect();
    cb.sort();
    let mut all: Vec<_> = two.iter().map(bits).collect();
    all.sort();
    assert_eq!(cb, all);
    // Warm starts: the first speed of a series is cold, a later one warm exactly when
    // the previous speed was feasible.
    for w in one.windows(2) {
        if w[0].knee == w[1].knee {
            assert_eq!(w[1].warm, w[0].feasible, "{} {}", w[1].knee, w[1].speed_kmh);
        } else {
            assert!(!w[1].warm);
        }
    }
    assert!(!one[0].warm);
    assert!(one.iter().all(|r| r.success), "gait 1 converges here");

    // Done rows are not run again (no callback), and a continuation from done rows
    // reproduces the uninterrupted run bit for bit.
    let (again, seen) = run(&s, 2, &one);
    assert!(seen.is_empty());
    assert_eq!(again, one);
    let last_crossed = 2;
    let done: Vec<SweepRow> = one
        .iter()
        .enumerate()
        .filter(|&(i, _)| i != last_crossed)
        .map(|(_, r)| r.clone())
        .collect();
    let (resumed, seen) = run(&s, 2, &done);
    assert_eq!(seen.len(), 1);
    assert_eq!(bits(&seen[0]), bits(&one[last_crossed]));
    assert_eq!(resumed.len(), 6);
    for (a, b) in resumed.iter().zip(&one) {
        assert_eq!(bits(a), bits(b));
    }
}

#[test]
fn rows_round_trip_through_json_lines() {
    // A failed case writes NaN as null and reads back as NaN.
    let case = fbknee_core::sweep::SweepCase {
        gait: GaitKind::Two,
        knee: KneeKind::Open,
        speed_kmh: 2.2,
    };
    let err = fbknee_core::Error::invalid("x", 1.0, "no");
    let row = SweepRow::failed(&case, &err, 0.5);
    let line = serde_json::to_string(&row).unwrap();
    assert!(!line.contains('\n'));
    assert!(
        line.contains("\"gait\":2") && line.contains("\"criterion\":null"),
        "{line}"
    );
    let back: SweepRow = serde_json::from_str(&line).unwrap();
    assert!(back.criterion.is_nan());
    assert_eq!(back.key(), row.key());
    assert_eq!(back.error, row.error);
}

#[test]
fn speed_ranges_include_their_stop_without_drift() {
    let v = parse_speeds("1.0:4.0:0.2km/h").unwrap();
    assert_eq!(v.len(), 16);
    assert_eq!(v.first(), Some(&1.0));
    assert_eq!(v.last(), Some(&4.0));
    for (i, x) in v.iter().enumerate() {
        // The decimal value itself, not an accumulated sum.
        let want: f64 = format!("{:.1}", 1.0 + 0.2 * i as f64).parse().unwrap();
        assert_eq!(*x, want, "{i}");
    }
    assert_eq!(
        parse_speeds("2.0:2.4:0.2km/h").unwrap(),
        vec![2.0, 2.2, 2.4]
    );
    // A long range: 0.1 added a thousand times drifts; START + i STEP does not.
    let v = parse_speeds("0.1:100:0.1 km/h").unwrap();
    assert_eq!(v.len(), 1000);
    assert_eq!(v[999], 100.0);
    assert_eq!(v[699], 70.0);
    let mut acc = 0.1f64;
    for _ in 0..699 {
        acc += 0.1;
    }
    assert_ne!(acc, 70.0, "the naive sum drifts");
    // A stop off the grid: the last grid point before it, never one past it.
    assert_eq!(
        parse_speeds("1.0:1.5:0.2km/h").unwrap(),
        vec![1.0, 1.2, 1.4]
    );
    assert_eq!(
        parse_speeds("1.0:1.55:0.2km/h").unwrap(),
        vec![1.0, 1.2, 1.4]
    );
    assert_eq!(parse_speeds("2.0:2.2:0.3km/h").unwrap(), vec![2.0]);
    assert_eq!(parse_speeds("2.0:2.59:0.3km/h").unwrap(), vec![2.0, 2.3]);
    // A stop on the grid up to round-off is included: (0.3 - 0.1) / 0.1 is
    // 1.9999999999999998 and (0.7 - 0.1) / 0.2 is 2.9999999999999996 in floating point.
    assert_eq!(
        parse_speeds("0.1:0.3:0.1km/h").unwrap(),
        vec![0.1, 0.2, 0.3]
    );
    assert_eq!(
        parse_speeds("0.1:0.7:0.2km/h").unwrap(),
        vec![0.1, 0.3, 0.5, 0.7]
    );
    assert_eq!(parse_speeds("2:2:0.5km/h").unwrap(), vec![2.0]);
    // m/s becomes km/h.
    assert_eq!(
        parse_speeds("0.5:0.7:0.1m/s").unwrap(),
        vec![1.8, 2.16, 2.52]
    );
    // Lists, with one trailing unit or one per element.
    assert_eq!(parse_speeds("2.2,1.8,3km/h").unwrap(), vec![2.2, 1.8, 3.0]);
    assert_eq!(parse_speeds("2km/h, 0.5m/s").unwrap(), vec![2.0, 1.8]);
    assert_eq!(parse_speeds(" 2.2 km/h ").unwrap(), vec![2.2]);
}

#[test]
fn bare_speeds_take_a_unit_only_when_it_is_unambiguous() {
    // Every element with a unit has the same: the bare ones take it, wherever they are.
    assert_eq!(parse_speeds("2.0,2.2km/h").unwrap(), vec![2.0, 2.2]);
    assert_eq!(parse_speeds("2.0km/h,2.2").unwrap(), vec![2.0, 2.2]);
    assert_eq!(
        parse_speeds("0.5,0.6m/s,0.7m/s").unwrap(),
        vec![1.8, 2.16, 2.52]
    );
    // Mixed units: each element keeps its own, and a bare one is an error.
    assert_eq!(
        parse_speeds("2.0km/h,0.5m/s,3km/h").unwrap(),
        vec![2.0, 1.8, 3.0]
    );
    for mixed in ["2.0,2.2km/h,3m/s", "2.0km/h,2.2,3m/s", "1m/s,2km/h,3"] {
        let msg = parse_speeds(mixed).unwrap_err().to_string();
        assert!(msg.contains("give every speed its unit"), "{mixed}: {msg}");
    }
    // An unknown unit is named, in a list or a range, as `--speed` names it.
    for (bad, unit) in [
        ("2:3:0.1mph", "mph"),
        ("2.2mph", "mph"),
        ("2.0,2.2 mph", "mph"),
        ("2.2kmh", "kmh"),
        ("2.2km/s", "km/s"),
        ("1:2:0.5km/s", "km/s"),
        ("2.0km/h,2.2ft/s", "ft/s"),
    ] {
        let msg = parse_speeds(bad).unwrap_err().to_string();
        assert!(
            msg.contains(&format!("unknown speed unit `{unit}`")),
            "{bad}: {msg}"
        );
    }
}

#[test]
fn bad_speed_lists_are_refused() {
    for bad in [
        "",
        "1.0:4.0:0.2",
        "2.2",
        "2.2,2.4",
        "1.0:4.0km/h",
        "1:2:3:4km/h",
        "4.0:1.0:0.2km/h",
        "1.0:4.0:0km/h",
        "1.0:4.0:-0.2km/h",
        "0:4.0:0.2km/h",
        "-1:4.0:0.2km/h",
        "1.0:4.0:1e-9km/h",
        "1.0:inf:0.2km/h",
        "nan:4:0.2km/h",
        "1.0::0.2km/h",
        "a:b:ckm/h",
        "2.2mph",
        "2.2kmh",
        "2.2,,2.4km/h",
        "2.2,2.2km/h",
        "0km/h",
        "-2km/h",
        "2.2,fastkm/h",
    ] {
        let e = parse_speeds(bad);
        assert!(e.is_err(), "{bad:?} was accepted: {e:?}");
        let msg = e.unwrap_err().to_string();
        assert!(msg.contains("1.0:4.0:0.2km/h"), "{bad:?}: {msg}");
    }
}

#[test]
fn the_pool_is_never_larger_than_the_work_and_rows_do_not_depend_on_it() {
    let mut s = spec();
    s.speeds_kmh = vec![2.2];
    s.settings.sqp.max_iterations = 3;
    // Two gait-1 series, one start each, 16 finite-difference columns each.
    assert_eq!(useful_threads(&s), 2 * 16);
    let mut g2 = s.clone();
    g2.gaits = vec![GaitKind::One, GaitKind::Two];
    g2.starts_gait2 = Some(4);
    assert_eq!(useful_threads(&g2), 2 * 16 + 2 * 4 * 30);
    // An absurd thread count builds a pool of 32 (quickly) and changes nothing.
    let t0 = std::time::Instant::now();
    let (many, _) = run(&s, 100_000, &[]);
    let elapsed = t0.elapsed().as_secs_f64();
    let (one, _) = run(&s, 1, &[]);
    assert_eq!(many.len(), 2);
    for (a, b) in one.iter().zip(&many) {
        assert_eq!(bits(a), bits(b), "{} {}", a.knee, a.speed_kmh);
    }
    assert!(
        elapsed < 30.0,
        "100000 threads asked for: {elapsed} s (the pool is capped)"
    );
}

#[test]
fn bad_specs_are_refused_before_any_work() {
    let noop = |_: &SweepRow| {};
    let mut s = spec();
    s.gaits.clear();
    assert!(run_sweep(&s, 1, &[], noop).is_err());
    let mut s = spec();
    s.knees.clear();
    assert!(run_sweep(&s, 1, &[], noop).is_err());
    let mut s = spec();
    s.speeds_kmh.clear();
    assert!(run_sweep(&s, 1, &[], noop).is_err());
    let mut s = spec();
    s.knees.push(KneeKind::Crossed);
    assert!(run_sweep(&s, 1, &[], noop).is_err());
    let mut s = spec();
    s.speeds_kmh.push(2.2);
    assert!(run_sweep(&s, 1, &[], noop).is_err());
    let mut s = spec();
    s.speeds_kmh[0] = -1.0;
    assert!(run_sweep(&s, 1, &[], noop).is_err());
    let mut s = spec();
    s.settings.starts = 0;
    assert!(run_sweep(&s, 1, &[], noop).is_err());
    let s = spec();
    assert!(s.validate().is_ok());
    assert!(run_sweep(&s, 0, &[], noop).is_err());
    assert_eq!(s.cases().len(), 6);
}

#[test]
fn an_interrupted_sweep_keeps_only_finished_rows() {
    use fbknee_core::interrupt::Interrupt;
    use fbknee_core::sweep::run_sweep_interruptible;
    let s = spec();
    let (all, _) = run(&s, 2, &[]);
    // Requested before: nothing runs, nothing is reported; the rows of an earlier run
    // (resume) still come back.
    let stop = Interrupt::new();
    stop.request();
    let reported = Mutex::new(0usize);
    let none = run_sweep_interruptible(&s, 2, &[], |_| *reported.lock().unwrap() += 1, Some(&stop))
        .unwrap();
    assert!(none.is_empty() && *reported.lock().unwrap() == 0);
    let kept = &all[..2];
    let resumed = run_sweep_interruptible(&s, 2, kept, |_| {}, Some(&stop)).unwrap();
    assert_eq!(
        resumed.iter().map(bits).collect::<Vec<_>>(),
        kept.iter().map(bits).collect::<Vec<_>>()
    );
    // Requested by the first reported row: that row is kept, each series stops at its
    // next case, and every row that comes back equals the uninterrupted run's.
    let later = Interrupt::new();
    let seen = Mutex::new(Vec::new());
    let part = run_sweep_interruptible(
        &s,
        1,
        &[],
        |r| {
            seen.lock().unwrap().push(bits(r));
            later.request();
        },
        Some(&later),
    )
    .unwrap();
    assert!(!part.is_empty() && part.len() < all.len());
    assert_eq!(
        part.iter().map(bits).collect::<Vec<_>>(),
        *seen.lock().unwrap()
    );
    for r in &part {
        assert!(all.iter().any(|a| bits(a) == bits(r)));
    }
}

// ------------------------------------------------------------------ the sharing pass

/// Gait 1, open and revolute knees at 1.5 and 2.2 km/h: the open knee's lower basins are
/// reached from the revolute knee's optima (docs/SEARCH.md).
fn shared_spec() -> SweepSpec {
    SweepSpec {
        knees: vec![KneeKind::Open, KneeKind::Revolute],
        speeds_kmh: vec![1.5, 2.2],
        share_basins: true,
        ..spec()
    }
}

fn show(rows: &[SweepRow]) {
    for r in rows {
        println!(
            "gait {} {:>8} {:.1} km/h {:>10} C_W {:>9.4} feasible {} round {} origin {:?} {:.2} s",
            r.gait.number(),
            r.knee,
            r.speed_kmh,
            r.status,
            r.criterion,
            r.feasible,
            r.round,
            r.origin,
            r.elapsed_s
        );
    }
}

/// The pass's sweep run once with 1 thread and once with 2 (rows, rows in callback order).
fn shared_runs() -> &'static [(Vec<SweepRow>, Vec<SweepRow>); 2] {
    static RUNS: std::sync::OnceLock<[(Vec<SweepRow>, Vec<SweepRow>); 2]> =
        std::sync::OnceLock::new();
    RUNS.get_or_init(|| {
        let s = shared_spec();
        [run(&s, 1, &[]), run(&s, 2, &[])]
    })
}

fn row(rows: &[SweepRow], knee: KneeKind, speed_kmh: f64) -> &SweepRow {
    rows.iter()
        .find(|r| r.knee == knee && r.speed_kmh == speed_kmh)
        .unwrap()
}

#[test]
fn the_pass_reaches_the_open_knees_lower_basins_whatever_the_threads() {
    let [(one, seen1), (two, seen2)] = shared_runs();
    show(one);
    assert_eq!(
        one.iter().map(bits).collect::<Vec<_>>(),
        two.iter().map(bits).collect::<Vec<_>>()
    );
    // The series' own runs (docs/SEARCH.md: 25.34 and 77.28) are reported first, then
    // the improvements: from the revolute knee's optima, 23.69 and 67.37.
    for seen in [seen1, seen2] {
        assert_eq!(seen.iter().filter(|r| r.round == 0).count(), 4);
        assert!(seen.iter().skip(4).all(|r| r.round > 0));
    }
    let own = |k, v| {
        seen1
            .iter()
            .find(|r| r.knee == k && r.speed_kmh == v && r.round == 0)
            .unwrap()
    };
    for (v, own_cw, shared_cw) in [(1.5, 25.36, 23.69), (2.2, 77.3, 67.37)] {
        let r = row(one, KneeKind::Open, v);
        assert!(r.feasible && r.round >= 1, "{r:?}");
        assert_eq!(r.origin, format!("from revolute {v} km/h"));
        assert!(
            (r.criterion - shared_cw).abs() < 0.05,
            "{v}: {}",
            r.criterion
        );
        let o = own(KneeKind::Open, v);
        assert_eq!(o.origin, "own");
        assert!((o.criterion - own_cw).abs() < 0.05, "{v}: {}", o.criterion);
        // The revolute rows are their own runs: nothing lowered them.
        assert_eq!(row(one, KneeKind::Revolute, v), own(KneeKind::Revolute, v));
    }
    // Every improvement reported is a row of the result or was improved again later.
    for r in seen1.iter().filter(|r| r.round > 0) {
        let last = row(one, r.knee, r.speed_kmh);
        assert!(last.round >= r.round && last.criterion <= r.criterion);
    }
}

#[test]
fn a_resumed_pass_ends_with_the_same_rows() {
    let [(one, seen), _] = shared_runs();
    let want: Vec<_> = one.iter().map(bits).collect();
    // Killed after the series (the pass not begun, the rows written before the pass
    // existed: no `origin`, no `round`), then after the pass's first improvement.
    let old: Vec<SweepRow> = seen[..4]
        .iter()
        .map(|r| {
            let mut v = serde_json::to_value(r).unwrap();
            let o = v.as_object_mut().unwrap();
            assert!(o.remove("origin").is_some() && o.remove("round").is_some());
            serde_json::from_value(v).unwrap()
        })
        .collect();
    assert_eq!(old, seen[..4].to_vec());
    for done in [&old[..], &seen[..5]] {
        let (rows, again) = run(&shared_spec(), 2, done);
        assert_eq!(rows.iter().map(bits).collect::<Vec<_>>(), want);
        // Nothing journaled is reported again; the rest of the pass is.
        assert_eq!(again.len(), seen.len() - done.len(), "{}", done.len());
        assert!(again.iter().all(|r| r.round > 0));
    }
    // A complete journal: nothing runs.
    let (rows, again) = run(&shared_spec(), 2, seen);
    assert!(again.is_empty());
    assert_eq!(rows.iter().map(bits).collect::<Vec<_>>(), want);
}

#[test]
fn the_backward_pass_lifts_a_row_planted_in_a_poor_basin() {
    // The open knee alone: its own 1.5 km/h optimum (the upper basin, 25.34) and, planted
    // as the 2.2 km/h case's own run, the lower basin's optimum there (from the revolute
    // knee). Going back from 2.2 km/h, the pass finds 1.5 km/h's lower basin.
    let [(one, seen), _] = shared_runs();
    let poor = seen
        .iter()
        .find(|r| r.knee == KneeKind::Open && r.speed_kmh == 1.5 && r.round == 0)
        .unwrap()
        .clone();
    let good = SweepRow {
        round: 0,
        origin: "own".into(),
        ..row(one, KneeKind::Open, 2.2).clone()
    };
    let s = SweepSpec {
        knees: vec![KneeKind::Open],
        ..shared_spec()
    };
    let (rows, new) = run(&s, 2, &[poor.clone(), good.clone()]);
    show(&rows);
    assert_eq!(rows[1], good);
    let lifted = &rows[0];
    assert_eq!(lifted.origin, "from 2.2 km/h");
    assert_eq!(lifted.round, 1);
    assert!(
        lifted.feasible && lifted.criterion < poor.criterion - 1.0,
        "{lifted:?}"
    );
    assert_eq!(new, vec![lifted.clone()]);
    // Without the pass the planted row stays.
    let off = SweepSpec {
        share_basins: false,
        ..s
    };
    let (rows, _) = run(&off, 2, &[poor.clone(), good]);
    assert_eq!(rows[0], poor);
}

#[test]
fn the_search_as_each_cases_own_run() {
    // Gait 1, open knee, 3.5 km/h: one run ends at 353.59, the search at 340.98 (340.89 at the samples only) from the
    // crossed knee's optimum with the flexion motor (a sibling start, docs/SEARCH.md);
    // the row names the winning start.
    let s = SweepSpec {
        knees: vec![KneeKind::Open],
        speeds_kmh: vec![3.5],
        search: true,
        ..spec()
    };
    let (rows, _) = run(&s, 2, &[]);
    show(&rows);
    let r = &rows[0];
    assert!(r.feasible && r.origin.starts_with("own, search: "), "{r:?}");
    assert!((r.criterion - 340.98).abs() < 0.05, "{}", r.criterion);
    assert!(
        r.origin.contains("optimum of crossed / flexion"),
        "{}",
        r.origin
    );
    let (plain, _) = run(&SweepSpec { search: false, ..s }, 2, &[]);
    assert!(plain[0].criterion > r.criterion + 0.1 && plain[0].origin == "own");
}

/// `docs/SEARCH.md`'s sweep table: a gait-1 crossed+open+revolute sweep at 1.5, 2.2,
/// 2.9, 3.5 km/h without and with the sharing pass (`SWEEP_SEARCH=1`: each case's own
/// run the search; `SWEEP_GAIT=2`: gait 2, four starts; `SWEEP_SPEEDS=2.2,2.9km/h`: other
/// speeds), rows and times. `cargo test --release --test sweep -- --ignored --nocapture
/// measure`.
#[test]
#[ignore]
fn measure_the_sharing_pass() {
    let gait = match std::env::var("SWEEP_GAIT").as_deref() {
        Ok("2") => GaitKind::Two,
        _ => GaitKind::One,
    };
    let base = SweepSpec {
        gaits: vec![gait],
        knees: KneeKind::ALL.to_vec(),
        speeds_kmh: std::env::var("SWEEP_SPEEDS")
            .map_or_else(|_| vec![1.5, 2.2, 2.9, 3.5], |s| parse_speeds(&s).unwrap()),
        starts_gait2: Some(4),
        search: std::env::var_os("SWEEP_SEARCH").is_some(),
        ..spec()
    };
    let t = std::time::Instant::now();
    let (off, _) = run(&base, 2, &[]);
    let t_off = t.elapsed().as_secs_f64();
    let on_spec = SweepSpec {
        share_basins: true,
        ..base
    };
    let t = std::time::Instant::now();
    let (on, _) = run(&on_spec, 2, &off);
    let t_pass = t.elapsed().as_secs_f64();
    println!("| knee | km/h | own C_W | shared C_W | change | origin (round) |");
    println!("|---|---|---|---|---|---|");
    for (a, b) in off.iter().zip(&on) {
        println!(
            "| {} | {} | {:.2}{} | {:.2}{} | {:+.1} % | {} ({}) |",
            a.knee,
            a.speed_kmh,
            a.criterion,
            if a.feasible { "" } else { "*" },
            b.criterion,
            if b.feasible { "" } else { "*" },
            100.0 * (b.criterion / a.criterion - 1.0),
            b.origin,
            b.round
        );
    }
    let improved = off.iter().zip(&on).filter(|(a, b)| a != b).count();
    println!(
        "series {t_off:.1} s, pass {t_pass:.1} s, {improved} of {} rows improved, {} rounds",
        on.len(),
        on.iter().map(|r| r.round).max().unwrap_or(0)
    );
}

/// A sweep folder's files are regular files or new paths, checked before any work (issue
/// 28 item 4): a FIFO journal hung for ever, a symbolic link to /dev/null lost every row
/// after the work, one to a file elsewhere got the rows appended, a folder in place of the
/// summary failed after the work blaming the journal.
#[cfg(unix)]
#[test]
fn a_sweep_folders_files_are_checked_before_any_work() {
    use fbknee_core::sweep::{SweepPlan, JOURNAL_FILE, SPEC_FILE, SUMMARY_FILE};
    use fbknee_core::Error;
    let base = std::env::temp_dir().join(format!("fbknee_sweep_files_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let elsewhere = base.join("elsewhere.jsonl");
    std::fs::create_dir_all(&base).unwrap();
    std::fs::write(&elsewhere, "").unwrap();
    type Plant = fn(&std::path::Path, &std::path::Path);
    let cases: [(&str, Plant, &str); 4] = [
        (
            JOURNAL_FILE,
            |p, _| {
                let ok = std::process::Command::new("mkfifo").arg(p).status();
                assert!(ok.is_ok_and(|s| s.success()), "mkfifo");
            },
            "FIFO",
        ),
        (
            JOURNAL_FILE,
            |p, _| std::os::unix::fs::symlink("/dev/null", p).unwrap(),
            "symbolic link",
        ),
        (
            SPEC_FILE,
            |p, e| std::os::unix::fs::symlink(e, p).unwrap(),
            "symbolic link",
        ),
        (
            SUMMARY_FILE,
            |p, _| std::fs::create_dir(p).unwrap(),
            "folder",
        ),
    ];
    for (i, (name, plant, what)) in cases.into_iter().enumerate() {
        let dir = base.join(format!("case{i}"));
        std::fs::create_dir_all(&dir).unwrap();
        plant(&dir.join(name), &elsewhere);
        for resume in [false, true] {
            match SweepPlan::prepare(&dir, &spec(), resume) {
                Err(Error::BadFile { path, message }) => {
                    if !resume || name != SPEC_FILE {
                        assert!(path.ends_with(name), "{path}");
                        assert!(message.contains(what), "{message}");
                    }
                }
                other => panic!("{name} as a {what} (resume {resume}): {other:?}"),
            }
        }
    }
    assert_eq!(std::fs::read_to_string(&elsewhere).unwrap(), "");
    let _ = std::fs::remove_dir_all(&base);
}

/// A sweep folder is locked while written (issue 28 item 7: a sweep and a `--resume`
/// started 0.3 s later both ran, 53 journal lines for 28): a second writer is refused by
/// name; the lock goes with the first; a killed writer's lock (its process gone) is taken
/// over.
#[test]
fn a_sweep_folder_has_one_writer_at_a_time() {
    use fbknee_core::sweep::{SweepPlan, LOCK_FILE};
    use fbknee_core::Error;
    let dir = std::env::temp_dir().join(format!("fbknee_sweep_lock_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let first = SweepPlan::prepare(&dir, &spec(), false)
        .unwrap()
        .start()
        .unwrap();
    assert!(dir.join(LOCK_FILE).is_file());
    match SweepPlan::prepare(&dir, &spec(), true).and_then(SweepPlan::start) {
        Err(Error::BadFile { path, message }) => {
            assert!(path.ends_with(LOCK_FILE), "{path}");
            assert!(message.contains("another sweep"), "{message}");
        }
        other => panic!("a second writer: {other:?}"),
    }
    drop(first);
    assert!(
        !dir.join(LOCK_FILE).exists(),
        "the lock goes with its writer"
    );
    // a lock left by a process that no longer runs
    std::fs::write(dir.join(LOCK_FILE), "4000000000\n").unwrap();
    let again = SweepPlan::prepare(&dir, &spec(), true)
        .unwrap()
        .start()
        .unwrap();
    assert!(dir.join(LOCK_FILE).is_file());
    drop(again);
    let _ = std::fs::remove_dir_all(&dir);
}
