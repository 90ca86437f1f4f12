//! The learning configuration: state bins, action set, learning rates, reward constants and heuristic rule, plus the
//! state discretisation they define.
//!
//! A configuration has a `name` (the preset it started from, see [`QConfig::named`]); every value stays overridable
//! and the Q-table file records every value, so the name alone is never trusted to describe a table.
//!
//! # Discretisation (nearest bin, midpoints go up)
//!
//! A speed or torque demand is mapped to the nearest bin value. Exactly at the midpoint between two bins the **upper**
//! bin wins (round half up, like `f64::round` for positive numbers): 8 mph -> 16 mph, 150 N.m -> 200 N.m. The edges
//! are the midpoints `(b_k + b_{k+1}) / 2`, computed for speed in mph and then converted with one multiplication by
//! [`MPH_TO_MPS`], so an input of exactly `8.0 * MPH_TO_MPS` m/s is at the edge and goes up. Values below the first
//! bin (negative speed, braking torque demand) take the first bin; values above the last bin take the last; NaN takes
//! the first bin (the controller rejects NaN observations before they get here). The optional SOC bins
//! ([`QConfig::soc_bins`], fractions of 1) follow the same rule.
//!
//! # State index
//!
//! `state = (speed_bin * n_torque_bins + torque_bin) * n_soc_bins + soc_bin`, where `n_soc_bins` is 1 (and
//! `soc_bin` 0) when `soc_bins` is empty: without SOC bins this is the paper's `speed_bin * n_torque_bins +
//! torque_bin`.
//!
//! # Learning configurations
//!
//! Two presets, selected by name ([`QConfig::named`]; the controller FMU's `learning_config` parameter and
//! `hevsim train` / `reproduce`):
//!
//! - **`paper`** — Table 2 taken literally: 25 states (speed {0,16,32,48,64} mph x torque demand {0,...,400} N.m),
//!   20 actions evenly spaced from -100 to 250 N.m (default 65.8 N.m), reward `R = 1 - (m_ice + m_bat) dt` \[kg\],
//!   constant alpha 0.1, gamma 1, constant epsilon 0.1, and the experience evaluation of Table 2 (an exploration
//!   updates Q only if its return beats R_tot, the return of the last greedy run). On a deterministic plant an
//!   epsilon-greedy exploration almost never beats the greedy return, so after its first iteration this
//!   configuration stops learning; it is kept, and measured, as the paper states it.
//! - **`learning`** — a configuration that keeps learning, with the same warm starts:
//!   - states: the paper's 25 (no SOC bins);
//!   - actions: 36 EM torques from -100 to 250 N.m in 10 N.m steps (0 N.m included, index 10 is the default);
//!   - reward \[kg\]: `R = 0.020 - (m_ice + m_bat) dt + 3e-5 v(t+1) dt` (the paper's S = 3, eta = 0.95; `v(t+1)` the
//!     vehicle speed at the end of the step \[m/s\]; the credit is 30 g per km driven);
//!   - gamma 0.9; alpha = max(1/n(s,a), 0.02) with per-cell visit counts n (stored in the Q-table file);
//!   - epsilon = max(0.02, 0.2 * 0.5^((i-1)/100)) in iteration i;
//!   - no experience filter: every exploration run updates Q in order (Table 2 lines 19-21) and completes its
//!     iteration; there are no greedy criterion runs (R_tot is the last run's return, for information only);
//!   - warm starts: `cold` Q = 0, n = 0; `heuristic` the paper's rule cells (speed < 20 mph, torque demand > 50
//!     N.m, EM torque >= 200 N.m: 48 cells) set to offset / (1 - gamma) = 0.2 with n = 0, so the first real visit
//!     replaces them, and iteration 1 acts greedily on them; `ecms` iteration 1 is driven by ECMS on the 36 actions
//!     and, at each step, every action the model reports feasible (and meeting the demand, if any does) moves
//!     Q(s,a) towards `r_model / (1 - gamma)` as a running mean over the visit counts (no TD update from that run).
//!
//!   How each preset performs on the shipped vehicle is measured, not stated here: `hevsim reproduce` (docs/reproduce.md).
//!
//! Every field stays overridable; the new fields default to the paper's behaviour, so files written before they
//! existed load as `paper` tables.

