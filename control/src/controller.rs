//! The runtime supervisory controller an FMU (or any master) wraps: one [`Controller`] per instance, one
//! `begin_episode` / `step`* / `finish_episode` cycle per simulation run.
//!
//! # Step semantics
//!
//! At each communication point the master gives an [`Observation`]: the instantaneous state (speed, torque demand,
//! SOC) and the **means over the step that just ended** of fuel rate and battery power, i.e. the result of the
//! previous action. So `step` first closes the previous transition (s_prev, a_prev, R, s_now) with the reward of
//! those means, then chooses the action for the coming step from s_now and returns its EM torque. The first `step`
//! of an episode has no previous action: its fuel rate and battery power are ignored and no reward is produced.
//! `finish_episode(final_obs)` closes the last transition with the final observation (the master sets the inputs
//! once more after the last step), then runs the experience evaluation and the Q update "at rest" and saves the
//! file. The last transition's next state is not treated as terminal (Table 2 has no terminal case).
//!
//! The reward is [`crate::reward::RewardParams::reward_at`] of those means and of the vehicle speed of the
//! observation that closes the transition (the speed at the end of the step; it only matters with a distance
//! credit). The state is [`StateSpace::state_of`] of the observation's speed, torque demand and SOC (SOC only with
//! SOC bins). The shell computes both for every strategy, so returns are comparable between strategies; what
//! chooses the action, and what is learned and saved, is the [`Strategy`]'s (see [`crate::strategy`] and its
//! modules for each strategy's runs, files and settings).

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use crate::aecms::AecmsParams;
use crate::config::{QConfig, StateSpace};
use crate::ecms::{fine_grid, PowertrainModel};
use crate::error::ControlError;
use crate::learning::{Episode, LearningState, NextRun, WarmStart};
use crate::pecms::PecmsParams;
use crate::plant_record::PlantRecord;
use crate::qtable::Transition;
use crate::strategy::{Constructor, Strategy, StrategyInputs, StrategyKind};
use crate::supervisor::SupervisorConfig;

/// Whether runs learn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LearningMode {
    /// Follow the Table 2 protocol and save the table after each run.
    Train,
    /// Greedy on the loaded table; never writes.
    Off,
}

impl LearningMode {
    pub fn as_str(self) -> &'static str {
        match self {
            LearningMode::Train => "train",
            LearningMode::Off => "off",
        }
    }
}

impl fmt::Display for LearningMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for LearningMode {
    type Err = ControlError;
    fn from_str(s: &str) -> Result<Self, ControlError> {
        match s {
            "train" => Ok(LearningMode::Train),
            "off" => Ok(LearningMode::Off),
            _ => Err(ControlError::setting(
                "learning",
                s,
                "expected \"train\" or \"off\"",
            )),
        }
    }
}

