//! Parallel-HEV physics in plain Rust (paper Section II): one module per component, composed by
//! [`powertrain::Powertrain`] (quasi-static, shared by the plant, ECMS and DP) and [`plant::Plant`]
//! (forward-looking, with the driver in the loop). Nothing here knows about FMI.
//!
//! API CONTRACT (the FMU, controller and master crates are written against these names; add freely, do not rename):
//! - `params::PlantParams` (all fields below, `Default` = the documented defaults), `params::SplitMode`
//! - `maps::Maps::{embedded(), from_dir(&Path) -> Result<Maps, MapError>}`, `maps::MAP_FILES`
//! - `powertrain::Powertrain::{new(PlantParams, Arc<Maps>), select_gear(speed_mps, current_gear, torque_demand_nm) -> u8,
//!    operating_point(speed_mps, gear, torque_demand_nm, em_torque_cmd_nm, soc) -> OperatingPoint}`
//! - `plant::Plant::{new(PlantParams, Arc<Maps>) -> Result<Plant, ParamError>, step(t, h, speed_ref, speed_ref_der,
//!    em_torque_cmd), outputs() -> PlantOutputs, state() -> PlantState, set_state(PlantState)}`
//! - `cycle::DriveCycle::{builtin(name), from_csv_path(&Path), from_csv_str(name, &str)}` with pub `time_s`,
//!   `speed_mps`, `name`; `speed_at(t)`, `slope_at(t)`.
//! - `units`: MPH_TO_MPS = 0.44704, G_PER_US_GALLON = 2835.0.
//!
//! Additions: `Plant::step` returns `Result<(), StepError>` (negative/NaN step or NaN input);
//! `Plant::update_outputs(speed_ref, em_torque_cmd)` refreshes the instantaneous outputs without advancing time
//! (they depend directly on both inputs); `Plant::ledger()` gives the [`plant::EnergyLedger`]; `Powertrain::operating_point_braking` adds the brake pedal;
//! `Maps::embedded_arc()` is a parsed-once shared copy; `baseline::rule_based_em_torque` is the simple split used
//! by the tests and the benchmark.

pub mod baseline;
pub mod battery;
pub mod cycle;
pub mod drive_quality;
pub mod driver;
pub mod em;
pub mod engine;
pub mod float;
pub mod gearbox;
pub mod maps;
pub mod params;
pub mod plant;
pub mod powertrain;
pub mod units;
pub mod vehicle;

pub use cycle::{CycleError, DriveCycle};
pub use maps::{MapError, Maps, MAP_FILES};
pub use params::{ParamError, PlantParams, ShiftLogic, SplitMode};
pub use plant::{EnergyLedger, Plant, PlantOutputs, PlantState, StepError};
pub use powertrain::{OperatingPoint, Powertrain};