use serde::{Deserialize, Serialize};

use crate::error::ControlError;
use crate::reward::RewardParams;

pub use hevsim_powertrain::units::MPH_TO_MPS;

/// The heuristic warm start of the paper (Section III.B.1): Q = 0, then Q = `value` in every cell whose speed-bin
/// value is below `speed_below_mph`, torque-demand-bin value above `torque_demand_above_nm` and action value at least
/// `em_torque_at_least_nm`. Evaluated on bin and action values, not on raw signals.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeuristicRule {
    pub speed_below_mph: f64,
    pub torque_demand_above_nm: f64,
    pub em_torque_at_least_nm: f64,
    pub value: f64,
}

impl Default for HeuristicRule {
    fn default() -> Self {
        HeuristicRule {
            speed_below_mph: 20.0,
            torque_demand_above_nm: 50.0,
            em_torque_at_least_nm: 200.0,
            value: 1.0,
        }
    }
}

/// How the learning rate of a Q update is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum AlphaSchedule {
    /// alpha = [`QConfig::alpha`] for every update (the paper).
    #[default]
    Constant,
    /// alpha = max(1 / n(s,a), `min`), n(s,a) the number of updates of the cell including this one (per-cell visit
    /// counts, kept in the Q-table file). The first update of a cell replaces its value.
    VisitCount { min: f64 },
}

/// What decides whether an exploration run updates Q.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ExperienceFilter {
    /// Table 2: the run updates Q only if its return is strictly greater than R_tot, and then a greedy run sets
    /// R_tot.
    #[default]
    PaperGreedy,
    /// Every exploration run updates Q and completes its iteration; no greedy runs.
    None,
}

/// What the ECMS-driven first iteration of the ECMS warm start teaches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum EcmsWarm {
    /// Its experience (transitions) updates Q like any exploration run (the paper).
    #[default]
    Experience,
    /// At each step, every action the model reports feasible (and meeting the demand, if any does) moves Q(s,a)
    /// towards `r_model / (1 - gamma)` (the return of receiving the model's reward forever), as a running mean
    /// with the visit counts; the run's transitions are not used. Needs gamma < 1 (checked by the controller when
    /// it trains with the ECMS warm start).
    ModelAllActions,
}

/// A complete learning configuration. Defaults ([`QConfig::paper`]) are the paper's Table 2 and Section IV values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QConfig {
    /// Preset this configuration started from ("paper"); informative, recorded in the Q-table file.
    pub name: String,
    /// Vehicle-speed bin values \[mph\], strictly increasing.
    pub speed_bins_mph: Vec<f64>,
    /// Torque-demand bin values \[N.m\], strictly increasing.
    pub torque_bins_nm: Vec<f64>,
    /// Optional third state dimension: battery SOC bin values \[1\], strictly increasing; empty (the default, the
    /// paper) for none. See the module documentation for the state index.
    #[serde(default)]
    pub soc_bins: Vec<f64>,
    /// Action set: EM torque commands \[N.m\], strictly increasing.
    pub actions_nm: Vec<f64>,
    /// Index of the action that wins ties in the greedy argmax (see [`crate::qtable::QTable::greedy`]).
    pub default_action: usize,
    /// Learning rate alpha, in [0, 1] (with [`AlphaSchedule::VisitCount`] it is not used; presets set it to the
    /// schedule's floor).
    pub alpha: f64,
    /// How alpha is chosen per update (default constant, the paper).
    #[serde(default)]
    pub alpha_schedule: AlphaSchedule,
    /// Discount factor gamma, in [0, 1].
    pub gamma: f64,
    /// Exploration rate epsilon of the exploration runs, in [0, 1]; with a half-life, the rate of iteration 1.
    pub epsilon: f64,
    /// Floor of the decaying epsilon, in [0, 1] (unused without a half-life).
    #[serde(default)]
    pub epsilon_min: f64,
    /// Half-life of epsilon in iterations: epsilon_i = max(epsilon_min, epsilon * 0.5^((i-1)/half_life)); `None`
    /// (the paper): constant epsilon.
    #[serde(default)]
    pub epsilon_half_life: Option<f64>,
    /// Which exploration runs update Q (default: Table 2's experience evaluation).
    #[serde(default)]
    pub experience_filter: ExperienceFilter,
    /// What the ECMS warm start's first iteration teaches (default: its experience, the paper).
    #[serde(default)]
    pub ecms_warm: EcmsWarm,
    /// Reward and equivalence-factor constants.
    pub reward: RewardParams,
    /// The heuristic warm-start table.
    pub heuristic: HeuristicRule,
}

