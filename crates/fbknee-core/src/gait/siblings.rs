//! Sibling starts of the search: the optima of the same gait, at the same speed and on
//! the same grid, for the model's other knee kinds (issue 19: the open knee's lower gait-1
//! basins, 23.69 instead of 25.34 at 1.5 km/h and 67.37 instead of 77.28 at 2.2, are
//! reached only from the revolute knee's optimum used as a chart start; docs/SEARCH.md).
//!
//! A chart describes the gait in joint space whatever the knee (SPEC §9), so another
//! knee's optimum is a start of this one's search as it stands. Each sibling runs
//! [`optimize_interruptible`] once from its built-in start with the caller's settings and
//! one start; siblings run in parallel (rayon) and come back in [`KneeKind::ALL`] order, so
//! the result does not depend on the thread count.

use rayon::prelude::*;

use crate::error::Result;
use crate::gait::optimize::{optimize_interruptible, OptimizeSettings};
use crate::gait::Gait;
use crate::interrupt::Interrupt;
use crate::model::KneeKind;
use crate::optim::Status;

/// One sibling knee's optimum.
#[derive(Debug, Clone, PartialEq)]
pub struct Sibling {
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

/// The same gait (kind, speed, samples, heel strike) on each of the model's other knee
/// kinds, in [`KneeKind::ALL`] order; a knee the model cannot take (a four-bar that does
/// not validate) is left out.
pub fn sibling_gaits(gait: &Gait) -> Vec<(KneeKind, Gait)> {
    let model = gait.biped().model();
    let s = gait.settings();
    KneeKind::ALL
        .iter()
        .copied()
        .filter(|&k| k != model.knee.kind)
        .filter_map(|k| {
            let mut m = model.clone();
            m.knee.kind = k;
            m.validate().ok()?;
            let g = Gait::new(&m, gait.kind(), s.speed)
                .and_then(|g| g.with_samples(s.samples_ss, s.samples_ds))
                .ok()?;
            Some((k, g))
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
        .map(|(k, g)| {
            let r = optimize_interruptible(g, None, &one, interrupt).ok()?;
            if !r.chart.iter().all(|x| x.is_finite()) {
                return None;
            }
            Some(Sibling {
                knee: *k,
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
        let kinds: Vec<KneeKind> = s.iter().map(|(k, _)| *k).collect();
        assert_eq!(kinds, vec![KneeKind::Open, KneeKind::Revolute]);
        for (_, sg) in &s {
            assert_eq!(sg.settings(), g.settings());
            assert_eq!(sg.kind(), g.kind());
        }
    }
}
