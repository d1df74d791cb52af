//! Co-design (issue 20): the best four-bar knee for this robot, optimised together with its
//! gait. Minimise `C_W` at one speed, or a weighted mean of `C_W` over several speeds (one
//! gait per speed, one linkage for all), over the four-bar's lengths `a, b, c, d` and every
//! speed's gait parameters at once ([`problem::CodesignProblem`], our SQP on exact
//! derivatives). docs/CODESIGN.md has the rules and the measured results.
//!
//! - The bars' masses follow their lengths: the model's `[codesign]` mass per metre, by
//!   default the model's own `mass_b / b` and `mass_d / d` (Table 1: 8.57 and 12 kg/m), so
//!   the model's lengths keep its masses. Segments and the revolute alternative stay.
//! - Constraints: every gait's (which include `mu >= mu_min` at every sample), and the
//!   linkage's over the knee's whole range ([`linkage`]: assembly on the model's branch, no
//!   motor dead point), and length bounds (default 10-60 mm, the model's `[codesign]`).
//! - The motor place is discrete: each place asked for is co-designed on its own and the
//!   report tabulates them.
//! - Starts: the model's linkage (Table 1) with each speed's optimum from the global search
//!   ([`crate::gait::search::search`]), and a Latin-hypercube design over the length box,
//!   each admissible linkage probed from that optimum, the best kept ones searched at their
//!   linkage; every start then runs the joint SQP. The winner's linkage is searched once
//!   more (its own gait basins) and the SQP continued if that improves it.
//! - A bound set that admits no admissible linkage is an error before any optimisation.

pub mod linkage;
pub mod problem;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::gait::optimize::{optimize_chart_interruptible, OptimizeSettings};
use crate::gait::problem::GaitProblem;
use crate::gait::search::{latin_hypercube, search_interruptible, SearchSettings};
use crate::gait::{kmh_to_mps, Gait, GaitKind, GaitRecord, FEASIBILITY_TOLERANCE};
use crate::interrupt::Interrupt;
use crate::kinematics::fourbar::FourBar;
use crate::model::{KneeKind, Model, MotorPlace};
use crate::optim::{Solver, SqpSettings, Status};
use linkage::{LinkageCheck, LinkageRules};
use problem::{model_with_lengths, CodesignProblem};

/// Settings of a co-design. Every field has a default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CodesignSettings {
    /// Points of the Latin-hypercube design over the length box. Default 12.
    pub design_points: usize,
    /// Design linkages kept after their probe (searched, then joint SQP). Default 3.
    pub design_keep: usize,
    /// SQP iterations of a design linkage's probe (its gaits from the start's optima at
    /// fixed lengths). Default 40.
    pub probe_iterations: usize,
    /// Seed of the design. Default 1.
    pub seed: u64,
    /// Spacing (deg) of the linkage constraints' flexion grid. Default 2.
    pub grid_step_deg: f64,
    /// Least normalised discriminant on the grid. Default 0.02.
    pub assembly_margin: f64,
    /// Least `|d alpha / d theta|` on the grid. Default 0.02.
    pub dead_point_margin: f64,
    /// The gait search at the start linkage (Table 1's optima); the design linkages' and
    /// the winner's searches run it without sibling starts.
    pub search: SearchSettings,
    /// The joint SQP's settings. Default: [`OptimizeSettings::default`]'s SQP with 400
    /// iterations.
    pub sqp: SqpSettings,
    /// Optimise the reference knees (Table 1 crossed and open with the model's motor
    /// place, the revolute knee plain and mass-matched to the winner) at the same speeds
    /// for the report's table. Default true.
    pub references: bool,
    /// Search the winner's linkage once more and continue the SQP if that improves a
    /// speed. Default true.
    pub alternate: bool,
}

impl Default for CodesignSettings {
    fn default() -> Self {
        CodesignSettings {
            design_points: 12,
            design_keep: 3,
            probe_iterations: 40,
            seed: 1,
            grid_step_deg: 2.0,
            assembly_margin: 0.02,
            dead_point_margin: 0.02,
            search: SearchSettings::default(),
            sqp: SqpSettings {
                max_iterations: 400,
                ..OptimizeSettings::default().sqp
            },
            references: true,
            alternate: true,
        }
    }
}

impl CodesignSettings {
    /// The `--quick` settings: a 4-point design, one kept, no alternation, a search of
    /// few starts (for tests and smoke runs).
    pub fn quick() -> Self {
        let mut s = CodesignSettings {
            design_points: 4,
            design_keep: 1,
            probe_iterations: 20,
            alternate: false,
            ..CodesignSettings::default()
        };
        s.search.design_points = 4;
        s.search.design_keep = 1;
        s.search.step_factors.clear();
        s.search.t_ds = vec![0.02];
        s.search.builtin_starts_gait2 = 1;
        s.search.siblings = false;
        s.sqp.max_iterations = 200;
        s
    }

