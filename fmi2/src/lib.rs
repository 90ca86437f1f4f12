//! The FMI 2.0 (and, in [`fmi3`], FMI 3.0) Co-Simulation export layer shared by every FMU of hevsim, in the manner of the FMI Reference FMUs:
//! one generic layer (entry points, state machine, argument checks, logging, FMU state) and, per model, a table of
//! variables plus an implementation of [`Model`] holding plain behaviour.
//!
//! A model crate is a `cdylib` that implements [`Model`] and calls [`export_fmu!`] once.

pub mod entry;
mod export;
mod export3;
pub mod fmi3;
pub mod logger;
pub mod model;
mod resource_uri;
pub mod units;
pub mod variables;
pub mod xml;

/// The FMI 2.0 C types, shared with the importer.
pub use hevsim_fmi2_types as ffi;
pub use logger::{Logger, LOG_CATEGORIES};
pub use model::{InstantiateContext, Model, StepError};
pub use variables::{
    Capabilities, Causality, ModelDescription, SetPhase, Start, Var, VarType, Variability,
};
