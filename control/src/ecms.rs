//! ECMS: at each step, the EM torque that minimises the equivalent fuel rate m_ice + m_bat (paper eq. 26, the same
//! factors as the reward) over a candidate set, evaluated on a quasi-static model of the powertrain.
//!
//! The model is a trait so that the controller does not depend on the physics crate: the real implementation wraps
//! `hevsim_powertrain` in a few lines, a third-party plant can be described by its own implementation, and tests
//! use a mock. ECMS keeps its own gear estimate through [`PowertrainModel::select_gear`]; it never sees the plant's
//! gear.
//!
//! # Selection rule
//!
//! 1. Only candidates the model reports `feasible` (and with a finite cost and wheel forces) are considered.
//! 2. If some feasible candidate meets the torque demand, only those that meet it are considered: when the engine
//!    alone cannot deliver the demand, a split that delivers it beats a cheaper one that does not.
//! 3. If none meets it (a hard acceleration beyond what the grid's largest EM torque, the EM at this speed or the
//!    battery's power window allows), the candidate that delivers the most wheel force wins, counted up to the
//!    demand ([`Candidate::shortfall_n`], the smallest shortfall): the driver asked for all the force the
//!    powertrain can give. Ranking these by cost instead would pick the generator (-100 N.m): with the engine
//!    saturated every candidate burns the same fuel and charging earns a credit, so the car would regenerate
//!    through a full-throttle acceleration. A candidate that overshoots the demand (the EM alone gives more) has
//!    no shortfall, so overshooting candidates are ranked by cost, not by how much more they push.
//! 4. Among the candidates left (all meeting the demand, or all with the same shortfall), the minimum of
//!    `fuel_rate / 1000 + m_bat(battery_power)` \[kg/s\].
//! 5. Exact ties: the lowest |EM torque|; if still tied (-x and +x), the lower (negative, charging) torque.
//! 6. If no candidate is feasible, the candidate of lowest |EM torque| (0 N.m on the fine grid): the plant's own
//!    limits then decide.
//!
//! # Electric candidate (optional)
//!
//! On a fixed grid the EM torque that covers the whole demand (engine off) is almost never a candidate, and a
//! torque above it does not "meet" the demand (it overshoots), so rule 2 keeps the engine running at a fraction of
//! a N.m, with its idle-level fuel rate, on every traction step, and the baseline never drives electrically. With
//! [`Ecms::set_electric_candidate`], the model's [`PowertrainModel::electric_torque`] (when it has one) is evaluated as
//! one more candidate, under the same rules. Only [`Ecms::choose_torque`] can return it (it has no index).

use crate::plant_estimate::PlantCorrection;
use crate::reward::RewardParams;

/// The model's answer for one candidate EM torque.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Engine fuel rate \[g/s\].
    pub fuel_rate_gps: f64,
    /// Battery power \[W\], positive = discharge.
    pub battery_power_w: f64,
    /// Powertrain force at the wheels with this split \[N\] (engine + EM, friction brakes excluded).
    pub wheel_force_n: f64,
    /// Wheel force the driver's demand asks for \[N\] (the same for every candidate of a step).
    pub wheel_force_demand_n: f64,
    /// The wheel torque demand is delivered with this split.
    pub demand_met: bool,
    /// The operating point respects the engine, EM and battery limits.
    pub feasible: bool,
}

impl Candidate {
    /// Wheel force missing to the demand \[N\], >= 0: 0 when the demand is met or overshot (selection rule 3).
    #[inline]
    pub fn shortfall_n(&self) -> f64 {
        let s = self.wheel_force_demand_n - self.wheel_force_n;
        if s > 0.0 {
            s
        } else {
            0.0
        }
    }
}