    /// Refuses settings no co-design can run with.
    pub fn validate(&self) -> Result<()> {
        self.search.validate()?;
        self.sqp
            .validate()
            .map_err(|e| Error::invalid("sqp", f64::NAN, e.to_string()))?;
        for (name, v) in [
            ("grid_step_deg", self.grid_step_deg),
            ("assembly_margin", self.assembly_margin),
            ("dead_point_margin", self.dead_point_margin),
        ] {
            if !v.is_finite() || v < 0.0 || (name == "grid_step_deg" && v <= 0.0) {
                return Err(Error::invalid(name, v, "must be finite and positive"));
            }
        }
        if self.probe_iterations == 0 {
            return Err(Error::invalid("probe_iterations", 0.0, "at least 1"));
        }
        if self.design_points > MAX_DESIGN_POINTS {
            return Err(Error::invalid(
                "design_points",
                self.design_points as f64,
                format!("at most {MAX_DESIGN_POINTS} (each is a linkage evaluated at every speed)"),
            ));
        }
        Ok(())
    }
}

/// Most design points of a co-design's length box (and of the search's screened design,
/// [`crate::gait::search::MAX_DESIGN_POINTS`]).
pub const MAX_DESIGN_POINTS: usize = crate::gait::search::MAX_DESIGN_POINTS;

/// What to co-design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CodesignSpec {
    /// The robot (its knee kind is the assembly co-designed: crossed or open; its
    /// `[codesign]` table the bounds and mass rule).
    pub model: Model,
    /// The gait.
    pub gait: GaitKind,
    /// Motor places, each co-designed on its own (empty: the model's).
    pub motors: Vec<MotorPlace>,
    /// Speeds (km/h).
    pub speeds_kmh: Vec<f64>,
    /// Weights of the speeds in the mean of `C_W` (empty: equal).
    pub weights: Vec<f64>,
    /// Single-support samples (`None`: the model's; double support by the report rule).
    pub samples: Option<usize>,
    /// Settings.
    pub settings: CodesignSettings,
}

/// One speed of a co-designed motor place.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SpeedResult {
    /// Speed (km/h).
    pub speed_kmh: f64,
    /// Its weight (normalised).
    pub weight: f64,
    /// `C_W` of the co-designed gait.
    pub criterion: f64,
    /// `C_W` of the start linkage's best optimum (the global search at Table 1's lengths).
    pub start_criterion: f64,
    /// Whether that optimum is feasible.
    pub start_feasible: bool,
    /// Largest constraint value at the samples.
    pub max_violation: f64,
    /// Largest constraint value on the grid four times finer.
    pub max_violation_fine: f64,
    /// Least transmission factor over the gait's samples (both knees).
    pub min_mu: f64,
    /// The gait's chart.
    pub chart: Vec<f64>,
    /// Its public parameters.
    pub params: Vec<f64>,
    /// The gait's record (samples, torques, reactions, constraints).
    pub record: GaitRecord,
    /// The start linkage's best optimum's record (for the figures' comparison).
    pub start_record: GaitRecord,
}

/// One start of the joint SQP.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CodesignStart {
    /// Where it came from (`start linkage`, `design 3`, `winner re-searched`).
    pub origin: String,
    /// Its lengths (m) at the start.
    pub start_lengths: [f64; 4],
    /// Its lengths at the SQP's returned point.
    pub lengths: [f64; 4],
    /// Weighted mean `C_W` there.
    pub criterion: f64,
    /// Largest constraint value there.
    pub max_violation: f64,
    /// The SQP's status.
    pub status: Status,
    /// SQP iterations.
    pub iterations: usize,
}

/// The co-design of one motor place.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CodesignResult {
    /// The motor place.
    pub motor: MotorPlace,
    /// The winning lengths `[a, b, c, d]` (m).
    pub lengths: [f64; 4],
    /// Its bar masses `[mass_b, mass_d]` (kg).
    pub masses: [f64; 2],
    /// The winning model (lengths and masses set): `winner.toml`.
    pub model: Model,
    /// Weighted mean `C_W`.
    pub criterion: f64,
    /// The start linkage's weighted mean of its best optima.
    pub start_criterion: f64,
    /// Every speed's constraints hold at the samples.
    pub feasible: bool,
    /// Per speed.
    pub speeds: Vec<SpeedResult>,
    /// The linkage's exact check over the knee's range.
    pub linkage: LinkageCheck,
    /// The joint SQP runs, in order.
    pub starts: Vec<CodesignStart>,
    /// Index of the winning start.
    pub best_start: usize,
    /// Design linkages screened out (inadmissible within the bounds).
    pub design_rejected: usize,
    /// Wall time (s).
    pub elapsed_s: f64,
}

/// A reference knee of the report's table at every speed.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ReferenceRow {
    /// The knee (`table 1 crossed / shin_b`, `revolute / plain`, ...).
    pub name: String,
    /// Its best `C_W` per speed (the global search; `None` where none was found).
    pub criteria: Vec<Option<f64>>,
    /// Feasible per speed.
    pub feasible: Vec<bool>,
    /// Weighted mean (`None` unless every speed has one).
    pub criterion: Option<f64>,
}

