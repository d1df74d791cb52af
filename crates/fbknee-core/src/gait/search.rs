//! Basin-aware multistart (issue 19): starts that differ in discrete structure (the side
//! of the flexion of maximum reach each step-end knee ends on, gait 2's `T_DS`, the
//! built-in start's step length), a small Latin-hypercube design around the built-in
//! start screened by one evaluation each, and a pool of warm starts (other variants'
//! optima), each run by [`optimize_chart`] for a few SQP iterations first; starts clearly
//! heading to a worse basin are cut there, the others run to their end. The built-in
//! start (start 0) runs whole, exactly as [`super::optimize::optimize`] runs it with
//! [`SearchSettings::builtin_starts`] perturbation starts (gait 2: four, the CLI's
//! default), so the search never ends above that run. The optima are
//! clustered into basins and reported with a certificate of the search (how many starts
//! reached the best). Deterministic and independent of the thread count: starts run in
//! parallel (rayon) and every decision compares their results in start order.
//!
//! The method, its defaults and measurements: docs/SEARCH.md.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::optimize::{
    optimize_chart_interruptible, refine_between_samples, OptimizeResult, OptimizeSettings,
};
use super::problem::GaitProblem;
use super::siblings::sibling_optima;
use super::{initial::initial_guess, Gait, GaitKind};
use crate::error::{Error, Result};
use crate::interrupt::Interrupt;
use crate::kinematics::leg::FlexionBranch;
use crate::optim::Status;

/// Settings of [`search`]. Every field has a default (`#[serde(default)]`: a settings file
/// may name only what it changes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SearchSettings {
    /// The settings of every SQP run (its `starts` is ignored: each start of the search is
    /// one run, but for start 0, see `builtin_starts`). Default:
    /// [`OptimizeSettings::default`].
    pub optimize: OptimizeSettings,
    /// Start 0, the built-in start, runs whole as [`super::optimize::optimize`] with this
    /// many perturbation starts (gait 1), so the search never ends above that run.
    /// Default 1.
    pub builtin_starts: usize,
    /// `builtin_starts` for gait 2. Default 4, the CLI's default multistart: gait 2's
    /// basins are many and close (docs/SEARCH.md), so the search keeps today's default as
    /// its floor.
    pub builtin_starts_gait2: usize,
    /// Try every combination of three levels of the step-end knee flexions (`theta1(T)`,
    /// `theta2(T)`): the built-in start's, the flexion of the same leg length on the other
    /// side of `theta*`, and the straight knee (the flexion's lower bound, `knee_min_deg`);
    /// levels that coincide or leave the bounds are dropped, the built-in start's
    /// combination is start 0. Default true.
    pub branches: bool,
    /// Factors on the built-in start's step length (hip moved with it at the same stance
    /// leg length; a start that cannot be assembled is skipped). Default `[0.85, 1.15]`.
    pub step_factors: Vec<f64>,
    /// Gait 2: double-support durations (s) of extra starts, each the built-in start with
    /// its `T_DS` replaced. Default `[0.02, 0.1, 0.2]` (the built-in start has 0.05; the
    /// optima found so far sit at the bound 0.01).
    pub t_ds: Vec<f64>,
    /// Points of the Latin-hypercube design. Default 32.
    pub design_points: usize,
    /// Half-width of the design's box around the built-in start, in scaled chart units
    /// (0.1 rad for angles, 1 rad/s for velocities, 0.05 s for `T_DS`), cut to the chart's
    /// bounds. Default 0.5 (five times the perturbation of [`OptimizeSettings`]).
    pub design_radius: f64,
    /// Design points kept after screening (the best by largest violation, then `C_W`).
    /// Default 3.
    pub design_keep: usize,
    /// Seed of the design. Default 1.
    pub seed: u64,
    /// SQP iterations of every start but the built-in one before the cut (gait 1). Default
    /// 15 (a gait-1 start converges in 20-30). With at least `optimize.sqp.max_iterations`
    /// no start is cut.
    pub probe_iterations: usize,
    /// The cut (gait 1): after the probe, a start whose returned point is feasible and
    /// whose `C_W` exceeds the best feasible probe's by more than this relative margin
    /// stops there. Default 0.25; `inf`: no cut.
    pub cut_margin: f64,
    /// `probe_iterations` for gait 2. Default 30 (its starts take 60-300 iterations).
    pub probe_iterations_gait2: usize,
    /// `cut_margin` for gait 2. Default 1.0: after 15-30 iterations a gait-2 start is
    /// still 1.5-5 times above its optimum, so only starts at more than twice the best
    /// probe are cut.
    pub cut_margin_gait2: f64,
    /// Two optima are one basin if their `C_W` agree to this relative tolerance, their
    /// knee branches agree and their postures are within `basin_distance`. Default 1e-3.
    pub basin_tolerance: f64,
    /// Start from the optima of the model's other knee variants for the same gait, speed
    /// and grid ([`super::siblings::sibling_optima`]: gait 1 the other knee kinds, motor
    /// places and mass rules, gait 2 the other knee kinds; one start each, computed
    /// before the starts run): the open knee's lower gait-1 basins are reached only from
    /// other knees' optima (docs/SEARCH.md). Default true.
    pub siblings: bool,
    /// Largest distance between two optima of one basin: max norm over the chart's
    /// angles and flexions (not velocities, `T_DS` or the rear-toe force, along which
    /// gait 2's optima lie in flat valleys), in scaled units (0.1 rad). Default 1.0.
    pub basin_distance: f64,
}

