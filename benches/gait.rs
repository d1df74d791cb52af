//! Criterion benches: one gait-1 and one gait-2 evaluation (built-in start, crossed and
//! revolute knees, 2.2 km/h), and one finite-difference derivative of the gait NLP.

use criterion::{criterion_group, criterion_main, Criterion};
use fbknee_core::gait::problem::GaitProblem;
use fbknee_core::gait::{initial::initial_guess, kmh_to_mps, Gait, GaitKind};
use fbknee_core::optim::{Derivatives, Nlp};
use fbknee_core::{KneeKind, Model};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    for kind in [GaitKind::One, GaitKind::Two] {
        for knee in [KneeKind::Crossed, KneeKind::Revolute] {
            let g = Gait::new(&Model::with_knee(knee), kind, kmh_to_mps(2.2)).unwrap();
            let p = initial_guess(&g).unwrap();
            c.bench_function(
                &format!("gait/evaluate/gait{}/{knee}", kind.number()),
                |b| b.iter(|| black_box(g.evaluate(black_box(&p), false))),
            );
        }
        let g = Gait::new(&Model::default(), kind, kmh_to_mps(2.2)).unwrap();
        let prob = GaitProblem::new(g).unwrap();
        let y = prob.to_scaled(
            &prob
                .chart_from_params(&initial_guess(prob.gait()).unwrap())
                .unwrap(),
        );
        let mut d = Derivatives::new(prob.n(), 0, prob.n_ineq());
        c.bench_function(
            &format!("gait/derivatives/gait{}/crossed", kind.number()),
            |b| b.iter(|| black_box(prob.derivatives(black_box(&y), &mut d))),
        );
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