/// The outcome of [`codesign`].
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CodesignReport {
    /// 1 or 2.
    pub gait: u8,
    /// The assembly.
    pub knee: KneeKind,
    /// Speeds (km/h).
    pub speeds_kmh: Vec<f64>,
    /// Their normalised weights.
    pub weights: Vec<f64>,
    /// Single-support samples.
    pub samples_ss: usize,
    /// Length bounds (m) of `a..d`.
    pub bounds: [[f64; 2]; 4],
    /// Mass per metre (kg/m) of the `b` and `d` bars.
    pub mass_per_metre: [f64; 2],
    /// The settings.
    pub settings: CodesignSettings,
    /// One per motor place, in the order asked.
    pub motors: Vec<CodesignResult>,
    /// Index of the best motor place (feasible first, then weighted `C_W`).
    pub best: usize,
    /// The reference knees.
    pub references: Vec<ReferenceRow>,
    /// The verdict on the paper's claim (a four-bar knee makes walking cheaper).
    pub verdict: String,
    /// Wall time (s).
    pub elapsed_s: f64,
}

impl CodesignReport {
    /// The best motor place's result.
    pub fn winner(&self) -> &CodesignResult {
        &self.motors[self.best]
    }

    /// The report as pretty JSON.
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string_pretty(self)
            .map_err(|e| Error::invalid("report", f64::NAN, e.to_string()))
    }

    /// The table of the report as text: one row per motor place, then the references.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let speeds: Vec<String> = self
            .speeds_kmh
            .iter()
            .map(|v| format!("{v} km/h"))
            .collect();
        s.push_str(&format!("{:<44}", "knee"));
        for v in &speeds {
            s.push_str(&format!(" {v:>11}"));
        }
        s.push_str(&format!(" {:>11}\n", "mean"));
        for r in &self.motors {
            let l = r.lengths.map(|x| x * 1e3);
            s.push_str(&format!(
                "{:<44}",
                format!(
                    "co-designed {} / {} ({:.1} {:.1} {:.1} {:.1} mm)",
                    self.knee,
                    r.motor.name(),
                    l[0],
                    l[1],
                    l[2],
                    l[3]
                )
            ));
            for sp in &r.speeds {
                s.push_str(&format!(" {:>11.3}", sp.criterion));
            }
            s.push_str(&format!(" {:>11.3}\n", r.criterion));
            s.push_str(&format!(
                "{:<44}",
                format!("  table 1 {} / {}", self.knee, r.motor.name())
            ));
            for sp in &r.speeds {
                s.push_str(&format!(" {:>11.3}", sp.start_criterion));
            }
            s.push_str(&format!(" {:>11.3}\n", r.start_criterion));
        }
        for r in &self.references {
            s.push_str(&format!("{:<44}", r.name));
            for c in &r.criteria {
                match c {
                    Some(c) => s.push_str(&format!(" {c:>11.3}")),
                    None => s.push_str(&format!(" {:>11}", "-")),
                }
            }
            match r.criterion {
                Some(c) => s.push_str(&format!(" {c:>11.3}\n")),
                None => s.push_str(&format!(" {:>11}\n", "-")),
            }
        }
        s
    }
}

/// The transmission factor of both knees over a four-bar gait's samples: `(t / T, mu_1,
/// mu_2)` with `mu = |cos(q_thigh - q_ad)|` (SPEC §3; the state's order of SPEC §4). Empty
/// for a revolute knee's record (9 coordinates).
pub fn transmission_over_gait(r: &GaitRecord) -> Vec<(f64, f64, f64)> {
    use crate::kinematics::fourbar::transmission_factor;
    let d = if r.duration > 0.0 { r.duration } else { 1.0 };
    r.samples
        .iter()
        .filter(|s| s.x.len() == 13)
        .map(|s| {
            (
                s.t / d,
                transmission_factor(s.x[3], s.x[8]),
                transmission_factor(s.x[4], s.x[10]),
            )
        })
        .collect()
}

/// The files of a co-design in `dir` (created if missing), each written atomically:
/// `winner.toml` (the best motor place's model: it evaluates and optimises with every
/// command), `winner_<motor>.toml` for each motor place when there are several, and
/// `codesign.json` (the whole report). Returns the paths written.
pub fn write_outputs(
    report: &CodesignReport,
    dir: &std::path::Path,
) -> Result<Vec<std::path::PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, &e))?;
    let mut out = Vec::new();
    let toml = |m: &Model| m.to_string_format(crate::model::Format::Toml);
    let p = dir.join("winner.toml");
    crate::model::write_atomic(&p, toml(&report.winner().model)?.as_bytes())?;
    out.push(p);
    if report.motors.len() > 1 {
        for r in &report.motors {
            let p = dir.join(format!("winner_{}.toml", r.motor.name()));
            crate::model::write_atomic(&p, toml(&r.model)?.as_bytes())?;
            out.push(p);
        }
    }
    let p = dir.join("codesign.json");
    crate::model::write_atomic(&p, report.to_json()?.as_bytes())?;
    out.push(p);
    Ok(out)
}

