//! A system: a plant FMU, the controller FMU and a speed reference from a drive cycle, connected by variable name
//! and stepped together with a fixed communication step of 1 s.
//!
//! # Co-simulation order (Gauss-Seidel, no delay)
//!
//! At each communication point `t` (from the cycle's start, `t = t0 + k h`, `h` = [`STEP`]):
//!
//! 1. read the plant's outputs at `t`;
//! 2. set the controller's inputs `vehicle_speed, torque_demand, soc, fuel_rate, battery_power` (`fuel_rate` and
//!    `battery_power` are the plant's means over the step that just ended: the result of the previous action);
//! 3. controller `fmi2DoStep(t, h)`: it closes the previous transition and decides the EM torque for `[t, t+h]`;
//! 4. read `em_torque_cmd`;
//! 5. set the plant's `em_torque_cmd` and `speed_ref` ([`mod@reference`]: `v(t)` with its slope over the step as an
//!    input derivative when the plant can interpolate inputs, else `v(t+h)`);
//! 6. plant `fmi2DoStep(t, h)`.
//!
//! The controller's decision at `t` acts on the plant over `[t, t+h]`: there is no one-step delay. After the last
//! step the controller's inputs are set once more from the final plant outputs, then the controller is terminated
//! (it closes the last transition of the episode and, when training, writes its Q-table file in fmi2Terminate),
//! then the plant.
//!
//! With [`Order::Jacobi`] (`--order jacobi`) the step is the one of a Jacobi master (libcosim's fixed-step
//! algorithm, fmpy's SSP master): both FMUs step from `t` with the values transferred after the previous step, so
//! the plant applies the command the controller decided at `t - h` (over the first step, the controller's initial
//! output) and gets `speed_ref = v(t+h)` held over the step. Only the plant's inputs change: the controller still
//! sees the plant at `t`.
//!
//! One run is one episode. Between runs both instances are reset with fmi2Reset (cheap: the FMUs cache their maps
//! per process) and every parameter is written again. A run that fails is abandoned with fmi2Reset, never
//! fmi2Terminate, so the controller does not learn from (or save) a partial episode.

pub mod charge_balance;
pub mod mapping;
pub mod metrics;
pub mod params;
pub mod plant_model;
pub mod recorder;
pub mod reference;
pub mod signals;
pub mod ssp;
pub mod ssp_archive;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use crate::bail;
use crate::error::{Error, Result};
use crate::fmi::connections::{self, UnitScale};
use crate::fmi::{
    Causality, FmiError, Fmu, FmuInstance, InstanceOptions, LogMessage, LogSink,
    ParsedModelDescription, ScalarType, Status,
};
use hevsim_powertrain::params::PlantParams;
use hevsim_powertrain::powertrain::Powertrain;
use mapping::{Mapping, PlantWiring};
use metrics::{Accumulator, Metrics};
use params::{Assignment, Value};
use recorder::Timeseries;
use reference::{Feeding, ReferenceFeed};
use signals::{idx, Direction, CONTROLLER_INPUTS, N_SIGNALS, SIGNALS};

/// The communication step \[s\]: the paper's supervisory step, which the controller's reward assumes.
pub const STEP: f64 = 1.0;

/// `run_kind` codes of the controller protocol: those of `hevsim_control::RunKind`, the one table the FMU and the
/// master share.
pub mod run_kind {
    use hevsim_control::RunKind;

    pub const EXPLORATION: i32 = RunKind::Exploration.code();
    pub const GREEDY: i32 = RunKind::Greedy.code();
    pub const ECMS_WARM_START: i32 = RunKind::EcmsWarmStart.code();
    pub const SUPERVISOR_EXPLORATION: i32 = RunKind::SupervisorExploration.code();
    pub const SUPERVISOR_WARM_START: i32 = RunKind::SupervisorWarmStart.code();

    /// The name of a code (`"unknown"` for a code no run kind has).
    pub fn name(code: i32) -> &'static str {
        RunKind::from_code(code).map_or("unknown", RunKind::as_str)
    }
}

/// Controller parameters of the run protocol; the master sets them itself (not through `--set`).
pub const PROTOCOL_PARAMETERS: [&str; 5] =
    ["strategy", "warm_start", "learning", "seed", "qtable_path"];

/// The co-simulation order of a step (see the module documentation).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Order {
    /// Controller first, its command applied over the same step; the reference `v(t)` with its slope when the plant
    /// interpolates inputs.
    #[default]
    GaussSeidel,
    /// Both step from the previous transfer: the command reaches the plant one step later, the reference is
    /// `v(t+h)` held.
    Jacobi,
}

impl Order {
    pub fn as_str(self) -> &'static str {
        match self {
            Order::GaussSeidel => "gauss-seidel",
            Order::Jacobi => "jacobi",
        }
    }
}

/// What the user asks for: the two FMU files, the plant mapping and parameter assignments.
#[derive(Debug, Clone, Default)]
pub struct SystemSpec {
    pub plant: PathBuf,
    pub controller: PathBuf,
    pub mapping: Mapping,
    /// `(name, value)` for the plant, by the plant's own names.
    pub plant_params: Vec<(String, String)>,
    pub controller_params: Vec<(String, String)>,
    /// The quasi-static model of the plant the user names (`--plant-model`): a maps folder or a TOML model file
    /// ([`plant_model::read_model`]); needed for the DP and the SOC correction of a plant that is not ours.
    pub plant_model: Option<PathBuf>,
    /// What our controller is told of our plant.
    pub controller_model: plant_model::ControllerModel,
    /// Switch the FMUs' logging on and print every message.
    pub verbose: bool,
    pub order: Order,
    /// The unpacked .ssp archive the FMUs come from, kept as long as the spec.
    pub archive: Option<Arc<ssp_archive::Unpacked>>,
}

