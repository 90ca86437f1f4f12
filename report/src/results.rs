//! The plain results of `hevsim reproduce` the report is written from: each run's economy, the trained sets (their
//! learning curves and evaluations), the baselines and the DP bound. Whoever runs the models (the master) fills
//! them in; nothing here runs a model.

use std::path::PathBuf;

use serde::Serialize;

use hevsim_optimal::charge_balance::{ChargeBalanced, Method};
use hevsim_optimal::economy::{FuelEconomy, DEFAULT_EQUIVALENCE_EFFICIENCY};
use hevsim_powertrain::maps::Maps;
use hevsim_powertrain::params::PlantParams;
use hevsim_powertrain::powertrain::Powertrain;

/// The cycles of the evaluation: (built-in name, label).
pub const CYCLES: [(&str, &str); 3] = [
    ("udds", "UDDS"),
    ("wltc", "WLTC Class 3b"),
    ("hwfet", "HWFET"),
];
pub const WARM_STARTS: [&str; 3] = ["cold", "heuristic", "ecms"];

pub fn cycle_label(cycle: &str) -> &'static str {
    CYCLES.iter().find(|c| c.0 == cycle).map_or("?", |c| c.1)
}

/// One run's economy: fuel only and SOC-corrected, with the SOC and net battery energy beside it.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Economy {
    pub mpg: f64,
    pub corrected_mpg: f64,
    pub fuel_g: f64,
    pub distance_m: f64,
    pub soc_initial: f64,
    pub soc_final: f64,
    /// Chemical energy the battery gave (J; positive = drained): the NEC of the correction.
    pub nec_j: f64,
    /// |NEC| > 1 % of the fuel energy (SAE J1711).
    pub nec_flag: bool,
    pub time_within_2mph: f64,
    /// The run followed the drive cycle's trace (40 CFR 86.115(c), `hevsim_powertrain::drive_quality`); `None`:
    /// not known (a learning-curve row of a file without the column). A run with `Some(false)` is invalid: it is
    /// marked in every table and left out of every mean, best and ranking that compares controllers.
    pub trace_followed: Option<bool>,
    /// Excursions of 2 s or more outside the EPA band, and the longest excursion \[s\].
    pub long_excursions: Option<usize>,
    pub longest_excursion_s: Option<f64>,
    /// Charge-balanced mpg (`hevsim_optimal::charge_balance`): the figure controllers are ranked on; NaN when there
    /// is none (method `none`, or not evaluated: learning curves, the DP).
    pub balanced_mpg: f64,
    pub balance_method: Option<Method>,
    /// Every run the balanced figure is made of followed the trace.
    pub balanced_trace_followed: bool,
}

impl Economy {
    /// This run's economy with the charge-balanced figure of `cb` beside it.
    pub fn with_balance(self, cb: Option<&ChargeBalanced>) -> Economy {
        match cb {
            Some(c) => Economy {
                balanced_mpg: c.mpg.unwrap_or(f64::NAN),
                balance_method: Some(c.method),
                balanced_trace_followed: c.trace_followed,
                ..self
            },
            None => self,
        }
    }

    /// The balanced figure when it is valid for ranking (every run it is made of followed the trace), else NaN.
    pub fn rankable_balanced_mpg(&self) -> f64 {
        if self.balanced_trace_followed && !self.invalid() {
            self.balanced_mpg
        } else {
            f64::NAN
        }
    }

    /// A run of `fuel_g` over `distance_m` from SOC `soc0` to `soc1`, corrected at the default equivalence
    /// efficiency; its trace and charge balance not known yet.
    pub fn from_fuel(
        pt: &Powertrain,
        fuel_g: f64,
        distance_m: f64,
        soc0: f64,
        soc1: f64,
        tracking: f64,
    ) -> Economy {
        let e = FuelEconomy::from_soc(
            pt,
            fuel_g,
            distance_m,
            soc0,
            soc1,
            DEFAULT_EQUIVALENCE_EFFICIENCY,
        );
        Economy {
            mpg: e.mpg,
            corrected_mpg: e.corrected_mpg,
            fuel_g,
            distance_m,
            soc_initial: soc0,
            soc_final: soc1,
            nec_j: e.battery_energy_j,
            nec_flag: e.nec_flag,
            time_within_2mph: tracking,
            trace_followed: None,
            long_excursions: None,
            longest_excursion_s: None,
            balanced_mpg: f64::NAN,
            balance_method: None,
            balanced_trace_followed: false,
        }
    }

