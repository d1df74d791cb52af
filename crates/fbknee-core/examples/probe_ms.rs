use fbknee_core::gait::optimize::{optimize, OptimizeSettings};
use fbknee_core::gait::{kmh_to_mps, Gait, GaitKind};
use fbknee_core::{KneeKind, Model};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let kind = if args[1] == "2" {
        GaitKind::Two
    } else {
        GaitKind::One
    };
    let knee: KneeKind = args[2].parse().unwrap();
    let starts: usize = args[3].parse().unwrap();
    let g = Gait::new(&Model::with_knee(knee), kind, kmh_to_mps(2.2)).unwrap();
    let mut s = OptimizeSettings::default();
    s.starts = starts;
    let r = optimize(&g, None, &s).unwrap();
    for st in &r.starts {
        println!("{:?}", st);
    }
    println!(
        "best {:?} C_W {} DS {} SS {} T_DS {} d {} time {:.1}",
        r.status,
        r.criterion,
        r.record.criterion_ds,
        r.record.criterion_ss,
        r.record.duration_ds,
        r.record.step_length,
        r.elapsed_s
    );
}