/// Reads a `codesign.json` back (typed `BadFile` errors naming the file).
pub fn read_report(path: &std::path::Path) -> Result<CodesignReport> {
    let text = crate::model::read_input(path)?;
    crate::model::parse_json(&text)
        .map_err(|e| Error::bad_file(path, format!("not a co-design report: {e}")))
}

/// The single-support samples of a spec (`None`: the model's).
fn gait_at(model: &Model, kind: GaitKind, speed_kmh: f64, samples: Option<usize>) -> Result<Gait> {
    let g = Gait::new(model, kind, kmh_to_mps(speed_kmh))?;
    match samples {
        Some(n) => g.with_ss_samples(n),
        None => Ok(g),
    }
}

/// Whether `l` is an admissible linkage: the model validates (the four-bar assembles over
/// the knee's range), on `branch`, with every linkage row satisfied.
fn admissible(
    base: &Model,
    l: [f64; 4],
    rho: [f64; 2],
    rules: Option<&LinkageRules>,
    branch: f64,
) -> Option<f64> {
    let m = model_with_lengths(base, l, rho);
    m.validate().ok()?;
    let fb = FourBar::from_params(&m.knee).ok()?;
    if fb.branch != branch {
        return None;
    }
    let (lo, hi) = (
        m.run.limits.knee_min_deg.to_radians(),
        m.run.limits.knee_max_deg.to_radians(),
    );
    let own;
    let rules = match rules {
        Some(r) => r,
        None => {
            own = LinkageRules::new(&fb, lo, hi, 2.0, 0.02, 0.02).ok()?;
            &own
        }
    };
    let v = rules.values(&fb).ok()?;
    let worst = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (worst <= 0.0).then_some(worst)
}

/// A joint SQP run's best point: `(x, f, max violation, status, iterations)`.
type RunOutcome = Result<(Vec<f64>, f64, f64, Status, usize)>;
/// A start's run: origin, start lengths, outcome.
type Run = (String, [f64; 4], RunOutcome);
/// A probed design linkage: worst violation (0 if feasible), weighted `C_W`, lengths, charts.
type Probed = (f64, f64, [f64; 4], Vec<Vec<f64>>);

/// Lengths of a unit-cube point in the bounds.
fn lengths_of(u: &[f64], bounds: &[[f64; 2]; 4], free: &[usize], base: [f64; 4]) -> [f64; 4] {
    let mut l = base;
    for (j, &i) in free.iter().enumerate() {
        l[i] = bounds[i][0] + u[j] * (bounds[i][1] - bounds[i][0]);
    }
    l
}

/// The best point of an SQP run: `(x, f, max violation)`.
fn best_point(sol: &crate::optim::SqpSolution) -> (Vec<f64>, f64, f64) {
    match sol.best() {
        Some(b) => (b.x.clone(), b.f, b.max_violation),
        None => (sol.x.clone(), sol.f, sol.max_violation),
    }
}

/// Co-designs the linkage of `spec` (every motor place asked for), then optimises the
/// reference knees. See the module docs.
pub fn codesign(spec: &CodesignSpec) -> Result<CodesignReport> {
    codesign_interruptible(spec, None)
}

/// [`codesign_interruptible`] on a pool of `threads` threads (the report does not depend on
/// the count: every parallel step is compared in a fixed order).
pub fn codesign_threads(
    spec: &CodesignSpec,
    threads: usize,
    interrupt: Option<&Interrupt>,
) -> Result<CodesignReport> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| Error::invalid("threads", threads as f64, e.to_string()))?;
    pool.install(|| codesign_interruptible(spec, interrupt))
}

