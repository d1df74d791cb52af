//! `fbknee sweep`: gait optimisations over gaits × knees × speeds (paper Figs. 13 and 18)
//! with [`fbknee_core::sweep::run_sweep`], the series in parallel, then the core's sharing
//! pass (`--no-share-basins` turns it off, `--search` makes each case's own run the search).
//!
//! The folder's files, the journal and resume are the core's ([`fbknee_core::sweep::SweepPlan`],
//! one format for the CLI and Python: a sweep started by one resumes from the other).
//! Files in `--out DIR`:
//! - `sweep.json`: the spec (gaits, knees, speeds, model, settings, cases), written
//!   atomically at the start;
//! - `results.jsonl`: one JSON row per finished case, appended at once (under a mutex,
//!   flushed and fsync'd per line), so a killed sweep loses no finished case; `--resume`
//!   reads it back, drops a truncated last line (repairing the file) and runs only the
//!   cases not there yet, so the file ends with every case's own run exactly once, then
//!   the sharing pass's improvements (`round` > 0; the last of a case is its result);
//! - `summary.csv`: every case of the sweep, written atomically at the end.
//!
//! A progress bar with ETA goes to stderr when it is a terminal (not with `--quiet`); the
//! table of results goes to stdout. Exit code 0 when every case converged to a feasible
//! gait, 1 otherwise (everything still written), 2 for bad input.

use std::collections::HashSet;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::time::Duration;

use anyhow::anyhow;
use clap::builder::TypedValueParser;
use fbknee_core::gait::optimize::OptimizeSettings;
use fbknee_core::gait::GaitKind;
use fbknee_core::sweep::{
    parse_speeds, run_sweep_interruptible, useful_threads, SweepPlan, SweepRow, SweepSpec,
    JOURNAL_FILE, SUMMARY_FILE,
};
use fbknee_core::KneeKind;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use super::evaluate::gait_parser;
use super::{jobs_flag, knee_parser, prepare_output_dir, warn_gait2_only, InputError, ModelFlag};
use crate::output::{self, cell};

/// Flags of `fbknee sweep`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Every (gait, knee) series runs through its speeds in order, each \
    speed starting from the previous speed's optimum when that was feasible (else from the \
    built-in start); the series run in parallel. Then the sharing pass (off with \
    --no-share-basins): every case is optimised again from the optima of its neighbours (the \
    same series at the next lower and higher speed, the other knees at the same gait and \
    speed), in rounds, until no case improves; a case keeps a result that is feasible and \
    lower. Each row says which start won (`origin`: own, `from 2.4 km/h`, `from revolute \
    2.2 km/h`) and in which round (results.jsonl has each improvement as a further line). \
    The results do not depend on --jobs.\n\n\
    Exit code 0 when every case converged to a feasible gait; 1 otherwise (every result is \
    still written); 2 for bad input; 130 after Ctrl-C, which stops every series within one SQP \
    iteration, keeps the finished cases and drops those under way (`--resume` runs them).\n\nExamples:\n  fbknee sweep --gait 1 --knee \
    crossed,revolute --speeds 1.0:4.0:0.2km/h --out sweep-g1\n  fbknee sweep --gait 1,2 \
    --knee crossed,open,revolute --speeds 2.0,2.2,2.6km/h --out s --jobs 2\n  fbknee sweep \
    --gait 1 --knee crossed --speeds 1.0:4.0:0.2km/h --out sweep-g1 --resume"
)]
pub struct SweepArgs {
    /// Gaits, comma separated: 1 (single support, flat-foot impact), 2 (double support,
    /// toe impact, single support, heel impact).
    #[arg(long, value_parser = gait_parser(), value_delimiter = ',', required = true)]
    pub gait: Vec<GaitKind>,

    /// Knee kinds, comma separated (each overrides the model's).
    #[arg(long, value_parser = knee_parser(&KneeKind::ALL), value_delimiter = ',', required = true)]
    pub knee: Vec<KneeKind>,

