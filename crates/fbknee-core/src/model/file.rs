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

/// Writes `contents` to `path` atomically: a temporary file in the same folder, flushed,
/// then renamed over the target, so a reader never sees half a file.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    use std::io::Write;
    let io = |e: std::io::Error| Error::io(path, &e);
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let mut f = std::fs::File::create(&tmp).map_err(io)?;
    f.write_all(contents).map_err(io)?;
    f.sync_all().map_err(io)?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(e)
    })
}

impl Model {
    /// Parses a model from text in the given format and validates it.
    pub fn from_str_format(text: &str, format: Format) -> Result<Model> {
        let model: Model = match format {
            Format::Toml => toml::from_str(text).map_err(|e| Error::Parse {
                format: "toml",
                message: e.to_string().trim().replace('\n', " "),
            })?,
            Format::Json => serde_json::from_str(text).map_err(|e| Error::Parse {
                format: "json",
                message: e.to_string(),
            })?,
        };
        model.validate()?;
        Ok(model)
    }

    /// Loads and validates a model file. The format follows the extension (`.toml`,
    /// `.json`); without one, text starting with `{` is read as JSON, anything else as TOML.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Model> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, &e))?;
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
