//! ECMS's model of the vehicle is the physics crate's quasi-static powertrain: the same maps, limits and split as the
//! plant, so ECMS evaluates each candidate exactly as the plant will apply it.

use crate::ecms::{Candidate, PowertrainModel, Probe};
use crate::plant_estimate::PlantCorrection;
use hevsim_powertrain::params::Arbitration;
use hevsim_powertrain::powertrain::{OperatingPoint, Powertrain};

/// Whether ECMS may choose the supervisor's torque at this operating point: a torque the EM or battery limits would
/// cut down is not feasible as such, since ECMS would be ranking a split the plant does not apply. A torque the
/// plant's demand priority overrides (it overshoots the demand, or leaves the engine more than its full load) is
/// feasible: the operating point is the arbitrated one, exactly what the plant applies, so ECMS ranks the real
/// outcome (on a coarse grid, a torque above the demand is how it reaches the engine-off point).
#[inline]
fn feasible(op: &OperatingPoint) -> bool {
    !op.em_limited
}

#[inline]
fn candidate(op: &OperatingPoint, fuel_rate_gps: f64) -> Candidate {
    Candidate {
        fuel_rate_gps,
        battery_power_w: op.battery_power_w,
        wheel_force_n: op.wheel_force,
        wheel_force_demand_n: op.wheel_force_demand,
        demand_met: op.demand_met,
        feasible: feasible(op),
    }
}

impl PowertrainModel for Powertrain {
    fn select_gear(&self, speed_mps: f64, current_gear: u8, torque_demand_nm: f64) -> u8 {
        Powertrain::select_gear(self, speed_mps, current_gear, torque_demand_nm)
    }

    /// Feasibility is `feasible`; the wheel forces are the operating point's (powertrain force and the force the
    /// demand asks for), which rank the candidates when none meets the demand.
    fn evaluate(
        &self,
        speed_mps: f64,
        gear: u8,
        torque_demand_nm: f64,
        em_torque_nm: f64,
        soc: f64,
    ) -> Candidate {
        let op = self.operating_point(speed_mps, gear, torque_demand_nm, em_torque_nm, soc);
        candidate(&op, op.fuel_rate_gps)
    }

    /// The plant's `arbitration = hold` fixes the engine at each step start.
    fn holds_engine(&self) -> bool {
        self.params.arbitration == Arbitration::Hold
    }

    /// The split's engine torque ([`Powertrain::engine_need`]) and its inverse.
    fn engine_torque_left(
        &self,
        gear: u8,
        torque_demand_nm: f64,
        em_torque_nm: f64,
    ) -> Option<f64> {
        Some(self.engine_need(gear, torque_demand_nm, em_torque_nm))
    }

    fn em_torque_leaving(
        &self,
        gear: u8,
        torque_demand_nm: f64,
        engine_torque_nm: f64,
    ) -> Option<f64> {
        Some(self.em_for_engine_torque(gear, torque_demand_nm, engine_torque_nm))
    }

    fn engine_full_load(&self, speed_mps: f64, gear: u8) -> Option<f64> {
        Some(self.engine_max_torque(self.transmission_input_speed(speed_mps, gear)))
    }

    /// The EM torque whose wheel force equals the demand's (`Wheel` split), nudged up by 1e-10 N.m (+1e-12
    /// relative) so that rounding cannot leave the engine a positive demand of 1e-14 N.m (it would run at its idle
    /// fuel rate); the overshoot is far inside the split's 1e-9 "demand met" tolerance.
    fn electric_torque(&self, _speed_mps: f64, gear: u8, torque_demand_nm: f64) -> Option<f64> {
        if torque_demand_nm.is_nan() || torque_demand_nm <= 0.0 {
            return None;
        }
        let t = self.em_torque_for_input_torque(gear, torque_demand_nm);
        Some(t + 1e-10 + 1e-12 * t.abs())
    }

    /// The correction's ρ scales the EM's reduction-gear efficiency (the EM's torque at the wheels, motoring ×ρ and
    /// generating ÷ρ); its fuel residual is added wherever the engine runs.
    fn corrected(&self, correction: &PlantCorrection) -> Option<Box<dyn PowertrainModel + Send>> {
        Some(Box::new(CorrectedPowertrain::new(self, correction)))
    }

    fn probe(
        &self,
        speed_mps: f64,
        gear: u8,
        torque_demand_nm: f64,
        em_torque_nm: f64,
        soc: f64,
    ) -> Option<Probe> {
        let op = self.operating_point(speed_mps, gear, torque_demand_nm, em_torque_nm, soc);
        Some(Probe {
            engine_on: op.engine_on,
            engine_speed: op.engine_speed,
            engine_torque: op.engine_torque,
            fuel_rate_gps: op.fuel_rate_gps,
            em_speed: op.em_speed,
            em_torque: op.em_torque,
            battery_power_w: op.battery_power_w,
        })
    }
}

/// Our powertrain with a learner's correction of the plant ([`PlantCorrection`]): what the `supervisor` acts on
/// where its model does not describe the plant.
#[derive(Debug, Clone)]
pub struct CorrectedPowertrain {
    pt: Powertrain,
    correction: PlantCorrection,
}

