//! `hevsim`: the co-simulation master of the hevsim toolkit.
//!
//! The master treats every FMU, ours or a third party's, the same way: it opens the `.fmu` archive, parses
//! `modelDescription.xml`, loads `binaries/<platform>/<modelIdentifier>.so` through the FMI 2.0 C interface and
//! drives instances of it. Nothing here links the FMUs' Rust code: see [`fmi`].

pub mod fmi;

pub use fmi::{
    Causality, ExtractLimits, FmiError, Fmu, FmuInstance, FmuState, ImportError, InstanceOptions,
    LoadOptions, LogMessage, LogSink, ModelDescription, ScalarType, ScalarVariable, Status,
    StatusKind, Variability,
};
