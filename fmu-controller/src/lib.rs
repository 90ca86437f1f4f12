//! HevController.fmu: [`hevsim_control::Controller`] behind the controller variable table.
//!
//! One simulation run is one episode: fmi2ExitInitializationMode reads the Q-table file and decides what the run is
//! (`run_kind`), each fmi2DoStep records the previous transition and chooses the next EM torque, and fmi2Terminate
//! evaluates the episode and writes the file (the paper's update at rest). A run that is reset or freed without
//! fmi2Terminate leaves the file as it was.
//!
//! `learning_config` names the preset ([`QConfig::named`]: `paper` or `learning`). The Real parameters `epsilon`,
//! `alpha`, `gamma`, `s_dis`, `s_chg`, `eta_dis` and `eta_chg` override the preset's values only when the importer
//! set them (fmi2SetReal after fmi2Instantiate / fmi2Reset); their start values in the variable table are the
//! paper's and are not applied to the preset. Reading one that was not set gives the preset's value (the start
//! value while `learning_config` is `paper`). With the `learning` preset, `alpha` is the floor of
//! max(1/n, alpha) and `epsilon` the exploration rate of iteration 1 (it then decays).
#![allow(non_snake_case)] // the library is named after the modelIdentifier, as FMI requires

use hevsim_control::closed_loop;
use hevsim_control::supervisor::SupervisorConfig;
use hevsim_control::{
    AecmsParams, AlphaSchedule, Controller, EpisodeSummary, LearningMode, Observation, PecmsParams,
    PlantRecord, QConfig, Settings, StrategyKind, WarmStart,
};
use hevsim_fmi2::{
    export_fmu, Causality, InstantiateContext, Logger, Model, ModelDescription, Start, StepError,
    Var,
};
use hevsim_model_description::controller::{self, vr};
use hevsim_model_description::powertrain_params as pt;
use hevsim_powertrain::maps::Maps;
use hevsim_powertrain::params::PlantParams;
use hevsim_powertrain::powertrain::Powertrain;
use std::path::PathBuf;

/// The supervisory step the reward's dt assumes (paper Section IV): fmi2DoStep must use it. The model description
/// says so (`canHandleVariableCommunicationStepSize="false"`, DefaultExperiment stepSize 1): the controller decides
/// once per step and holds its torque over it, and its reward, SOC-error integral and predictor are per-step
/// quantities with dt = 1 s, so a 0.5 s or 2 s step would silently change what the controller computes rather than
/// refine it. Another step size is fmi2Error (logged with the reason) and leaves the instance in the error state.
const SUPERVISORY_STEP: f64 = 1.0;

#[derive(Default)]
struct Parameters {
    strategy: String,
    warm_start: String,
    learning: String,
    learning_config: String,
    seed: i32,
    qtable_path: String,
    maps_dir: String,
    ecms_electric_candidate: bool,
    aecms_electric_candidate: bool,
    qtable_sync: bool,
    supervisor_margins: String,
    supervisor_speed_edges: String,
    supervisor_demand_edges: String,
    plant_record: String,
    supervisor_epsilon_last_iteration: i32,
    supervisor_search_iterations: i32,
    supervisor_warm_visits: i32,
    supervisor_learn_plant: bool,
    reals: Reals,
    /// The learning-configuration Reals ([`PRESET_REALS`]) the importer set since instantiation.
    explicit: Vec<u32>,
}

/// The Real parameters that override the named learning configuration only when set explicitly.
const PRESET_REALS: [u32; 7] = [
    vr::EPSILON,
    vr::ALPHA,
    vr::GAMMA,
    vr::S_DIS,
    vr::S_CHG,
    vr::ETA_DIS,
    vr::ETA_CHG,
];

