//! ECMS at a fraction of the grid's cost: the equivalent fuel rate minimised by a golden-section search over the EM command
//! of the engine-on range, plus the points a search cannot find, instead of a scan of a 1 N.m grid.
//!
//! The 1 N.m grid of [`crate::ecms`] evaluates 352 operating points per step: far too many for a supervisor whose
//! step is meant to stay near a microsecond. With the engine running, the equivalent fuel rate of the shipped powertrain
//! is unimodal in the EM command (the engine's fuel rate grows about linearly with its torque at a given speed, the
//! battery's equivalent fuel is convex in its power), so a golden-section search, finished by one parabolic step,
//! finds the minimum of that range to a fraction of a N.m in [`DEFAULT_ITERATIONS`] + 3 evaluations. The range is
//! cut at the command that leaves the engine its full load: below it the plant raises the EM until it gives the
//! rest, so every command there is the same operating point, a plateau a golden search would wander along.
//!
//! Candidates of their own: EM 0, the electric torque (engine off, where the engine's fuel rate drops to zero) and
//! the engine at full load. Selection follows the rule of [`crate::ecms`]: a candidate that meets the driver's
//! demand beats one that does not, then the smaller shortfall of wheel force, then the lower equivalent fuel rate,
//! then the lower |torque|.
//!
//! Where the cost is not unimodal (a plant model with a very irregular fuel map) the search still returns a
//! feasible local minimum of the engine-on range; [`crate::ecms::Ecms`] remains the exhaustive reference.

use crate::ecms::{Candidate, PowertrainModel};
use crate::error::ControlError;
use crate::reward::RewardParams;

/// Golden-section iterations after the two initial points, followed by one parabolic step: at most 2 + 8 + 1
/// evaluations of the engine-on range and 3 candidates of their own per step. Each evaluation costs the step about
/// as much as one operating point of the grid; more iterations buy hundredths of a percent of economy for a longer step (docs/controller.md, "The `supervisor`
/// strategy").
pub const DEFAULT_ITERATIONS: usize = 8;

/// 1/φ.
const INV_PHI: f64 = 0.618_033_988_749_894_9;

/// A candidate's rank key (the selection rule of the module).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Score {
    met: bool,
    shortfall: f64,
    cost: f64,
}

impl Score {
    /// One number for the search, lower is better: the rule's order, for points of the same interval.
    fn scalar(self) -> f64 {
        if self.met {
            self.cost
        } else {
            1e6 + self.shortfall
        }
    }
}

/// `a` (torque `ta`) beats `b` (torque `tb`): the rule of [`crate::ecms`].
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

/// Whether the golden section keeps `[a, x2]` (true) or `[x1, b]` (false), from the keys `k1` at `x1` and `k2` at
/// `x2 > x1`. Lower key: its side. Equal finite keys are the plateau of the saturated engine: below the command that
/// leaves the engine its full load, the plant raises the EM until it gives the rest, so every such command is the
/// same operating point; the minimum is above it. Both infeasible: the EM or battery limit of the side the points
/// lie on (discharge above 0, charge below), so the search moves towards 0.
#[inline]
fn keep_lower(k1: f64, k2: f64, x1: f64) -> bool {
    if k1 != k2 {
        k1 < k2
    } else {
        !k1.is_finite() && x1 >= 0.0
    }
}

/// The vertex of the parabola through the lowest of `points` (sorted by position) and its two neighbours, if the
/// lowest is interior, all three keys are costs of candidates that meet the demand (below the shortfall keys of
/// [`Score::scalar`]) and the parabola opens upwards; `None` otherwise.
fn parabola_vertex(points: [(f64, f64); 4]) -> Option<f64> {
    let m = (1..3).min_by(|&i, &j| points[i].1.total_cmp(&points[j].1))?;
    let ((x0, k0), (x1, k1), (x2, k2)) = (points[m - 1], points[m], points[m + 1]);
    if ![k0, k1, k2].iter().all(|k| k.is_finite() && *k < 1e6) || k1 > k0 || k1 > k2 {
        return None;
    }
    let (d0, d2) = (x1 - x0, x1 - x2);
    let den = d0 * (k1 - k2) - d2 * (k1 - k0);
    if den == 0.0 || !den.is_finite() {
        return None;
    }
    let x = x1 - 0.5 * (d0 * d0 * (k1 - k2) - d2 * d2 * (k1 - k0)) / den;
    (x > x0 && x < x2 && x != x1).then_some(x)
}