/// The controller's variables the master uses, by value reference.
#[derive(Debug, Clone)]
struct ControllerVars {
    inputs: [u32; 5],
    /// `em_torque_cmd`, then `reward` and `episode_return` when the controller has them.
    outputs: Vec<u32>,
    r_tot: u32,
    episode_return: u32,
    run_kind: u32,
    iteration: u32,
    updates: u32,
    q_updated: u32,
    next_run_greedy: u32,
    /// strategy, warm_start, learning, qtable_path (String), seed (Integer).
    strings: [u32; 4],
    seed: u32,
    /// `qtable_sync` (Boolean parameter), when the controller has it.
    qtable_sync: Option<u32>,
    /// `gear` (Integer input), when the controller reads the plant's gear.
    gear: Option<u32>,
}

fn controller_vars(md: &ParsedModelDescription, fmu: &Path) -> Result<ControllerVars> {
    let ctx = |e: crate::fmi::ConnectionError| {
        Error::from(e).context(format!(
            "controller FMU {} (the hevsim controller protocol)",
            fmu.display()
        ))
    };
    let var = |name: &str, c: Causality, ty: ScalarType| {
        connections::find_typed(md, name, &[c], ty)
            .map(|v| v.value_reference)
            .map_err(ctx)
    };
    let out = Causality::Output;
    let par = Causality::Parameter;
    let mut inputs = [0; 5];
    for (slot, &s) in inputs.iter_mut().zip(&CONTROLLER_INPUTS) {
        *slot = var(SIGNALS[s].name, Causality::Input, ScalarType::Real)?;
    }
    let episode_return = var("episode_return", out, ScalarType::Real)?;
    let outputs = vec![
        var("em_torque_cmd", out, ScalarType::Real)?,
        var("reward", out, ScalarType::Real)?,
        episode_return,
    ];
    Ok(ControllerVars {
        inputs,
        outputs,
        r_tot: var("r_tot", out, ScalarType::Real)?,
        episode_return,
        run_kind: var("run_kind", out, ScalarType::Integer)?,
        iteration: var("iteration", out, ScalarType::Integer)?,
        updates: var("updates", out, ScalarType::Integer)?,
        q_updated: var("q_updated", out, ScalarType::Boolean)?,
        next_run_greedy: var("next_run_greedy", out, ScalarType::Boolean)?,
        strings: [
            var("strategy", par, ScalarType::String)?,
            var("warm_start", par, ScalarType::String)?,
            var("learning", par, ScalarType::String)?,
            var("qtable_path", par, ScalarType::String)?,
        ],
        seed: var("seed", par, ScalarType::Integer)?,
        qtable_sync: connections::find_typed(md, "qtable_sync", &[par], ScalarType::Boolean)
            .ok()
            .map(|v| v.value_reference),
        gear: connections::find_typed(md, "gear", &[Causality::Input], ScalarType::Integer)
            .ok()
            .map(|v| v.value_reference),
    })
}

/// Everything resolved once per system and shared read-only by its instances (one per thread). Clone: a run that
/// differs by one parameter (the charge balance's initial SOC) uses a copy with that assignment added.
#[derive(Debug, Clone)]
pub struct Wiring {
    pub plant: PlantWiring,
    pub feeding: Feeding,
    pub order: Order,
    /// Plant outputs read as Real: value references, and (our signal, scale) of each.
    real_vrs: Vec<u32>,
    real_map: Vec<(usize, UnitScale)>,
    /// Plant outputs read as Integer.
    int_vrs: Vec<u32>,
    int_map: Vec<usize>,
    /// speed_ref and em_torque_cmd on the plant.
    input_vrs: [u32; 2],
    input_scale: [UnitScale; 2],
    ctrl: ControllerVars,
    plant_params: Vec<Assignment>,
    controller_params: Vec<Assignment>,
    /// Plant outputs recorded (connected), in [`SIGNALS`] order.
    recorded: Vec<usize>,
    columns: Vec<String>,
    integer_columns: Vec<bool>,
    has_fuel_mass: bool,
    has_distance: bool,
    /// The road load of the drive-quality ratings: our plant's with the parameters the system sets.
    pub road: hevsim_powertrain::drive_quality::RoadLoad,
    /// (plant, controller) value references of the gear, read and passed on at every step, when the plant's gear
    /// is connected as an Integer and the controller reads one.
    pub gear_link: Option<(u32, u32)>,
}

impl Wiring {
    /// Timeseries column names: time, speed_ref, the connected plant outputs, em_torque_cmd, reward,
    /// episode_return (our names).
    pub fn columns(&self) -> &[String] {
        &self.columns
    }

    /// An empty timeseries for a run of `feed`.
    pub fn timeseries(&self, feed: &ReferenceFeed) -> Timeseries {
        Timeseries::new(
            self.columns.clone(),
            self.integer_columns.clone(),
            feed.steps + 1,
        )
    }
}

