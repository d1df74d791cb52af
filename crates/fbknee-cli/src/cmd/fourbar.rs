//! `fbknee fourbar`: the four-bar knee's kinematics (SPEC §3, paper §3): lengths, Grashof
//! class, singular angles, usable flexion range, and the curves `alpha(theta)`,
//! `d alpha / d theta`, `mu`, `beta`, ICR and `K_t` along the flexion, printed as a table,
//! JSON or CSV; optionally the figures of paper Figs. 4, 6, 8 (`--plot`) and 7
//! (`--postures`), drawn in [`figures`].

pub mod figures;

use std::f64::consts::PI;
use std::io::Write;
use std::path::PathBuf;

use fbknee_core::kinematics::fourbar::FourBarPose;
use fbknee_core::math::{wrap_angle, Vec2};
use fbknee_core::{FourBar, KneeKind, Model, MotorPlace, Singularity, SingularityKind};
use serde::Serialize;

use super::{check_output_file, knee_parser, motor_parser, override_knee, InputError, ModelFlag};
use crate::output::{self, cell, OutputFormat};
use crate::plot::{self, ImageKind};

/// Flags of `fbknee fourbar`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Angles are in degrees on the command line and in tables; JSON and CSV \
    give degrees and radians. Lengths are in metres (millimetres in tables). The ICR is \
    relative to A and K_t relative to K_s, both in the shin frame (x along AB, towards \
    B; y up the shin axis).\n\nExamples:\n  \
    fbknee fourbar\n  \
    fbknee fourbar --knee open --format csv --step-deg 0.5 > open.csv\n  \
    fbknee fourbar --plot fourbar.svg --postures postures.png"
)]
pub struct FourbarArgs {
    /// `--model FILE`.
    #[command(flatten)]
    pub model: ModelFlag,

    /// Knee kind, overriding the model's (without it, the model's knee must be a four-bar).
    #[arg(long, value_parser = knee_parser(&[KneeKind::Crossed, KneeKind::Open]))]
    pub knee: Option<KneeKind>,

    /// Where the knee motor sits, overriding the model's (SPEC §3); its joint variable is
    /// the motor angle alpha.
    #[arg(long, value_parser = motor_parser())]
    pub motor: Option<MotorPlace>,

    /// Output format.
    #[arg(long, value_enum, default_value_t = OutputFormat::Table)]
    pub format: OutputFormat,

    /// Flexion step of the printed curve (degrees; the curve holds the multiples of it).
    #[arg(
        long,
        value_name = "DEG",
        default_value_t = 1.0,
        allow_negative_numbers = true
    )]
    pub step_deg: f64,

    /// Flexion interval of the printed curve: the usable range around full extension
    /// (between the nearest singular angles), or the whole turn -180°..180° wherever the
    /// knee assembles.
    #[arg(long, value_enum, default_value_t = CurveRange::Usable)]
    pub range: CurveRange,

    /// Also draw paper Figs. 4, 6 and 8 (ICR path, theta(alpha), mu(theta)) into FILE
    /// (.svg or .png).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,

    /// Also draw six postures of the linkage along theta(alpha) (paper Fig. 7) into FILE
    /// (.svg or .png).
    #[arg(long, value_name = "FILE")]
    pub postures: Option<PathBuf>,
}

/// The flexion interval of the printed curve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CurveRange {
    /// Between the singular angles nearest full extension.
    Usable,
    /// -180°..180°, where the knee assembles.
    Full,
}