/// What the search chose at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Choice {
    /// The EM command \[N.m\].
    pub torque_nm: f64,
    /// The choice leaves the engine nothing to do (the electric torque, or no demand with no charging).
    pub engine_off: bool,
    /// The model's answer for the chosen torque (None at rest with no demand, or when no candidate was feasible:
    /// then the torque is 0).
    pub candidate: Option<Candidate>,
}

/// ECMS by golden-section search, with its own gear estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct EngineTorqueSearch {
    lo: f64,
    hi: f64,
    iterations: usize,
    gear: u8,
    /// The plant's gear read for the coming choice ([`Self::observe_gear`]).
    observed_gear: Option<u8>,
}

impl EngineTorqueSearch {
    /// A search over EM commands in `[lo, hi]` \[N.m\] (must contain 0) with `iterations` golden-section steps.
    pub fn new(lo: f64, hi: f64, iterations: usize) -> Result<Self, ControlError> {
        if !(lo.is_finite() && hi.is_finite() && lo <= 0.0 && hi >= 0.0 && lo < hi) {
            return Err(ControlError::setting(
                "supervisor_em_span",
                if lo.is_finite() { hi } else { lo },
                format!("the EM command span [{lo}, {hi}] N.m must be finite and contain 0"),
            ));
        }
        if !(1..=64).contains(&iterations) {
            return Err(ControlError::setting(
                "supervisor_search_iterations",
                iterations as f64,
                "must be within [1, 64]",
            ));
        }
        Ok(EngineTorqueSearch {
            lo,
            hi,
            iterations,
            gear: 1,
            observed_gear: None,
        })
    }

    /// The gear the search assumes (advanced by the last [`Self::choose`]).
    pub fn gear(&self) -> u8 {
        self.gear
    }

    /// The EM command span \[N.m\].
    pub fn span(&self) -> (f64, f64) {
        (self.lo, self.hi)
    }

    /// Start of an episode: the model's initial gear.
    pub fn reset(&mut self, model: &dyn PowertrainModel) {
        self.gear = model.initial_gear();
        self.observed_gear = None;
    }

    /// The plant's gear as the controller reads it: the next [`Self::choose`] uses it instead of advancing the
    /// model's shift schedule (0: not read, the schedule decides).
    pub fn observe_gear(&mut self, gear: u8) {
        self.observed_gear = (gear > 0).then_some(gear);
    }

    #[inline]
    fn score(
        &self,
        model: &dyn PowertrainModel,
        v: f64,
        d: f64,
        t: f64,
        soc: f64,
        params: &RewardParams,
    ) -> (Option<Score>, Candidate) {
        let c = model.evaluate(v, self.gear, d, t, soc);
        if !c.feasible {
            return (None, c);
        }
        let cost = params.equivalent_fuel_rate_kgps(c.fuel_rate_gps, c.battery_power_w);
        let shortfall = c.shortfall_n();
        let ok = cost.is_finite() && shortfall.is_finite() && c.wheel_force_n.is_finite();
        (
            ok.then_some(Score {
                met: c.demand_met,
                shortfall,
                cost,
            }),
            c,
        )
    }