impl CorrectedPowertrain {
    /// `base` with `correction`, ρ applied to `base`'s own EM gear efficiency.
    pub fn new(base: &Powertrain, correction: &PlantCorrection) -> Self {
        let mut params = base.params.clone();
        params.em_mech_efficiency *= correction.em_effectiveness;
        CorrectedPowertrain {
            pt: Powertrain::new(params, base.maps.clone()),
            correction: *correction,
        }
    }

    pub fn correction(&self) -> &PlantCorrection {
        &self.correction
    }
}

impl PowertrainModel for CorrectedPowertrain {
    fn select_gear(&self, speed_mps: f64, current_gear: u8, torque_demand_nm: f64) -> u8 {
        PowertrainModel::select_gear(&self.pt, speed_mps, current_gear, torque_demand_nm)
    }

    fn evaluate(
        &self,
        speed_mps: f64,
        gear: u8,
        torque_demand_nm: f64,
        em_torque_nm: f64,
        soc: f64,
    ) -> Candidate {
        let op = self
            .pt
            .operating_point(speed_mps, gear, torque_demand_nm, em_torque_nm, soc);
        let fuel = if op.engine_on {
            op.fuel_rate_gps
                + self.correction.bounded_fuel_residual(
                    op.engine_speed,
                    op.engine_torque,
                    op.fuel_rate_gps,
                )
        } else {
            op.fuel_rate_gps
        };
        candidate(&op, fuel)
    }

    fn holds_engine(&self) -> bool {
        PowertrainModel::holds_engine(&self.pt)
    }

    fn engine_torque_left(
        &self,
        gear: u8,
        torque_demand_nm: f64,
        em_torque_nm: f64,
    ) -> Option<f64> {
        PowertrainModel::engine_torque_left(&self.pt, gear, torque_demand_nm, em_torque_nm)
    }

    fn em_torque_leaving(
        &self,
        gear: u8,
        torque_demand_nm: f64,
        engine_torque_nm: f64,
    ) -> Option<f64> {
        PowertrainModel::em_torque_leaving(&self.pt, gear, torque_demand_nm, engine_torque_nm)
    }

    fn engine_full_load(&self, speed_mps: f64, gear: u8) -> Option<f64> {
        PowertrainModel::engine_full_load(&self.pt, speed_mps, gear)
    }

    fn electric_torque(&self, speed_mps: f64, gear: u8, torque_demand_nm: f64) -> Option<f64> {
        PowertrainModel::electric_torque(&self.pt, speed_mps, gear, torque_demand_nm)
    }

    /// A correction replaces this one (it is of the plant, estimated against the uncorrected model's ρ = 1).
    fn corrected(&self, correction: &PlantCorrection) -> Option<Box<dyn PowertrainModel + Send>> {
        let mut base = self.pt.params.clone();
        base.em_mech_efficiency /= self.correction.em_effectiveness;
        let base = Powertrain::new(base, self.pt.maps.clone());
        Some(Box::new(CorrectedPowertrain::new(&base, correction)))
    }

