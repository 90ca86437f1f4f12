//! Warm-start Q-learning: the Table 2 protocol of [`crate::learning`] over runs, its warm starts, and the Q-table
//! file of [`crate::persist`].
//!
//! - `learning = Train`: with a `qtable_path`, `begin_episode` reads the file (if it exists; else the warm start's
//!   initial state), so one run per process is enough, and `finish_episode` writes it atomically. Without a path
//!   the learning state lives in the strategy only (several episodes on one instance).
//! - `learning = Off`: greedy on the loaded table; the file is never written. A missing file means the warm start's
//!   initial table.
//!
//! In the ECMS-driven run of an ECMS warm start with [`EcmsWarm::ModelAllActions`], each step also records, for
//! every action ECMS's rules consider ([`Ecms::considered`]), the target `r_model / (1 - gamma)`, `r_model` the
//! reward of the model's fuel rate and battery power for that action at the observation's speed (the model has no
//! next speed).

use std::path::PathBuf;

use super::{Action, RunOutcome, Strategy, StrategyInputs};
use crate::config::{EcmsWarm, QConfig};
use crate::controller::{LearningMode, Observation, RunKind};
use crate::ecms::{Candidate, Ecms, PowertrainModel};
use crate::error::ControlError;
use crate::learning::{Episode, LearningState, NextRun, Policy, RunPlan, WarmStart};
use crate::persist;
use crate::plant_record::PlantRecord;
use crate::qtable::{GreedyCache, Transition};
use crate::rng::SplitMix64;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Run {
    /// Epsilon-greedy on Q (0 = greedy); `plan` is set for Table 2 runs.
    Q { epsilon: f64, plan: Option<RunPlan> },
    /// ECMS on the action set, as a Table 2 run.
    EcmsActions { plan: RunPlan },
}

impl Run {
    fn plan(self) -> Option<RunPlan> {
        match self {
            Run::Q { plan, .. } => plan,
            Run::EcmsActions { plan } => Some(plan),
        }
    }
}

/// The Q-learning strategy.
pub struct QLearningStrategy {
    warm_start: WarmStart,
    learning_mode: LearningMode,
    config: QConfig,
    seed: u64,
    qtable_path: Option<PathBuf>,
    qtable_sync: bool,
    model: Option<Box<dyn PowertrainModel + Send>>,
    /// The plant this controller runs with, written into the file.
    plant: Option<PlantRecord>,
    learning: LearningState,
    ecms_actions: Ecms,
    episode: Episode,
    /// One slot per action: the candidates of the ECMS model warm start at the current step.
    considered: Vec<Option<Candidate>>,
    rng: SplitMix64,
    /// Greedy actions of `learning.q` for the run in progress (cleared when a run starts).
    greedy: GreedyCache,
    run: Option<Run>,
}

impl QLearningStrategy {
    /// Checks what only Q-learning needs (a model for the ECMS warm start, gamma < 1 for its model targets).
    pub fn build(inputs: StrategyInputs) -> Result<Box<dyn Strategy + Send>, ControlError> {
        Ok(Box::new(QLearningStrategy::new(inputs)?))
    }

    pub fn new(inputs: StrategyInputs) -> Result<Self, ControlError> {
        let StrategyInputs {
            warm_start,
            learning,
            config,
            seed,
            qtable_path,
            qtable_sync,
            episode_capacity,
            model,
            plant,
            ..
        } = inputs;
        let ecms_run = learning == LearningMode::Train && warm_start == WarmStart::Ecms;
        if model.is_none() && ecms_run {
            return Err(ControlError::setting(
                "warm_start",
                "ecms",
                "needs a powertrain model (Settings::model) for the ECMS-driven first iteration",
            ));
        }
        let mut episode = Episode::with_capacity(episode_capacity);
        let model_targets = ecms_run && config.ecms_warm == EcmsWarm::ModelAllActions;
        if model_targets {
            if config.gamma >= 1.0 {
                return Err(ControlError::setting(
                    "gamma",
                    config.gamma,
                    "the ECMS warm start with ecms_warm = model_all_actions needs gamma < 1 (its targets are r / (1 - gamma))",
                ));
            }
            episode.reserve_model_targets(config.n_states(), config.n_actions());
        }
        let considered = if model_targets {
            vec![None; config.n_actions()]
        } else {
            Vec::new()
        };
        Ok(QLearningStrategy {
            warm_start,
            learning_mode: learning,
            ecms_actions: Ecms::new(config.actions_nm.clone(), config.reward.clone()),
            learning: LearningState::new(config.clone(), warm_start, seed),
            config,
            seed,
            qtable_path,
            qtable_sync,
            model,
            plant,
            episode,
            considered,
            rng: SplitMix64::new(seed),
            greedy: GreedyCache::default(),
            run: None,
        })
    }

