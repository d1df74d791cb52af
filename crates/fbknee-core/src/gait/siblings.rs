//! Sibling starts of the search: the optima of the same gait, at the same speed and on
//! the same grid, for the model's other knee kinds (issue 19: the open knee's lower gait-1
//! basins, 23.69 instead of 25.34 at 1.5 km/h and 67.37 instead of 77.28 at 2.2, are
//! reached only from the revolute knee's optimum used as a chart start; docs/SEARCH.md).
//!
//! A chart describes the gait in joint space whatever the knee (SPEC §9), so another
//! knee's optimum is a start of this one's search as it stands. The siblings
//! ([`sibling_models`]) are, for gait 1, the knee variants of the reproduction: the crossed
//! and open four-bars with the model's motor place and with the ideal flexion motor, the
//! revolute knee plain and mass-matched (gait 1 open at 3.5 km/h reaches 340.89 only from
//! the crossed knee with the flexion motor, 353.30 otherwise); for gait 2, whose single
//! starts cost seconds, the other knee kinds only. Each sibling runs
//! [`optimize_interruptible`] once from its built-in start with the caller's settings and
//! one start; siblings run in parallel (rayon) and come back in a fixed order, so the
//! result does not depend on the thread count.

use rayon::prelude::*;

use crate::error::Result;
use crate::gait::optimize::{optimize_interruptible, OptimizeSettings};
use crate::gait::{Gait, GaitKind};
use crate::interrupt::Interrupt;
use crate::model::{KneeKind, Model, MotorPlace};
use crate::optim::Status;

/// One sibling knee's optimum.
#[derive(Debug, Clone, PartialEq)]
pub struct Sibling {
    /// The sibling's name ([`variant_name`]: `revolute / plain`, `crossed / flexion`).
    pub name: String,
    /// The sibling's knee kind.
    pub knee: KneeKind,
    /// Its optimum's `C_W`.
    pub criterion: f64,
    /// Whether that optimum is feasible.
    pub feasible: bool,
    /// How its SQP ended.
    pub status: Status,
    /// Its optimum's joint-space chart: a start for `gait`'s search.
    pub chart: Vec<f64>,
    /// Gait evaluations its optimisation took.
    pub evaluations: usize,
}

/// The name of `model`'s knee as a variant: `KIND / MOTOR` for a four-bar,
/// `revolute / plain` or `revolute / mass-matched (M kg per knee)` for the revolute knee.
pub fn variant_name(model: &Model) -> String {
    match model.knee.kind {
        KneeKind::Revolute if model.knee.revolute_point_mass == 0.0 => "revolute / plain".into(),
        KneeKind::Revolute => format!(
            "revolute / mass-matched ({:.2} kg per knee)",
            model.knee.revolute_point_mass
        ),
        k => format!("{k} / {}", model.knee.motor.name()),
    }
}

/// The knee variants of `model` a search of gait `kind` starts from, `model`'s own left
/// out, in a fixed order: gait 1 the crossed and open four-bars with the model's motor
/// place and the flexion motor, then the revolute knee plain and mass-matched (the bars'
/// masses `mass_b + mass_d` as a point mass at the knee); gait 2 the other knee kinds
/// with the model's motor place and point mass.
pub fn sibling_models(model: &Model, kind: GaitKind) -> Vec<Model> {
    let with = |k: KneeKind, motor: MotorPlace, point: f64| {
        let mut m = model.clone();
        m.knee.kind = k;
        m.knee.motor = motor;
        m.knee.revolute_point_mass = point;
        m
    };
    let (motor, point) = (model.knee.motor, model.knee.revolute_point_mass);
    let mut out: Vec<Model> = Vec::new();
    match kind {
        GaitKind::One => {
            for k in [KneeKind::Crossed, KneeKind::Open] {
                for m in [motor, MotorPlace::Flexion] {
                    out.push(with(k, m, point));
                }
            }
            for p in [0.0, model.knee.mass_b + model.knee.mass_d] {
                out.push(with(KneeKind::Revolute, motor, p));
            }
        }
        GaitKind::Two => {
            for k in KneeKind::ALL {
                out.push(with(k, motor, point));
            }
        }
    }
    let own = variant_name(model);
    let mut names: Vec<String> = vec![own];
    out.retain(|m| {
        let n = variant_name(m);
        if names.contains(&n) {
            return false;
        }
        names.push(n);
        true
    });
    out
}

/// The same gait (kind, speed, samples) on each of [`sibling_models`], with its name; a
/// variant the model cannot take (a four-bar that does not validate) is left out.
pub fn sibling_gaits(gait: &Gait) -> Vec<(String, Gait)> {
    let s = gait.settings();
    sibling_models(gait.biped().model(), gait.kind())
        .into_iter()
        .filter_map(|m| {
            m.validate().ok()?;
            let g = Gait::new(&m, gait.kind(), s.speed)
                .and_then(|g| g.with_samples(s.samples_ss, s.samples_ds))
                .ok()?;
            Some((variant_name(&m), g))
        })
        .collect()
}

/// The optima of [`sibling_gaits`], one start each with `settings` (its `starts` set to
/// 1); a sibling whose optimisation fails or ends without a finite chart is left out.
pub fn sibling_optima(
    gait: &Gait,
    settings: &OptimizeSettings,
    interrupt: Option<&Interrupt>,
) -> Result<Vec<Sibling>> {
    let one = OptimizeSettings {
        starts: 1,
        ..settings.clone()
    };
    let gaits = sibling_gaits(gait);
    let runs: Vec<Option<Sibling>> = gaits
        .par_iter()
        .map(|(name, g)| {
            let r = optimize_interruptible(g, None, &one, interrupt).ok()?;
            if !r.chart.iter().all(|x| x.is_finite()) {
                return None;
            }
            Some(Sibling {
                name: name.clone(),
                knee: g.biped().model().knee.kind,
                criterion: r.criterion,
                feasible: r.feasible,
                status: r.status,
                evaluations: r.evaluations,
                chart: r.chart,
            })
        })
        .collect();
    Ok(runs.into_iter().flatten().collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::{kmh_to_mps, GaitKind};
    use crate::model::Model;

    #[test]
    fn the_siblings_are_the_other_knees_on_the_same_grid() {
        let g = Gait::new(&Model::default(), GaitKind::One, kmh_to_mps(2.2))
            .unwrap()
            .with_ss_samples(12)
            .unwrap();
        let s = sibling_gaits(&g);
        let names: Vec<&str> = s.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            names,
            vec![
                "crossed / flexion",
                "open / shin_b",
                "open / flexion",
                "revolute / plain",
                "revolute / mass-matched (0.60 kg per knee)"
            ]
        );
        for (_, sg) in &s {
            assert_eq!(sg.settings(), g.settings());
            assert_eq!(sg.kind(), g.kind());
        }
        // Gait 2: the other knee kinds only.
        let g2 = Gait::new(&Model::default(), GaitKind::Two, kmh_to_mps(2.2)).unwrap();
        let names: Vec<String> = sibling_gaits(&g2).into_iter().map(|(n, _)| n).collect();
        assert_eq!(names, vec!["open / shin_b", "revolute / plain"]);
    }
}
