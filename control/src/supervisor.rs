//! The `supervisor` strategy: adaptive ECMS decides the split, and a learned table decides how much EM torque to
//! command above ECMS's electric choice, from the rewards the plant actually pays.
//!
//! The base is adaptive ECMS through the search of [`crate::engine_search`]; where the plant holds the
//! engine over the step (`arbitration = hold`) it is evaluated at predictive adaptive ECMS's predicted demand and
//! keeps the engine torque chosen there ([`crate::pecms`]), where it holds the EM command (`follow`) at the observed
//! demand, since the prediction loses there.
//!
//! # Why this state and action
//!
//! Adaptive ECMS ([`crate::aecms`]) already does what a supervisor must: its SOC-feedback equivalence factor `s(t)`
//! prices charge so that the battery stays near its target (charge-sustaining on every shipped cycle), and its
//! choice minimises the equivalent fuel rate of the step on a quasi-static model. What the model cannot see is what
//! happens inside the 1 s step. When the plant holds the EM command over the step and the engine takes the rest of
//! the driver's demand sub-step by sub-step (`arbitration = follow`), an electric choice made for the demand at the
//! step start starts the engine for a sliver of torque whenever the PI driver asks a little more during the step.
//! A command above the electric torque costs nothing when the demand does not rise (the plant cuts the EM to
//! exactly the demand) and keeps the engine off when it does. The model prices every such margin the same, so only
//! the measured reward can rank them: that is what the table learns.
//!
//! - **Decision steps**: the steps where the ECMS choice is electric (engine off, demand > 0). Everywhere else the
//!   command is ECMS's; no transition is recorded.
//! - **State**: the vehicle speed (bins [`SupervisorConfig::speed_edges_mps`]) and the torque demand
//!   (bins [`SupervisorConfig::demand_edges_nm`]) at the step start. SOC is not in the state: the reward prices
//!   charge at the adaptive law's `s(t)`, which carries the SOC. The demand's trend, SOC bins, finer speed bins and
//!   offsets on engine-on steps or on the equivalence factor do not pay on the shipped vehicle (docs/supervisor.md): an
//!   offset's effect on a step's cost drowns in the spread of rewards inside a state bin.
//! - **Action**: the margin \[N.m\] added to the electric torque ([`SupervisorConfig::margins_nm`]); the first
//!   margin, 0, is ECMS's own choice.
//! - **Reward** of a decision step: `-(m_fuel + m_bat) dt` in grams, the step's measured mean fuel rate and battery
//!   power, the battery priced at the law's factor of that step. γ = 0: the factor is the costate of the charge,
//!   so the step's priced cost is its whole cost.
//! - **Learning**: every visit of a (state, action) cell moves its value by `1/n` of the error (`n` its visits):
//!   the value is the mean reward measured in the cell, so the table settles. ε-greedy exploration with
//!   `ε_i = ε_0 · 0.5^((i - 1) / half_life)`, 0 after [`SupervisorConfig::epsilon_last_iteration`].
//! - **Ties** go to the smallest margin: an empty table acts as adaptive ECMS.
//!
//! # Starts
//!
//! - `cold`: every value 0 with no visits. Iteration 1 acts as adaptive ECMS (ties), explores with ε; after it, an
//!   action never tried in a visited state is preferred to the one tried (0 is above every reward), so each is
//!   tried.
//! - `ecms`: iteration 1 explores nothing: at every decision step every margin is priced on the model over the
//!   coming step, with the demand extrapolated by its last change and the plant's arbitration applied
//!   ([`crate::ecms::PowertrainModel::holds_engine`]), and the step commands the base's choice plus the margin priced
//!   lowest (the smallest of equal ones): a margin that covers the demand's rise keeps the engine off in the model
//!   too, and where margins do not matter (`hold`) the run is the base's exactly. So iteration 1 acts at least as
//!   the ECMS it starts from wherever the model is right. Each cell starts at the mean of those prices, counted as
//!   [`SupervisorConfig::warm_visits`] visits.
//! - `heuristic`: the paper's heuristic (assist strongly below 20 mph with a demand above 50 N.m) translated: the
//!   largest margin where the speed bin lies below 20 mph and the demand bin above 50 N.m, valued just above the
//!   others with no visits, so the first measured reward replaces it. Iteration 1 acts greedily on it.

use serde::{Deserialize, Serialize};

