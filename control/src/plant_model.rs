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
}