/// The preset's own value of one of [`PRESET_REALS`].
fn preset_real(c: &QConfig, r: u32) -> Option<f64> {
    Some(match r {
        vr::EPSILON => c.epsilon,
        vr::ALPHA => match c.alpha_schedule {
            AlphaSchedule::Constant => c.alpha,
            AlphaSchedule::VisitCount { min } => min,
        },
        vr::GAMMA => c.gamma,
        vr::S_DIS => c.reward.s_dis,
        vr::S_CHG => c.reward.s_chg,
        vr::ETA_DIS => c.reward.eta_dis,
        vr::ETA_CHG => c.reward.eta_chg,
        _ => return None,
    })
}

/// The Real inputs and parameters of the controller's own table (not the powertrain constants).
#[derive(Clone, Copy, Default)]
struct Reals {
    obs: Observation,
    aecms: AecmsReals,
    pecms: PecmsReals,
    epsilon: f64,
    alpha: f64,
    gamma: f64,
    s_dis: f64,
    s_chg: f64,
    eta_dis: f64,
    eta_chg: f64,
    supervisor_epsilon0: f64,
    supervisor_epsilon_half_life: f64,
}

#[derive(Clone, Copy, Default)]
struct AecmsReals {
    soc_target: f64,
    kp: f64,
    ki: f64,
    s0: f64,
    s_min: f64,
    s_max: f64,
}

#[derive(Clone, Copy, Default)]
struct PecmsReals {
    speed_horizon: f64,
    demand_horizon: f64,
    demand_max: f64,
}

/// The field behind a Real value reference: the one binding used to both set and get.
fn real_field(x: &mut Reals, r: u32) -> Option<&mut f64> {
    let o = &mut x.obs;
    Some(match r {
        vr::VEHICLE_SPEED => &mut o.vehicle_speed,
        vr::TORQUE_DEMAND => &mut o.torque_demand,
        vr::SOC => &mut o.soc,
        vr::FUEL_RATE => &mut o.fuel_rate,
        vr::BATTERY_POWER => &mut o.battery_power,
        vr::EPSILON => &mut x.epsilon,
        vr::ALPHA => &mut x.alpha,
        vr::GAMMA => &mut x.gamma,
        vr::S_DIS => &mut x.s_dis,
        vr::S_CHG => &mut x.s_chg,
        vr::ETA_DIS => &mut x.eta_dis,
        vr::ETA_CHG => &mut x.eta_chg,
        vr::AECMS_SOC_TARGET => &mut x.aecms.soc_target,
        vr::AECMS_KP => &mut x.aecms.kp,
        vr::AECMS_KI => &mut x.aecms.ki,
        vr::AECMS_S0 => &mut x.aecms.s0,
        vr::AECMS_S_MIN => &mut x.aecms.s_min,
        vr::AECMS_S_MAX => &mut x.aecms.s_max,
        vr::PECMS_SPEED_HORIZON => &mut x.pecms.speed_horizon,
        vr::PECMS_DEMAND_HORIZON => &mut x.pecms.demand_horizon,
        vr::PECMS_DEMAND_MAX => &mut x.pecms.demand_max,
        vr::SUPERVISOR_EPSILON0 => &mut x.supervisor_epsilon0,
        vr::SUPERVISOR_EPSILON_HALF_LIFE => &mut x.supervisor_epsilon_half_life,
        _ => return None,
    })
}

pub struct ControllerFmu {
    p: Parameters,
    powertrain: PlantParams,
    resources: Option<PathBuf>,
    controller: Option<Controller>,
    summary: Option<EpisodeSummary>,
}

