//! `strategy = supervisor` behind the controller shell: the file, the run plan and the runs of
//! [`crate::supervisor::Supervisor`], with the same protocol as Q-learning's (one simulation run is one
//! iteration).
//!
//! - `learning = Train`: `begin_episode` reads the file (`qtable_path`; if it exists, learned with the same
//!   settings; else the start's initial table) and plans the run of the next iteration
//!   ([`crate::supervisor::run_of`]); `finish_episode` applies the run's records and writes the file atomically.
//!   Every training run completes an iteration and updates the table (no greedy criterion run, no experience
//!   filter), so a master evaluates the greedy policy itself with `learning = Off`.
//! - `learning = Off`: greedy on the file's table (the start's initial table without a file); never writes.
//!
//! The shell's reward (the configuration's, the same for every strategy) is not what the table learns from: the
//! supervisor prices each decision itself from the step means ([`crate::supervisor`]), so it ignores the shell's
//! transitions and takes the final observation's means to close its last decision.

use std::path::PathBuf;

use super::{Action, RunOutcome, Strategy, StrategyInputs};
use crate::controller::{LearningMode, Observation, RunKind};
use crate::ecms::PowertrainModel;
use crate::error::ControlError;
use crate::persist;
use crate::plant_record::PlantRecord;
use crate::qtable::Transition;
use crate::rng::SplitMix64;
use crate::supervisor::{run_of, Supervisor, SupervisorRun};
use crate::supervisor_file::{self, SupervisorState};

/// The `supervisor` strategy.
pub struct SupervisorStrategy {
    sup: Supervisor,
    state: SupervisorState,
    /// The model it was given (the nominal vehicle).
    model: Box<dyn PowertrainModel + Send>,
    /// The model with the learned correction of the plant, built at each run's start; `None` while the correction
    /// changes nothing (or the model takes none).
    corrected: Option<Box<dyn PowertrainModel + Send>>,
    learning: LearningMode,
    path: Option<PathBuf>,
    sync: bool,
    /// The plant this controller runs with, written into the file.
    plant: Option<PlantRecord>,
    /// (kind, how it acts, iteration or 0) of the run in progress.
    run: Option<(RunKind, SupervisorRun, u64)>,
}

impl SupervisorStrategy {
    pub fn build(inputs: StrategyInputs) -> Result<Box<dyn Strategy + Send>, ControlError> {
        Ok(Box::new(SupervisorStrategy::new(inputs)?))
    }

    /// The law is the inputs' adaptive-ECMS law, the predictor (used where the plant holds the engine) predictive
    /// adaptive ECMS's, the priced cost uses the configuration's efficiencies, heating value and step.
    pub fn new(inputs: StrategyInputs) -> Result<Self, ControlError> {
        let StrategyInputs {
            warm_start,
            learning,
            config,
            seed,
            qtable_path,
            qtable_sync,
            model,
            aecms,
            pecms,
            supervisor,
            plant,
            ..
        } = inputs;
        let model = model.ok_or_else(|| {
            ControlError::setting(
                "strategy",
                "supervisor",
                "needs a powertrain model (Settings::model) for its ECMS",
            )
        })?;
        let state = SupervisorState::new(
            supervisor.clone(),
            aecms.clone(),
            pecms.clone(),
            warm_start,
            seed,
        );
        let sup = Supervisor::new(supervisor, aecms, pecms, config.reward, state.table.clone())?;
        Ok(SupervisorStrategy {
            sup,
            state,
            model,
            corrected: None,
            learning,
            path: qtable_path,
            sync: qtable_sync,
            plant,
            run: None,
        })
    }

    /// The learned state as of the last `begin_episode` / `finish_episode`.
    pub fn state(&self) -> &SupervisorState {
        &self.state
    }
}

