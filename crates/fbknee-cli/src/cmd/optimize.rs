//! `fbknee optimize`: the gait optimisation of SPEC §10 with our SQP (QP subproblems on
//! Clarabel): the iteration log with `--verbose`, then a summary (status, `C_W`, step,
//! durations, the tightest constraints, time). The result file (parameters, record, chart,
//! settings, model, version) is always written, atomically, also when the run fails; the
//! exit code is 0 only for a converged, feasible gait.

use std::io::Write;
use std::path::PathBuf;

use anyhow::anyhow;
use fbknee_core::gait::optimize::{
    optimize_chart_interruptible, optimize_interruptible, AtRestFirst, OptimizeResult,
    OptimizeSettings,
};
use fbknee_core::gait::{initial::initial_guess, Gait, GaitKind};
use fbknee_core::model::write_atomic;
use fbknee_core::optim::Status;
use fbknee_core::{HeelStrike, KneeKind, Model};
use serde::Serialize;

use super::evaluate::{
    criterion_text, duration_text, gait_parser, read_params, warn_about_source, with_samples_flag,
};
use super::{
    check_output_file, heel_strike_parser, knee_parser, override_heel_strike, override_knee,
    warn_gait2_only, InputError, ModelFlag,
};
use crate::output::{self, cell};
use crate::speed::{speed_parser, Speed};

/// Flags of `fbknee optimize`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Exit code 0 when the SQP converged to a feasible gait (every \
    constraint within 1e-6); 1 otherwise (the best point is still written to --out); 2 for bad \
    input; 130 after Ctrl-C, which stops the SQP within one iteration and writes the best point \
    so far (a second Ctrl-C quits at once).\n\nExamples:\n  fbknee optimize --gait 2\n  fbknee optimize --gait 1 --knee revolute \
    --speed 3km/h --out g1.json --verbose\n  fbknee optimize --gait 2 --start g2.json --starts 8\n  fbknee optimize --gait 2 --no-at-rest-first"
)]
pub struct OptimizeArgs {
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

    /// Gait 2 with the `impact` rows: run the SQP on the impact rows from the start.
    /// Without it the SQP first optimises with the heel landing at rest and keeps that
    /// optimum if it satisfies the impact rows and they admit only a landing at rest there
    /// (else it continues on the impact rows from it); either way the result is reported
    /// on the impact rows (docs/MODEL.md).
    #[arg(long)]
    pub no_at_rest_first: bool,

    /// How the SQP's derivatives are computed: `exact` (forward-mode automatic
    /// differentiation through the model) or `fd` (central finite differences, for
    /// comparison).
    #[arg(long, value_parser = super::derivatives_parser(), default_value = "exact")]
    pub derivatives: fbknee_core::gait::problem::DerivativeMethod,

    /// `--model FILE`.
    #[command(flatten)]
    pub model: ModelFlag,

    /// Walking speed with its unit, e.g. 2.2km/h or 0.61m/s [default: the model's
    /// run.speed_kmh].
    #[arg(long, value_parser = speed_parser(), allow_hyphen_values = true)]
    pub speed: Option<Speed>,

    /// Starting parameters (JSON, as `evaluate --params`); the built-in start if not given.
    /// From a result file its joint-space chart (`result.chart` or `chart`) wins over its
    /// `params`: it describes the gait exactly (SPEC §9); a warning says when the two
    /// differ (delete the chart to start from edited params).
    #[arg(long, value_name = "FILE")]
    pub start: Option<PathBuf>,

    /// Result file (JSON, written atomically) [default: optimize-gait<N>-<knee>.json].
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,

    /// Number of starts (the start and its deterministic perturbations, 1 to 1000)
    /// [default: 1 for gait 1, 4 for gait 2].
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub starts: Option<usize>,

    /// SQP iteration limit per start. A start that ends nearly feasible without
    /// converging is projected onto the constraints and the SQP restarted there for up to
    /// min(N, 100) more iterations, so a start may run up to about twice N iterations
    /// (gait 2's at-rest-first run, see --no-at-rest-first, may run a second time).
    #[arg(
        long,
        value_name = "N",
        default_value_t = 300,
        allow_negative_numbers = true
    )]
    pub max_iterations: usize,

    /// Sample intervals per single-support phase (a multiple of 4, at most 1024).
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub samples: Option<usize>,

    /// Constraint screening of the QPs: constraints whose scaled value is within T of
    /// active enter (others when a trial point violates them); `inf` for every constraint
    /// in every QP [default: 0.05 for gait 1, 0.5 for gait 2].
    #[arg(long, value_name = "T", allow_hyphen_values = true)]
    pub screening: Option<f64>,

    /// Print the SQP's iteration log (to stderr).
    #[arg(long)]
    pub verbose: bool,

    /// How many of the tightest constraints to list.
    #[arg(
        long,
        value_name = "K",
        default_value_t = 8,
        allow_negative_numbers = true
    )]
    pub worst: usize,
}