impl ControllerFmu {
    fn settings(&self) -> Result<Settings, String> {
        let p = &self.p;
        let x = &p.reals;
        let strategy: StrategyKind = p.strategy.parse().map_err(|e| format!("{e}"))?;
        let warm_start: WarmStart = p.warm_start.parse().map_err(|e| format!("{e}"))?;
        let learning: LearningMode = p.learning.parse().map_err(|e| format!("{e}"))?;
        let mut config = QConfig::named(&p.learning_config).map_err(|e| format!("{e}"))?;
        let set = |r: u32| p.explicit.contains(&r);
        if set(vr::EPSILON) {
            config.epsilon = x.epsilon;
        }
        if set(vr::ALPHA) {
            config.alpha = x.alpha;
            if let AlphaSchedule::VisitCount { min } = &mut config.alpha_schedule {
                *min = x.alpha;
            }
        }
        if set(vr::GAMMA) {
            config.gamma = x.gamma;
        }
        if set(vr::S_DIS) {
            config.reward.s_dis = x.s_dis;
        }
        if set(vr::S_CHG) {
            config.reward.s_chg = x.s_chg;
        }
        if set(vr::ETA_DIS) {
            config.reward.eta_dis = x.eta_dis;
        }
        if set(vr::ETA_CHG) {
            config.reward.eta_chg = x.eta_chg;
        }
        let needs_model = strategy.needs_model() || warm_start == WarmStart::Ecms;
        let model = if needs_model {
            let dir = if p.maps_dir.is_empty() {
                self.resources.clone().ok_or(
                    "ECMS needs the component maps: fmuResourceLocation is not a file: URI and maps_dir is empty",
                )?
            } else {
                PathBuf::from(&p.maps_dir)
            };
            let maps = Maps::cached_from_dir(&dir).map_err(|e| format!("ECMS model: {e}"))?;
            // Only the powertrain constants of `self.powertrain` are settable here; the rest keep the defaults.
            Some(
                Powertrain::try_new(self.powertrain.clone(), maps)
                    .map_err(|e| format!("ECMS model: {e}"))?,
            )
        } else {
            None
        };
        let mut settings = Settings {
            strategy,
            warm_start,
            learning,
            config,
            seed: p.seed as u64,
            qtable_path: (!p.qtable_path.is_empty()).then(|| PathBuf::from(&p.qtable_path)),
            qtable_sync: p.qtable_sync,
            ecms_electric_candidate: p.ecms_electric_candidate,
            aecms: AecmsParams {
                soc_target: x.aecms.soc_target,
                kp: x.aecms.kp,
                ki: x.aecms.ki,
                s0: x.aecms.s0,
                s_min: x.aecms.s_min,
                s_max: x.aecms.s_max,
                electric_candidate: p.aecms_electric_candidate,
            },
            pecms: PecmsParams {
                speed_horizon_s: x.pecms.speed_horizon,
                demand_horizon_s: x.pecms.demand_horizon,
                demand_max_nm: x.pecms.demand_max,
            },
            supervisor: self.supervisor_config()?,
            plant: PlantRecord::from_json(&p.plant_record)
                .map_err(|e| format!("plant_record = {:?}: {e}", p.plant_record))?,
            ..Settings::default()
        };
        // The reward's heating value and the ECMS model are the plant's (its powertrain constants as set here).
        closed_loop::for_plant(&mut settings, &self.powertrain, model);
        Ok(settings)
    }

    /// The `supervisor` settings from their parameters (checked whatever the strategy, so a bad value is reported
    /// where it was set).
    fn supervisor_config(&self) -> Result<SupervisorConfig, String> {
        let p = &self.p;
        let list = |name: &str, text: &str| -> Result<Vec<f64>, String> {
            text.split(',')
                .map(|x| x.trim())
                .filter(|x| !x.is_empty())
                .map(|x| {
                    x.parse::<f64>().map_err(|_| {
                        format!("{name} = {text:?}: {x:?} is not a number (expected comma-separated numbers)")
                    })
                })
                .collect()
        };
        let count = |name: &str, v: i32| -> Result<u64, String> {
            u64::try_from(v).map_err(|_| format!("{name} = {v}: must be >= 0"))
        };
        let c = SupervisorConfig {
            margins_nm: list("supervisor_margins", &p.supervisor_margins)?,
            speed_edges_mps: list("supervisor_speed_edges", &p.supervisor_speed_edges)?,
            demand_edges_nm: list("supervisor_demand_edges", &p.supervisor_demand_edges)?,
            epsilon0: p.reals.supervisor_epsilon0,
            epsilon_half_life: p.reals.supervisor_epsilon_half_life,
            epsilon_last_iteration: count(
                "supervisor_epsilon_last_iteration",
                p.supervisor_epsilon_last_iteration,
            )?,
            warm_visits: count("supervisor_warm_visits", p.supervisor_warm_visits)?,
            search_iterations: count(
                "supervisor_search_iterations",
                p.supervisor_search_iterations,
            )? as usize,
            learn_plant: p.supervisor_learn_plant,
            ..SupervisorConfig::default()
        };
        c.validate().map_err(|e| e.to_string())?;
        Ok(c)
    }

