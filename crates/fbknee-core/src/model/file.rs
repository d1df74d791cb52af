//! Reading and writing model files (TOML or JSON through serde). Unknown fields are
//! refused; files are written atomically (a temporary file renamed into place).

use std::path::Path;

use super::Model;
use crate::error::{Error, Result};

/// A model file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// TOML.
    Toml,
    /// JSON.
    Json,
}

impl Format {
    /// The format a path's extension names (`.toml` or `.json`), if any.
    pub fn from_path(path: &Path) -> Option<Format> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "toml" => Some(Format::Toml),
            "json" => Some(Format::Json),
            _ => None,
        }
    }
}

impl std::str::FromStr for Format {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "toml" => Ok(Format::Toml),
            "json" => Ok(Format::Json),
            _ => Err(Error::UnknownOption {
                what: "model format".into(),
                value: s.into(),
                expected: "toml, json".into(),
            }),
        }
    }
}

/// Largest input file fbknee reads (bytes): 16 MiB. Model, parameter, state and result
/// files are far smaller; anything larger (or a device such as `/dev/zero` that never ends)
/// is refused with an [`Error::Io`] instead of being read without end.
pub const MAX_INPUT_BYTES: u64 = 16 << 20;

/// Reads the text of an input file: at most [`MAX_INPUT_BYTES`], UTF-8, a leading byte-order
/// mark dropped (so JSON and TOML treat it alike). Every failure is an [`Error::Io`] naming
/// the file.
pub fn read_input(path: &Path) -> Result<String> {
    use std::io::Read;
    let io = |e: std::io::Error| Error::io(path, &e);
    let file = std::fs::File::open(path).map_err(io)?;
    let mut bytes = Vec::new();
    file.take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(Error::Io {
            path: path.display().to_string(),
            message: format!(
                "larger than {} MiB, the most fbknee reads from an input file",
                MAX_INPUT_BYTES >> 20
            ),
            errno: None,
        });
    }
    let text = String::from_utf8(bytes).map_err(|e| Error::Io {
        path: path.display().to_string(),
        message: format!(
            "not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        ),
        errno: None,
    })?;
    Ok(strip_bom(&text).to_owned())
}

/// `text` without a leading byte-order mark.
fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

/// The temporary file [`write_atomic`] writes before renaming it to `path`: `.NAME.tmpPID`
/// in the same folder, `NAME` cut to its first 200 bytes so that the temporary name is no
/// longer than the file systems' usual limit of 255 bytes allows.
pub fn temp_path(path: &Path) -> std::path::PathBuf {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let mut name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    if name.len() > 200 {
        let mut cut = 200;
        while !name.is_char_boundary(cut) {
            cut -= 1;
        }
        name.truncate(cut);
    }
    dir.join(format!(".{name}.tmp{}", std::process::id()))
}

/// Why `path` cannot be replaced by [`write_atomic`], if it cannot: it exists and is not a
/// regular file (a folder, a symbolic link, a device, a FIFO, a socket). Renaming a file
/// over such a path would replace it (a link, a device node) rather than write to it.
pub fn not_replaceable(path: &Path) -> Option<String> {
    let meta = std::fs::symlink_metadata(path).ok()?;
    let t = meta.file_type();
    if t.is_file() {
        return None;
    }
    let what = if t.is_dir() {
        "a folder"
    } else if t.is_symlink() {
        "a symbolic link"
    } else {
        special_kind(&t)
    };
    Some(format!(
        "is {what}, not a regular file: fbknee writes output files atomically (a new file \
         renamed into place) and so replaces only regular files"
    ))
}

#[cfg(unix)]
fn special_kind(t: &std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_fifo() {
        "a FIFO (named pipe)"
    } else if t.is_socket() {
        "a socket"
    } else {
        "a special file"
    }
}

#[cfg(not(unix))]
fn special_kind(_: &std::fs::FileType) -> &'static str {
    "a special file"
}

/// Writes `contents` to `path` atomically: a temporary file in the same folder
/// ([`temp_path`]), flushed, then renamed over the target, so a reader never sees half a
/// file. Only a new path or an existing regular file is written ([`not_replaceable`]).
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    use std::io::Write;
    let io = |e: std::io::Error| Error::io(path, &e);
    if let Some(why) = not_replaceable(path) {
        return Err(Error::Io {
            path: path.display().to_string(),
            message: why,
            errno: None,
        });
    }
    let tmp = temp_path(path);
    let mut f = std::fs::File::create(&tmp).map_err(io)?;
    if let Err(e) = f.write_all(contents).and_then(|()| f.sync_all()) {
        drop(f);
        let _ = std::fs::remove_file(&tmp);
        return Err(io(e));
    }
    drop(f);
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(e)
    })
}

impl Model {
    /// Parses a model from text in the given format and validates it.
    /// A leading byte-order mark is ignored; JSON errors name the field path (as TOML's do).
    pub fn from_str_format(text: &str, format: Format) -> Result<Model> {
        let text = strip_bom(text);
        let model: Model = match format {
            Format::Toml => toml::from_str(text).map_err(|e| Error::Parse {
                format: "toml",
                message: crate::error::shorten(&e.to_string().trim().replace('\n', " ")),
            })?,
            Format::Json => parse_json(text).map_err(|message| Error::Parse {
                format: "json",
                message: crate::error::shorten(&message),
            })?,
        };
        model.validate()?;
        Ok(model)
    }

    /// Loads and validates a model file. The format follows the extension (`.toml`,
    /// `.json`); without one, text starting with `{` is read as JSON, anything else as TOML.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Model> {
        let path = path.as_ref();
        let text = read_input(path)?;
        let format = Format::from_path(path).unwrap_or(if text.trim_start().starts_with('{') {
            Format::Json
        } else {
            Format::Toml
        });
        Model::from_str_format(&text, format)
    }

    /// The model as text in the given format.
    pub fn to_string_format(&self, format: Format) -> Result<String> {
        match format {
            Format::Toml => toml::to_string_pretty(self).map_err(|e| Error::Parse {
                format: "toml",
                message: e.to_string(),
            }),
            Format::Json => serde_json::to_string_pretty(self).map_err(|e| Error::Parse {
                format: "json",
                message: e.to_string(),
            }),
        }
    }

    /// Writes the model atomically; the format follows the extension (TOML by default).
    pub fn to_file(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let format = Format::from_path(path).unwrap_or(Format::Toml);
        let text = self.to_string_format(format)?;
        write_atomic(path, text.as_bytes())
    }
}

/// Deserialises a parsed JSON value like [`parse_json`], the error naming the field path.
pub fn parse_json_value<T: serde::de::DeserializeOwned>(
    value: &serde_json::Value,
) -> std::result::Result<T, String> {
    serde_path_to_error::deserialize(value).map_err(path_message)
}

/// `at `PATH`: MESSAGE`, or the message alone at the top level.
fn path_message<E: std::fmt::Display>(e: serde_path_to_error::Error<E>) -> String {
    let path = e.path().to_string();
    let inner = e.into_inner();
    if path.is_empty() || path == "." {
        inner.to_string()
    } else {
        format!("at `{path}`: {inner}")
    }
}

/// Deserialises JSON text; an error's message names the field path where it happened
/// (`at shin.mass: invalid type ...`) unless it happened at the top level.
pub fn parse_json<T: serde::de::DeserializeOwned>(text: &str) -> std::result::Result<T, String> {
    let mut de = serde_json::Deserializer::from_str(text);
    let value = serde_path_to_error::deserialize(&mut de).map_err(path_message)?;
    de.end().map_err(|e| e.to_string())?;
    Ok(value)
}