/// The result file.
#[derive(Debug, Serialize)]
pub struct ResultFile<'a> {
    /// Version of the tool that wrote the file.
    pub fbknee_version: &'static str,
    /// 1 or 2.
    pub gait: u8,
    /// Knee kind.
    pub knee: &'static str,
    /// Walking speed (km/h).
    pub speed_kmh: f64,
    /// The public parameters of the kept point (read back by `--params` / `--start`).
    pub params: &'a [f64],
    /// Their names.
    pub param_names: &'a [String],
    /// The optimiser's settings.
    pub settings: &'a OptimizeSettings,
    /// The model.
    pub model: &'a Model,
    /// The outcome (status, C_W, chart, record, log, starts).
    pub result: &'a OptimizeResult,
}

impl OptimizeArgs {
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
        let mut gait = Gait::new(&model, self.gait, speed.mps())?;
        if let Some(ss) = self.samples {
            gait = with_samples_flag(gait, ss)?;
        }
        let starts = self.starts.unwrap_or(match self.gait {
            GaitKind::One => 1,
            GaitKind::Two => 4,
        });
        if starts == 0 || starts > 1000 {
            return Err(
                InputError::new(format!("--starts {starts}: must be between 1 and 1000")).into(),
            );
        }
        if self.max_iterations == 0 {
            return Err(InputError::new("--max-iterations must be at least 1").into());
        }
        let knee = model.knee.kind.name();
        let path = self
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from(format!("optimize-gait{n}-{knee}.json")));
        // Refused now rather than after the optimisation.
        check_output_file("--out", &path)?;
        warn_gait2_only(
            self.gait,
            &[
                ("--heel-strike", self.heel_strike.is_some()),
                ("--no-at-rest-first", self.no_at_rest_first),
            ],
        );
        let (start, start_chart) = match &self.start {
            Some(path) => {
                let (p, source) = read_params(path, &gait)?;
                warn_about_source(&source, &p, &gait, speed, "optimised", "to start from");
                (p, source.chart)
            }
            None => (
                initial_guess(&gait).map_err(|e| {
                    anyhow::Error::new(e)
                        .context(format!("the built-in starting point of gait {n} fails"))
                })?,
                None,
            ),
        };
        let mut settings = OptimizeSettings {
            starts,
            ..OptimizeSettings::default()
        };
        if let Some(t) = self.screening {
            settings = settings.with_screening(t).map_err(|e| {
                InputError::new(format!("--screening {}: {e}", fbknee_core::error::Num(t)))
            })?;
        }
        settings.sqp.max_iterations = self.max_iterations;
        settings.sqp.verbose = self.verbose;
        settings.at_rest_first = !self.no_at_rest_first;
        settings.derivatives = self.derivatives;
        // A result file's chart is the gait itself (its public parameters may mean the
        // mirror knee flexion, SPEC §9).
        let stop = super::ctrl_c();
        let r = match &start_chart {
            Some(chart) => optimize_chart_interruptible(&gait, chart, &settings, Some(&stop)),
            None => optimize_interruptible(&gait, Some(&start), &settings, Some(&stop)),
        }
        // The core's error stays the source: a start it refuses is bad input (exit code 2).
        .map_err(|e| anyhow::Error::new(e).context("the optimisation could not start"))?;
        let file = ResultFile {
            fbknee_version: env!("CARGO_PKG_VERSION"),
            gait: n,
            knee,
            speed_kmh: speed.kmh(),
            params: &r.params,
            param_names: &r.record.param_names,
            settings: &settings,
            model: &model,
            result: &r,
        };
        // The summary is printed whether or not the file could be written: a failed write
        // must not lose the result.
        let written = serde_json::to_vec_pretty(&file)
            .map_err(anyhow::Error::new)
            .and_then(|mut text| {
                text.push(b'\n');
                Ok(write_atomic(&path, &text)?)
            });
        finish(out, &self, speed, &r, &path, written)
    }
}

