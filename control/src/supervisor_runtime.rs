//! The `supervisor` as a controller of runs: the file, the run plan and the outputs around
//! [`crate::supervisor::Supervisor`], with the same protocol as Q-learning's (one simulation run is one iteration).
//!
//! - `learning = Train`: `begin_episode` reads the file (if it exists, with the same settings; else the start's
//!   initial table) and plans the run of the next iteration ([`crate::supervisor::run_of`]); `finish_episode`
//!   applies the run's records and writes the file atomically. Every run of a training is an iteration (no greedy
//!   criterion run, no experience filter: every run updates the table), so a master evaluates the greedy policy
//!   itself with `learning = Off`.
//! - `learning = Off`: greedy on the file's table (the start's initial table without a file); never writes.
//!
//! The `reward` and `episode_return` outputs are the controller's configured reward of the step means (the same as
//! every other strategy reports, so returns compare between strategies); what the table learns from is the
//! supervisor's own priced cost ([`crate::supervisor`]).

use std::path::PathBuf;

use crate::aecms::AecmsParams;
use crate::controller::{LearningMode, Observation, RunKind};
use crate::ecms::PowertrainModel;
use crate::error::ControlError;
use crate::learning::WarmStart;
use crate::persist;
use crate::reward::RewardParams;
use crate::rng::SplitMix64;
use crate::supervisor::{run_of, MarginTable, Supervisor, SupervisorConfig, SupervisorRun};
use crate::supervisor_file::{self, SupervisorState};

/// What a finished run did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisorRunSummary {
    pub run: RunKind,
    /// The iteration the run was (0 when not learning).
    pub run_iteration: u64,
    pub steps: u64,
    pub episode_return: f64,
    /// The table was updated (every training run).
    pub updated: bool,
    pub iteration: u64,
    pub updates: u64,
    pub saved: bool,
}

/// The runtime of `strategy = supervisor`.
pub struct SupervisorRuntime {
    sup: Supervisor,
    state: SupervisorState,
    model: Box<dyn PowertrainModel + Send>,
    learning: LearningMode,
    path: Option<PathBuf>,
    sync: bool,
    output_reward: RewardParams,
    run: Option<(RunKind, SupervisorRun, u64)>,
    steps: u64,
    first: bool,
    last_reward: f64,
    episode_return: f64,
    last_updated: bool,
    em_torque_cmd: f64,
}

impl std::fmt::Debug for SupervisorRuntime {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SupervisorRuntime")
            .field("config", self.sup.config())
            .field("warm_start", &self.state.warm_start)
            .field("learning", &self.learning)
            .field("path", &self.path)
            .finish()
    }
}

/// Everything the runtime is built from.
pub struct SupervisorSettings {
    pub config: SupervisorConfig,
    pub law: AecmsParams,
    /// Efficiencies, LHV and step of the supervisor's priced cost (its factors are the law's at every step).
    pub priced: RewardParams,
    /// The reward the outputs report.
    pub output_reward: RewardParams,
    pub warm_start: WarmStart,
    pub learning: LearningMode,
    pub seed: u64,
    pub path: Option<PathBuf>,
    pub sync: bool,
    pub model: Box<dyn PowertrainModel + Send>,
}

impl SupervisorRuntime {
    pub fn new(s: SupervisorSettings) -> Result<Self, ControlError> {
        let state = SupervisorState::new(s.config.clone(), s.law.clone(), s.warm_start, s.seed);
        let sup = Supervisor::new(s.config, s.law, s.priced, state.table.clone())?;
        Ok(SupervisorRuntime {
            sup,
            state,
            model: s.model,
            learning: s.learning,
            path: s.path,
            sync: s.sync,
            output_reward: s.output_reward,
            run: None,
            steps: 0,
            first: true,
            last_reward: 0.0,
            episode_return: 0.0,
            last_updated: false,
            em_torque_cmd: 0.0,
        })
    }

