//! `fbknee codesign`: the best four-bar knee for this robot, its lengths optimised together
//! with the gait of every speed (the core's `codesign` module; docs/CODESIGN.md). Writes
//! into `--out DIR`: `winner.toml`, `codesign.json` and three figures (the linkages at 0, 50
//! and 100 degrees with their ICR paths, `C_W` against speed for the knees, the transmission
//! factor over the gait). Exit code 0 when the winner is feasible, 1 when it is not (every
//! file still written), 2 for bad input.

use std::io::Write;
use std::path::PathBuf;

use clap::builder::TypedValueParser;
use fbknee_core::codesign::{
    codesign_threads, transmission_over_gait, write_outputs, CodesignReport, CodesignSettings,
    CodesignSpec,
};
use fbknee_core::gait::GaitKind;
use fbknee_core::{FourBar, KneeKind, MotorPlace};

use super::evaluate::gait_parser;
use super::fourbar::figures::LinkagePairFigure;
use super::sweep::{speeds_parser, SpeedList};
use super::{jobs_flag, knee_parser, model_error, prepare_output_dir, InputError, ModelFlag};
use crate::figures::{cost_vs_speed, Labelled};
use crate::plot::render_to_file;

/// `--motor`: one place or `all`.
#[derive(Debug, Clone, PartialEq)]
pub enum MotorChoice {
    /// One motor place.
    One(MotorPlace),
    /// Every motor place, each co-designed on its own.
    All,
}

fn motor_choice_parser() -> impl TypedValueParser<Value = MotorChoice> {
    clap::builder::StringValueParser::new().try_map(|s| {
        if s.trim().eq_ignore_ascii_case("all") {
            Ok(MotorChoice::All)
        } else {
            s.parse::<MotorPlace>().map(MotorChoice::One)
        }
    })
}

/// Flags of `fbknee codesign`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Minimises C_W at one speed, or the weighted mean over --speeds (one gait \
    per speed, one linkage for all), over the four-bar's lengths a, b, c, d and every \
    speed's gait parameters together, with exact derivatives. The bars' masses follow their \
    lengths (the model's mass per metre, [codesign] table); the linkage assembles on its \
    branch with no dead point over the knee's range and mu >= mu_min at every sample; \
    lengths within [codesign] bounds (default 10-60 mm). Starts: Table 1's linkage with the \
    global search's optima, and a Latin-hypercube design over the length box. The table \
    compares Table 1's crossed and open linkages and the revolute knee (plain and \
    mass-matched) on the same speeds.\n\n\
    Exit code 0 when the winner is feasible, 1 when not (every file still written), 2 for \
    bad input.\n\nExamples:\n  fbknee codesign --gait 1 --out cd-g1\n  fbknee codesign \
    --gait 1 --knee open --motor all --out cd-open\n  fbknee codesign --gait 1 --speeds \
    1.5,2.2,2.9km/h --out cd-3\n  fbknee optimize --model cd-g1/winner.toml --gait 1"
)]
pub struct CodesignArgs {
    /// The gait.
    #[arg(long, value_parser = gait_parser(), default_value = "1")]
    pub gait: GaitKind,

    /// The assembly co-designed [default: the model's knee].
    #[arg(long, value_parser = knee_parser(&[KneeKind::Crossed, KneeKind::Open]))]
    pub knee: Option<KneeKind>,

    /// Motor place (shin_b, shin_a, thigh_c, thigh_d, flexion) or `all` (each co-designed
    /// on its own, and tabulated) [default: the model's].
    #[arg(long, value_parser = motor_choice_parser())]
    pub motor: Option<MotorChoice>,

    /// Speeds with a unit: `2.2km/h`, `1.5,2.2,2.9km/h`, `1.5:2.9:0.7km/h` [default: the model's
    /// run speed].
    #[arg(long, value_parser = speeds_parser(), allow_hyphen_values = true)]
    pub speeds: Option<SpeedList>,

    /// Weights of the speeds in the mean of C_W (comma-separated, one per speed) [default:
    /// equal].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub weights: Vec<f64>,

    /// Output folder (created; existing files of the same names are replaced).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// Single-support samples per phase [default: the model's, 32].
    #[arg(long)]
    pub samples: Option<usize>,

    /// A small design and search (tests, smoke runs): about a tenth of the time.
    #[arg(long)]
    pub quick: bool,

    /// Points of the design over the length box [default: 12; --quick 4; at most 10000].
    #[arg(long)]
    pub design_points: Option<usize>,