/// An operating point as a learner records it ([`PowertrainModel::probe`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Probe {
    pub engine_on: bool,
    /// rad/s, N.m (0 when off).
    pub engine_speed: f64,
    pub engine_torque: f64,
    /// g/s.
    pub fuel_rate_gps: f64,
    /// rad/s, N.m: the EM's shaft.
    pub em_speed: f64,
    pub em_torque: f64,
    /// W, positive = discharge.
    pub battery_power_w: f64,
}

/// How a considered candidate ranks (selection rules 2-4; rule 5 compares torques).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Score {
    met: bool,
    shortfall: f64,
    cost: f64,
}

/// A quasi-static powertrain model for ECMS. Implement it over the same split the plant uses.
pub trait PowertrainModel {
    /// Gear at the start of an episode (1 by default).
    fn initial_gear(&self) -> u8 {
        1
    }

    /// Gear the plant's shift logic selects at `speed_mps` from `current_gear` (with its hysteresis) when the
    /// driver asks `torque_demand_nm` at the transmission input (the controller's `torque_demand` input).
    fn select_gear(&self, speed_mps: f64, current_gear: u8, torque_demand_nm: f64) -> u8;

    /// Operating point when the driver asks `torque_demand_nm` (at the engine shaft) and the supervisor commands
    /// `em_torque_nm` (at the EM shaft), at `speed_mps` in `gear` with state of charge `soc`.
    fn evaluate(
        &self,
        speed_mps: f64,
        gear: u8,
        torque_demand_nm: f64,
        em_torque_nm: f64,
        soc: f64,
    ) -> Candidate;

    /// The EM torque at which the EM alone meets a positive `torque_demand_nm` (engine off), if the model knows it.
    /// Default: `None` (no electric candidate).
    fn electric_torque(&self, _speed_mps: f64, _gear: u8, _torque_demand_nm: f64) -> Option<f64> {
        None
    }

    /// Whether the plant holds the engine's state and torque over a step from the command at its start (the
    /// plant's `arbitration = hold`): a supervisor that decided an operating point for another demand than the one
    /// observed then commands the EM torque that gives its engine torque. Default: `false` (the EM command is
    /// what the plant keeps).
    fn holds_engine(&self) -> bool {
        false
    }

    /// The engine torque the split leaves when the driver asks `torque_demand_nm` and the EM gives `em_torque_nm`
    /// in `gear`, and its inverse: the EM torque that leaves the engine `engine_torque_nm`. Default: `None`.
    fn engine_torque_left(
        &self,
        _gear: u8,
        _torque_demand_nm: f64,
        _em_torque_nm: f64,
    ) -> Option<f64> {
        None
    }

    /// See [`Self::engine_torque_left`].
    fn em_torque_leaving(
        &self,
        _gear: u8,
        _torque_demand_nm: f64,
        _engine_torque_nm: f64,
    ) -> Option<f64> {
        None
    }

    /// The engine's full-load torque \[N.m\] at `speed_mps` in `gear`, if the model knows it. Default: `None`.
    fn engine_full_load(&self, _speed_mps: f64, _gear: u8) -> Option<f64> {
        None
    }

    /// A copy of this model with a learner's correction of the plant applied
    /// ([`crate::plant_estimate::PlantCorrection`]); `None` when the model cannot take one (a learner then acts on
    /// the model as it is). Called once per run, never per step.
    fn corrected(&self, _correction: &PlantCorrection) -> Option<Box<dyn PowertrainModel + Send>> {
        None
    }

    /// The operating point at a split without any learned correction, for a learner's records; `None` when the
    /// model does not say.
    fn probe(
        &self,
        _speed_mps: f64,
        _gear: u8,
        _torque_demand_nm: f64,
        _em_torque_nm: f64,
        _soc: f64,
    ) -> Option<Probe> {
        None
    }
}