/// The two loaded FMUs and their wiring; instantiate one [`System`] per thread.
pub struct LoadedSystem {
    pub plant: Fmu,
    pub controller: Fmu,
    pub wiring: Arc<Wiring>,
    plant_path: PathBuf,
    controller_path: PathBuf,
    options: InstanceOptions,
    /// The plant this system runs, as the learned files record it.
    pub plant_record: hevsim_control::PlantRecord,
    /// The quasi-static model of the plant, or why there is none.
    model: std::result::Result<ResolvedModel, String>,
}

/// The quasi-static model of the plant and the folder its maps come from.
#[derive(Debug, Clone)]
pub struct ResolvedModel {
    pub model: Arc<Powertrain>,
    pub maps_dir: PathBuf,
    /// Where the model comes from, for the user: the plant's own resources, its maps_dir, or --plant-model.
    pub origin: String,
}

/// Every powertrain constant (the parameters both our FMUs have) of `p`, as `--set` text: the controller given the
/// true model.
fn powertrain_constants(p: &PlantParams) -> Vec<(String, String)> {
    use hevsim_model_description::powertrain_params::{self as pt, POWERTRAIN_PARAMETERS};
    POWERTRAIN_PARAMETERS
        .iter()
        .filter_map(|v| {
            let text = pt::get_real(p, v.vr)
                .map(|x| format!("{x:?}"))
                .or_else(|| pt::get_integer(p, v.vr).map(|i| i.to_string()))
                .or_else(|| pt::get_string(p, v.vr).map(str::to_string))?;
            Some((v.name.to_string(), text))
        })
        .collect()
}

/// The model of the plant of `spec` ([`plant_model`]): `Err(why)` when there is none (another plant and no
/// `--plant-model`); an error of the whole load when the named maps or model cannot be used.
fn plant_model_of(
    spec: &SystemSpec,
    plant: &Fmu,
    assignments: &[Assignment],
) -> Result<std::result::Result<ResolvedModel, String>> {
    let pmd = plant.description();
    if let Some(path) = &spec.plant_model {
        let (params, dir) = plant_model::read_model(path)?;
        let origin = format!("--plant-model {}", path.display());
        let model = plant_model::build(params, &dir, &origin)?;
        return Ok(Ok(ResolvedModel {
            model,
            maps_dir: dir,
            origin,
        }));
    }
    let Some(params) = our_plant_params(pmd, assignments) else {
        return Ok(Err(format!(
            "plant FMU {} is model {:?}, not our HevPlant: hevsim has no quasi-static model of it (its vehicle, maps              and pack are unknown); name one with --plant-model DIR_OR_FILE (a maps folder, or a TOML file with              `maps = \"DIR\"` and a [params] table of plant parameters)",
            spec.plant.display(),
            pmd.model_name
        )));
    };
    let maps_dir = assignments.iter().rev().find_map(|a| match &a.value {
        Value::String(s) if a.name == "maps_dir" && !s.is_empty() => Some(PathBuf::from(s)),
        _ => None,
    });
    let (dir, origin) = match maps_dir {
        Some(d) => {
            let o = format!("plant parameter maps_dir = {}", d.display());
            (d, o)
        }
        None => {
            let d = plant.extracted_dir().join("resources");
            let o = format!(
                "the maps in the resources of plant FMU {}",
                spec.plant.display()
            );
            (d, o)
        }
    };
    let model = plant_model::build(params, &dir, &origin)?;
    Ok(Ok(ResolvedModel {
        model,
        maps_dir: dir,
        origin,
    }))
}

/// Logging always on (an FMU's own explanation of an error then reaches the error message, which quotes its last
/// messages; our FMUs log a handful of events per run, nothing per step); printed: warnings, or everything when
/// `verbose`.
fn instance_options(verbose: bool) -> InstanceOptions {
    InstanceOptions {
        logging_on: true,
        sink: if verbose {
            LogSink::Stderr
        } else {
            warnings_only()
        },
        ..InstanceOptions::default()
    }
}

fn warnings_only() -> LogSink {
    // Errors come back in the FmiError (which quotes the FMU's last messages); warnings would be lost otherwise.
    LogSink::Custom(Arc::new(|m: &LogMessage| {
        if m.status == Status::Warning {
            eprintln!("{m}");
        }
    }))
}

/// Our HevPlant's parameters with `assignments` applied to its start values, through its variable table; `None`
/// for another plant.
fn our_plant_params(
    md: &ParsedModelDescription,
    assignments: &[Assignment],
) -> Option<PlantParams> {
    if md.model_name != "HevPlant" {
        return None;
    }
    use hevsim_model_description::{plant, powertrain_params};
    let mut p = PlantParams::default();
    // The FMU refuses a value its parameters do not accept, so the values that reach a run are valid here too; an
    // assignment to a variable that is not a powertrain parameter (an unconnected input) changes nothing.
    for a in assignments {
        match &a.value {
            Value::Real(x) => {
                plant::set_real_param(&mut p, a.vr, *x);
            }
            Value::Integer(i) => {
                powertrain_params::set_integer(&mut p, a.vr, *i);
            }
            Value::String(s) => {
                let _ = powertrain_params::set_string(&mut p, a.vr, s);
            }
            Value::Boolean(_) => {}
        }
    }
    Some(p)
}