    /// Speeds: a range START:STOP:STEP (stop included; e.g. 1.0:4.0:0.2km/h) or a comma
    /// list (2.0,2.2,2.4km/h), with a unit, km/h or m/s.
    #[arg(long, value_parser = speeds_parser(), allow_hyphen_values = true)]
    pub speeds: SpeedList,

    /// Threads, shared by the parallel series and the starts and finite differences
    /// inside each optimisation, 1 to 1024 (no more are started than the sweep can use)
    /// [default: the number of cores].
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub jobs: Option<usize>,

    /// Output folder (created if needed): sweep.json, results.jsonl, summary.csv.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// Continue the sweep in --out (which must hold its sweep.json): keep the cases
    /// already in results.jsonl, run the rest.
    #[arg(long)]
    pub resume: bool,

    /// `--model FILE`.
    #[command(flatten)]
    pub model: ModelFlag,

    /// Starts per case (the start and its deterministic perturbations, 1 to 1000)
    /// [default: 1 for gait 1, 4 for gait 2].
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub starts: Option<usize>,

    /// SQP iteration limit per start. A start that ends nearly feasible without
    /// converging is projected onto the constraints and the SQP restarted there for up to
    /// min(N, 100) more iterations, so a start may run up to about twice N iterations
    /// (gait 2's at-rest-first run may run a second time).
    #[arg(
        long,
        value_name = "N",
        default_value_t = 300,
        allow_negative_numbers = true
    )]
    pub max_iterations: usize,

    /// Start every speed from the built-in start, not from the previous speed's optimum.
    #[arg(long)]
    pub no_warm_start: bool,

    /// No sharing pass: every case keeps its own run's optimum (see below). May differ
    /// on --resume (the pass only adds rows).
    #[arg(long)]
    pub no_share_basins: bool,

    /// Most rounds of the sharing pass, 1 to 100.
    #[arg(
        long,
        value_name = "N",
        default_value_t = fbknee_core::sweep::DEFAULT_SHARE_ROUNDS,
        allow_negative_numbers = true
    )]
    pub share_rounds: usize,

    /// Each case's own run is the basin-aware multistart (`optimize`'s run, then starts
    /// on both sides of the flexion of maximum reach, other step lengths, gait 2's T_DS,
    /// a screened design and the previous speed's optimum; docs/SEARCH.md) instead of one
    /// run. About 10x a run for gait 1 (1-2.5 s a case) and 20-100 s a gait-2 case.
    #[arg(long)]
    pub search: bool,

    /// Gait 2 with the `impact` rows: run the SQP on the impact rows from the start, not
    /// with the heel landing at rest first (as `optimize --no-at-rest-first`).
    #[arg(long)]
    pub no_at_rest_first: bool,

    /// Impose the constraints at the samples only (as `optimize --no-refine`).
    #[arg(long)]
    pub no_refine: bool,

    /// How the SQP's derivatives are computed: `exact` (forward-mode automatic
    /// differentiation through the model) or `fd` (central finite differences, for
    /// comparison).
    #[arg(long, value_parser = super::derivatives_parser(), default_value = "exact")]
    pub derivatives: fbknee_core::gait::problem::DerivativeMethod,

    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// The parsed `--speeds` (km/h).
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedList(pub Vec<f64>);

pub(crate) fn speeds_parser() -> impl TypedValueParser<Value = SpeedList> {
    clap::builder::StringValueParser::new().try_map(|s| parse_speeds(&s).map(SpeedList))
}