use crate::aecms::AecmsParams;
use crate::config::MPH_TO_MPS;
use crate::ecms::PowertrainModel;
use crate::engine_search::{Choice, EngineTorqueSearch, DEFAULT_ITERATIONS};
use crate::error::ControlError;
use crate::learning::WarmStart;
use crate::pecms::{DemandPredictor, PecmsParams};
use crate::plant_estimate::PlantEstimate;
use crate::reward::RewardParams;
use crate::rng::SplitMix64;

/// The settings of the `supervisor` configuration (saved in its file; a file learned with others is refused).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupervisorConfig {
    /// Upper edges of the speed bins \[m/s\], increasing: a speed below the first edge is bin 0.
    pub speed_edges_mps: Vec<f64>,
    /// Upper edges of the torque-demand bins \[N.m\], increasing (decision steps have a positive demand).
    pub demand_edges_nm: Vec<f64>,
    /// Margins above the electric torque \[N.m\]: the actions. The first must be 0 (ECMS's own choice), increasing.
    pub margins_nm: Vec<f64>,
    /// Exploration at iteration 1.
    pub epsilon0: f64,
    /// Iterations over which ε halves.
    pub epsilon_half_life: f64,
    /// Last iteration that explores; ε = 0 after it.
    pub epsilon_last_iteration: u64,
    /// Visits the ECMS warm start's model prices count as: the model's ranking of the margins holds until a few
    /// measured rewards of a cell outweigh it, so one unlucky exploration does not overturn it.
    pub warm_visits: u64,
    /// Golden-section iterations of the ECMS search ([`EngineTorqueSearch`]).
    pub search_iterations: usize,
    /// EM command span of the ECMS search \[N.m\] (the paper's action span).
    pub em_min_nm: f64,
    pub em_max_nm: f64,
    /// Points inside the step at which the ECMS warm start prices a margin.
    pub anticipation_points: usize,
    /// Learn a correction of the model from the plant's measured fuel and battery power
    /// ([`crate::plant_estimate`]) and act on the corrected model. Files written before it existed learned
    /// without it and read as `false`.
    #[serde(default)]
    pub learn_plant: bool,
}

impl Default for SupervisorConfig {
    /// Speed bins: below 5 m/s (creeping and launches), 5-15 m/s (urban), above 15 m/s: few, because a state the
    /// training cycle never visited acts as ECMS, and the margin that pays depends on the demand more than on the
    /// speed. Demand bins: 20-N.m steps in the range where the engine is most often switched off, wider above.
    /// Margins: from none to 160 N.m, beyond which the EM or battery limit the command anyway. ε: 0.2 halved every
    /// 50 iterations, none after 400, so that the greedy economy settles. The ECMS start's prices count as 5 visits.
    fn default() -> Self {
        SupervisorConfig {
            speed_edges_mps: vec![5.0, 15.0],
            demand_edges_nm: vec![20.0, 40.0, 60.0, 80.0, 110.0, 150.0, 200.0],
            margins_nm: vec![0.0, 10.0, 20.0, 40.0, 80.0, 160.0],
            epsilon0: 0.2,
            epsilon_half_life: 50.0,
            epsilon_last_iteration: 400,
            warm_visits: 5,
            search_iterations: DEFAULT_ITERATIONS,
            em_min_nm: -100.0,
            em_max_nm: 250.0,
            anticipation_points: 5,
            learn_plant: true,
        }
    }
}

fn increasing(name: &str, xs: &[f64]) -> Result<(), ControlError> {
    for (i, &x) in xs.iter().enumerate() {
        if !x.is_finite() {
            return Err(ControlError::setting(name, x, "every value must be finite"));
        }
        if i > 0 && x <= xs[i - 1] {
            return Err(ControlError::setting(
                name,
                x,
                format!("must be strictly increasing (after {})", xs[i - 1]),
            ));
        }
    }
    Ok(())
}