impl LoadedSystem {
    /// Load both FMUs and resolve every connection and parameter.
    pub fn load(spec: &SystemSpec) -> Result<LoadedSystem> {
        let plant = Fmu::load(&spec.plant)?;
        let controller = Fmu::load(&spec.controller)?;
        let pmd = plant.description();
        let cmd = controller.description();
        let wiring = mapping::resolve(pmd, &spec.mapping, &spec.plant)?;
        let ctrl = controller_vars(cmd, &spec.controller)?;

        let mut feeding = Feeding::EndOfStep;
        if spec.order == Order::GaussSeidel
            && pmd.co_simulation.can_interpolate_inputs
            && plant.library().takes_input_derivatives()
        {
            feeding = Feeding::InputDerivatives;
        }
        let (mut real_vrs, mut real_map, mut int_vrs, mut int_map) =
            (vec![], vec![], vec![], vec![]);
        let mut recorded = Vec::new();
        // The controller's inputs first, in CONTROLLER_INPUTS order: a run that records nothing reads only those at
        // each point (and the benchmark's bare loop hands them to the controller as they come).
        let mut outputs: Vec<&mapping::Connection> = wiring
            .connections
            .iter()
            .filter(|c| SIGNALS[c.signal].direction == Direction::PlantOutput)
            .collect();
        outputs.sort_by_key(|c| (!CONTROLLER_INPUTS.contains(&c.signal), c.signal));
        for c in outputs {
            if c.ty == ScalarType::Real {
                real_vrs.push(c.vr);
                real_map.push((c.signal, c.scale));
            } else {
                int_vrs.push(c.vr);
                int_map.push(c.signal);
            }
        }
        debug_assert!(real_map
            .iter()
            .take(CONTROLLER_INPUTS.len())
            .map(|x| x.0)
            .eq(CONTROLLER_INPUTS));
        recorded.extend(
            wiring
                .connections
                .iter()
                .filter(|c| SIGNALS[c.signal].direction == Direction::PlantOutput)
                .map(|c| c.signal),
        );
        let input = |s: usize| {
            let c = wiring.get(s).expect("plant inputs are required");
            (c.vr, c.scale)
        };
        let (sr, em) = (input(idx::SPEED_REF), input(idx::EM_TORQUE_CMD));

        let plant_name = spec.plant.display().to_string();
        let plant_params = spec
            .plant_params
            .iter()
            .map(|(n, v)| {
                params::resolve_plant(
                    pmd,
                    &wiring.parameters,
                    n,
                    v,
                    &format!("plant FMU {plant_name}"),
                )
            })
            .collect::<Result<Vec<_>>>()?;
        let controller_name = spec.controller.display().to_string();
        let mut controller_params = Vec::new();
        for (n, v) in &spec.controller_params {
            if PROTOCOL_PARAMETERS.contains(&n.as_str()) {
                bail!(
                    "controller parameter {n}: the master sets it from the command (use --{} instead of --set)",
                    n.replace('_', "-")
                );
            }
            controller_params.push(params::resolve(
                cmd,
                n,
                v,
                &format!("controller FMU {controller_name}"),
            )?);
        }
        let ours = pmd.model_name == "HevPlant";
        let model = plant_model_of(spec, &plant, &plant_params)?;
        // What our controller is told of the plant (plant_model::ControllerModel): by default the plant's modelling
        // modes only; with `plant`, every powertrain constant of the plant's model and its maps folder. A constant
        // set on the controller itself always wins.
        if cmd.model_name == "HevController" {
            let set_on_controller = |n: &str| spec.controller_params.iter().any(|(c, _)| c == n);
            let shared = |n: &str| {
                cmd.variable(n)
                    .is_some_and(|var| var.causality == Causality::Parameter)
            };
            let mut copy: Vec<(String, String)> = Vec::new();
            match spec.controller_model {
                plant_model::ControllerModel::Nominal if ours => {
                    for (n, v) in &spec.plant_params {
                        if plant_model::MODE_PARAMETERS.contains(&n.as_str()) {
                            copy.push((n.clone(), v.clone()));
                        }
                    }
                }
                plant_model::ControllerModel::Nominal => {}
                plant_model::ControllerModel::Plant => {
                    let m = model
                        .as_ref()
                        .map_err(|why| Error::new(format!("--controller-model plant: {why}")))?;
                    copy = powertrain_constants(&m.model.params);
                    copy.push(("maps_dir".into(), m.maps_dir.display().to_string()));
                }
            }
            for (n, v) in copy {
                if shared(&n) && !set_on_controller(&n) {
                    let origin = format!(
                        "controller FMU {controller_name} ({n} from the plant, --controller-model {})",
                        spec.controller_model.as_str()
                    );
                    controller_params.push(params::resolve(cmd, &n, &v, &origin)?);
                }
            }
        }
        // The plant record, stored by a controller that has the parameter in every learned file it writes.
        let plant_record = params::plant_record(pmd, &spec.plant, &spec.plant_params);
        controller_params.extend(params::record_assignment(
            cmd,
            &plant_record,
            &spec.controller_params,
        ));
        for a in &plant_params {
            if let Some(c) = wiring
                .connections
                .iter()
                .find(|c| c.vr == a.vr && SIGNALS[c.signal].direction == Direction::PlantInput)
            {
                bail!(
                    "plant parameter {}: it is the input connected to our {}, which the master sets every step",
                    a.name,
                    SIGNALS[c.signal].name
                );
            }
        }

        let mut columns = vec!["time".to_string(), "speed_ref".to_string()];
        let mut integer_columns = vec![false, false];
        for &s in &recorded {
            columns.push(SIGNALS[s].name.to_string());
            integer_columns.push(SIGNALS[s].integer);
        }
        for n in ["em_torque_cmd", "reward", "episode_return"] {
            columns.push(n.to_string());
            integer_columns.push(false);
        }
        let gear_link = match (wiring.get(idx::GEAR), ctrl.gear) {
            (Some(c), Some(cvr)) if c.ty == ScalarType::Integer && c.scale.is_identity() => {
                Some((c.vr, cvr))
            }
            _ => None,
        };
        let has_fuel_mass = wiring.get(idx::FUEL_MASS).is_some();
        let has_distance = wiring.get(idx::DISTANCE).is_some();
        let options = instance_options(spec.verbose);
        // The road load of the plant's model; another plant's vehicle without --plant-model is unknown to the
        // master: its runs are rated with our vehicle's road load (the ratings are ratios, the road load only weights
        // the cycle's intervals; the EPA tolerance ignores it).
        let road = hevsim_powertrain::drive_quality::RoadLoad::from_params(
            &model
                .as_ref()
                .map_or_else(|_| PlantParams::default(), |m| m.model.params.clone()),
        );
        Ok(LoadedSystem {
            plant,
            controller,
            wiring: Arc::new(Wiring {
                plant: wiring,
                feeding,
                order: spec.order,
                real_vrs,
                real_map,
                int_vrs,
                int_map,
                input_vrs: [sr.0, em.0],
                input_scale: [sr.1, em.1],
                ctrl,
                plant_params,
                controller_params,
                gear_link,
                recorded,
                columns,
                integer_columns,
                has_fuel_mass,
                has_distance,
                road,
            }),
            plant_path: spec.plant.clone(),
            controller_path: spec.controller.clone(),
            options,
            plant_record,
            model,
        })
    }

