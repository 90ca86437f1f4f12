//! HevController: the supervisory controller. Its powertrain constants (value references 100-120) describe the plant
//! to ECMS and have the plant's names and defaults.
//!
//! It declares `canHandleVariableCommunicationStepSize="false"` and a DefaultExperiment step of 1 s: it decides
//! once per second (the paper's supervisory step, which the reward's dt and the predictor of `pecms` assume) and
//! refuses any other fmi2DoStep step size with fmi2Error, so importers that honour the flag or the default
//! experiment step it at 1 s.

use crate::powertrain_params::POWERTRAIN_PARAMETERS;
use hevsim_fmi2::fmi3::Fmi3Variables;
use hevsim_fmi2::{variables, Capabilities, ModelDescription, Var, LOG_CATEGORIES};

variables! {
    pub mod vr;
    static OWN = {
        VEHICLE_SPEED = 0 => Var::real("vehicle_speed").input().unit("m/s").start_real(0.0).range(-10.0, 200.0).desc("Vehicle speed"),
        TORQUE_DEMAND = 1 => Var::real("torque_demand").input().unit("N.m").start_real(0.0).range(-1e5, 1e5)
            .desc("Driver's torque demand at the transmission input"),
        SOC = 2 => Var::real("soc").input().start_real(0.6).range(0.0, 1.0).desc("Battery state of charge"),
        FUEL_RATE = 3 => Var::real("fuel_rate").input().unit("g/s").start_real(0.0).range(-1.0, 1e4)
            .desc("Engine fuel rate over the step that just ended (reward of the previous action)"),
        BATTERY_POWER = 4 => Var::real("battery_power").input().unit("W").start_real(0.0).range(-1e7, 1e7)
            .desc("Battery power (positive = discharge) over the step that just ended"),
        GEAR = 5 => Var::integer("gear").input().start_integer(0).range(0.0, 16.0)
            .desc("The plant's engaged gear (1-based), where the controller reads it; 0 = not connected (the model's shift schedule estimates it). The supervisor's model uses it"),
        EM_TORQUE_CMD = 10 => Var::real("em_torque_cmd").output().unit("N.m")
            .desc("EM torque command for the coming step"),
        REWARD = 11 => Var::real("reward").output().desc("Reward of the previous action (paper eq. 28)"),
        EPISODE_RETURN = 12 => Var::real("episode_return").output().desc("Sum of rewards of this run so far"),
        R_TOT = 13 => Var::real("r_tot").output().desc("R_tot: the return an exploration run must beat (paper Table 2; learning configuration: the last run's return, for information)"),
        ITERATION = 14 => Var::integer("iteration").output().desc("Learning iterations completed (in the Q-table file)"),
        UPDATES = 15 => Var::integer("updates").output().desc("Exploration runs accepted by the experience evaluation"),
        RUN_KIND = 16 => Var::integer("run_kind").output()
            .desc("What this run is: 0 exploration, 1 greedy (sets R_tot), 2 ECMS warm start, 3 evaluation (learning off), 4 ECMS baseline, 5 adaptive ECMS, 6 predictive adaptive ECMS, 7 supervisor exploration, 8 supervisor ECMS start, 9 supervisor evaluation (learning off)"),
        IMPROVING = 17 => Var::boolean("improving").output()
            .desc("episode_return > r_tot: at the end of an exploration run, whether it will update Q"),
        Q_UPDATED = 18 => Var::boolean("q_updated").output()
            .desc("After fmi2Terminate: whether this run updated the Q table"),
        NEXT_RUN_GREEDY = 19 => Var::boolean("next_run_greedy").output()
            .desc("After fmi2Terminate: the next run is the greedy run of this iteration"),
        STRATEGY = 300 => Var::string("strategy").parameter().start_string("qlearning")
            .desc("qlearning, ecms (ECMS baseline on a 1 N.m grid), aecms (adaptive ECMS, SOC feedback), pecms (predictive adaptive ECMS: aecms at the coming step's predicted speed and demand) or supervisor (adaptive ECMS with a learned EM margin on its electric steps; file: qtable_path)"),
        WARM_START = 301 => Var::string("warm_start").parameter().start_string("cold")
            .desc("Q-learning initialisation: cold, ecms or heuristic"),
        LEARNING = 302 => Var::string("learning").parameter().start_string("train")
            .desc("train (paper Table 2 protocol through qtable_path) or off (greedy on the table, nothing written)"),
        LEARNING_CONFIG = 303 => Var::string("learning_config").parameter().start_string("paper")
            .desc("Named learning configuration: paper (Table 2 literally; stops learning after its first iteration on a deterministic plant) or learning (36 actions, distance-credit reward, gamma 0.9, visit-count alpha, decaying epsilon, every exploration run updates Q); see the README"),
        EPSILON = 304 => Var::real("epsilon").parameter().start_real(0.1).range(0.0, 1.0)
            .desc("Exploration rate (learning configuration: of iteration 1, then decaying); default: the learning configuration's value (paper: 0.1, learning: 0.2)"),
        ALPHA = 305 => Var::real("alpha").parameter().start_real(0.1).range(0.0, 1.0)
            .desc("Learning rate (learning configuration: the floor of max(1/n, alpha)); default: the learning configuration's value (paper: 0.1, learning: 0.02)"),
        GAMMA = 306 => Var::real("gamma").parameter().start_real(1.0).range(0.0, 1.0)
            .desc("Discount factor; default: the learning configuration's value (paper: 1.0, learning: 0.9)"),
        SEED = 307 => Var::integer("seed").parameter().start_integer(1).min(0.0).desc("Random seed of the exploration"),
        QTABLE_PATH = 308 => Var::string("qtable_path").parameter().start_string("")
            .desc("File that keeps the Q table, R_tot and the iteration count between runs"),
        S_DIS = 309 => Var::real("s_dis").parameter().start_real(3.0).min(0.0)
            .desc("Discharge equivalence factor (eq. 26); default: the learning configuration's value (paper: 3)"),
        S_CHG = 310 => Var::real("s_chg").parameter().start_real(3.0).min(0.0)
            .desc("Charge equivalence factor (eq. 26); default: the learning configuration's value (paper: 3)"),
        ETA_DIS = 311 => Var::real("eta_dis").parameter().start_real(0.95).range(0.01, 1.0)
            .desc("Discharge efficiency (eq. 26); default: the learning configuration's value (paper: 0.95)"),
        ETA_CHG = 312 => Var::real("eta_chg").parameter().start_real(0.95).range(0.01, 1.0)
            .desc("Charge efficiency (eq. 26); default: the learning configuration's value (paper: 0.95)"),
        MAPS_DIR = 313 => Var::string("maps_dir").parameter().start_string("")
            .desc("Folder with the component maps ECMS uses; empty = the FMU's own resources"),
        ECMS_ELECTRIC_CANDIDATE = 314 => Var::boolean("ecms_electric_candidate").parameter().start_boolean(true)
            .desc("ECMS baseline also considers the EM torque that meets the demand with the engine off"),
        AECMS_SOC_TARGET = 315 => Var::real("aecms_soc_target").parameter().start_real(0.6).range(0.0, 1.0)
            .desc("Adaptive ECMS: SOC the equivalence factor steers to"),
        AECMS_KP = 316 => Var::real("aecms_kp").parameter().start_real(20.0).min(0.0)
            .desc("Adaptive ECMS: s = s0 + kp (soc_target - soc) + ki * integral, per unit SOC"),
        AECMS_KI = 317 => Var::real("aecms_ki").parameter().unit("1/s").start_real(0.0).min(0.0)
            .desc("Adaptive ECMS: integral gain per unit SOC and second"),
        AECMS_S0 = 318 => Var::real("aecms_s0").parameter().start_real(3.2).min(0.0)
            .desc("Adaptive ECMS: equivalence factor at the target SOC"),
        AECMS_S_MIN = 319 => Var::real("aecms_s_min").parameter().start_real(1.0).min(0.0)
            .desc("Adaptive ECMS: lower bound of the factor"),
        AECMS_S_MAX = 320 => Var::real("aecms_s_max").parameter().start_real(6.0).min(0.0)
            .desc("Adaptive ECMS: upper bound of the factor"),
        AECMS_ELECTRIC_CANDIDATE = 321 => Var::boolean("aecms_electric_candidate").parameter().start_boolean(true)
            .desc("Adaptive ECMS also considers the engine-off EM torque"),
        QTABLE_SYNC = 322 => Var::boolean("qtable_sync").parameter().start_boolean(true)
            .desc("Save the Q-table file durably: fsync it and its folder at every save. false: atomically only (temporary file and rename; a power loss may lose the last saves), for a master that makes its own checkpoints durable, as hevsim train does"),
        PECMS_SPEED_HORIZON = 323 => Var::real("pecms_speed_horizon").parameter().unit("s").start_real(0.0).range(0.0, 10.0)
            .desc("Predictive adaptive ECMS: how far ahead the last step's acceleration is extrapolated (0.5 = the middle of the coming 1 s step; 0 with pecms_demand_horizon 0 = aecms)"),
        PECMS_DEMAND_HORIZON = 324 => Var::real("pecms_demand_horizon").parameter().unit("s").start_real(0.25).range(0.0, 10.0)
            .desc("Predictive adaptive ECMS: how far ahead the torque demand's last change is extrapolated (a quarter of the step: the driver's demand partly reverses from one step to the next)"),
        PECMS_DEMAND_MAX = 325 => Var::real("pecms_demand_max").parameter().unit("N.m").start_real(400.0).range(1e-6, 1e5)
            .desc("Predictive adaptive ECMS: a rising predicted demand is capped here (the plant's full-accelerator demand torque_ref); never below the observed demand"),
        SUPERVISOR_MARGINS = 326 => Var::string("supervisor_margins").parameter().start_string("0,10,20,40,80,160")
            .desc("supervisor: the actions, EM torque margins [N.m] above adaptive ECMS's electric torque, comma-separated, increasing, the first 0"),
        SUPERVISOR_SPEED_EDGES = 327 => Var::string("supervisor_speed_edges").parameter().start_string("5,15")
            .desc("supervisor: upper edges of the state's speed bins [m/s], comma-separated, increasing"),
        SUPERVISOR_DEMAND_EDGES = 328 => Var::string("supervisor_demand_edges").parameter().start_string("20,40,60,80,110,150,200")
            .desc("supervisor: upper edges of the state's torque-demand bins [N.m], comma-separated, increasing"),
        SUPERVISOR_EPSILON0 = 329 => Var::real("supervisor_epsilon0").parameter().start_real(0.2).range(0.0, 1.0)
            .desc("supervisor: exploration rate of iteration 1, halved every supervisor_epsilon_half_life iterations"),
        SUPERVISOR_EPSILON_HALF_LIFE = 330 => Var::real("supervisor_epsilon_half_life").parameter().start_real(50.0).range(1e-6, 1e9)
            .desc("supervisor: iterations over which the exploration rate halves"),
        SUPERVISOR_EPSILON_LAST_ITERATION = 331 => Var::integer("supervisor_epsilon_last_iteration").parameter().start_integer(400).min(0.0)
            .desc("supervisor: the last iteration that explores (none after it, so the greedy economy settles)"),
        SUPERVISOR_SEARCH_ITERATIONS = 332 => Var::integer("supervisor_search_iterations").parameter().start_integer(8).range(1.0, 64.0)
            .desc("supervisor: golden-section iterations of its ECMS search over the EM command (then one parabolic step)"),
        SUPERVISOR_WARM_VISITS = 333 => Var::integer("supervisor_warm_visits").parameter().start_integer(5).min(0.0)
            .desc("supervisor: visits the ECMS warm start's model prices count as"),
        PLANT_RECORD = 334 => Var::string("plant_record").parameter().start_string("")
            .desc("The plant this controller runs with, as JSON (model_name, guid, file, parameters, controller_model), stored verbatim as the plant field of every learned file it writes; empty = unknown (the file then has no plant field)"),
        SUPERVISOR_LEARN_PLANT = 335 => Var::boolean("supervisor_learn_plant").parameter().start_boolean(true)
            .desc("supervisor: learn a correction of the model (the EM's effect at the engine shaft, the engine's fuel rate) from the measured fuel rate and battery power, and act on the corrected model"),
    }
}

