//! The commands, one file each; `main.rs` only parses the flags into these argument structs.

pub mod bench;
pub mod evaluate;
pub mod export_ssp;
pub mod mismatch;
pub mod optimal;
pub mod plant_settings;
pub mod run_fmu;
pub mod simulate;
pub mod sweep;
pub mod table_settings;
pub mod train;

use std::path::{Path, PathBuf};

use clap::Args;
use serde::Serialize;

use crate::bail;
use crate::error::{io_error, Error, Result};
use crate::paths;
use crate::system::mapping::{Mapping, SystemFile};
use crate::system::metrics::Metrics;
use crate::system::params::split_assignment;
use crate::system::recorder::Timeseries;
use crate::system::reference::{self, ReferenceFeed};
use crate::system::{ControllerSetup, LoadedSystem, Order, SystemSpec, STEP};

/// The FMUs and their connections, common to every command.
#[derive(Debug, Clone, Default, Args)]
pub struct SystemArgs {
    /// Plant FMU [default: HevPlant.fmu in $HEVSIM_FMU_DIR or target/fmu]
    #[arg(long, value_name = "FILE.fmu")]
    pub plant: Option<PathBuf>,
    /// Controller FMU [default: HevController.fmu in $HEVSIM_FMU_DIR or target/fmu]
    #[arg(long, value_name = "FILE.fmu")]
    pub controller: Option<PathBuf>,
    /// Connect our signal or parameter (soc_init, soc_min, soc_max) to a plant variable: ours=theirs,
    /// ours=theirs*factor (theirs = factor * ours), or ours= to leave an optional signal unconnected (a parameter:
    /// the plant has none). Repeatable; overrides the system file.
    #[arg(long = "map", value_name = "OURS=THEIRS[*FACTOR]")]
    pub map: Vec<String>,
    /// System file: JSON (plant, controller, connections, plant_parameters, controller_parameters), an SSP
    /// SystemStructure .ssd (components, connections, parameter bindings) or an SSP archive .ssp (the .ssd with
    /// the FMUs, as `hevsim export-ssp` writes it)
    #[arg(long, value_name = "FILE.json|FILE.ssd|FILE.ssp")]
    pub system: Option<PathBuf>,
    /// Set a parameter before initialisation: plant.NAME=VALUE or controller.NAME=VALUE. Repeatable.
    #[arg(long = "set", value_name = "FMU.NAME=VALUE")]
    pub set: Vec<String>,
    /// The quasi-static model of the plant, for the DP bound, its replay and the SOC correction: a maps folder (the
    /// file names of data/maps; the default vehicle's constants) or a TOML file (`maps = "DIR"` and a [params]
    /// table of plant parameters). Needed for a plant that is not our HevPlant; our HevPlant is modelled with its
    /// own parameters and maps (its maps_dir, else its FMU's resources) unless this names another model
    #[arg(long, value_name = "DIR_OR_FILE")]
    pub plant_model: Option<PathBuf>,
    /// What our controller is told of the plant: nominal (its own constants and maps; only the plant's modelling
    /// modes split, arbitration, em_no_load_loss, shift_logic are copied from plant.NAME settings) or plant (every
    /// powertrain constant of the plant and its maps folder: the controller given the true model).
    /// --set controller.NAME=VALUE still wins [default: nominal, or the system file's controller_model]
    #[arg(long, value_name = "nominal|plant")]
    pub controller_model: Option<crate::system::plant_model::ControllerModel>,
    /// Print every FMU log message (by default only warnings; errors are quoted in the error message)
    #[arg(long)]
    pub verbose: bool,
    /// Step order: gauss-seidel (controller first, its command over the same step) or jacobi (both step from the
    /// previous transfer, as libcosim and fmpy's SSP master do: the command one step later, the reference v(t+h))
    #[arg(long, value_enum, default_value = "gauss-seidel")]
    pub order: Order,
}

