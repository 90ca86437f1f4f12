//! HevPlant.fmu: [`hevsim_powertrain::plant::Plant`] behind the plant variable table.
#![allow(non_snake_case)] // the library is named after the modelIdentifier, as FMI requires

use hevsim_fmi2::{
    export_fmu, InstantiateContext, Logger, Model, ModelDescription, StepError, Var,
};
use hevsim_model_description::plant::{self, vr};
use hevsim_model_description::powertrain_params as pt;
use hevsim_powertrain::maps::Maps;
use hevsim_powertrain::params::PlantParams;
use hevsim_powertrain::plant::{Plant, PlantState};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// More sub-steps than this in one fmi2DoStep is refused (fmi2Discard) rather than left to run for hours.
const MAX_SUBSTEPS_PER_STEP: f64 = 1e7;

pub struct PlantFmu {
    params: PlantParams,
    /// The `maps_dir` parameter (empty: `resources`).
    maps_dir: String,
    /// The FMU's own resources folder, whose maps are the default.
    resources: PathBuf,
    maps: Arc<Maps>,
    plant: Plant,
    inputs: Inputs,
}

#[derive(Clone, Copy, Serialize, Deserialize)]
struct Inputs {
    speed_ref: f64,
    speed_ref_der: f64,
    em_torque_cmd: f64,
}

/// Everything that determines the plant's future, for fmi2GetFMUstate / serialisation.
#[derive(Serialize, Deserialize)]
struct Saved {
    /// The parameters as set (possibly not yet consistent, e.g. between two fmi2SetReal calls).
    params: PlantParams,
    /// The parameters the running plant was built with (always valid).
    built: PlantParams,
    state: PlantState,
    inputs: Inputs,
    /// The `maps_dir` parameter (empty: the FMU's resources).
    #[serde(default)]
    maps_dir: String,
}

fn resources(ctx: &InstantiateContext) -> Result<&Path, String> {
    match (&ctx.resources, &ctx.resource_location) {
        (Some(p), _) => Ok(p),
        (None, Some(loc)) => Err(format!(
            "fmuResourceLocation {loc:?} is not a file: URI; the component maps are read from the FMU's resources folder"
        )),
        (None, None) => Err("fmuResourceLocation is null; the component maps are read from the FMU's resources folder".into()),
    }
}

/// The plant of an FMU instance: without the energy ledger, which no output reads (see `Plant::set_keep_ledger`).
fn new_plant(params: PlantParams, maps: Arc<Maps>) -> Result<Plant, String> {
    let mut plant = Plant::new(params, maps).map_err(|e| e.to_string())?;
    plant.set_keep_ledger(false);
    Ok(plant)
}

/// The maps of `maps_dir` (empty: the FMU's `resources`), parsed once per folder and process; the error names the
/// file and line that cannot be used.
fn load_maps(maps_dir: &str, resources: &Path) -> Result<Arc<Maps>, String> {
    if maps_dir.is_empty() {
        Maps::cached_from_dir(resources).map_err(|e| format!("cannot load the component maps: {e}"))
    } else {
        let dir = Path::new(maps_dir);
        if !dir.is_dir() {
            return Err(format!("maps_dir {maps_dir:?} is not a folder"));
        }
        Maps::cached_from_dir(dir)
            .map_err(|e| format!("maps_dir {maps_dir:?}: cannot load the component maps: {e}"))
    }
}

impl PlantFmu {
    fn rebuild(&mut self) -> Result<(), String> {
        self.plant = new_plant(self.params.clone(), self.maps.clone())?;
        Ok(())
    }
}