    /// The ECMS warm start's run: ECMS on the action set (and, with model targets, every considered action's
    /// model reward as a discounted forever).
    #[inline]
    fn act_ecms(&mut self, obs: &Observation, s: usize) -> Action {
        let Some(m) = &self.model else {
            let a = self.config.default_action;
            return Action {
                index: a as u32,
                torque_nm: self.config.actions_nm[a],
            };
        };
        let a = self
            .ecms_actions
            .choose(&**m, obs.vehicle_speed, obs.torque_demand, obs.soc);
        if !self.considered.is_empty() {
            self.ecms_actions.considered(
                &**m,
                obs.vehicle_speed,
                obs.torque_demand,
                obs.soc,
                &mut self.considered,
            );
            let r = &self.config.reward;
            let gamma = self.config.gamma;
            for (b, c) in self.considered.iter().enumerate() {
                if let Some(c) = c {
                    let rm = r.reward_at(c.fuel_rate_gps, c.battery_power_w, obs.vehicle_speed);
                    self.episode.add_model_target(s, b, rm / (1.0 - gamma));
                }
            }
        }
        Action {
            index: a as u32,
            torque_nm: self.ecms_actions.torques()[a],
        }
    }
}

impl Strategy for QLearningStrategy {
    fn begin_episode(&mut self) -> Result<RunKind, ControlError> {
        let train = self.learning_mode == LearningMode::Train;
        if let Some(p) = &self.qtable_path {
            if train {
                persist::check_writable(p)?;
            }
            self.learning =
                match persist::load_compatible(p, &self.config, self.warm_start, self.seed, train)?
                {
                    Some(st) => st,
                    None => LearningState::new(self.config.clone(), self.warm_start, self.seed),
                };
            if train {
                if let (Some(file), Some(ours)) = (&self.learning.plant, &self.plant) {
                    if let Some(why) = file.continuation_conflict(ours) {
                        return Err(ControlError::file(p, why));
                    }
                }
            }
        }
        let (run, kind) = if train {
            let plan = self.learning.plan();
            self.rng = plan.rng(self.seed);
            let kind = match plan.kind {
                NextRun::Exploration => RunKind::Exploration,
                NextRun::Greedy => RunKind::Greedy,
            };
            match plan.policy {
                Policy::EpsilonGreedy { epsilon } => (
                    Run::Q {
                        epsilon,
                        plan: Some(plan),
                    },
                    kind,
                ),
                Policy::Ecms => {
                    let m = self.model.as_ref().ok_or_else(|| {
                        ControlError::setting("warm_start", "ecms", "needs a powertrain model")
                    })?;
                    self.ecms_actions.reset(&**m);
                    (Run::EcmsActions { plan }, RunKind::EcmsWarmStart)
                }
            }
        } else {
            (
                Run::Q {
                    epsilon: 0.0,
                    plan: None,
                },
                RunKind::Evaluation,
            )
        };
        self.greedy.clear(self.learning.q.n_states());
        self.run = Some(run);
        Ok(kind)
    }

    #[inline]
    fn act(&mut self, obs: &Observation, state: u32) -> Action {
        let s = state as usize;
        let epsilon = match self.run {
            Some(Run::EcmsActions { .. }) => return self.act_ecms(obs, s),
            Some(Run::Q { epsilon, .. }) => epsilon,
            None => 0.0,
        };
        let q = &self.learning.q;
        let d = self.learning.config.default_action;
        let a = q
            .explore(epsilon, &mut self.rng)
            .unwrap_or_else(|| self.greedy.greedy(q, s, d));
        Action {
            index: a as u32,
            torque_nm: self.learning.config.actions_nm[a],
        }
    }

    #[inline]
    fn record(&mut self, transition: Transition) {
        if self.run.and_then(Run::plan).is_some() {
            self.episode.push(transition);
        }
    }

    fn finish_episode(&mut self) -> Result<RunOutcome, ControlError> {
        let plan = self.run.take().and_then(Run::plan);
        let Some(plan) = plan else {
            return Ok(RunOutcome::default());
        };
        let backup = self.qtable_path.as_ref().map(|_| self.learning.clone());
        let ev = self.learning.finish_run(&plan, &self.episode)?;
        if self.plant.is_some() {
            self.learning.plant.clone_from(&self.plant);
        }
        let mut outcome = RunOutcome {
            run_iteration: plan.iteration,
            evaluated: true,
            ..RunOutcome::default()
        };
        if let Some(p) = &self.qtable_path {
            if let Err(e) = persist::save_with(p, &self.learning, self.qtable_sync) {
                if let Some(b) = backup {
                    self.learning = b;
                }
                return Err(e);
            }
            outcome.saved = true;
        }
        outcome.accepted = ev.accepted;
        outcome.iteration_completed = ev.iteration_completed;
        Ok(outcome)
    }

    fn abort_episode(&mut self) {
        self.run = None;
        self.episode.clear();
    }

    fn run_iteration(&self) -> u64 {
        self.run.and_then(Run::plan).map_or(0, |p| p.iteration)
    }

    fn transitions(&self) -> &[Transition] {
        self.episode.transitions()
    }

    fn learning_state(&self) -> Option<&LearningState> {
        Some(&self.learning)
    }
}
