//! Every constant of the plant, with the values of the paper's Table 1 and our documented defaults for what the paper
//! leaves open (README, "Plant parameters"). Each field is an FMU parameter of the same name.

use serde::{Deserialize, Serialize};

/// How the supervisor's EM torque is taken out of the driver's torque demand.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SplitMode {
    /// `T_ice = T_dmd - T_em * (r_EM * eta_EM_mech) / (r_gear * r_fd * eta_trans)`: the wheel force equals the
    /// driver's demand whatever the split.
    Wheel,
    /// Paper eq. (19) taken literally: `T_ice = T_dmd - T_em`, although the two act through different ratios.
    Paper,
}

impl SplitMode {
    pub fn parse(s: &str) -> Option<SplitMode> {
        match s {
            "wheel" => Some(SplitMode::Wheel),
            "paper" => Some(SplitMode::Paper),
            _ => None,
        }
    }
    pub fn as_str(self) -> &'static str {
        match self {
            SplitMode::Wheel => "wheel",
            SplitMode::Paper => "paper",
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlantParams {
    // vehicle
    pub mass: f64,                    // kg, curb weight (Table 1)
    pub drag_coefficient: f64,        // 1
    pub frontal_area: f64,            // m2
    pub rolling_resistance: f64,      // 1
    pub wheel_radius: f64,            // m
    pub air_density: f64,             // kg/m3
    pub gravity: f64,                 // m/s2
    pub road_grade: f64,              // rad
    // transmission
    pub gear_ratios: [f64; 4],        // Table 1
    pub final_drive_ratio: f64,       // Table 1
    pub transmission_efficiency: f64, // 1
    pub shift_up_speed: f64,          // rpm: upshift when the engine would exceed this
    pub shift_down_speed: f64,        // rpm: downshift when the engine would fall below this
    // engine
    pub engine_idle_speed: f64,       // rpm
    pub engine_max_speed: f64,        // rpm
    pub fuel_lhv: f64,                // J/kg
    // electric machine
    pub em_reduction_ratio: f64,      // r_EM
    pub em_mech_efficiency: f64,      // eta_EM_mech
    // battery
    pub cells_series: u32,
    pub cells_parallel: u32,
    pub cell_capacity: f64,           // Ah
    pub battery_current_max: f64,     // A, both directions
    pub soc_min: f64,
    pub soc_max: f64,
    pub soc_init: f64,
    // driver
    pub torque_ref: f64,              // N.m, T_ref: full accelerator pedal at the transmission input
    pub driver_kp: f64,               // 1/(m/s)
    pub driver_ki: f64,               // 1/m
    pub driver_kd: f64,               // s/m
    // supervisory split and numerics
    pub split: SplitMode,
    pub substep: f64,                 // s
}