impl SystemArgs {
    /// The system the flags (and the system file) describe.
    pub fn spec(&self) -> Result<SystemSpec> {
        let file = match &self.system {
            Some(p) if !is_ssd(p) && !is_ssp(p) => Some((SystemFile::read(p)?, p.clone())),
            _ => None,
        };
        let archive = match &self.system {
            Some(p) if is_ssp(p) => Some(crate::system::ssp_archive::unpack(p)?),
            _ => None,
        };
        let mut mapping = Mapping::default();
        let mut plant_params = Vec::new();
        let mut controller_params = Vec::new();
        let (mut plant, mut controller) = (None, None);
        let (mut plant_model, mut controller_model) = (None, None);
        let ssd = match (&archive, &self.system) {
            (Some(a), _) => Some(a.ssd()),
            (None, Some(p)) if is_ssd(p) => Some(p.clone()),
            _ => None,
        };
        if let Some(p) = ssd {
            let sys = crate::system::ssp::read(&p)?;
            mapping = sys.mapping;
            plant_params = sys.plant_params;
            controller_params = sys.controller_params;
            plant = Some(sys.plant);
            controller = Some(sys.controller);
        } else if let Some((f, path)) = &file {
            f.add_to(&mut mapping, path)?;
            plant_params = SystemFile::parameters(&f.plant_parameters);
            controller_params = SystemFile::parameters(&f.controller_parameters);
            plant = f.plant.clone();
            controller = f.controller.clone();
            plant_model = f.plant_model.clone();
            controller_model = f.controller_model;
        }
        for m in &self.map {
            mapping.add_flag(m)?;
        }
        for s in &self.set {
            let (name, value) = split_assignment(s, "--set")?;
            if let Some(n) = name.strip_prefix("plant.") {
                plant_params.push((n.to_string(), value));
            } else if let Some(n) = name.strip_prefix("controller.") {
                controller_params.push((n.to_string(), value));
            } else {
                bail!("--set {s}: name the FMU, as plant.{name}=... or controller.{name}=...");
            }
        }
        let plant = self.plant.clone().or(plant);
        let controller = self.controller.clone().or(controller);
        Ok(SystemSpec {
            plant: paths::fmu_path(plant.as_deref(), "HevPlant.fmu")?,
            controller: paths::fmu_path(controller.as_deref(), "HevController.fmu")?,
            mapping,
            plant_params,
            controller_params,
            plant_model: self.plant_model.clone().or(plant_model),
            controller_model: self
                .controller_model
                .or(controller_model)
                .unwrap_or_default(),
            verbose: self.verbose,
            order: self.order,
            archive,
        })
    }
}

/// The names of the controller's strategies that learn (train and have a learned file), from its registry.
pub fn learning_strategies() -> Vec<&'static str> {
    hevsim_control::REGISTRY
        .iter()
        .filter(|e| e.learns())
        .map(|e| e.name)
        .collect()
}

/// The `--strategy` values: every strategy of the controller's registry (`learning_only`: those that learn), so the
/// command line never lists a strategy the controller does not have, nor misses one it has.
pub fn strategy_names(learning_only: bool) -> clap::builder::PossibleValuesParser {
    if learning_only {
        clap::builder::PossibleValuesParser::new(learning_strategies())
    } else {
        clap::builder::PossibleValuesParser::new(hevsim_control::REGISTRY.iter().map(|e| e.name))
    }
}

fn is_ssd(p: &Path) -> bool {
    p.extension().is_some_and(|e| e.eq_ignore_ascii_case("ssd"))
}

fn is_ssp(p: &Path) -> bool {
    p.extension().is_some_and(|e| e.eq_ignore_ascii_case("ssp"))
}

/// Load the system and print its notes.
pub fn load_system(args: &SystemArgs) -> Result<LoadedSystem> {
    load_spec(&args.spec()?)
}

/// Load the system a spec describes and print its notes.
pub fn load_spec(spec: &SystemSpec) -> Result<LoadedSystem> {
    let sys = LoadedSystem::load(spec)?;
    for n in sys.notes() {
        eprintln!("hevsim: note: {n}");
    }
    Ok(sys)
}