impl SupervisorConfig {
    /// Refuse settings that cannot run, naming the setting and the value.
    pub fn validate(&self) -> Result<(), ControlError> {
        increasing("supervisor_speed_edges", &self.speed_edges_mps)?;
        increasing("supervisor_demand_edges", &self.demand_edges_nm)?;
        increasing("supervisor_margins", &self.margins_nm)?;
        if self.margins_nm.first() != Some(&0.0) {
            return Err(ControlError::setting(
                "supervisor_margins",
                self.margins_nm
                    .first()
                    .map_or("none".to_string(), |m| m.to_string()),
                "the first margin must be 0 (adaptive ECMS's own choice)",
            ));
        }
        if self.margins_nm.len() > 64 {
            return Err(ControlError::setting(
                "supervisor_margins",
                self.margins_nm.len(),
                "at most 64 margins",
            ));
        }
        if self.n_states() > 4096 {
            return Err(ControlError::setting(
                "supervisor_speed_edges",
                self.n_states(),
                "speed x demand bins must be at most 4096 states",
            ));
        }
        if !(self.epsilon0.is_finite() && (0.0..=1.0).contains(&self.epsilon0)) {
            return Err(ControlError::setting(
                "supervisor_epsilon0",
                self.epsilon0,
                "must be within [0, 1]",
            ));
        }
        if !(self.epsilon_half_life.is_finite() && self.epsilon_half_life > 0.0) {
            return Err(ControlError::setting(
                "supervisor_epsilon_half_life",
                self.epsilon_half_life,
                "must be a finite number of iterations > 0",
            ));
        }
        if !(1..=64).contains(&self.anticipation_points) {
            return Err(ControlError::setting(
                "supervisor_anticipation_points",
                self.anticipation_points,
                "must be within [1, 64]",
            ));
        }
        EngineTorqueSearch::new(self.em_min_nm, self.em_max_nm, self.search_iterations)?;
        Ok(())
    }

    pub fn n_states(&self) -> usize {
        (self.speed_edges_mps.len() + 1) * (self.demand_edges_nm.len() + 1)
    }

    pub fn n_actions(&self) -> usize {
        self.margins_nm.len()
    }

    /// The state of a decision step.
    #[inline]
    pub fn state_of(&self, speed_mps: f64, torque_demand_nm: f64) -> usize {
        let v = bin(&self.speed_edges_mps, speed_mps);
        let d = bin(&self.demand_edges_nm, torque_demand_nm);
        v * (self.demand_edges_nm.len() + 1) + d
    }

    /// ε of the exploration run of `iteration` (1-based).
    pub fn epsilon_at(&self, iteration: u64) -> f64 {
        if iteration > self.epsilon_last_iteration {
            0.0
        } else {
            self.epsilon0 * 0.5f64.powf((iteration.max(1) - 1) as f64 / self.epsilon_half_life)
        }
    }

    /// (lowest, highest) speed and demand of a state's bins (infinite at the open ends).
    pub fn state_bounds(&self, state: usize) -> ((f64, f64), (f64, f64)) {
        let nd = self.demand_edges_nm.len() + 1;
        let (v, d) = (state / nd, state % nd);
        let range = |edges: &[f64], i: usize| {
            (
                if i == 0 {
                    f64::NEG_INFINITY
                } else {
                    edges[i - 1]
                },
                edges.get(i).copied().unwrap_or(f64::INFINITY),
            )
        };
        (
            range(&self.speed_edges_mps, v),
            range(&self.demand_edges_nm, d),
        )
    }
}

/// Index of the first edge above `x` (the number of edges at or below it).
#[inline]
fn bin(edges: &[f64], x: f64) -> usize {
    edges.iter().take_while(|&&e| x >= e).count()
}

/// The learned part: one value and one visit count per (state, margin), row-major by state.
#[derive(Debug, Clone, PartialEq)]
pub struct MarginTable {
    pub n_actions: usize,
    pub values: Vec<f64>,
    pub visits: Vec<u64>,
}

impl MarginTable {
    pub fn zeros(n_states: usize, n_actions: usize) -> Self {
        MarginTable {
            n_actions,
            values: vec![0.0; n_states * n_actions],
            visits: vec![0; n_states * n_actions],
        }
    }

    pub fn n_states(&self) -> usize {
        self.values.len() / self.n_actions.max(1)
    }

    /// The best margin of `state`; ties go to the smallest.
    #[inline]
    pub fn greedy(&self, state: usize) -> usize {
        let row = &self.values[state * self.n_actions..(state + 1) * self.n_actions];
        let mut best = 0;
        for (a, &q) in row.iter().enumerate().skip(1) {
            if q > row[best] {
                best = a;
            }
        }
        best
    }

    /// The initial table of a start (the ECMS start's values come from its first run).
    pub fn initial(config: &SupervisorConfig, warm_start: WarmStart) -> Self {
        let mut t = MarginTable::zeros(config.n_states(), config.n_actions());
        if warm_start == WarmStart::Heuristic {
            let top = config.n_actions() - 1;
            for s in 0..config.n_states() {
                let ((_, v_hi), (d_lo, _)) = config.state_bounds(s);
                if v_hi <= 20.0 * MPH_TO_MPS && d_lo >= 50.0 {
                    t.values[s * t.n_actions + top] = HEURISTIC_VALUE;
                }
            }
        }
        t
    }
}

