//! The subcommands, one file each, and the flag parsers and model loading they share.
//!
//! Adding a subcommand (`dynamics`, `evaluate`, `optimize`, `sweep`, `reproduce`,
//! `animate`, ...) is one new file `cmd/NAME.rs` with a clap `Args` struct and a
//! `run(self, out)` method, plus one variant of [`Command`] and its arm in
//! [`Command::run`].

pub mod animate;
pub mod codesign;
pub mod dynamics;
pub mod evaluate;
pub mod export;
pub mod fourbar;
pub mod model;
pub mod optimize;
pub mod reproduce;
pub mod simulate;
pub mod sweep;

use std::io::Write;
use std::path::{Path, PathBuf};

use clap::builder::{PossibleValuesParser, TypedValueParser};
use fbknee_core::interrupt::Interrupt;
use fbknee_core::model::Format as ModelFormat;
use fbknee_core::{HeelStrike, KneeKind, Model, MotorPlace};

/// The subcommands of `fbknee`.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Print, check or write a model file (TOML or JSON).
    Model(model::ModelArgs),
    /// Four-bar knee kinematics: singular angles, usable range, theta(alpha), mu, ICR; plots
    /// of paper Figs. 4, 6, 7 and 8.
    Fourbar(fourbar::FourbarArgs),
    /// Inverse dynamics of one state (single or double support): torques, loop forces,
    /// ground reactions and ZMP, CoM, energies and constraint residuals.
    Dynamics(dynamics::DynamicsArgs),
    /// Evaluate a gait's parameter vector (a file, or the built-in start): C_W, step,
    /// durations, feasibility, the worst constraints and the impacts; optionally write
    /// the full record as JSON.
    Evaluate(evaluate::EvaluateArgs),
    /// Optimise a gait (SPEC §10) with our SQP: C_W under friction, ZMP, impact, clearance,
    /// joint and motor constraints; writes the result file.
    Optimize(optimize::OptimizeArgs),
    /// Animate a gait from a result file (optimize's or evaluate --out's): a walking stick
    /// figure with the four-bar knees, ground reactions and ZMP, as an animated SVG or GIF,
    /// or one frame as PNG.
    Animate(animate::AnimateArgs),
    /// Optimise gaits over gaits × knees × speeds (paper Figs. 13, 18), the series in
    /// parallel, each row saved at once; `--resume` continues a killed sweep.
    Sweep(sweep::SweepArgs),
    /// Reproduce the paper's results (SPEC §11): the sweeps, Figs. 4, 6–8 and 13–21, and
    /// REPORT.md checking each claim (HOLDS / DOES NOT HOLD) with the three-way knee
    /// comparison at 2.2 km/h.
    Reproduce(reproduce::ReproduceArgs),
    /// Export the biped to MuJoCo (MJCF) or URDF: masses, inertias, CoMs, hinges, the
    /// four-bar loops, foot contacts and motors; with a result, its gait for replay.
    Export(export::ExportArgs),
    /// Co-design the four-bar knee with its gait: the lengths a, b, c, d and every speed's
    /// gait optimised together (C_W at one speed or a weighted mean over several); writes
    /// winner.toml, codesign.json and figures, with Table 1 and the revolute knee compared.
    Codesign(codesign::CodesignArgs),
    /// Simulate a result file's gait: hybrid dynamics under feed-forward + PD (or computed
    /// torque) with motor limits, falls and slips reported; optionally the Poincaré map's
    /// Floquet multipliers and the push test.
    Simulate(simulate::SimulateArgs),
}

impl Command {
    /// Runs the subcommand, writing its results to `out` (stdout in the binary).
    pub fn run(self, out: &mut dyn Write) -> anyhow::Result<()> {
        match self {
            Command::Model(args) => args.run(out),
            Command::Fourbar(args) => args.run(out),
            Command::Dynamics(args) => args.run(out),
            Command::Evaluate(args) => args.run(out),
            Command::Optimize(args) => args.run(out),
            Command::Animate(args) => args.run(out),
            Command::Sweep(args) => args.run(out),
            Command::Reproduce(args) => args.run(out),
            Command::Export(args) => args.run(out),
            Command::Codesign(args) => args.run(out),
            Command::Simulate(args) => args.run(out),
        }
    }
}

/// An error caused by what the user gave (a flag value, a model file): exit code 2.
///
/// Its message is complete on its own (it already includes the core's message, if any), so
/// it has no `source`.
#[derive(Debug)]
pub struct InputError(String);

impl InputError {
    /// An input error with this message.
    pub fn new(message: impl Into<String>) -> Self {
        InputError(message.into())
    }
}

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for InputError {}

/// The `--model FILE` flag, shared by every subcommand that works on a model.
#[derive(Debug, Clone, clap::Args)]
pub struct ModelFlag {
    /// Model file (TOML or JSON, by extension); the built-in default (paper Table 1,
    /// crossed knees) if not given.
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
}