/// summary.json of one run.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// false when the run stopped on an error (then `error` says why).
    pub completed: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    #[serde(flatten)]
    pub metrics: Metrics,
    /// Net battery energy in kWh (positive = discharged), beside the raw mpg.
    pub battery_energy_net_kwh: f64,
    /// The SOC-corrected economy beside the raw `mpg` (see [`hevsim_optimal::economy`]): `corrected_mpg`,
    /// `nec_fraction` of the fuel energy, and `nec_flag` when |NEC| > 1 % (SAE J1711).
    pub economy: hevsim_optimal::economy::FuelEconomy,
    /// With `--charge-balanced`: the charge-balanced economy (see [`run_once_balanced`]), the figure to rank
    /// strategies on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub charge_balanced: Option<hevsim_optimal::charge_balance::ChargeBalanced>,
    pub strategy: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub warm_start: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub qtable: Option<String>,
    /// Completed learning iterations of the Q table used (Q-learning).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub qtable_iteration: Option<i32>,
    pub run_kind: String,
    pub episode_return: Option<f64>,
    pub cycle: String,
    pub steps: usize,
    pub step_size_s: f64,
    pub start_time_s: f64,
    pub stop_time_s: f64,
    /// How speed_ref reached the plant: input_derivatives (v(t) + slope) or end_of_step (v(t+h)).
    pub reference_feeding: String,
    /// The step order: gauss-seidel or jacobi.
    pub order: String,
    pub plant: String,
    pub controller: String,
    /// The plant this run ran: its FMU's identity and the plant parameters set.
    pub plant_record: hevsim_control::PlantRecord,
    /// With a learned file: the plant it was learned on, whether its settings were applied, and every difference.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub learned_plant: Option<plant_settings::LearnedPlant>,
    /// What this run's figures could not check, each with why (the plant's totals the master integrates itself,
    /// a pack it does not know); empty for our plant.
    pub not_checked: Vec<String>,
}

/// Write `value` as pretty JSON, atomically (a temporary file renamed over `path`: a kill leaves the old file or
/// the new one).
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| Error::new(format!("{}: cannot encode JSON: {e}", path.display())))?;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, text + "\n").map_err(|e| io_error(path, "cannot write", e))?;
    std::fs::rename(&tmp, path).map_err(|e| io_error(path, "cannot write", e))
}

/// What a single run is: the parts of [`Summary`] that come from the command.
pub struct RunRequest<'a> {
    pub cycle: &'a str,
    pub setup: ControllerSetup,
    /// The Q-table file, reported in the summary.
    pub qtable: Option<&'a Path>,
    pub out: &'a Path,
    /// With a learned file: the plant it was learned on ([`plant_settings`]), for the summary.
    pub learned_plant: Option<plant_settings::LearnedPlant>,
}

/// One run into `out`: timeseries.csv and summary.json, also (partial) when the run fails, in which case the
/// error is returned after writing them.
pub fn run_once(sys: &LoadedSystem, req: &RunRequest) -> Result<Summary> {
    let cycle = reference::load_cycle(req.cycle)?;
    let feed = ReferenceFeed::new(&cycle, STEP)?;
    paths::output_dir(req.out)?;
    let mut system = sys.instantiate("")?;
    let mut ts: Timeseries = system.wiring().timeseries(&feed);
    let result = system.run_episode(&feed, &req.setup, Some(&mut ts));
    let (completed, error, metrics, steps, report) = match &result {
        Ok(ep) => (true, None, ep.metrics, ep.steps, Some(ep.report)),
        Err(f) => (false, Some(f.error.to_string()), *f.metrics, f.steps, None),
    };
    let ql = req.setup.strategy == "qlearning";
    let summary = Summary {
        completed,
        error,
        metrics,
        battery_energy_net_kwh: metrics.battery_energy_net_j / 3.6e6,
        economy: corrected_economy(sys, &metrics),
        charge_balanced: None,
        strategy: req.setup.strategy.clone(),
        warm_start: ql.then(|| req.setup.warm_start.clone()),
        qtable: req.qtable.map(|p| p.display().to_string()),
        qtable_iteration: report.filter(|_| ql).map(|r| r.iteration_before),
        run_kind: crate::system::run_kind::name(report.map_or(-1, |r| r.run_kind)).to_string(),
        episode_return: report.map(|r| r.episode_return),
        cycle: req.cycle.to_string(),
        steps,
        step_size_s: STEP,
        start_time_s: feed.t0,
        stop_time_s: feed.time(steps),
        reference_feeding: sys.wiring.feeding.as_str().to_string(),
        order: sys.wiring.order.as_str().to_string(),
        plant: sys.plant_path().display().to_string(),
        controller: sys.controller_path().display().to_string(),
        plant_record: sys.plant_record.clone(),
        learned_plant: req.learned_plant.clone(),
        not_checked: crate::system::charge_balance::not_checked(sys, None),
    };
    ts.write_csv(&req.out.join("timeseries.csv"))?;
    write_json(&req.out.join("summary.json"), &summary)?;
    match result {
        Ok(_) => Ok(summary),
        Err(f) => Err(f.error.context(format!(
            "run stopped after {} of {} steps (partial results in {})",
            f.steps,
            feed.steps,
            req.out.display()
        ))),
    }
}

