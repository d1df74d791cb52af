//! `fbknee model`: print the built-in model (or a file's, validated), check a model file,
//! or write one atomically.

use std::io::Write;
use std::path::PathBuf;

use clap::ArgGroup;
use fbknee_core::model::{write_atomic, Format};
use fbknee_core::KneeKind;

use super::{
    check_output_file, knee_parser, load_model_file, model_format_parser, override_knee, ModelFlag,
};

/// Flags of `fbknee model`. Exactly one of `--print`, `--check`, `--write`.
#[derive(Debug, clap::Args)]
#[command(group(ArgGroup::new("action").required(true).args(["print", "check", "write"])))]
#[command(after_help = "Examples:\n  \
    fbknee model --print > robot.toml\n  \
    fbknee model --print --format json --knee open\n  \
    fbknee model --check robot.toml\n  \
    fbknee model --write robot.json --model robot.toml")]
pub struct ModelArgs {
    /// Write the model (the built-in default, or --model FILE after validation) to stdout.
    #[arg(long)]
    pub print: bool,

    /// Validate FILE: print `ok`, or the first problem found, naming its field (exit code 2).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["model", "knee", "format"])]
    pub check: Option<PathBuf>,

    /// Write the model to FILE atomically (a temporary file renamed into place); the
    /// format follows the extension (`.json`, else TOML) unless --format is given.
    #[arg(long, value_name = "FILE")]
    pub write: Option<PathBuf>,

    /// Format of the text written by --print or --write [default: toml, or the extension
    /// of the --write FILE] [possible values: toml, json].
    #[arg(long, value_parser = model_format_parser(), hide_possible_values = true)]
    pub format: Option<Format>,

    /// Knee kind, overriding the model's.
    #[arg(long, value_parser = knee_parser(&KneeKind::ALL))]
    pub knee: Option<KneeKind>,

    /// `--model FILE`.
    #[command(flatten)]
    pub model: ModelFlag,
}

impl ModelArgs {
    /// Runs the subcommand.
    pub fn run(self, out: &mut dyn Write) -> anyhow::Result<()> {
        if let Some(path) = &self.check {
            load_model_file(path)?;
            writeln!(out, "ok")?;
            return Ok(());
        }
        if let Some(path) = &self.write {
            check_output_file("--write", path)?;
        }
        let model = override_knee(self.model.load()?, self.knee)?;
        if let Some(path) = &self.write {
            let format = self
                .format
                .or_else(|| Format::from_path(path))
                .unwrap_or(Format::Toml);
            let text = model.to_string_format(format)?;
            write_atomic(path, text.as_bytes())?;
        } else {
            let text = model.to_string_format(self.format.unwrap_or(Format::Toml))?;
            out.write_all(text.as_bytes())?;
            if !text.ends_with('\n') {
                writeln!(out)?;
            }
        }
        Ok(())
    }
}