    fn string_field(&mut self, r: u32) -> Option<&mut String> {
        let p = &mut self.p;
        Some(match r {
            vr::STRATEGY => &mut p.strategy,
            vr::WARM_START => &mut p.warm_start,
            vr::LEARNING => &mut p.learning,
            vr::LEARNING_CONFIG => &mut p.learning_config,
            vr::QTABLE_PATH => &mut p.qtable_path,
            vr::MAPS_DIR => &mut p.maps_dir,
            vr::SUPERVISOR_MARGINS => &mut p.supervisor_margins,
            vr::SUPERVISOR_SPEED_EDGES => &mut p.supervisor_speed_edges,
            vr::SUPERVISOR_DEMAND_EDGES => &mut p.supervisor_demand_edges,
            vr::PLANT_RECORD => &mut p.plant_record,
            _ => return None,
        })
    }
}

impl Model for ControllerFmu {
    fn description() -> &'static ModelDescription {
        &controller::DESCRIPTION
    }

    fn instantiate(ctx: &InstantiateContext, _log: &Logger) -> Result<Self, String> {
        let mut m = ControllerFmu {
            p: Parameters::default(),
            powertrain: PlantParams::default(),
            resources: ctx.resources.clone(),
            controller: None,
            summary: None,
        };
        // The variable table's start values are the FMU's defaults.
        for v in controller::DESCRIPTION
            .variables
            .iter()
            .filter(|v| matches!(v.causality, Causality::Parameter | Causality::Input))
        {
            apply_start(&mut m, v)?;
        }
        // Start values are not explicit settings: the named configuration keeps its own values.
        m.p.explicit.clear();
        Ok(m)
    }

    fn get_real(&self, r: u32) -> f64 {
        let c = self.controller.as_ref();
        match r {
            vr::EM_TORQUE_CMD => c.map_or(0.0, |c| c.em_torque_cmd()),
            vr::REWARD => c.map_or(0.0, |c| c.last_reward()),
            vr::EPISODE_RETURN => c.map_or(0.0, |c| c.episode_return()),
            vr::R_TOT => c.map_or(0.0, |c| c.r_tot()),
            _ if PRESET_REALS.contains(&r) && !self.p.explicit.contains(&r) => {
                match QConfig::named(&self.p.learning_config) {
                    Ok(c) => preset_real(&c, r).unwrap_or(f64::NAN),
                    // unknown name (refused at fmi2ExitInitializationMode): the start value
                    Err(_) => real_field(&mut self.p.reals.clone(), r).map_or(f64::NAN, |f| *f),
                }
            }
            _ => real_field(&mut self.p.reals.clone(), r)
                .map(|f| *f)
                .or_else(|| pt::get_real(&self.powertrain, r))
                .unwrap_or(f64::NAN),
        }
    }

    fn set_real(&mut self, r: u32, v: f64) -> Result<(), String> {
        if let Some(f) = real_field(&mut self.p.reals, r) {
            *f = v;
            // The observations, set at every step, are not presets: no scans for them.
            let observation = matches!(
                r,
                vr::VEHICLE_SPEED | vr::TORQUE_DEMAND | vr::SOC | vr::FUEL_RATE | vr::BATTERY_POWER
            );
            if !observation && PRESET_REALS.contains(&r) && !self.p.explicit.contains(&r) {
                self.p.explicit.push(r);
            }
            return Ok(());
        }
        pt::set_real(&mut self.powertrain, r, v)
            .ok_or(format!("Real value reference {r} is not settable"))
    }

    fn get_integer(&self, r: u32) -> i32 {
        let st = self.controller.as_ref().map(|c| c.status());
        match r {
            vr::ITERATION => st.map_or(0, |s| s.iteration as i32),
            vr::UPDATES => st.map_or(0, |s| s.updates as i32),
            vr::RUN_KIND => self
                .controller
                .as_ref()
                .and_then(|c| c.run_kind())
                .or(self.summary.as_ref().map(|s| s.run))
                .map_or(-1, |k| k.code()),
            vr::SEED => self.p.seed,
            vr::SUPERVISOR_EPSILON_LAST_ITERATION => self.p.supervisor_epsilon_last_iteration,
            vr::SUPERVISOR_SEARCH_ITERATIONS => self.p.supervisor_search_iterations,
            vr::SUPERVISOR_WARM_VISITS => self.p.supervisor_warm_visits,
            vr::GEAR => i32::from(self.p.reals.obs.gear),
            _ => pt::get_integer(&self.powertrain, r).unwrap_or(0),
        }
    }

    fn set_integer(&mut self, r: u32, v: i32) -> Result<(), String> {
        if r == vr::GEAR {
            self.p.reals.obs.gear = u8::try_from(v).ok().filter(|&g| g <= 16).ok_or(format!(
                "gear = {v}: must be 0 (not read) or a gear number 1..16"
            ))?;
            return Ok(());
        }
        let field = match r {
            vr::SEED => Some(&mut self.p.seed),
            vr::SUPERVISOR_EPSILON_LAST_ITERATION => {
                Some(&mut self.p.supervisor_epsilon_last_iteration)
            }
            vr::SUPERVISOR_SEARCH_ITERATIONS => Some(&mut self.p.supervisor_search_iterations),
            vr::SUPERVISOR_WARM_VISITS => Some(&mut self.p.supervisor_warm_visits),
            _ => None,
        };
        if let Some(f) = field {
            *f = v;
            return Ok(());
        }
        pt::set_integer(&mut self.powertrain, r, v)
            .ok_or(format!("Integer value reference {r} is not settable"))
    }

    fn get_boolean(&self, r: u32) -> bool {
        let st = self.controller.as_ref().map(|c| c.status());
        match r {
            vr::IMPROVING => st.is_some_and(|s| s.improving),
            vr::Q_UPDATED => self.summary.as_ref().is_some_and(|s| s.accepted),
            vr::NEXT_RUN_GREEDY => {
                st.is_some_and(|s| s.next_run == hevsim_control::NextRun::Greedy)
            }
            vr::ECMS_ELECTRIC_CANDIDATE => self.p.ecms_electric_candidate,
            vr::AECMS_ELECTRIC_CANDIDATE => self.p.aecms_electric_candidate,
            vr::QTABLE_SYNC => self.p.qtable_sync,
            vr::SUPERVISOR_LEARN_PLANT => self.p.supervisor_learn_plant,
            _ => false,
        }
    }

    fn set_boolean(&mut self, r: u32, v: bool) -> Result<(), String> {
        match r {
            vr::ECMS_ELECTRIC_CANDIDATE => self.p.ecms_electric_candidate = v,
            vr::AECMS_ELECTRIC_CANDIDATE => self.p.aecms_electric_candidate = v,
            vr::QTABLE_SYNC => self.p.qtable_sync = v,
            vr::SUPERVISOR_LEARN_PLANT => self.p.supervisor_learn_plant = v,
            _ => return Err(format!("Boolean value reference {r} is not settable")),
        }
        Ok(())
    }

    fn get_string(&self, r: u32) -> String {
        let p = &self.p;
        match r {
            vr::STRATEGY => p.strategy.clone(),
            vr::WARM_START => p.warm_start.clone(),
            vr::LEARNING => p.learning.clone(),
            vr::LEARNING_CONFIG => p.learning_config.clone(),
            vr::QTABLE_PATH => p.qtable_path.clone(),
            vr::MAPS_DIR => p.maps_dir.clone(),
            vr::SUPERVISOR_MARGINS => p.supervisor_margins.clone(),
            vr::SUPERVISOR_SPEED_EDGES => p.supervisor_speed_edges.clone(),
            vr::SUPERVISOR_DEMAND_EDGES => p.supervisor_demand_edges.clone(),
            vr::PLANT_RECORD => p.plant_record.clone(),
            _ => pt::get_string(&self.powertrain, r).unwrap_or("").to_owned(),
        }
    }

    /// The controller's own strings are checked at fmi2ExitInitializationMode (they combine); the powertrain's
    /// `split` is checked here.
    fn check_string(&self, r: u32, v: &str) -> Result<(), String> {
        match pt::set_string(&mut self.powertrain.clone(), r, v) {
            Some(result) => result,
            None => Ok(()),
        }
    }

    fn set_string(&mut self, r: u32, v: &str) -> Result<(), String> {
        if let Some(f) = self.string_field(r) {
            *f = v.to_owned();
            return Ok(());
        }
        pt::set_string(&mut self.powertrain, r, v)
            .ok_or(format!("String value reference {r} is not settable"))?
    }

    fn exit_initialization(&mut self, _start_time: f64, log: &Logger) -> Result<(), String> {
        let mut c = Controller::new(self.settings()?).map_err(|e| e.to_string())?;
        let kind = c.begin_episode().map_err(|e| e.to_string())?;
        let st = c.status();
        log.event(&format!(
            "run {}: iteration {} of the file, {} updates so far, R_tot {}",
            kind.as_str(),
            st.iteration,
            st.updates,
            st.r_tot
        ));
        self.controller = Some(c);
        self.summary = None;
        Ok(())
    }

    fn do_step(&mut self, _t: f64, h: f64, _log: &Logger) -> Result<(), StepError> {
        if (h - SUPERVISORY_STEP).abs() > 1e-9 {
            return Err(StepError::Error(format!(
                "communicationStepSize {h} s: the controller acts every {SUPERVISORY_STEP} s (the reward's dt); \
                 it declares canHandleVariableCommunicationStepSize=\"false\": use a fixed step of \
                 {SUPERVISORY_STEP} s (the DefaultExperiment stepSize)"
            )));
        }
        let c = self
            .controller
            .as_mut()
            .ok_or_else(|| StepError::Error("no episode is running".into()))?;
        c.step(&self.p.reals.obs)
            .map_err(|e| StepError::Error(e.to_string()))?;
        Ok(())
    }

    fn terminate(&mut self, log: &Logger) -> Result<(), String> {
        let Some(c) = self.controller.as_mut() else {
            return Ok(());
        };
        if c.status().steps == 0 {
            c.abort_episode();
            log.event("terminated before the first step: nothing learned, nothing written");
            return Ok(());
        }
        let s = c
            .finish_episode(&self.p.reals.obs)
            .map_err(|e| e.to_string())?;
        log.event(&format!(
            "episode {} of iteration {}: return {}, accepted {}, R_tot {}, iteration {} complete {}, next run {}, saved {}",
            s.run.as_str(),
            s.run_iteration,
            s.episode_return,
            s.accepted,
            s.r_tot,
            s.iteration,
            s.iteration_completed,
            s.next_run.as_str(),
            s.saved
        ));
        self.summary = Some(s);
        Ok(())
    }
}