    /// Lines worth telling the user once: how the reference is fed, unit assumptions.
    pub fn notes(&self) -> Vec<String> {
        let mut notes = self.wiring.plant.notes.clone();
        if self.wiring.order == Order::Jacobi {
            notes.push(format!(
                "jacobi order: the plant applies the command decided one step earlier, and speed_ref is fed with the \
                 reference at the end of each step, v(t + {STEP} s), held over the step"
            ));
        } else if self.wiring.feeding == Feeding::EndOfStep {
            notes.push(format!(
                "plant FMU {} does not interpolate inputs (canInterpolateInputs=false): speed_ref is fed with the \
                 reference at the end of each step, v(t + {STEP} s), held over the step",
                self.plant_path.display()
            ));
        }
        notes
    }

    pub fn plant_path(&self) -> &Path {
        &self.plant_path
    }

    pub fn controller_path(&self) -> &Path {
        &self.controller_path
    }

    /// The plant parameters of our HevPlant as this system sets them (its start values with every assignment of
    /// `--set plant.NAME=VALUE` or the system file applied), for the quasi-static models that accompany the FMU
    /// runs (DP, SOC correction, replays); `None` for another plant.
    pub fn plant_params(&self) -> Option<PlantParams> {
        our_plant_params(self.plant.description(), &self.wiring.plant_params)
    }

    /// The controller's parameter assignments of every run: its own (`--set controller.NAME`, the system file) and
    /// those copied from the plant as `--controller-model` asks.
    pub fn controller_assignments(&self) -> &[Assignment] {
        &self.wiring.controller_params
    }

    /// Writes the plant assignments of this system into a plant instance of its own (before initialisation).
    pub fn apply_plant_params(&self, plant: &mut FmuInstance) -> Result<(), FmiError> {
        params::apply(plant, &self.wiring.plant_params)
    }

    /// The quasi-static powertrain of the plant that runs: for our HevPlant its parameters as this system sets
    /// them on its own maps (its `maps_dir`, else the plant FMU's resources), or the model of `--plant-model`. An
    /// error saying why for another plant without `--plant-model`.
    pub fn plant_model(&self) -> Result<Arc<Powertrain>> {
        self.model
            .as_ref()
            .map(|m| m.model.clone())
            .map_err(|why| Error::new(why.clone()))
    }

    /// [`Self::plant_model`] with the folder of its maps and where it comes from.
    pub fn resolved_model(&self) -> std::result::Result<&ResolvedModel, &str> {
        self.model.as_ref().map_err(String::as_str)
    }

    /// One plant and one controller instance. `tag` is appended to the instance names.
    pub fn instantiate(&self, tag: &str) -> Result<System> {
        let plant = self
            .plant
            .instantiate_with(&format!("plant{tag}"), &self.options)
            .map_err(|e| {
                Error::from(e).context(format!("plant FMU {}", self.plant_path.display()))
            })?;
        let controller = self
            .controller
            .instantiate_with(&format!("controller{tag}"), &self.options)
            .map_err(|e| {
                Error::from(e).context(format!("controller FMU {}", self.controller_path.display()))
            })?;
        let w = self.wiring.clone();
        Ok(System {
            plant,
            controller,
            real_buf: vec![0.0; w.real_vrs.len()],
            int_buf: vec![0; w.int_vrs.len()],
            row: vec![0.0; w.columns.len()],
            values: [0.0; N_SIGNALS],
            ctrl_out: vec![0.0; w.ctrl.outputs.len()],
            w,
            plant_path: self.plant_path.clone(),
            controller_path: self.controller_path.clone(),
            fresh: true,
            qtable_sync: None,
        })
    }
}

