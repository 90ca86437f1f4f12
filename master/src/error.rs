//! The master's error: one message for the user, built so that it names the file, variable, row or value at fault
//! (the import layer's and the cycle reader's errors already do; the master adds what it was doing).

use std::fmt;

/// A user-facing error message.
#[derive(Debug, Clone, PartialEq)]
pub struct Error(String);

pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub fn new(msg: impl Into<String>) -> Error {
        Error(msg.into())
    }

    /// Prefix the message with what was being done.
    pub fn context(self, what: impl fmt::Display) -> Error {
        Error(format!("{what}: {}", self.0))
    }

    pub fn message(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Error {}

macro_rules! from_display {
    ($($t:ty),*) => {$(
        impl From<$t> for Error {
            fn from(e: $t) -> Error {
                Error(e.to_string())
            }
        }
    )*};
}

from_display!(
    crate::fmi::ImportError,
    crate::fmi::FmiError,
    crate::fmi::ConnectionError,
    hevsim_powertrain::CycleError
);

/// `Err(Error)` from a format string.
#[macro_export]
macro_rules! bail {
    ($($arg:tt)*) => {
        return Err($crate::error::Error::new(format!($($arg)*)))
    };
}

/// Attach a path to an I/O error.
pub fn io_error(path: &std::path::Path, action: &str, e: std::io::Error) -> Error {
    Error(format!("{}: {action}: {e}", path.display()))
}