/// Everything a controller is built from. `Settings::default()` is Q-learning, cold start, training, the paper's
/// configuration, seed 0, no file, no model.
pub struct Settings {
    pub strategy: StrategyKind,
    pub warm_start: WarmStart,
    pub learning: LearningMode,
    /// Bins, actions, alpha, gamma, epsilon, reward constants / equivalence factors, heuristic rule.
    pub config: QConfig,
    /// Seed of the exploration runs (each run's generator is derived from (seed, iteration)).
    pub seed: u64,
    /// The Q-table file; `None`: learning state kept in memory only.
    pub qtable_path: Option<PathBuf>,
    /// Save the file durably (fsync of the file and its folder at every save); `false`: atomically only, for a
    /// caller that makes its own checkpoints durable ([`crate::persist::save_with`]).
    pub qtable_sync: bool,
    /// Step of the ECMS baseline's fine grid \[N.m\] (over the action span, anchored at 0 N.m).
    pub ecms_grid_step_nm: f64,
    /// `strategy = Ecms`: also evaluate the model's electric torque (engine off; see [`crate::ecms`]). Default
    /// true: a 1 N.m grid almost never holds the torque that meets the demand with the engine off, so without it
    /// the ECMS baseline could never stop the engine while the car moves and would not be the minimum it claims. Adaptive ECMS has its own switch, [`AecmsParams::electric_candidate`].
    pub ecms_electric_candidate: bool,
    /// Transitions preallocated for one episode (recording beyond it still works but allocates).
    pub episode_capacity: usize,
    /// Powertrain model for ECMS; required by `strategy = Ecms` / `Aecms` and by training with `warm_start = Ecms`.
    pub model: Option<Box<dyn PowertrainModel + Send>>,
    /// Adaptive-ECMS law (used by `strategy = Aecms` and `Pecms`).
    pub aecms: AecmsParams,
    /// The predictor of predictive adaptive ECMS (used by `strategy = Pecms` only).
    pub pecms: PecmsParams,
    /// The `supervisor` strategy's settings (its law is [`Settings::aecms`], its file `qtable_path`).
    pub supervisor: SupervisorConfig,
    /// The plant this controller runs with, stored in every learned file it writes (`None`: unknown).
    pub plant: Option<PlantRecord>,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            strategy: StrategyKind::QLearning,
            warm_start: WarmStart::Cold,
            learning: LearningMode::Train,
            config: QConfig::paper(),
            seed: 0,
            qtable_path: None,
            qtable_sync: true,
            ecms_grid_step_nm: 1.0,
            ecms_electric_candidate: true,
            episode_capacity: Episode::DEFAULT_CAPACITY,
            model: None,
            aecms: AecmsParams::default(),
            pecms: PecmsParams::default(),
            supervisor: SupervisorConfig::default(),
            plant: None,
        }
    }
}

impl fmt::Debug for Settings {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Settings")
            .field("strategy", &self.strategy)
            .field("warm_start", &self.warm_start)
            .field("learning", &self.learning)
            .field("config", &self.config)
            .field("seed", &self.seed)
            .field("qtable_path", &self.qtable_path)
            .field("qtable_sync", &self.qtable_sync)
            .field("ecms_grid_step_nm", &self.ecms_grid_step_nm)
            .field("ecms_electric_candidate", &self.ecms_electric_candidate)
            .field("episode_capacity", &self.episode_capacity)
            .field("model", &self.model.as_ref().map(|_| "<PowertrainModel>"))
            .field("aecms", &self.aecms)
            .field("pecms", &self.pecms)
            .field("supervisor", &self.supervisor)
            .field("plant", &self.plant)
            .finish()
    }
}

/// The controller's inputs at one communication point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Observation {
    /// Vehicle speed \[m/s\] (instantaneous).
    pub vehicle_speed: f64,
    /// Driver torque demand \[N.m\] (instantaneous).
    pub torque_demand: f64,
    /// Battery state of charge \[1\] (instantaneous; used by ECMS, and by the state of configurations with SOC
    /// bins).
    pub soc: f64,
    /// Engine fuel rate \[g/s\], mean over the step that just ended.
    pub fuel_rate: f64,
    /// Battery power \[W\], positive = discharge, mean over the step that just ended.
    pub battery_power: f64,
    /// The plant's engaged gear (1-based) at this point, where the controller reads it (a control unit reads the
    /// transmission's gear); 0 when not connected. Strategies that model the plant then use it instead of their
    /// model's shift schedule.
    pub gear: u8,
}

/// What the current (or last) run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunKind {
    /// Table 2 exploration run: epsilon-greedy (or, in iteration 1 of the heuristic warm start, greedy on the
    /// heuristic table).
    Exploration,
    /// Table 2 greedy run that sets R_tot.
    Greedy,
    /// Table 2 exploration run of iteration 1 of the ECMS warm start: ECMS on the action set.
    EcmsWarmStart,
    /// `learning = Off`: greedy on the loaded table, nothing learned.
    Evaluation,
    /// `strategy = Ecms`: the ECMS baseline on the fine grid.
    Ecms,
    /// `strategy = Aecms`: adaptive ECMS on the fine grid.
    Aecms,
    /// `strategy = Pecms`: predictive adaptive ECMS on the fine grid.
    Pecms,
    /// `strategy = Supervisor`, training: an exploration run (ε-greedy on the margins).
    SupervisorExploration,
    /// `strategy = Supervisor`, training: the ECMS start's first run (the base and the margins the model prices lowest).
    SupervisorWarmStart,
    /// `strategy = Supervisor`, `learning = Off`: greedy on the table.
    SupervisorEvaluation,
}

