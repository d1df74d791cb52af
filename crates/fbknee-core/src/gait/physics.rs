//! What every gait record proves of its own physics (docs/MODEL.md, "Physical answers"):
//! the state is continuous across every phase boundary (each phase starts from the state
//! that ended the previous one, after its impact map and relabelling), and the step's
//! energy balances,
//!
//! `E(T) - E(0) - W + L = 0`,
//!
//! `E` the kinetic plus potential energy, `E(T)` that of the state the next step starts
//! from (for the cyclic gait the record describes, its own first sample: `E(T) = E(0)`,
//! so the balance is `W = L`), `W` the work of the joint torques over the step and `L`
//! the kinetic energy the impacts absorb. Contacts are fixed points and the knee loops are internal, so they do no work:
//! a residual is either quadrature error (small, and smaller on the finer grid the work is
//! integrated on) or energy from nowhere, a discontinuity the optimiser found between two
//! phases. A record that fails either test is not a motion of the robot
//! ([`StepPhysics::physical`]): the optimiser, the search, the sweeps and co-design never
//! take it as an answer.

use serde::{Deserialize, Serialize};

use super::{relabel, GaitRecord, Sample};
use crate::dynamics::Biped;

/// Largest jump of any coordinate (rad or m) or velocity (rad/s or m/s) across a phase
/// boundary of a physical gait.
pub const JUMP_TOLERANCE: f64 = 1e-9;

/// Largest energy residual of a physical gait, relative to the step's energy input (the
/// positive work of the joint torques).
pub const ENERGY_TOLERANCE: f64 = 1e-6;

/// How much finer than the samples the grid is on which the work is integrated and the
/// constraints are checked between the samples (the record's `max_violation_fine`).
pub const CHECK_FACTOR: usize = 4;

/// The grid the work is integrated on again when the balance on the [`CHECK_FACTOR`] grid
/// fails while every boundary is continuous: far from an optimum (torques of kN m) the
/// quadrature of a short double support needs it; a jump leaves the same residual on any
/// grid.
pub const ENERGY_REFINE_FACTOR: usize = 16;

/// The state's jump across one phase boundary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoundaryJump {
    /// The boundary, e.g. `ds_end -> toe_impact`, `heel_impact -> next_step`.
    pub name: String,
    /// Time in the step (s).
    pub t: f64,
    /// Largest jump of a coordinate (angles wrapped to (-pi, pi]): rad or m.
    pub position: f64,
    /// Largest jump of a velocity: rad/s or m/s.
    pub velocity: f64,
}

/// One phase's energy balance: `energy_change - work` is zero for a motion of the robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhaseEnergy {
    /// `ds` or `ss`.
    pub phase: String,
    /// Work of the joint torques over the phase (J).
    pub work: f64,
    /// Energy at the phase's end minus at its start (J).
    pub energy_change: f64,
}

/// The physics a gait record proves of itself (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepPhysics {
    /// Every phase boundary in time order, the step's end to the next step's start last.
    pub boundaries: Vec<BoundaryJump>,
    /// The largest coordinate jump of `boundaries`.
    pub max_position_jump: f64,
    /// The largest velocity jump of `boundaries`.
    pub max_velocity_jump: f64,
    /// Energy (kinetic + potential) at the step's start (J).
    pub energy_start: f64,
    /// Energy after the step's last impact (J): the next step's start.
    pub energy_end: f64,
    /// Work of the joint torques over the step (J).
    pub work: f64,
    /// The step's energy input: the positive work of the joint torques, summed over the
    /// joints (J).
    pub positive_work: f64,
    /// Kinetic energy the impacts absorb (J, `>= 0` for inelastic impacts).
    pub impact_losses: f64,
    /// `E(T) - E(0) - W + L` with `E(T)` the energy the next step starts with, the cyclic
    /// gait's first sample's: `L - W` (J). Every discrepancy around the cycle adds to it:
    /// quadrature within the phases, a jump at a boundary, the closure gap.
    pub energy_residual: f64,
    /// `energy_start - energy_end`: the energy the next step starts with beyond what the
    /// last impact leaves (J); zero when the cycle closes, the energy from nowhere when it
    /// does not.
    pub closure_gap: f64,
    /// `|energy_residual| / positive_work`.
    pub energy_residual_relative: f64,
    /// Each phase's own balance.
    pub phases: Vec<PhaseEnergy>,
    /// How much finer than the record's samples the work was integrated (1: on the samples,
    /// the finer grid could not be assembled).
    pub grid_factor: usize,
    /// `C_W` on that grid (`None` when it could not be assembled): the criterion's
    /// quadrature converges when it agrees with the record's `criterion`.
    pub criterion_fine: Option<f64>,
    /// Boundaries within [`JUMP_TOLERANCE`] and residual within [`ENERGY_TOLERANCE`].
    pub physical: bool,
    /// Why not, one line per failed test (empty when physical).
    pub failures: Vec<String>,
}

