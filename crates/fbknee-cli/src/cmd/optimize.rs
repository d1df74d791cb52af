//! `fbknee optimize`: the gait optimisation of SPEC §10 with our SQP (QP subproblems on
//! Clarabel). By default the core's basin-aware search (`gait::search`, docs/SEARCH.md):
//! the built-in start run as `--local` runs it, structured starts, a screened design and
//! the `--pool` (and `--start`) files as warm starts, each probed and cut or continued;
//! `--local` runs the SQP from one start and its perturbations only. The iteration log
//! with `--verbose`, then a summary (status, `C_W`, step, durations, with the search its
//! certificate and basin table, the tightest constraints, time). The result file
//! (parameters, record, chart, settings, model, version; the search's basins and starts)
//! is always written, atomically, also when the run fails; the exit code is 0 only for a
//! converged, feasible gait.

use std::io::Write;
use std::path::PathBuf;

use anyhow::anyhow;
use fbknee_core::gait::optimize::{
    optimize_chart_interruptible, optimize_interruptible, AtRestFirst, OptimizeResult,
    OptimizeSettings,
};
use fbknee_core::gait::search::{
    default_starts, search_interruptible, Basin, Certificate, SearchResult, SearchSettings,
    SearchStart, StartOrigin,
};
use fbknee_core::gait::{initial::initial_guess, Gait, GaitKind};
use fbknee_core::model::write_atomic;
use fbknee_core::optim::Status;
use fbknee_core::report::pool::{Pool, PoolEntry, PoolKind, PoolSkip};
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
    after_help = "By default the basin-aware search (docs/SEARCH.md): start 0 is the \
    built-in start run as `--local` runs it (so the search never ends above it), then starts \
    on either side of the knees' flexion of maximum reach, other step lengths, gait 2's T_DS \
    spread, a screened design and the --start/--pool files; each is probed, cut if clearly \
    worse, else run to its end; the optima are grouped into basins. The summary prints the \
    certificate (starts run, distinct optima, how often the best was reached: a WARNING when \
    only once) and the best basins; the result file has every basin and start under \
    `search`. Gait 1 takes about 10x one start, gait 2 2-5x --local's four starts (20-100 s \
    in a release build).\n\n\
    Exit code 0 when the SQP converged to a feasible gait (every \
    constraint within 1e-6); 1 otherwise (the best point is still written to --out); 2 for bad \
    input; 130 after Ctrl-C, which stops the SQP within one iteration and writes the best point \
    so far (a second Ctrl-C quits at once).\n\nExamples:\n  fbknee optimize --gait 2\n  fbknee optimize --gait 1 --knee revolute \
    --speed 3km/h --out g1.json --verbose\n  fbknee optimize --gait 1 --knee open --pool revolute.json\n  \
    fbknee optimize --gait 2 --local --start g2.json --starts 8\n  fbknee optimize --gait 2 --local --no-at-rest-first"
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

    /// Impose the constraints at the samples only: without it, where the optimum violates
    /// a row between the samples (on the 4x finer grid), those points are added as rows and
    /// the SQP re-solved until the finer grid holds (the summary's `between samples` line;
    /// docs/MODEL.md).
    #[arg(long)]
    pub no_refine: bool,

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

    /// Starting parameters (JSON, as `evaluate --params`). With --local the start (the
    /// built-in start if not given); with the search the first pool entry (start 0 stays
    /// the built-in start, so the search never ends above the default run). From a result
    /// file its joint-space chart (`result.chart` or `chart`) wins over its `params`: it
    /// describes the gait exactly (SPEC §9); a warning says when the two differ (delete
    /// the chart to start from edited params).
    #[arg(long, value_name = "FILE")]
    pub start: Option<PathBuf>,

    /// Run the SQP from one start (--start or the built-in one) and its --starts - 1
    /// deterministic perturbations only, as `fbknee optimize` did before the search became
    /// the default.
    #[arg(long)]
    pub local: bool,

    /// Without the search's sibling starts: the optima of the model's other knee variants
    /// at the same gait and speed (gait 1: the other knee kinds, the flexion motor, the
    /// revolute knee plain and mass-matched; gait 2: the other knee kinds), each run once
    /// and used as a start (docs/SEARCH.md).
    #[arg(long)]
    pub no_siblings: bool,

    /// Warm starts for the search (repeatable): a result file (`optimize`/`evaluate
    /// --out`, any --params file), a folder of them (its *.json files), or a sweep folder
    /// (its rows of the same gait at the nearest speed, every knee). Entries with a chart
    /// serve any knee of the same gait; what does not fit is left out with a warning.
    #[arg(long, value_name = "FILE|DIR", conflicts_with = "local")]
    pub pool: Vec<PathBuf>,

    /// Result file (JSON, written atomically) [default: optimize-gait<N>-<knee>.json].
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,

    /// Number of starts (1 to 1000) of the run from the start: with --local the start and
    /// its deterministic perturbations; with the search those of its start 0 (the built-in
    /// start, run whole) [default: 1 for gait 1, 4 for gait 2].
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub starts: Option<usize>,

    /// SQP iteration limit per start (with the search: per start, probe and continuation
    /// together). A start that ends nearly feasible without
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
    /// The outcome (status, C_W, chart, record, log, starts): the search's best start's.
    pub result: &'a OptimizeResult,
    /// The search (absent with --local).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub search: Option<SearchSection<'a>>,
}