    /// The EM command minimising the equivalent fuel rate with the factors of `params`, at the observation
    /// (speed \[m/s\], torque demand \[N.m\], SOC). Advances the gear estimate first.
    pub fn choose(
        &mut self,
        model: &dyn PowertrainModel,
        speed_mps: f64,
        torque_demand_nm: f64,
        soc: f64,
        params: &RewardParams,
    ) -> Choice {
        self.gear = match self.observed_gear.take() {
            Some(g) => g,
            None => model.select_gear(speed_mps, self.gear, torque_demand_nm),
        };
        let (v, d) = (speed_mps, torque_demand_nm);
        // At rest with no demand there is nothing to decide: with the EM at standstill no command charges (its power
        // is its losses), so any engine torque is fuel for nothing and EM 0, which costs nothing, is the minimum.
        if v <= 0.0 && d <= 0.0 {
            return Choice {
                torque_nm: 0.0,
                engine_off: true,
                candidate: None,
            };
        }
        type Best = Option<(Score, f64, Candidate)>;
        let mut best: Best = None;
        let consider = |best: &mut Best, s: Option<Score>, t: f64, c: Candidate| {
            if let Some(s) = s {
                if best.is_none_or(|(b, tb, _)| beats(s, t, b, tb)) {
                    *best = Some((s, t, c));
                }
            }
        };
        let (s0, c0) = self.score(model, v, d, 0.0, soc, params);
        consider(&mut best, s0, 0.0, c0);
        // The engine-on range: EM commands below the electric torque (above it the engine is off).
        let mut top = if d > 0.0 { self.hi } else { 0.0 };
        let electric = if d > 0.0 {
            model.electric_torque(v, self.gear, d)
        } else {
            None
        };
        if let Some(te) = electric {
            if te >= self.lo && te <= self.hi {
                let (s, c) = self.score(model, v, d, te, soc, params);
                consider(&mut best, s, te, c);
            }
            top = top.min(te);
        }
        // Below the command that leaves the engine its full load every command is the same operating point (the
        // plant raises the EM): the search starts there, and that point is a candidate of its own.
        let mut bottom = self.lo;
        if let (Some(full), true) = (model.engine_full_load(v, self.gear), d > 0.0 || top <= 0.0) {
            if let Some(t_full) = model.em_torque_leaving(self.gear, d, full) {
                if t_full > bottom && t_full < top {
                    bottom = t_full;
                    let (s, c) = self.score(model, v, d, t_full, soc, params);
                    consider(&mut best, s, t_full, c);
                }
            }
        }
        let (mut a, mut b) = (bottom, top);
        if b - a > 1e-6 {
            let key = |x: f64| -> (f64, Option<Score>, Candidate) {
                let (s, c) = self.score(model, v, d, x, soc, params);
                (s.map_or(f64::INFINITY, Score::scalar), s, c)
            };
            let mut x1 = b - INV_PHI * (b - a);
            let mut x2 = a + INV_PHI * (b - a);
            let mut k1 = key(x1);
            let mut k2 = key(x2);
            let mut found: (f64, Option<Score>, f64, Candidate) = if k1.0 <= k2.0 {
                (k1.0, k1.1, x1, k1.2)
            } else {
                (k2.0, k2.1, x2, k2.2)
            };
            // Keys at the bracket's ends once an interior point became one (infinite: not evaluated).
            let (mut ka, mut kb) = (f64::INFINITY, f64::INFINITY);
            for _ in 0..self.iterations {
                if keep_lower(k1.0, k2.0, x1) {
                    b = x2;
                    kb = k2.0;
                    x2 = x1;
                    k2 = k1;
                    x1 = b - INV_PHI * (b - a);
                    k1 = key(x1);
                    if k1.0 < found.0 {
                        found = (k1.0, k1.1, x1, k1.2);
                    }
                } else {
                    a = x1;
                    ka = k1.0;
                    x1 = x2;
                    k1 = k2;
                    x2 = a + INV_PHI * (b - a);
                    k2 = key(x2);
                    if k2.0 < found.0 {
                        found = (k2.0, k2.1, x2, k2.2);
                    }
                }
            }
            // One parabolic step through the best point and its neighbours, when all three meet the demand: near
            // a smooth minimum it lands much closer than further golden sections would.
            if let Some(x) = parabola_vertex([(a, ka), (x1, k1.0), (x2, k2.0), (b, kb)]) {
                let k = key(x);
                if k.0 < found.0 {
                    found = (k.0, k.1, x, k.2);
                }
            }
            consider(&mut best, found.1, found.2, found.3);
        }
        match best {
            Some((_, t, c)) => Choice {
                torque_nm: t,
                engine_off: c.fuel_rate_gps == 0.0,
                candidate: Some(c),
            },
            None => Choice {
                torque_nm: 0.0,
                engine_off: false,
                candidate: None,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ecms::{fine_grid, Ecms};

    /// Engine 0.3 g/s idle + a convex fuel rate in its torque (at most 100 N.m), EM: 100 W per N.m, |T| <= 150.
    struct Convex;

    impl PowertrainModel for Convex {
        fn select_gear(&self, _: f64, g: u8, _: f64) -> u8 {
            g
        }
        fn evaluate(&self, _v: f64, _g: u8, demand: f64, em: f64, _soc: f64) -> Candidate {
            let want = demand - em;
            let ice = want.clamp(0.0, 100.0);
            Candidate {
                fuel_rate_gps: if ice > 0.0 {
                    0.3 + 0.006 * ice + 4e-5 * ice * ice
                } else {
                    0.0
                },
                battery_power_w: 100.0 * em,
                wheel_force_n: ice + em,
                wheel_force_demand_n: demand,
                demand_met: want <= 100.0 + 1e-9,
                feasible: em.abs() <= 150.0,
            }
        }
        fn electric_torque(&self, _: f64, _: u8, d: f64) -> Option<f64> {
            Some(d)
        }
    }

    #[test]
    fn finds_the_fine_grids_minimum_within_a_hundredth_of_a_percent() {
        let p = RewardParams::default();
        let mut s = EngineTorqueSearch::new(-100.0, 250.0, 12).unwrap();
        let mut e = Ecms::new(fine_grid(-100.0, 250.0, 1.0), p.clone());
        e.set_electric_candidate(true);
        for &(d, soc) in &[
            (30.0, 0.6),
            (80.0, 0.6),
            (130.0, 0.6),
            (0.0, 0.6),
            (60.0, 0.6),
        ] {
            for factor in [1.0, 3.0, 6.0] {
                let mut q = p.clone();
                q.s_dis = factor;
                q.s_chg = factor;
                e.set_factors(factor, factor);
                let c = s.choose(&Convex, 10.0, d, soc, &q);
                let t_grid = e.choose_torque(&Convex, 10.0, d, soc);
                let cost = |t: f64| {
                    let c = Convex.evaluate(10.0, 1, d, t, soc);
                    q.equivalent_fuel_rate_kgps(c.fuel_rate_gps, c.battery_power_w)
                };
                assert!(
                    cost(c.torque_nm) <= cost(t_grid) + 1e-4 * cost(t_grid).abs().max(1e-6),
                    "demand {d}, s {factor}: search {} ({}) against grid {t_grid} ({})",
                    c.torque_nm,
                    cost(c.torque_nm),
                    cost(t_grid)
                );
            }
        }
    }

    #[test]
    fn electric_choice_is_flagged_engine_off() {
        // cheap battery: all electric
        let q = RewardParams {
            s_dis: 0.5,
            s_chg: 0.5,
            ..RewardParams::default()
        };
        let mut s = EngineTorqueSearch::new(-100.0, 250.0, 8).unwrap();
        let c = s.choose(&Convex, 10.0, 50.0, 0.6, &q);
        assert_eq!(c.torque_nm, 50.0);
        assert!(c.engine_off);
        // dear battery: the engine runs
        let q = RewardParams {
            s_dis: 8.0,
            s_chg: 8.0,
            ..RewardParams::default()
        };
        let c = s.choose(&Convex, 10.0, 50.0, 0.6, &q);
        assert!(!c.engine_off && c.torque_nm < 50.0, "{c:?}");
    }

    #[test]
    fn the_parabolic_step_lands_on_a_quadratic_minimum_and_only_inside() {
        let q = |x: f64| 2.0 * (x - 3.7) * (x - 3.7) + 1.0;
        let pts = [(0.0, q(0.0)), (2.0, q(2.0)), (5.0, q(5.0)), (9.0, q(9.0))];
        let x = parabola_vertex(pts).unwrap();
        assert!((x - 3.7).abs() < 1e-12, "{x}");
        // the lowest at an end, a shortfall key, a key not evaluated: no step
        assert_eq!(
            parabola_vertex([(0.0, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, 4.0)]),
            None
        );
        assert_eq!(
            parabola_vertex([(0.0, 1e6 + 5.0), (1.0, 0.5), (2.0, 0.7), (3.0, 1.0)]),
            None
        );
        assert_eq!(
            parabola_vertex([(0.0, f64::INFINITY), (1.0, 0.5), (2.0, 0.7), (3.0, 1.0)]),
            None
        );
    }

    #[test]
    fn a_plateau_moves_the_search_up_and_infeasible_points_towards_zero() {
        assert!(keep_lower(1.0, 2.0, -5.0));
        assert!(!keep_lower(2.0, 1.0, -5.0));
        assert!(
            !keep_lower(1.5, 1.5, -5.0),
            "equal costs: the saturated engine's plateau lies below"
        );
        assert!(
            keep_lower(f64::INFINITY, f64::INFINITY, 10.0),
            "both discharge too much: move down"
        );
        assert!(
            !keep_lower(f64::INFINITY, f64::INFINITY, -10.0),
            "both charge too much: move up"
        );
    }

    #[test]
    fn bad_settings_name_the_setting() {
        let e = EngineTorqueSearch::new(10.0, 250.0, 8)
            .unwrap_err()
            .to_string();
        assert!(e.contains("supervisor_em_span"), "{e}");
        let e = EngineTorqueSearch::new(-100.0, 250.0, 0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("supervisor_search_iterations"), "{e}");
    }
}