const N: usize = OWN.len() + POWERTRAIN_PARAMETERS.len();
static ALL: [Var; N] = crate::concat(OWN, POWERTRAIN_PARAMETERS);

pub static DESCRIPTION: ModelDescription = ModelDescription {
    model_name: "HevController",
    model_identifier: "HevController",
    description: "Supervisory controller of a parallel HEV: warm-start tabular Q-learning (cold, ECMS or heuristic \
                  start), ECMS, adaptive ECMS and predictive adaptive ECMS. One simulation run is one learning episode; \
                  see the README for the run protocol. Acts every 1 s: fixed communication step size",
    version: env!("CARGO_PKG_VERSION"),
    author: "hevsim",
    license: "MIT; component maps derived from NREL ADVISOR 2003 data and simses-lite (BSD-3-Clause), see resources/SOURCES.md",
    capabilities: Capabilities {
        can_handle_variable_communication_step_size: false,
        can_interpolate_inputs: false,
        max_output_derivative_order: 0,
        can_get_and_set_fmu_state: false,
        can_serialize_fmu_state: false,
    },
    log_categories: LOG_CATEGORIES,
    // Any run length works (the master or tool drives the controller for as long as its cycle lasts). 500 s with the
    // 1 s step makes tools that pick the step as stopTime / 500 (the FMU Compliance Checker's default) step it at
    // the 1 s it requires.
    default_experiment: Some((0.0, 500.0, 1.0)),
    variables: &ALL,
    index: hevsim_fmi2::variables::VarIndex::new(),
};

/// Value reference of the FMI 3.0 description's independent variable `time`.
pub const TIME_VR: u32 = 400;

/// The FMI 3.0 description's own variables: only `time` (the controller takes no input derivatives).
pub static FMI3: Fmi3Variables = Fmi3Variables {
    time_vr: TIME_VR,
    input_derivatives: &[],
};
