//! The co-design's constraints on the linkage alone (issue 20): over the knee's whole range
//! of motion (`run.limits`, default 0-100 degrees) the four-bar assembles on one branch and
//! its motor meets no dead point (SPEC §3's singularities). Both are imposed on a grid of
//! flexions with margins, as smooth functions of the lengths (on dual lengths, their exact
//! derivatives), and checked afterwards exactly by [`FourBar::singularities`].
//!
//! - Assembly: the normalised discriminant `h² / b²` of the circle intersection
//!   ([`FourBar::discriminant`]) stays at or above `assembly_margin` at every grid flexion.
//!   It vanishes at an assembly limit (the moving bars parallel); the branch is the
//!   model's (fixed through the co-design, [`FourBar::with_lengths`]).
//! - Dead points: the motor's `d alpha / d theta` keeps the sign it has at the range's
//!   lower end with magnitude at least `dead_point_margin` (a dead point is where it
//!   vanishes; for the default motor place `mu = 0` there). The `flexion` motor has none.
//!
//! The transmission factor `mu >= mu_min` is a constraint of every gait sample already
//! (`gait::mod`: `*.mu*` rows), and differentiates with respect to the lengths through the
//! gait's model-parameter derivatives.

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::kinematics::fourbar::{FourBar, Singularity};
use crate::model::MotorPlace;
use crate::scalar::Real;

/// Grid and margins of the linkage constraints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkageRules {
    /// Flexions (rad) of the grid, from the knee's lower stop to its upper one.
    pub grid: Vec<f64>,
    /// Least normalised discriminant on the grid.
    pub assembly_margin: f64,
    /// Least `|d alpha / d theta|` on the grid (with the sign of the range's lower end).
    pub dead_point_margin: f64,
    /// The sign of `d alpha / d theta` the motor keeps (that of the start linkage at the
    /// lower stop).
    pub dead_point_sign: f64,
}

impl LinkageRules {
    /// The rules for `fb` over `[lo, hi]` (rad) on a grid of about `step_deg` degrees.
    pub fn new(
        fb: &FourBar,
        lo: f64,
        hi: f64,
        step_deg: f64,
        assembly_margin: f64,
        dead_point_margin: f64,
    ) -> Result<Self> {
        let n = (((hi - lo).to_degrees() / step_deg).ceil() as usize).max(1);
        let grid = (0..=n)
            .map(|i| lo + (hi - lo) * i as f64 / n as f64)
            .collect();
        let d1 = fb.motor(lo)?.d1;
        Ok(LinkageRules {
            grid,
            assembly_margin,
            dead_point_margin,
            dead_point_sign: if d1 >= 0.0 { 1.0 } else { -1.0 },
        })
    }

    /// Whether the motor place has dead points to keep away from (all but `flexion`).
    fn has_dead_points(motor: MotorPlace) -> bool {
        motor != MotorPlace::Flexion
    }

    /// The number of constraint rows for a motor place.
    pub fn rows(&self, motor: MotorPlace) -> usize {
        self.grid.len() * if Self::has_dead_points(motor) { 2 } else { 1 }
    }

    /// Row names, in [`LinkageRules::values`]'s order.
    pub fn names(&self, motor: MotorPlace) -> Vec<String> {
        let mut out: Vec<String> = self
            .grid
            .iter()
            .map(|t| format!("linkage.assembly[{:.1} deg]", t.to_degrees()))
            .collect();
        if Self::has_dead_points(motor) {
            out.extend(
                self.grid
                    .iter()
                    .map(|t| format!("linkage.dead_point[{:.1} deg]", t.to_degrees())),
            );
        }
        out
    }

    /// The constraint values (`<= 0` feasible) of a linkage on any scalar: first
    /// `assembly_margin - disc(theta_k)`, then `dead_point_margin - s d alpha/d theta(theta_k)`.
    /// A grid flexion where the linkage cannot be assembled is an `Err`.
    pub fn values<T: Real>(&self, fb: &FourBar<T>) -> Result<Vec<T>> {
        let mut out = Vec::with_capacity(self.rows(fb.motor));
        for &t in &self.grid {
            out.push(T::cst(self.assembly_margin) - fb.discriminant(T::cst(t)));
        }
        if Self::has_dead_points(fb.motor) {
            for &t in &self.grid {
                let pose = fb.pose(T::cst(t))?;
                let d1 = fb.motor_of_pose(&pose).d1;
                out.push(T::cst(self.dead_point_margin) - d1 * T::cst(self.dead_point_sign));
            }
        }
        Ok(out)
    }
}

/// The linkage's exact check after a co-design: its singularities within the knee's range
/// (none for an admissible linkage) and the least margins on a grid four times finer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkageCheck {
    /// Singular flexions within `[lo, hi]` ([`FourBar::singularities`]: assembly limits and
    /// motor dead points, found by a 0.05-degree scan and bisection).
    pub singularities_in_range: Vec<Singularity>,
    /// Least normalised discriminant on the 4x finer grid.
    pub min_discriminant: f64,
    /// Least `s d alpha / d theta` on the 4x finer grid (`1` for the flexion motor).
    pub min_motor_ratio: f64,
    /// Largest linkage constraint value on the 4x finer grid, margins included (`<= 0`:
    /// the margins hold there too; an active margin may dip below by round-off between
    /// the coarse grid's flexions, which [`LinkageCheck::ok`] does not count).
    pub max_violation_fine: f64,
}

impl LinkageCheck {
    /// Checks `fb` over the rules' range.
    pub fn of(fb: &FourBar, rules: &LinkageRules) -> Result<Self> {
        let (lo, hi) = (rules.grid[0], *rules.grid.last().unwrap_or(&rules.grid[0]));
        let singularities_in_range = fb
            .singularities()
            .into_iter()
            .filter(|s| s.theta >= lo - 1e-12 && s.theta <= hi + 1e-12)
            .collect();
        let fine = LinkageRules {
            grid: {
                let n = (rules.grid.len() - 1).max(1) * 4;
                (0..=n)
                    .map(|i| lo + (hi - lo) * i as f64 / n as f64)
                    .collect()
            },
            ..rules.clone()
        };
        let v = fine.values(fb)?;
        let g = fine.grid.len();
        let min_discriminant = v[..g]
            .iter()
            .map(|x| rules.assembly_margin - x)
            .fold(f64::INFINITY, f64::min);
        let min_motor_ratio = if v.len() > g {
            v[g..]
                .iter()
                .map(|x| rules.dead_point_margin - x)
                .fold(f64::INFINITY, f64::min)
        } else {
            1.0
        };
        Ok(LinkageCheck {
            singularities_in_range,
            min_discriminant,
            min_motor_ratio,
            max_violation_fine: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        })
    }

    /// The linkage is admissible: no singularity in the knee's range (the exact scan), and
    /// on the 4x finer grid it assembles and its motor keeps away from a dead point (the
    /// discriminant and the motor ratio positive; the margins are the optimisation's
    /// buffer, reported by `max_violation_fine`).
    pub fn ok(&self) -> bool {
        self.singularities_in_range.is_empty()
            && self.min_discriminant > 0.0
            && self.min_motor_ratio > 0.0
    }
}
