//! What every supervisory strategy implements ([`Strategy`]), the names users set ([`StrategyKind`]) and the one
//! registry that maps a name to its constructor ([`REGISTRY`]).
//!
//! The [`Controller`](crate::Controller) is the shell around one strategy: it validates the observations, computes
//! the discrete state and the reward of each closed transition (the same for every strategy, so that returns are
//! comparable), keeps the episode's counters, and asks the strategy for the EM torque command.
//!
//! # Adding a strategy
//!
//! 1. A module under `strategy/` with a type implementing [`Strategy`] and a constructor
//!    `fn(StrategyInputs) -> Result<Box<dyn Strategy + Send>, ControlError>`.
//! 2. A variant of [`StrategyKind`] and one [`StrategyEntry`] line in [`REGISTRY`] (name, run kinds, constructor);
//!    a new run kind is one variant and one code in [`RunKind`]'s table.
//! 3. Its parameters in the controller's variable table (`modelDescription/src/controller.rs`) and their reading
//!    into [`Settings`](crate::Settings) in `fmu-controller`.
//!
//! A strategy built outside this crate (a test, an experiment) needs no registration:
//! [`Controller::with_strategy`](crate::Controller::with_strategy) takes it boxed.

mod ecms_family;
mod q_learning;
mod supervisor;

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use crate::aecms::AecmsParams;
use crate::config::QConfig;
use crate::controller::{LearningMode, Observation, RunKind};
use crate::ecms::PowertrainModel;
use crate::error::ControlError;
use crate::learning::{LearningState, WarmStart};
use crate::pecms::{PecmsParams, Prediction};
use crate::plant_record::PlantRecord;
use crate::qtable::Transition;
use crate::supervisor::SupervisorConfig;

pub use ecms_family::{
    AdaptiveEcmsStrategy, Chooser, EcmsStrategy, ModelBased, PredictiveEcmsStrategy,
};
pub use q_learning::QLearningStrategy;
pub use supervisor::SupervisorStrategy;

/// The action a strategy chose for the coming step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Action {
    /// Index of the action in the strategy's candidate set (the Q table's action for Q-learning; the grid torque
    /// nearest the command for the fine-grid strategies, informative only).
    pub index: u32,
    /// The EM torque command \[N.m\].
    pub torque_nm: f64,
}

/// How a learning run ended, for the episode summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RunOutcome {
    /// The Table 2 iteration the run belonged to (0 when not learning).
    pub run_iteration: u64,
    /// Whether the run was one the strategy learns from (its end ran an experience evaluation).
    pub evaluated: bool,
    /// Exploration accepted: Q was updated.
    pub accepted: bool,
    /// The run completed its iteration.
    pub iteration_completed: bool,
    /// The strategy's file was written.
    pub saved: bool,
}

/// A supervisory strategy behind the [`Controller`](crate::Controller) shell. One `begin_episode`, then per
/// communication point `record` (when a transition closes) and `act`, then `finish_episode` or `abort_episode`.
///
/// `act` and `record` are the hot path: they must not allocate (beyond a strategy's own preallocated buffers) and
/// reject nothing; the shell has validated the observation and computed the state.
pub trait Strategy {
    /// Start a run; returns its kind. An unfinished previous run has been aborted already.
    fn begin_episode(&mut self) -> Result<RunKind, ControlError>;

    /// The action for the coming step, from the observation and its discrete state.
    fn act(&mut self, obs: &Observation, state: u32) -> Action;

    /// The previous step's transition, closed with its reward (called before `act`, from the second step on, and
    /// once more in `finish_episode` with the final observation's state).
    fn record(&mut self, transition: Transition);

    /// End of the run: learn from it (and save) if the strategy learns. Called after the last `record`.
    fn finish_episode(&mut self) -> Result<RunOutcome, ControlError>;

    /// Discard the run in progress without learning from it.
    fn abort_episode(&mut self);

    /// The Table 2 iteration the run in progress belongs to (0 when not learning or between runs).
    fn run_iteration(&self) -> u64 {
        0
    }

    /// The transitions recorded in the run so far (none for strategies that do not learn).
    fn transitions(&self) -> &[Transition] {
        &[]
    }

    /// The learning state, for strategies that learn.
    fn learning_state(&self) -> Option<&LearningState> {
        None
    }

    /// The equivalence factor of the last step, for strategies that adapt one.
    fn equivalence_factor(&self) -> Option<f64> {
        None
    }

    /// The prediction of the last step, for strategies that predict.
    fn prediction(&self) -> Option<Prediction> {
        None
    }

    /// (completed iterations, updates) of a strategy that learns without a [`LearningState`] (its own file);
    /// `None`: the shell reports those of [`Self::learning_state`].
    fn progress(&self) -> Option<(u64, u64)> {
        None
    }

    /// The run's final observation, before [`Self::finish_episode`], for a strategy that prices its decisions from
    /// the step means itself.
    fn observe_final(&mut self, _obs: &Observation) {}
}

/// Everything a strategy's constructor may use: the [`Settings`](crate::Settings) without the strategy's name,
/// already validated by the shell, and the fine ECMS grid built from them.
pub struct StrategyInputs {
    pub warm_start: WarmStart,
    pub learning: LearningMode,
    pub config: QConfig,
    pub seed: u64,
    pub qtable_path: Option<PathBuf>,
    pub qtable_sync: bool,
    /// The fine grid of the ECMS strategies \[N.m\] (over the action span, at the settings' step).
    pub grid: Vec<f64>,
    pub ecms_electric_candidate: bool,
    pub episode_capacity: usize,
    pub model: Option<Box<dyn PowertrainModel + Send>>,
    pub aecms: AecmsParams,
    pub pecms: PecmsParams,
    pub supervisor: SupervisorConfig,
    /// The plant the controller runs with, for the learned file (`None`: unknown).
    pub plant: Option<PlantRecord>,
}

