//! `fbknee sweep`: gait optimisations over gaits × knees × speeds (paper Figs. 13 and 18)
//! with [`fbknee_core::sweep::run_sweep`], the series in parallel.
//!
//! Files in `--out DIR`:
//! - `sweep.json`: the spec (gaits, knees, speeds, model, settings, cases), written
//!   atomically at the start;
//! - `results.jsonl`: one JSON row per finished case, appended at once (under a mutex,
//!   flushed and fsync'd per line), so a killed sweep loses no finished case; `--resume`
//!   reads it back, drops a truncated last line (repairing the file) and runs only the
//!   cases not there yet, so the file ends with every case exactly once;
//! - `summary.csv`: every case of the sweep, written atomically at the end.
//!
//! A progress bar with ETA goes to stderr when it is a terminal (not with `--quiet`); the
//! table of results goes to stdout. Exit code 0 when every case converged to a feasible
//! gait, 1 otherwise (everything still written), 2 for bad input.

use std::collections::HashSet;
use std::fs::{File, OpenOptions};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Duration;

use anyhow::{anyhow, Context};
use clap::builder::TypedValueParser;
use fbknee_core::gait::optimize::OptimizeSettings;
use fbknee_core::gait::GaitKind;
use fbknee_core::model::write_atomic;
use fbknee_core::sweep::{
    parse_speeds, run_sweep_interruptible, useful_threads, SweepCase, SweepRow, SweepSpec,
};
use fbknee_core::KneeKind;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;
use serde_json::Value;

use super::evaluate::gait_parser;
use super::{jobs_flag, knee_parser, prepare_output_dir, warn_gait2_only, InputError, ModelFlag};
use crate::output::{self, cell};

/// Flags of `fbknee sweep`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Every (gait, knee) series runs through its speeds in order, each \
    speed starting from the previous speed's optimum when that was feasible (else from the \
    built-in start); the series run in parallel. The results do not depend on --jobs.\n\n\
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

    /// Gait 2 with the `impact` rows: run the SQP on the impact rows from the start, not
    /// with the heel landing at rest first (as `optimize --no-at-rest-first`).
    #[arg(long)]
    pub no_at_rest_first: bool,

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

/// `sweep.json`.
#[derive(Debug, Serialize)]
struct SweepFile<'a> {
    fbknee_version: &'static str,
    #[serde(flatten)]
    spec: &'a SweepSpec,
    cases: Vec<SweepCase>,
}

/// `results.jsonl`, open for appending, and the first error writing it.
struct Journal {
    file: File,
    error: Option<std::io::Error>,
}

impl Journal {
    fn append(&mut self, row: &SweepRow) {
        if self.error.is_some() {
            return;
        }
        let line = match serde_json::to_string(row) {
            Ok(mut s) => {
                s.push('\n');
                s
            }
            Err(e) => {
                self.error = Some(std::io::Error::other(e));
                return;
            }
        };
        let r = self
            .file
            .write_all(line.as_bytes())
            .and_then(|()| self.file.flush())
            .and_then(|()| self.file.sync_all());
        if let Err(e) = r {
            self.error = Some(e);
        }
    }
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
        let model = self.model.load()?;
        let mut settings = OptimizeSettings {
            starts: self.starts.unwrap_or(1),
            ..OptimizeSettings::default()
        };
        settings.sqp.max_iterations = self.max_iterations;
        settings.at_rest_first = !self.no_at_rest_first;
        settings.derivatives = self.derivatives;
        let spec = SweepSpec {
            gaits: self.gait.clone(),
            knees: self.knee.clone(),
            speeds_kmh: self.speeds.0.clone(),
            model,
            settings,
            starts_gait2: if self.starts.is_none() { Some(4) } else { None },
            warm_start: !self.no_warm_start,
        };
        spec.validate()
            .map_err(|e| InputError::new(format!("the sweep: {e}")))?;
        let cases = spec.cases();

        let dir = &self.out;
        let results = dir.join("results.jsonl");
        let spec_path = dir.join("sweep.json");
        if self.resume && !spec_path.is_file() {
            return Err(InputError::new(format!(
                "nothing to resume in {}: no sweep.json; run without --resume to start one",
                dir.display()
            ))
            .into());
        }
        prepare_output_dir("--out", dir)?;
        let done = if self.resume {
            check_same_sweep(&spec_path, &spec)?;
            read_results(&results)?
        } else {
            if std::fs::metadata(&results).is_ok_and(|m| m.len() > 0) {
                return Err(InputError::new(format!(
                    "{} already exists: add --resume to continue that sweep, or choose \
                     another --out",
                    results.display()
                ))
                .into());
            }
            Vec::new()
        };
        // Rows of this sweep's cases, each once (the first wins).
        let wanted: HashSet<_> = cases.iter().map(SweepCase::key).collect();
        let mut seen = HashSet::new();
        let done: Vec<SweepRow> = done
            .into_iter()
            .filter(|r| wanted.contains(&r.key()) && seen.insert(r.key()))
            .collect();
        let remaining = cases.len() - done.len();