impl RunKind {
    pub fn as_str(self) -> &'static str {
        match self {
            RunKind::Exploration => "exploration",
            RunKind::Greedy => "greedy",
            RunKind::EcmsWarmStart => "ecms_warm_start",
            RunKind::Evaluation => "evaluation",
            RunKind::Ecms => "ecms",
            RunKind::Aecms => "aecms",
            RunKind::Pecms => "pecms",
            RunKind::SupervisorExploration => "supervisor_exploration",
            RunKind::SupervisorWarmStart => "supervisor_warm_start",
            RunKind::SupervisorEvaluation => "supervisor_evaluation",
        }
    }

    /// Integer code of the FMU's `run_kind` output: 0 exploration, 1 greedy, 2 ECMS warm start, 3 evaluation
    /// (learning off), 4 ECMS baseline, 5 adaptive ECMS, 6 predictive adaptive ECMS, 7 supervisor exploration,
    /// 8 supervisor ECMS start, 9 supervisor evaluation.
    pub const fn code(self) -> i32 {
        match self {
            RunKind::Exploration => 0,
            RunKind::Greedy => 1,
            RunKind::EcmsWarmStart => 2,
            RunKind::Evaluation => 3,
            RunKind::Ecms => 4,
            RunKind::Aecms => 5,
            RunKind::Pecms => 6,
            RunKind::SupervisorExploration => 7,
            RunKind::SupervisorWarmStart => 8,
            RunKind::SupervisorEvaluation => 9,
        }
    }

    /// Every run kind, in code order.
    pub const ALL: [RunKind; 10] = [
        RunKind::Exploration,
        RunKind::Greedy,
        RunKind::EcmsWarmStart,
        RunKind::Evaluation,
        RunKind::Ecms,
        RunKind::Aecms,
        RunKind::Pecms,
        RunKind::SupervisorExploration,
        RunKind::SupervisorWarmStart,
        RunKind::SupervisorEvaluation,
    ];

    /// The run kind of a `run_kind` output code (the inverse of [`Self::code`]), for masters that read it.
    pub fn from_code(code: i32) -> Option<RunKind> {
        RunKind::ALL.into_iter().find(|k| k.code() == code)
    }

    /// Whether the run is one of the Table 2 protocol (its end runs the experience evaluation).
    pub fn is_learning(self) -> bool {
        matches!(
            self,
            RunKind::Exploration
                | RunKind::Greedy
                | RunKind::EcmsWarmStart
                | RunKind::SupervisorExploration
                | RunKind::SupervisorWarmStart
        )
    }
}

impl fmt::Display for RunKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// All observable outputs at once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Status {
    /// The run in progress, if any.
    pub run: Option<RunKind>,
    /// The Table 2 iteration the run in progress belongs to (1-based; 0 when not learning).
    pub run_iteration: u64,
    /// Completed iterations.
    pub iteration: u64,
    /// Accepted experiences.
    pub updates: u64,
    pub r_tot: f64,
    /// The protocol's next run (while a run is in progress: that run's kind, as it is not finished yet).
    pub next_run: NextRun,
    /// Reward of the last closed transition (0 before the first).
    pub last_reward: f64,
    /// Sum of rewards of the run so far.
    pub episode_return: f64,
    /// `episode_return > r_tot`: an exploration run with this return would be accepted.
    pub improving: bool,
    /// Whether the last finished run was an accepted exploration.
    pub last_update_accepted: bool,
    /// Steps of the run so far.
    pub steps: u64,
    /// The last EM torque command \[N.m\].
    pub em_torque_cmd: f64,
}

