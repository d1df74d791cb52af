//! Criterion benches: one gait evaluation of the NLP (built-in start, 2.2 km/h) and one
//! derivative pass (gradient, constraint Jacobian and residual Jacobian), exact (dual
//! numbers through the kernel) and by central finite differences, for both gaits, crossed
//! and revolute knees: the ratio derivative pass / evaluation is the cost of derivatives in
//! evaluations. Run on one thread (`scripts/bench` sets `RAYON_NUM_THREADS=1`).

use criterion::{criterion_group, criterion_main, Criterion};
use fbknee_core::gait::problem::{DerivativeMethod, GaitProblem};
use fbknee_core::gait::{initial::initial_guess, kmh_to_mps, Gait, GaitKind};
use fbknee_core::optim::{Derivatives, Nlp, Values};
use fbknee_core::{KneeKind, Model};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    for kind in [GaitKind::One, GaitKind::Two] {
        for knee in [KneeKind::Crossed, KneeKind::Revolute] {
            let g = Gait::new(&Model::with_knee(knee), kind, kmh_to_mps(2.2)).unwrap();
            let prob = GaitProblem::new(g).unwrap();
            let y = prob.to_scaled(
                &prob
                    .chart_from_params(&initial_guess(prob.gait()).unwrap())
                    .unwrap(),
            );
            let tag = format!("gait{}/{knee}", kind.number());
            let mut v = Values::new(0, prob.n_ineq());
            c.bench_function(&format!("gait/evaluate/{tag}"), |b| {
                b.iter(|| black_box(prob.evaluate(black_box(&y), &mut v)))
            });
            for method in [DerivativeMethod::Exact, DerivativeMethod::Fd] {
                let p = prob.clone().with_derivatives(method);
                let mut d = Derivatives::new(p.n(), 0, p.n_ineq());
                // The derivative pass the SQP makes per iterate: gradient and Jacobians,
                // then the residual Jacobian (cached from the same pass).
                c.bench_function(&format!("gait/derivatives/{tag}/{method}"), |b| {
                    b.iter(|| {
                        black_box(p.derivatives(black_box(&y), &mut d)).ok();
                        black_box(p.residuals(&y))
                    })
                });
            }
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