impl ModelFlag {
    /// The model: the file's, validated, or the built-in default.
    pub fn load(&self) -> anyhow::Result<Model> {
        match &self.model {
            Some(path) => load_model_file(path),
            None => Ok(Model::default()),
        }
    }
}

/// Loads and validates a model file; a failure is an [`InputError`] that starts with the
/// file's name and names the offending field.
pub fn load_model_file(path: &Path) -> anyhow::Result<Model> {
    Model::from_file(path).map_err(|e| model_error(&path.display().to_string(), &e).into())
}

/// Turns a core error about a model into an [`InputError`] prefixed with `what` (a file
/// name or a description of the override). An assembly failure or a singular four-bar
/// (bars parallel) whose message does not name the model's fields gets the four-bar
/// lengths' names appended.
pub fn model_error(what: &str, e: &fbknee_core::Error) -> InputError {
    use fbknee_core::Error as E;
    let message = e.to_string();
    match e {
        // `Io` messages already start with the path.
        E::Io { .. } => InputError::new(message),
        E::CannotAssemble { .. } | E::Singular { .. } if !message.contains("knee.") => {
            InputError::new(format!(
                "{what}: {message}: check the four-bar lengths knee.a, knee.b, knee.c, knee.d"
            ))
        }
        _ => InputError::new(format!("{what}: {message}")),
    }
}

/// Applies a `--knee` override and validates the result again.
pub fn override_knee(mut model: Model, knee: Option<KneeKind>) -> anyhow::Result<Model> {
    if let Some(kind) = knee {
        if kind != model.knee.kind {
            model.knee.kind = kind;
            model
                .validate()
                .map_err(|e| model_error(&format!("model with --knee {kind}"), &e))?;
        }
    }
    Ok(model)
}

/// Checks, before any work, that a file can be written at `path` the way
/// [`fbknee_core::model::write_atomic`] writes it (a temporary file in the same folder,
/// renamed into place): the path names a file, not a folder; if it exists it is a regular
/// file (a symbolic link, a device such as `/dev/stdout`, a FIFO or a socket would be
/// replaced by the rename, so they are refused: leave out the flag to print where a
/// command prints); its folder exists, is a folder and takes new files, under the
/// temporary name and, for a new path, under the path's own name (probed by creating and
/// removing empty files there, which also catches a name too long for the file system).
/// A refusal is an [`InputError`] (exit code 2) starting with `flag` and the path, so a
/// long run never ends in a write that was bound to fail.
pub fn check_output_file(flag: &str, path: &Path) -> Result<(), InputError> {
    let bad = |why: String| InputError::new(format!("{flag} {}: {why}", path.display()));
    let text = path.as_os_str().to_string_lossy();
    if text.is_empty() {
        return Err(bad("an empty file name".into()));
    }
    if path.is_dir() || text.ends_with(std::path::is_separator) || path.file_name().is_none() {
        return Err(bad("is a folder, not a file name".into()));
    }
    if let Some(why) = fbknee_core::model::not_replaceable(path) {
        return Err(bad(why));
    }
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    match std::fs::metadata(dir) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(bad(format!(
                "the folder {} does not exist (create it first)",
                dir.display()
            )))
        }
        Err(e) => return Err(bad(format!("the folder {}: {e}", dir.display()))),
        Ok(m) if !m.is_dir() => {
            return Err(bad(format!("{} is not a folder", dir.display())));
        }
        Ok(_) => {}
    }
    let cannot =
        |e: std::io::Error| bad(format!("cannot write in the folder {}: {e}", dir.display()));
    probe_file(&fbknee_core::model::temp_path(path)).map_err(cannot)?;
    if std::fs::symlink_metadata(path).is_err() {
        probe_file(path).map_err(|e| bad(format!("cannot create the file: {e}")))?;
    }
    Ok(())
}

/// Reads an input file given by the user (at most
/// [`fbknee_core::model::MAX_INPUT_BYTES`], UTF-8, a byte-order mark dropped); a failure is
/// an [`InputError`] starting with the file's name (exit code 2: an input that cannot be
/// read is bad input).
pub fn read_input_file(path: &Path) -> Result<String, InputError> {
    fbknee_core::model::read_input(path).map_err(|e| InputError::new(e.to_string()))
}

/// Parses JSON text into `T`; a failure names the field path (`at `x[2]`: ...`).
pub fn parse_json<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, String> {
    fbknee_core::model::parse_json(text)
}

/// Creates the output folder `dir` if needed and checks that it takes new files (see
/// [`check_output_file`]); a refusal is an [`InputError`] starting with `flag` and the
/// folder.
pub fn prepare_output_dir(flag: &str, dir: &Path) -> Result<(), InputError> {
    let bad = |why: String| InputError::new(format!("{flag} {}: {why}", dir.display()));
    if dir.as_os_str().is_empty() {
        return Err(bad("an empty folder name".into()));
    }
    if dir.exists() && !dir.is_dir() {
        return Err(bad("exists and is not a folder".into()));
    }
    std::fs::create_dir_all(dir).map_err(|e| bad(format!("cannot create the folder: {e}")))?;
    probe_folder(dir).map_err(|e| bad(format!("cannot write in the folder: {e}")))
}