fn apply_start(m: &mut ControllerFmu, v: &Var) -> Result<(), String> {
    match v.start {
        Start::Real(x) => m.set_real(v.vr, x),
        Start::Integer(x) => m.set_integer(v.vr, x),
        Start::String(s) => m.set_string(v.vr, s),
        Start::Boolean(b) => m.set_boolean(v.vr, b),
        _ => Err(format!("internal: {} has no start value", v.name)),
    }
}

export_fmu!(ControllerFmu);

impl hevsim_fmi2::fmi3::Fmi3 for ControllerFmu {
    fn fmi3_variables() -> &'static hevsim_fmi2::fmi3::Fmi3Variables {
        &hevsim_model_description::controller::FMI3
    }
}
hevsim_fmi2::export_fmu3!(ControllerFmu);

#[cfg(test)]
mod tests {
    use super::*;

    fn fmu() -> ControllerFmu {
        let ctx = InstantiateContext {
            instance_name: "test".into(),
            resource_location: None,
            resources: None,
        };
        let log = Logger::new(None, std::ptr::null_mut(), "test", false);
        ControllerFmu::instantiate(&ctx, &log).unwrap()
    }

    /// The variable table's descriptions of `run_kind` and `strategy` name what the one run-kind table and the
    /// strategy registry hold: every code with its kind, every strategy name, and nothing beyond.
    #[test]
    fn descriptions_follow_the_run_kind_table_and_the_registry() {
        use hevsim_control::{RunKind, REGISTRY};
        let md = &hevsim_model_description::controller::DESCRIPTION;
        let run_kind = md.by_name("run_kind").unwrap().description;
        for k in RunKind::ALL {
            assert!(
                run_kind.contains(&format!("{} ", k.code())),
                "{k}: {run_kind}"
            );
        }
        let n = RunKind::ALL.len() as i32;
        assert!(!run_kind.contains(&format!("{n} ")), "{run_kind}");
        let strategy = md.by_name("strategy").unwrap().description;
        for e in &REGISTRY {
            assert!(strategy.contains(e.name), "{}: {strategy}", e.name);
        }
        let default = Settings::default().strategy.as_str();
        assert!(
            matches!(md.by_name("strategy").unwrap().start, hevsim_fmi2::variables::Start::String(s) if s == default),
            "the start value of strategy is not {default}"
        );
    }