/// The result file's `search`: what the search tried and found.
#[derive(Debug, Serialize)]
pub struct SearchSection<'a> {
    /// Its settings.
    pub settings: &'a SearchSettings,
    /// The certificate (starts run, distinct optima, how often the best was reached).
    pub certificate: &'a Certificate,
    /// Index of the best start (`result` is its run).
    pub best_start: usize,
    /// Names of the chart's knee flexions, the order of a basin's `branches`.
    pub flexion_names: &'a [String],
    /// The flexion of maximum reach (rad) that tells a knee's sides apart.
    pub theta_star: f64,
    /// The basins, best first (with their best member's chart and parameters).
    pub basins: &'a [Basin],
    /// Every start, in order.
    pub starts: Vec<StartRow<'a>>,
    /// The pool's entries (`pool k` / `pool chart k` starts) and what was left out.
    pub pool: PoolSection<'a>,
    /// Gait evaluations over every start.
    pub evaluations: usize,
    /// Wall time of the whole search (s).
    pub elapsed_s: f64,
    /// Stopped by Ctrl-C.
    pub interrupted: bool,
}

/// One start of the search as the result file lists it.
#[derive(Debug, Serialize)]
pub struct StartRow<'a> {
    /// The core's record of the start.
    #[serde(flatten)]
    pub start: &'a SearchStart,
    /// Its origin as text (`built-in`, `knees 0.000 ext/0.512 flex`, `pool 0`, ...).
    pub origin_text: String,
    /// The file of a pool start.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pool_source: Option<&'a str>,
}

/// The pool of a search.
#[derive(Debug, Serialize)]
pub struct PoolSection<'a> {
    /// Every entry, in order.
    pub entries: &'a [PoolEntry],
    /// What was left out, and why.
    pub skipped: &'a [PoolSkip],
}