impl Default for QConfig {
    fn default() -> Self {
        QConfig::paper()
    }
}

/// `n` values evenly spaced from `lo` to `hi` inclusive, computed as `lo + (hi - lo) * k / (n - 1)` so that both
/// ends are exact.
pub fn evenly_spaced(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![lo],
        _ => (0..n)
            .map(|k| lo + (hi - lo) * k as f64 / (n - 1) as f64)
            .collect(),
    }
}

impl QConfig {
    /// Names accepted by [`QConfig::named`]. New presets are added here and in `named`.
    pub const PRESETS: &'static [&'static str] = &["paper", "learning"];

    /// The paper, literally (Table 2, Section III and IV): speed bins {0,16,32,48,64} mph, torque-demand bins
    /// {0,100,200,300,400} N.m, 20 EM torques evenly spaced from -100 to 250 N.m, default action 9 (65.79 N.m),
    /// alpha 0.1, gamma 1.0, epsilon 0.1, S = 3, eta = 0.95, Q_LHV 42.6 MJ/kg, reward offset +1, dt 1 s.
    pub fn paper() -> Self {
        QConfig {
            name: "paper".to_string(),
            speed_bins_mph: vec![0.0, 16.0, 32.0, 48.0, 64.0],
            torque_bins_nm: vec![0.0, 100.0, 200.0, 300.0, 400.0],
            actions_nm: evenly_spaced(-100.0, 250.0, 20),
            soc_bins: Vec::new(),
            default_action: 9,
            alpha: 0.1,
            alpha_schedule: AlphaSchedule::Constant,
            gamma: 1.0,
            epsilon: 0.1,
            epsilon_min: 0.0,
            epsilon_half_life: None,
            experience_filter: ExperienceFilter::PaperGreedy,
            ecms_warm: EcmsWarm::Experience,
            reward: RewardParams::default(),
            heuristic: HeuristicRule::default(),
        }
    }

    /// The `learning` preset (see the module documentation, "Learning configurations"): the paper's 25 states,
    /// 36 actions -100, -90, ..., 250 N.m (default action 10 = 0 N.m), reward offset 0.020 kg and distance credit
    /// 3e-5 kg/m, gamma 0.9, alpha = max(1/n, 0.02), epsilon = max(0.02, 0.2 * 0.5^((i-1)/100)), no experience
    /// filter, heuristic value offset / (1 - gamma) = 0.2, ECMS warm start on model values of all feasible actions.
    pub fn learning() -> Self {
        let offset = 0.020;
        let gamma = 0.9;
        QConfig {
            name: "learning".to_string(),
            speed_bins_mph: vec![0.0, 16.0, 32.0, 48.0, 64.0],
            torque_bins_nm: vec![0.0, 100.0, 200.0, 300.0, 400.0],
            soc_bins: Vec::new(),
            actions_nm: (0..36).map(|k| -100.0 + 10.0 * k as f64).collect(),
            default_action: 10,
            alpha: 0.02,
            alpha_schedule: AlphaSchedule::VisitCount { min: 0.02 },
            gamma,
            epsilon: 0.2,
            epsilon_min: 0.02,
            epsilon_half_life: Some(100.0),
            experience_filter: ExperienceFilter::None,
            ecms_warm: EcmsWarm::ModelAllActions,
            reward: RewardParams {
                offset,
                distance_credit_kg_per_m: 3e-5,
                ..RewardParams::default()
            },
            heuristic: HeuristicRule {
                value: 0.2,
                ..HeuristicRule::default()
            },
        }
    }

    /// The preset called `name`; an unknown name is an error listing the known ones.
    pub fn named(name: &str) -> Result<Self, ControlError> {
        match name {
            "paper" => Ok(QConfig::paper()),
            "learning" => Ok(QConfig::learning()),
            _ => Err(ControlError::setting(
                "config",
                name,
                format!(
                    "unknown learning configuration; known: {}",
                    QConfig::PRESETS.join(", ")
                ),
            )),
        }
    }

    pub fn n_speed_bins(&self) -> usize {
        self.speed_bins_mph.len()
    }

    pub fn n_torque_bins(&self) -> usize {
        self.torque_bins_nm.len()
    }

    /// Number of SOC bins of the state index: `soc_bins.len()`, or 1 when there are none.
    pub fn n_soc_bins(&self) -> usize {
        self.soc_bins.len().max(1)
    }

    /// Number of states: speed bins x torque-demand bins (x SOC bins, if any).
    pub fn n_states(&self) -> usize {
        self.n_speed_bins() * self.n_torque_bins() * self.n_soc_bins()
    }

    pub fn n_actions(&self) -> usize {
        self.actions_nm.len()
    }

    /// State index of a (speed bin, torque bin) pair in SOC bin 0: `speed_bin * n_torque_bins + torque_bin` without
    /// SOC bins. See [`QConfig::state_index_soc`].
    pub fn state_index(&self, speed_bin: usize, torque_bin: usize) -> usize {
        self.state_index_soc(speed_bin, torque_bin, 0)
    }

    /// State index `(speed_bin * n_torque_bins + torque_bin) * n_soc_bins + soc_bin`.
    pub fn state_index_soc(&self, speed_bin: usize, torque_bin: usize, soc_bin: usize) -> usize {
        (speed_bin * self.n_torque_bins() + torque_bin) * self.n_soc_bins() + soc_bin
    }

    /// (speed bin value \[mph\], torque bin value \[N.m\]) of a state index.
    pub fn state_values(&self, state: usize) -> (f64, f64) {
        let nt = self.n_torque_bins().max(1);
        let st = state / self.n_soc_bins();
        (self.speed_bins_mph[st / nt], self.torque_bins_nm[st % nt])
    }

    /// SOC bin value of a state index; `None` without SOC bins.
    pub fn state_soc(&self, state: usize) -> Option<f64> {
        (!self.soc_bins.is_empty()).then(|| self.soc_bins[state % self.soc_bins.len()])
    }

    /// Epsilon of the exploration runs of iteration `iteration` (1-based): `epsilon` without a half-life, else
    /// `max(epsilon_min, epsilon * 0.5^((iteration - 1) / half_life))`.
    pub fn epsilon_at(&self, iteration: u64) -> f64 {
        match self.epsilon_half_life {
            None => self.epsilon,
            Some(h) => {
                let k = iteration.saturating_sub(1) as f64;
                (self.epsilon * 0.5f64.powf(k / h)).max(self.epsilon_min)
            }
        }
    }

    /// Whether updates keep per-cell visit counts (visit-count alpha, or the ECMS model warm start's running mean).
    pub fn tracks_visits(&self) -> bool {
        matches!(self.alpha_schedule, AlphaSchedule::VisitCount { .. })
            || self.ecms_warm == EcmsWarm::ModelAllActions
    }

    /// Check every value; the error names the first offending setting and its value.
    pub fn validate(&self) -> Result<(), ControlError> {
        fn bins(name: &str, v: &[f64]) -> Result<(), ControlError> {
            if v.is_empty() || v.len() > 1000 {
                return Err(ControlError::setting(
                    name,
                    format!("{v:?}"),
                    "needs 1 to 1000 values",
                ));
            }
            if v.iter().any(|x| !x.is_finite()) {
                return Err(ControlError::setting(
                    name,
                    format!("{v:?}"),
                    "values must be finite",
                ));
            }
            if v.windows(2).any(|w| w[0] >= w[1]) {
                return Err(ControlError::setting(
                    name,
                    format!("{v:?}"),
                    "values must be strictly increasing",
                ));
            }
            Ok(())
        }
        fn unit(name: &str, x: f64, lo_open: bool) -> Result<(), ControlError> {
            let ok = x.is_finite() && x <= 1.0 && if lo_open { x > 0.0 } else { x >= 0.0 };
            if ok {
                Ok(())
            } else {
                let range = if lo_open { "(0, 1]" } else { "[0, 1]" };
                Err(ControlError::setting(
                    name,
                    x,
                    format!("must be in {range}"),
                ))
            }
        }
        fn positive(name: &str, x: f64) -> Result<(), ControlError> {
            if x.is_finite() && x > 0.0 {
                Ok(())
            } else {
                Err(ControlError::setting(
                    name,
                    x,
                    "must be a finite number > 0",
                ))
            }
        }
        fn finite(name: &str, x: f64) -> Result<(), ControlError> {
            if x.is_finite() {
                Ok(())
            } else {
                Err(ControlError::setting(name, x, "must be finite"))
            }
        }
        if self.name.is_empty() {
            return Err(ControlError::setting(
                "config",
                "",
                "the configuration needs a name",
            ));
        }
        bins("speed_bins_mph", &self.speed_bins_mph)?;
        bins("torque_bins_nm", &self.torque_bins_nm)?;
        bins("actions_nm", &self.actions_nm)?;
        if !self.soc_bins.is_empty() {
            bins("soc_bins", &self.soc_bins)?;
        }
        if self.n_states().saturating_mul(self.n_actions()) > 100_000_000 {
            return Err(ControlError::setting(
                "config",
                &self.name,
                format!(
                    "{} states x {} actions is more than 1e8 Q values",
                    self.n_states(),
                    self.n_actions()
                ),
            ));
        }
        if self.default_action >= self.n_actions() {
            return Err(ControlError::setting(
                "default_action",
                self.default_action,
                format!("must be an action index below {}", self.n_actions()),
            ));
        }
        unit("alpha", self.alpha, false)?;
        unit("gamma", self.gamma, false)?;
        unit("epsilon", self.epsilon, false)?;
        if let AlphaSchedule::VisitCount { min } = self.alpha_schedule {
            unit("alpha_schedule.min", min, false)?;
        }
        unit("epsilon_min", self.epsilon_min, false)?;
        if let Some(h) = self.epsilon_half_life {
            positive("epsilon_half_life", h)?;
        }
        let r = &self.reward;
        if !(r.s_dis.is_finite() && r.s_dis >= 0.0) {
            return Err(ControlError::setting(
                "s_dis",
                r.s_dis,
                "must be a finite number >= 0",
            ));
        }
        if !(r.s_chg.is_finite() && r.s_chg >= 0.0) {
            return Err(ControlError::setting(
                "s_chg",
                r.s_chg,
                "must be a finite number >= 0",
            ));
        }
        unit("eta_dis", r.eta_dis, true)?;
        unit("eta_chg", r.eta_chg, true)?;
        positive("q_lhv", r.q_lhv_j_per_kg)?;
        finite("reward_offset", r.offset)?;
        finite("distance_credit", r.distance_credit_kg_per_m)?;
        positive("dt", r.dt_s)?;
        let h = &self.heuristic;
        finite("heuristic.speed_below_mph", h.speed_below_mph)?;
        finite("heuristic.torque_demand_above_nm", h.torque_demand_above_nm)?;
        finite("heuristic.em_torque_at_least_nm", h.em_torque_at_least_nm)?;
        finite("heuristic.value", h.value)?;
        Ok(())
    }
}

