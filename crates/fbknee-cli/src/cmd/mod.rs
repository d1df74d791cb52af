//! The subcommands, one file each, and the flag parsers and model loading they share.
//!
//! Adding a subcommand (`dynamics`, `evaluate`, `optimize`, `sweep`, `reproduce`,
//! `animate`, ...) is one new file `cmd/NAME.rs` with a clap `Args` struct and a
//! `run(self, out)` method, plus one variant of [`Command`] and its arm in
//! [`Command::run`].

pub mod animate;
pub mod dynamics;
pub mod evaluate;
pub mod fourbar;
pub mod model;
pub mod optimize;
pub mod reproduce;
pub mod sweep;

use std::io::Write;
use std::path::{Path, PathBuf};

use clap::builder::{PossibleValuesParser, TypedValueParser};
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
/// name or a description of the override). An assembly failure whose message does not
/// name the model's fields gets the four-bar lengths' names appended.
pub fn model_error(what: &str, e: &fbknee_core::Error) -> InputError {
    use fbknee_core::Error as E;
    let message = e.to_string();
    match e {
        // `Io` messages already start with the path.
        E::Io { .. } => InputError::new(message),
        E::CannotAssemble { .. } if !message.contains("knee.") => InputError::new(format!(
            "{what}: {message}: check the four-bar lengths knee.a, knee.b, knee.c, knee.d"
        )),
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
