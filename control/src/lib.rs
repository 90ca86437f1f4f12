//! hevsim-control: supervisory control of the parallel HEV of Xu et al. (warm-start Q-learning, paper Section III and
//! Table 2), the ECMS baseline, the heuristic warm start, and the Q-table file. Plain Rust, no FMI: the FMU crate
//! `fmu-controller` wraps [`Controller`].
//!
//! - [`config`]: the learning configurations ([`QConfig`], the named presets `paper` and `learning`) and the state
//!   discretisation.
//! - [`qtable`]: Q values, greedy / epsilon-greedy selection with its tie-break, the Q update, the heuristic table.
//! - [`reward`]: equivalent fuel rate and reward (eqs. 26-28).
//! - [`ecms`]: ECMS over a candidate set through the [`PowertrainModel`] trait.
//! - [`aecms`]: adaptive ECMS (equivalence factor with SOC feedback) over the same chooser.
//! - [`pecms`]: predictive adaptive ECMS: adaptive ECMS at a causal one-step prediction of speed and demand.
//! - [`learning`]: the Table 2 protocol as a state machine over runs.
//! - [`controller`]: the runtime object ([`Controller`]), the shell around one strategy, with its step semantics.
//! - [`strategy`]: the [`Strategy`] trait, one module per strategy, and the registry of their names.
//! - [`closed_loop`]: the controller and our plant in one process, without FMI.
//! - [`supervisor`]: adaptive ECMS by a search with a learned EM margin, and [`plant_estimate`]: its learned
//!   correction of the model on a plant the model does not describe.
//! - [`persist`]: the Q-table file format, atomic writes, checked loads.
//! - [`plant_record`]: the plant a learned file was learned on ([`PlantRecord`]), stored in every learned file.
//! - [`rng`]: the deterministic random generator.

pub mod aecms;
pub mod closed_loop;
pub mod config;
pub mod controller;
pub mod ecms;
pub mod engine_search;
pub mod error;
pub mod learning;
pub mod pecms;
pub mod persist;
pub mod plant_estimate;
pub mod plant_model;
pub mod plant_record;
pub mod qtable;
pub mod reward;
pub mod rng;
pub mod strategy;
pub mod supervisor;
pub mod supervisor_file;

pub use aecms::{AdaptiveEcms, AecmsParams};
pub use config::{AlphaSchedule, EcmsWarm, ExperienceFilter, QConfig, StateSpace, MPH_TO_MPS};
pub use controller::{
    Controller, EpisodeSummary, LearningMode, Observation, RunKind, Settings, Status,
};
pub use ecms::{Candidate, Ecms, PowertrainModel, Probe};
pub use error::ControlError;
pub use learning::{Episode, LearningState, NextRun, Policy, RunPlan, WarmStart};
pub use pecms::{DemandPredictor, PecmsParams, Prediction, PredictiveEcms};
pub use plant_record::PlantRecord;
pub use qtable::{QTable, Transition};
pub use reward::RewardParams;
pub use rng::SplitMix64;
pub use strategy::{
    Action, Constructor, RunOutcome, Strategy, StrategyEntry, StrategyInputs, StrategyKind,
    REGISTRY,
};