/// Builds a strategy from its inputs.
pub type Constructor = fn(StrategyInputs) -> Result<Box<dyn Strategy + Send>, ControlError>;

/// One registered strategy.
pub struct StrategyEntry {
    pub kind: StrategyKind,
    /// The name users set (the FMU's `strategy` parameter).
    pub name: &'static str,
    /// The run kinds its runs can have.
    pub run_kinds: &'static [RunKind],
    /// Whether every run needs a powertrain model ([`Settings::model`](crate::Settings::model)).
    pub needs_model: bool,
    pub build: Constructor,
}

impl StrategyEntry {
    /// Whether the strategy learns (trains): some of its run kinds learn.
    pub fn learns(&self) -> bool {
        self.run_kinds.iter().any(|k| k.is_learning())
    }
}

/// Every strategy, in [`StrategyKind`] order.
pub const REGISTRY: [StrategyEntry; 5] = [
    StrategyEntry {
        kind: StrategyKind::QLearning,
        name: "qlearning",
        run_kinds: &[
            RunKind::Exploration,
            RunKind::Greedy,
            RunKind::EcmsWarmStart,
            RunKind::Evaluation,
        ],
        needs_model: false,
        build: QLearningStrategy::build,
    },
    StrategyEntry {
        kind: StrategyKind::Ecms,
        name: "ecms",
        run_kinds: &[RunKind::Ecms],
        needs_model: true,
        build: EcmsStrategy::build,
    },
    StrategyEntry {
        kind: StrategyKind::Aecms,
        name: "aecms",
        run_kinds: &[RunKind::Aecms],
        needs_model: true,
        build: AdaptiveEcmsStrategy::build,
    },
    StrategyEntry {
        kind: StrategyKind::Pecms,
        name: "pecms",
        run_kinds: &[RunKind::Pecms],
        needs_model: true,
        build: PredictiveEcmsStrategy::build,
    },
    StrategyEntry {
        kind: StrategyKind::Supervisor,
        name: "supervisor",
        run_kinds: &[
            RunKind::SupervisorExploration,
            RunKind::SupervisorWarmStart,
            RunKind::SupervisorEvaluation,
        ],
        needs_model: true,
        build: SupervisorStrategy::build,
    },
];

/// Which supervisory strategy runs: the name users set. Its name, run kinds and constructor are its
/// [`REGISTRY`] entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StrategyKind {
    /// Warm-start Q-learning (paper Table 2).
    QLearning,
    /// The ECMS baseline on the fine grid.
    Ecms,
    /// Adaptive ECMS (SOC feedback on the equivalence factor) on the fine grid.
    Aecms,
    /// Predictive adaptive ECMS: adaptive ECMS at the predicted speed and demand of the coming step.
    Pecms,
    /// Adaptive ECMS with a learned EM margin on its electric steps ([`crate::supervisor`]).
    Supervisor,
}

impl StrategyKind {
    /// Every strategy, in registry order.
    pub const ALL: [StrategyKind; 5] = [
        StrategyKind::QLearning,
        StrategyKind::Ecms,
        StrategyKind::Aecms,
        StrategyKind::Pecms,
        StrategyKind::Supervisor,
    ];

    /// Its registry entry.
    pub fn entry(self) -> &'static StrategyEntry {
        &REGISTRY[self as usize]
    }

    pub fn as_str(self) -> &'static str {
        self.entry().name
    }

    /// Whether the strategy needs a powertrain model ([`Settings::model`](crate::Settings::model)) in every run.
    pub fn needs_model(self) -> bool {
        self.entry().needs_model
    }
}

impl fmt::Display for StrategyKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for StrategyKind {
    type Err = ControlError;
    fn from_str(s: &str) -> Result<Self, ControlError> {
        if let Some(e) = REGISTRY.iter().find(|e| e.name == s) {
            return Ok(e.kind);
        }
        let names: Vec<String> = REGISTRY.iter().map(|e| format!("\"{}\"", e.name)).collect();
        let (last, rest) = names.split_last().expect("the registry is not empty");
        Err(ControlError::setting(
            "strategy",
            s,
            format!("expected {} or {last}", rest.join(", ")),
        ))
    }
}

/// Index of the grid torque nearest `t` (the fine-grid strategies record no transitions; the index is informative).
pub(crate) fn nearest_index(torques: &[f64], t: f64) -> u32 {
    let mut best = 0;
    for (i, &x) in torques.iter().enumerate() {
        if (x - t).abs() < (torques[best] - t).abs() {
            best = i;
        }
    }
    best as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn registry_is_in_kind_order_and_names_are_unique() {
        for (i, k) in StrategyKind::ALL.into_iter().enumerate() {
            assert_eq!(REGISTRY[i].kind, k);
            assert_eq!(k.as_str().parse::<StrategyKind>().unwrap(), k);
        }
        let mut names: Vec<&str> = REGISTRY.iter().map(|e| e.name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), REGISTRY.len());
        let err = "dqn".parse::<StrategyKind>().unwrap_err().to_string();
        assert!(
            err.contains("\"qlearning\", \"ecms\", \"aecms\", \"pecms\" or \"supervisor\""),
            "{err}"
        );
    }

    #[test]
    fn every_run_kind_belongs_to_one_strategy() {
        for k in RunKind::ALL {
            let owners = REGISTRY.iter().filter(|e| e.run_kinds.contains(&k)).count();
            assert_eq!(owners, 1, "{k}");
        }
    }
}
