//! Criterion benches: mass matrix with bias (and loop Jacobian) per state, and
//! single-support inverse dynamics per sample (full and reduced), for the four-bar and the
//! revolute biped.

use criterion::{criterion_group, criterion_main, Criterion};
use fbknee_core::dynamics::Biped;
use fbknee_core::KneeKind;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    for kind in [KneeKind::Crossed, KneeKind::Revolute] {
        let b = Biped::default_with(kind);
        let q = [0.2, 0.1, 0.4, -0.2, -0.3, 0.05];
        let qd = [1.0, -0.5, 0.8, 1.2, -1.5, 0.2];
        let qdd = [2.0, -3.0, 4.0, 1.0, -2.0, 0.5];
        let s = b.complete_single_support(&q, &qd, &qdd).unwrap();
        let mut d = b.data();
        c.bench_function(&format!("dynamics/mass_matrix_bias/{kind}"), |bn| {
            bn.iter(|| b.compute_unchecked(black_box(&s.x), black_box(&s.xd), &mut d))
        });
        c.bench_function(&format!("dynamics/complete_single_support/{kind}"), |bn| {
            bn.iter(|| black_box(b.complete_single_support(black_box(&q), &qd, &qdd)))
        });
        c.bench_function(&format!("dynamics/inverse_single_support/{kind}"), |bn| {
            bn.iter(|| {
                black_box(b.inverse_dynamics_single_support(black_box(&s.x), &s.xd, &s.xdd, &mut d))
            })
        });
        c.bench_function(
            &format!("dynamics/inverse_single_support_reduced/{kind}"),
            |bn| {
                bn.iter(|| {
                    black_box(b.inverse_dynamics_single_support_reduced(
                        black_box(&s.x),
                        &s.xd,
                        &s.xdd,
                        &mut d,
                    ))
                })
            },
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