impl FourbarArgs {
    /// Runs the subcommand.
    pub fn run(self, out: &mut dyn Write) -> anyhow::Result<()> {
        if !(self.step_deg.is_finite() && self.step_deg >= 0.001 && self.step_deg <= 90.0) {
            return Err(InputError::new(format!(
                "--step-deg {}: must be a number of degrees in [0.001, 90]",
                fbknee_core::error::Num(self.step_deg)
            ))
            .into());
        }
        // Refused before the table is printed.
        if let Some(p) = &self.plot {
            ImageKind::from_path("--plot", p)?;
            check_output_file("--plot", p)?;
        }
        if let Some(p) = &self.postures {
            ImageKind::from_path("--postures", p)?;
            check_output_file("--postures", p)?;
        }
        let mut model = override_knee(self.model.load()?, self.knee)?;
        if !model.knee.kind.is_four_bar() {
            return Err(InputError::new(
                "the model's knee is revolute, which has no four-bar: pass --knee crossed or --knee open",
            )
            .into());
        }
        if let Some(m) = self.motor {
            model.knee.motor = m;
        }
        let analysis = Analysis::new(&model)?;
        let curve = analysis.curve(self.range, self.step_deg);
        let summary = analysis.summary(self.range, self.step_deg);
        match self.format {
            OutputFormat::Json => write_json(out, &summary, &curve)?,
            OutputFormat::Csv => write_csv(out, &summary, &curve)?,
            OutputFormat::Table => write_table(out, &summary, &curve, self.step_deg)?,
        }
        if let Some(p) = &self.plot {
            plot::render_to_file(p, "--plot", &figures::KinematicsFigure::new(&analysis))?;
        }
        if let Some(p) = &self.postures {
            plot::render_to_file(p, "--postures", &figures::PosturesFigure::new(&analysis))?;
        }
        Ok(())
    }
}

/// One solved point of the knee's curves.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    /// Flexion `theta` (rad).
    pub theta: f64,
    /// Motor angle `alpha` (rad), unwrapped along a sweep (see [`sweep`]).
    pub alpha: f64,
    /// `d alpha / d theta`.
    pub dalpha: f64,
    /// Transmission factor `mu = |sin beta|`.
    pub mu: f64,
    /// Transmission angle `beta` (rad).
    pub beta: f64,
    /// ICR relative to A, shin frame (m); `None` when the bars are parallel.
    pub icr: Option<Vec2>,
    /// The solved linkage.
    pub pose: FourBarPose,
}

impl Sample {
    /// `d theta / d alpha`, `None` at a motor dead point.
    pub fn dtheta(&self) -> Option<f64> {
        (self.dalpha != 0.0).then(|| 1.0 / self.dalpha)
    }
}

/// Solves the knee at `theta`; `None` where it does not assemble (or its bars are
/// parallel). The motor angle is wrapped to `(-pi, pi]`.
pub fn sample(fb: &FourBar, theta: f64) -> Option<Sample> {
    let pose = fb.pose(theta).ok()?;
    let m = fb.motor_of_pose(&pose);
    Some(Sample {
        theta,
        alpha: wrap_angle(m.angle),
        dalpha: m.d1,
        mu: pose.mu(),
        beta: pose.beta(),
        icr: pose.icr_rel_a(),
        pose,
    })
}

/// Samples at each flexion of `thetas` (increasing), split into runs where the knee
/// assembles. In each run the motor angle is unwrapped continuously from the sample
/// nearest full extension, whose angle stays in `(-pi, pi]`.
pub fn sweep(fb: &FourBar, thetas: &[f64]) -> Vec<Vec<Sample>> {
    let mut runs: Vec<Vec<Sample>> = Vec::new();
    let mut current = Vec::new();
    for &t in thetas {
        match sample(fb, t) {
            Some(s) => current.push(s),
            None if !current.is_empty() => runs.push(std::mem::take(&mut current)),
            None => {}
        }
    }
    if !current.is_empty() {
        runs.push(current);
    }
    for run in &mut runs {
        let r = (0..run.len())
            .min_by(|&i, &j| run[i].theta.abs().total_cmp(&run[j].theta.abs()))
            .unwrap_or(0);
        for i in r + 1..run.len() {
            run[i].alpha = nearest_turn(run[i].alpha, run[i - 1].alpha);
        }
        for i in (0..r).rev() {
            run[i].alpha = nearest_turn(run[i].alpha, run[i + 1].alpha);
        }
    }
    runs
}

/// `angle + 2 pi k` closest to `reference`.
pub fn nearest_turn(angle: f64, reference: f64) -> f64 {
    reference + wrap_angle(angle - reference)
}

