//! Criterion benches: one gait-1 and one gait-2 optimisation from the built-in start
//! (crossed knees, 2.2 km/h, one start), with exact derivatives (the default) and with
//! central finite differences, in the same run. Run with `RAYON_NUM_THREADS=1` for the
//! one-thread figures of the issues (`scripts/bench` does).

use criterion::{criterion_group, criterion_main, Criterion};
use fbknee_core::gait::optimize::{optimize, OptimizeSettings};
use fbknee_core::gait::problem::DerivativeMethod;
use fbknee_core::gait::{kmh_to_mps, Gait, GaitKind};
use fbknee_core::Model;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    for kind in [GaitKind::One, GaitKind::Two] {
        let g = Gait::new(&Model::default(), kind, kmh_to_mps(2.2)).unwrap();
        for method in [DerivativeMethod::Exact, DerivativeMethod::Fd] {
            let settings = OptimizeSettings {
                derivatives: method,
                ..OptimizeSettings::default()
            };
            let name = format!("optimize/gait{}/crossed/{method}", kind.number());
            c.bench_function(&name, |b| {
                b.iter(|| black_box(optimize(&g, None, &settings).map(|r| r.criterion)))
            });
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
