//! A simple rule-based split for tests, benchmarks and examples (not one of the paper's strategies): electric
//! launch below 6 m/s, the EM covers what exceeds 90 % of the engine's full load, otherwise the engine charges the
//! battery with a torque proportional to the SOC deficit below 0.6 (within the engine's headroom).

use crate::plant::PlantOutputs;
use crate::powertrain::Powertrain;

/// EM torque command [N.m] for the plant's outputs at a communication point.
pub fn rule_based_em_torque(pt: &Powertrain, out: &PlantOutputs) -> f64 {
    let (v, soc, tdmd) = (out.vehicle_speed, out.soc, out.torque_demand);
    let gear = pt.select_gear(v, out.gear.clamp(1, 4) as u8, tdmd);
    if tdmd <= 0.0 {
        return 0.0;
    }
    if v < 6.0 && soc > 0.4 {
        return pt.em_torque_for_input_torque(gear, tdmd);
    }
    let t_max = 0.9 * pt.engine_max_torque(pt.transmission_input_speed(v, gear));
    if tdmd > t_max {
        return pt.em_torque_for_input_torque(gear, tdmd - t_max);
    }
    let charge = (400.0 * (0.6 - soc)).clamp(0.0, 40.0).min(t_max - tdmd);
    -pt.em_torque_for_input_torque(gear, charge)
}
