//! Criterion bench: a small sweep (gait 1, crossed and revolute knees, 2.0 and 2.4 km/h,
//! warm-started), with one and two jobs.

use criterion::{criterion_group, criterion_main, Criterion};
use fbknee_core::gait::optimize::OptimizeSettings;
use fbknee_core::gait::GaitKind;
use fbknee_core::sweep::{run_sweep, SweepSpec};
use fbknee_core::{KneeKind, Model};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let spec = SweepSpec {
        gaits: vec![GaitKind::One],
        knees: vec![KneeKind::Crossed, KneeKind::Revolute],
        speeds_kmh: vec![2.0, 2.4],
        model: Model::default(),
        settings: OptimizeSettings::default(),
        starts_gait2: None,
        warm_start: true,
        share_basins: false,
        share_rounds: fbknee_core::sweep::DEFAULT_SHARE_ROUNDS,
        search: false,
    };
    for jobs in [1, 2] {
        c.bench_function(&format!("sweep/gait1_2knees_2speeds/jobs{jobs}"), |b| {
            b.iter(|| black_box(run_sweep(&spec, jobs, &[], |_| {}).map(|r| r.len())))
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