/// Creates and removes an empty file in `dir`: whether new files can be made there.
fn probe_folder(dir: &Path) -> std::io::Result<()> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    probe_file(&dir.join(format!(
        ".fbknee-probe-{}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    )))
}

/// Creates `path` (which must not exist) empty and removes it again.
fn probe_file(path: &Path) -> std::io::Result<()> {
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)?;
    std::fs::remove_file(path)
}

/// The process's Ctrl-C flag, its handler installed on first use: the first Ctrl-C
/// requests it (a running optimisation or sweep stops within one SQP iteration and saves
/// what it has), a second one ends the process at once (exit code 130).
pub fn ctrl_c() -> Interrupt {
    static FLAG: std::sync::OnceLock<Interrupt> = std::sync::OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Interrupt::new();
        let handler = flag.clone();
        // Without a handler (another one is installed), Ctrl-C keeps its default action.
        let _ = ctrlc::set_handler(move || {
            if handler.is_requested() {
                std::process::exit(i32::from(EXIT_INTERRUPTED));
            }
            eprintln!(
                "\ninterrupted: stopping after the current SQP iterations, then saving \
                 (Ctrl-C again to quit at once)"
            );
            handler.request();
        });
        flag
    })
    .clone()
}

/// Exit code of a run stopped by Ctrl-C (128 + SIGINT, the shells' convention).
pub const EXIT_INTERRUPTED: u8 = 130;

/// A run stopped by Ctrl-C after saving what it had (exit code [`EXIT_INTERRUPTED`]).
#[derive(Debug)]
pub struct Interrupted(pub String);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Interrupted {}

/// The thread count of a `--jobs` flag: 1 to [`fbknee_core::model::MAX_JOBS`], by default the number of
/// cores; anything else is an [`InputError`].
pub fn jobs_flag(jobs: Option<usize>) -> Result<usize, InputError> {
    // the core's rule ([`fbknee_core::model::check_jobs`]), worded for the flag
    fbknee_core::model::check_jobs("--jobs", jobs).map_err(|e| match e {
        fbknee_core::Error::InvalidParameter { value, reason, .. } => {
            InputError::new(format!("--jobs {value}: {reason}"))
        }
        other => InputError::new(other.to_string()),
    })
}

/// Warns (one line on stderr) about each of `flags` that was given (`true`) although it
/// only applies to gait 2, when the run is of gait 1.
pub fn warn_gait2_only(gait: fbknee_core::gait::GaitKind, flags: &[(&str, bool)]) {
    if gait != fbknee_core::gait::GaitKind::One {
        return;
    }
    for (flag, given) in flags {
        if *given {
            eprintln!("warning: {flag} applies to gait 2 only; ignored for gait 1");
        }
    }
}

/// Parser of a knee kind among `kinds`, using the core's names (so `--help` lists them and
/// anything else is a clean usage error).
pub fn knee_parser(kinds: &[KneeKind]) -> impl TypedValueParser<Value = KneeKind> {
    let names: Vec<&'static str> = kinds.iter().map(|k| k.name()).collect();
    PossibleValuesParser::new(names).try_map(|s| s.parse::<KneeKind>())
}

/// Parser of gait 2's heel-strike formulation (`impact`, `at-rest`).
pub fn heel_strike_parser() -> impl TypedValueParser<Value = HeelStrike> {
    PossibleValuesParser::new(["impact", "at-rest"]).try_map(|s| s.parse::<HeelStrike>())
}

/// Parser of a derivative method (`exact`, `fd`), using the core's names.
pub fn derivatives_parser(
) -> impl TypedValueParser<Value = fbknee_core::gait::problem::DerivativeMethod> {
    PossibleValuesParser::new(["exact", "fd"])
        .try_map(|s| s.parse::<fbknee_core::gait::problem::DerivativeMethod>())
}

/// The model with its `run.heel_strike` replaced when `heel` is given.
pub fn override_heel_strike(mut model: Model, heel: Option<HeelStrike>) -> Model {
    if let Some(h) = heel {
        model.run.heel_strike = h;
    }
    model
}

/// Parser of a motor place, using the core's names.
pub fn motor_parser() -> impl TypedValueParser<Value = MotorPlace> {
    PossibleValuesParser::new(MotorPlace::ALL.map(|m| m.name())).try_map(|s| s.parse())
}

/// Parser of a model file format (`toml` or `json`).
pub fn model_format_parser() -> impl TypedValueParser<Value = ModelFormat> {
    PossibleValuesParser::new(["toml", "json"]).try_map(|s| s.parse())
}
