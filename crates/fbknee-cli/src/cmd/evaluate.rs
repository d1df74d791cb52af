//! `fbknee evaluate`: one evaluation of a gait's parameter vector (SPEC §9–§10) with the
//! full record: step length, durations, the criterion `C_W` and its phase parts, the
//! feasibility (largest constraint value), the worst constraints by name, and the impacts
//! with their validity checks. The parameters come from a JSON file (a plain array, or an
//! object with a `params` array such as the `--out` file of an earlier run) or are the
//! built-in starting point; `--out` writes the parameters, the model and the record as one
//! JSON object that `--params` reads back.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::anyhow;
use clap::builder::{PossibleValuesParser, TypedValueParser};
use fbknee_core::gait::paper::{paper_label, paper_params, PAPER_SPEED_KMH};
use fbknee_core::gait::problem::GaitProblem;
use fbknee_core::gait::{initial::initial_guess, Gait, GaitKind, GaitRecord};
use fbknee_core::model::write_atomic;
use fbknee_core::report::params_file::{
    read_params as core_read_params, source_warnings, ParamsSource, ParamsWarning,
};
use fbknee_core::{HeelStrike, KneeKind, Model};
use serde::Serialize;

use super::{
    check_output_file, heel_strike_parser, knee_parser, override_heel_strike, override_knee,
    warn_gait2_only, InputError, ModelFlag,
};
use crate::output::{self, cell};
use crate::speed::{speed_parser, Speed};

use fbknee_core::gait::FEASIBILITY_TOLERANCE;

/// Flags of `fbknee evaluate`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "A --params file is a JSON array of numbers in the gait's parameter \
    order, or an object whose `params` array holds them (the --out file of `evaluate` or \
    `optimize`). Exit code 0 when the evaluation ran, feasible or not; 2 for bad input \
    (parameters that cannot be assembled into a step included, as for `optimize --start`); \
    1 when the evaluation fails otherwise (a singular configuration, a solve that does not \
    converge).\n\n\
    Examples:\n  \
    fbknee evaluate --gait 1\n  \
    fbknee evaluate --gait 2 --knee open --speed 3km/h --out start.json\n  \
    fbknee evaluate --gait 2 --params start.json --samples 64 --worst 20\n  \
    fbknee evaluate --gait 1 --paper --speed 2.2km/h"
)]
pub struct EvaluateArgs {
    /// Which gait: 1 (single support, flat-foot impact) or 2 (double support, toe impact,
    /// single support, heel impact).
    #[arg(long, value_parser = gait_parser())]
    pub gait: GaitKind,

    /// Knee kind, overriding the model's.
    #[arg(long, value_parser = knee_parser(&KneeKind::ALL))]
    pub knee: Option<KneeKind>,

    /// Gait 2's heel-strike constraints, overriding the model's run.heel_strike: `impact`
    /// (SPEC §10's impulse rows, the default) or `at-rest` (the landing heel's velocity held
    /// at zero; docs/MODEL.md).
    #[arg(long, value_parser = heel_strike_parser())]
    pub heel_strike: Option<HeelStrike>,

    /// `--model FILE`.
    #[command(flatten)]
    pub model: ModelFlag,

    /// Walking speed with its unit, e.g. 2.2km/h or 0.61m/s [default: the model's
    /// run.speed_kmh].
    #[arg(long, value_parser = speed_parser(), allow_hyphen_values = true)]
    pub speed: Option<Speed>,

    /// Parameter file (JSON); the built-in starting point if not given. From a result
    /// file its joint-space chart (`chart` or `result.chart`) wins over its `params`: it
    /// describes the gait exactly (SPEC §9); a warning says when the two differ (delete
    /// the chart to evaluate edited params).
    #[arg(long, value_name = "FILE", conflicts_with = "paper")]
    pub params: Option<PathBuf>,

    /// Evaluate the paper's published vector (§6, 2.2 km/h): gait 1 as published; gait 2
    /// with its unreadable hip, step length and landing-foot angle replaced (docs/MODEL.md,
    /// "The paper's vectors").
    #[arg(long)]
    pub paper: bool,

    /// Write the parameters, the model and the full record to FILE (JSON, atomically).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,

    /// Sample intervals per single-support phase (a multiple of 4, at most 1024; double
    /// support gets N/4 rounded up to even) [default: the model's run settings].
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub samples: Option<usize>,