impl StepPhysics {
    /// The physics of `record` (evaluated on `biped`'s model), its work integrated on
    /// `fine` (the same configuration evaluated on a grid that many times finer), or on the
    /// record's own samples when there is none.
    pub fn of(
        biped: &Biped,
        record: &GaitRecord,
        fine: Option<(&GaitRecord, usize)>,
    ) -> StepPhysics {
        let lay = biped.layout();
        let linear = [lay.hip_x, lay.hip_y];
        let jump = |a: &[f64], b: &[f64], angles: bool| -> f64 {
            if a.len() != b.len() {
                return f64::INFINITY;
            }
            a.iter()
                .zip(b)
                .enumerate()
                .map(|(i, (p, q))| {
                    let d = p - q;
                    if angles && !linear.contains(&i) {
                        crate::math::wrap_angle(d).abs()
                    } else {
                        d.abs()
                    }
                })
                .fold(0.0, f64::max)
        };
        let samples = &record.samples;
        let mut boundaries = Vec::new();
        let mut push = |name: &str, t: f64, x: (&[f64], &[f64]), y: (&[f64], &[f64])| {
            boundaries.push(BoundaryJump {
                name: name.to_string(),
                t,
                position: jump(x.0, y.0, true),
                velocity: jump(x.1, y.1, false),
            });
        };
        let last_of = |phase: &str| samples.iter().rev().find(|s| s.phase == phase);
        let first_of = |phase: &str| samples.iter().find(|s| s.phase == phase);
        let d = record.step_length;
        let mut failures = Vec::new();
        // the impacts in order, each between the phase that ends at it and the next
        let order: &[(&str, &str)] = if record.gait == 2 {
            &[("ds", "ss"), ("ss", "ds")]
        } else {
            &[("ss", "ss")]
        };
        if record.impacts.len() != order.len() || samples.is_empty() {
            failures.push(format!(
                "the record has {} impacts and {} samples (gait {} has {})",
                record.impacts.len(),
                samples.len(),
                record.gait,
                order.len()
            ));
        }
        let n_impacts = record.impacts.len();
        for (i, (imp, (before, after))) in record.impacts.iter().zip(order).enumerate() {
            let (x, xm, xp) = (&imp.x, &imp.xd_minus, &imp.impact.xd_plus);
            if let Some(s) = last_of(before) {
                push(
                    &format!("{before}_end -> {}_impact", imp.name),
                    imp.t,
                    (&s.x, &s.xd),
                    (x, xm),
                );
            }
            if i + 1 == n_impacts {
                // the step's end: relabelled, the next step's first sample
                if let Some(s) = samples.first() {
                    let (y, yd) = (relabel(biped, x, d), relabel(biped, xp, 0.0));
                    push(
                        &format!("{}_impact -> next_step", imp.name),
                        imp.t,
                        (&y, &yd),
                        (&s.x, &s.xd),
                    );
                }
            } else if let Some(s) = first_of(after) {
                push(
                    &format!("{}_impact -> {after}_start", imp.name),
                    imp.t,
                    (x, xp),
                    (&s.x, &s.xd),
                );
            }
        }
        let max_position_jump = boundaries.iter().map(|b| b.position).fold(0.0, f64::max);
        let max_velocity_jump = boundaries.iter().map(|b| b.velocity).fold(0.0, f64::max);
        // The energy balance, its work on the finer grid if there is one.
        let grid = fine.map_or(record, |f| f.0);
        let energy = |s: &Sample| s.kinetic + s.potential;
        let mut phases = Vec::new();
        let (mut work, mut positive_work) = (0.0, 0.0);
        for phase in ["ds", "ss"] {
            let ph: Vec<&Sample> = grid.samples.iter().filter(|s| s.phase == phase).collect();
            if ph.len() < 2 {
                continue;
            }
            let w = integrate(&ph, |s| {
                s.torques
                    .iter()
                    .zip(&s.joint_speeds)
                    .map(|(g, w)| g * w)
                    .sum()
            });
            positive_work += trapezoid(&ph, |s| {
                s.torques
                    .iter()
                    .zip(&s.joint_speeds)
                    .map(|(g, w)| (g * w).max(0.0))
                    .sum()
            });
            work += w;
            phases.push(PhaseEnergy {
                phase: phase.to_string(),
                work: w,
                energy_change: energy(ph[ph.len() - 1]) - energy(ph[0]),
            });
        }
        let impact_losses: f64 = record
            .impacts
            .iter()
            .map(|i| i.impact.kinetic[0] - i.impact.kinetic[1])
            .sum();
        let energy_start = samples.first().map_or(f64::NAN, energy);
        let energy_end = record.impacts.last().map_or(f64::NAN, |i| {
            let ok = i.x.len() == biped.n();
            i.impact.kinetic[1]
                + if ok {
                    biped.potential_energy(&i.x)
                } else {
                    f64::NAN
                }
        });
        // Around the cycle: the next step starts from the record's first sample (the
        // cyclic gait's E(T) = E(0)), so every discrepancy along the way, within a phase
        // (quadrature), across a boundary (a jump) or at the cycle's closure (the
        // relabelled post-impact state against the first sample), adds up to L - W.
        let energy_residual = impact_losses - work;
        let closure_gap = energy_start - energy_end;
        let energy_residual_relative = energy_residual.abs() / positive_work.max(f64::MIN_POSITIVE);
        if !(max_position_jump <= JUMP_TOLERANCE && max_velocity_jump <= JUMP_TOLERANCE) {
            for b in &boundaries {
                if !(b.position <= JUMP_TOLERANCE && b.velocity <= JUMP_TOLERANCE) {
                    failures.push(format!(
                        "the state jumps at {} (t = {:.6} s): {} in x, {} in x' (at most \
                         {JUMP_TOLERANCE:e})",
                        b.name,
                        b.t,
                        num(b.position, 3),
                        num(b.velocity, 3)
                    ));
                }
            }
        }
        if energy_residual_relative.is_nan() || energy_residual_relative > ENERGY_TOLERANCE {
            failures.push(format!(
                "the step's energy does not balance: E(T) - E(0) - W + L = {} J, {} of the \
                 energy input {} J (at most {ENERGY_TOLERANCE:e})",
                num(energy_residual, 3),
                num(energy_residual_relative, 3),
                fixed(positive_work, 4),
            ));
        }
        StepPhysics {
            boundaries,
            max_position_jump,
            max_velocity_jump,
            energy_start,
            energy_end,
            work,
            positive_work,
            impact_losses,
            energy_residual,
            closure_gap,
            energy_residual_relative,
            phases,
            grid_factor: fine.map_or(1, |f| f.1),
            criterion_fine: fine.map(|f| f.0.criterion),
            physical: failures.is_empty(),
            failures,
        }
    }