/// Starts of a run from one start (the built-in or a given one, and its perturbations)
/// when the caller chose none: 1 for gait 1, [`crate::sweep::DEFAULT_STARTS_GAIT2`] (4)
/// for gait 2, which needs a multistart. The one rule of `fbknee optimize --starts`,
/// `fbknee.optimize(starts=None)` (with or without the search) and the search's start 0
/// ([`SearchSettings::builtin_starts`]).
pub fn default_starts(kind: GaitKind) -> usize {
    match kind {
        GaitKind::One => 1,
        GaitKind::Two => crate::sweep::DEFAULT_STARTS_GAIT2,
    }
}

impl Default for SearchSettings {
    fn default() -> Self {
        SearchSettings {
            optimize: OptimizeSettings::default(),
            builtin_starts: default_starts(GaitKind::One),
            builtin_starts_gait2: default_starts(GaitKind::Two),
            branches: true,
            step_factors: vec![0.85, 1.15],
            t_ds: vec![0.02, 0.1, 0.2],
            design_points: 32,
            design_radius: 0.5,
            design_keep: 3,
            seed: 1,
            siblings: true,
            probe_iterations: 15,
            cut_margin: 0.25,
            probe_iterations_gait2: 30,
            cut_margin_gait2: 1.0,
            basin_tolerance: 1e-3,
            basin_distance: 1.0,
        }
    }
}

impl SearchSettings {
    /// Refuses settings no search can run with (typed errors naming the field).
    pub fn validate(&self) -> Result<()> {
        if self.probe_iterations == 0 || self.probe_iterations_gait2 == 0 {
            return Err(Error::invalid("probe_iterations", 0.0, "at least 1"));
        }
        if self.builtin_starts == 0 || self.builtin_starts_gait2 == 0 {
            return Err(Error::invalid("builtin_starts", 0.0, "at least 1"));
        }
        if self.optimize.sqp.max_iterations == 0 {
            return Err(Error::invalid("sqp.max_iterations", 0.0, "at least 1"));
        }
        for &f in &self.step_factors {
            if !(f.is_finite() && f > 0.0) {
                return Err(Error::invalid("step_factors", f, "must be finite and > 0"));
            }
        }
        for &t in &self.t_ds {
            if !(t.is_finite() && (super::gait2::MIN_T_DS..=1.0).contains(&t)) {
                return Err(Error::invalid(
                    "t_ds",
                    t,
                    format!("must lie in [{}, 1] s", super::gait2::MIN_T_DS),
                ));
            }
        }
        if self.design_points > MAX_DESIGN_POINTS {
            return Err(Error::invalid(
                "design_points",
                self.design_points as f64,
                format!("at most {MAX_DESIGN_POINTS}"),
            ));
        }
        if self.design_keep > self.design_points {
            return Err(Error::invalid(
                "design_keep",
                self.design_keep as f64,
                format!("at most design_points ({})", self.design_points),
            ));
        }
        if !(self.design_radius.is_finite() && self.design_radius >= 0.0) {
            return Err(Error::invalid(
                "design_radius",
                self.design_radius,
                "must be finite and >= 0",
            ));
        }
        for (name, v) in [
            ("cut_margin", self.cut_margin),
            ("cut_margin_gait2", self.cut_margin_gait2),
        ] {
            if v.is_nan() || v < 0.0 {
                return Err(Error::invalid(name, v, "must be >= 0 (inf: no cut)"));
            }
        }
        for (name, v) in [
            ("basin_tolerance", self.basin_tolerance),
            ("basin_distance", self.basin_distance),
        ] {
            if v.is_nan() || v < 0.0 {
                return Err(Error::invalid(name, v, "must be >= 0"));
            }
        }
        Ok(())
    }
}

/// Which side of the flexion of maximum reach `theta*` a knee flexion lies on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KneeSide {
    /// Below `theta*` (towards hyper-extension).
    Extended,
    /// At or above `theta*` (bent forward; where the smallest non-negative flexion of
    /// SPEC §9 lies for a knee with `theta* <= 0`).
    Flexed,
}

impl KneeSide {
    /// The side of flexion `theta` given `theta*` (`Flexed` at `theta*` itself).
    pub fn of(theta: f64, theta_star: f64) -> Self {
        if theta >= theta_star {
            KneeSide::Flexed
        } else {
            KneeSide::Extended
        }
    }

    /// `extended` or `flexed` (as in result files).
    pub fn name(self) -> &'static str {
        match self {
            KneeSide::Extended => "extended",
            KneeSide::Flexed => "flexed",
        }
    }

    /// `ext` or `flex`.
    pub fn short(self) -> &'static str {
        match self {
            KneeSide::Extended => "ext",
            KneeSide::Flexed => "flex",
        }
    }
}

/// Where a start of the search comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartOrigin {
    /// The built-in start ([`initial_guess`]).
    Builtin,
    /// The built-in start with its step-end flexions set to `values` (rad), on `sides` of
    /// `theta*` (in the order of [`SearchResult::step_end_flexions`]).
    Flexions {
        /// The flexions.
        values: Vec<f64>,
        /// Their sides of `theta*`.
        sides: Vec<KneeSide>,
    },
    /// The built-in start with its step length times this factor.
    StepLength(f64),
    /// The built-in start with this `T_DS` (s; gait 2).
    DoubleSupport(f64),
    /// Point `k` of the Latin-hypercube design (kept by the screening).
    Design(usize),
    /// Entry `k` of the warm-start pool of public parameters.
    Pool(usize),
    /// Entry `k` of the warm-start pool of charts ([`search_with_charts`]).
    PoolChart(usize),
    /// The optimum of the same gait on the knee variant of this name
    /// ([`SearchSettings::siblings`], [`super::siblings::variant_name`]).
    Sibling(String),
}