/// What `finish_episode` reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeSummary {
    pub run: RunKind,
    /// The iteration the run belonged to (0 when not learning).
    pub run_iteration: u64,
    pub steps: u64,
    /// Transitions recorded (= steps once the final observation closed the last one).
    pub transitions: u64,
    pub episode_return: f64,
    /// Exploration accepted: Q was updated.
    pub accepted: bool,
    /// The run completed its iteration.
    pub iteration_completed: bool,
    pub r_tot: f64,
    pub iteration: u64,
    pub updates: u64,
    pub next_run: NextRun,
    /// The Q-table file was written.
    pub saved: bool,
}

/// The supervisory controller: the shell around one [`Strategy`]. Single-threaded per instance; `Send` so an FMU
/// instance can move between threads.
///
/// The strategy is a `Box<dyn Strategy + Send>`: one indirect call per step for `act` and one for `record`, next
/// to the strategy's own work (at the least a Q-table lookup), and it lets a strategy built outside this crate
/// run in the same shell ([`Controller::with_strategy`]).
pub struct Controller {
    kind: Option<StrategyKind>,
    warm_start: WarmStart,
    learning_mode: LearningMode,
    config: QConfig,
    seed: u64,
    qtable_path: Option<PathBuf>,
    aecms: AecmsParams,
    pecms: PecmsParams,
    space: StateSpace,
    strategy: Box<dyn Strategy + Send>,
    /// The protocol state reported by a strategy that does not learn: a fresh one, so the status outputs (R_tot 0,
    /// iteration 0, the next run) are those of a protocol that has not started.
    idle: Option<LearningState>,
    in_episode: bool,
    run_kind: Option<RunKind>,
    prev: Option<(u32, u32)>,
    last_reward: f64,
    episode_return: f64,
    last_update_accepted: bool,
    steps: u64,
    em_torque_cmd: f64,
}

impl fmt::Debug for Controller {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Controller")
            .field("strategy", &self.kind)
            .field("warm_start", &self.warm_start)
            .field("learning", &self.learning_mode)
            .field("qtable_path", &self.qtable_path)
            .field("status", &self.status())
            .finish()
    }
}

fn check_obs(o: &Observation) -> Result<(), ControlError> {
    let fields = [
        ("vehicle_speed", o.vehicle_speed),
        ("torque_demand", o.torque_demand),
        ("soc", o.soc),
        ("fuel_rate", o.fuel_rate),
        ("battery_power", o.battery_power),
    ];
    for (input, value) in fields {
        if !value.is_finite() {
            return Err(ControlError::InvalidInput { input, value });
        }
    }
    Ok(())
}