/// [`run_once`], then, when `charge_balanced`, its charge-balanced economy, the result added to the summary and
/// summary.json rewritten. A plant with a settable initial SOC (our `soc_init`, by name or mapped): the cycle of
/// `req` run again from the initial SOCs of the default [`BalancePlan`] (and repeated when the rule asks for it)
/// with the same system and controller setup; the figure does not depend on the plant's `soc_init` of the run
/// itself. Any other plant: back-to-back repeats in one continuous simulation
/// ([`crate::system::charge_balance::BackToBack`]). The figure lists what it could not check.
///
/// [`BalancePlan`]: hevsim_optimal::charge_balance::BalancePlan
pub fn run_once_balanced(
    sys: &LoadedSystem,
    req: &RunRequest,
    charge_balanced: bool,
) -> Result<Summary> {
    use crate::system::charge_balance::{self, BackToBack, SocRunner};
    let mut summary = run_once(sys, req)?;
    if !charge_balanced {
        return Ok(summary);
    }
    let feed = ReferenceFeed::new(&reference::load_cycle(req.cycle)?, STEP)?;
    let not_checked = charge_balance::not_checked(sys, Some(&feed));
    let mut result = if charge_balance::soc_settable(sys) {
        let mut runner = SocRunner::new(sys, feed, req.setup.clone())?;
        charge_balance::charge_balanced(
            &hevsim_optimal::charge_balance::BalancePlan::default(),
            |soc| runner.run(soc),
            |m| corrected_economy(sys, m),
        )
    } else {
        let mut runner = BackToBack::new(sys, feed, req.setup.clone())?;
        charge_balance::back_to_back(&mut runner, "the plant's initial SOC cannot be set", |m| {
            corrected_economy(sys, m)
        })
    }
    .map_err(|e| e.context(format!("--charge-balanced on {}", req.cycle)))?;
    result.not_checked = not_checked;
    summary.charge_balanced = Some(result);
    write_json(&req.out.join("summary.json"), &summary)?;
    Ok(summary)
}

/// The corrected economy of a run. With our plant the NEC is the chemical energy of its pack between the initial and
/// final SOC (zero for a charge-balanced run); with another plant, whose pack we do not know, the battery terminal
/// energy the master integrated.
pub fn corrected_economy(sys: &LoadedSystem, m: &Metrics) -> hevsim_optimal::economy::FuelEconomy {
    use hevsim_optimal::economy::{FuelEconomy, DEFAULT_EQUIVALENCE_EFFICIENCY as ETA};
    let model = sys.plant_model();
    if let (Ok(pt), true) = (&model, sys.plant.description().model_name == "HevPlant") {
        FuelEconomy::from_soc(pt, m.fuel_g, m.distance_m, m.soc_initial, m.soc_final, ETA)
    } else {
        // The fuel's heating value: the named model's, else the default vehicle's.
        let fuel_lhv = model.map_or(
            hevsim_powertrain::params::PlantParams::DEFAULT.fuel_lhv,
            |pt| pt.params.fuel_lhv,
        );
        let nec = if m.battery_energy_net_j.is_finite() {
            m.battery_energy_net_j
        } else {
            0.0
        };
        FuelEconomy::new(m.fuel_g, m.distance_m, nec, fuel_lhv, ETA)
    }
}

/// One line for the terminal.
pub fn describe(s: &Summary) -> String {
    format!(
        "{} on {}: {:.2} mpg, {:.2} mpg SOC-corrected{} ({:.1} g fuel, {:.0} m), SOC {:.4} -> {:.4} (net battery \
         {:+.3} kWh), tracking {:.2} % within 2 mph, max speed error {:.3} m/s, {}",
        s.strategy,
        s.cycle,
        s.metrics.mpg,
        s.economy.corrected_mpg,
        if s.economy.nec_flag { " [|NEC| > 1 % of fuel energy]" } else { "" },
        s.metrics.fuel_g,
        s.metrics.distance_m,
        s.metrics.soc_initial,
        s.metrics.soc_final,
        s.battery_energy_net_kwh,
        100.0 * s.metrics.time_within_2mph,
        s.metrics.max_speed_error_mps,
        crate::system::metrics::trace_verdict(s.metrics.drive_quality.as_ref())
    ) + &match &s.charge_balanced {
        Some(c) => format!("; {}", c.summary_line()),
        None if !s.not_checked.is_empty() => format!("; not checked: {}", s.not_checked.join("; ")),
        None => String::new(),
    }
}