/// The protocol parameters of one run.
#[derive(Debug, Clone)]
pub struct ControllerSetup {
    /// `qlearning`, `ecms`, `aecms` or `pecms`.
    pub strategy: String,
    /// `cold`, `ecms` or `heuristic`.
    pub warm_start: String,
    /// `train` or `off`.
    pub learning: String,
    pub seed: i32,
    /// The Q-table file (empty: none).
    pub qtable_path: String,
}

/// What the controller reported about a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerReport {
    /// [`run_kind`] code, read after initialisation.
    pub run_kind: i32,
    /// Completed iterations before and after the run (after fmi2Terminate).
    pub iteration_before: i32,
    pub iteration: i32,
    pub updates: i32,
    pub episode_return: f64,
    pub r_tot: f64,
    pub q_updated: bool,
    pub next_run_greedy: bool,
}

/// A completed run.
#[derive(Debug, Clone, Copy)]
pub struct Episode {
    pub metrics: Metrics,
    pub report: ControllerReport,
    pub steps: usize,
    /// Wall time of the step loop alone (no set-up or termination) \[s\].
    pub loop_seconds: f64,
}

/// A run that stopped on an error: the message names the FMU and the time; the metrics cover the points
/// observed so far.
#[derive(Debug, Clone)]
pub struct RunFailure {
    pub error: Error,
    /// Boxed: the drive-quality rating makes the metrics large, and failures are rare.
    pub metrics: Box<Metrics>,
    /// Steps completed.
    pub steps: usize,
}

impl std::fmt::Display for RunFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.error.fmt(f)
    }
}

/// A plant instance and a controller instance with preallocated buffers, run one episode at a time.
pub struct System {
    plant: FmuInstance,
    controller: FmuInstance,
    w: Arc<Wiring>,
    plant_path: PathBuf,
    controller_path: PathBuf,
    /// No run yet since instantiation (no reset needed).
    fresh: bool,
    /// Value of the controller's `qtable_sync` for every run; `None`: left at the FMU's default.
    qtable_sync: Option<bool>,
    real_buf: Vec<f64>,
    int_buf: Vec<i32>,
    /// Our signals (our units).
    values: [f64; N_SIGNALS],
    ctrl_out: Vec<f64>,
    row: Vec<f64>,
}

#[derive(Clone, Copy)]
enum Who {
    Plant,
    Controller,
}

impl System {
    pub fn wiring(&self) -> &Wiring {
        &self.w
    }

    /// Step every following run in `order` (the system was loaded with its own; Jacobi feeds the reference at the
    /// end of the step).
    pub fn set_order(&mut self, order: Order) {
        let mut w: Wiring = (*self.w).clone();
        w.order = order;
        if order == Order::Jacobi {
            w.feeding = Feeding::EndOfStep;
        }
        self.w = Arc::new(w);
    }

    /// Set the controller's `qtable_sync` for every following run (if it has that parameter): training turns the
    /// per-save fsync off because it makes its own checkpoints durable.
    pub fn set_qtable_sync(&mut self, sync: bool) {
        self.qtable_sync = Some(sync);
    }

    fn fail(&self, who: Who, t: f64, e: FmiError) -> Error {
        let (what, path) = match who {
            Who::Plant => ("plant", &self.plant_path),
            Who::Controller => ("controller", &self.controller_path),
        };
        Error::new(format!(
            "{what} FMU {} failed at t = {t} s: {e}",
            path.display()
        ))
    }

    /// Reset (unless fresh), write the parameters, initialise both instances. Returns (run_kind, iteration).
    fn start(&mut self, feed: &ReferenceFeed, setup: &ControllerSetup) -> Result<(i32, i32)> {
        self.start_until(feed, setup, Some(feed.end_time()))
    }

    /// [`Self::start`] with the stop time given to both instances (`None`: open-ended, for runs that go on past
    /// the feed's end, as the charge balance's back-to-back repeats).
    fn start_until(
        &mut self,
        feed: &ReferenceFeed,
        setup: &ControllerSetup,
        stop: Option<f64>,
    ) -> Result<(i32, i32)> {
        let t0 = feed.t0;
        let tp = |s: &Self, e| s.fail(Who::Plant, t0, e);
        let tc = |s: &Self, e| s.fail(Who::Controller, t0, e);
        if !self.fresh {
            self.plant.reset().map_err(|e| tp(self, e))?;
            self.controller.reset().map_err(|e| tc(self, e))?;
        }
        self.fresh = false;
        let w = self.w.clone();
        params::apply(&mut self.plant, &w.plant_params).map_err(|e| tp(self, e))?;
        let c = &w.ctrl;
        self.controller
            .set_string(
                &c.strings,
                &[
                    &setup.strategy,
                    &setup.warm_start,
                    &setup.learning,
                    &setup.qtable_path,
                ],
            )
            .and_then(|()| self.controller.set_integer(&[c.seed], &[setup.seed]))
            .and_then(|()| match (c.qtable_sync, self.qtable_sync) {
                (Some(vr), Some(v)) => self.controller.set_boolean(&[vr], &[v]),
                _ => Ok(()),
            })
            .and_then(|()| params::apply(&mut self.controller, &w.controller_params))
            .map_err(|e| tc(self, e))?;
        self.plant
            .setup_experiment(None, t0, stop)
            .and_then(|()| self.plant.enter_initialization_mode())
            .and_then(|()| {
                let (r, _) = feed.input(0, w.feeding);
                self.plant
                    .set_real(&w.input_vrs[..1], &[w.input_scale[0].apply(r)])
            })
            .and_then(|()| self.plant.exit_initialization_mode())
            .map_err(|e| tp(self, e))?;
        self.controller
            .setup_experiment(None, t0, stop)
            .and_then(|()| self.controller.enter_initialization_mode())
            .and_then(|()| self.controller.exit_initialization_mode())
            .map_err(|e| tc(self, e))?;
        let mut ints = [0i32; 2];
        self.controller
            .get_integer(&[c.run_kind, c.iteration], &mut ints)
            .map_err(|e| tc(self, e))?;
        Ok((ints[0], ints[1]))
    }