impl<T: PowertrainModel + ?Sized> PowertrainModel for Box<T> {
    fn initial_gear(&self) -> u8 {
        (**self).initial_gear()
    }
    fn select_gear(&self, speed_mps: f64, current_gear: u8, torque_demand_nm: f64) -> u8 {
        (**self).select_gear(speed_mps, current_gear, torque_demand_nm)
    }
    fn evaluate(
        &self,
        speed_mps: f64,
        gear: u8,
        torque_demand_nm: f64,
        em_torque_nm: f64,
        soc: f64,
    ) -> Candidate {
        (**self).evaluate(speed_mps, gear, torque_demand_nm, em_torque_nm, soc)
    }
    fn electric_torque(&self, speed_mps: f64, gear: u8, torque_demand_nm: f64) -> Option<f64> {
        (**self).electric_torque(speed_mps, gear, torque_demand_nm)
    }
    fn holds_engine(&self) -> bool {
        (**self).holds_engine()
    }
    fn engine_torque_left(
        &self,
        gear: u8,
        torque_demand_nm: f64,
        em_torque_nm: f64,
    ) -> Option<f64> {
        (**self).engine_torque_left(gear, torque_demand_nm, em_torque_nm)
    }
    fn em_torque_leaving(
        &self,
        gear: u8,
        torque_demand_nm: f64,
        engine_torque_nm: f64,
    ) -> Option<f64> {
        (**self).em_torque_leaving(gear, torque_demand_nm, engine_torque_nm)
    }
    fn engine_full_load(&self, speed_mps: f64, gear: u8) -> Option<f64> {
        (**self).engine_full_load(speed_mps, gear)
    }
    fn corrected(&self, correction: &PlantCorrection) -> Option<Box<dyn PowertrainModel + Send>> {
        (**self).corrected(correction)
    }
    fn probe(
        &self,
        speed_mps: f64,
        gear: u8,
        torque_demand_nm: f64,
        em_torque_nm: f64,
        soc: f64,
    ) -> Option<Probe> {
        (**self).probe(speed_mps, gear, torque_demand_nm, em_torque_nm, soc)
    }
}

/// Torques `k * step` for every integer k with `lo <= k * step <= hi` (anchored at 0, so 0 N.m is included whenever
/// `lo <= 0 <= hi`). With the paper's span and 1 N.m: -100, -99, ..., 250 (351 candidates).
pub fn fine_grid(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite() && step.is_finite() && step > 0.0 && lo <= hi) {
        return Vec::new();
    }
    let k0 = (lo / step).ceil() as i64;
    let k1 = (hi / step).floor() as i64;
    (k0..=k1).map(|k| k as f64 * step).collect()
}

/// An ECMS chooser over a fixed candidate set, with its own gear estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct Ecms {
    torques: Vec<f64>,
    params: RewardParams,
    gear: u8,
    fallback: usize,
    electric: bool,
}

impl Ecms {
    /// ECMS over `torques` \[N.m\] (must be non-empty) with the equivalence factors of `params`.
    pub fn new(torques: Vec<f64>, params: RewardParams) -> Self {
        let fallback = lowest_abs(&torques);
        Ecms {
            torques,
            params,
            gear: 1,
            fallback,
            electric: false,
        }
    }

    /// The candidate torques \[N.m\].
    pub fn torques(&self) -> &[f64] {
        &self.torques
    }

    /// The gear ECMS currently assumes.
    pub fn gear(&self) -> u8 {
        self.gear
    }

    /// The equivalence constants in use.
    pub fn params(&self) -> &RewardParams {
        &self.params
    }

    /// Also evaluate the model's electric torque in [`Ecms::choose_torque`] (see the module documentation).
    pub fn set_electric_candidate(&mut self, on: bool) {
        self.electric = on;
    }

    /// Whether the electric candidate is evaluated.
    pub fn electric_candidate(&self) -> bool {
        self.electric
    }

    /// Replaces the equivalence factors S_dis and S_chg (adaptive ECMS sets both to s(t) at every step).
    pub fn set_factors(&mut self, s_dis: f64, s_chg: f64) {
        self.params.s_dis = s_dis;
        self.params.s_chg = s_chg;
    }