/// The heuristic start's value: above the 0 of the other cells, below any positive reward the cell could measure
/// (rewards are costs, never positive), so its first visit replaces it.
pub const HEURISTIC_VALUE: f64 = 1e-3;

/// How a run acts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SupervisorRun {
    /// Greedy on the table, nothing recorded (learning off).
    Greedy,
    /// ε-greedy with the given ε and the run's generator; transitions recorded.
    Explore { epsilon: f64 },
    /// The base plus the margin the model prices lowest at each decision step, every margin's price recorded (the
    /// ECMS start's iteration 1).
    EcmsWarm,
}

/// One decision step of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Decision {
    state: u32,
    action: u32,
    /// The law's factor of the step: the price of its battery energy.
    factor: f64,
    /// The step's start as the plant-estimate records need it.
    start: StepStart,
}

/// A decision's operating conditions at its step's start.
#[derive(Debug, Clone, Copy, PartialEq)]
struct StepStart {
    speed_mps: f64,
    demand_nm: f64,
    soc: f64,
    gear: u8,
    command_nm: f64,
    /// The choice drives electrically (engine off, demand positive).
    electric: bool,
}

/// What a run recorded, applied by [`Supervisor::learn`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Experience {
    pub state: u32,
    pub action: u32,
    /// g (negative: a cost).
    pub reward: f64,
}

/// The `supervisor` at run time: adaptive ECMS through the search, the margin table, the run's records.
#[derive(Debug, Clone)]
pub struct Supervisor {
    config: SupervisorConfig,
    law: AecmsParams,
    /// Predictive adaptive ECMS's predictor, used where the plant holds the engine over the step.
    predictor: DemandPredictor,
    reward: RewardParams,
    search: EngineTorqueSearch,
    table: MarginTable,
    run: SupervisorRun,
    rng: SplitMix64,
    integral: f64,
    prev_demand: Option<f64>,
    pending: Option<Decision>,
    experience: Vec<Experience>,
    /// (sum, count) of the model's prices per cell (ECMS start).
    warm: Vec<(f64, u64)>,
    factor: f64,
    episode_cost_g: f64,
    /// What it has learned of the plant ([`crate::plant_estimate`]).
    estimate: PlantEstimate,
    /// The plant's gear at the last observation, 0 when the controller does not read it.
    observed_gear: u8,
}

/// Capacity of a run's records reserved up front, so that a step never allocates on the shipped cycles (WLTC: 1800
/// steps).
const RESERVED_STEPS: usize = 4096;

impl Supervisor {
    /// `reward` gives the efficiencies, LHV and step; its factors are replaced by the law's at every step.
    /// `predictor` is predictive adaptive ECMS's, used where the plant holds the engine over the step.
    pub fn new(
        config: SupervisorConfig,
        law: AecmsParams,
        predictor: PecmsParams,
        reward: RewardParams,
        table: MarginTable,
    ) -> Result<Self, ControlError> {
        config.validate()?;
        law.validate()?;
        predictor.validate()?;
        if table.n_actions != config.n_actions() || table.n_states() != config.n_states() {
            return Err(ControlError::setting(
                "supervisor table",
                format!("{} x {}", table.n_states(), table.n_actions),
                format!(
                    "does not match the configuration's {} states x {} margins",
                    config.n_states(),
                    config.n_actions()
                ),
            ));
        }
        let search =
            EngineTorqueSearch::new(config.em_min_nm, config.em_max_nm, config.search_iterations)?;
        let cells = config.n_states() * config.n_actions();
        Ok(Supervisor {
            factor: law.s0,
            predictor: DemandPredictor::new(predictor, reward.dt_s),
            config,
            law,
            reward,
            search,
            table,
            run: SupervisorRun::Greedy,
            rng: SplitMix64::new(0),
            integral: 0.0,
            prev_demand: None,
            pending: None,
            experience: Vec::with_capacity(RESERVED_STEPS),
            warm: vec![(0.0, 0); cells],
            episode_cost_g: 0.0,
            estimate: PlantEstimate::default(),
            observed_gear: 0,
        })
    }