/// Checks the settings every strategy shares and splits them into the strategy's name and its inputs.
fn validate(settings: Settings) -> Result<(StrategyKind, StrategyInputs), ControlError> {
    let Settings {
        strategy,
        warm_start,
        learning,
        config,
        seed,
        qtable_path,
        qtable_sync,
        ecms_grid_step_nm,
        ecms_electric_candidate,
        episode_capacity,
        model,
        aecms,
        pecms,
        supervisor,
        plant,
    } = settings;
    config.validate()?;
    aecms.validate()?;
    pecms.validate()?;
    supervisor.validate()?;
    if config.n_states() > u32::MAX as usize || config.n_actions() > u32::MAX as usize {
        return Err(ControlError::setting(
            "config",
            &config.name,
            "too many states or actions",
        ));
    }
    if !(ecms_grid_step_nm.is_finite() && ecms_grid_step_nm > 0.0) {
        return Err(ControlError::setting(
            "ecms_grid_step",
            ecms_grid_step_nm,
            "must be a finite number > 0",
        ));
    }
    let lo = config.actions_nm[0];
    let hi = config.actions_nm[config.n_actions() - 1];
    if (hi - lo) / ecms_grid_step_nm > 1e6 {
        return Err(ControlError::setting(
            "ecms_grid_step",
            ecms_grid_step_nm,
            "gives more than a million ECMS candidates",
        ));
    }
    let grid = fine_grid(lo, hi, ecms_grid_step_nm);
    if grid.is_empty() {
        return Err(ControlError::setting(
            "ecms_grid_step",
            ecms_grid_step_nm,
            format!("gives no candidate between {lo} and {hi} N.m"),
        ));
    }
    if episode_capacity > 100_000_000 {
        return Err(ControlError::setting(
            "episode_capacity",
            episode_capacity,
            "is unreasonably large",
        ));
    }
    if let Some(p) = &qtable_path {
        if p.as_os_str().is_empty() {
            return Err(ControlError::setting(
                "qtable_path",
                "",
                "use None for no file",
            ));
        }
    }
    if model.is_none() && strategy.needs_model() {
        return Err(ControlError::setting(
            "strategy",
            strategy.as_str(),
            "needs a powertrain model (Settings::model) for ECMS",
        ));
    }
    Ok((
        strategy,
        StrategyInputs {
            warm_start,
            learning,
            config,
            seed,
            qtable_path,
            qtable_sync,
            grid,
            ecms_electric_candidate,
            episode_capacity,
            model,
            aecms,
            pecms,
            supervisor,
            plant,
        },
    ))
}

impl Controller {
    /// Validate the settings and build the controller around the registered strategy they name. Does not touch
    /// the file (that happens in `begin_episode`).
    pub fn new(settings: Settings) -> Result<Controller, ControlError> {
        let (kind, inputs) = validate(settings)?;
        Self::assemble(Some(kind), inputs, kind.entry().build)
    }

    /// Build the controller around a strategy that is not in the registry (`settings.strategy` is ignored; the
    /// other settings are validated as by [`Controller::new`] and handed to `build`).
    pub fn with_strategy(
        settings: Settings,
        build: Constructor,
    ) -> Result<Controller, ControlError> {
        let (_, inputs) = validate(settings)?;
        Self::assemble(None, inputs, build)
    }

    fn assemble(
        kind: Option<StrategyKind>,
        inputs: StrategyInputs,
        build: Constructor,
    ) -> Result<Controller, ControlError> {
        let space = StateSpace::new(&inputs.config);
        let (warm_start, learning_mode, config, seed) = (
            inputs.warm_start,
            inputs.learning,
            inputs.config.clone(),
            inputs.seed,
        );
        let qtable_path = inputs.qtable_path.clone();
        let (aecms, pecms) = (inputs.aecms.clone(), inputs.pecms.clone());
        let strategy = build(inputs)?;
        let idle = strategy
            .learning_state()
            .is_none()
            .then(|| LearningState::new(config.clone(), warm_start, seed));
        Ok(Controller {
            kind,
            warm_start,
            learning_mode,
            config,
            seed,
            qtable_path,
            aecms,
            pecms,
            space,
            strategy,
            idle,
            in_episode: false,
            run_kind: None,
            prev: None,
            last_reward: 0.0,
            episode_return: 0.0,
            last_update_accepted: false,
            steps: 0,
            em_torque_cmd: 0.0,
        })
    }

    /// Start a run: the strategy decides its kind ((Q-learning) from the file and the protocol state). An
    /// unfinished previous run is discarded, its experience unused.
    pub fn begin_episode(&mut self) -> Result<RunKind, ControlError> {
        self.abort_episode();
        let kind = self.strategy.begin_episode()?;
        self.in_episode = true;
        self.run_kind = Some(kind);
        Ok(kind)
    }

    /// Discard the run in progress (if any) without evaluating it or writing anything.
    pub fn abort_episode(&mut self) {
        self.strategy.abort_episode();
        self.in_episode = false;
        self.run_kind = None;
        self.prev = None;
        self.last_reward = 0.0;
        self.episode_return = 0.0;
        self.steps = 0;
    }