    #[test]
    fn supervisor_parameters_start_at_its_defaults_and_bad_values_name_the_parameter() {
        let mut m = fmu();
        assert_eq!(m.supervisor_config().unwrap(), SupervisorConfig::default());
        m.set_string(vr::SUPERVISOR_MARGINS, "0, 15, x").unwrap();
        let e = m.supervisor_config().unwrap_err();
        assert!(
            e.contains("supervisor_margins") && e.contains("\"x\""),
            "{e}"
        );
        m.set_string(vr::SUPERVISOR_MARGINS, "5,15").unwrap();
        let e = m.supervisor_config().unwrap_err();
        assert!(e.contains("supervisor_margins") && e.contains('5'), "{e}");
        m.set_string(vr::SUPERVISOR_MARGINS, "0,15").unwrap();
        m.set_integer(vr::SUPERVISOR_WARM_VISITS, -1).unwrap();
        let e = m.supervisor_config().unwrap_err();
        assert!(e.contains("supervisor_warm_visits = -1"), "{e}");
        m.set_integer(vr::SUPERVISOR_WARM_VISITS, 3).unwrap();
        m.set_string(vr::STRATEGY, "supervisor").unwrap();
        let maps = concat!(env!("CARGO_MANIFEST_DIR"), "/../data/maps");
        m.set_string(vr::MAPS_DIR, maps).unwrap();
        let st = m.settings().unwrap();
        assert_eq!(st.strategy, StrategyKind::Supervisor);
        assert_eq!(st.supervisor.margins_nm, vec![0.0, 15.0]);
        assert_eq!(st.supervisor.warm_visits, 3);
    }