/// Flexions `k step` (degrees in, radians out) inside `[lo, hi]` (radians), or strictly
/// inside when `open`.
pub fn grid(lo: f64, hi: f64, step_deg: f64, open: bool) -> Vec<f64> {
    let (lo_d, hi_d) = (lo.to_degrees(), hi.to_degrees());
    let eps = if open { 1e-9 } else { -1e-9 };
    let k0 = ((lo_d + eps) / step_deg).ceil() as i64;
    let k1 = ((hi_d - eps) / step_deg).floor() as i64;
    (k0..=k1)
        .map(|k| (k as f64 * step_deg).to_radians())
        .filter(|&t| {
            if open {
                t > lo && t < hi
            } else {
                t >= lo - 1e-12 && t <= hi + 1e-12
            }
        })
        .collect()
}

/// Everything `fbknee fourbar` reports about one knee, computed once.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// Knee kind.
    pub kind: KneeKind,
    /// The linkage (with its motor place).
    pub fb: FourBar,
    /// Singular flexions over the turn, each with the knee solved at (or just beside) it.
    pub singular: Vec<(Singularity, Option<Sample>)>,
    /// Usable flexion range around full extension (rad).
    pub usable: (f64, f64),
    /// The model's knee joint range `run.limits` (rad).
    pub joint: (f64, f64),
    /// The model's `run.mu_min`.
    pub mu_min: f64,
    /// The flexion interval around full extension where `mu >= mu_min` (rad), if
    /// `mu(0) >= mu_min`.
    pub mu_ok: Option<(f64, f64)>,
}

impl Analysis {
    /// Analyses the four-bar knee of a (validated) model.
    pub fn new(model: &Model) -> anyhow::Result<Analysis> {
        let fb = FourBar::from_params(&model.knee)?;
        let singular = fb
            .singularities()
            .into_iter()
            .map(|s| (s, sample_near(&fb, s.theta)))
            .collect();
        let lim = &model.run.limits;
        Ok(Analysis {
            kind: model.knee.kind,
            fb,
            singular,
            usable: fb.usable_range(),
            joint: (lim.knee_min_deg.to_radians(), lim.knee_max_deg.to_radians()),
            mu_min: model.run.mu_min,
            mu_ok: mu_interval(&fb, model.run.mu_min),
        })
    }

    /// The flexions of the printed curve.
    pub fn thetas(&self, range: CurveRange, step_deg: f64) -> Vec<f64> {
        match range {
            CurveRange::Usable => grid(self.usable.0, self.usable.1, step_deg, true),
            CurveRange::Full => grid(-PI, PI, step_deg, false),
        }
    }

    /// The printed curve: the samples of [`Analysis::thetas`], in order.
    pub fn curve(&self, range: CurveRange, step_deg: f64) -> Vec<Sample> {
        sweep(&self.fb, &self.thetas(range, step_deg))
            .into_iter()
            .flatten()
            .collect()
    }

    /// The summary part of the report.
    pub fn summary(&self, range: CurveRange, step_deg: f64) -> Summary {
        let fb = &self.fb;
        Summary {
            knee: self.kind.name(),
            motor: fb.motor.name(),
            motor_angle: motor_angle_doc(fb.motor),
            lengths_m: Lengths {
                a: fb.a,
                b: fb.b,
                c: fb.c,
                d: fb.d,
            },
            grashof: fb.grashof().describe(),
            singularities: self
                .singular
                .iter()
                .map(|(s, near)| SingularOut {
                    theta_deg: s.theta.to_degrees(),
                    theta_rad: s.theta,
                    kind: s.kind,
                    alpha_deg: near.map(|n| n.alpha.to_degrees()),
                    alpha_rad: near.map(|n| n.alpha),
                })
                .collect(),
            usable_range: Interval::new(self.usable),
            dalpha_dtheta_at_extension: sample(fb, 0.0).map(|s| s.dalpha),
            mu_min: self.mu_min,
            mu_at_least_mu_min: self.mu_ok.map(Interval::new),
            joint_range: Interval::new(self.joint),
            joint_range_is_usable: self.joint.0 > self.usable.0 && self.joint.1 < self.usable.1,
            curve_range: range,
            step_deg,
        }
    }
}