/// [`codesign`] that stops within one SQP iteration once `interrupt` is requested; the
/// report then holds the best points met.
pub fn codesign_interruptible(
    spec: &CodesignSpec,
    interrupt: Option<&Interrupt>,
) -> Result<CodesignReport> {
    let t0 = std::time::Instant::now();
    spec.settings.validate()?;
    spec.model.validate()?;
    if !spec.model.knee.kind.is_four_bar() {
        return Err(Error::invalid(
            "knee",
            f64::NAN,
            "a co-design needs a four-bar knee (crossed or open)",
        ));
    }
    if spec.speeds_kmh.is_empty() {
        return Err(Error::invalid("speeds", 0.0, "at least one speed"));
    }
    for v in &spec.speeds_kmh {
        spec.model.check_speed_kmh("speed", *v)?;
    }
    let weights = if spec.weights.is_empty() {
        vec![1.0; spec.speeds_kmh.len()]
    } else {
        spec.weights.clone()
    };
    if weights.len() != spec.speeds_kmh.len() {
        return Err(Error::invalid(
            "weights",
            weights.len() as f64,
            format!("one weight per speed ({} speeds)", spec.speeds_kmh.len()),
        ));
    }
    let table = spec.model.codesign.clone().unwrap_or_default();
    table.validate()?;
    let bounds = table.bounds();
    let rho = table.mass_per_metre(&spec.model.knee);
    let motors = if spec.motors.is_empty() {
        vec![spec.model.knee.motor]
    } else {
        spec.motors.clone()
    };
    let samples_ss = gait_at(&spec.model, spec.gait, spec.speeds_kmh[0], spec.samples)?
        .settings()
        .samples_ss;
    let mut results = Vec::new();
    for m in &motors {
        results.push(codesign_motor(spec, *m, &weights, bounds, rho, interrupt)?);
    }
    let best = (0..results.len())
        .min_by(|&i, &j| {
            let (a, b) = (&results[i], &results[j]);
            (!a.feasible, a.criterion)
                .partial_cmp(&(!b.feasible, b.criterion))
                .unwrap_or(std::cmp::Ordering::Equal)
        })
        .unwrap_or(0);
    let total: f64 = weights.iter().sum();
    let wn: Vec<f64> = weights.iter().map(|w| w / total).collect();
    let references = if spec.settings.references {
        references(spec, &results[best], &wn, interrupt)?
    } else {
        Vec::new()
    };
    let mut report = CodesignReport {
        gait: spec.gait.number(),
        knee: spec.model.knee.kind,
        speeds_kmh: spec.speeds_kmh.clone(),
        weights: wn,
        samples_ss,
        bounds,
        mass_per_metre: rho,
        settings: spec.settings.clone(),
        motors: results,
        best,
        references,
        verdict: String::new(),
        elapsed_s: 0.0,
    };
    report.verdict = verdict(&report);
    report.elapsed_s = t0.elapsed().as_secs_f64();
    Ok(report)
}

/// The verdict on the paper's claim from the winner and the revolute references.
fn verdict(r: &CodesignReport) -> String {
    let w = r.winner();
    let rev: Vec<(&str, f64)> = r
        .references
        .iter()
        .filter(|x| x.name.starts_with("revolute"))
        .filter_map(|x| x.criterion.map(|c| (x.name.as_str(), c)))
        .collect();
    let mut s = format!(
        "the best {} four-bar knee (motor {}, a b c d = {:.1} {:.1} {:.1} {:.1} mm) costs C_W {:.3}{}, {:+.1}% against Table 1's linkage ({:.3})",
        r.knee,
        w.motor.name(),
        w.lengths[0] * 1e3,
        w.lengths[1] * 1e3,
        w.lengths[2] * 1e3,
        w.lengths[3] * 1e3,
        w.criterion,
        if w.feasible { "" } else { " (NOT feasible)" },
        100.0 * (w.criterion / w.start_criterion - 1.0),
        w.start_criterion
    );
    if rev.is_empty() {
        s.push_str("; no revolute reference was optimised");
        return s;
    }
    let below = rev.iter().all(|(_, c)| w.criterion < *c);
    let above = rev.iter().all(|(_, c)| w.criterion > *c);
    let list: Vec<String> = rev.iter().map(|(n, c)| format!("{n} {c:.3}")).collect();
    s.push_str(&format!("; revolute: {}", list.join(", ")));
    s.push_str(if !w.feasible {
        ": no verdict (the co-design is not feasible)"
    } else if below {
        ": the paper's claim holds for the best linkage (a four-bar knee walks cheaper than the revolute one, plain and mass-matched)"
    } else if above {
        ": the paper's claim fails even for the best linkage (the revolute knee walks cheaper)"
    } else {
        ": mixed (the four-bar is cheaper than one revolute reference and dearer than the other)"
    });
    s
}