/// The discretisation of a [`QConfig`] with its bin edges precomputed (no allocation, a few comparisons per call).
/// Midpoints belong to the upper bin; see the module documentation.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    speed_edges_mps: Vec<f64>,
    torque_edges_nm: Vec<f64>,
    soc_edges: Vec<f64>,
    n_torque: usize,
    n_soc: usize,
}

fn midpoints(bins: &[f64], scale: f64) -> Vec<f64> {
    bins.windows(2)
        .map(|w| (w[0] + w[1]) / 2.0 * scale)
        .collect()
}

/// Bin index = number of edges at or below `x` (edges increasing). NaN compares false everywhere: bin 0.
#[inline]
fn bin_of(edges: &[f64], x: f64) -> usize {
    let mut k = 0;
    for &e in edges {
        if x >= e {
            k += 1;
        } else {
            break;
        }
    }
    k
}

impl StateSpace {
    pub fn new(config: &QConfig) -> Self {
        StateSpace {
            speed_edges_mps: midpoints(&config.speed_bins_mph, MPH_TO_MPS),
            torque_edges_nm: midpoints(&config.torque_bins_nm, 1.0),
            soc_edges: midpoints(&config.soc_bins, 1.0),
            n_torque: config.n_torque_bins(),
            n_soc: config.n_soc_bins(),
        }
    }