    /// How many of the largest constraint values to list.
    #[arg(
        long,
        value_name = "K",
        default_value_t = 10,
        allow_negative_numbers = true
    )]
    pub worst: usize,
}

/// Parser of `--gait`: `1` or `2`.
pub(crate) fn gait_parser() -> impl TypedValueParser<Value = GaitKind> {
    PossibleValuesParser::new(["1", "2"])
        .try_map(|s| GaitKind::from_number(s.parse::<u8>().unwrap_or(0)))
}

/// The `--out` file: everything needed to read the parameters back and to redo the run.
#[derive(Debug, Serialize)]
pub struct EvaluationFile<'a> {
    /// Version of the tool that wrote the file.
    pub fbknee_version: &'static str,
    /// 1 or 2.
    pub gait: u8,
    /// Knee kind.
    pub knee: &'static str,
    /// Walking speed (km/h).
    pub speed_kmh: f64,
    /// The parameters (the gait's public parameterisation).
    pub params: &'a [f64],
    /// Their names.
    pub param_names: &'a [String],
    /// The joint-space chart evaluated, when it came from a result file (it describes the
    /// gait where `params` may mean the mirror knee flexion, SPEC §9).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub chart: Option<&'a [f64]>,
    /// The model evaluated.
    pub model: &'a Model,
    /// The record of the evaluation.
    pub record: &'a GaitRecord,
}

/// The summary's duration line: the step's and both phases' durations.
pub(crate) fn duration_text(r: &GaitRecord) -> String {
    format!(
        "{} s (DS {} s, SS {} s)",
        cell(Some(r.duration), 4),
        cell(Some(r.duration_ds), 4),
        cell(Some(r.duration_ss), 4)
    )
}

/// The summary's `C_W` line: `criterion` with `digits` decimals, then the record's double-
/// and single-support parts.
pub(crate) fn criterion_text(r: &GaitRecord, criterion: f64, digits: usize) -> String {
    format!(
        "{} (N m)² s / m (DS {}, SS {})",
        cell(Some(criterion), digits),
        cell(Some(r.criterion_ds), 3),
        cell(Some(r.criterion_ss), 3)
    )
}

/// Prints (stderr) the core's warnings about a parameter file that does not fit the run
/// ([`source_warnings`]: recorded for another knee or at another speed, or holding
/// `params` that its chart does not give; the chart is used). `verb` says what the run
/// does with the parameters (`evaluated`), `purpose` what deleting the chart would be for
/// (`to evaluate`).
pub(crate) fn warn_about_source(
    source: &ParamsSource,
    params: &[f64],
    gait: &Gait,
    speed: Speed,
    verb: &str,
    purpose: &str,
) {
    for w in source_warnings(source, params, gait, speed.kmh()) {
        match w {
            ParamsWarning::OtherKnee { recorded, used } => eprintln!(
                "warning: the parameters were recorded for the {recorded} knee, {verb} with the {used} knee"
            ),
            ParamsWarning::OtherSpeed {
                recorded_kmh,
                used_kmh,
            } => eprintln!(
                "warning: the parameters were recorded at {recorded_kmh} km/h, {verb} at {used_kmh:.6} km/h (pass --speed {recorded_kmh}km/h to match)"
            ),
            ParamsWarning::ParamsDifferFromChart {
                file,
                names,
                chart_key,
            } => eprintln!(
                "warning: params in {file} differ from its chart ({}); using the chart; delete `{chart_key}` \
                 {purpose} the edited params",
                names.join(", ")
            ),
        }
    }
}

/// `gait` with `--samples ss` (the core's rule: double support gets a quarter, rounded up
/// to even); a refusal names the flag.
pub(crate) fn with_samples_flag(gait: Gait, ss: usize) -> anyhow::Result<Gait> {
    gait.with_ss_samples(ss).map_err(|e| match e {
        fbknee_core::Error::InvalidParameter { reason, .. } => {
            InputError::new(format!("--samples {ss}: {reason}")).into()
        }
        e => anyhow::Error::new(e).context(format!("--samples {ss}")),
    })
}

