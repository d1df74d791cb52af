//! `fbknee export`: the biped as MuJoCo MJCF or URDF (the core's `export` module), with an
//! optional gait result for MJCF's keyframe and trajectory CSV. See docs/EXPORT.md.

use std::io::Write;
use std::path::PathBuf;

use fbknee_core::export::{beside, mjcf, urdf};

use super::animate::read_result;
use super::{check_output_file, model_error, InputError, ModelFlag};

/// The file formats of `fbknee export`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    /// MuJoCo's MJCF (XML): planar root, bodies, hinges, loop closures as equality
    /// constraints, foot contact boxes, motors; with --result a keyframe and a CSV.
    Mjcf,
    /// URDF of the spanning tree, the loop closures in a comment and a .loops.json beside.
    Urdf,
}

/// Flags of `fbknee export`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Frames: our planar (x forward, y up) is the files' x-z plane; \
    hinges turn about -y so their angles are SPEC's relative angles (docs/EXPORT.md). \
    MJCF with --result also writes <stem>.trajectory.csv (joint positions, velocities and \
    torques over the step); URDF also writes <stem>.loops.json (the four-bar loop \
    closures URDF cannot hold). Exit code 0 on success, 2 for bad input.\n\n\
    Examples:\n  fbknee export --format mjcf --out biped.xml\n  fbknee optimize --out \
    g1.json && fbknee export --format mjcf --result g1.json --out g1.xml\n  fbknee export \
    --format urdf --model robot.toml --out biped.urdf"
)]
pub struct ExportArgs {
    /// Output format.
    #[arg(long, value_enum)]
    pub format: ExportFormat,

    /// Output file (the XML or the URDF); the CSV or JSON goes beside it.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,

    /// A result file (`fbknee optimize`'s or `fbknee evaluate --out`'s): its model is
    /// exported (--model, if given too, must be the same model) and, for MJCF, its gait as
    /// the initial keyframe and the trajectory CSV.
    #[arg(long, value_name = "FILE")]
    pub result: Option<PathBuf>,

    /// `--model FILE`.
    #[command(flatten)]
    pub model: ModelFlag,
}

impl ExportArgs {
    /// Runs the subcommand.
    pub fn run(self, out: &mut dyn Write) -> anyhow::Result<()> {
        if self.format == ExportFormat::Urdf && self.result.is_some() {
            return Err(InputError::new(
                "--result: URDF holds no trajectory (use --format mjcf for the keyframe and \
                 the CSV)",
            )
            .into());
        }
        check_output_file("--out", &self.out)?;
        let suffix = match self.format {
            ExportFormat::Mjcf => "trajectory.csv",
            ExportFormat::Urdf => "loops.json",
        };
        if self.format == ExportFormat::Urdf || self.result.is_some() {
            check_output_file("--out", &beside(&self.out, suffix))?;
        }
        let result = self.result.as_deref().map(read_result).transpose()?;
        let model = match (&result, &self.model.model) {
            (Some(r), Some(path)) => {
                let m = self.model.load()?;
                if m != r.model {
                    return Err(InputError::new(format!(
                        "--model {} is not the model of the result file (leave --model \
                         out to export the result's model)",
                        path.display()
                    ))
                    .into());
                }
                m
            }
            (Some(r), None) => r.model.clone(),
            (None, _) => self.model.load()?,
        };
        let what = "export";
        let written = match self.format {
            ExportFormat::Mjcf => {
                mjcf::write_mjcf(&self.out, &model, result.as_ref().map(|r| &r.record))
            }
            ExportFormat::Urdf => urdf::write_urdf(&self.out, &model),
        }
        .map_err(|e| model_error(what, &e))?;
        writeln!(out, "{} written", written.main.display())?;
        for p in &written.beside {
            writeln!(out, "{} written", p.display())?;
        }
        Ok(())
    }
}