/// Solves the knee at `theta` or, at an assembly limit where it cannot, as close beside it
/// as it assembles.
fn sample_near(fb: &FourBar, theta: f64) -> Option<Sample> {
    std::iter::once(0.0)
        .chain([1e-9, 1e-7, 1e-5, 1e-3].into_iter().flat_map(|h| [h, -h]))
        .find_map(|h| sample(fb, theta + h))
}

/// The flexion interval around `theta = 0` where `mu >= mu_min`: a 0.25° scan outward
/// from 0, refined by bisection to 1e-10 rad. `None` if `mu(0) < mu_min`.
fn mu_interval(fb: &FourBar, mu_min: f64) -> Option<(f64, f64)> {
    let ok = |t: f64| sample(fb, t).is_some_and(|s| s.mu >= mu_min);
    if !ok(0.0) {
        return None;
    }
    let edge = |dir: f64| -> f64 {
        let h = 0.25f64.to_radians();
        let mut t = 0.0;
        while t + h <= PI {
            if !ok(dir * (t + h)) {
                let (mut a, mut b) = (t, t + h);
                while b - a > 1e-10 {
                    let m = 0.5 * (a + b);
                    if ok(dir * m) {
                        a = m;
                    } else {
                        b = m;
                    }
                }
                return dir * a;
            }
            t += h;
        }
        dir * PI
    };
    Some((edge(-1.0), edge(1.0)))
}

/// What the motor angle is, for the given place (SPEC §3).
pub fn motor_angle_doc(m: MotorPlace) -> &'static str {
    match m {
        MotorPlace::ShinB => {
            "alpha = q_bc - q_shin (motor at B, on the shin, driving the 0.035 bar)"
        }
        MotorPlace::ShinA => {
            "alpha = q_ad - q_shin (motor at A, on the shin, driving the 0.025 bar)"
        }
        MotorPlace::ThighC => "alpha = q_bar(C) - q_thigh (motor at C, on the thigh)",
        MotorPlace::ThighD => "alpha = q_bar(D) - q_thigh (motor at D, on the thigh)",
        MotorPlace::Flexion => "alpha = theta (an ideal motor on the flexion)",
    }
}

/// The four lengths (m).
#[derive(Debug, Clone, Serialize)]
pub struct Lengths {
    /// Shin bar AB.
    pub a: f64,
    /// Moving bar at B.
    pub b: f64,
    /// Thigh bar CD.
    pub c: f64,
    /// Moving bar at A.
    pub d: f64,
}

/// A flexion interval in degrees and radians.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Interval {
    /// Lower end (deg).
    pub lo_deg: f64,
    /// Upper end (deg).
    pub hi_deg: f64,
    /// Lower end (rad).
    pub lo_rad: f64,
    /// Upper end (rad).
    pub hi_rad: f64,
}

impl Interval {
    /// From radians.
    pub fn new((lo, hi): (f64, f64)) -> Interval {
        Interval {
            lo_deg: lo.to_degrees(),
            hi_deg: hi.to_degrees(),
            lo_rad: lo,
            hi_rad: hi,
        }
    }
}

/// A singular flexion, for output.
#[derive(Debug, Clone, Serialize)]
pub struct SingularOut {
    /// Flexion (deg).
    pub theta_deg: f64,
    /// Flexion (rad), as the core computes it.
    pub theta_rad: f64,
    /// Motor dead point or assembly limit.
    pub kind: SingularityKind,
    /// Motor angle there (deg, in (-180, 180]).
    pub alpha_deg: Option<f64>,
    /// Motor angle there (rad).
    pub alpha_rad: Option<f64>,
}

/// The summary of `fbknee fourbar` (the `summary` object of its JSON).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Knee kind.
    pub knee: &'static str,
    /// Motor place.
    pub motor: &'static str,
    /// What the motor angle alpha is.
    pub motor_angle: &'static str,
    /// The four lengths.
    pub lengths_m: Lengths,
    /// Grashof class.
    pub grashof: &'static str,
    /// Singular flexions over the turn.
    pub singularities: Vec<SingularOut>,
    /// Usable flexion range around full extension.
    pub usable_range: Interval,
    /// `d alpha / d theta` at full extension (the motor's torque ratio).
    pub dalpha_dtheta_at_extension: Option<f64>,
    /// The model's `run.mu_min`.
    pub mu_min: f64,
    /// Where `mu >= mu_min` around full extension.
    pub mu_at_least_mu_min: Option<Interval>,
    /// The model's knee joint range.
    pub joint_range: Interval,
    /// Whether the joint range lies inside the usable range.
    pub joint_range_is_usable: bool,
    /// Flexion interval of the curve.
    pub curve_range: CurveRange,
    /// Flexion step of the curve (deg).
    pub step_deg: f64,
}

