//! The crate's error type. Bad input is an `Err` with a variant that names what was wrong;
//! an optimisation that does not converge is a status on its result, not an error.

use thiserror::Error;

/// Result alias of the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Every way an fbknee computation can refuse its input.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    /// A model or run parameter is out of its physical range (non-positive mass, NaN, ...).
    #[error("invalid parameter `{field}` = {}: {reason}", Num(*.value))]
    InvalidParameter {
        /// Dotted path of the field in the model file (e.g. `shin.mass`).
        field: String,
        /// The offending value.
        value: f64,
        /// Why it was refused.
        reason: String,
    },
    /// A model file could not be parsed (syntax, unknown field, wrong type).
    #[error("cannot parse {format} model: {message}")]
    Parse {
        /// `toml` or `json`.
        format: &'static str,
        /// The parser's message, which names the field and the place.
        message: String,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
        /// The operating system's error number, when the failure came from it.
        errno: Option<i32>,
    },
    /// The four-bar knee cannot be assembled at this flexion on its branch.
    #[error("{what} cannot be assembled at flexion {theta_deg:.4}° ({} rad)", Num(*.theta))]
    CannotAssemble {
        /// What cannot be assembled (names the model fields when it comes from a model).
        what: String,
        /// Flexion angle (rad).
        theta: f64,
        /// The same in degrees, for the message.
        theta_deg: f64,
    },
    /// A motor angle (or other target) is outside what the mechanism can reach.
    #[error(
        "{what} = {} is out of reach (reachable: {} ... {})",
        Num(*.value), Num(*.lo), Num(*.hi)
    )]
    OutOfReach {
        /// What was asked for.
        what: String,
        /// The value asked for.
        value: f64,
        /// Lower end of the reachable interval.
        lo: f64,
        /// Upper end of the reachable interval.
        hi: f64,
    },
    /// An input array has the wrong length or shape.
    #[error("{what}: expected length {expected}, got {got}")]
    DimensionMismatch {
        /// The argument.
        what: String,
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// An input value is NaN or infinite.
    #[error("{what} is not finite")]
    NotFinite {
        /// The argument (and index).
        what: String,
    },
    /// An iterative solve (Newton on the loops, completion of a state) did not converge.
    #[error("{what} did not converge after {iterations} iterations (residual {residual:e})")]
    NotConverged {
        /// What was being solved.
        what: String,
        /// Iterations done.
        iterations: usize,
        /// Final residual norm.
        residual: f64,
    },
    /// A linear system that must be regular is singular (a kinematic singularity).
    #[error("singular configuration: {what}")]
    Singular {
        /// Which system.
        what: String,
    },
    /// A file's content is not what it must be (a result file without its record, a
    /// sweep folder's journal line that is not a row, a sweep folder that cannot be
    /// started or resumed as asked).
    #[error("{path}: {message}")]
    BadFile {
        /// The file (or folder).
        path: String,
        /// What is wrong with it, and what to do.
        message: String,
    },
    /// An option value is not one of the known ones.
    #[error("unknown {what} `{}` (expected one of: {expected})", Cut(.value))]
    UnknownOption {
        /// The option.
        what: String,
        /// The value given.
        value: String,
        /// The allowed values.
        expected: String,
    },
}

/// A number for a message: as Rust prints it (shortest round trip) when that is short,
/// in exponent form when it is huge or tiny (`1e300`, not 301 digits).
#[derive(Debug, Clone, Copy)]
pub struct Num(pub f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let x = self.0;
        if x == 0.0 || !x.is_finite() || (1e-4..1e15).contains(&x.abs()) {
            write!(f, "{x}")
        } else {
            write!(f, "{x:e}")
        }
    }
}

/// A value the user gave, for a message: whole when short, else its first
/// [`Cut::MAX_CHARS`] characters, `...` and its length (a 10 MB argument is not echoed).
#[derive(Debug, Clone, Copy)]
pub struct Cut<'a>(pub &'a str);

impl Cut<'_> {
    /// Most characters of a value shown in a message.
    pub const MAX_CHARS: usize = 60;
}

impl std::fmt::Display for Cut<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = self.0.chars().count();
        if n <= Self::MAX_CHARS {
            f.write_str(self.0)
        } else {
            let head: String = self.0.chars().take(Self::MAX_CHARS).collect();
            write!(f, "{head}... ({n} characters)")
        }
    }
}

/// A parser's message for one line of output: every word (a run without white space) longer
/// than [`Cut::MAX_CHARS`] characters cut as [`Cut`] cuts it, and the whole cut after 500
/// characters, so that a huge value in a file is never echoed whole.
pub fn shorten(message: &str) -> String {
    let mut out = String::with_capacity(message.len().min(600));
    let mut word = String::new();
    let flush = |word: &mut String, out: &mut String| {
        if !word.is_empty() {
            out.push_str(&Cut(word).to_string());
            word.clear();
        }
    };
    for c in message.chars() {
        if c.is_whitespace() {
            flush(&mut word, &mut out);
            out.push(c);
        } else {
            word.push(c);
        }
    }
    flush(&mut word, &mut out);
    let n = out.chars().count();
    if n > 500 {
        let head: String = out.chars().take(500).collect();
        format!("{head}... ({n} characters)")
    } else {
        out
    }
}

impl Error {
    /// An [`Error::Io`] on `path` from an I/O error (its message and OS error number).
    pub fn io(path: &std::path::Path, e: &std::io::Error) -> Self {
        Error::Io {
            path: path.display().to_string(),
            message: e.to_string(),
            errno: e.raw_os_error(),
        }
    }

    /// Shorthand for [`Error::InvalidParameter`].
    pub fn invalid(field: impl Into<String>, value: f64, reason: impl Into<String>) -> Self {
        Error::InvalidParameter {
            field: field.into(),
            value,
            reason: reason.into(),
        }
    }

    /// Shorthand for [`Error::BadFile`] on `path`.
    pub fn bad_file(path: &std::path::Path, message: impl Into<String>) -> Self {
        Error::BadFile {
            path: path.display().to_string(),
            message: message.into(),
        }
    }

    /// Shorthand for [`Error::CannotAssemble`].
    pub fn cannot_assemble(theta: f64) -> Self {
        Error::CannotAssemble {
            what: "the four-bar knee".into(),
            theta,
            theta_deg: theta.to_degrees(),
        }
    }
}

/// Checks that every entry of `xs` is finite, naming the first that is not.
pub fn check_finite(what: &str, xs: &[f64]) -> Result<()> {
    match xs.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(Error::NotFinite {
            what: format!("{what}[{i}]"),
        }),
        None => Ok(()),
    }
}

/// Checks the length of an input slice.
pub fn check_len<X>(what: &str, xs: &[X], expected: usize) -> Result<()> {
    if xs.len() != expected {
        return Err(Error::DimensionMismatch {
            what: what.into(),
            expected,
            got: xs.len(),
        });
    }
    Ok(())
}