    #[test]
    fn start_values_do_not_override_the_named_configuration() {
        let mut m = fmu();
        // paper: the start values are the paper's, the configuration is the paper's
        let mut paper = QConfig::paper();
        paper.reward.q_lhv_j_per_kg = PlantParams::default().fuel_lhv;
        assert_eq!(m.settings().unwrap().config, paper);
        assert_eq!(m.get_real(vr::EPSILON), 0.1);
        assert_eq!(m.get_real(vr::GAMMA), 1.0);
        // learning: its own values, although epsilon/alpha/gamma still hold their start values 0.1/0.1/1.0
        m.set_string(vr::LEARNING_CONFIG, "learning").unwrap();
        let mut learning = QConfig::learning();
        learning.reward.q_lhv_j_per_kg = PlantParams::default().fuel_lhv;
        assert_eq!(m.settings().unwrap().config, learning);
        // reading a parameter that was not set gives the configuration's value
        assert_eq!(
            [vr::EPSILON, vr::ALPHA, vr::GAMMA, vr::S_DIS, vr::ETA_CHG].map(|r| m.get_real(r)),
            [0.2, 0.02, 0.9, 3.0, 0.95]
        );
    }

    #[test]
    fn explicitly_set_values_override_the_named_configuration() {
        let mut m = fmu();
        m.set_string(vr::LEARNING_CONFIG, "learning").unwrap();
        m.set_real(vr::EPSILON, 0.3).unwrap();
        m.set_real(vr::ALPHA, 0.05).unwrap();
        m.set_real(vr::S_CHG, 2.5).unwrap();
        let c = m.settings().unwrap().config;
        assert_eq!(c.epsilon, 0.3);
        assert_eq!(c.alpha, 0.05);
        assert_eq!(c.alpha_schedule, AlphaSchedule::VisitCount { min: 0.05 });
        assert_eq!(c.reward.s_chg, 2.5);
        // the others keep the preset's values
        assert_eq!(
            (c.gamma, c.reward.s_dis, c.epsilon_half_life),
            (0.9, 3.0, Some(100.0))
        );
        assert_eq!((m.get_real(vr::EPSILON), m.get_real(vr::GAMMA)), (0.3, 0.9));
        // setting a value equal to its start value is explicit too
        m.set_real(vr::GAMMA, 1.0).unwrap();
        assert_eq!(m.settings().unwrap().config.gamma, 1.0);
        // with the paper configuration, explicit values are applied as before
        let mut p = fmu();
        p.set_real(vr::ALPHA, 0.3).unwrap();
        let c = p.settings().unwrap().config;
        assert_eq!((c.alpha, c.alpha_schedule), (0.3, AlphaSchedule::Constant));
        // a reset (a new instantiation) forgets what was set
        let m = fmu();
        assert!(m.p.explicit.is_empty());
    }