/// Reads a parameter file for `gait` by the core's reader ([`core_read_params`]: a JSON
/// array of numbers, or an object with a `params` array and, from `optimize` or
/// `evaluate` output, the joint-space chart). Every failure is an [`InputError`] (exit
/// code 2) starting with the file's name; a wrong length lists the expected names.
pub(crate) fn read_params(path: &Path, gait: &Gait) -> anyhow::Result<(Vec<f64>, ParamsSource)> {
    core_read_params(path, gait).map_err(|e| InputError::new(e.to_string()).into())
}

/// The core's error `e` under `what`: it stays in the chain, so the exit code follows its
/// class (2 for input the core refuses, such as parameters out of reach; 1 otherwise), the
/// one rule of every command.
fn failure(what: &str, e: fbknee_core::Error) -> anyhow::Error {
    anyhow::Error::new(e).context(what.to_string())
}

impl EvaluateArgs {
    /// Runs the subcommand.
    pub fn run(self, out: &mut dyn Write) -> anyhow::Result<()> {
        let model = override_heel_strike(
            override_knee(self.model.load()?, self.knee)?,
            self.heel_strike,
        );
        let speed = match self.speed {
            Some(v) => v,
            None => Speed::from_kmh(model.run.speed_kmh)
                .map_err(|e| InputError::new(format!("the model's run.speed_kmh: {e}")))?,
        };
        let n = self.gait.number();
        if let Some(path) = &self.out {
            check_output_file("--out", path)?;
        }
        warn_gait2_only(self.gait, &[("--heel-strike", self.heel_strike.is_some())]);
        let mut gait = Gait::new(&model, self.gait, speed.mps())?;
        if let Some(ss) = self.samples {
            gait = with_samples_flag(gait, ss)?;
        }
        let (params, source) = match (&self.params, self.paper) {
            (Some(path), _) => read_params(path, &gait)?,
            (None, true) => (
                paper_params(&gait).map_err(|e| {
                    failure(
                        &format!("the paper's gait-{n} vector cannot be evaluated"),
                        e,
                    )
                })?,
                ParamsSource::other(paper_label(self.gait), Some(PAPER_SPEED_KMH)),
            ),
            (None, false) => (
                // The core's error stays the source: a speed the heuristic cannot serve is
                // bad input (exit code 2).
                initial_guess(&gait).map_err(|e| {
                    anyhow::Error::new(e)
                        .context(format!("the built-in starting point of gait {n} fails"))
                })?,
                ParamsSource::other("built-in starting point", None),
            ),
        };
        let knee = model.knee.kind.name();
        warn_about_source(&source, &params, &gait, speed, "evaluated", "to evaluate");
        // A result file's chart is the gait itself; its public parameters may mean the
        // mirror knee flexion (SPEC §9).
        let evaluated = match &source.chart {
            Some(chart) => {
                GaitProblem::new(gait.clone()).and_then(|prob| prob.evaluate_chart(chart, true))
            }
            None => gait.evaluate(&params, true),
        };
        let evaluation = evaluated.map_err(|e| {
            failure(
                &format!(
                    "the parameters ({}) cannot be assembled into a step of gait {n}",
                    source.label
                ),
                e,
            )
        })?;
        let record = evaluation
            .record
            .ok_or_else(|| anyhow!("the core returned no record of the evaluation"))?;

        let mut written: Option<anyhow::Result<()>> = None;
        if let Some(path) = &self.out {
            let file = EvaluationFile {
                fbknee_version: env!("CARGO_PKG_VERSION"),
                gait: n,
                knee,
                speed_kmh: speed.kmh(),
                params: &record.params,
                param_names: &record.param_names,
                chart: source.chart.as_deref(),
                model: &model,
                record: &record,
            };
            written = Some(
                serde_json::to_vec_pretty(&file)
                    .map_err(anyhow::Error::new)
                    .and_then(|mut text| {
                        text.push(b'\n');
                        Ok(write_atomic(path, &text)?)
                    }),
            );
        }
        // The report is printed also when the record could not be written.
        let write_error = written.as_ref().and_then(|w| w.as_ref().err());
        write_report(
            out,
            &self,
            &gait,
            speed,
            &source.label,
            &record,
            write_error,
        )?;
        match (written, &self.out) {
            (Some(Err(e)), Some(path)) => Err(e.context(format!(
                "the record could not be written to {}",
                path.display()
            ))),
            _ => Ok(()),
        }
    }
}