impl Model for PlantFmu {
    fn description() -> &'static ModelDescription {
        &plant::DESCRIPTION
    }

    fn instantiate(ctx: &InstantiateContext, _log: &Logger) -> Result<Self, String> {
        let resources = resources(ctx)?.to_path_buf();
        let maps = load_maps("", &resources)?;
        let mut params = PlantParams::default();
        // The variable table's start values are the FMU's defaults.
        for v in plant::DESCRIPTION
            .variables
            .iter()
            .filter(|v| v.causality == hevsim_fmi2::Causality::Parameter)
        {
            apply_start(&mut params, v)?;
        }
        let plant = new_plant(params.clone(), maps.clone())?;
        Ok(PlantFmu {
            params,
            maps_dir: String::new(),
            resources,
            maps,
            plant,
            inputs: Inputs {
                speed_ref: 0.0,
                speed_ref_der: 0.0,
                em_torque_cmd: 0.0,
            },
        })
    }

    fn get_real(&self, r: u32) -> f64 {
        let o = self.plant.outputs_except_operating_point();
        let [engine_torque, engine_speed, em_torque] = match r {
            vr::ENGINE_TORQUE | vr::ENGINE_SPEED | vr::EM_TORQUE => self.plant.deferred_outputs(),
            _ => [f64::NAN; 3],
        };
        match r {
            vr::SPEED_REF => self.inputs.speed_ref,
            vr::EM_TORQUE_CMD => self.inputs.em_torque_cmd,
            vr::VEHICLE_SPEED => o.vehicle_speed,
            vr::TORQUE_DEMAND => o.torque_demand,
            vr::SOC => o.soc,
            vr::FUEL_RATE => o.fuel_rate,
            vr::BATTERY_POWER => o.battery_power,
            vr::ENGINE_TORQUE => engine_torque,
            vr::ENGINE_SPEED => engine_speed,
            vr::EM_TORQUE => em_torque,
            vr::EM_SPEED => o.em_speed,
            vr::FUEL_MASS => o.fuel_mass,
            vr::DISTANCE => o.distance,
            _ => plant::get_real_param(&self.params, r).unwrap_or(f64::NAN),
        }
    }

    fn set_real(&mut self, r: u32, v: f64) -> Result<(), String> {
        match r {
            vr::SPEED_REF => self.inputs.speed_ref = v,
            vr::EM_TORQUE_CMD => self.inputs.em_torque_cmd = v,
            _ => {
                plant::set_real_param(&mut self.params, r, v)
                    .ok_or(format!("Real value reference {r} is not settable"))?;
                // Outputs during initialisation follow the parameters set so far; a combination that is not yet
                // consistent (e.g. soc_min set before soc_max) is reported at fmi2ExitInitializationMode.
                let _ = self.rebuild();
            }
        }
        Ok(())
    }

    fn get_integer(&self, r: u32) -> i32 {
        match r {
            vr::GEAR => self.plant.outputs_except_operating_point().gear,
            _ => pt::get_integer(&self.params, r).unwrap_or(0),
        }
    }

    fn set_integer(&mut self, r: u32, v: i32) -> Result<(), String> {
        pt::set_integer(&mut self.params, r, v)
            .ok_or(format!("Integer value reference {r} is not settable"))?;
        let _ = self.rebuild();
        Ok(())
    }

    fn get_string(&self, r: u32) -> String {
        match r {
            vr::MAPS_DIR => self.maps_dir.clone(),
            _ => pt::get_string(&self.params, r).unwrap_or("").to_owned(),
        }
    }

    fn check_string(&self, r: u32, v: &str) -> Result<(), String> {
        if r == vr::MAPS_DIR {
            return load_maps(v, &self.resources).map(|_| ());
        }
        match pt::set_string(&mut self.params.clone(), r, v) {
            Some(result) => result,
            None => Err(format!("String value reference {r} is not settable")),
        }
    }

    fn set_string(&mut self, r: u32, v: &str) -> Result<(), String> {
        if r == vr::MAPS_DIR {
            self.maps = load_maps(v, &self.resources)?;
            self.maps_dir = v.to_owned();
            let _ = self.rebuild();
            return Ok(());
        }
        pt::set_string(&mut self.params, r, v)
            .ok_or(format!("String value reference {r} is not settable"))??;
        let _ = self.rebuild();
        Ok(())
    }

    fn accepts_input_derivative(&self, r: u32, order: i32) -> Result<(), String> {
        match (r, order) {
            (vr::SPEED_REF, 1) => Ok(()),
            (vr::SPEED_REF, _) => Err(format!(
                "speed_ref: derivative order {order} is not supported (only 1)"
            )),
            _ => Err(format!(
                "value reference {r}: only speed_ref takes an input derivative"
            )),
        }
    }

    fn set_real_input_derivative(&mut self, _r: u32, _order: i32, v: f64) {
        self.inputs.speed_ref_der = v;
    }

    fn exit_initialization(&mut self, _start_time: f64, log: &Logger) -> Result<(), String> {
        self.rebuild()?;
        log.event(&format!(
            "plant ready: mass {} kg, soc_init {}, substep {} s, split {}, arbitration {}, em_no_load_loss {}, shift_logic {}, maps {}",
            self.params.mass,
            self.params.soc_init,
            self.params.substep,
            self.params.split.as_str(),
            self.params.arbitration.as_str(),
            self.params.em_no_load_loss.as_str(),
            self.params.shift_logic.as_str(),
            if self.maps_dir.is_empty() {
                "resources"
            } else {
                &self.maps_dir
            }
        ));
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, _log: &Logger) -> Result<(), StepError> {
        if h / self.params.substep > MAX_SUBSTEPS_PER_STEP {
            return Err(StepError::Discard(format!(
                "communicationStepSize {h} s needs more than {MAX_SUBSTEPS_PER_STEP:e} sub-steps of {} s",
                self.params.substep
            )));
        }
        let i = self.inputs;
        self.plant
            .step(t, h, i.speed_ref, i.speed_ref_der, i.em_torque_cmd)
            .map_err(|e| StepError::Error(e.to_string()))
    }

    fn save_state(&self) -> Result<Vec<u8>, String> {
        let saved = Saved {
            params: self.params.clone(),
            built: self.plant.params().clone(),
            state: self.plant.state(),
            inputs: self.inputs,
            maps_dir: self.maps_dir.clone(),
        };
        serde_json::to_vec(&saved).map_err(|e| format!("cannot save the plant state: {e}"))
    }

    /// Builds the saved plant first and changes nothing if that fails.
    fn restore_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let saved: Saved =
            serde_json::from_slice(bytes).map_err(|e| format!("not a HevPlant state: {e}"))?;
        let maps = load_maps(&saved.maps_dir, &self.resources)?;
        let mut plant = new_plant(saved.built, maps.clone())?;
        plant.set_state(saved.state);
        self.plant = plant;
        self.maps = maps;
        self.maps_dir = saved.maps_dir;
        self.params = saved.params;
        self.inputs = saved.inputs;
        Ok(())
    }
}

fn apply_start(p: &mut PlantParams, v: &Var) -> Result<(), String> {
    use hevsim_fmi2::Start;
    let ok = match v.start {
        Start::Real(x) => plant::set_real_param(p, v.vr, x).is_some(),
        Start::Integer(x) => pt::set_integer(p, v.vr, x).is_some(),
        // maps_dir starts empty: the FMU's resources, loaded by instantiate.
        Start::String(s) if v.vr == vr::MAPS_DIR => s.is_empty(),
        Start::String(s) => pt::set_string(p, v.vr, s)
            .map(|r| r.is_ok())
            .unwrap_or(false),
        _ => false,
    };
    if ok {
        Ok(())
    } else {
        Err(format!("internal: parameter {} has no binding", v.name))
    }
}

export_fmu!(PlantFmu);

impl hevsim_fmi2::fmi3::Fmi3 for PlantFmu {
    fn fmi3_variables() -> &'static hevsim_fmi2::fmi3::Fmi3Variables {
        &hevsim_model_description::plant::FMI3
    }
}
hevsim_fmi2::export_fmu3!(PlantFmu);