    pub fn config(&self) -> &SupervisorConfig {
        &self.config
    }

    pub fn law(&self) -> &AecmsParams {
        &self.law
    }

    pub fn predictor(&self) -> &PecmsParams {
        self.predictor.params()
    }

    pub fn table(&self) -> &MarginTable {
        &self.table
    }

    /// Replace the table (loaded from a file), checked against the configuration.
    pub fn set_table(&mut self, table: MarginTable) -> Result<(), ControlError> {
        if table.n_actions != self.config.n_actions() || table.n_states() != self.config.n_states()
        {
            return Err(ControlError::setting(
                "supervisor table",
                format!("{} x {}", table.n_states(), table.n_actions),
                "does not match the configuration",
            ));
        }
        self.table = table;
        Ok(())
    }

    /// The law's equivalence factor of the last step.
    pub fn factor(&self) -> f64 {
        self.factor
    }

    /// Priced cost of the run so far \[g\] (sum of the decision and non-decision steps' `m_fuel + m_bat`).
    pub fn episode_cost_g(&self) -> f64 {
        self.episode_cost_g
    }

    /// Start of a run: `run` says how it acts, `rng` is its exploration generator.
    pub fn begin(&mut self, model: &dyn PowertrainModel, run: SupervisorRun, rng: SplitMix64) {
        self.search.reset(model);
        self.predictor.reset();
        self.run = run;
        self.rng = rng;
        self.integral = 0.0;
        self.factor = self.law.s0;
        self.prev_demand = None;
        self.pending = None;
        self.experience.clear();
        self.episode_cost_g = 0.0;
        self.estimate.begin_run();
        self.observed_gear = 0;
        if run == SupervisorRun::EcmsWarm {
            self.warm.iter_mut().for_each(|c| *c = (0.0, 0));
        }
    }

    /// The law's factor from the SOC, with the integral frozen while saturated (as [`crate::aecms::AdaptiveEcms`]).
    fn update_factor(&mut self, soc: f64) -> f64 {
        let p = &self.law;
        let e = p.soc_target - soc;
        let integral = self.integral + e * self.reward.dt_s;
        let raw = p.unclamped_factor(soc, integral);
        let saturated = (raw > p.s_max && e > 0.0) || (raw < p.s_min && e < 0.0);
        if !saturated {
            self.integral = integral;
        }
        self.factor = p.factor(soc, self.integral);
        self.factor
    }

    fn priced(&self, factor: f64) -> RewardParams {
        RewardParams {
            s_dis: factor,
            s_chg: factor,
            ..self.reward.clone()
        }
    }

    /// g over the step at the factor.
    #[inline]
    fn cost_g(&self, factor: f64, fuel_rate_gps: f64, battery_power_w: f64) -> f64 {
        self.priced(factor)
            .equivalent_fuel_rate_kgps(fuel_rate_gps, battery_power_w)
            * 1e3
            * self.reward.dt_s
    }

