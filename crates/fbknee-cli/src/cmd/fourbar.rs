//! `fbknee fourbar`: the four-bar knee's kinematics (SPEC §3, paper §3): lengths, Grashof
//! class, singular angles, usable flexion range, and the curves `alpha(theta)`,
//! `d alpha / d theta`, `mu`, `beta`, ICR and `K_t` along the flexion, printed as a table,
//! JSON or CSV; optionally the figures of paper Figs. 4, 6, 8 (`--plot`) and 7
//! (`--postures`), drawn in [`figures`]. The analysis and its tables are the core's
//! ([`fbknee_core::report::fourbar`], also Python's `fbknee.fourbar_report`); this file
//! parses, prints and plots.

pub mod figures;

use std::io::Write;
use std::path::PathBuf;

pub use fbknee_core::report::fourbar::*;
use fbknee_core::{KneeKind, MotorPlace, SingularityKind};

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
    #[arg(long, value_parser = range_parser(), default_value = "usable")]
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

/// Parser of `--range`: `usable` or `full`.
fn range_parser() -> impl clap::builder::TypedValueParser<Value = CurveRange> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(CurveRange::NAMES).try_map(|s| s.parse::<CurveRange>())
}

impl FourbarArgs {
    /// Runs the subcommand.
    pub fn run(self, out: &mut dyn Write) -> anyhow::Result<()> {
        if let Err(fbknee_core::Error::InvalidParameter { reason, .. }) =
            check_step_deg(self.step_deg)
        {
            return Err(InputError::new(format!(
                "--step-deg {}: {reason}",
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
        let analysis = Analysis::new(&model).map_err(anyhow::Error::new)?;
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

/// The report as one JSON object: `summary` and `curve` (one object a sample, keyed by
/// [`COLUMNS`], `null` where a value does not exist).
fn write_json(out: &mut dyn Write, summary: &Summary, curve: &[Sample]) -> anyhow::Result<()> {
    output::write_json(out, &report_json(summary, curve))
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