    /// Start of an episode: back to the model's initial gear.
    pub fn reset(&mut self, model: &dyn PowertrainModel) {
        self.gear = model.initial_gear();
    }

    /// Index in [`Ecms::torques`] of the chosen EM torque (see the module's selection rule; the electric candidate
    /// is not considered here). Advances the gear estimate first.
    pub fn choose(
        &mut self,
        model: &dyn PowertrainModel,
        speed_mps: f64,
        torque_demand_nm: f64,
        soc: f64,
    ) -> usize {
        self.gear = model.select_gear(speed_mps, self.gear, torque_demand_nm);
        self.best_on_grid(model, speed_mps, torque_demand_nm, soc)
            .map_or(self.fallback, |b| b.0)
    }

    /// (index, score) of the best grid candidate, in the current gear.
    fn best_on_grid(
        &self,
        model: &dyn PowertrainModel,
        speed_mps: f64,
        torque_demand_nm: f64,
        soc: f64,
    ) -> Option<(usize, Score)> {
        let mut best: Option<(usize, Score)> = None;
        for (i, &t) in self.torques.iter().enumerate() {
            let Some(score) = self.score(model, speed_mps, torque_demand_nm, t, soc) else {
                continue;
            };
            let better = match best {
                None => true,
                Some((b, b_score)) => beats(score, t, b_score, self.torques[b]),
            };
            if better {
                best = Some((i, score));
            }
        }
        best
    }

    /// The grid candidates rules 1 and 2 consider, in the current gear (call after [`Ecms::choose`], which advances
    /// the gear): `out[i]` = the model's answer for torque i if it is feasible with a finite cost and, when some
    /// such candidate meets the demand, meets it too; else `None`. `out` must have one slot per torque. Returns
    /// the number considered. Never allocates.
    pub fn considered(
        &self,
        model: &dyn PowertrainModel,
        speed_mps: f64,
        torque_demand_nm: f64,
        soc: f64,
        out: &mut [Option<Candidate>],
    ) -> usize {
        let mut any_met = false;
        for (slot, &t) in out.iter_mut().zip(&self.torques) {
            let c = model.evaluate(speed_mps, self.gear, torque_demand_nm, t, soc);
            let ok = self.score_of(&c).is_some();
            *slot = ok.then_some(c);
            any_met |= ok && c.demand_met;
        }
        let mut n = 0;
        for slot in out.iter_mut() {
            if any_met && slot.is_some_and(|c| !c.demand_met) {
                *slot = None;
            }
            n += slot.is_some() as usize;
        }
        n
    }

    /// The score of torque `t` if it is considered at all (rule 1).
    #[inline]
    fn score(
        &self,
        model: &dyn PowertrainModel,
        speed_mps: f64,
        torque_demand_nm: f64,
        t: f64,
        soc: f64,
    ) -> Option<Score> {
        let c = model.evaluate(speed_mps, self.gear, torque_demand_nm, t, soc);
        self.score_of(&c)
    }

    /// Rule 1: a feasible candidate with a finite cost and finite wheel forces, and its score.
    #[inline]
    fn score_of(&self, c: &Candidate) -> Option<Score> {
        if !c.feasible {
            return None;
        }
        let cost = self
            .params
            .equivalent_fuel_rate_kgps(c.fuel_rate_gps, c.battery_power_w);
        let shortfall = c.shortfall_n();
        (cost.is_finite() && shortfall.is_finite() && c.wheel_force_n.is_finite()).then_some(
            Score {
                met: c.demand_met,
                shortfall,
                cost,
            },
        )
    }

