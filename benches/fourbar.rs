//! Criterion bench: the four-bar position solve with first and second derivatives, and the
//! singularity search (crossed and open Table-1 knees).

use criterion::{criterion_group, criterion_main, Criterion};
use fbknee_core::kinematics::fourbar::{FourBar, FourBarKind};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    for (kind, name) in [
        (FourBarKind::Crossed, "crossed"),
        (FourBarKind::Open, "open"),
    ] {
        let fb = FourBar::table1(kind);
        c.bench_function(&format!("fourbar/pose_with_derivatives/{name}"), |b| {
            let mut t = 0.0;
            b.iter(|| {
                t = if t > 0.9 { 0.0 } else { t + 0.01 };
                black_box(fb.pose(black_box(t)).map(|p| p.ddk_t.x))
            })
        });
        c.bench_function(&format!("fourbar/singularities/{name}"), |b| {
            b.iter(|| black_box(fb.singularities()))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