impl SweepArgs {
    /// Runs the subcommand.
    pub fn run(self, out: &mut dyn Write) -> anyhow::Result<()> {
        let jobs = jobs_flag(self.jobs)?;
        given_once(
            "--gait",
            self.gait.iter().map(|g| format!("gait {}", g.number())),
        )?;
        given_once("--knee", self.knee.iter().map(|k| format!("knee `{k}`")))?;
        if !self.gait.contains(&GaitKind::Two) {
            warn_gait2_only(
                GaitKind::One,
                &[("--no-at-rest-first", self.no_at_rest_first)],
            );
        }
        if let Some(n) = self.starts {
            if n == 0 || n > 1000 {
                return Err(
                    InputError::new(format!("--starts {n}: must be between 1 and 1000")).into(),
                );
            }
        }
        if self.max_iterations == 0 {
            return Err(InputError::new("--max-iterations must be at least 1").into());
        }
        if !(1..=100).contains(&self.share_rounds) {
            return Err(InputError::new(format!(
                "--share-rounds {}: must be between 1 and 100",
                self.share_rounds
            ))
            .into());
        }
        let model = self.model.load()?;
        let mut settings = OptimizeSettings {
            starts: fbknee_core::sweep::sweep_starts(self.starts, None).0,
            ..OptimizeSettings::default()
        };
        settings.sqp.max_iterations = self.max_iterations;
        settings.at_rest_first = !self.no_at_rest_first;
        settings.refine = !self.no_refine;
        settings.derivatives = self.derivatives;
        let spec = SweepSpec {
            gaits: self.gait.clone(),
            knees: self.knee.clone(),
            speeds_kmh: self.speeds.0.clone(),
            model,
            settings,
            starts_gait2: fbknee_core::sweep::sweep_starts(self.starts, None).1,
            warm_start: !self.no_warm_start,
            share_basins: !self.no_share_basins,
            share_rounds: self.share_rounds,
            search: self.search,
        };
        spec.validate()
            .map_err(|e| InputError::new(format!("the sweep: {e}")))?;
        let cases = spec.cases();

        let dir = &self.out;
        let results = dir.join(JOURNAL_FILE);
        // The folder's rules are the core's (the journal, resume); their refusals are bad
        // input, as is a folder the CLI's own checks refuse.
        let input = |e: fbknee_core::Error| -> anyhow::Error {
            match e {
                fbknee_core::Error::BadFile { .. } | fbknee_core::Error::Io { .. } => {
                    InputError::new(e.to_string()).into()
                }
                e => anyhow::Error::new(e),
            }
        };
        if self.resume {
            SweepPlan::check_resumable(dir).map_err(input)?;
        }
        prepare_output_dir("--out", dir)?;
        let plan = SweepPlan::prepare(dir, &spec, self.resume).map_err(input)?;
        let folder = plan.start()?;
        if let Some(note) = folder.note() {
            eprintln!("note: {note}");
        }
        let done_count = folder.done_cases();
        let remaining = cases.len() - done_count;

        let bar = progress_bar(remaining as u64, self.quiet);
        let stop = super::ctrl_c();
        let on_row = |row: &SweepRow| {
            folder.append(row);
            let case = format!(
                "gait {} {} {} km/h",
                row.gait.number(),
                row.knee,
                cell(Some(row.speed_kmh), 2)
            );
            if row.round == 0 {
                bar.set_message(format!("{case}: {}", row.status));
                bar.inc(1);
            } else {
                bar.set_message(format!(
                    "sharing round {}: {case} lowered to C_W {} ({})",
                    row.round,
                    cell(Some(row.criterion), 3),
                    row.origin
                ));
            }
        };
        let rows = run_sweep_interruptible(&spec, jobs, folder.done(), on_row, Some(&stop))?;
        bar.finish_and_clear();
        let threads = jobs.min(useful_threads(&spec));

        output::write_summary(
            out,
            &[
                (
                    "sweep".to_string(),
                    format!(
                        "{} cases ({} already done, {} run now) on {threads} thread{}",
                        cases.len(),
                        done_count,
                        remaining,
                        if threads == 1 { "" } else { "s" }
                    ),
                ),
                ("sharing".to_string(), sharing_summary(&spec, &rows)),
                ("results".to_string(), results.display().to_string()),
            ],
        )?;
        writeln!(out)?;
        write_table(out, &rows)?;
        let csv = dir.join(SUMMARY_FILE);
        let finished = folder.finish(&rows);
        if finished.is_ok() || csv.is_file() {
            writeln!(out, "\nsummary written to {}", csv.display())?;
        }
        finished.map_err(|e| {
            anyhow::Error::new(e).context(format!("writing {} failed", results.display()))
        })?;
        if stop.is_requested() {
            return Err(anyhow::Error::new(super::Interrupted(format!(
                "interrupted (Ctrl-C): {} of {} cases are done and saved in {}; the cases \
                 under way were dropped: `--resume` runs them",
                rows.len(),
                cases.len(),
                results.display()
            ))));
        }
        let failed: Vec<&SweepRow> = rows.iter().filter(|r| !r.success).collect();
        if failed.is_empty() {
            Ok(())
        } else {
            let names: Vec<String> = failed
                .iter()
                .take(5)
                .map(|r| {
                    format!(
                        "gait {} {} {} km/h ({}{})",
                        r.gait.number(),
                        r.knee,
                        cell(Some(r.speed_kmh), 2),
                        r.status,
                        if r.feasible { ", feasible" } else { "" }
                    )
                })
                .collect();
            // Like optimize's final message: a feasible row that did not converge is
            // not an infeasible one.
            let feasible = failed.iter().filter(|r| r.feasible).count();
            let what = match (feasible, failed.len() - feasible) {
                (0, _) => "did not converge to a feasible gait".to_string(),
                (_, 0) => "are feasible but the SQP did not converge".to_string(),
                (f, i) => format!("did not converge ({f} of them feasible, {i} infeasible)"),
            };
            Err(anyhow!(
                "{} of {} cases {what}: {}{}; every row is in {}",
                failed.len(),
                rows.len(),
                names.join(", "),
                if failed.len() > 5 { ", ..." } else { "" },
                results.display()
            ))
        }
    }
}