    /// Read the plant's outputs into `self.values` (our units): all of them, or (`all = false`) only the
    /// controller's inputs, which come first in `real_vrs`.
    #[inline]
    fn read_plant(&mut self, all: bool) -> Result<(), FmiError> {
        let w = &*self.w;
        let n = if all {
            w.real_vrs.len()
        } else {
            CONTROLLER_INPUTS.len()
        };
        self.plant
            .get_real(&w.real_vrs[..n], &mut self.real_buf[..n])?;
        for (x, &(s, scale)) in self.real_buf[..n].iter().zip(&w.real_map) {
            self.values[s] = if scale.is_identity() {
                *x
            } else {
                scale.invert(*x)
            };
        }
        if all && !w.int_vrs.is_empty() {
            self.plant.get_integer(&w.int_vrs, &mut self.int_buf)?;
            for (x, &s) in self.int_buf.iter().zip(&w.int_map) {
                self.values[s] = *x as f64;
            }
        }
        Ok(())
    }

    #[inline]
    fn set_controller_inputs(&mut self) -> Result<(), FmiError> {
        let v = &self.values;
        let inputs = CONTROLLER_INPUTS.map(|s| v[s]);
        self.controller.set_real(&self.w.ctrl.inputs, &inputs)?;
        if let Some((pvr, cvr)) = self.w.gear_link {
            let mut g = [0];
            self.plant.get_integer(&[pvr], &mut g)?;
            self.controller.set_integer(&[cvr], &g)?;
        }
        Ok(())
    }

    #[inline]
    fn record(&mut self, rec: &mut Timeseries, t: f64, speed_ref: f64) {
        let w = &*self.w;
        let row = &mut self.row;
        row[0] = t;
        row[1] = speed_ref;
        for (slot, &s) in row[2..].iter_mut().zip(&w.recorded) {
            *slot = self.values[s];
        }
        let n = 2 + w.recorded.len();
        row[n..n + self.ctrl_out.len()].copy_from_slice(&self.ctrl_out);
        rec.push(row);
    }

    /// The step loop: points 0..steps-1, each followed by its step.
    fn run_steps(
        &mut self,
        feed: &ReferenceFeed,
        acc: &mut Accumulator,
        rec: &mut Option<&mut Timeseries>,
        done: &mut usize,
    ) -> Result<()> {
        let w = self.w.clone();
        let n_out = if rec.is_some() {
            w.ctrl.outputs.len()
        } else {
            1
        };
        let h = feed.h;
        let all = rec.is_some();
        let jacobi = w.order == Order::Jacobi;
        // Jacobi: the command of the previous transfer (before the first step, the controller's initial output).
        let mut pending = 0.0;
        if jacobi {
            self.controller
                .get_real(&w.ctrl.outputs[..1], &mut self.ctrl_out[..1])
                .map_err(|e| self.fail(Who::Controller, feed.t0, e))?;
            pending = self.ctrl_out[0];
        }
        for k in 0..feed.steps {
            let t = feed.time(k);
            self.read_plant(all || k == 0)
                .map_err(|e| self.fail(Who::Plant, t, e))?;
            acc.observe(k, t, feed.at_point[k], &self.values, h, all || k == 0);
            self.set_controller_inputs()
                .and_then(|()| self.controller.do_step(t, h))
                .and_then(|()| {
                    self.controller
                        .get_real(&w.ctrl.outputs[..n_out], &mut self.ctrl_out[..n_out])
                })
                .map_err(|e| self.fail(Who::Controller, t, e))?;
            let cmd = if jacobi {
                std::mem::replace(&mut pending, self.ctrl_out[0])
            } else {
                self.ctrl_out[0]
            };
            self.values[idx::EM_TORQUE_CMD] = cmd;
            if let Some(r) = rec.as_deref_mut() {
                self.record(r, t, feed.at_point[k]);
            }
            let (r, dr) = feed.input(k, w.feeding);
            self.values[idx::SPEED_REF] = r;
            let [sr, em] = w.input_scale;
            let plant = &mut self.plant;
            let res = plant
                .set_real(&w.input_vrs, &[sr.apply(r), em.apply(cmd)])
                .and_then(|()| match w.feeding {
                    Feeding::InputDerivatives => {
                        plant.set_real_input_derivatives(&w.input_vrs[..1], &[1], &[sr.factor * dr])
                    }
                    Feeding::EndOfStep => Ok(()),
                })
                .and_then(|()| plant.do_step(t, h));
            res.map_err(|e| self.fail(Who::Plant, t, e))?;
            *done = k + 1;
        }
        Ok(())
    }