    /// Speed bin index of a vehicle speed \[m/s\].
    #[inline]
    pub fn speed_bin(&self, speed_mps: f64) -> usize {
        bin_of(&self.speed_edges_mps, speed_mps)
    }

    /// Torque-demand bin index of a torque demand \[N.m\].
    #[inline]
    pub fn torque_bin(&self, torque_demand_nm: f64) -> usize {
        bin_of(&self.torque_edges_nm, torque_demand_nm)
    }

    /// SOC bin index of a state of charge \[1\] (0 without SOC bins).
    #[inline]
    pub fn soc_bin(&self, soc: f64) -> usize {
        bin_of(&self.soc_edges, soc)
    }

    /// State index (`speed_bin * n_torque_bins + torque_bin`) of an observation, in SOC bin 0: the state of a
    /// configuration without SOC bins. With SOC bins use [`StateSpace::state_of`].
    #[inline]
    pub fn state(&self, speed_mps: f64, torque_demand_nm: f64) -> usize {
        (self.speed_bin(speed_mps) * self.n_torque + self.torque_bin(torque_demand_nm)) * self.n_soc
    }

    /// State index `(speed_bin * n_torque_bins + torque_bin) * n_soc_bins + soc_bin` of an observation (equal to
    /// [`StateSpace::state`] without SOC bins).
    #[inline]
    pub fn state_of(&self, speed_mps: f64, torque_demand_nm: f64, soc: f64) -> usize {
        self.state(speed_mps, torque_demand_nm) + self.soc_bin(soc)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_defaults() {
        let c = QConfig::paper();
        c.validate().unwrap();
        assert_eq!(c.n_states(), 25);
        assert_eq!(c.n_actions(), 20);
        assert_eq!(c.actions_nm[0], -100.0);
        assert_eq!(c.actions_nm[19], 250.0);
        // step 350/19 = 18.421 N.m; index 9 = -100 + 9 * 350 / 19 = 65.789 N.m
        assert!((c.actions_nm[9] - 65.789_473_684_210_5).abs() < 1e-12);
        assert!((c.actions_nm[1] - c.actions_nm[0] - 18.421_052_631_578_95).abs() < 1e-12);
        assert_eq!(c.default_action, 9);
        assert_eq!(QConfig::named("paper").unwrap(), c);
        let e = QConfig::named("nope").unwrap_err().to_string();
        assert!(e.contains("nope") && e.contains("paper"), "{e}");
    }

    #[test]
    fn speed_bins_at_and_around_edges_and_midpoints() {
        let s = StateSpace::new(&QConfig::paper());
        let mph = |x: f64| x * MPH_TO_MPS;
        assert_eq!(s.speed_bin(0.0), 0);
        assert_eq!(s.speed_bin(mph(7.99)), 0);
        assert_eq!(
            s.speed_bin(mph(8.0)),
            1,
            "midpoint 8 mph goes to the upper bin (16 mph)"
        );
        assert_eq!(s.speed_bin(mph(8.0) - 1e-9), 0);
        assert_eq!(s.speed_bin(mph(16.0)), 1, "at a bin value");
        assert_eq!(s.speed_bin(mph(23.99)), 1);
        assert_eq!(s.speed_bin(mph(24.0)), 2);
        assert_eq!(s.speed_bin(mph(32.0)), 2);
        assert_eq!(s.speed_bin(mph(40.0)), 3);
        assert_eq!(s.speed_bin(mph(55.99)), 3);
        assert_eq!(s.speed_bin(mph(56.0)), 4);
        assert_eq!(s.speed_bin(mph(64.0)), 4);
        assert_eq!(s.speed_bin(mph(90.0)), 4, "above the top bin");
        assert_eq!(s.speed_bin(1e300), 4);
        assert_eq!(s.speed_bin(-3.0), 0, "negative speed");
        assert_eq!(s.speed_bin(f64::NAN), 0);
        // 10 m/s = 22.37 mph -> 16 mph; 11 m/s = 24.61 mph -> 32 mph
        assert_eq!(s.speed_bin(10.0), 1);
        assert_eq!(s.speed_bin(11.0), 2);
    }

    #[test]
    fn torque_bins_at_and_around_edges_and_midpoints() {
        let s = StateSpace::new(&QConfig::paper());
        assert_eq!(s.torque_bin(0.0), 0);
        assert_eq!(s.torque_bin(49.999), 0);
        assert_eq!(s.torque_bin(50.0), 1, "midpoint goes up");
        assert_eq!(s.torque_bin(100.0), 1);
        assert_eq!(s.torque_bin(149.999), 1);
        assert_eq!(s.torque_bin(150.0), 2);
        assert_eq!(s.torque_bin(250.0), 3);
        assert_eq!(s.torque_bin(349.0), 3);
        assert_eq!(s.torque_bin(350.0), 4);
        assert_eq!(s.torque_bin(400.0), 4);
        assert_eq!(s.torque_bin(1000.0), 4, "above the top bin");
        assert_eq!(s.torque_bin(-250.0), 0, "braking demand");
        // state index = speed_bin * 5 + torque_bin
        assert_eq!(s.state(8.0 * MPH_TO_MPS, 150.0), 5 + 2);
        assert_eq!(s.state(100.0, 1000.0), 24);
        assert_eq!(QConfig::paper().state_values(7), (16.0, 200.0));
    }

    #[test]
    fn validation_names_setting_and_value() {
        let mut c = QConfig::paper();
        c.epsilon = 1.5;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("epsilon") && e.contains("1.5"), "{e}");
        let mut c = QConfig::paper();
        c.torque_bins_nm = vec![0.0, 100.0, 100.0];
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("torque_bins_nm"));
        let mut c = QConfig::paper();
        c.default_action = 20;
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("default_action"));
        let mut c = QConfig::paper();
        c.reward.eta_chg = 0.0;
        assert!(c.validate().unwrap_err().to_string().contains("eta_chg"));
        let mut c = QConfig::paper();
        c.reward.dt_s = f64::NAN;
        assert!(c.validate().unwrap_err().to_string().contains("dt"));
    }
}