/// The sharing pass in one line: how many rows it lowered, in how many rounds.
fn sharing_summary(spec: &SweepSpec, rows: &[SweepRow]) -> String {
    if !spec.share_basins {
        return "off (--no-share-basins)".to_string();
    }
    let lowered = rows.iter().filter(|r| r.round > 0).count();
    let rounds = rows.iter().map(|r| r.round).max().unwrap_or(0);
    match lowered {
        0 => "no case lowered by a neighbour's optimum".to_string(),
        n => format!(
            "{n} case{} lowered by a neighbour's optimum (last in round {rounds})",
            if n == 1 { "" } else { "s" }
        ),
    }
}

/// Refuses a list flag that names an item twice (`--knee crossed,crossed`): an
/// [`InputError`] naming the item.
fn given_once(flag: &str, items: impl Iterator<Item = String>) -> Result<(), InputError> {
    let mut seen = HashSet::new();
    for item in items {
        if !seen.insert(item.clone()) {
            return Err(InputError::new(format!("{flag}: {item} given twice")));
        }
    }
    Ok(())
}

/// A progress bar with ETA on stderr, hidden when stderr is not a terminal or `quiet`.
fn progress_bar(len: u64, quiet: bool) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template(
        "{elapsed_precise} [{bar:30}] {pos}/{len} cases, ETA {eta} {wide_msg}",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.enable_steady_tick(Duration::from_millis(500));
    bar
}

fn status_text(r: &SweepRow) -> String {
    if r.feasible || r.error.is_some() {
        r.status.to_string()
    } else {
        format!("{}, infeasible", r.status)
    }
}

fn write_table(out: &mut dyn Write, rows: &[SweepRow]) -> anyhow::Result<()> {
    let cells: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            vec![
                r.gait.number().to_string(),
                r.knee.to_string(),
                cell(Some(r.speed_kmh), 2),
                status_text(r),
                cell(Some(r.criterion), 3),
                cell(Some(r.step_length), 4),
                cell(Some(r.duration), 4),
                format!(
                    "{}/{}",
                    cell(Some(r.criterion_ds), 1),
                    cell(Some(r.criterion_ss), 1)
                ),
                r.origin.clone(),
            ]
        })
        .collect();
    output::write_table(
        out,
        &[
            "gait",
            "knee",
            "speed[km/h]",
            "status",
            "C_W",
            "step[m]",
            "T[s]",
            "C_W DS/SS",
            "origin",
        ],
        &cells,
    )
}