    /// Every boundary continuous but the energy unbalanced: worth integrating again on a
    /// finer grid ([`ENERGY_REFINE_FACTOR`]).
    pub fn only_energy_fails(&self) -> bool {
        !self.physical
            && self.max_position_jump <= JUMP_TOLERANCE
            && self.max_velocity_jump <= JUMP_TOLERANCE
    }

    /// One line for a summary: jumps, energy residual, the finer grid's `C_W` (a number
    /// that is not finite, as of a step with huge parameters, printed `-`).
    pub fn summary_line(&self, criterion: f64) -> String {
        let fine = match self.criterion_fine {
            Some(c) if c.is_finite() && criterion.is_finite() => format!(
                ", C_W on the {}x grid {c:.4} ({:+.3}%)",
                self.grid_factor,
                100.0 * (c - criterion) / criterion.abs().max(f64::MIN_POSITIVE)
            ),
            Some(_) => format!(", C_W on the {}x grid -", self.grid_factor),
            None => ", the finer grid cannot be assembled".into(),
        };
        format!(
            "{}: boundary jumps {} (x) {} (x'), energy residual {} J ({} of {} J in){fine}",
            if self.physical {
                "physical"
            } else {
                "NOT PHYSICAL"
            },
            num(self.max_position_jump, 1),
            num(self.max_velocity_jump, 1),
            num(self.energy_residual, 2),
            num(self.energy_residual_relative, 1),
            fixed(self.positive_work, 3),
        )
    }
}

/// `x` in exponent form with `digits` decimals (`-` when not finite).
fn num(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$e}")
    } else {
        "-".into()
    }
}

/// `x` with `digits` decimals (`-` when not finite).
fn fixed(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "-".into()
    }
}

/// `∫ f` over a phase's equally spaced samples: Simpson's rule with one Richardson step
/// (Boole's accuracy) when the interval count is a multiple of 4, Simpson's when it is
/// even, the trapezoid rule otherwise.
fn integrate(s: &[&Sample], f: impl Fn(&Sample) -> f64) -> f64 {
    let m = s.len() - 1;
    let h = (s[m].t - s[0].t) / m as f64;
    let v: Vec<f64> = s.iter().map(|x| f(x)).collect();
    let simpson = |step: usize| -> f64 {
        let n = m / step;
        let mut acc = v[0] + v[m];
        for k in 1..n {
            acc += if k % 2 == 1 { 4.0 } else { 2.0 } * v[k * step];
        }
        acc * h * step as f64 / 3.0
    };
    if m.is_multiple_of(4) {
        let (fine, coarse) = (simpson(1), simpson(2));
        fine + (fine - coarse) / 15.0
    } else if m.is_multiple_of(2) {
        simpson(1)
    } else {
        trapezoid(s, f)
    }
}

/// The trapezoid rule over a phase's samples.
fn trapezoid(s: &[&Sample], f: impl Fn(&Sample) -> f64) -> f64 {
    s.windows(2)
        .map(|w| 0.5 * (w[1].t - w[0].t) * (f(w[0]) + f(w[1])))
        .sum()
}
