//! Criterion bench: the time of one simulated step (one call of the Poincaré map from the
//! optimum's section point: the whole step's integration, events and impacts) of the
//! suite's 2.2 km/h optima (tests/data/optima_fc96b3f.json) that are feasible in this
//! model, gait 1 and 2, crossed and revolute knees, under computed torque with RK4 at the
//! default 2.5e-4 s and with the adaptive integrator. Run on one thread (`scripts/bench` sets `RAYON_NUM_THREADS=1`; the
//! simulation itself is sequential).

use criterion::{criterion_group, criterion_main, Criterion};
use fbknee_core::dynamics::Biped;
use fbknee_core::gait::{Gait, GaitKind};
use fbknee_core::simulate::{ControllerSettings, Integrator, SimSettings, Simulator};
use fbknee_core::{KneeKind, Model};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/optima_fc96b3f.json"
    );
    let all: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    for row in all.as_array().unwrap() {
        let knee = row["knee"].as_str().unwrap();
        let kind = match knee {
            "crossed" => KneeKind::Crossed,
            "revolute" => KneeKind::Revolute,
            _ => continue,
        };
        let gait = row["gait"].as_u64().unwrap() as u8;
        let model = Model::with_knee(kind);
        let g = Gait::new(&model, GaitKind::from_number(gait).unwrap(), 2.2 / 3.6).unwrap();
        let params: Vec<f64> = row["params"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let record = g.evaluate(&params, true).unwrap().record.unwrap();
        if record.max_violation > 1e-6 {
            // An optimum this model no longer admits (the gait-2 crossed row falls at t = 0).
            continue;
        }
        for integrator in [Integrator::rk4(), Integrator::adaptive()] {
            let settings = SimSettings {
                controller: ControllerSettings {
                    computed_torque: true,
                    ..ControllerSettings::default()
                },
                integrator,
                ..SimSettings::default()
            };
            let sim = Simulator::new(Biped::new(&model).unwrap(), &record, settings).unwrap();
            let z = sim.optimum_section().unwrap();
            c.bench_function(
                &format!("simulate/step/gait{gait}/{knee}/{}", integrator.name()),
                |b| b.iter(|| black_box(sim.poincare(black_box(&z)).unwrap())),
            );
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