fn codesign_motor(
    spec: &CodesignSpec,
    motor: MotorPlace,
    weights: &[f64],
    bounds: [[f64; 2]; 4],
    rho: [f64; 2],
    interrupt: Option<&Interrupt>,
) -> Result<CodesignResult> {
    let t0 = std::time::Instant::now();
    let st = &spec.settings;
    let mut base = spec.model.clone();
    base.knee.motor = motor;
    let k = &base.knee;
    let own = [k.a, k.b, k.c, k.d];
    let clamped: [f64; 4] = std::array::from_fn(|i| own[i].clamp(bounds[i][0], bounds[i][1]));
    let free: Vec<usize> = (0..4).filter(|&i| bounds[i][0] < bounds[i][1]).collect();
    let (lo, hi) = (
        base.run.limits.knee_min_deg.to_radians(),
        base.run.limits.knee_max_deg.to_radians(),
    );
    // The start linkage: the model's (clamped into the bounds) if admissible, else the most
    // admissible point of a wide design; none: the bounds admit no linkage.
    let admits = |l: [f64; 4]| -> Option<f64> {
        let fb = FourBar::from_params(&model_with_lengths(&base, l, rho).knee).ok()?;
        let r = LinkageRules::new(
            &fb,
            lo,
            hi,
            st.grid_step_deg,
            st.assembly_margin,
            st.dead_point_margin,
        )
        .ok()?;
        admissible(&base, l, rho, Some(&r), fb.branch)
    };
    let start = if admits(clamped).is_some() {
        clamped
    } else {
        let wide = latin_hypercube(256, free.len().max(1), st.seed ^ 0x5eed);
        let mut found: Option<([f64; 4], f64)> = None;
        for u in &wide {
            let l = lengths_of(u, &bounds, &free, clamped);
            if let Some(w) = admits(l) {
                if found.is_none_or(|(_, fw)| w < fw) {
                    found = Some((l, w));
                }
            }
        }
        match found {
            Some((l, _)) => l,
            None => {
                return Err(Error::invalid(
                    "codesign bounds",
                    f64::NAN,
                    format!(
                        "no {} four-bar with motor {} within the length bounds (a {:?}, b {:?}, c {:?}, d {:?} m) assembles on one branch over {}-{} deg without a dead point (256-point design and the model's own linkage tried)",
                        base.knee.kind,
                        motor.name(),
                        bounds[0],
                        bounds[1],
                        bounds[2],
                        bounds[3],
                        base.run.limits.knee_min_deg,
                        base.run.limits.knee_max_deg
                    ),
                ))
            }
        }
    };
    let base0 = model_with_lengths(&base, start, rho);
    let fb0 = FourBar::from_params(&base0.knee)?;
    let rules = LinkageRules::new(
        &fb0,
        lo,
        hi,
        st.grid_step_deg,
        st.assembly_margin,
        st.dead_point_margin,
    )?;
    let gaits: Vec<Gait> = spec
        .speeds_kmh
        .iter()
        .map(|v| gait_at(&base0, spec.gait, *v, spec.samples))
        .collect::<Result<_>>()?;
    let labels: Vec<String> = spec
        .speeds_kmh
        .iter()
        .map(|v| format!("{v} km/h"))
        .collect();
    // The start linkage's optima (the global search, siblings included).
    let start_opt: Vec<_> = gaits
        .iter()
        .map(|g| search_interruptible(g, &st.search, &[], &[], interrupt))
        .collect::<Result<_>>()?;
    let start_charts: Vec<Vec<f64>> = start_opt.iter().map(|r| r.best.chart.clone()).collect();
    let templates: Vec<GaitProblem> = gaits
        .iter()
        .map(|g| GaitProblem::new(g.clone()).map(|p| p.with_interrupt(interrupt.cloned())))
        .collect::<Result<_>>()?;
    let prob = CodesignProblem::new(
        &base0,
        templates,
        labels,
        weights,
        bounds,
        rho,
        rules.clone(),
    )?
    .with_interrupt(interrupt.cloned());
    let quiet = SearchSettings {
        siblings: false,
        ..st.search.clone()
    };
    // The design: admissible linkages probed from the start's optima, the best kept.
    let mut starts: Vec<(String, [f64; 4], Vec<Vec<f64>>)> =
        vec![("start linkage".into(), start, start_charts.clone())];
    let mut rejected = 0;
    if !free.is_empty() && st.design_points > 0 && st.design_keep > 0 {
        let design = latin_hypercube(st.design_points, free.len(), st.seed);
        let probe = OptimizeSettings {
            sqp: SqpSettings {
                max_iterations: st.probe_iterations,
                ..st.search.optimize.sqp.clone()
            },
            ..st.search.optimize.clone()
        };
        let cands: Vec<[f64; 4]> = design
            .iter()
            .map(|u| lengths_of(u, &bounds, &free, start))
            .filter(|l| {
                let ok = admissible(&base, *l, rho, Some(&rules), fb0.branch).is_some();
                if !ok {
                    rejected += 1;
                }
                ok
            })
            .collect();
        let probed: Vec<Option<Probed>> = cands
            .par_iter()
            .map(|l| {
                let m = model_with_lengths(&base, *l, rho);
                let mut charts = Vec::new();
                let (mut worst, mut mean) = (0.0f64, 0.0);
                for (s, v) in spec.speeds_kmh.iter().enumerate() {
                    let g = gait_at(&m, spec.gait, *v, spec.samples).ok()?;
                    let r = optimize_chart_interruptible(&g, &start_charts[s], &probe, interrupt)
                        .ok()?;
                    worst = worst.max(r.record.max_violation);
                    mean += weights[s] * r.criterion;
                    charts.push(r.chart);
                }
                let worst = if worst <= FEASIBILITY_TOLERANCE {
                    0.0
                } else {
                    worst
                };
                Some((worst, mean, *l, charts))
            })
            .collect();
        let mut probed: Vec<_> = probed.into_iter().flatten().collect();
        probed.sort_by(|a, b| {
            (a.0, a.1)
                .partial_cmp(&(b.0, b.1))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        for (i, (_, _, l, charts)) in probed.into_iter().take(st.design_keep).enumerate() {
            let m = model_with_lengths(&base, l, rho);
            let mut best = Vec::new();
            for (s, v) in spec.speeds_kmh.iter().enumerate() {
                let g = gait_at(&m, spec.gait, *v, spec.samples)?;
                let pool = [charts[s].clone(), start_charts[s].clone()];
                match search_interruptible(&g, &quiet, &[], &pool, interrupt) {
                    Ok(r) => best.push(r.best.chart),
                    Err(_) => best.push(charts[s].clone()),
                }
            }
            starts.push((format!("design {i}"), l, best));
        }
    }
    // The joint SQP from every start (in parallel, compared in order).
    let run = |l: [f64; 4], charts: &[Vec<f64>]| -> RunOutcome {
        let x0 = prob.variables(l, charts)?;
        let sol = Solver::solve(&prob, &x0, &st.sqp)
            .map_err(|e| Error::invalid("codesign", f64::NAN, e.to_string()))?;
        let (x, f, v) = best_point(&sol);
        Ok((x, f, v, sol.status, sol.iterations))
    };
    let mut runs: Vec<Run> = starts
        .par_iter()
        .map(|(o, l, c)| (o.clone(), *l, run(*l, c)))
        .collect();
    let pick = |runs: &[Run]| {
        (0..runs.len())
            .filter(|&i| runs[i].2.is_ok())
            .min_by(|&i, &j| {
                let key = |k: usize| match &runs[k].2 {
                    Ok((_, f, v, _, _)) => (*v > FEASIBILITY_TOLERANCE, *f),
                    Err(_) => (true, f64::INFINITY),
                };
                key(i)
                    .partial_cmp(&key(j))
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
    };
    let mut best = pick(&runs).ok_or_else(|| {
        Error::invalid("codesign", f64::NAN, "no start of the joint SQP could run")
    })?;
    if st.alternate && interrupt.is_none_or(|i| !i.is_requested()) {
        // The winner's own gait basins: search at its linkage, continue if a speed improves.
        if let Ok((x, _, _, _, _)) = &runs[best].2 {
            let l = prob.lengths(x);
            let m = prob.model(x);
            let mut charts = Vec::new();
            let mut improved = false;
            for (s, v) in spec.speeds_kmh.iter().enumerate() {
                let z = prob.chart(x, s);
                let g = gait_at(&m, spec.gait, *v, spec.samples)?;
                // The start's scaling (a built-in start may not exist at this linkage).
                let c0 = prob.templates()[s]
                    .for_model(&m)?
                    .evaluate_chart(&z, false)?
                    .criterion;
                match search_interruptible(&g, &quiet, &[], std::slice::from_ref(&z), interrupt) {
                    Ok(r) if r.best.feasible && r.best.criterion < c0 * (1.0 - 1e-6) => {
                        improved = true;
                        charts.push(r.best.chart)
                    }
                    _ => charts.push(z),
                }
            }
            if improved {
                let r = run(l, &charts);
                runs.push(("winner re-searched".into(), l, r));
                best = pick(&runs).unwrap_or(best);
            }
        }
    }
    let starts_out: Vec<CodesignStart> = runs
        .iter()
        .filter_map(|(o, l, r)| {
            let (x, f, v, status, it) = r.as_ref().ok()?;
            Some(CodesignStart {
                origin: o.clone(),
                start_lengths: *l,
                lengths: prob.lengths(x),
                criterion: f * prob_c_ref(&prob),
                max_violation: *v,
                status: *status,
                iterations: *it,
            })
        })
        .collect();
    let best_start = starts_out
        .iter()
        .position(|s| s.origin == runs[best].0)
        .unwrap_or(0);
    let x = match &runs[best].2 {
        Ok(r) => r.0.clone(),
        Err(e) => return Err(Error::invalid("codesign", f64::NAN, e.to_string())),
    };
    finish(
        spec, &prob, &x, &start_opt, rules, starts_out, best_start, rejected, t0, interrupt,
    )
}

/// `C_W`'s scale of the joint problem (its objective is `mean C_W / c_ref`).
fn prob_c_ref(p: &CodesignProblem) -> f64 {
    let w = p.weights();
    p.templates()
        .iter()
        .zip(w)
        .map(|(t, w)| w * t.criterion_scale())
        .sum::<f64>()
        .max(1e-12)
}

#[allow(clippy::too_many_arguments)]
fn finish(
    spec: &CodesignSpec,
    prob: &CodesignProblem,
    x: &[f64],
    start_opt: &[crate::gait::search::SearchResult],
    rules: LinkageRules,
    starts: Vec<CodesignStart>,
    best_start: usize,
    design_rejected: usize,
    t0: std::time::Instant,
    interrupt: Option<&Interrupt>,
) -> Result<CodesignResult> {
    let lengths = prob.lengths(x);
    let model = prob.model(x);
    let wn = prob.weights().to_vec();
    let mut speeds = Vec::new();
    let local = spec.settings.search.optimize.clone();
    for (s, v) in spec.speeds_kmh.iter().enumerate() {
        let g = gait_at(&model, spec.gait, *v, spec.samples)?;
        let z = prob.chart(x, s);
        let p = prob.templates()[s].for_model(&model)?;
        let mut e = p.evaluate_chart(&z, true)?;
        let mut chart = z.clone();
        // A local polish at the winner's linkage, refined between the samples (it only
        // ever replaces a worse point: infeasible, unphysical, failing the finer grid or
        // dearer).
        if let Ok(r) = optimize_chart_interruptible(&g, &z, &local, interrupt) {
            let tol = FEASIBILITY_TOLERANCE;
            let grade = |feasible: bool, fine: f64| match (feasible, fine <= tol) {
                (true, true) => 2,
                (true, false) => 1,
                _ => 0,
            };
            let ge = e.record.as_ref().map_or(0, |r| {
                grade(
                    r.max_violation <= tol && r.is_physical(),
                    r.max_violation_fine,
                )
            });
            let gr = grade(r.feasible, r.record.max_violation_fine);
            if gr > ge || (gr == ge && gr > 0 && r.criterion < e.criterion) {
                chart = r.chart.clone();
                e = p.evaluate_chart(&chart, true)?;
            }
        }
        let record = e
            .record
            .ok_or_else(|| Error::invalid("record", f64::NAN, "no record"))?;
        let mu_min = model.run.mu_min;
        let min_mu = record
            .constraint_info
            .iter()
            .zip(&record.constraints)
            .filter(|(c, _)| c.name.contains(".mu"))
            .map(|(_, g)| mu_min - g)
            .fold(f64::INFINITY, f64::min);
        let so = &start_opt[s].best;
        speeds.push(SpeedResult {
            speed_kmh: *v,
            weight: wn[s],
            criterion: e.criterion,
            start_criterion: so.criterion,
            start_feasible: so.feasible,
            max_violation: record.max_violation,
            max_violation_fine: record.max_violation_fine,
            min_mu,
            params: e.params.clone(),
            chart,
            record,
            start_record: so.record.clone(),
        });
    }
    let fb = FourBar::from_params(&model.knee)?;
    let linkage = LinkageCheck::of(&fb, &rules)?;
    let criterion = speeds.iter().map(|s| s.weight * s.criterion).sum();
    let start_criterion = speeds.iter().map(|s| s.weight * s.start_criterion).sum();
    let feasible = speeds
        .iter()
        .all(|s| s.max_violation <= FEASIBILITY_TOLERANCE && s.record.is_physical())
        && linkage.ok();
    Ok(CodesignResult {
        motor: model.knee.motor,
        lengths,
        masses: [model.knee.mass_b, model.knee.mass_d],
        model,
        criterion,
        start_criterion,
        feasible,
        speeds,
        linkage,
        starts,
        best_start,
        design_rejected,
        elapsed_s: t0.elapsed().as_secs_f64(),
    })
}

/// The reference knees at every speed: Table 1 crossed and open with the model's motor
/// place, the revolute knee plain and mass-matched to the winner's bars.
fn references(
    spec: &CodesignSpec,
    winner: &CodesignResult,
    weights: &[f64],
    interrupt: Option<&Interrupt>,
) -> Result<Vec<ReferenceRow>> {
    let mut models: Vec<(String, Model)> = Vec::new();
    for k in [KneeKind::Crossed, KneeKind::Open] {
        let mut m = spec.model.clone();
        m.knee.kind = k;
        if m.validate().is_ok() {
            models.push((format!("table 1 {k} / {}", m.knee.motor.name()), m));
        }
    }
    let mut rev = spec.model.clone();
    rev.knee.kind = KneeKind::Revolute;
    rev.knee.revolute_point_mass = 0.0;
    models.push(("revolute / plain".into(), rev.clone()));
    rev.knee.revolute_point_mass = winner.masses[0] + winner.masses[1];
    models.push((
        format!(
            "revolute / mass-matched ({:.3} kg per knee)",
            rev.knee.revolute_point_mass
        ),
        rev,
    ));
    let rows: Vec<ReferenceRow> = models
        .par_iter()
        .map(|(name, m)| {
            let mut criteria = Vec::new();
            let mut feasible = Vec::new();
            for v in &spec.speeds_kmh {
                let r = gait_at(m, spec.gait, *v, spec.samples).and_then(|g| {
                    search_interruptible(&g, &spec.settings.search, &[], &[], interrupt)
                });
                match r {
                    Ok(r) => {
                        criteria.push(Some(r.best.criterion));
                        feasible.push(r.best.feasible);
                    }
                    Err(_) => {
                        criteria.push(None);
                        feasible.push(false);
                    }
                }
            }
            let criterion = criteria
                .iter()
                .zip(weights)
                .map(|(c, w)| c.map(|c| c * w))
                .sum::<Option<f64>>();
            ReferenceRow {
                name: name.clone(),
                criteria,
                feasible,
                criterion,
            }
        })
        .collect();
    Ok(rows)
}
