//! Parallel-HEV physics in plain Rust (paper Section II): one module per component, composed by
//! [`powertrain::Powertrain`] (quasi-static, shared by the plant, ECMS and DP) and [`plant::Plant`]
//! (forward-looking, with the driver in the loop). Nothing here knows about FMI.
//!
//! API CONTRACT (the FMU, controller and master crates are written against these names; add freely, do not rename):
//! - `params::PlantParams` (all fields below, `Default` = SPEC values), `params::SplitMode`
//! - `maps::Maps::{embedded(), from_dir(&Path) -> Result<Maps, MapError>}`, `maps::MAP_FILES`
//! - `powertrain::Powertrain::{new(PlantParams, Arc<Maps>), select_gear(speed_mps, current_gear) -> u8,
//!    operating_point(speed_mps, gear, torque_demand_nm, em_torque_cmd_nm, soc) -> OperatingPoint}`
//! - `plant::Plant::{new(PlantParams, Arc<Maps>) -> Result<Plant, ParamError>, step(t, h, speed_ref, speed_ref_der,
//!    em_torque_cmd), outputs() -> PlantOutputs, state() -> PlantState, set_state(PlantState)}`
//! - `cycle::DriveCycle::{builtin(name), from_csv_path(&Path), from_csv_str(name, &str)}` with pub `time_s`,
//!   `speed_mps`, `name`; `speed_at(t)`, `slope_at(t)`.
//! - `units`: MPH_TO_MPS = 0.44704, G_PER_US_GALLON = 2835.0.

pub mod params;