impl std::fmt::Display for StartOrigin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StartOrigin::Builtin => write!(f, "built-in"),
            StartOrigin::Flexions { values, sides } => {
                let v: Vec<String> = values
                    .iter()
                    .zip(sides)
                    .map(|(v, s)| format!("{v:.3} {}", s.short()))
                    .collect();
                write!(f, "knees {}", v.join("/"))
            }
            StartOrigin::StepLength(x) => write!(f, "step x{x}"),
            StartOrigin::DoubleSupport(t) => write!(f, "T_DS {t}"),
            StartOrigin::Design(k) => write!(f, "design {k}"),
            StartOrigin::Pool(k) => write!(f, "pool {k}"),
            StartOrigin::PoolChart(k) => write!(f, "pool chart {k}"),
            StartOrigin::Sibling(k) => write!(f, "optimum of {k}"),
        }
    }
}

/// How a start ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartOutcome {
    /// Ran to its end (converged or not): it belongs to a basin.
    Finished,
    /// Stopped after the probe by the cut ([`SearchSettings::cut_margin`]).
    Cut,
    /// Its SQP refused the start or failed with an error (see [`SearchStart::error`]).
    Failed,
    /// Ran to its end at a point that does not prove its physics (a jump at a phase
    /// boundary or an unbalanced energy, [`super::physics`]): not an answer, so in no
    /// basin (unless no start proves it, when the basins are these).
    Unphysical,
}

impl StartOutcome {
    /// `finished`, `cut` or `failed` (as in result files).
    pub fn name(self) -> &'static str {
        match self {
            StartOutcome::Finished => "finished",
            StartOutcome::Cut => "cut",
            StartOutcome::Failed => "failed",
            StartOutcome::Unphysical => "unphysical",
        }
    }
}

/// One start of the search.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SearchStart {
    /// Start index (the order every comparison uses).
    pub index: usize,
    /// Where it comes from.
    pub origin: StartOrigin,
    /// How it ended.
    pub outcome: StartOutcome,
    /// `C_W` after the probe (NaN if it failed).
    pub probe_criterion: f64,
    /// Largest constraint value after the probe (NaN if it failed).
    pub probe_max_violation: f64,
    /// `C_W` at the point it returned (the probe's if cut; NaN if it failed).
    pub criterion: f64,
    /// Largest constraint value there.
    pub max_violation: f64,
    /// Within [`OptimizeSettings::feasibility_tolerance`] there.
    pub feasible: bool,
    /// SQP status of its last run (None if it failed).
    pub status: Option<Status>,
    /// SQP iterations, probe and continuation.
    pub iterations: usize,
    /// Its basin (an index into [`SearchResult::basins`]) if it finished.
    pub basin: Option<usize>,
    /// Why it failed, or why its point is not physical ([`StartOutcome::Unphysical`]).
    pub error: Option<String>,
}

/// A distinct local optimum: the finished starts whose optima agree in `C_W` (relative
/// [`SearchSettings::basin_tolerance`]), knee branches and chart (within
/// [`SearchSettings::basin_distance`]). Its values are those of its best member.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Basin {
    /// `C_W` of the best member.
    pub criterion: f64,
    /// Every constraint within tolerance there, and its physics proven.
    pub feasible: bool,
    /// Its record proves its physics ([`OptimizeResult::physical`]; false only when no
    /// start of the search did).
    pub physical: bool,
    /// Largest constraint value there.
    pub max_violation: f64,
    /// SQP status of the best member.
    pub status: Status,
    /// Side of `theta*` of every knee flexion of the chart (in the order of
    /// [`SearchResult::flexion_names`]).
    pub branches: Vec<KneeSide>,
    /// Gait 2: the double-support duration (s).
    pub t_ds: Option<f64>,
    /// Step length (m).
    pub step_length: f64,
    /// How many starts reached it.
    pub reached: usize,
    /// Those starts, in order.
    pub members: Vec<usize>,
    /// The best member.
    pub best_start: usize,
    /// The best member's chart (a warm start for other searches: [`super::optimize`]'s
    /// public parameters may not carry it, SPEC §9).
    pub chart: Vec<f64>,
    /// The best member's public parameters.
    pub params: Vec<f64>,
    /// `C_W` of its optimum refined between the samples, where the search refined it (the
    /// leading basins, [`OptimizeSettings::refine`]); the other fields are the samples-only
    /// optimum's.
    pub refined_criterion: Option<f64>,
}

/// What the search tried and how much its best can be trusted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Certificate {
    /// Starts whose SQP ran (finished, cut or failed).
    pub starts_run: usize,
    /// Starts that ran to their end.
    pub starts_finished: usize,
    /// Starts cut after the probe.
    pub starts_cut: usize,
    /// Starts whose SQP failed with an error.
    pub starts_failed: usize,
    /// Starts that ran to their end at a point that does not prove its physics
    /// ([`StartOutcome::Unphysical`]): refused as basins.
    pub starts_unphysical: usize,
    /// Structured starts or pool entries that could not be built in this chart (a step
    /// out of reach, say), or that repeat an earlier start exactly; they never ran.
    pub starts_skipped: usize,
    /// Design points screened.
    pub design_screened: usize,
    /// Distinct local optima (basins).
    pub distinct_optima: usize,
    /// Starts that reached the best basin.
    pub best_reached: usize,
    /// Warning: the best basin was reached by one start only.
    pub best_reached_once: bool,
}

