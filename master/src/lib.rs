//! `hevsim`: the co-simulation master of the hevsim toolkit.
//!
//! The master treats every FMU, ours or a third party's, the same way: it opens the `.fmu` archive, parses
//! `modelDescription.xml`, loads `binaries/<platform>/<modelIdentifier>.so` through the FMI 2.0 or 3.0 C interface and
//! drives instances of it. Nothing here links the FMUs' Rust code to simulate: see [`fmi`]. (The physics and
//! control crates are linked for drive cycles, unit conversions and the no-FMI floor of [`mod@bench`] only.)
//!
//! - [`fmi`]: FMU import, the `hevsim-fmi-import` crate re-exported under this name.
//! - [`system`]: plant + controller + drive-cycle reference, connected by name, stepped at 1 s.
//! - [`training`]: the paper's learning loop over runs, seeds in parallel, checkpoints and resume.
//! - [`commands`]: `simulate`, `train`, `evaluate`, `optimal`, `bench` (the CLI in `main.rs` only parses flags).
//! - [`reproduce`]: the paper's experiments end to end, with the report.
//! - [`mod@sweep`]: trainings and evaluations over settings x seeds x cycles, locally or on a Ray cluster.

pub mod bench;
pub mod commands;
pub mod error;
pub mod paths;
pub mod progress_bar;
pub mod reproduce;
pub mod sweep;
pub mod system;
pub mod training;

pub use error::{Error, Result};
pub use fmi::{
    Causality, ExtractLimits, FmiError, Fmu, FmuInstance, FmuState, ImportError, InstanceOptions,
    LoadOptions, LogMessage, LogSink, ParsedModelDescription, ScalarType, ScalarVariable, Status,
    StatusKind, Variability,
};
/// FMU import: the master's only way to run a model.
pub use hevsim_fmi_import as fmi;