/// Prints the summary, then returns the outcome: the write's error if the result file
/// could not be written (the summary says so and is all that is left of the run), else an
/// error when the run did not succeed.
fn finish(
    out: &mut dyn Write,
    args: &OptimizeArgs,
    speed: Speed,
    r: &OptimizeResult,
    path: &std::path::Path,
    written: anyhow::Result<()>,
) -> anyhow::Result<()> {
    write_summary(out, args, speed, r, path, written.as_ref().err())?;
    if let Err(e) = written {
        return Err(e.context(format!(
            "the result could not be written to {} (status {}{}; the summary above is all \
             that is left of it)",
            path.display(),
            r.status,
            if r.feasible {
                ", feasible"
            } else {
                ", infeasible"
            }
        )));
    }
    if r.status == Status::Interrupted {
        Err(anyhow::Error::new(super::Interrupted(format!(
            "interrupted (Ctrl-C) after {} iterations: the best point so far ({}) is in {}",
            r.iterations,
            if r.feasible { "feasible" } else { "infeasible" },
            path.display()
        ))))
    } else if r.success {
        Ok(())
    } else {
        Err(anyhow!(
            "{}",
            failure_message(args.gait.number(), &r.record.knee, r, path)
        ))
    }
}

/// The final message of a run that did not succeed, matching its status line: feasible but
/// not converged, or infeasible.
fn failure_message(n: u8, knee: &str, r: &OptimizeResult, path: &std::path::Path) -> String {
    if r.feasible {
        format!(
            "gait {n} ({knee}) is feasible but the SQP did not converge (status {}, max \
             violation {:.3e}); the best point is in {}",
            r.status,
            r.record.max_violation,
            path.display()
        )
    } else {
        format!(
            "gait {n} ({knee}) did not converge to a feasible gait: status {}, max violation \
             {:.3e}; the best point is in {}",
            r.status,
            r.record.max_violation,
            path.display()
        )
    }
}