fn write_report(
    out: &mut dyn Write,
    args: &EvaluateArgs,
    gait: &Gait,
    speed: Speed,
    source: &str,
    r: &GaitRecord,
    write_error: Option<&anyhow::Error>,
) -> anyhow::Result<()> {
    let s = gait.settings();
    let (gait_line, samples) = match gait.kind() {
        GaitKind::One => (
            "1 (single support on a flat foot, flat-foot impact)",
            format!("{} intervals per single support", s.samples_ss),
        ),
        GaitKind::Two => (
            "2 (double support, toe impact, single support, heel impact)",
            format!(
                "{} intervals per single support, {} per double support",
                s.samples_ss, s.samples_ds
            ),
        ),
    };
    let max = r.max_violation;
    let feasible = max <= FEASIBILITY_TOLERANCE;
    let mut lines = vec![
        ("gait".to_string(), gait_line.to_string()),
        ("knee".to_string(), r.knee.clone()),
        ("speed".to_string(), speed.to_string()),
        (
            "parameters".to_string(),
            format!("{source} ({} values)", r.params.len()),
        ),
        ("samples".to_string(), samples),
        (
            "step length".to_string(),
            format!("{} m (ankle to ankle)", cell(Some(r.step_length), 4)),
        ),
        ("duration".to_string(), duration_text(r)),
        ("C_W".to_string(), criterion_text(r, r.criterion, 3)),
        (
            "feasibility".to_string(),
            format!(
                "{}: max violation {:.3e} over {} constraints (feasible when <= {:.0e})",
                if feasible { "feasible" } else { "infeasible" },
                max,
                r.constraints.len(),
                FEASIBILITY_TOLERANCE
            ),
        ),
    ];
    lines.push((
        "finer grid".to_string(),
        match &r.fine_grid_error {
            None => format!(
                "max violation {:.3e} on a grid 4x finer",
                r.max_violation_fine
            ),
            Some(e) => format!("the step cannot be assembled on a grid 4x finer: {e}"),
        },
    ));
    lines.push(("physics".to_string(), output::physics_text(r)));
    if let Some(c) = &r.heel_strike_cone {
        lines.push(("heel strike".to_string(), output::heel_strike_text(c)));
    }
    if let Some(p) = &args.out {
        lines.push((
            "record".to_string(),
            match write_error {
                None => format!("written to {}", p.display()),
                Some(e) => format!("NOT written to {} ({e})", p.display()),
            },
        ));
    }
    output::write_summary(out, &lines)?;

    writeln!(out, "\nparameters:")?;
    let rows: Vec<Vec<String>> = r
        .param_names
        .iter()
        .zip(&r.params)
        .enumerate()
        .map(|(i, (n, v))| vec![i.to_string(), n.clone(), format!("{v:.6}")])
        .collect();
    output::write_table(out, &["#", "name", "value"], &rows)?;

    let worst = r.worst_constraints(args.worst);
    if !worst.is_empty() {
        writeln!(
            out,
            "\nworst constraints ({} of {}, largest first; > 0 is violated):",
            worst.len(),
            r.constraints.len()
        )?;
        let rows: Vec<Vec<String>> = worst
            .iter()
            .map(|(info, v)| {
                vec![
                    info.name.clone(),
                    info.phase.to_string(),
                    cell(Some(info.time), 4),
                    format!("{v:.4e}"),
                ]
            })
            .collect();
        output::write_table(out, &["name", "phase", "t[s]", "value"], &rows)?;
    }

    writeln!(out, "\nimpacts:")?;
    let yes = |b: bool| if b { "yes" } else { "NO" }.to_string();
    let rows: Vec<Vec<String>> = r
        .impacts
        .iter()
        .map(|i| {
            let v = &i.impact.validity;
            vec![
                i.name.to_string(),
                cell(Some(i.t), 4),
                yes(v.all()),
                yes(v.normal_impulse_positive),
                yes(v.friction_cone),
                yes(v.cop_inside_foot),
                yes(v.leaving_upwards),
                cell(Some(i.impact.kinetic[0]), 4),
                cell(Some(i.impact.kinetic[1]), 4),
            ]
        })
        .collect();
    output::write_table(
        out,
        &[
            "name",
            "t[s]",
            "valid",
            "normal>=0",
            "friction",
            "CoP in foot",
            "leaves up",
            "KE- [J]",
            "KE+ [J]",
        ],
        &rows,
    )?;
    Ok(())
}