    /// The command for the coming step from the observation at its start; `fuel_rate_gps` and `battery_power_w`
    /// are the means over the step that just ended (they close the previous decision); `gear` is the plant's gear
    /// where the controller reads it, 0 where it does not (the model's shift schedule then estimates it).
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        model: &dyn PowertrainModel,
        speed_mps: f64,
        torque_demand_nm: f64,
        soc: f64,
        fuel_rate_gps: f64,
        battery_power_w: f64,
        gear: u8,
    ) -> f64 {
        self.observed_gear = gear;
        self.close(
            model,
            fuel_rate_gps,
            battery_power_w,
            speed_mps,
            torque_demand_nm,
        );
        self.search.observe_gear(gear);
        let factor = self.update_factor(soc);
        let (v, d) = (speed_mps, torque_demand_nm);
        let trend = d - self.prev_demand.unwrap_or(d);
        let choice = self.base_choice(model, v, d, soc, factor);
        self.prev_demand = Some(d);
        let mut start = StepStart {
            speed_mps: v,
            demand_nm: d,
            soc,
            gear: self.search.gear(),
            command_nm: choice.torque_nm,
            electric: choice.engine_off && d > 0.0,
        };
        if !(choice.engine_off && d > 0.0) {
            self.pending = Some(Decision {
                state: u32::MAX,
                action: 0,
                factor,
                start,
            });
            return choice.torque_nm;
        }
        let s = self.config.state_of(v, d);
        let a = match self.run {
            SupervisorRun::Greedy => self.table.greedy(s),
            SupervisorRun::Explore { epsilon } => {
                if epsilon > 0.0 && self.rng.next_f64() < epsilon {
                    self.rng.below(self.config.n_actions() as u64) as usize
                } else {
                    self.table.greedy(s)
                }
            }
            SupervisorRun::EcmsWarm => {
                self.price_margins(model, s, v, d, soc, choice.torque_nm, trend, factor)
            }
        };
        start.command_nm = choice.torque_nm + self.config.margins_nm[a];
        self.pending = Some(Decision {
            state: s as u32,
            action: a as u32,
            factor,
            start,
        });
        start.command_nm
    }

    /// The base's choice at the observation: adaptive ECMS through the search; where the plant holds the engine
    /// over the step, at the predictor's demand for the step, keeping the engine torque chosen there (the EM takes
    /// the rest of the observed demand), as predictive adaptive ECMS does. Where the plant holds the EM command,
    /// the prediction is not used (predictive adaptive ECMS loses there, docs/controller.md).
    fn base_choice(
        &mut self,
        model: &dyn PowertrainModel,
        v: f64,
        d: f64,
        soc: f64,
        factor: f64,
    ) -> Choice {
        let priced = self.priced(factor);
        if !model.holds_engine() {
            return self.search.choose(model, v, d, soc, &priced);
        }
        let p = self.predictor.observe(v, d);
        if d <= 0.0 || (p.speed_mps == v && p.torque_demand_nm == d) {
            return self.search.choose(model, v, d, soc, &priced);
        }
        let c = self
            .search
            .choose(model, p.speed_mps, p.torque_demand_nm, soc, &priced);
        let g_pred = self.search.gear();
        let g_now = if self.observed_gear > 0 {
            self.observed_gear
        } else {
            model.select_gear(v, g_pred, d)
        };
        match model.engine_torque_left(g_pred, p.torque_demand_nm, c.torque_nm) {
            Some(engine) if engine > 0.0 => Choice {
                torque_nm: model
                    .em_torque_leaving(g_now, d, engine)
                    .unwrap_or(c.torque_nm),
                engine_off: false,
                candidate: c.candidate,
            },
            Some(_) => match model.electric_torque(v, g_now, d) {
                Some(te) => Choice {
                    torque_nm: te,
                    engine_off: true,
                    candidate: c.candidate,
                },
                None => c,
            },
            None => c,
        }
    }

    /// The ECMS start: every margin's priced cost over the coming step on the model, the demand extrapolated by
    /// `trend` (its change over the last step), the plant's arbitration applied. Returns the margin priced lowest
    /// (the smallest of equal ones).
    #[allow(clippy::too_many_arguments)]
    fn price_margins(
        &mut self,
        model: &dyn PowertrainModel,
        s: usize,
        v: f64,
        d: f64,
        soc: f64,
        electric: f64,
        trend: f64,
        factor: f64,
    ) -> usize {
        let gear = self.search.gear();
        let n = self.config.anticipation_points;
        let hold = model.holds_engine();
        let mut best = (0, f64::INFINITY);
        for a in 0..self.config.n_actions() {
            let cmd = electric + self.config.margins_nm[a];
            let mut sum = 0.0;
            for k in 0..n {
                let tau = (k as f64 + 0.5) / n as f64 * self.reward.dt_s;
                let dk = (d + trend / self.reward.dt_s * tau).max(0.0);
                // Under `hold` the engine stays off over the step and the EM follows the driver.
                let c_k = if hold && dk > 0.0 {
                    model.electric_torque(v, gear, dk).unwrap_or(cmd)
                } else {
                    cmd
                };
                let c = model.evaluate(v, gear, dk, c_k, soc);
                sum += self.cost_g(factor, c.fuel_rate_gps, c.battery_power_w);
            }
            let cell = &mut self.warm[s * self.config.n_actions() + a];
            cell.0 -= sum / n as f64;
            cell.1 += 1;
            if sum < best.1 {
                best = (a, sum);
            }
        }
        best.0
    }

    /// Close the pending decision with the step means just measured and the speed and demand at the step's end.
    fn close(
        &mut self,
        model: &dyn PowertrainModel,
        fuel_rate_gps: f64,
        battery_power_w: f64,
        speed_end_mps: f64,
        demand_end_nm: f64,
    ) {
        if let Some(p) = self.pending.take() {
            if self.config.learn_plant && self.run != SupervisorRun::Greedy {
                self.observe_plant(
                    model,
                    &p.start,
                    fuel_rate_gps,
                    battery_power_w,
                    speed_end_mps,
                    demand_end_nm,
                );
            }
            let cost = self.cost_g(p.factor, fuel_rate_gps, battery_power_w);
            self.episode_cost_g += cost;
            if p.state != u32::MAX && matches!(self.run, SupervisorRun::Explore { .. }) {
                self.experience.push(Experience {
                    state: p.state,
                    action: p.action,
                    reward: -cost,
                });
            }
        }
    }

    /// What a training step tells of the plant ([`crate::plant_estimate`]): only traction steps that stay in the
    /// model's gear, since a step that brakes or shifts is not the operating point the model priced. An electric
    /// step the plant drove without fuel compares the battery power measured with the model's for the same demand
    /// (the EM then met the driver's demand alone, at both ends of the step); an engine-on step compares the fuel
    /// rate with the model's at the engine point of the step (its two ends averaged: the engine torque the plant
    /// holds, or the command it holds, at the end's speed and demand).
    fn observe_plant(
        &mut self,
        model: &dyn PowertrainModel,
        s: &StepStart,
        fuel_rate_gps: f64,
        battery_power_w: f64,
        v1: f64,
        d1: f64,
    ) {
        let (v0, d0, g) = (s.speed_mps, s.demand_nm, s.gear);
        let g1 = if self.observed_gear > 0 {
            self.observed_gear
        } else {
            model.select_gear(v1, g, d1)
        };
        if !(d0 > 0.0 && d1 > 0.0) || g1 != g {
            return;
        }
        let dt = self.reward.dt_s;
        if s.electric && fuel_rate_gps == 0.0 {
            let power = |v: f64, d: f64| {
                model
                    .electric_torque(v, g, d)
                    .map(|t| model.evaluate(v, g, d, t, s.soc).battery_power_w)
            };
            if let (Some(p0), Some(p1)) = (power(v0, d0), power(v1, d1)) {
                self.estimate
                    .observe_electric(0.5 * (p0 + p1), battery_power_w, dt);
            }
        } else if !s.electric && fuel_rate_gps > 0.0 {
            let Some(a) = model.probe(v0, g, d0, s.command_nm, s.soc) else {
                return;
            };
            if !a.engine_on {
                return;
            }
            let end_command = if model.holds_engine() {
                model
                    .em_torque_leaving(g, d1, a.engine_torque)
                    .unwrap_or(s.command_nm)
            } else {
                s.command_nm
            };
            let Some(b) = model.probe(v1, g, d1, end_command, s.soc) else {
                return;
            };
            if !b.engine_on {
                return;
            }
            let mid = |x: f64, y: f64| 0.5 * (x + y);
            self.estimate.observe_fuel(
                mid(a.engine_speed, b.engine_speed),
                mid(a.engine_torque, b.engine_torque),
                mid(a.fuel_rate_gps, b.fuel_rate_gps),
                fuel_rate_gps,
            );
        }
    }

    /// End of the run: the last step's means close its decision. Returns the decisions recorded.
    pub fn finish(
        &mut self,
        model: &dyn PowertrainModel,
        fuel_rate_gps: f64,
        battery_power_w: f64,
        speed_end_mps: f64,
        demand_end_nm: f64,
    ) -> usize {
        self.close(
            model,
            fuel_rate_gps,
            battery_power_w,
            speed_end_mps,
            demand_end_nm,
        );
        self.experience.len()
    }

    /// What it has learned of the plant.
    pub fn estimate(&self) -> &PlantEstimate {
        &self.estimate
    }

    /// Replace the plant estimate (a file's).
    pub fn set_estimate(&mut self, estimate: PlantEstimate) {
        self.estimate = estimate;
    }

    /// Apply the run's records to the table: the visit-count average of every exploration experience, or the
    /// model's prices of the ECMS start. Returns the number of updates.
    pub fn learn(&mut self) -> u64 {
        if self.config.learn_plant && self.run != SupervisorRun::Greedy {
            self.estimate.end_run();
        }
        match self.run {
            SupervisorRun::Greedy => 0,
            SupervisorRun::EcmsWarm => {
                let mut n = 0;
                for (i, &(sum, count)) in self.warm.iter().enumerate() {
                    if count > 0 {
                        self.table.values[i] = sum / count as f64;
                        self.table.visits[i] = self.config.warm_visits;
                        n += 1;
                    }
                }
                n
            }
            SupervisorRun::Explore { .. } => {
                let na = self.table.n_actions;
                for e in &self.experience {
                    let i = e.state as usize * na + e.action as usize;
                    self.table.visits[i] += 1;
                    let alpha = 1.0 / self.table.visits[i] as f64;
                    self.table.values[i] += alpha * (e.reward - self.table.values[i]);
                }
                self.experience.len() as u64
            }
        }
    }

    /// The run's recorded experiences.
    pub fn experience(&self) -> &[Experience] {
        &self.experience
    }
}