    #[inline]
    fn close_transition(&mut self, obs: &Observation, s_now: u32) {
        if let Some((s, a)) = self.prev {
            let r =
                self.config
                    .reward
                    .reward_at(obs.fuel_rate, obs.battery_power, obs.vehicle_speed);
            self.last_reward = r;
            self.episode_return += r;
            self.strategy.record(Transition {
                s,
                a,
                r,
                s_next: s_now,
            });
        }
    }

    /// One communication point: close the previous transition with `obs` (its fuel rate and battery power are the
    /// means over the step that just ended), choose the action for the coming step and return its EM torque \[N.m\].
    /// Allocation-free for Q-learning while the episode stays within `episode_capacity`.
    #[inline]
    pub fn step(&mut self, obs: &Observation) -> Result<f64, ControlError> {
        if !self.in_episode {
            return Err(ControlError::Usage(
                "step() called outside an episode: call begin_episode() first".to_string(),
            ));
        }
        check_obs(obs)?;
        let s = self
            .space
            .state_of(obs.vehicle_speed, obs.torque_demand, obs.soc) as u32;
        self.close_transition(obs, s);
        let action = self.strategy.act(obs, s);
        self.prev = Some((s, action.index));
        self.steps += 1;
        self.em_torque_cmd = action.torque_nm;
        Ok(action.torque_nm)
    }

    /// End of the run: close the last transition with the final observation, then let the strategy learn from
    /// the run ((Q-learning, training) the experience evaluation and Q update, and the file written atomically
    /// with a path). If saving fails, the strategy rolls its state back to what the file still holds and the error
    /// is returned; after any error of the strategy's end of run, `last_update_accepted` is false (nothing it
    /// learned from this run is kept).
    pub fn finish_episode(
        &mut self,
        final_obs: &Observation,
    ) -> Result<EpisodeSummary, ControlError> {
        if !self.in_episode {
            return Err(ControlError::Usage(
                "finish_episode() called outside an episode: call begin_episode() first"
                    .to_string(),
            ));
        }
        check_obs(final_obs)?;
        let kind = self.run_kind.unwrap_or(RunKind::Evaluation);
        let s = self.space.state_of(
            final_obs.vehicle_speed,
            final_obs.torque_demand,
            final_obs.soc,
        );
        self.close_transition(final_obs, s as u32);
        self.strategy.observe_final(final_obs);
        let run_iteration = self.strategy.run_iteration();
        self.in_episode = false;
        self.run_kind = None;
        self.prev = None;
        let outcome = match self.strategy.finish_episode() {
            Ok(o) => o,
            Err(e) => {
                self.last_update_accepted = false;
                return Err(e);
            }
        };
        if outcome.evaluated {
            self.last_update_accepted = outcome.accepted;
        }
        let learning = self.learning_state();
        Ok(EpisodeSummary {
            run: kind,
            run_iteration,
            steps: self.steps,
            transitions: self.strategy.transitions().len() as u64,
            episode_return: self.episode_return,
            accepted: outcome.accepted,
            iteration_completed: outcome.iteration_completed,
            r_tot: learning.r_tot,
            iteration: self.iteration(),
            updates: self.updates(),
            next_run: learning.next_run,
            saved: outcome.saved,
        })
    }

    /// All observable outputs.
    pub fn status(&self) -> Status {
        Status {
            run: self.run_kind,
            run_iteration: self.strategy.run_iteration(),
            iteration: self.iteration(),
            updates: self.updates(),
            r_tot: self.r_tot(),
            next_run: self.next_run(),
            last_reward: self.last_reward,
            episode_return: self.episode_return,
            improving: self.improving(),
            last_update_accepted: self.last_update_accepted,
            steps: self.steps,
            em_torque_cmd: self.em_torque_cmd,
        }
    }

    /// Reward of the last closed transition.
    pub fn last_reward(&self) -> f64 {
        self.last_reward
    }

    /// Sum of rewards of the run so far.
    pub fn episode_return(&self) -> f64 {
        self.episode_return
    }