    /// Skip the reference knees (Table 1 crossed and open, revolute plain and
    /// mass-matched) of the table.
    #[arg(long)]
    pub no_references: bool,

    /// Skip the figures.
    #[arg(long)]
    pub no_figures: bool,

    /// Threads [default: all cores]; the result does not depend on it.
    #[arg(long)]
    pub jobs: Option<usize>,

    /// `--model FILE`.
    #[command(flatten)]
    pub model: ModelFlag,
}

impl CodesignArgs {
    /// Runs the subcommand.
    pub fn run(self, out: &mut dyn Write) -> anyhow::Result<()> {
        let jobs = jobs_flag(self.jobs)?;
        let mut model = self.model.load()?;
        if let Some(k) = self.knee {
            model.knee.kind = k;
        }
        if !model.knee.kind.is_four_bar() {
            return Err(InputError::new(
                "the model's knee is revolute: give --knee crossed or --knee open",
            )
            .into());
        }
        let motors = match &self.motor {
            None => vec![model.knee.motor],
            Some(MotorChoice::One(m)) => vec![*m],
            Some(MotorChoice::All) => MotorPlace::ALL.to_vec(),
        };
        let speeds_kmh = match &self.speeds {
            Some(s) => s.0.clone(),
            None => vec![model.run.speed_kmh],
        };
        if !self.weights.is_empty() && self.weights.len() != speeds_kmh.len() {
            return Err(InputError::new(format!(
                "--weights: {} weights for {} speeds",
                self.weights.len(),
                speeds_kmh.len()
            ))
            .into());
        }
        let mut settings = if self.quick {
            CodesignSettings::quick()
        } else {
            CodesignSettings::default()
        };
        if let Some(n) = self.design_points {
            settings.design_points = n;
        }
        settings.references = !self.no_references;
        let spec = CodesignSpec {
            model,
            gait: self.gait,
            motors,
            speeds_kmh,
            weights: self.weights.clone(),
            samples: self.samples,
            settings,
        };
        // Settings refused before the output folder is made (issue 28: design points).
        spec.settings
            .validate()
            .map_err(|e| model_error("codesign", &e))?;
        prepare_output_dir("--out", &self.out)?;
        let stop = super::ctrl_c();
        let report =
            codesign_threads(&spec, jobs, Some(&stop)).map_err(|e| model_error("codesign", &e))?;
        let written = write_outputs(&report, &self.out).map_err(|e| model_error("codesign", &e))?;
        print_report(out, &report)?;
        for p in &written {
            writeln!(out, "{} written", p.display())?;
        }
        if !self.no_figures {
            for p in figures(&report, &self.out)? {
                writeln!(out, "{} written", p.display())?;
            }
        }
        if stop.is_requested() {
            return Err(super::Interrupted("codesign".into()).into());
        }
        if !report.winner().feasible {
            anyhow::bail!("the co-designed linkage is not feasible (see codesign.json)");
        }
        Ok(())
    }
}

/// Prints the summary: per motor place the winner and its checks, the table, the verdict.
fn print_report(out: &mut dyn Write, r: &CodesignReport) -> anyhow::Result<()> {
    writeln!(
        out,
        "co-design: gait {}, {} knee, speeds {} km/h, {} samples, bounds a {:?} b {:?} c {:?} d {:?} mm, mass per metre b {:.3} d {:.3} kg/m",
        r.gait,
        r.knee,
        r.speeds_kmh
            .iter()
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join(", "),
        r.samples_ss,
        r.bounds[0].map(|x| x * 1e3),
        r.bounds[1].map(|x| x * 1e3),
        r.bounds[2].map(|x| x * 1e3),
        r.bounds[3].map(|x| x * 1e3),
        r.mass_per_metre[0],
        r.mass_per_metre[1]
    )?;
    for (i, m) in r.motors.iter().enumerate() {
        let l = m.lengths.map(|x| x * 1e3);
        writeln!(
            out,
            "\nmotor {}{}: a b c d = {:.2} {:.2} {:.2} {:.2} mm, bars {:.3} + {:.3} kg; C_W {:.4} (Table 1 {:.4}, {:+.1}%); {}",
            m.motor.name(),
            if i == r.best { " (best)" } else { "" },
            l[0],
            l[1],
            l[2],
            l[3],
            m.masses[0],
            m.masses[1],
            m.criterion,
            m.start_criterion,
            100.0 * (m.criterion / m.start_criterion - 1.0),
            if m.feasible { "feasible" } else { "NOT feasible" }
        )?;
        for s in &m.speeds {
            writeln!(
                out,
                "  {} km/h: C_W {:.4} (Table 1 {:.4}), max violation {:.1e} (4x grid {:.1e}), min mu {:.3}",
                s.speed_kmh, s.criterion, s.start_criterion, s.max_violation, s.max_violation_fine, s.min_mu
            )?;
        }
        writeln!(
            out,
            "  linkage over the knee's range: {} singularities, least discriminant {:.3}, least motor ratio {:.3}",
            m.linkage.singularities_in_range.len(),
            m.linkage.min_discriminant,
            m.linkage.min_motor_ratio
        )?;
        writeln!(
            out,
            "  starts: {}",
            m.starts
                .iter()
                .map(|s| format!(
                    "{} {:.3}{}",
                    s.origin,
                    s.criterion,
                    if s.max_violation > 1e-6 {
                        " (infeasible)"
                    } else {
                        ""
                    }
                ))
                .collect::<Vec<_>>()
                .join(", ")
        )?;
    }
    writeln!(out, "\n{}", r.table())?;
    writeln!(out, "verdict: {}", r.verdict)?;
    writeln!(out, "elapsed {:.1} s", r.elapsed_s)?;
    Ok(())
}

