//! ECMS's model of the vehicle is the physics crate's quasi-static powertrain: the same maps, limits and split as the
//! plant, so ECMS evaluates each candidate exactly as the plant will apply it.

use crate::ecms::{Candidate, PowertrainModel};
use hevsim_powertrain::powertrain::Powertrain;

impl PowertrainModel for Powertrain {
    fn select_gear(&self, speed_mps: f64, current_gear: u8) -> u8 {
        Powertrain::select_gear(self, speed_mps, current_gear)
    }

    /// A candidate the EM or battery limits would cut down is not feasible as such: ECMS would be choosing a torque
    /// the plant does not apply.
    fn evaluate(
        &self,
        speed_mps: f64,
        gear: u8,
        torque_demand_nm: f64,
        em_torque_nm: f64,
        soc: f64,
    ) -> Candidate {
        let op = self.operating_point(speed_mps, gear, torque_demand_nm, em_torque_nm, soc);
        Candidate {
            fuel_rate_gps: op.fuel_rate_gps,
            battery_power_w: op.battery_power_w,
            demand_met: op.demand_met,
            feasible: !op.em_limited,
        }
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use hevsim_powertrain::{Maps, PlantParams};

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
