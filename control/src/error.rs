//! The one error type of the crate. Every failure is a value, never a panic, so that an FMU wrapper can turn it into
//! `fmi2Error` plus a logger message; the message always names the setting, input or file concerned.

use std::fmt;
use std::path::{Path, PathBuf};

/// Why the controller refused a setting, an input, a call or a file.
#[derive(Debug, Clone, PartialEq)]
pub enum ControlError {
    /// A setting is out of range or unknown: names the setting and the offending value.
    InvalidSetting {
        setting: String,
        value: String,
        reason: String,
    },
    /// An observation is unusable (NaN or infinite).
    InvalidInput { input: &'static str, value: f64 },
    /// A Q-table file exists but cannot be used (corrupt, truncated, other format/version, other layout...).
    File { path: PathBuf, problem: String },
    /// The operating system refused a file operation (unwritable path, missing directory...).
    Io {
        path: PathBuf,
        operation: &'static str,
        error: String,
    },
    /// The methods were called in an order that makes no sense (e.g. `step` before `begin_episode`).
    Usage(String),
}

impl ControlError {
    pub(crate) fn setting(
        setting: &str,
        value: impl fmt::Display,
        reason: impl Into<String>,
    ) -> Self {
        ControlError::InvalidSetting {
            setting: setting.to_string(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    pub(crate) fn file(path: &Path, problem: impl Into<String>) -> Self {
        ControlError::File {
            path: path.to_path_buf(),
            problem: problem.into(),
        }
    }

    pub(crate) fn io(path: &Path, operation: &'static str, error: &std::io::Error) -> Self {
        ControlError::Io {
            path: path.to_path_buf(),
            operation,
            error: error.to_string(),
        }
    }
}

impl fmt::Display for ControlError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ControlError::InvalidSetting {
                setting,
                value,
                reason,
            } => write!(f, "invalid setting `{setting}` = {value:?}: {reason}"),
            ControlError::InvalidInput { input, value } => {
                write!(
                    f,
                    "invalid input `{input}` = {value}: must be a finite number"
                )
            }
            ControlError::File { path, problem } => {
                write!(f, "Q-table file `{}`: {problem}", path.display())
            }
            ControlError::Io {
                path,
                operation,
                error,
            } => write!(f, "cannot {operation} `{}`: {error}", path.display()),
            ControlError::Usage(msg) => f.write_str(msg),
        }
    }
}

impl std::error::Error for ControlError {}