/// Column names of the curve (JSON keys and CSV header), units in the suffix.
pub const COLUMNS: [&str; 13] = [
    "theta_deg",
    "theta_rad",
    "alpha_deg",
    "alpha_rad",
    "dalpha_dtheta",
    "dtheta_dalpha",
    "mu",
    "beta_deg",
    "beta_rad",
    "icr_x_m",
    "icr_y_m",
    "k_t_x_m",
    "k_t_y_m",
];

/// A sample's values in the order of [`COLUMNS`].
pub fn row(s: &Sample) -> Vec<Option<f64>> {
    vec![
        Some(s.theta.to_degrees()),
        Some(s.theta),
        Some(s.alpha.to_degrees()),
        Some(s.alpha),
        Some(s.dalpha),
        s.dtheta(),
        Some(s.mu),
        Some(s.beta.to_degrees()),
        Some(s.beta),
        s.icr.map(|p| p.x),
        s.icr.map(|p| p.y),
        Some(s.pose.k_t.x),
        Some(s.pose.k_t.y),
    ]
}

/// The report as one JSON object: `summary` and `curve` (one object a sample, keyed by
/// [`COLUMNS`], `null` where a value does not exist).
fn write_json(out: &mut dyn Write, summary: &Summary, curve: &[Sample]) -> anyhow::Result<()> {
    let rows: Vec<serde_json::Map<String, serde_json::Value>> = curve
        .iter()
        .map(|s| {
            COLUMNS
                .iter()
                .zip(row(s))
                .map(|(k, v)| {
                    let v = v
                        .filter(|x| x.is_finite())
                        .map_or(serde_json::Value::Null, |x| x.into());
                    (k.to_string(), v)
                })
                .collect()
        })
        .collect();
    output::write_json(
        out,
        &serde_json::json!({ "summary": summary, "curve": rows }),
    )
}

/// The summary as `key: value` lines (the table's header and the CSV's comments).
fn summary_lines(s: &Summary) -> Vec<(String, String)> {
    let deg_rad = |i: &Interval| {
        format!(
            "{:.4}° ... {:.4}°  ({:.6} ... {:.6} rad)",
            i.lo_deg, i.hi_deg, i.lo_rad, i.hi_rad
        )
    };
    let l = &s.lengths_m;
    let mut lines = vec![
        ("knee".into(), format!("{} four-bar", s.knee)),
        ("motor".into(), format!("{}: {}", s.motor, s.motor_angle)),
        (
            "lengths".into(),
            format!(
                "a = {} m (shin bar AB), b = {} m (bar at B), c = {} m (thigh bar CD), d = {} m (bar at A)",
                l.a, l.b, l.c, l.d
            ),
        ),
        ("Grashof class".into(), s.grashof.into()),
    ];
    if s.singularities.is_empty() {
        lines.push(("singular angles".into(), "none".into()));
    }
    for (i, x) in s.singularities.iter().enumerate() {
        let kind = match x.kind {
            SingularityKind::MotorDeadPoint => "motor dead point (d alpha/d theta = 0)",
            SingularityKind::AssemblyLimit => "assembly limit (bars parallel)",
        };
        let alpha = x
            .alpha_deg
            .map(|a| format!(", alpha = {a:.4}°"))
            .unwrap_or_default();
        lines.push((
            format!("singular angle {}", i + 1),
            format!(
                "theta = {:.4}° ({:.6} rad): {kind}{alpha}",
                x.theta_deg, x.theta_rad
            ),
        ));
    }
    lines.push(("usable flexion range".into(), deg_rad(&s.usable_range)));
    lines.push((
        "d alpha/d theta at theta = 0".into(),
        s.dalpha_dtheta_at_extension
            .map_or("-".into(), |x| format!("{x:.6}")),
    ));
    lines.push((
        format!("mu >= {} (run.mu_min) for", s.mu_min),
        s.mu_at_least_mu_min
            .as_ref()
            .map_or("not even at theta = 0".into(), deg_rad),
    ));
    lines.push((
        "joint range (run.limits)".into(),
        format!(
            "{}° ... {}°, {}",
            s.joint_range.lo_deg,
            s.joint_range.hi_deg,
            if s.joint_range_is_usable {
                "inside the usable range"
            } else {
                "NOT inside the usable range"
            }
        ),
    ));
    lines
}