    /// The chosen EM torque \[N.m\] itself (the electric candidate included when enabled).
    pub fn choose_torque(
        &mut self,
        model: &dyn PowertrainModel,
        speed_mps: f64,
        torque_demand_nm: f64,
        soc: f64,
    ) -> f64 {
        self.gear = model.select_gear(speed_mps, self.gear, torque_demand_nm);
        let grid = self.best_on_grid(model, speed_mps, torque_demand_nm, soc);
        let grid_torque = |g: Option<(usize, Score)>| {
            self.torques
                .get(g.map_or(self.fallback, |b| b.0))
                .copied()
                .unwrap_or(0.0)
        };
        if self.electric && torque_demand_nm > 0.0 {
            if let Some(te) = model.electric_torque(speed_mps, self.gear, torque_demand_nm) {
                if let Some(score) = self.score(model, speed_mps, torque_demand_nm, te, soc) {
                    let wins = match grid {
                        None => true,
                        Some((b, b_score)) => beats(score, te, b_score, self.torques[b]),
                    };
                    if wins {
                        return te;
                    }
                }
            }
        }
        grid_torque(grid)
    }
}

/// Candidate a (torque `ta`) beats b (torque `tb`): meeting the demand first; between two that miss it, the smaller
/// shortfall (the more wheel force); then the cost, then the lower |T|, then the lower (charging) T.
#[inline]
fn beats(a: Score, ta: f64, b: Score, tb: f64) -> bool {
    if a.met != b.met {
        a.met
    } else if !a.met && a.shortfall != b.shortfall {
        a.shortfall < b.shortfall
    } else if a.cost != b.cost {
        a.cost < b.cost
    } else {
        let (xa, xb) = (ta.abs(), tb.abs());
        xa < xb || (xa == xb && ta < tb)
    }
}

fn lowest_abs(torques: &[f64]) -> usize {
    let mut best = 0;
    for (i, &t) in torques.iter().enumerate() {
        let b = torques[best];
        if t.abs() < b.abs() || (t.abs() == b.abs() && t < b) {
            best = i;
        }
    }
    best
}

/// A model for the tests of the choosers built on ECMS.
#[cfg(test)]
pub(crate) mod toy {
    use super::{Candidate, PowertrainModel};

    /// Linear: engine 0.05 g/s + 0.01 g/s per N.m when running (at most 100 N.m); battery 100 W per N.m.
    pub(crate) struct Linear;

