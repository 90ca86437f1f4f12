//! The controller and a plant in one process, without FMI: the same protocol an FMU master drives
//! (`begin_episode`, one `step` per communication point, `finish_episode` with the final observation), for the
//! quasi-static runs of `hevsim-optimal`, the benchmark floor of the master, and anything else that runs our own
//! plant code directly. It lives here, next to the [`Controller`], because this crate already depends on the
//! powertrain (for [`crate::plant_model`]) and both the optimal crate and the master depend on it: no cycle.
//!
//! [`for_plant`] is the one binding of a controller's settings to our plant (the reward's heating value and the
//! ECMS model), shared with the controller FMU.

use hevsim_powertrain::params::PlantParams;
use hevsim_powertrain::plant::PlantOutputs;
use hevsim_powertrain::Powertrain;

use crate::controller::{Controller, EpisodeSummary, Observation, Settings};
use crate::error::ControlError;

impl From<&PlantOutputs> for Observation {
    /// What the controller reads of the plant's outputs (the FMUs' connections).
    #[inline]
    fn from(o: &PlantOutputs) -> Observation {
        Observation {
            vehicle_speed: o.vehicle_speed,
            torque_demand: o.torque_demand,
            soc: o.soc,
            fuel_rate: o.fuel_rate,
            battery_power: o.battery_power,
            gear: u8::try_from(o.gear).unwrap_or(0),
        }
    }
}

/// Binds `settings` to a plant with `params`: the reward's fuel heating value is the plant's (so rewards are of
/// the fuel energy the plant burns) and, if given, `model` is the controller's powertrain model.
pub fn for_plant(settings: &mut Settings, params: &PlantParams, model: Option<Powertrain>) {
    settings.config.reward.q_lhv_j_per_kg = params.fuel_lhv;
    if let Some(m) = model {
        settings.model = Some(Box::new(m));
    }
}

/// A plant the loop drives: what the controller sees at each communication point and how a command is applied.
pub trait LoopPlant {
    type Error: From<ControlError>;

    /// The observation at communication point `k` (`k = steps`: the final one, after the last step).
    fn observe(&mut self, k: usize) -> Observation;

    /// Apply `em_torque_cmd` \[N.m\] over step `k`.
    fn apply(&mut self, k: usize, em_torque_cmd: f64) -> Result<(), Self::Error>;
}

/// One episode of `steps` steps: begin, per step observe / decide / apply, then finish with the final
/// observation. The first error ends the episode (the run is left unfinished; the next `begin_episode` discards
/// it).
pub fn run_episode<P: LoopPlant>(
    controller: &mut Controller,
    plant: &mut P,
    steps: usize,
) -> Result<EpisodeSummary, P::Error> {
    controller.begin_episode()?;
    for k in 0..steps {
        let obs = plant.observe(k);
        let cmd = controller.step(&obs)?;
        plant.apply(k, cmd)?;
    }
    let last = plant.observe(steps);
    Ok(controller.finish_episode(&last)?)
}