    /// The experience-evaluation criterion R_tot (0 for the strategies that do not learn).
    pub fn r_tot(&self) -> f64 {
        self.learning_state().r_tot
    }

    /// Whether the last finished run was an exploration accepted for a Q update.
    pub fn last_update_accepted(&self) -> bool {
        self.last_update_accepted
    }

    /// Completed Table 2 iterations.
    pub fn iteration(&self) -> u64 {
        if let Some((iteration, _)) = self.strategy.progress() {
            return iteration;
        }
        self.learning_state().iteration
    }

    /// Accepted experiences.
    pub fn updates(&self) -> u64 {
        if let Some((_, updates)) = self.strategy.progress() {
            return updates;
        }
        self.learning_state().updates
    }

    /// The protocol's next run.
    pub fn next_run(&self) -> NextRun {
        self.learning_state().next_run
    }

    /// `episode_return > r_tot`: live view of whether this exploration run would be accepted if it ended now.
    pub fn improving(&self) -> bool {
        self.episode_return > self.r_tot()
    }

    /// The run in progress.
    pub fn run_kind(&self) -> Option<RunKind> {
        self.run_kind
    }

    /// The last EM torque command \[N.m\].
    pub fn em_torque_cmd(&self) -> f64 {
        self.em_torque_cmd
    }

    /// Adaptive and predictive ECMS: the equivalence factor s(t) of the last step (`s0` before the first); `None`
    /// for the other strategies.
    pub fn equivalence_factor(&self) -> Option<f64> {
        self.strategy.equivalence_factor()
    }

    /// Predictive adaptive ECMS: the prediction of the last step (`None` before the first and for the other
    /// strategies).
    pub fn prediction(&self) -> Option<crate::pecms::Prediction> {
        self.strategy.prediction()
    }

    /// The predictive-ECMS constants of the settings.
    pub fn pecms_params(&self) -> &PecmsParams {
        &self.pecms
    }

    /// The adaptive-ECMS constants of the settings.
    pub fn aecms_params(&self) -> &AecmsParams {
        &self.aecms
    }

    /// The learning state (Q table, R_tot, counters) as of the last `begin_episode` / `finish_episode`; for a
    /// strategy that does not learn, a fresh protocol's.
    pub fn learning_state(&self) -> &LearningState {
        match (self.strategy.learning_state(), &self.idle) {
            (Some(l), _) => l,
            (None, Some(l)) => l,
            (None, None) => {
                unreachable!("a controller without a learning strategy holds a fresh state")
            }
        }
    }

    /// The transitions recorded in the run so far.
    pub fn transitions(&self) -> &[Transition] {
        self.strategy.transitions()
    }

    pub fn config(&self) -> &QConfig {
        &self.config
    }

    /// The registered strategy running (`None` for one given to [`Controller::with_strategy`]).
    pub fn strategy(&self) -> Option<StrategyKind> {
        self.kind
    }

    pub fn warm_start(&self) -> WarmStart {
        self.warm_start
    }

    pub fn learning_mode(&self) -> LearningMode {
        self.learning_mode
    }

    pub fn seed(&self) -> u64 {
        self.seed
    }

    pub fn qtable_path(&self) -> Option<&std::path::Path> {
        self.qtable_path.as_deref()
    }
}

#[cfg(test)]
mod tests {
    use super::RunKind;

    #[test]
    fn run_kind_codes_are_one_table() {
        for k in RunKind::ALL {
            assert_eq!(RunKind::from_code(k.code()), Some(k), "{}", k.as_str());
        }
        let mut codes: Vec<i32> = RunKind::ALL.iter().map(|k| k.code()).collect();
        codes.dedup();
        assert_eq!(codes, (0..RunKind::ALL.len() as i32).collect::<Vec<_>>());
        assert_eq!(RunKind::from_code(-1), None);
        assert_eq!(RunKind::from_code(RunKind::ALL.len() as i32), None);
    }
}