    fn probe(
        &self,
        speed_mps: f64,
        gear: u8,
        torque_demand_nm: f64,
        em_torque_nm: f64,
        soc: f64,
    ) -> Option<Probe> {
        PowertrainModel::probe(
            &self.pt,
            speed_mps,
            gear,
            torque_demand_nm,
            em_torque_nm,
            soc,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::aecms::{AdaptiveEcms, AecmsParams};
    use crate::ecms::{fine_grid, Ecms};
    use crate::reward::RewardParams;
    use hevsim_powertrain::{Maps, PlantParams};

    fn powertrain() -> Powertrain {
        Powertrain::new(PlantParams::default(), Maps::embedded_arc())
    }

    /// The gear the shift logic settles in at `v` and `demand`, from 1st (as ECMS's estimate after repeated steps).
    fn gear_at(pt: &Powertrain, v: f64, demand: f64) -> u8 {
        (0..8).fold(1, |g, _| PowertrainModel::select_gear(pt, v, g, demand))
    }

    /// Checks the chosen torque `t` against every grid torque (and the electric one) at one point: if a feasible
    /// candidate meets the demand, `t` meets it; else no feasible candidate delivers more wheel force (up to the
    /// demand) than `t`. Returns whether the demand could be met.
    fn check_choice(pt: &Powertrain, v: f64, demand: f64, soc: f64, t: f64, who: &str) -> bool {
        let g = gear_at(pt, v, demand);
        let chosen = PowertrainModel::evaluate(pt, v, g, demand, t, soc);
        assert!(
            chosen.feasible,
            "{who} at {v} m/s, SOC {soc}: chose {t} N.m, infeasible"
        );
        let mut others = fine_grid(-100.0, 250.0, 1.0);
        others.extend(PowertrainModel::electric_torque(pt, v, g, demand));
        let feasible: Vec<Candidate> = others
            .iter()
            .map(|&x| PowertrainModel::evaluate(pt, v, g, demand, x, soc))
            .filter(|c| c.feasible)
            .collect();
        let can_meet = feasible.iter().any(|c| c.demand_met);
        if can_meet {
            assert!(
                chosen.demand_met,
                "{who} at {v} m/s, SOC {soc}: chose {t} N.m, which misses a feasible demand"
            );
        } else {
            let best = feasible
                .iter()
                .map(|c| c.shortfall_n())
                .fold(f64::INFINITY, f64::min);
            assert_eq!(
                chosen.shortfall_n(),
                best,
                "{who} at {v} m/s, SOC {soc}: chose {t} N.m, short by {} N where {best} N was possible",
                chosen.shortfall_n()
            );
        }
        can_meet
    }

    #[test]
    fn full_demand_gets_the_most_wheel_force_on_the_real_powertrain() {
        // 400 N.m (full accelerator) at 15 m/s in second gear asks 7.9 kN: even the grid's largest EM torque
        // (250 N.m) with the engine at full load falls short. At 36 m/s (130 km/h) with SOC 0.31 the battery's
        // window caps the EM near 124 N.m: no candidate meets the demand either. Ranked by cost, both chose the
        // generator (-100 N.m), which has the engine's same full-load fuel rate and a charging credit. (The plant's
        // demand priority now raises any such command to the most assist the EM allows, so what is checked is the
        // torque the plant applies for ECMS's choice.) The speed-only schedule keeps 2nd at 15 m/s whatever the demand
        // (kick-down from 1st would hold 1st, where 400 N.m asks 14.4 kN).
        let speed_only = Powertrain::new(
            PlantParams {
                shift_logic: hevsim_powertrain::ShiftLogic::Speed,
                ..PlantParams::default()
            },
            Maps::embedded_arc(),
        );
        for (v, soc) in [(15.0, 0.6), (36.0, 0.31)] {
            let pt = &speed_only;
            let mut e = Ecms::new(fine_grid(-100.0, 250.0, 1.0), RewardParams::default());
            e.set_electric_candidate(true);
            e.reset(pt);
            let t = (0..8).fold(0.0, |_, _| e.choose_torque(pt, v, 400.0, soc));
            let applied = pt
                .operating_point(v, gear_at(pt, v, 400.0), 400.0, t, soc)
                .em_torque;
            assert!(
                applied > 100.0,
                "ECMS at {v} m/s, SOC {soc}: {t} N.m applied as {applied} N.m"
            );
            // At 15 m/s the arbitration's EM torque goes beyond the grid's 250 N.m and meets the demand; at 36 m/s
            // and SOC 0.31 the battery's window cannot.
            assert_eq!(
                check_choice(pt, v, 400.0, soc, t, "ECMS"),
                v < 20.0,
                "at {v} m/s, SOC {soc}"
            );
        }
        // Over speeds and states of charge, ECMS and adaptive ECMS at full and at partial demand.
        let pt = powertrain();
        let mut unmet = 0;
        for v in [2.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 36.0, 42.0] {
            for soc in [0.3, 0.305, 0.31, 0.35, 0.5, 0.6, 0.85, 0.9] {
                for demand in [400.0, 250.0, 120.0] {
                    let mut e = Ecms::new(fine_grid(-100.0, 250.0, 1.0), RewardParams::default());
                    e.set_electric_candidate(true);
                    let mut a = AdaptiveEcms::new(
                        fine_grid(-100.0, 250.0, 1.0),
                        RewardParams::default(),
                        AecmsParams::default(),
                    );
                    e.reset(&pt);
                    a.reset(&pt);
                    let (mut te, mut ta) = (0.0, 0.0);
                    for _ in 0..8 {
                        te = e.choose_torque(&pt, v, demand, soc);
                        ta = a.choose_torque(&pt, v, demand, soc);
                    }
                    unmet += !check_choice(&pt, v, demand, soc, te, "ECMS") as usize;
                    check_choice(&pt, v, demand, soc, ta, "adaptive ECMS");
                }
            }
        }
        assert!(
            unmet > 10,
            "the sweep reaches points where the demand cannot be met ({unmet})"
        );
    }

    #[test]
    fn electric_torque_switches_the_engine_off_and_meets_the_demand() {
        let pt = Powertrain::new(PlantParams::default(), Maps::embedded_arc());
        for (v, gear, dmd) in [
            (3.0, 1, 40.0),
            (12.0, 2, 17.3),
            (25.0, 4, 55.55),
            (8.0, 1, 1e-3),
        ] {
            let t = PowertrainModel::electric_torque(&pt, v, gear, dmd).unwrap();
            let op = pt.operating_point(v, gear, dmd, t, 0.6);
            assert!(!op.engine_on && op.fuel_rate_gps == 0.0, "{v} {gear} {dmd}");
            assert!(op.demand_met && !op.em_limited);
            assert!((op.wheel_force - op.wheel_force_demand).abs() < 1e-6);
        }
        assert_eq!(PowertrainModel::electric_torque(&pt, 5.0, 1, 0.0), None);
    }
}