    #[test]
    fn pecms_parameters_reach_the_settings() {
        let mut m = fmu();
        let d = m.settings().unwrap();
        assert_eq!(
            d.pecms,
            PecmsParams::default(),
            "start values are the defaults"
        );
        m.set_string(vr::STRATEGY, "pecms").unwrap();
        m.set_real(vr::PECMS_SPEED_HORIZON, 0.25).unwrap();
        m.set_real(vr::PECMS_DEMAND_HORIZON, 0.0).unwrap();
        m.set_real(vr::PECMS_DEMAND_MAX, 300.0).unwrap();
        assert_eq!(m.get_real(vr::PECMS_SPEED_HORIZON), 0.25);
        m.set_string(
            vr::MAPS_DIR,
            concat!(env!("CARGO_MANIFEST_DIR"), "/../data/maps"),
        )
        .unwrap();
        let st = m.settings().unwrap();
        assert_eq!(st.strategy, StrategyKind::Pecms);
        assert!(st.model.is_some(), "pecms gets the powertrain model");
        assert_eq!(
            st.pecms,
            PecmsParams {
                speed_horizon_s: 0.25,
                demand_horizon_s: 0.0,
                demand_max_nm: 300.0
            }
        );
        let mut c = Controller::new(st).unwrap();
        assert_eq!(c.begin_episode().unwrap().code(), 6);
    }

    #[test]
    fn the_description_declares_the_fixed_step() {
        let d = &controller::DESCRIPTION;
        assert!(!d.capabilities.can_handle_variable_communication_step_size);
        assert_eq!(d.default_experiment.map(|e| e.2), Some(SUPERVISORY_STEP));
    }
}
