//! `fbknee`, the command-line tool of the fbknee toolkit: parses the command line, runs one
//! subcommand and reports what went wrong, if anything.
//!
//! This file is only glue: the flags are clap derive structs in [`cmd`] (their doc comments
//! are the help text), the work is done by `fbknee-core`, and errors are printed here as one
//! `error:` line followed by one `  caused by:` line per cause. Exit codes:
//! - `0`: success (also `--help`, `--version`, and a closed stdout pipe, as in `| head`);
//! - `2`: bad input or usage (unknown flag, bad value, a model file that does not parse or
//!   validate);
//! - `1`: any other failure, including an internal error (a panic, which is caught here
//!   and reported as one line instead of a backtrace);
//! - `130`: `optimize` or `sweep` stopped by Ctrl-C after saving what it had.
//!
//! Setting the environment variable `FBKNEE_INTERNAL_TEST_PANIC` makes the binary panic on
//! purpose after parsing, so the tests can check that a panic never reaches the user raw.

mod cmd;
mod figures;
mod output;
mod plot;
mod speed;

use std::io::Write;
use std::process::ExitCode;
use std::sync::Mutex;

use clap::Parser;

use cmd::{Command, InputError};

/// Four-bar knees for bipedal robots: model files, knee kinematics and plots, inverse
/// dynamics of a state, and gait evaluation.
///
/// Every quantity is SI (m, kg, s, rad) unless a flag or column names another unit.
#[derive(Debug, Parser)]
#[command(
    name = "fbknee",
    version,
    propagate_version = true,
    max_term_width = 100
)]
struct Cli {
    /// What to do.
    #[command(subcommand)]
    command: Command,
}

/// Exit code of a usage or input error.
const EXIT_INPUT: u8 = 2;
/// Exit code of every other failure.
const EXIT_FAILURE: u8 = 1;

/// The message and place of the last panic, recorded by the panic hook (which prints
/// nothing itself) for [`main`] to report.
static PANIC_INFO: Mutex<Option<String>> = Mutex::new(None);

fn main() -> ExitCode {
    std::panic::set_hook(Box::new(|info| {
        let message = if let Some(s) = info.payload().downcast_ref::<&str>() {
            (*s).to_string()
        } else if let Some(s) = info.payload().downcast_ref::<String>() {
            s.clone()
        } else {
            "unknown cause".to_string()
        };
        let place = info
            .location()
            .map(|l| format!(" (at {}:{})", l.file(), l.line()))
            .unwrap_or_default();
        if let Ok(mut slot) = PANIC_INFO.lock() {
            *slot = Some(format!("{message}{place}"));
        }
    }));

    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // clap formats its own usage errors (and --help / --version, exit code 0).
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { EXIT_INPUT } else { 0 });
        }
    };

    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(move || {
        if std::env::var_os("FBKNEE_INTERNAL_TEST_PANIC").is_some() {
            panic!("deliberate panic requested by FBKNEE_INTERNAL_TEST_PANIC");
        }
        let stdout = std::io::stdout();
        let mut out = stdout.lock();
        cli.command.run(&mut out).and_then(|()| Ok(out.flush()?))
    }));

    match outcome {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(e)) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Ok(Err(e)) => {
            report(&e);
            ExitCode::from(exit_code(&e))
        }
        Err(_) => {
            let what = PANIC_INFO
                .lock()
                .ok()
                .and_then(|mut s| s.take())
                .unwrap_or_else(|| "unknown cause".into());
            let _ = writeln!(
                std::io::stderr(),
                "error: internal error, please report it\n  caused by: {what}"
            );
            ExitCode::from(EXIT_FAILURE)
        }
    }
}

/// Prints an error as `error: ...` and one `  caused by: ...` line per cause, each cause
/// squeezed onto one line.
fn report(e: &anyhow::Error) {
    let one_line = |s: String| s.split_whitespace().collect::<Vec<_>>().join(" ");
    let mut err = std::io::stderr().lock();
    let mut chain = e.chain();
    if let Some(top) = chain.next() {
        let _ = writeln!(err, "error: {}", one_line(top.to_string()));
    }
    for cause in chain {
        let _ = writeln!(err, "  caused by: {}", one_line(cause.to_string()));
    }
}

/// `2` for bad input (an [`InputError`], or a core error that refuses its input), else `1`.
fn exit_code(e: &anyhow::Error) -> u8 {
    if e.chain()
        .any(|c| c.downcast_ref::<cmd::Interrupted>().is_some())
    {
        return cmd::EXIT_INTERRUPTED;
    }
    if e.downcast_ref::<InputError>().is_some() {
        return EXIT_INPUT;
    }
    let core_input = e.chain().any(|c| {
        c.downcast_ref::<fbknee_core::Error>()
            .is_some_and(is_input_error)
    });
    if core_input {
        EXIT_INPUT
    } else {
        EXIT_FAILURE
    }
}

/// Whether a core error means "the input was wrong" rather than "the computation failed".
fn is_input_error(e: &fbknee_core::Error) -> bool {
    use fbknee_core::Error as E;
    matches!(
        e,
        E::InvalidParameter { .. }
            | E::Parse { .. }
            | E::CannotAssemble { .. }
            | E::OutOfReach { .. }
            | E::DimensionMismatch { .. }
            | E::NotFinite { .. }
            | E::UnknownOption { .. }
            | E::BadFile { .. }
    )
}

/// Whether the error is stdout closed under us (`fbknee ... | head`): not a failure. A
/// JSON writer's error hides its I/O error from the chain, so it is asked for the kind.
fn is_broken_pipe(e: &anyhow::Error) -> bool {
    use std::io::ErrorKind::BrokenPipe;
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == BrokenPipe)
            || c.downcast_ref::<serde_json::Error>()
                .is_some_and(|j| j.io_error_kind() == Some(BrokenPipe))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_command_line_definition_is_consistent() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }

    #[test]
    fn exit_codes_follow_the_error_class() {
        let bad = anyhow::Error::new(fbknee_core::Error::invalid("shin.mass", -1.0, "no"));
        assert_eq!(exit_code(&bad), EXIT_INPUT);
        let wrapped = anyhow::Error::new(fbknee_core::Error::Singular { what: "x".into() })
            .context("while plotting");
        assert_eq!(exit_code(&wrapped), EXIT_FAILURE);
        let input = anyhow::Error::new(InputError::new("bad flag")).context("outer");
        assert_eq!(exit_code(&input), EXIT_INPUT);
    }
}