/// The curve as CSV, the summary in leading `#` comment lines.
fn write_csv(out: &mut dyn Write, summary: &Summary, curve: &[Sample]) -> anyhow::Result<()> {
    let mut comments: Vec<String> = summary_lines(summary)
        .into_iter()
        .map(|(k, v)| format!("{k}: {v}"))
        .collect();
    comments.push(
        "columns: angles in deg and rad, lengths in m; ICR relative to A and K_t relative to K_s, shin frame"
            .into(),
    );
    let rows: Vec<Vec<Option<f64>>> = curve.iter().map(row).collect();
    output::write_csv(out, &comments, &COLUMNS, &rows)
}

/// The summary and a decimated aligned table (angles in degrees, lengths in mm).
fn write_table(
    out: &mut dyn Write,
    summary: &Summary,
    curve: &[Sample],
    step_deg: f64,
) -> anyhow::Result<()> {
    output::write_summary(out, &summary_lines(summary))?;
    // Every 10° (or the nearest multiple of the step): a table to read, not to process.
    let every = ((10.0 / step_deg).round() as i64).max(1);
    let keep = |s: &&Sample| ((s.theta.to_degrees() / step_deg).round() as i64) % every == 0;
    let rows: Vec<Vec<String>> = curve
        .iter()
        .filter(keep)
        .map(|s| {
            let mm = |v: Option<f64>| cell(v.map(|x| 1e3 * x), 2);
            vec![
                cell(Some(s.theta.to_degrees()), 1),
                cell(Some(s.alpha.to_degrees()), 3),
                cell(Some(s.dalpha), 4),
                cell(s.dtheta(), 4),
                cell(Some(s.mu), 4),
                cell(Some(s.beta.to_degrees()), 2),
                mm(s.icr.map(|p| p.x)),
                mm(s.icr.map(|p| p.y)),
                mm(Some(s.pose.k_t.x)),
                mm(Some(s.pose.k_t.y)),
            ]
        })
        .collect();
    writeln!(
        out,
        "\ncurve ({} points every {}°, shown every {}°; --format csv or json for all):",
        curve.len(),
        step_deg,
        every as f64 * step_deg
    )?;
    output::write_table(
        out,
        &[
            "theta[deg]",
            "alpha[deg]",
            "dalpha/dtheta",
            "dtheta/dalpha",
            "mu",
            "beta[deg]",
            "ICR_x[mm]",
            "ICR_y[mm]",
            "K_t_x[mm]",
            "K_t_y[mm]",
        ],
        &rows,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_holds_the_multiples_of_the_step() {
        let g = grid(-0.1, 0.1, 2.0, true);
        let d: Vec<f64> = g.iter().map(|t| t.to_degrees().round()).collect();
        assert_eq!(d, vec![-4.0, -2.0, 0.0, 2.0, 4.0]);
        assert_eq!(grid(-PI, PI, 90.0, false).len(), 5);
    }

    #[test]
    fn the_motor_angle_is_continuous_along_a_sweep() {
        let fb = FourBar::table1(fbknee_core::FourBarKind::Crossed);
        let thetas = grid(-PI, PI, 1.0, false);
        for run in sweep(&fb, &thetas) {
            for w in run.windows(2) {
                assert!((w[1].alpha - w[0].alpha).abs() < 0.2);
            }
        }
    }

    #[test]
    fn rows_match_the_columns() {
        let fb = FourBar::table1(fbknee_core::FourBarKind::Crossed);
        let s = sample(&fb, 0.1).unwrap();
        assert_eq!(row(&s).len(), COLUMNS.len());
    }
}