/// The figures: linkages (Table 1 and the winner at 0, 50, 100 degrees with the ICR path),
/// `C_W` against speed, the transmission factor over the gait.
fn figures(r: &CodesignReport, dir: &std::path::Path) -> anyhow::Result<Vec<PathBuf>> {
    let w = r.winner();
    let table1 = FourBar::from_params(&{
        let mut k = w.model.knee.clone();
        let t = fbknee_core::Model::default().knee;
        k.a = t.a;
        k.b = t.b;
        k.c = t.c;
        k.d = t.d;
        k
    })
    .map_err(|e| model_error("codesign", &e))?;
    let won = FourBar::from_params(&w.model.knee).map_err(|e| model_error("codesign", &e))?;
    let lim = &w.model.run.limits;
    let (lo, hi) = (lim.knee_min_deg.to_radians(), lim.knee_max_deg.to_radians());
    let mm = |f: &FourBar| {
        format!(
            "{:.1} {:.1} {:.1} {:.1} mm",
            f.a * 1e3,
            f.b * 1e3,
            f.c * 1e3,
            f.d * 1e3
        )
    };
    let mut out = Vec::new();
    let fig = LinkagePairFigure {
        title: format!(
            "{} four-bar knee, motor {}: Table 1 against the co-designed linkage (gait {})",
            r.knee,
            w.motor.name(),
            r.gait
        ),
        linkages: vec![
            (format!("Table 1 ({})", mm(&table1)), table1),
            (format!("co-designed ({})", mm(&won)), won),
        ],
        flexions: vec![lo, 0.5 * (lo + hi), hi],
        range: (lo, hi),
    };
    let p = dir.join("linkage.svg");
    render_to_file(&p, "--out", &fig)?;
    out.push(p);
    // C_W against speed: the co-designed linkages and the references.
    let mut series: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for m in &r.motors {
        series.push((
            format!("co-designed {} / {}", r.knee, m.motor.name()),
            m.speeds
                .iter()
                .map(|s| (s.speed_kmh, s.criterion))
                .collect(),
        ));
    }
    for x in &r.references {
        series.push((
            x.name.clone(),
            r.speeds_kmh
                .iter()
                .zip(&x.criteria)
                .filter_map(|(v, c)| c.map(|c| (*v, c)))
                .collect(),
        ));
    }
    let borrowed: Vec<(&str, Vec<(f64, f64)>)> = series
        .iter()
        .map(|(n, p)| (n.as_str(), p.clone()))
        .collect();
    let p = dir.join("cost_vs_speed.svg");
    cost_vs_speed(
        &p,
        &format!(
            "C_W against speed, gait {}: co-designed and reference knees",
            r.gait
        ),
        &borrowed,
    )?;
    out.push(p);
    // The transmission factor over the gait (first speed), Table 1 against the winner.
    let s = &w.speeds[0];
    let labels = [
        format!("Table 1, {} km/h", s.speed_kmh),
        format!("co-designed, {} km/h", s.speed_kmh),
    ];
    let records: Vec<Labelled> = vec![(&labels[0], &s.start_record), (&labels[1], &s.record)];
    let p = dir.join("transmission.svg");
    crate::figures::transmission(&p, &records, w.model.run.mu_min, transmission_over_gait)?;
    out.push(p);
    Ok(out)
}