/// The file behind a pool start of the search.
fn pool_source<'a>(pool: &'a Pool, origin: &StartOrigin) -> Option<&'a str> {
    let (kind, k) = match origin {
        StartOrigin::Pool(k) => (PoolKind::Params, *k),
        StartOrigin::PoolChart(k) => (PoolKind::Chart, *k),
        _ => return None,
    };
    pool.entry(kind, k).map(|e| e.source.as_str())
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
        let starts = self.starts.unwrap_or_else(|| default_starts(self.gait));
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
        let start = match &self.start {
            Some(path) => {
                let (p, source) = read_params(path, &gait)?;
                warn_about_source(&source, &p, &gait, speed, "optimised", "to start from");
                Some((path.display().to_string(), p, source.chart))
            }
            None => None,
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
        settings.refine = !self.no_refine;
        settings.derivatives = self.derivatives;
        let stop = super::ctrl_c();
        let (r, found) = if self.local {
            // A result file's chart is the gait itself (its public parameters may mean the
            // mirror knee flexion, SPEC §9).
            let r = match &start {
                Some((_, _, Some(chart))) => {
                    optimize_chart_interruptible(&gait, chart, &settings, Some(&stop))
                }
                Some((_, p, None)) => {
                    optimize_interruptible(&gait, Some(p), &settings, Some(&stop))
                }
                None => {
                    let p = initial_guess(&gait).map_err(|e| {
                        anyhow::Error::new(e)
                            .context(format!("the built-in starting point of gait {n} fails"))
                    })?;
                    optimize_interruptible(&gait, Some(&p), &settings, Some(&stop))
                }
            }
            // The core's error stays the source: a start it refuses is bad input (exit
            // code 2).
            .map_err(|e| anyhow::Error::new(e).context("the optimisation could not start"))?;
            (r, None)
        } else {
            let mut pool = Pool::new();
            if let Some((label, p, chart)) = start {
                // The core's error stays the source: a start it refuses is bad input (exit
                // code 2).
                pool.push_start(label, &gait, &p, chart)
                    .map_err(|e| anyhow::Error::new(e).context("the search could not start"))?;
            }
            for path in &self.pool {
                pool.read(path, &gait, speed.kmh())
                    .map_err(|e| InputError::new(format!("--pool {}: {e}", path.display())))?;
            }
            for s in &pool.skipped {
                eprintln!("warning: --pool: left out {}: {}", s.source, s.reason);
            }
            let search_settings = SearchSettings {
                optimize: settings.clone(),
                builtin_starts: starts,
                builtin_starts_gait2: starts,
                siblings: !self.no_siblings,
                ..SearchSettings::default()
            };
            let found = search_interruptible(
                &gait,
                &search_settings,
                &pool.params,
                &pool.charts,
                Some(&stop),
            )
            // The core's error stays the source: a start it refuses is bad input
            // (exit code 2).
            .map_err(|e| {
                anyhow::Error::new(e).context(
                    "the search could not start (its start 0 is the built-in start; \
                     --local --start FILE runs from a start of your own)",
                )
            })?;
            let r = found.best.clone();
            (r, Some((found, search_settings, pool)))
        };
        let search = found.as_ref().map(|(f, st, pool)| SearchSection {
            settings: st,
            certificate: &f.certificate,
            best_start: f.best_start,
            flexion_names: &f.flexion_names,
            theta_star: f.theta_star,
            basins: &f.basins,
            starts: f
                .starts
                .iter()
                .map(|s| StartRow {
                    start: s,
                    origin_text: s.origin.to_string(),
                    pool_source: pool_source(pool, &s.origin),
                })
                .collect(),
            pool: PoolSection {
                entries: &pool.entries,
                skipped: &pool.skipped,
            },
            evaluations: f.evaluations,
            elapsed_s: f.elapsed_s,
            interrupted: f.interrupted,
        });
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
            search,
        };
        // The summary is printed whether or not the file could be written: a failed write
        // must not lose the result.
        let written = serde_json::to_vec_pretty(&file)
            .map_err(anyhow::Error::new)
            .and_then(|mut text| {
                text.push(b'\n');
                Ok(write_atomic(&path, &text)?)
            });
        let found = found.as_ref().map(|(f, _, pool)| (f, pool));
        finish(out, &self, speed, &r, found, &path, written)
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
    found: Option<(&SearchResult, &Pool)>,
    path: &std::path::Path,
    written: anyhow::Result<()>,
) -> anyhow::Result<()> {
    write_summary(out, args, speed, r, found, path, written.as_ref().err())?;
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
    let interrupted = found.is_some_and(|(f, _)| f.interrupted);
    if r.status == Status::Interrupted || interrupted {
        Err(anyhow::Error::new(super::Interrupted(format!(
            "interrupted (Ctrl-C) after {} iterations{}: the best point so far ({}) is in {}",
            r.iterations,
            if found.is_some() {
                " of its best start"
            } else {
                ""
            },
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

/// The summary's line on the refinement between the samples (`--no-refine` turns it off).
fn refinement_text(r: &OptimizeResult) -> String {
    let tol = fbknee_core::gait::FEASIBILITY_TOLERANCE;
    match &r.refinement {
        None if r.record.max_violation_fine <= tol => {
            "the 4x finer grid holds (no refinement needed)".to_string()
        }
        None => "not refined (--no-refine, or an infeasible point)".to_string(),
        Some(f) => format!(
            "{} in {} round{}: {} + {} points between the samples ({} rows), 4x grid \
             {:.2e} -> {:.2e}, C_W {:.4} -> {:.4} ({:+.3}%)",
            if f.holds {
                "refined, the 4x finer grid holds"
            } else {
                "refined, the 4x finer grid still FAILS"
            },
            f.rounds,
            if f.rounds == 1 { "" } else { "s" },
            f.points_added[0],
            f.points_added[1],
            f.rows_added,
            f.max_violation_fine_before,
            f.max_violation_fine_after,
            f.criterion_before,
            f.criterion_after,
            100.0 * (f.criterion_after - f.criterion_before) / f.criterion_before.abs().max(1e-300)
        ),
    }
}

/// How many basins the summary lists (the result file has them all).
const SUMMARY_BASINS: usize = 5;

/// The summary's line on the search: what ran and how often the best was reached.
fn certificate_text(c: &Certificate) -> String {
    format!(
        "{} starts ({} finished, {} cut, {} failed, {} unphysical; {} skipped, {} design \
         points screened), {} distinct optima; the best reached by {} start{}",
        c.starts_run,
        c.starts_finished,
        c.starts_cut,
        c.starts_failed,
        c.starts_unphysical,
        c.starts_skipped,
        c.design_screened,
        c.distinct_optima,
        c.best_reached,
        if c.best_reached == 1 { "" } else { "s" }
    )
}

/// The basin table's rows: the best `k` basins.
fn basin_rows(f: &SearchResult, k: usize) -> Vec<Vec<String>> {
    f.basins
        .iter()
        .take(k)
        .enumerate()
        .map(|(i, b)| {
            let sides: Vec<&str> = b.branches.iter().map(|x| x.short()).collect();
            vec![
                i.to_string(),
                cell(Some(b.criterion), 3),
                b.refined_criterion
                    .map_or_else(|| "-".to_string(), |c| cell(Some(c), 3)),
                if b.feasible { "yes" } else { "NO" }.to_string(),
                format!("{:.2e}", b.max_violation),
                b.status.to_string(),
                sides.join("/"),
                b.t_ds.map_or_else(|| "-".to_string(), |t| cell(Some(t), 4)),
                cell(Some(b.step_length), 4),
                b.reached.to_string(),
                b.best_start.to_string(),
            ]
        })
        .collect()
}

fn write_summary(
    out: &mut dyn Write,
    args: &OptimizeArgs,
    speed: Speed,
    r: &OptimizeResult,
    found: Option<(&SearchResult, &Pool)>,
    path: &std::path::Path,
    write_error: Option<&anyhow::Error>,
) -> anyhow::Result<()> {
    let rec = &r.record;
    let restart = match r.restart_iteration {
        Some(k) => format!("; restarted at iteration {k} from its projected last iterate"),
        None => String::new(),
    };
    let feasible = if r.feasible {
        ", feasible"
    } else {
        ", INFEASIBLE"
    };
    let status = match found {
        None => format!(
            "{}{feasible} after {} iterations (start {} of {}{restart})",
            r.status,
            r.iterations,
            r.kept_start + 1,
            r.starts.len(),
        ),
        Some((f, pool)) => {
            let s = &f.starts[f.best_start];
            let from = pool_source(pool, &s.origin).map_or(String::new(), |p| format!(", {p}"));
            format!(
                "{}{feasible} after {} iterations (search start {} of {}: {}{from}{restart})",
                r.status,
                s.iterations,
                f.best_start,
                f.starts.len(),
                s.origin,
            )
        }
    };
    let mut lines = vec![
        (
            "gait".to_string(),
            format!("{} ({} knee)", rec.gait, rec.knee),
        ),
        ("speed".to_string(), speed.to_string()),
        ("status".to_string(), status),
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
        ("physics".to_string(), crate::output::physics_text(rec)),
        ("between samples".to_string(), refinement_text(r)),
        ("time".to_string(), {
            let t = &r.time;
            let whole = match found {
                Some((f, _)) => format!(
                    "{:.2} s for the search ({} gait evaluations); its best start's last run ",
                    f.elapsed_s, f.evaluations
                ),
                None => String::new(),
            };
            format!(
                "{whole}{:.2} s ({} gait evaluations, {} {} derivative passes; summed over the \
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
    if let Some((f, _)) = found {
        extra.push(("search".to_string(), certificate_text(&f.certificate)));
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
    if let Some((f, pool)) = found {
        writeln!(
            out,
            "\nbasins (best {} of {}; knee sides of {} against theta* = {:.4} rad):",
            f.basins.len().min(SUMMARY_BASINS),
            f.basins.len(),
            f.flexion_names.join("/"),
            f.theta_star
        )?;
        output::write_table(
            out,
            &[
                "#",
                "C_W",
                "refined",
                "feasible",
                "max violation",
                "status",
                "knee sides",
                "T_DS [s]",
                "step [m]",
                "reached",
                "best start",
            ],
            &basin_rows(f, SUMMARY_BASINS),
        )?;
        if f.certificate.best_reached_once {
            writeln!(
                out,
                "WARNING: the best optimum was reached by one start only: a lower one may \
                 exist (hand other optima in with --pool)"
            )?;
        }
        if args.verbose {
            writeln!(out, "\nsearch starts:")?;
            let rows: Vec<Vec<String>> = f
                .starts
                .iter()
                .map(|s| {
                    let origin = match pool_source(pool, &s.origin) {
                        Some(p) => format!("{} ({p})", s.origin),
                        None => s.origin.to_string(),
                    };
                    vec![
                        s.index.to_string(),
                        origin,
                        s.outcome.name().to_string(),
                        cell(Some(s.criterion), 3),
                        format!("{:.2e}", s.max_violation),
                        s.iterations.to_string(),
                        s.basin.map_or_else(|| "-".to_string(), |b| b.to_string()),
                    ]
                })
                .collect();
            output::write_table(
                out,
                &[
                    "start",
                    "origin",
                    "outcome",
                    "C_W",
                    "max violation",
                    "iterations",
                    "basin",
                ],
                &rows,
            )?;
        }
    } else if r.starts.len() > 1 {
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
            no_refine: false,
            derivatives: fbknee_core::gait::problem::DerivativeMethod::Exact,
            model: ModelFlag { model: None },
            speed: None,
            start: None,
            local: true,
            no_siblings: false,
            pool: Vec::new(),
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
            None,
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
        let outcome = finish(&mut sink, &args, speed, &r, None, path, Ok(()));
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
