//! Criterion benchmark: SQP on Hock–Schittkowski 71 from its published start
//! (analytic derivatives, and the finite-difference default).

#[path = "../tests/hs/mod.rs"]
mod hs;

use criterion::{criterion_group, criterion_main, Criterion};
use fbknee_core::optim::{Solver, SqpSettings, Status};
use std::hint::black_box;

fn bench_hs71(c: &mut Criterion) {
    let settings = SqpSettings::default();
    let analytic = hs::hs71();
    let fd = hs::hs71().with_fd();
    let check = Solver::solve(&analytic, &analytic.x0, &settings).expect("valid input");
    assert_eq!(check.status, Status::Converged);
    c.bench_function("sqp_hs71_analytic", |b| {
        b.iter(|| Solver::solve(black_box(&analytic), black_box(&analytic.x0), &settings))
    });
    c.bench_function("sqp_hs71_fd", |b| {
        b.iter(|| Solver::solve(black_box(&fd), black_box(&fd.x0), &settings))
    });
}

criterion_group!(benches, bench_hs71);
criterion_main!(benches);