/// The run a training iteration makes (1-based), for a start: the ECMS start's first run is [`SupervisorRun::EcmsWarm`],
/// the heuristic's first is greedy on its table (as the paper), every other explores with ε of the iteration.
pub fn run_of(config: &SupervisorConfig, warm_start: WarmStart, iteration: u64) -> SupervisorRun {
    match (warm_start, iteration) {
        (WarmStart::Ecms, 1) => SupervisorRun::EcmsWarm,
        (WarmStart::Heuristic, 1) => SupervisorRun::Explore { epsilon: 0.0 },
        _ => SupervisorRun::Explore {
            epsilon: config.epsilon_at(iteration),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_and_bounds() {
        let c = SupervisorConfig::default();
        c.validate().unwrap();
        assert_eq!(c.n_states(), 3 * 8);
        assert_eq!(c.state_of(0.0, 10.0), 0);
        assert_eq!(c.state_of(4.99, 20.0), 1);
        assert_eq!(c.state_of(5.0, 250.0), 8 + 7);
        assert_eq!(c.state_of(30.0, 45.0), 16 + 2);
        let ((vl, vh), (dl, dh)) = c.state_bounds(16 + 2);
        assert_eq!((vl, vh, dl, dh), (15.0, f64::INFINITY, 40.0, 60.0));
    }

    #[test]
    fn epsilon_decays_to_zero() {
        let c = SupervisorConfig::default();
        assert_eq!(c.epsilon_at(1), 0.2);
        assert!((c.epsilon_at(51) - 0.1).abs() < 1e-12);
        assert!(c.epsilon_at(400) > 0.0);
        assert_eq!(c.epsilon_at(401), 0.0);
    }

    #[test]
    fn bad_settings_name_the_setting_and_value() {
        type Case = (fn(&mut SupervisorConfig), &'static str, &'static str);
        let cases: Vec<Case> = vec![
            (
                |c| c.margins_nm = vec![10.0, 20.0],
                "supervisor_margins",
                "10",
            ),
            (
                |c| c.margins_nm = vec![0.0, 20.0, 20.0],
                "supervisor_margins",
                "20",
            ),
            (
                |c| c.speed_edges_mps = vec![5.0, f64::NAN],
                "supervisor_speed_edges",
                "NaN",
            ),
            (
                |c| c.demand_edges_nm = vec![50.0, 40.0],
                "supervisor_demand_edges",
                "40",
            ),
            (|c| c.epsilon0 = 1.5, "supervisor_epsilon0", "1.5"),
            (
                |c| c.epsilon_half_life = 0.0,
                "supervisor_epsilon_half_life",
                "0",
            ),
            (
                |c| c.search_iterations = 0,
                "supervisor_search_iterations",
                "0",
            ),
            (
                |c| c.anticipation_points = 0,
                "supervisor_anticipation_points",
                "0",
            ),
            (|c| c.em_min_nm = 5.0, "supervisor_em_span", "5"),
        ];
        for (f, name, value) in cases {
            let mut c = SupervisorConfig::default();
            f(&mut c);
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains(name) && e.contains(value), "{name}: {e}");
        }
    }

    #[test]
    fn greedy_ties_go_to_the_smallest_margin_and_the_heuristic_picks_the_largest() {
        let c = SupervisorConfig::default();
        let t = MarginTable::initial(&c, WarmStart::Cold);
        assert!((0..c.n_states()).all(|s| t.greedy(s) == 0));
        let h = MarginTable::initial(&c, WarmStart::Heuristic);
        let top = c.n_actions() - 1;
        // below 5 m/s (< 20 mph) and demand bins from 60 N.m up
        for s in 0..c.n_states() {
            let ((_, vh), (dl, _)) = c.state_bounds(s);
            let want = if vh <= 5.0 && dl >= 60.0 { top } else { 0 };
            assert_eq!(h.greedy(s), want, "state {s}");
        }
    }
}