        let file = SweepFile {
            fbknee_version: env!("CARGO_PKG_VERSION"),
            spec: &spec,
            cases: cases.clone(),
        };
        let mut text = serde_json::to_vec_pretty(&file)?;
        text.push(b'\n');
        write_atomic(&spec_path, &text)?;

        let journal = Mutex::new(Journal {
            file: OpenOptions::new()
                .create(true)
                .append(true)
                .open(&results)
                .with_context(|| format!("cannot open {}", results.display()))?,
            error: None,
        });
        let bar = progress_bar(remaining as u64, self.quiet);
        let stop = super::ctrl_c();
        let on_row = |row: &SweepRow| {
            if let Ok(mut j) = journal.lock() {
                j.append(row);
            }
            bar.set_message(format!(
                "gait {} {} {} km/h: {}",
                row.gait.number(),
                row.knee,
                cell(Some(row.speed_kmh), 2),
                row.status
            ));
            bar.inc(1);
        };
        let rows = run_sweep_interruptible(&spec, jobs, &done, on_row, Some(&stop))?;
        bar.finish_and_clear();
        let threads = jobs.min(useful_threads(&spec));
        let journal_error = journal
            .into_inner()
            .map_err(|_| anyhow!("the results file's lock was poisoned"))?
            .error;

        output::write_summary(
            out,
            &[
                (
                    "sweep".to_string(),
                    format!(
                        "{} cases ({} already done, {} run now) on {threads} thread{}",
                        cases.len(),
                        done.len(),
                        remaining,
                        if threads == 1 { "" } else { "s" }
                    ),
                ),
                ("results".to_string(), results.display().to_string()),
            ],
        )?;
        writeln!(out)?;
        write_table(out, &rows)?;
        let csv = dir.join("summary.csv");
        write_atomic(&csv, summary_csv(&rows).as_bytes())?;
        writeln!(out, "\nsummary written to {}", csv.display())?;