    /// The greedy run recorded in a learning-curve row.
    pub fn of_row(pt: &Powertrain, r: &CurveRow) -> Option<Economy> {
        let g = r.greedy?;
        Some(Economy {
            trace_followed: g.trace_followed,
            ..Economy::from_fuel(
                pt,
                g.fuel_g,
                g.distance_m,
                pt.params.soc_init,
                g.soc_final,
                f64::NAN,
            )
        })
    }

    /// Known not to have followed the trace: invalid for any comparison of economies.
    pub fn invalid(&self) -> bool {
        self.trace_followed == Some(false)
    }
}

/// The greedy run a learning-curve row records: what the report reads of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GreedyRun {
    pub fuel_g: f64,
    pub distance_m: f64,
    pub soc_final: f64,
    /// Whether the run followed the trace (`None`: not known).
    pub trace_followed: Option<bool>,
}

/// One completed iteration of one seed of a training, as the report reads it (the learning curve's file has more
/// columns; the caller reads the file and passes these in).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurveRow {
    pub seed: u64,
    /// Sum of rewards of the iteration's exploration run.
    pub exploration_return: f64,
    /// R_tot after the iteration: the return of the last greedy run.
    pub greedy_return: f64,
    /// The last greedy run, carried forward over iterations without one (`None` before the first).
    pub greedy: Option<GreedyRun>,
    /// Accepted experiences so far.
    pub updates: u64,
}

/// One trained (configuration, warm start): its curves and its evaluations.
#[derive(Debug, Clone, Serialize)]
pub struct Trained {
    pub config: String,
    /// The controller's strategy the configuration trains (`qlearning`, `supervisor`): it names the set.
    pub strategy: String,
    pub warm_start: String,
    /// Iterations each seed trained for (a configuration may train for fewer than the run's `iterations`).
    pub iterations: u64,
    /// The training's folder: its `qtable_seed<k>.json` files.
    pub dir: PathBuf,
    #[serde(skip)]
    pub rows: Vec<CurveRow>,
    /// Per seed, per cycle of [`CYCLES`]: the learned table with learning off.
    pub eval: Vec<Vec<Economy>>,
}

/// A baseline run on each cycle.
#[derive(Debug, Clone, Serialize)]
pub struct Baseline {
    pub name: String,
    pub per_cycle: Vec<Economy>,
}

/// The DP bound of one cycle: on the quasi-static model, and its control sequence replayed through the plant with
/// the driver in the loop.
#[derive(Debug, Clone, Serialize)]
pub struct DpResult {
    pub cycle: String,
    pub model: Economy,
    pub replay: Economy,
    pub solve_seconds: f64,
    pub soc_points: usize,
}

/// Wall-clock seconds of the steps of a run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timings {
    pub training: f64,
    pub evaluation: f64,
    pub dp: f64,
    pub report: f64,
    pub total: f64,
}

/// Everything the report is made of.
#[derive(Debug, Clone, Serialize)]
pub struct Results {
    /// The output folder (the report links the initial tables under `init/`).
    pub out: PathBuf,
    pub iterations: u64,
    pub seeds: Vec<u64>,
    pub configs: Vec<String>,
    pub trained: Vec<Trained>,
    pub baselines: Vec<Baseline>,
    /// The plant's parameters in every run (its arbitration mode among them).
    pub plant: PlantParams,
    /// DP on the quasi-static model and its replay through the plant, per cycle.
    pub dp: Vec<DpResult>,
    pub seconds: Timings,
}

/// The quasi-static powertrain of the plant as the run sets it (the SOC correction, the DP, the figures' maps).
pub fn model(plant: &PlantParams) -> Powertrain {
    Powertrain::new(plant.clone(), Maps::embedded_arc())
}