    impl PowertrainModel for Linear {
        fn select_gear(&self, _: f64, g: u8, _: f64) -> u8 {
            g
        }
        fn evaluate(&self, _v: f64, _g: u8, demand: f64, em: f64, _soc: f64) -> Candidate {
            let ice = demand - em;
            Candidate {
                fuel_rate_gps: if ice > 0.0 { 0.05 + 0.01 * ice } else { 0.0 },
                battery_power_w: 100.0 * em,
                wheel_force_n: ice.clamp(0.0, 100.0) + em,
                wheel_force_demand_n: demand,
                demand_met: (0.0..=100.0).contains(&ice),
                feasible: em.abs() <= 150.0,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    /// A toy powertrain checkable by hand. Engine: fuel = 0.01 g/s per N.m of engine torque, plus 0.5 g/s when
    /// running (torque > 0); at most 100 N.m. Engine torque = demand - EM torque. EM: battery power = 100 W per N.m
    /// (both directions, no losses); feasible for |T_em| <= 150 N.m. Gear: 1 below 5 m/s, else 2.
    struct Toy {
        gears_seen: Cell<u8>,
    }

    impl PowertrainModel for Toy {
        fn select_gear(&self, speed_mps: f64, _current: u8, _: f64) -> u8 {
            if speed_mps < 5.0 {
                1
            } else {
                2
            }
        }
        fn evaluate(&self, _v: f64, gear: u8, demand: f64, em: f64, _soc: f64) -> Candidate {
            self.gears_seen.set(gear);
            let t_ice_wanted = demand - em;
            let t_ice = t_ice_wanted.clamp(0.0, 100.0);
            let fuel = if t_ice > 0.0 { 0.5 + 0.01 * t_ice } else { 0.0 };
            Candidate {
                fuel_rate_gps: fuel,
                battery_power_w: 100.0 * em,
                wheel_force_n: t_ice + em,
                wheel_force_demand_n: demand,
                demand_met: t_ice_wanted <= 100.0,
                feasible: em.abs() <= 150.0,
            }
        }
    }

    fn toy() -> Toy {
        Toy {
            gears_seen: Cell::new(0),
        }
    }

    #[test]
    fn considered_candidates_follow_rules_one_and_two() {
        let m = toy();
        let mut e = Ecms::new(
            vec![-200.0, -50.0, 0.0, 50.0, 100.0, 200.0],
            RewardParams::default(),
        );
        let mut out = [None; 6];
        // demand 120 N.m: the engine gives at most 100, so only EM >= 20 N.m meets it; +-200 N.m infeasible
        e.choose(&m, 10.0, 120.0, 0.6);
        assert_eq!(e.considered(&m, 10.0, 120.0, 0.6, &mut out), 2);
        let kept: Vec<bool> = out.iter().map(|c| c.is_some()).collect();
        assert_eq!(kept, [false, false, false, true, true, false]);
        assert_eq!(m.gears_seen.get(), 2, "in ECMS's current gear");
        // demand 300 N.m: no feasible candidate meets it: every feasible one is considered
        assert_eq!(e.considered(&m, 10.0, 300.0, 0.6, &mut out), 4);
        assert!(out[0].is_none() && out[5].is_none());
        assert_eq!(out[2].unwrap().fuel_rate_gps, 1.5);
    }

    #[test]
    fn fine_grid_includes_zero() {
        let g = fine_grid(-100.0, 250.0, 1.0);
        assert_eq!(g.len(), 351);
        assert_eq!(g[0], -100.0);
        assert_eq!(g[100], 0.0);
        assert_eq!(g[350], 250.0);
        assert_eq!(fine_grid(-7.5, 7.5, 5.0), vec![-5.0, 0.0, 5.0]);
        assert!(fine_grid(1.0, 0.0, 1.0).is_empty());
    }

    #[test]
    fn picks_the_hand_computed_minimum() {
        // Demand 60 N.m, candidates {-20, 0, 30, 60}.
        // cost(T) = fuel/1000 + m_bat, m_bat = 3/0.95*P/42.6e6 (P>0) or 3*0.95*P/42.6e6 (P<=0), P = 100 T
        //  T=-20: engine 80 N.m -> 1.3 g/s = 1.3e-3; P=-2000 -> -1.3380e-4; total 1.16620e-3
        //  T=0:   engine 60 -> 1.1e-3; total 1.1e-3
        //  T=30:  engine 30 -> 0.8e-3; P=3000 -> +2.2239e-4; total 1.02239e-3
        //  T=60:  engine off -> 0; P=6000 -> 4.4477e-4; total 4.4477e-4   <- minimum
        let m = toy();
        let mut e = Ecms::new(vec![-20.0, 0.0, 30.0, 60.0], RewardParams::default());
        e.reset(&m);
        assert_eq!(e.choose(&m, 10.0, 60.0, 0.6), 3);
        assert_eq!(e.gear(), 2);
        assert_eq!(m.gears_seen.get(), 2, "evaluated in the gear ECMS tracked");
        // With expensive battery (S_dis = 20): T=60 costs 20/0.95*6000/42.6e6 = 2.9654e-3, T=30: 0.8e-3 + 1.4826e-3
        // = 2.2826e-3, T=0: 1.1e-3, T=-20: 1.3e-3 - 1.3380e-4 = 1.1662e-3 -> T=0 (index 1).
        let p = RewardParams {
            s_dis: 20.0,
            ..RewardParams::default()
        };
        let mut e = Ecms::new(vec![-20.0, 0.0, 30.0, 60.0], p);
        assert_eq!(e.choose(&m, 10.0, 60.0, 0.6), 1);
    }

    #[test]
    fn prefers_meeting_the_demand() {
        // Demand 180 N.m: the engine gives at most 100 N.m, so T_em >= 80 is needed.
        // T=0: engine 100 (saturated), 1.5e-3 kg/s, demand NOT met -- cheapest of all but rejected.
        // T=80: engine 100, 1.5e-3 + 3/0.95*8000/42.6e6 = 1.5e-3 + 5.9303e-4 = 2.0930e-3, met.
        // T=120: engine 60, 1.1e-3 + 3/0.95*12000/42.6e6 = 1.1e-3 + 8.8955e-4 = 1.98955e-3, met  <- chosen
        // T=200: infeasible (|T| > 150) although it would be cheaper still.
        let m = toy();
        let mut e = Ecms::new(vec![0.0, 80.0, 120.0, 200.0], RewardParams::default());
        assert_eq!(e.choose(&m, 3.0, 180.0, 0.6), 2);
        assert_eq!(e.gear(), 1);
        // If nothing meets the demand, the most wheel force, although it costs more: {0, 40, -40} at demand 300:
        // forces 100, 140, 60 N; T=0 1.5e-3 kg/s, T=40 1.5e-3 + 2.965e-4, T=-40 (charging) the cheapest -> 40.
        let mut e = Ecms::new(vec![0.0, 40.0, -40.0], RewardParams::default());
        assert_eq!(e.choose(&m, 3.0, 300.0, 0.6), 1);
        assert_eq!(e.choose_torque(&m, 3.0, 300.0, 0.6), 40.0);
        // Nothing feasible: lowest |T|
        let mut e = Ecms::new(vec![-200.0, 170.0, 160.0], RewardParams::default());
        assert_eq!(e.choose(&m, 3.0, 50.0, 0.6), 2);
    }

    #[test]
    fn overshooting_candidates_have_no_shortfall_and_rank_by_cost() {
        // The toy with "met" only when the engine's share is within [0, 100] N.m (an EM torque above the demand
        // overshoots it). Demand -50 N.m (coasting) with only {0, 100} on offer: neither meets it (both push more
        // than asked), neither falls short, so the cheaper 0 N.m wins, not the one that pushes hardest.
        struct Strict(Toy);
        impl PowertrainModel for Strict {
            fn select_gear(&self, v: f64, g: u8, d: f64) -> u8 {
                self.0.select_gear(v, g, d)
            }
            fn evaluate(&self, v: f64, g: u8, d: f64, em: f64, soc: f64) -> Candidate {
                let mut c = self.0.evaluate(v, g, d, em, soc);
                c.demand_met = (0.0..=100.0).contains(&(d - em));
                c
            }
        }
        let m = Strict(toy());
        let mut e = Ecms::new(vec![100.0, 0.0], RewardParams::default());
        assert_eq!(e.choose_torque(&m, 10.0, -50.0, 0.6), 0.0);
        // An overshoot (no shortfall) beats a shortfall: demand 300 with {40 (short by 160 N), 250 (infeasible)}
        // and demand 120 with {10 (short by 10 N), 130 (overshoots by 10 N)} -> 130.
        let mut e = Ecms::new(vec![10.0, 130.0], RewardParams::default());
        let c = m.evaluate(10.0, 2, 120.0, 10.0, 0.6);
        assert!(!c.demand_met && c.shortfall_n() == 10.0);
        let c = m.evaluate(10.0, 2, 120.0, 130.0, 0.6);
        assert!(!c.demand_met && c.shortfall_n() == 0.0);
        assert_eq!(e.choose_torque(&m, 10.0, 120.0, 0.6), 130.0);
    }

    #[test]
    fn ties_go_to_lowest_abs_torque_then_negative() {
        struct Flat;
        impl PowertrainModel for Flat {
            fn select_gear(&self, _: f64, g: u8, _: f64) -> u8 {
                g
            }
            fn evaluate(&self, _: f64, _: u8, _: f64, _: f64, _: f64) -> Candidate {
                Candidate {
                    fuel_rate_gps: 1.0,
                    battery_power_w: 0.0,
                    wheel_force_n: 0.0,
                    wheel_force_demand_n: 0.0,
                    demand_met: true,
                    feasible: true,
                }
            }
        }
        let mut e = Ecms::new(
            vec![-30.0, 20.0, -10.0, 10.0, 40.0],
            RewardParams::default(),
        );
        assert_eq!(
            e.choose(&Flat, 1.0, 10.0, 0.5),
            2,
            "-10 and +10 tie on |T|: -10"
        );
        let mut e = Ecms::new(fine_grid(-100.0, 250.0, 1.0), RewardParams::default());
        assert_eq!(e.choose_torque(&Flat, 1.0, 10.0, 0.5), 0.0);
    }

    #[test]
    fn electric_candidate_switches_the_engine_off() {
        // Toy with an electric torque: demand 60.4 N.m; on the 1 N.m grid T = 60 leaves 0.4 N.m to the engine
        // (0.5 + 0.004 g/s), T = 61 overshoots (demand not met). The electric candidate 60.4 (engine off):
        // 3/0.95 * 6040/42.6e6 = 4.4774e-4 kg/s against T = 60: 5.04e-4 + 4.4477e-4 = 9.4877e-4 -> 60.4.
        struct Ev(Toy);
        impl PowertrainModel for Ev {
            fn select_gear(&self, v: f64, g: u8, d: f64) -> u8 {
                self.0.select_gear(v, g, d)
            }
            fn evaluate(&self, v: f64, g: u8, d: f64, em: f64, soc: f64) -> Candidate {
                let mut c = self.0.evaluate(v, g, d, em, soc);
                c.demand_met = d - em >= -1e-9 && d - em <= 100.0;
                c
            }
            fn electric_torque(&self, _: f64, _: u8, d: f64) -> Option<f64> {
                Some(d)
            }
        }
        let m = Ev(toy());
        let mut e = Ecms::new(fine_grid(-100.0, 250.0, 1.0), RewardParams::default());
        assert_eq!(e.choose_torque(&m, 10.0, 60.4, 0.6), 60.0, "off by default");
        e.set_electric_candidate(true);
        assert_eq!(e.choose_torque(&m, 10.0, 60.4, 0.6), 60.4);
        assert_eq!(
            e.choose(&m, 10.0, 60.4, 0.6),
            160,
            "choose() stays on the grid"
        );
        // Expensive discharge and no charging credit (S_dis = 20, S_chg = 0): the electric candidate costs
        // 20/0.95 * 6040/42.6e6 = 2.985e-3 kg/s, the engine alone 1.104e-3 (T = 1: 1.094e-3 + 4.94e-5) -> T = 0.
        e.set_factors(20.0, 0.0);
        assert_eq!(e.choose_torque(&m, 10.0, 60.4, 0.6), 0.0);
        // No model support: unchanged.
        e.set_factors(3.0, 3.0);
        assert_eq!(e.choose_torque(&toy(), 10.0, 60.4, 0.6), 61.0);
    }

    #[test]
    fn fine_grid_minimum_of_the_toy() {
        // Demand 60, 1 N.m grid: for 0 < T < 60 the engine runs: cost = (0.5 + 0.01 (60-T))e-3 + 3/0.95*100T/42.6e6,
        // d/dT = -1e-5 + 7.413e-6 < 0, so decreasing up to T = 59 (cost 0.51e-3 + 4.3733e-4 = 9.4733e-4);
        // at T = 60 the engine is off: 4.4477e-4; above 60 the engine stays off (torque clamped at 0) and the
        // battery cost grows. Charging (T < 0) costs more fuel. Minimum: T = 60.
        let m = toy();
        let mut e = Ecms::new(fine_grid(-100.0, 250.0, 1.0), RewardParams::default());
        assert_eq!(e.choose_torque(&m, 10.0, 60.0, 0.6), 60.0);
    }
}