/// The outcome of [`search`].
#[derive(Debug, Clone, Serialize)]
pub struct SearchResult {
    /// The best start's full result (its own `starts`, `kept_start` and log are those of
    /// that start's last run; `elapsed_s` is that run's).
    pub best: OptimizeResult,
    /// Index of the best start.
    pub best_start: usize,
    /// The basins, best first (feasible before infeasible, then by `C_W`; infeasible ones
    /// by violation).
    pub basins: Vec<Basin>,
    /// Every start that ran, in order.
    pub starts: Vec<SearchStart>,
    /// The certificate.
    pub certificate: Certificate,
    /// Names of the chart's knee flexions (`theta*` entries), the order of
    /// [`Basin::branches`].
    pub flexion_names: Vec<String>,
    /// Names of the step-end flexions, the order of [`StartOrigin::Flexions`].
    pub step_end_flexions: Vec<String>,
    /// The flexion of maximum reach (rad).
    pub theta_star: f64,
    /// Gait evaluations over every start (screening included).
    pub evaluations: usize,
    /// Wall time (s; reported, never used for a decision).
    pub elapsed_s: f64,
    /// The search was interrupted ([`search_interruptible`]): the starts under way stopped
    /// within one SQP iteration (status [`Status::Interrupted`]), none was cut or
    /// continued after the request, starts not begun by then did not run (failed, with
    /// the error [`NOT_STARTED`]), and the basins are those of the points reached.
    pub interrupted: bool,
}

impl SearchResult {
    /// The basin table as text, one line per basin (for reports and examples).
    pub fn basin_table(&self) -> String {
        let mut s = String::new();
        s.push_str(&format!(
            "{:>3} {:>12} {:>5} {:>9} {:>8} {:>7} {:>7} {}\n",
            "#",
            "C_W",
            "feas",
            "max viol",
            "reached",
            "d (m)",
            "T_DS",
            self.flexion_names.join(" ")
        ));
        for (i, b) in self.basins.iter().enumerate() {
            let br: Vec<&str> = b.branches.iter().map(|s| s.short()).collect();
            s.push_str(&format!(
                "{:>3} {:>12.4} {:>5} {:>9.1e} {:>8} {:>7.4} {:>7} {}\n",
                i,
                b.criterion,
                if b.feasible { "yes" } else { "no" },
                b.max_violation,
                b.reached,
                b.step_length,
                b.t_ds.map_or("-".to_string(), |t| format!("{t:.4}")),
                br.join(" ")
            ));
        }
        s
    }
}

/// SplitMix64: the design's deterministic generator.
fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform number in [0, 1) (53 bits).
fn unit(state: &mut u64) -> f64 {
    (splitmix(state) >> 11) as f64 / (1u64 << 53) as f64
}

/// A Latin-hypercube design of `n` points in `[0, 1)^m`: in every coordinate each of the
/// `n` strata `[i/n, (i+1)/n)` holds exactly one point (a Fisher-Yates permutation per
/// coordinate), jittered uniformly inside its stratum. Deterministic in `seed`.
pub fn latin_hypercube(n: usize, m: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut state = seed ^ 0x5DEE_CE66_D1CE_4E5B;
    let mut pts = vec![vec![0.0; m]; n];
    for j in 0..m {
        let mut perm: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let k = (splitmix(&mut state) % (i as u64 + 1)) as usize;
            perm.swap(i, k);
        }
        for (i, p) in pts.iter_mut().enumerate() {
            p[j] = (perm[i] as f64 + unit(&mut state)) / n as f64;
        }
    }
    pts
}

/// Indices of the chart's knee flexions.
fn flexion_indices(prob: &GaitProblem) -> Vec<usize> {
    prob.chart_names()
        .iter()
        .enumerate()
        .filter(|(_, n)| n.starts_with("theta"))
        .map(|(i, _)| i)
        .collect()
}

/// Indices of the step-end flexions (`theta1(T)`, `theta2(T)`).
fn step_end_indices(prob: &GaitProblem) -> Vec<usize> {
    prob.chart_names()
        .iter()
        .enumerate()
        .filter(|(_, n)| n.starts_with("theta") && n.ends_with("(T)"))
        .map(|(i, _)| i)
        .collect()
}

/// Gait 2: the double support's rear knee is the heel strike's stance knee and stays on
/// its side of `theta*` (the chart's branch rule, [`GaitProblem`]): a start that moves
/// `theta1(T)` across `theta*` moves `theta_rear(T_DS)` to the same leg length on that
/// side too, so that it does not begin against `ds.rear_knee_end_side`.
fn rear_knee_with_heel_strike(
    gait: &Gait,
    prob: &GaitProblem,
    z: &mut [f64],
    lo: &[f64],
    hi: &[f64],
) {
    let names = prob.chart_names();
    let (Some(r), Some(s)) = (
        names.iter().position(|n| *n == "theta_rear(T_DS)"),
        names.iter().position(|n| *n == "theta1(T)"),
    ) else {
        return;
    };
    let ts = gait.leg().max_reach().0;
    if KneeSide::of(z[r], ts) != KneeSide::of(z[s], ts) {
        if let Some(t) = other_side(gait, z[r], lo[r], hi[r]) {
            z[r] = t;
        }
    }
}

/// The flexion of the same leg length as `theta` on the other side of `theta*`, within
/// `[lo, hi]`; None if that side has no room there (a revolute knee, `theta* = 0`, with
/// the lower bound 0).
fn other_side(gait: &Gait, theta: f64, lo: f64, hi: f64) -> Option<f64> {
    let leg = gait.leg();
    let ts = leg.max_reach().0;
    let side = KneeSide::of(theta, ts);
    let branch = match side {
        KneeSide::Flexed => FlexionBranch::Extended,
        KneeSide::Extended => FlexionBranch::Flexed,
    };
    let len = leg.length(theta).ok()?;
    let mut t = leg.flexion_for_length(len, branch).ok()?.clamp(lo, hi);
    if KneeSide::of(t, ts) == side {
        // the same length lies beyond the bound: the other side's nearest usable flexion
        t = match side {
            KneeSide::Flexed => 0.5 * (lo + ts),
            KneeSide::Extended => ts,
        };
        if !(lo..=hi).contains(&t) || KneeSide::of(t, ts) == side {
            return None;
        }
    }
    Some(t)
}