    /// Start a run: read the file, plan the run. An unfinished previous run is discarded.
    pub fn begin_episode(&mut self) -> Result<RunKind, ControlError> {
        self.abort_episode();
        let train = self.learning == LearningMode::Train;
        if let Some(p) = &self.path {
            if train {
                persist::check_writable(p)?;
            }
            let st = &self.state;
            self.state = match supervisor_file::load_compatible(
                p,
                &st.config,
                &st.law,
                st.warm_start,
                st.seed,
            )? {
                Some(loaded) => loaded,
                None => {
                    SupervisorState::new(st.config.clone(), st.law.clone(), st.warm_start, st.seed)
                }
            };
            self.sup.set_table(self.state.table.clone())?;
        }
        let iteration = self.state.iteration + 1;
        let (kind, run) = if train {
            let run = run_of(&self.state.config, self.state.warm_start, iteration);
            let kind = if run == SupervisorRun::EcmsWarm {
                RunKind::EcmsWarmStart
            } else {
                RunKind::Exploration
            };
            (kind, run)
        } else {
            (RunKind::Evaluation, SupervisorRun::Greedy)
        };
        let rng = SplitMix64::for_run(self.state.seed, iteration);
        self.sup.begin(&*self.model, run, rng);
        self.run = Some((kind, run, if train { iteration } else { 0 }));
        Ok(kind)
    }

    /// Discard the run in progress.
    pub fn abort_episode(&mut self) {
        self.run = None;
        self.steps = 0;
        self.first = true;
        self.last_reward = 0.0;
        self.episode_return = 0.0;
    }

    fn observe(&mut self, obs: &Observation) {
        if !self.first {
            let r =
                self.output_reward
                    .reward_at(obs.fuel_rate, obs.battery_power, obs.vehicle_speed);
            self.last_reward = r;
            self.episode_return += r;
        }
        self.first = false;
    }

    /// One communication point: the command for the coming step. Never allocates within a shipped cycle's length.
    #[inline]
    pub fn step(&mut self, obs: &Observation) -> Result<f64, ControlError> {
        if self.run.is_none() {
            return Err(ControlError::Usage(
                "step() called outside an episode: call begin_episode() first".to_string(),
            ));
        }
        self.observe(obs);
        let cmd = self.sup.step(
            &*self.model,
            obs.vehicle_speed,
            obs.torque_demand,
            obs.soc,
            obs.fuel_rate,
            obs.battery_power,
        );
        self.steps += 1;
        self.em_torque_cmd = cmd;
        Ok(cmd)
    }

    /// End of the run: the final observation closes the last decision; training applies the records and saves the
    /// file (if saving fails, the table stays what the file holds and the error is returned).
    pub fn finish_episode(
        &mut self,
        final_obs: &Observation,
    ) -> Result<SupervisorRunSummary, ControlError> {
        let Some((kind, run, iteration)) = self.run.take() else {
            return Err(ControlError::Usage(
                "finish_episode() called outside an episode: call begin_episode() first"
                    .to_string(),
            ));
        };
        self.observe(final_obs);
        self.first = true;
        self.sup
            .finish(final_obs.fuel_rate, final_obs.battery_power);
        let mut summary = SupervisorRunSummary {
            run: kind,
            run_iteration: iteration,
            steps: self.steps,
            episode_return: self.episode_return,
            updated: false,
            iteration: self.state.iteration,
            updates: self.state.updates,
            saved: false,
        };
        self.last_updated = false;
        if self.learning == LearningMode::Off || run == SupervisorRun::Greedy {
            return Ok(summary);
        }
        let before: MarginTable = self.sup.table().clone();
        let n = self.sup.learn();
        let mut next = self.state.clone();
        next.table = self.sup.table().clone();
        next.iteration += 1;
        next.updates += n;
        if let Some(p) = &self.path {
            if let Err(e) = supervisor_file::save(p, &next, self.sync) {
                self.sup.set_table(before)?;
                return Err(e);
            }
            summary.saved = true;
        }
        self.state = next;
        self.last_updated = true;
        summary.updated = true;
        summary.iteration = self.state.iteration;
        summary.updates = self.state.updates;
        Ok(summary)
    }

    pub fn run_kind(&self) -> Option<RunKind> {
        self.run.map(|r| r.0)
    }

    /// The iteration of the run in progress (0: none, or not learning).
    pub fn run_iteration(&self) -> u64 {
        self.run.map_or(0, |r| r.2)
    }

    pub fn iteration(&self) -> u64 {
        self.state.iteration
    }

    pub fn updates(&self) -> u64 {
        self.state.updates
    }

    pub fn last_reward(&self) -> f64 {
        self.last_reward
    }

    pub fn episode_return(&self) -> f64 {
        self.episode_return
    }

    pub fn last_update_accepted(&self) -> bool {
        self.last_updated
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    pub fn em_torque_cmd(&self) -> f64 {
        self.em_torque_cmd
    }

    /// The law's factor of the last step.
    pub fn equivalence_factor(&self) -> f64 {
        self.sup.factor()
    }

    /// The learned state as of the last `begin_episode` / `finish_episode`.
    pub fn state(&self) -> &SupervisorState {
        &self.state
    }
}