    /// Close the run: final observation, controller terminate (the last transition, the Q-table file), plant
    /// terminate.
    fn finish(
        &mut self,
        feed: &ReferenceFeed,
        acc: &mut Accumulator,
        rec: &mut Option<&mut Timeseries>,
        report: &mut ControllerReport,
    ) -> Result<()> {
        let w = self.w.clone();
        let t = feed.end_time();
        let k = feed.steps;
        self.read_plant(true)
            .map_err(|e| self.fail(Who::Plant, t, e))?;
        acc.observe(k, t, feed.at_point[k], &self.values, feed.h, true);
        let c = &w.ctrl;
        self.set_controller_inputs()
            .and_then(|()| self.controller.terminate())
            .map_err(|e| self.fail(Who::Controller, t, e))?;
        let mut ints = [0i32; 2];
        let mut reals = [0.0; 2];
        let mut bools = [false; 2];
        self.controller
            .get_integer(&[c.iteration, c.updates], &mut ints)
            .and_then(|()| {
                self.controller
                    .get_real(&[c.episode_return, c.r_tot], &mut reals)
            })
            .and_then(|()| {
                self.controller
                    .get_boolean(&[c.q_updated, c.next_run_greedy], &mut bools)
            })
            .and_then(|()| self.controller.get_real(&c.outputs, &mut self.ctrl_out))
            .map_err(|e| self.fail(Who::Controller, t, e))?;
        report.iteration = ints[0];
        report.updates = ints[1];
        report.episode_return = reals[0];
        report.r_tot = reals[1];
        report.q_updated = bools[0];
        report.next_run_greedy = bools[1];
        if let Some(r) = rec.as_deref_mut() {
            self.record(r, t, feed.at_point[k]);
        }
        self.plant
            .terminate()
            .map_err(|e| self.fail(Who::Plant, t, e))?;
        Ok(())
    }

    /// Leave both instances in a state where dropping them calls no fmi2Terminate (which would let the controller
    /// evaluate and save a partial episode).
    fn abandon(&mut self) {
        let _ = self.controller.reset();
        let _ = self.plant.reset();
    }

    /// For the benchmark: an episode with the same FMI calls as a non-recording [`Self::run_episode`] and none of
    /// the master's own work (no unit scaling, metrics, recording or error context). Returns the step loop's wall
    /// time \[s\].
    pub fn run_bare_episode(
        &mut self,
        feed: &ReferenceFeed,
        setup: &ControllerSetup,
    ) -> Result<f64> {
        self.start(feed, setup)?;
        let w = self.w.clone();
        let n = CONTROLLER_INPUTS.len();
        let mut outs = [0.0; 5];
        let mut cmd = [0.0];
        let h = feed.h;
        let t0 = Instant::now();
        for k in 0..feed.steps {
            let t = feed.t0 + k as f64 * h;
            self.plant.get_real(&w.real_vrs[..n], &mut outs)?;
            self.controller.set_real(&w.ctrl.inputs, &outs)?;
            self.controller.do_step(t, h)?;
            self.controller.get_real(&w.ctrl.outputs[..1], &mut cmd)?;
            self.plant
                .set_real(&w.input_vrs, &[feed.at_point[k], cmd[0]])?;
            self.plant
                .set_real_input_derivatives(&w.input_vrs[..1], &[1], &[feed.slope[k]])?;
            self.plant.do_step(t, h)?;
        }
        let loop_s = t0.elapsed().as_secs_f64();
        self.plant.get_real(&w.real_vrs[..n], &mut outs)?;
        self.controller.set_real(&w.ctrl.inputs, &outs)?;
        self.controller.terminate()?;
        self.plant.terminate()?;
        Ok(loop_s)
    }

    /// Run one episode of `feed`, recording every communication point into `rec` when given.
    pub fn run_episode(
        &mut self,
        feed: &ReferenceFeed,
        setup: &ControllerSetup,
        mut rec: Option<&mut Timeseries>,
    ) -> Result<Episode, RunFailure> {
        let mut acc = Accumulator::new(
            self.w.has_fuel_mass,
            self.w.has_distance,
            feed.steps + 1,
            self.w.road,
        );
        let mut done = 0;
        let mut report = ControllerReport {
            run_kind: -1,
            iteration_before: 0,
            iteration: 0,
            updates: 0,
            episode_return: 0.0,
            r_tot: 0.0,
            q_updated: false,
            next_run_greedy: false,
        };
        let mut loop_seconds = 0.0;
        let result = (|| -> Result<()> {
            let (kind, iteration) = self.start(feed, setup)?;
            report.run_kind = kind;
            report.iteration_before = iteration;
            let t0 = Instant::now();
            let r = self.run_steps(feed, &mut acc, &mut rec, &mut done);
            loop_seconds = t0.elapsed().as_secs_f64();
            r?;
            self.finish(feed, &mut acc, &mut rec, &mut report)
        })();
        match result {
            Ok(()) => Ok(Episode {
                metrics: acc.summary(),
                report,
                steps: done,
                loop_seconds,
            }),
            Err(error) => {
                self.abandon();
                Err(RunFailure {
                    error,
                    metrics: Box::new(acc.summary()),
                    steps: done,
                })
            }
        }
    }
}