/// The built-in start's public parameters with the step length times `factor` (the hip
/// moved with it, at the same distance from the stance ankle).
fn scaled_step(gait: &Gait, p0: &[f64], factor: f64) -> Option<Vec<f64>> {
    let names = gait.parameter_names();
    let at = |n: &str| names.iter().position(|x| *x == n);
    let (ix, iy, id) = (at("x_h(T)")?, at("y_h(T)")?, at("d")?);
    let mut p = p0.to_vec();
    let len = p[ix].hypot(p[iy]);
    p[ix] *= factor;
    p[id] *= factor;
    if p[ix].abs() >= len {
        return None;
    }
    p[iy] = (len * len - p[ix] * p[ix]).sqrt();
    Some(p)
}

/// [`SearchStart::error`] of a start that an interruption kept from beginning.
pub const NOT_STARTED: &str = "not started: the search was interrupted";

/// One start's runs: probe, then (unless cut) continuation.
struct Run {
    probe: Option<OptimizeResult>,
    last: Option<OptimizeResult>,
    error: Option<String>,
    cut: bool,
}

/// `(feasible, criterion, violation)` ordering of [`super::optimize`]: feasible first,
/// then lower `C_W`; among infeasible points lower violation. True if `a` is strictly
/// better than `b`.
fn better(a: (bool, f64, f64), b: (bool, f64, f64)) -> bool {
    match (a.0, b.0) {
        (true, false) => true,
        (false, true) => false,
        (true, true) => a.1 < b.1,
        (false, false) => a.2 < b.2,
    }
}

fn key(r: &OptimizeResult) -> (bool, f64, f64) {
    (r.feasible, r.criterion, r.record.max_violation)
}

/// Most points of the search's screened design (each is one gait evaluation; a co-design's
/// each a linkage at every speed): the bound of every front end.
pub const MAX_DESIGN_POINTS: usize = 10_000;

/// Most basins whose optima the search refines between the samples
/// ([`OptimizeSettings::refine`]).
const REFINED_BASINS: usize = 3;

/// Runs each start in `items` through `f`, in parallel unless `sequential`, in order.
fn map_starts<T: Sync, U: Send>(
    items: &[T],
    sequential: bool,
    f: impl Fn(&T) -> U + Sync + Send,
) -> Vec<U> {
    if sequential {
        items.iter().map(f).collect()
    } else {
        items.par_iter().map(f).collect()
    }
}

/// The basin-aware multistart on `gait` (see the module docs and docs/SEARCH.md), with
/// `pool` as extra warm starts (public parameter vectors of this gait's length, such as
/// other knee variants' optima at the same speed; an entry that cannot be assembled in
/// this chart is skipped and counted in [`Certificate::starts_skipped`]).
///
/// Bad settings or a pool entry of the wrong length or with non-finite values are an
/// `Err`; so is a gait whose built-in start cannot be built (pass starts of your own to
/// [`super::optimize::optimize`] there) and a search where no start could run.
pub fn search(gait: &Gait, settings: &SearchSettings, pool: &[Vec<f64>]) -> Result<SearchResult> {
    search_with_charts(gait, settings, pool, &[])
}

/// [`search`] with a second pool of warm starts given as charts ([`OptimizeResult::chart`]
/// of this gait, any knee variant: the chart holds joint angles and flexions, which the
/// public parameters of another knee do not carry; measured in docs/SEARCH.md, the other
/// knees' optima reach lower basins from their charts than from their parameters). A
/// chart value outside this gait's bounds is cut to them.
pub fn search_with_charts(
    gait: &Gait,
    settings: &SearchSettings,
    pool: &[Vec<f64>],
    chart_pool: &[Vec<f64>],
) -> Result<SearchResult> {
    search_interruptible(gait, settings, pool, chart_pool, None)
}