fn write_summary(
    out: &mut dyn Write,
    args: &OptimizeArgs,
    speed: Speed,
    r: &OptimizeResult,
    path: &std::path::Path,
    write_error: Option<&anyhow::Error>,
) -> anyhow::Result<()> {
    let rec = &r.record;
    let mut lines = vec![
        (
            "gait".to_string(),
            format!("{} ({} knee)", rec.gait, rec.knee),
        ),
        ("speed".to_string(), speed.to_string()),
        (
            "status".to_string(),
            format!(
                "{}{} after {} iterations (start {} of {}{})",
                r.status,
                if r.feasible {
                    ", feasible"
                } else {
                    ", INFEASIBLE"
                },
                r.iterations,
                r.kept_start + 1,
                r.starts.len(),
                match r.restart_iteration {
                    Some(k) =>
                        format!("; restarted at iteration {k} from its projected last iterate"),
                    None => String::new(),
                }
            ),
        ),
        ("C_W".to_string(), criterion_text(rec, r.criterion, 4)),
        (
            "step length".to_string(),
            format!("{} m", cell(Some(rec.step_length), 4)),
        ),
        ("duration".to_string(), duration_text(rec)),
        (
            "max violation".to_string(),
            match &rec.fine_grid_error {
                None => format!(
                    "{:.3e} at the samples, {:.3e} on a 4x finer grid",
                    rec.max_violation, rec.max_violation_fine
                ),
                Some(e) => format!(
                    "{:.3e} at the samples; the step cannot be assembled on a 4x finer grid ({e})",
                    rec.max_violation
                ),
            },
        ),
        ("time".to_string(), {
            let t = &r.time;
            format!(
                "{:.2} s ({} gait evaluations, {} {} derivative passes; summed over the \
                     SQP runs: derivatives {:.2} s, evaluations {:.2} s, QPs {:.2} s, \
                     other {:.2} s)",
                r.elapsed_s,
                r.evaluations,
                r.derivative_evaluations,
                match args.derivatives {
                    fbknee_core::gait::problem::DerivativeMethod::Exact => "exact",
                    fbknee_core::gait::problem::DerivativeMethod::Fd => "finite-difference",
                },
                t.derivatives_s,
                t.evaluations_s,
                t.qp_s,
                t.other_s
            )
        }),
        (
            "result".to_string(),
            match write_error {
                None => format!("written to {}", path.display()),
                Some(e) => format!("NOT written to {} ({e})", path.display()),
            },
        ),
    ];
    // after the constraint lines, before "time"
    let mut extra = Vec::new();
    if let Some(c) = &rec.heel_strike_cone {
        extra.push(("heel strike".to_string(), output::heel_strike_text(c)));
    }
    if let Some(a) = r.at_rest_first {
        let text = match a {
            AtRestFirst::Certified => {
                "optimised with the heel landing at rest; kept: the impact rows admit only that \
                 landing here (the log is the at-rest run's)"
            }
            AtRestFirst::Continued => {
                "the at-rest optimum does not hold on the impact rows: continued on them from it"
            }
        };
        extra.push(("at rest first".to_string(), text.to_string()));
    }
    let at = lines
        .iter()
        .position(|(k, _)| k == "time")
        .unwrap_or(lines.len());
    lines.splice(at..at, extra);
    if !r.params_reproduce {
        lines.push((
            "note".to_string(),
            "a knee ends just beyond its flexion of maximum reach: the public parameters \
             mean the smaller flexion (SPEC §9), so the result's `chart` carries the gait \
             (`evaluate --params` and `optimize --start` read it from the file)"
                .to_string(),
        ));
    }
    output::write_summary(out, &lines)?;
    if r.starts.len() > 1 {
        writeln!(out, "\nstarts:")?;
        let rows: Vec<Vec<String>> = r
            .starts
            .iter()
            .map(|s| {
                vec![
                    (s.start + 1).to_string(),
                    s.status.to_string(),
                    cell(Some(s.criterion), 3),
                    format!("{:.2e}", s.max_violation),
                    s.iterations.to_string(),
                ]
            })
            .collect();
        output::write_table(
            out,
            &["start", "status", "C_W", "max violation", "iterations"],
            &rows,
        )?;
    }
    let worst = rec.worst_constraints(args.worst);
    if !worst.is_empty() {
        writeln!(
            out,
            "\ntightest constraints (largest first; <= 0 is satisfied):"
        )?;
        let rows: Vec<Vec<String>> = worst
            .iter()
            .map(|(info, v)| {
                vec![
                    info.name.clone(),
                    info.phase.to_string(),
                    cell(Some(info.time), 4),
                    format!("{v:.3e}"),
                ]
            })
            .collect();
        output::write_table(out, &["name", "phase", "t[s]", "value"], &rows)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use fbknee_core::gait::optimize::optimize;

    #[test]
    fn a_failed_write_still_prints_the_summary_and_reports_the_write() {
        let model = Model::default();
        let speed = Speed::from_kmh(2.2).unwrap();
        let gait = Gait::new(&model, GaitKind::One, speed.mps()).unwrap();
        let mut settings = OptimizeSettings::default();
        settings.sqp.max_iterations = 2;
        let r = optimize(&gait, None, &settings).unwrap();
        let args = OptimizeArgs {
            gait: GaitKind::One,
            knee: None,
            heel_strike: None,
            no_at_rest_first: false,
            derivatives: fbknee_core::gait::problem::DerivativeMethod::Exact,
            model: ModelFlag { model: None },
            speed: None,
            start: None,
            out: None,
            starts: None,
            max_iterations: 2,
            samples: None,
            screening: None,
            verbose: false,
            worst: 3,
        };
        let path = std::path::Path::new("somewhere/g1.json");
        let mut sink = Vec::new();
        let e = finish(
            &mut sink,
            &args,
            speed,
            &r,
            path,
            Err(anyhow!("no space left on device")),
        )
        .unwrap_err();
        let text = String::from_utf8(sink).unwrap();
        assert!(text.contains("status:") && text.contains("C_W:"), "{text}");
        assert!(
            text.contains("NOT written to somewhere/g1.json (no space left on device)"),
            "{text}"
        );
        let chain: Vec<String> = e.chain().map(|c| c.to_string()).collect();
        assert!(chain[0].contains("could not be written to somewhere/g1.json"));
        assert_eq!(chain[1], "no space left on device");
        // Written: the summary says where, and the run's own outcome is the result.
        let mut sink = Vec::new();
        let outcome = finish(&mut sink, &args, speed, &r, path, Ok(()));
        let text = String::from_utf8(sink).unwrap();
        assert!(text.contains("written to somewhere/g1.json"), "{text}");
        assert_eq!(outcome.is_ok(), r.success);
    }

    #[test]
    fn the_final_message_matches_the_status_line() {
        let model = Model::default();
        let gait = Gait::new(&model, GaitKind::One, 2.2 / 3.6).unwrap();
        let mut settings = OptimizeSettings::default();
        settings.sqp.max_iterations = 2;
        let mut r = optimize(&gait, None, &settings).unwrap();
        let path = std::path::Path::new("g.json");
        r.feasible = true;
        let m = failure_message(1, "crossed", &r, path);
        assert!(
            m.contains("feasible but the SQP did not converge") && m.contains("status"),
            "{m}"
        );
        r.feasible = false;
        let m = failure_message(1, "crossed", &r, path);
        assert!(m.contains("did not converge to a feasible gait"), "{m}");
    }
}