        if let Some(e) = journal_error {
            return Err(
                anyhow::Error::new(e).context(format!("writing {} failed", results.display()))
            );
        }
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

/// Reads `results.jsonl`: every complete line is a row; a last line cut short by a killed
/// run is dropped and the file truncated to the rows before it (a last row complete but
/// for its newline gets the newline). A missing file is an empty sweep.
fn read_results(path: &Path) -> anyhow::Result<Vec<SweepRow>> {
    if std::fs::symlink_metadata(path).is_err() {
        return Ok(Vec::new());
    }
    let bytes = super::read_input_file(path)?.into_bytes();
    let mut rows = Vec::new();
    let mut keep = 0; // bytes of the file to keep
    let mut add_newline = false;
    let mut pos = 0;
    let mut line_no = 0;
    while pos < bytes.len() {
        line_no += 1;
        let (line, next, terminated) = match bytes[pos..].iter().position(|&b| b == b'\n') {
            Some(i) => (&bytes[pos..pos + i], pos + i + 1, true),
            None => (&bytes[pos..], bytes.len(), false),
        };
        if line.iter().all(u8::is_ascii_whitespace) {
            if terminated {
                keep = next;
            }
        } else {
            match serde_json::from_slice::<SweepRow>(line) {
                Ok(r) => {
                    rows.push(r);
                    keep = next;
                    add_newline = !terminated;
                }
                Err(_) if !terminated => {}
                Err(e) => {
                    return Err(InputError::new(format!(
                        "{}:{line_no}: not a sweep result: {e}",
                        path.display()
                    ))
                    .into())
                }
            }
        }
        pos = next;
    }
    if keep < bytes.len() || add_newline {
        let mut f = OpenOptions::new()
            .write(true)
            .open(path)
            .with_context(|| format!("cannot repair {}", path.display()))?;
        f.set_len(keep as u64)?;
        if add_newline {
            use std::io::{Seek, SeekFrom};
            f.seek(SeekFrom::End(0))?;
            f.write_all(b"\n")?;
        }
        f.sync_all()?;
        eprintln!(
            "note: {}: {}",
            path.display(),
            if add_newline {
                "ended without a newline; added it".to_string()
            } else {
                format!(
                    "dropped a truncated last line ({} bytes) left by an interrupted run",
                    bytes.len() - keep
                )
            }
        );
    }
    Ok(rows)
}

/// On `--resume`, the folder's sweep must have been run with the same model, settings and
/// warm-start rule (the gaits, knees and speeds may differ: only the cases asked for now
/// are run and reported). A `sweep.json` that cannot be read, or is not a sweep's (as
/// this version reads it, fields added since taking their defaults), is an
/// [`InputError`] naming the file and the problem.
fn check_same_sweep(path: &Path, spec: &SweepSpec) -> anyhow::Result<()> {
    let text = super::read_input_file(path)?;
    let old: Value = serde_json::from_str(&text)
        .map_err(|e| InputError::new(format!("{}: not valid JSON: {e}", path.display())))?;
    if let Err(e) = fbknee_core::model::parse_json_value::<SweepSpec>(&old) {
        return Err(InputError::new(format!(
            "{}: not the sweep.json of a sweep ({e}): nothing to resume; choose another --out",
            path.display()
        ))
        .into());
    }
    let new = serde_json::to_value(spec)?;
    for field in ["model", "settings", "starts_gait2", "warm_start"] {
        let (mut a, mut b) = (with_defaults(field, &old[field]), new[field].clone());
        if field == "model" {
            // The knee kind is overridden by each of the sweep's knees.
            for v in [&mut a, &mut b] {
                if let Some(k) = v.get_mut("knee").and_then(Value::as_object_mut) {
                    k.remove("kind");
                }
            }
        }
        if !same_json(&a, &b) {
            return Err(InputError::new(format!(
                "{}: the sweep in this folder was run with another `{field}`; resume it \
                 with the same flags and model, or choose another --out",
                path.display()
            ))
            .into());
        }
    }
    Ok(())
}

/// A folder's `model` or `settings` read as this version reads them and written back: a
/// field added since with a serde default (`run.heel_strike`, `at_rest_first`,
/// `sqp.least_norm_multipliers`) takes the value that describes how the folder's sweep
/// ran, instead of making every older folder differ. Other fields (and JSON these types
/// do not read) are compared as they are.
fn with_defaults(field: &str, v: &Value) -> Value {
    fn round_trip<T: serde::de::DeserializeOwned + Serialize>(v: &Value) -> Option<Value> {
        serde_json::to_value(serde_json::from_value::<T>(v.clone()).ok()?).ok()
    }
    match field {
        "model" => round_trip::<fbknee_core::Model>(v),
        "settings" => round_trip::<OptimizeSettings>(v),
        _ => None,
    }
    .unwrap_or_else(|| v.clone())
}

/// JSON equality, numbers equal to 1e-12 relative (a float read back may differ in its
/// last bit).
fn same_json(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => match (x.as_f64(), y.as_f64()) {
            (Some(x), Some(y)) => x == y || (x - y).abs() <= 1e-12 * x.abs().max(y.abs()),
            _ => x == y,
        },
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| same_json(a, b))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len()
                && x.iter()
                    .all(|(k, v)| y.get(k).is_some_and(|w| same_json(v, w)))
        }
        _ => a == b,
    }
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
        ],
        &cells,
    )
}

/// `summary.csv`: one line per case, full precision, empty fields for missing numbers.
fn summary_csv(rows: &[SweepRow]) -> String {
    let num = |x: f64| {
        if x.is_finite() {
            format!("{x}")
        } else {
            String::new()
        }
    };
    let mut s = String::from(
        "gait,knee,speed_kmh,status,success,feasible,criterion,criterion_ds,criterion_ss,\
         step_length,duration,duration_ds,max_violation,iterations,warm,elapsed_s\n",
    );
    for r in rows {
        let fields = [
            r.gait.number().to_string(),
            r.knee.to_string(),
            num(r.speed_kmh),
            r.status.to_string(),
            r.success.to_string(),
            r.feasible.to_string(),
            num(r.criterion),
            num(r.criterion_ds),
            num(r.criterion_ss),
            num(r.step_length),
            num(r.duration),
            num(r.duration_ds),
            num(r.max_violation),
            r.iterations.to_string(),
            r.warm.to_string(),
            num(r.elapsed_s),
        ];
        s.push_str(&fields.join(","));
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_comparison_forgives_the_last_bit_only() {
        let a: Value = serde_json::json!({"x": [1.0, 2.0], "y": "s"});
        let b: Value = serde_json::json!({"x": [1.0, 2.0000000000000004], "y": "s"});
        let c: Value = serde_json::json!({"x": [1.0, 2.001], "y": "s"});
        assert!(same_json(&a, &b));
        assert!(!same_json(&a, &c));
    }
}
