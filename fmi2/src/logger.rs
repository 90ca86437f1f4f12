//! Messages to the importer through its `fmi2CallbackLogger` (FMI 2.0) or `fmi3LogMessageCallback` (FMI 3.0),
//! filtered by log category.

use crate::ffi::*;
use std::ffi::CString;

/// The log categories every FMU of the project declares (modelDescription `<LogCategories>`).
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    ("logEvents", "Lifecycle and learning events"),
    ("logStatusWarning", "Calls that returned fmi2Warning"),
    ("logStatusDiscard", "Calls that returned fmi2Discard"),
    (
        "logStatusError",
        "Calls that returned fmi2Error (always logged)",
    ),
    (
        "logStatusFatal",
        "Calls that returned fmi2Fatal (always logged)",
    ),
    ("logAll", "All of the above"),
];

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Category {
    Events,
    Warning,
    Discard,
    Error,
    Fatal,
}

impl Category {
    fn name(self) -> &'static [u8] {
        match self {
            Category::Events => b"logEvents\0",
            Category::Warning => b"logStatusWarning\0",
            Category::Discard => b"logStatusDiscard\0",
            Category::Error => b"logStatusError\0",
            Category::Fatal => b"logStatusFatal\0",
        }
    }
    fn status(self) -> fmi2Status {
        match self {
            Category::Events => fmi2OK,
            Category::Warning => fmi2Warning,
            Category::Discard => fmi2Discard,
            Category::Error => fmi2Error,
            Category::Fatal => fmi2Fatal,
        }
    }
    fn index(self) -> usize {
        self as usize
    }
}

/// The importer's callback, of either standard.
#[derive(Clone, Copy)]
enum Sink {
    Fmi2(fmi2CallbackLogger),
    Fmi3(hevsim_fmi3_types::fmi3LogMessageCallback),
}

/// The importer's logger plus the instance name and the categories switched on by fmi2SetDebugLogging.
pub struct Logger {
    callback: Sink,
    env: fmi2ComponentEnvironment,
    instance_name: CString,
    enabled: [bool; 5],
}

// The environment pointer is owned by the importer, which promises it is usable from the thread that calls the FMU.
unsafe impl Send for Logger {}

impl Logger {
    pub fn new(
        callback: fmi2CallbackLogger,
        env: fmi2ComponentEnvironment,
        instance_name: &str,
        on: bool,
    ) -> Logger {
        Logger::with_sink(Sink::Fmi2(callback), env, instance_name, on)
    }

    /// A logger that reports through an FMI 3.0 `fmi3LogMessageCallback` (which has no instance name argument).
    pub fn new_fmi3(
        callback: hevsim_fmi3_types::fmi3LogMessageCallback,
        env: hevsim_fmi3_types::fmi3InstanceEnvironment,
        instance_name: &str,
        on: bool,
    ) -> Logger {
        Logger::with_sink(Sink::Fmi3(callback), env, instance_name, on)
    }

    fn with_sink(
        callback: Sink,
        env: *mut std::ffi::c_void,
        instance_name: &str,
        on: bool,
    ) -> Logger {
        let mut l = Logger {
            callback,
            env,
            instance_name: CString::new(instance_name.replace('\0', "")).unwrap_or_default(),
            enabled: [false; 5],
        };
        l.set_all(on);
        l
    }

    /// Errors and fatal errors are always reported: they are the only way the importer learns why a call failed.
    pub fn set_all(&mut self, on: bool) {
        self.enabled = [on, on, on, true, true];
    }

    /// Switches one category named by the importer; `false` if the name is unknown.
    pub fn set_category(&mut self, name: &str, on: bool) -> bool {
        let cats = [
            ("logEvents", Category::Events),
            ("logStatusWarning", Category::Warning),
            ("logStatusDiscard", Category::Discard),
            ("logStatusError", Category::Error),
            ("logStatusFatal", Category::Fatal),
        ];
        if name == "logAll" {
            self.set_all(on);
            return true;
        }
        match cats.iter().find(|(n, _)| *n == name) {
            Some((_, c)) => {
                self.enabled[c.index()] = on || matches!(c, Category::Error | Category::Fatal);
                true
            }
            None => false,
        }
    }

    pub fn log(&self, cat: Category, msg: &str) {
        if !self.enabled[cat.index()] {
            return;
        }
        let cb = match self.callback {
            Sink::Fmi2(Some(cb)) => cb,
            Sink::Fmi3(Some(cb)) => {
                // FMI 3.0 passes the message as plain text, not as a printf format.
                let text = CString::new(msg.replace('\0', "")).unwrap_or_default();
                unsafe {
                    cb(
                        self.env,
                        cat.status(),
                        cat.name().as_ptr() as hevsim_fmi3_types::fmi3String,
                        text.as_ptr(),
                    )
                };
                return;
            }
            _ => return,
        };
        // The message is passed as the printf format with '%' doubled: a printf-style logger prints it verbatim, and
        // so does a logger that ignores the variadic arguments (as most Python importers do).
        let text = CString::new(msg.replace('\0', "").replace('%', "%%")).unwrap_or_default();
        unsafe {
            cb(
                self.env,
                self.instance_name.as_ptr(),
                cat.status(),
                cat.name().as_ptr() as fmi2String,
                text.as_ptr(),
            )
        }
    }

    pub fn event(&self, msg: &str) {
        self.log(Category::Events, msg)
    }
    pub fn warning(&self, msg: &str) {
        self.log(Category::Warning, msg)
    }
    pub fn error(&self, msg: &str) {
        self.log(Category::Error, msg)
    }
}