impl Strategy for SupervisorStrategy {
    fn begin_episode(&mut self) -> Result<RunKind, ControlError> {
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
                &st.predictor,
                train.then_some((st.warm_start, st.seed)),
            )? {
                Some(loaded) => loaded,
                None => SupervisorState::new(
                    st.config.clone(),
                    st.law.clone(),
                    st.predictor.clone(),
                    st.warm_start,
                    st.seed,
                ),
            };
            if train {
                if let (Some(file), Some(ours)) = (&self.state.plant, &self.plant) {
                    if let Some(why) = file.continuation_conflict(ours) {
                        return Err(ControlError::file(p, why));
                    }
                }
            }
            self.sup.set_table(self.state.table.clone())?;
        }
        self.sup.set_estimate(self.state.estimate.clone());
        let correction = self.state.estimate.correction;
        self.corrected = if self.state.config.learn_plant && !correction.is_identity() {
            self.model.corrected(&correction)
        } else {
            None
        };
        let iteration = self.state.iteration + 1;
        let (kind, run) = if train {
            let run = run_of(&self.state.config, self.state.warm_start, iteration);
            let kind = if run == SupervisorRun::EcmsWarm {
                RunKind::SupervisorWarmStart
            } else {
                RunKind::SupervisorExploration
            };
            (kind, run)
        } else {
            (RunKind::SupervisorEvaluation, SupervisorRun::Greedy)
        };
        let rng = SplitMix64::for_run(self.state.seed, iteration);
        let model = self.corrected.as_deref().unwrap_or(&*self.model);
        self.sup.begin(model, run, rng);
        self.run = Some((kind, run, if train { iteration } else { 0 }));
        Ok(kind)
    }

    #[inline]
    fn act(&mut self, obs: &Observation, _state: u32) -> Action {
        let model = self.corrected.as_deref().unwrap_or(&*self.model);
        let torque_nm = self.sup.step(
            model,
            obs.vehicle_speed,
            obs.torque_demand,
            obs.soc,
            obs.fuel_rate,
            obs.battery_power,
            obs.gear,
        );
        Action {
            index: 0,
            torque_nm,
        }
    }

    /// The shell's transitions carry its reward, not the supervisor's priced cost: not recorded.
    fn record(&mut self, _transition: Transition) {}

    fn observe_final(&mut self, obs: &Observation) {
        let model = self.corrected.as_deref().unwrap_or(&*self.model);
        self.sup.finish(
            model,
            obs.fuel_rate,
            obs.battery_power,
            obs.vehicle_speed,
            obs.torque_demand,
        );
    }

    fn finish_episode(&mut self) -> Result<RunOutcome, ControlError> {
        let Some((_, run, iteration)) = self.run.take() else {
            return Ok(RunOutcome::default());
        };
        if self.learning == LearningMode::Off || run == SupervisorRun::Greedy {
            return Ok(RunOutcome::default());
        }
        let before = self.sup.table().clone();
        let n = self.sup.learn();
        let mut next = self.state.clone();
        next.table = self.sup.table().clone();
        next.estimate = self.sup.estimate().clone();
        next.iteration += 1;
        next.updates += n;
        if self.plant.is_some() {
            next.plant.clone_from(&self.plant);
        }
        let mut saved = false;
        if let Some(p) = &self.path {
            if let Err(e) = supervisor_file::save(p, &next, self.sync) {
                self.sup.set_table(before)?;
                return Err(e);
            }
            saved = true;
        }
        self.state = next;
        Ok(RunOutcome {
            run_iteration: iteration,
            evaluated: true,
            accepted: true,
            iteration_completed: true,
            saved,
        })
    }

    fn abort_episode(&mut self) {
        self.run = None;
    }

    fn run_iteration(&self) -> u64 {
        self.run.map_or(0, |r| r.2)
    }

    fn progress(&self) -> Option<(u64, u64)> {
        Some((self.state.iteration, self.state.updates))
    }

    fn equivalence_factor(&self) -> Option<f64> {
        Some(self.sup.factor())
    }
}