/// [`search_with_charts`] that stops within one SQP iteration of every start once
/// `interrupt` is requested: no start is cut, continued or begun after the request (but
/// start 0), the basins are those of the points the starts returned (status
/// [`Status::Interrupted`] where they stopped) and [`SearchResult::interrupted`] is set. Its best is the best point
/// met, as [`super::optimize::optimize_interruptible`]'s.
pub fn search_interruptible(
    gait: &Gait,
    settings: &SearchSettings,
    pool: &[Vec<f64>],
    chart_pool: &[Vec<f64>],
    interrupt: Option<&Interrupt>,
) -> Result<SearchResult> {
    let optimize_chart = |g: &Gait, z: &[f64], s: &OptimizeSettings| {
        optimize_chart_interruptible(g, z, s, interrupt)
    };
    let stopped = || interrupt.is_some_and(Interrupt::is_requested);
    settings.validate()?;
    let t0 = std::time::Instant::now();
    let n = gait.n_params();
    for (what, list) in [("pool", pool), ("chart pool", chart_pool)] {
        for (k, p) in list.iter().enumerate() {
            if p.len() != n || p.iter().any(|v| !v.is_finite()) {
                return Err(Error::invalid(
                    format!("{what}[{k}]"),
                    p.len() as f64,
                    format!("needs {n} finite values"),
                ));
            }
        }
    }
    let prob = GaitProblem::new(gait.clone())?;
    let mut evaluations = 1;
    let (lo, hi) = prob.chart_bounds();
    let (lo, hi) = (lo.to_vec(), hi.to_vec());
    let theta_star = gait.leg().max_reach().0;
    let p0 = initial_guess(gait)?;
    let z0 = prob.chart_from_params(&p0)?;

    // Structured starts, then the screened design, then the pool.
    let mut starts: Vec<(StartOrigin, Vec<f64>)> = vec![(StartOrigin::Builtin, z0.clone())];
    let mut skipped = 0;
    let ends = step_end_indices(&prob);
    if settings.branches {
        // per step-end flexion its levels: own, other side at the same length, straight
        let levels: Vec<Vec<f64>> = ends
            .iter()
            .map(|&j| {
                let mut v = vec![z0[j]];
                let cands = [other_side(gait, z0[j], lo[j], hi[j]), Some(lo[j])];
                for t in cands.into_iter().flatten() {
                    if !v.iter().any(|x| x.to_bits() == t.to_bits()) {
                        v.push(t);
                    }
                }
                v
            })
            .collect();
        let combos: usize = levels.iter().map(Vec::len).product();
        for c in 1..combos {
            let mut z = z0.clone();
            let mut values = Vec::new();
            let mut rest = c;
            for (b, &j) in ends.iter().enumerate() {
                let l = &levels[b];
                z[j] = l[rest % l.len()];
                rest /= l.len();
                values.push(z[j]);
            }
            let sides = values
                .iter()
                .map(|&t| KneeSide::of(t, theta_star))
                .collect();
            rear_knee_with_heel_strike(gait, &prob, &mut z, &lo, &hi);
            starts.push((StartOrigin::Flexions { values, sides }, z));
        }
    }
    for &f in &settings.step_factors {
        match scaled_step(gait, &p0, f).and_then(|p| prob.chart_from_params(&p).ok()) {
            Some(z) => starts.push((StartOrigin::StepLength(f), z)),
            None => skipped += 1,
        }
    }
    if gait.kind() == GaitKind::Two {
        if let Some(j) = prob.chart_names().iter().position(|n| *n == "T_DS") {
            for &t in &settings.t_ds {
                let mut z = z0.clone();
                z[j] = t;
                starts.push((StartOrigin::DoubleSupport(t), z));
            }
        }
    }
    // The design: scaled box around the built-in start, cut to the bounds.
    let y0 = prob.to_scaled(&z0);
    let (ylo, yhi) = (prob.to_scaled(&lo), prob.to_scaled(&hi));
    let design = latin_hypercube(settings.design_points, n, settings.seed);
    let sequential = settings.optimize.sqp.verbose;
    let screened: Vec<Option<(f64, f64, Vec<f64>)>> = map_starts(&design, sequential, |u| {
        let y: Vec<f64> = (0..n)
            .map(|j| {
                let a = (y0[j] - settings.design_radius).max(ylo[j]);
                let b = (y0[j] + settings.design_radius).min(yhi[j]);
                a + (b - a) * u[j]
            })
            .collect();
        let z = prob.from_scaled(&y);
        let e = prob.evaluate_chart(&z, false).ok()?;
        let viol = e.constraints.iter().fold(0.0f64, |m, &g| m.max(g));
        (e.criterion.is_finite() && viol.is_finite()).then_some((viol, e.criterion, z))
    });
    evaluations += settings.design_points;
    let tol = settings.optimize.feasibility_tolerance;
    let mut ranked: Vec<(usize, f64, f64, Vec<f64>)> = screened
        .into_iter()
        .enumerate()
        .filter_map(|(k, s)| s.map(|(v, c, z)| (k, v, c, z)))
        .collect();
    // by violation (all feasible points tie), then C_W, then index
    ranked.sort_by(|a, b| {
        a.1.max(tol)
            .total_cmp(&b.1.max(tol))
            .then(a.2.total_cmp(&b.2))
            .then(a.0.cmp(&b.0))
    });
    for (k, _, _, z) in ranked.into_iter().take(settings.design_keep) {
        starts.push((StartOrigin::Design(k), z));
    }
    for (k, p) in pool.iter().enumerate() {
        match prob.chart_from_params(p) {
            Ok(z) => starts.push((StartOrigin::Pool(k), z)),
            Err(_) => skipped += 1,
        }
    }
    for (k, z) in chart_pool.iter().enumerate() {
        let z: Vec<f64> = (0..n).map(|j| z[j].clamp(lo[j], hi[j])).collect();
        starts.push((StartOrigin::PoolChart(k), z));
    }
    if settings.siblings && !stopped() {
        let unrefined = OptimizeSettings {
            refine: false,
            ..settings.optimize.clone()
        };
        for sib in sibling_optima(gait, &unrefined, interrupt)? {
            evaluations += sib.evaluations;
            let z: Vec<f64> = (0..n).map(|j| sib.chart[j].clamp(lo[j], hi[j])).collect();
            starts.push((StartOrigin::Sibling(sib.name), z));
        }
    }
    // Identical starts run once (the first of them).
    let mut unique: Vec<(StartOrigin, Vec<f64>)> = Vec::new();
    for s in starts {
        let dup = unique.iter().any(|u| {
            u.1.iter()
                .zip(&s.1)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        });
        if dup {
            skipped += 1;
        } else {
            unique.push(s);
        }
    }
    let starts = unique;

    // Probe, cut, continue (the refinement between the samples waits for the best basin).
    let full = OptimizeSettings {
        starts: 1,
        refine: false,
        ..settings.optimize.clone()
    };
    let (probe_iterations, cut_margin, builtin_starts) = match gait.kind() {
        GaitKind::One => (
            settings.probe_iterations,
            settings.cut_margin,
            settings.builtin_starts,
        ),
        GaitKind::Two => (
            settings.probe_iterations_gait2,
            settings.cut_margin_gait2,
            settings.builtin_starts_gait2,
        ),
    };
    let builtin = OptimizeSettings {
        starts: builtin_starts,
        ..full.clone()
    };
    let max_it = full.sqp.max_iterations;
    let probing = probe_iterations < max_it;
    let mut probe_settings = full.clone();
    probe_settings.sqp.max_iterations = probe_iterations.min(max_it);
    let indexed: Vec<(usize, &Vec<f64>)> = starts.iter().map(|s| &s.1).enumerate().collect();
    // The built-in start runs whole, as `optimize` with `builtin_starts` runs it (so the
    // search is never worse than that), and is neither probed nor cut.
    let mut runs: Vec<Run> = map_starts(&indexed, sequential, |&(k, z)| {
        if k != 0 && stopped() {
            // after an interruption no other start begins (start 0 always runs: the
            // search then has a point to return)
            return Run {
                probe: None,
                last: None,
                error: Some(NOT_STARTED.into()),
                cut: false,
            };
        }
        let s = if k == 0 { &builtin } else { &probe_settings };
        match optimize_chart(gait, z, s) {
            Ok(r) => Run {
                probe: Some(r),
                last: None,
                error: None,
                cut: false,
            },
            Err(e) => Run {
                probe: None,
                last: None,
                error: Some(e.to_string()),
                cut: false,
            },
        }
    });
    // the reference: the best feasible probe (the built-in start's whole run would set
    // it lower than any probe can be)
    let best_probe = runs
        .iter()
        .skip(1)
        .filter_map(|r| r.probe.as_ref())
        .filter(|p| p.feasible)
        .map(|p| p.criterion)
        .fold(f64::INFINITY, f64::min);
    // after an interruption every start ends where its probe stopped
    let probing = probing && !stopped();
    for r in runs.iter_mut().skip(1) {
        if let Some(p) = &r.probe {
            let done = !probing || p.status == Status::Converged;
            r.cut = !done && p.feasible && p.criterion > best_probe * (1.0 + cut_margin);
        }
    }
    let mut rest = full.clone();
    rest.sqp.max_iterations = max_it.saturating_sub(probe_iterations).max(1);
    let indexed_runs: Vec<(usize, &Run)> = runs.iter().enumerate().collect();
    let continued: Vec<Option<std::result::Result<OptimizeResult, String>>> =
        map_starts(&indexed_runs, sequential, |&(k, r)| {
            let p = r.probe.as_ref()?;
            if k == 0 || r.cut || !probing || p.status == Status::Converged || stopped() {
                return None;
            }
            Some(optimize_chart(gait, &p.chart, &rest).map_err(|e| e.to_string()))
        });
    for (r, c) in runs.iter_mut().zip(continued) {
        match c {
            Some(Ok(x)) => r.last = Some(x),
            Some(Err(e)) => r.error = Some(e),
            None => {}
        }
    }

    // Summaries, the best start, basins.
    let flex = flexion_indices(&prob);
    let posture: Vec<usize> = prob
        .chart_names()
        .iter()
        .enumerate()
        .filter(|(_, n)| n.starts_with("q_") || n.starts_with("theta"))
        .map(|(i, _)| i)
        .collect();
    let mut summary: Vec<SearchStart> = Vec::new();
    let mut finished: Vec<(usize, OptimizeResult)> = Vec::new();
    let mut unphysical: Vec<(usize, OptimizeResult)> = Vec::new();
    for (k, (run, (origin, _))) in runs.into_iter().zip(starts).enumerate() {
        let probe_vals = run.probe.as_ref().map_or((f64::NAN, f64::NAN), |p| {
            (p.criterion, p.record.max_violation)
        });
        let mut s = SearchStart {
            index: k,
            origin,
            outcome: StartOutcome::Failed,
            probe_criterion: probe_vals.0,
            probe_max_violation: probe_vals.1,
            criterion: f64::NAN,
            max_violation: f64::NAN,
            feasible: false,
            status: None,
            iterations: 0,
            basin: None,
            error: run.error.clone(),
        };
        if let Some(p) = &run.probe {
            evaluations += p.evaluations;
            s.iterations = p.iterations;
        }
        if let Some(l) = &run.last {
            evaluations += l.evaluations;
            s.iterations += l.iterations;
        }
        let end = if run.error.is_some() {
            None
        } else {
            run.last.or(run.probe)
        };
        if let Some(r) = end {
            s.outcome = if run.cut {
                StartOutcome::Cut
            } else if !r.physical {
                StartOutcome::Unphysical
            } else {
                StartOutcome::Finished
            };
            s.criterion = r.criterion;
            s.max_violation = r.record.max_violation;
            s.feasible = r.feasible;
            s.status = Some(r.status);
            match s.outcome {
                StartOutcome::Finished => finished.push((k, r)),
                StartOutcome::Unphysical => {
                    // why: the record's failed tests
                    s.error = Some(r.record.physics.as_ref().map_or_else(
                        || "not physical: the record has no proof".to_string(),
                        |p| format!("not physical: {}", p.failures.join("; ")),
                    ));
                    unphysical.push((k, r))
                }
                _ => {}
            }
        }
        summary.push(s);
    }
    if finished.is_empty() {
        // no start proves its physics: the unphysical ones are all there is to report
        // (none is feasible, so none is an answer)
        finished = unphysical;
    }
    if finished.is_empty() {
        let why = summary
            .iter()
            .find_map(|s| s.error.clone())
            .unwrap_or_else(|| "every start was cut".into());
        return Err(Error::invalid(
            "search",
            summary.len() as f64,
            format!("no start finished ({why})"),
        ));
    }
    // Clustering in start order: a start joins the first basin whose first member it
    // matches.
    let mut groups: Vec<Vec<usize>> = Vec::new(); // indices into `finished`
    let sides = |r: &OptimizeResult| -> Vec<KneeSide> {
        flex.iter()
            .map(|&j| KneeSide::of(r.chart[j], theta_star))
            .collect()
    };
    for (i, (_, r)) in finished.iter().enumerate() {
        let y = prob.to_scaled(&r.chart);
        let found = groups.iter_mut().find(|g| {
            let q = &finished[g[0]].1;
            let yq = prob.to_scaled(&q.chart);
            let dist = posture
                .iter()
                .fold(0.0f64, |m, &j| m.max((y[j] - yq[j]).abs()));
            q.feasible == r.feasible
                && sides(q) == sides(r)
                && (q.criterion - r.criterion).abs()
                    <= settings.basin_tolerance * q.criterion.abs().max(r.criterion.abs())
                && dist <= settings.basin_distance
        });
        match found {
            Some(g) => g.push(i),
            None => groups.push(vec![i]),
        }
    }
    let t_ds_index = prob.chart_names().iter().position(|n| *n == "T_DS");
    let mut basins: Vec<Basin> = groups
        .iter()
        .map(|g| {
            let mut b = g[0];
            for &i in &g[1..] {
                if better(key(&finished[i].1), key(&finished[b].1)) {
                    b = i;
                }
            }
            let r = &finished[b].1;
            Basin {
                criterion: r.criterion,
                feasible: r.feasible,
                physical: r.physical,
                max_violation: r.record.max_violation,
                status: r.status,
                branches: sides(r),
                t_ds: t_ds_index.map(|j| r.chart[j]),
                step_length: r.record.step_length,
                reached: g.len(),
                members: g.iter().map(|&i| finished[i].0).collect(),
                best_start: finished[b].0,
                chart: r.chart.clone(),
                params: r.params.clone(),
                refined_criterion: None,
            }
        })
        .collect();
    // best first; a stable sort keeps equal basins in order of their first start
    basins.sort_by(|a, b| {
        let ka = (a.feasible, a.criterion, a.max_violation);
        let kb = (b.feasible, b.criterion, b.max_violation);
        if better(ka, kb) {
            std::cmp::Ordering::Less
        } else if better(kb, ka) {
            std::cmp::Ordering::Greater
        } else {
            std::cmp::Ordering::Equal
        }
    });
    // Feasible between the samples too (OptimizeSettings::refine): the best basin's optimum
    // refined; while it then costs more than the next basin's optimum did before its own
    // refinement, that one is refined too (at most REFINED_BASINS), and the best refined
    // one (the finer grid holding first, then C_W) leads the table.
    let take = |k: usize| -> Result<OptimizeResult> {
        finished
            .iter()
            .find(|(j, _)| *j == k)
            .map(|(_, r)| r.clone())
            .ok_or_else(|| Error::invalid("search", k as f64, "best start missing"))
    };
    let tol = settings.optimize.feasibility_tolerance;
    let mut best = take(basins[0].best_start)?;
    if settings.optimize.refine && best.feasible && !stopped() {
        let holds = |r: &OptimizeResult| r.feasible && r.record.max_violation_fine <= tol;
        best = refine_between_samples(gait, best, &settings.optimize, interrupt)?;
        basins[0].refined_criterion = Some(best.criterion);
        let mut lead = 0;
        for bi in 1..basins.len().min(REFINED_BASINS) {
            let b = &basins[bi];
            if !b.feasible || (holds(&best) && b.criterion >= best.criterion) || stopped() {
                break;
            }
            let r =
                refine_between_samples(gait, take(b.best_start)?, &settings.optimize, interrupt)?;
            basins[bi].refined_criterion = Some(r.criterion);
            let wins = match (holds(&r), holds(&best)) {
                (true, false) => true,
                (false, true) => false,
                _ => r.feasible && r.criterion < best.criterion,
            };
            if wins {
                best = r;
                lead = bi;
            }
        }
        if lead > 0 {
            let b = basins.remove(lead);
            basins.insert(0, b);
        }
    }
    for (bi, b) in basins.iter().enumerate() {
        for &m in &b.members {
            summary[m].basin = Some(bi);
        }
    }
    let best_start = basins[0].best_start;
    let count = |o: StartOutcome| summary.iter().filter(|s| s.outcome == o).count();
    let certificate = Certificate {
        starts_run: summary.len(),
        starts_finished: count(StartOutcome::Finished),
        starts_cut: count(StartOutcome::Cut),
        starts_failed: count(StartOutcome::Failed),
        starts_unphysical: count(StartOutcome::Unphysical),
        starts_skipped: skipped,
        design_screened: settings.design_points,
        distinct_optima: basins.len(),
        best_reached: basins[0].reached,
        best_reached_once: basins[0].reached == 1,
    };
    Ok(SearchResult {
        best,
        best_start,
        basins,
        starts: summary,
        certificate,
        flexion_names: flex
            .iter()
            .map(|&j| prob.chart_names()[j].to_string())
            .collect(),
        step_end_flexions: ends
            .iter()
            .map(|&j| prob.chart_names()[j].to_string())
            .collect(),
        theta_star,
        evaluations,
        elapsed_s: t0.elapsed().as_secs_f64(),
        interrupted: stopped(),
    })
}
