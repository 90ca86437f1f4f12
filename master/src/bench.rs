//! `hevsim bench`: what the master costs on top of the models.
//!
//! For one UDDS episode, greedy Q-learning (learning off, cold table) and ECMS, the median wall time over several
//! runs of (a) the master driving the two FMUs and (b) the floor: the same plant and controller Rust code
//! (`hevsim_powertrain::plant::Plant`, `hevsim_control::Controller`, same settings, same maps read from the plant
//! FMU's resources) called directly in the same order, with no FMI. Both must burn the same fuel (to 1e-9 g).
//! The master overhead per communication step is (a - b) / steps: FMI calls, unit scaling, reference feeding and
//! bookkeeping, plus (in the whole-episode figure) fmi2Reset and initialisation. Runs of (a) and (b) alternate so
//! that drift affects both. Then the wall time of a training (default 5000 iterations, 1 seed, UDDS) through the
//! FMUs.
//!
//! With the peers, `bench/peers.py` is run with the project's Python for each strategy: a plain fmpy
//! FMU2Slave loop in our order (which must burn the same fuel and end at the same SOC as our master, to 1e-6), an
//! fmpy loop in libcosim's order (one-step command delay, reference held at its end-of-step value), which must match
//! our master run in that order (`--order jacobi`), and libcosim (libcosimpy), which must match that delayed loop
//! to 1e-6, and a peer simulator, FASTSim 3's stock HEV (PyPI `fastsim`) driving the same UDDS trace, whose `walk()`
//! our whole episode through both FMUs is compared with (another vehicle model: its economy is not compared). All
//! figures compare step loops (`loop`) unless named `episode`. Then the cost per plant sub-step and per controller step (the floor's plant and controller
//! replayed alone) and the wall time of `hevsim reproduce --quick`, or (`--full-reproduce`) of the full default run.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use hevsim_control::closed_loop::{self, LoopPlant};
use hevsim_control::{
    ControlError, Controller, LearningMode, Observation, QConfig, Settings, StrategyKind, WarmStart,
};
use hevsim_powertrain::{Maps, Plant, PlantParams, Powertrain};
use serde::Serialize;

use crate::bail;
use crate::error::{Error, Result};
use crate::system::reference::{self, ReferenceFeed};
use crate::system::{ControllerSetup, LoadedSystem, Order, STEP};
use crate::training::{self, TrainConfig};

/// One strategy's figures.
#[derive(Debug, Clone, Serialize)]
pub struct CaseResult {
    pub name: String,
    /// Median wall time of a whole episode (set-up, steps, termination) \[s\].
    pub master_episode_s: f64,
    pub floor_episode_s: f64,
    /// Median wall time of the step loop alone \[s\].
    pub master_loop_s: f64,
    pub floor_loop_s: f64,
    /// (master_episode_s - floor_episode_s) / steps \[ns\].
    pub overhead_per_step_ns: f64,
    /// (master_loop_s - floor_loop_s) / steps \[ns\].
    pub loop_overhead_per_step_ns: f64,
    /// Median step-loop time of the bare FMI loop: the master's FMI calls with none of its own work \[s\].
    pub bare_loop_s: f64,
    /// (master_loop_s - bare_loop_s) / steps: the master's own work per step (scaling, reference, metrics,
    /// bookkeeping), excluding the FMI calls \[ns\].
    pub master_own_per_step_ns: f64,
    /// (bare_loop_s - floor_loop_s) / steps: the FMI calls themselves (importer wrapper + the FMUs' export
    /// layer) \[ns\].
    pub fmi_calls_per_step_ns: f64,
    pub fuel_master_g: f64,
    pub fuel_floor_g: f64,
    pub soc_final_master: f64,
    /// With the peers: our master's run in Jacobi order (`--order jacobi`), fmpy_delayed's reference.
    pub fuel_jacobi_g: Option<f64>,
    pub soc_final_jacobi: Option<f64>,
    pub distance_master_m: f64,
    pub mpg_master: f64,
    /// Median step-loop time of the floor's plant alone, replaying the commands of a floor episode \[s\].
    pub floor_plant_loop_s: f64,
    /// Median step-loop time of the floor's controller alone, replaying the observations of a floor episode \[s\].
    pub floor_controller_loop_s: f64,
    /// floor_plant_loop_s / (steps * sub-steps per step) \[ns\].
    pub plant_substep_ns: f64,
    /// floor_controller_loop_s / steps \[ns\].
    pub controller_step_ns: f64,
    /// The peer masters (None: not asked for).
    pub peers: Option<Peers>,
}

/// One peer master's figures, as `bench/peers.py` reports them, with the comparison against ours.
#[derive(Debug, Clone, Serialize)]
pub struct PeerResult {
    pub name: String,
    pub loop_median_s: f64,
    pub loop_min_s: f64,
    pub episode_median_s: f64,
    pub episode_min_s: f64,
    pub steps: usize,
    pub fuel_g: f64,
    pub distance_m: f64,
    pub soc_final: f64,
    pub mpg: f64,
    /// (loop_median_s - floor loop) / steps \[ns\].
    pub overhead_per_step_ns: f64,
    /// overhead_per_step_ns / our loop overhead per step.
    pub overhead_ratio_vs_ours: f64,
    /// loop_median_s / our loop.
    pub loop_ratio_vs_ours: f64,
    /// What its trajectory is checked against (`hevsim` or a peer) and the largest of |fuel|, |SOC| differences.
    pub reference: String,
    pub economy_diff: f64,
    pub equal: bool,
}

/// The peers of one strategy: the masters that ran and those that could not (with why).
#[derive(Debug, Clone, Serialize, Default)]
pub struct Peers {
    pub masters: Vec<PeerResult>,
    pub unavailable: Vec<(String, String)>,
}

#[derive(Debug, Clone, Serialize)]
pub struct ReproduceResult {
    /// `full` (the default reproduce) or `quick` (`--quick`).
    pub setting: String,
    /// The run as timed here \[s\] and its training phase (its summary.json `seconds`).
    pub wall_s: f64,
    pub training_s: f64,
    /// Episodes the training ran (all configurations, starts and seeds).
    pub episodes: u64,
    /// Target of the full run \[s\] (no extrapolation from `quick`: its DP bound and start-up weigh far more than
    /// in the full run).
    pub target_full_s: f64,
}

/// How `hevsim bench` times `hevsim reproduce`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReproduceTiming {
    Off,
    /// `--quick`.
    Quick,
    /// The full default run.
    Full,
}

#[derive(Debug, Clone, Serialize)]
pub struct TrainResult {
    pub iterations: u64,
    pub seeds: u64,
    pub episodes: u64,
    pub wall_s: f64,
    /// Of which step loops \[s\]; the rest is per-episode work: fmi2Reset and initialisation of both FMUs, the
    /// controller reading and atomically writing its Q-table file, the learning-curve row and the commit.
    pub loops_s: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub cycle: String,
    pub steps: usize,
    pub runs: usize,
    pub cases: Vec<CaseResult>,
    pub train: Option<TrainResult>,
    pub reproduce: Option<ReproduceResult>,
    /// Why the peers or the reproduce timing did not run, if so.
    pub notes: Vec<String>,
    pub machine: Machine,
    pub target_overhead_per_step_ns: f64,
    pub target_train_s: f64,
}

/// Where the figures come from.
#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    pub cpu: String,
    pub cores: usize,
    pub os: String,
    pub python: Option<String>,
}

fn machine(python: Option<&Path>) -> Machine {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    Machine {
        cpu,
        cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
        os: std::env::consts::OS.to_string(),
        python: python.map(|p| p.display().to_string()),
    }
}

/// Target: master overhead per communication step.
pub const TARGET_OVERHEAD_NS: f64 = 100.0;
/// Target: 5000 iterations, 1 seed, UDDS.
pub const TARGET_TRAIN_S: f64 = 15.0;
/// Target: the full default `hevsim reproduce` on a 2-core machine.
pub const TARGET_REPRODUCE_S: f64 = 120.0;
/// Targets: the fmpy loop's overhead per step over ours, its greedy Q-learning episode over ours, ours
/// over the floor.
pub const TARGET_FMPY_OVERHEAD_RATIO: f64 = 100.0;
pub const TARGET_FMPY_EPISODE_RATIO: f64 = 10.0;
pub const TARGET_FLOOR_RATIO: f64 = 1.5;
/// Target: FASTSim 3's HEV walk() on UDDS over our whole UDDS episode through both FMUs.
pub const TARGET_FASTSIM_RATIO: f64 = 20.0;
/// Economy equality tolerance between masters (fuel \[g\] and final SOC).
pub const EQUALITY_TOL: f64 = 1e-6;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The floor: plant and controller code called directly, in the master's order.
struct Floor {
    plant: Plant,
    controller: Controller,
}

impl Floor {
    fn new(maps_dir: &Path, ecms: bool) -> Result<Floor> {
        let maps =
            Maps::cached_from_dir(maps_dir).map_err(|e| Error::new(format!("bench floor: {e}")))?;
        let params = PlantParams::default();
        let mut plant = Plant::new(params.clone(), maps.clone())
            .map_err(|e| Error::new(format!("bench floor: {e}")))?;
        // The same work as the FMU's plant, which keeps no energy ledger.
        plant.set_keep_ledger(false);
        let model = if ecms {
            Some(
                Powertrain::try_new(params.clone(), maps)
                    .map_err(|e| Error::new(format!("bench floor: {e}")))?,
            )
        } else {
            None
        };
        let mut settings = Settings {
            strategy: if ecms {
                StrategyKind::Ecms
            } else {
                StrategyKind::QLearning
            },
            warm_start: WarmStart::Cold,
            learning: LearningMode::Off,
            config: QConfig::paper(),
            seed: 1,
            qtable_path: None,
            ..Settings::default()
        };
        closed_loop::for_plant(&mut settings, &params, model);
        let controller =
            Controller::new(settings).map_err(|e| Error::new(format!("bench floor: {e}")))?;
        Ok(Floor { plant, controller })
    }

    /// One episode; returns (fuel \[g\], loop seconds).
    fn episode(&mut self, feed: &ReferenceFeed) -> Result<(f64, f64)> {
        self.plant.reset();
        let mut driven = Driven {
            plant: &mut self.plant,
            feed,
            started: None,
            loop_s: 0.0,
        };
        closed_loop::run_episode(&mut self.controller, &mut driven, feed.steps).map_err(|e| e.0)?;
        let loop_s = driven.loop_s;
        Ok((self.plant.outputs().fuel_mass, loop_s))
    }

    /// The plant and the controller of one floor episode timed apart: the episode is run once, recording the
    /// observations and commands, then the plant replays the commands and the controller the observations.
    /// Returns (plant loop seconds, controller loop seconds).
    fn components(&mut self, feed: &ReferenceFeed) -> Result<(f64, f64)> {
        let err = |e: &dyn std::fmt::Display| Error::new(format!("bench floor: {e}"));
        let obs = |p: &Plant| Observation::from(&p.outputs());
        let mut observations = Vec::with_capacity(feed.steps + 1);
        let mut cmds = Vec::with_capacity(feed.steps);
        self.plant.reset();
        self.controller.begin_episode().map_err(|e| err(&e))?;
        for k in 0..feed.steps {
            let o = obs(&self.plant);
            let cmd = self.controller.step(&o).map_err(|e| err(&e))?;
            observations.push(o);
            cmds.push(cmd);
            self.plant
                .step(feed.time(k), feed.h, feed.at_point[k], feed.slope[k], cmd)
                .map_err(|e| err(&e))?;
        }
        let last = obs(&self.plant);
        self.controller.finish_episode(&last).map_err(|e| err(&e))?;
        self.plant.reset();
        let t0 = Instant::now();
        for (k, &cmd) in cmds.iter().enumerate() {
            self.plant
                .step(feed.time(k), feed.h, feed.at_point[k], feed.slope[k], cmd)
                .map_err(|e| err(&e))?;
        }
        let plant_s = t0.elapsed().as_secs_f64();
        self.controller.begin_episode().map_err(|e| err(&e))?;
        let t0 = Instant::now();
        for o in &observations {
            std::hint::black_box(self.controller.step(o).map_err(|e| err(&e))?);
        }
        let ctrl_s = t0.elapsed().as_secs_f64();
        self.controller.finish_episode(&last).map_err(|e| err(&e))?;
        Ok((plant_s, ctrl_s))
    }
}

/// A bench-floor error, with its context.
struct FloorError(Error);

impl From<ControlError> for FloorError {
    fn from(e: ControlError) -> FloorError {
        FloorError(Error::new(format!("bench floor: {e}")))
    }
}

/// The floor's plant in the loop, stepped along the reference feed; times the loop from the first observation to
/// the final one (the controller's begin and finish, which the FMUs do in initialisation and termination, outside).
struct Driven<'a> {
    plant: &'a mut Plant,
    feed: &'a ReferenceFeed,
    started: Option<Instant>,
    loop_s: f64,
}

impl LoopPlant for Driven<'_> {
    type Error = FloorError;

    #[inline]
    fn observe(&mut self, k: usize) -> Observation {
        if k == 0 {
            self.started = Some(Instant::now());
        }
        if k == self.feed.steps {
            self.loop_s = self.started.map_or(0.0, |t| t.elapsed().as_secs_f64());
        }
        Observation::from(&self.plant.outputs())
    }

    #[inline]
    fn apply(&mut self, k: usize, em_torque_cmd: f64) -> std::result::Result<(), FloorError> {
        let f = self.feed;
        self.plant
            .step(f.time(k), f.h, f.at_point[k], f.slope[k], em_torque_cmd)
            .map_err(|e| FloorError(Error::new(format!("bench floor: {e}"))))
    }
}

/// Benchmark settings.
#[derive(Debug, Clone)]
pub struct BenchConfig {
    /// Measured runs per case (after 3 warm-up runs).
    pub runs: usize,
    /// Iterations of the training benchmark (0: skip it).
    pub train_iterations: u64,
    /// Run the peer masters through `bench/peers.py`.
    pub peers: bool,
    /// Measured runs per peer master (they are slower).
    pub peer_runs: usize,
    /// Time `hevsim reproduce` (this executable).
    pub reproduce: ReproduceTiming,
}

/// The Python that runs the peers: `$HEVSIM_PYTHON`, else `<workspace>/.venv/bin/python`, else `python3`.
pub fn python(workspace: Option<&Path>) -> PathBuf {
    if let Some(p) = std::env::var_os("HEVSIM_PYTHON").filter(|p| !p.is_empty()) {
        return PathBuf::from(p);
    }
    if let Some(venv) = workspace
        .map(|w| w.join(".venv/bin/python"))
        .filter(|p| p.is_file())
    {
        return venv;
    }
    PathBuf::from("python3")
}

/// The workspace that holds `bench/peers.py`: `$HEVSIM_WORKSPACE`, else the first ancestor of the current folder
/// or of this executable that has it, else the source tree this binary was built from.
pub fn workspace() -> Option<PathBuf> {
    let has = |d: &Path| d.join("bench/peers.py").is_file();
    if let Some(w) = std::env::var_os("HEVSIM_WORKSPACE").map(PathBuf::from) {
        return has(&w).then_some(w);
    }
    let starts = [
        std::env::current_dir().ok(),
        std::env::current_exe().ok(),
        Some(PathBuf::from(env!("CARGO_MANIFEST_DIR"))),
    ];
    starts
        .into_iter()
        .flatten()
        .find_map(|s| s.ancestors().find(|d| has(d)).map(Path::to_path_buf))
}

/// What `bench/peers.py` printed for one strategy, or why it could not run.
pub fn run_peers(
    python: &Path,
    workspace: &Path,
    sys: &LoadedSystem,
    strategy: &str,
    runs: usize,
    cycle_csv: Option<&Path>,
    masters: &str,
) -> Result<serde_json::Value> {
    let script = workspace.join("bench/peers.py");
    let mut cmd = Command::new(python);
    cmd.arg(&script)
        .arg(sys.plant_path())
        .arg(sys.controller_path())
        .args([
            "--strategy",
            strategy,
            "--runs",
            &runs.to_string(),
            "--masters",
            masters,
        ]);
    if let Some(c) = cycle_csv {
        cmd.arg("--cycle").arg(c);
    }
    let out = cmd.output().map_err(|e| {
        Error::new(format!(
            "cannot run {} (set HEVSIM_PYTHON to a Python with fmpy and libcosimpy): {e}",
            python.display()
        ))
    })?;
    if !out.status.success() {
        bail!(
            "{} {} failed ({}): {}",
            python.display(),
            script.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("")
                .trim()
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .unwrap_or("");
    serde_json::from_str(line).map_err(|e| {
        Error::new(format!(
            "{} printed no JSON ({e}): {}",
            script.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    })
}

fn num(v: &serde_json::Value, k: &str) -> f64 {
    v.get(k)
        .and_then(serde_json::Value::as_f64)
        .unwrap_or(f64::NAN)
}

/// The masters of one peers.py report, checked and compared with our figures of `case`.
fn peers_of(json: &serde_json::Value, case: &CaseResult, steps: usize) -> Peers {
    let mut p = Peers::default();
    let ours_overhead = case.loop_overhead_per_step_ns;
    let masters = json.get("masters").cloned().unwrap_or_default();
    let get = |name: &str| masters.get(name);
    for (name, reference) in [
        ("fmpy", "hevsim"),
        ("fmpy_delayed", "hevsim --order jacobi"),
        ("libcosim", "fmpy_delayed"),
        ("fastsim", "not compared (another vehicle model)"),
    ] {
        let Some(m) = get(name) else { continue };
        let (fuel, soc) = (num(m, "fuel_g"), num(m, "soc_final"));
        let diff = match reference {
            "hevsim" => Some(
                (fuel - case.fuel_master_g)
                    .abs()
                    .max((soc - case.soc_final_master).abs()),
            ),
            "hevsim --order jacobi" => case
                .fuel_jacobi_g
                .zip(case.soc_final_jacobi)
                .map(|(f, so)| (fuel - f).abs().max((soc - so).abs())),
            "fmpy_delayed" => get("fmpy_delayed").map(|r| {
                (fuel - num(r, "fuel_g"))
                    .abs()
                    .max((soc - num(r, "soc_final")).abs())
            }),
            _ => None,
        };
        let loop_s = num(m, "loop_median_s");
        let overhead = (loop_s - case.floor_loop_s) / steps as f64 * 1e9;
        p.masters.push(PeerResult {
            name: name.into(),
            loop_median_s: loop_s,
            loop_min_s: num(m, "loop_min_s"),
            episode_median_s: num(m, "episode_median_s"),
            episode_min_s: num(m, "episode_min_s"),
            steps: m
                .get("steps")
                .and_then(serde_json::Value::as_u64)
                .unwrap_or(0) as usize,
            fuel_g: fuel,
            distance_m: num(m, "distance_m"),
            soc_final: soc,
            mpg: num(m, "mpg"),
            overhead_per_step_ns: overhead,
            overhead_ratio_vs_ours: overhead / ours_overhead,
            loop_ratio_vs_ours: loop_s / case.master_loop_s,
            reference: reference.into(),
            economy_diff: diff.unwrap_or(f64::NAN),
            equal: diff.is_some_and(|d| d <= EQUALITY_TOL),
        });
    }
    if let Some(errs) = json.get("errors").and_then(serde_json::Value::as_object) {
        for (k, v) in errs {
            p.unavailable
                .push((k.clone(), v.as_str().unwrap_or_default().to_string()));
        }
    }
    p
}

/// Time `hevsim reproduce` (this executable; `--quick` unless `full`) in a temporary folder.
fn time_reproduce(sys: &LoadedSystem, full: bool) -> Result<ReproduceResult> {
    let exe = std::env::current_exe()
        .map_err(|e| Error::new(format!("bench: cannot find this executable: {e}")))?;
    let dir = tempfile::tempdir()
        .map_err(|e| Error::new(format!("bench: cannot create a temporary folder: {e}")))?;
    let t = Instant::now();
    let mut cmd = Command::new(&exe);
    cmd.arg("reproduce");
    if !full {
        cmd.arg("--quick");
    }
    let out = cmd
        .arg("--out")
        .arg(dir.path())
        .arg("--plant")
        .arg(sys.plant_path())
        .arg("--controller")
        .arg(sys.controller_path())
        .output()
        .map_err(|e| Error::new(format!("bench: cannot run {}: {e}", exe.display())))?;
    let wall = t.elapsed().as_secs_f64();
    if !out.status.success() {
        bail!(
            "hevsim reproduce{} failed ({}): {}",
            if full { "" } else { " --quick" },
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let summary = std::fs::read_to_string(dir.path().join("summary.json"))
        .ok()
        .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok());
    let training = summary
        .as_ref()
        .and_then(|v| v.pointer("/seconds/training"))
        .and_then(serde_json::Value::as_f64)
        .unwrap_or(wall);
    let mut episodes = 0;
    for f in glob_summaries(&dir.path().join("train")) {
        let text = std::fs::read_to_string(&f).unwrap_or_default();
        episodes += serde_json::from_str::<serde_json::Value>(&text)
            .ok()
            .and_then(|v| v.get("episodes").and_then(serde_json::Value::as_u64))
            .unwrap_or(0);
    }
    Ok(ReproduceResult {
        setting: if full { "full" } else { "quick" }.into(),
        wall_s: wall,
        training_s: training,
        episodes,
        target_full_s: TARGET_REPRODUCE_S,
    })
}

/// `train/<config>/<start>/summary.json` under `dir`.
fn glob_summaries(dir: &Path) -> Vec<PathBuf> {
    let subdirs = |d: &Path| -> Vec<PathBuf> {
        std::fs::read_dir(d)
            .map(|r| {
                r.flatten()
                    .map(|e| e.path())
                    .filter(|p| p.is_dir())
                    .collect()
            })
            .unwrap_or_default()
    };
    let mut out: Vec<PathBuf> = subdirs(dir)
        .iter()
        .flat_map(|c| subdirs(c))
        .map(|s| s.join("summary.json"))
        .filter(|p| p.is_file())
        .collect();
    out.sort();
    out
}

/// Run the benchmark on `sys` (which must be our HevPlant and HevController: the floor is their Rust code).
pub fn run(sys: &LoadedSystem, cfg: &BenchConfig) -> Result<BenchReport> {
    if sys.plant.model_identifier() != "HevPlant"
        || sys.controller.model_identifier() != "HevController"
    {
        bail!("hevsim bench compares HevPlant.fmu and HevController.fmu with their own Rust code: give those FMUs");
    }
    let runs = cfg.runs.max(1);
    let cycle = reference::load_cycle("udds")?;
    let feed = ReferenceFeed::new(&cycle, STEP)?;
    let maps_dir = sys.plant.extracted_dir().join("resources");
    let mut system = sys.instantiate("-bench")?;
    let mut cases = Vec::new();
    let mut notes = Vec::new();
    let ws = workspace();
    let py = python(ws.as_deref());
    let substeps = (STEP / PlantParams::default().substep).round().max(1.0);
    for (name, strategy) in [
        ("qlearning greedy (cold table)", "qlearning"),
        ("ecms", "ecms"),
    ] {
        let setup = ControllerSetup {
            strategy: strategy.into(),
            warm_start: "cold".into(),
            learning: "off".into(),
            seed: 1,
            qtable_path: String::new(),
        };
        let mut floor = Floor::new(&maps_dir, strategy == "ecms")?;
        let (mut me, mut ml, mut fe, mut fl, mut bl) = (vec![], vec![], vec![], vec![], vec![]);
        let (mut fp, mut fc) = (vec![], vec![]);
        let (mut fuel_m, mut fuel_f) = (0.0, 0.0);
        let mut metrics = None;
        for r in 0..runs + 3 {
            let t = Instant::now();
            let ep = system
                .run_episode(&feed, &setup, None)
                .map_err(|f| f.error)?;
            let m_total = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let (fuel, f_loop) = floor.episode(&feed)?;
            let f_total = t.elapsed().as_secs_f64();
            let b_loop = system.run_bare_episode(&feed, &setup)?;
            let (p_loop, c_loop) = floor.components(&feed)?;
            fuel_m = ep.metrics.fuel_g;
            fuel_f = fuel;
            metrics = Some(ep.metrics);
            if r >= 3 {
                me.push(m_total);
                ml.push(ep.loop_seconds);
                fe.push(f_total);
                fl.push(f_loop);
                bl.push(b_loop);
                fp.push(p_loop);
                fc.push(c_loop);
            }
        }
        if (fuel_m - fuel_f).abs() > 1e-9 {
            bail!(
                "bench {name}: the master burnt {fuel_m} g, the floor {fuel_f} g: they do not run the same model"
            );
        }
        let m = metrics.expect("at least one run");
        let steps = feed.steps as f64;
        let (me, ml, fe, fl, bl) = (median(me), median(ml), median(fe), median(fl), median(bl));
        let (fp, fc) = (median(fp), median(fc));
        let mut case = CaseResult {
            name: name.into(),
            master_episode_s: me,
            floor_episode_s: fe,
            master_loop_s: ml,
            floor_loop_s: fl,
            overhead_per_step_ns: (me - fe) / steps * 1e9,
            loop_overhead_per_step_ns: (ml - fl) / steps * 1e9,
            bare_loop_s: bl,
            master_own_per_step_ns: (ml - bl) / steps * 1e9,
            fmi_calls_per_step_ns: (bl - fl) / steps * 1e9,
            fuel_master_g: fuel_m,
            fuel_floor_g: fuel_f,
            soc_final_master: m.soc_final,
            fuel_jacobi_g: None,
            soc_final_jacobi: None,
            distance_master_m: m.distance_m,
            mpg_master: m.mpg,
            floor_plant_loop_s: fp,
            floor_controller_loop_s: fc,
            plant_substep_ns: fp / (steps * substeps) * 1e9,
            controller_step_ns: fc / steps * 1e9,
            peers: None,
        };
        if cfg.peers {
            let mut jacobi = sys.instantiate("-bench-jacobi")?;
            jacobi.set_order(Order::Jacobi);
            let ep = jacobi
                .run_episode(&feed, &setup, None)
                .map_err(|f| f.error)?;
            case.fuel_jacobi_g = Some(ep.metrics.fuel_g);
            case.soc_final_jacobi = Some(ep.metrics.soc_final);
            match &ws {
                None => notes.push(format!(
                    "peers ({name}): bench/peers.py not found (run from the workspace or set HEVSIM_WORKSPACE)"
                )),
                Some(w) => match run_peers(
                    &py,
                    w,
                    sys,
                    strategy,
                    cfg.peer_runs.max(1),
                    None,
                    "fmpy,fmpy_delayed,libcosim,fastsim",
                ) {
                    Ok(j) => {
                        let p = peers_of(&j, &case, feed.steps);
                        for (m, why) in &p.unavailable {
                            notes.push(format!("peers ({name}): {m} did not run: {why}"));
                        }
                        case.peers = Some(p);
                    }
                    Err(e) => notes.push(format!("peers ({name}): {e}")),
                },
            }
        }
        cases.push(case);
    }
    drop(system);
    let train = if cfg.train_iterations > 0 {
        let dir = tempfile::tempdir()
            .map_err(|e| Error::new(format!("bench: cannot create a temporary folder: {e}")))?;
        let t = Instant::now();
        let o = training::train(
            sys,
            &TrainConfig {
                strategy: "qlearning".into(),
                cycle: "udds".into(),
                warm_start: "cold".into(),
                iterations: cfg.train_iterations,
                seeds: vec![1],
                jobs: 1,
                out: dir.path().to_path_buf(),
                quiet: true,
            },
        )?;
        Some(TrainResult {
            iterations: cfg.train_iterations,
            seeds: 1,
            episodes: o.episodes,
            wall_s: t.elapsed().as_secs_f64(),
            loops_s: o.loop_seconds,
        })
    } else {
        None
    };
    let reproduce = if cfg.reproduce != ReproduceTiming::Off {
        match time_reproduce(sys, cfg.reproduce == ReproduceTiming::Full) {
            Ok(r) => Some(r),
            Err(e) => {
                notes.push(format!("reproduce: {e}"));
                None
            }
        }
    } else {
        None
    };
    Ok(BenchReport {
        cycle: "udds".into(),
        steps: feed.steps,
        runs,
        cases,
        train,
        reproduce,
        notes,
        machine: machine(cfg.peers.then_some(py.as_path())),
        target_overhead_per_step_ns: TARGET_OVERHEAD_NS,
        target_train_s: TARGET_TRAIN_S,
    })
}

/// The report as a table.
pub fn table(r: &BenchReport) -> String {
    let mut s = format!(
        "hevsim bench: {} ({} steps of {STEP} s), median of {} runs; times per episode [ms], overheads per step [ns]\n\
         {:<30} {:>8} {:>8} {:>8} {:>8} {:>8} {:>10} {:>10} {:>10} {:>10}\n",
        r.cycle,
        r.steps,
        r.runs,
        "case",
        "master",
        "floor",
        "m loop",
        "f loop",
        "bare",
        "(a-b)/n",
        "loop a-b",
        "master own",
        "FMI calls"
    );
    for c in &r.cases {
        s.push_str(&format!(
            "{:<30} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>10.1} {:>10.1} {:>10.1} {:>10.1}\n",
            c.name,
            c.master_episode_s * 1e3,
            c.floor_episode_s * 1e3,
            c.master_loop_s * 1e3,
            c.floor_loop_s * 1e3,
            c.bare_loop_s * 1e3,
            c.overhead_per_step_ns,
            c.loop_overhead_per_step_ns,
            c.master_own_per_step_ns,
            c.fmi_calls_per_step_ns
        ));
    }
    s.push_str(
        "  master = whole episode through the FMUs (a); floor = the same Rust code without FMI (b); loops = step loops \
         only; bare = the master's FMI calls with none of its own work; master own = m loop - bare; FMI calls = \
         bare - f loop\n",
    );
    for c in &r.cases {
        s.push_str(&format!(
            "  {}: fuel master {} g, floor {} g\n",
            c.name, c.fuel_master_g, c.fuel_floor_g
        ));
    }
    s.push_str(&format!(
        "target: master overhead <= {} ns per step\n",
        r.target_overhead_per_step_ns
    ));
    s.push_str(&peers_table(r));
    s.push_str("cost of the models (floor, replayed alone):\n");
    for c in &r.cases {
        s.push_str(&format!(
            "  {:<30} plant {:.1} ns per sub-step ({:.3} ms per episode), controller {:.1} ns per step ({:.3} ms \
             per episode)\n",
            c.name,
            c.plant_substep_ns,
            c.floor_plant_loop_s * 1e3,
            c.controller_step_ns,
            c.floor_controller_loop_s * 1e3
        ));
    }
    if let Some(t) = &r.train {
        s.push_str(&format!(
            "training {} iterations, {} seed, UDDS, through the FMUs: {:.2} s ({} episodes, {:.3} ms per episode, of \
             which step loops {:.3} ms); target <= {} s for 5000 iterations\n",
            t.iterations,
            t.seeds,
            t.wall_s,
            t.episodes,
            t.wall_s / t.episodes.max(1) as f64 * 1e3,
            t.loops_s / t.episodes.max(1) as f64 * 1e3,
            r.target_train_s
        ));
    }
    if let Some(p) = &r.reproduce {
        let per_episode = |wall: f64| wall / p.episodes.max(1) as f64 * 1e3;
        if p.setting == "full" {
            s.push_str(&format!(
                "reproduce (full default): {:.1} s (training and evaluation {:.1} s, {} episodes, {:.2} ms of wall \
                 time per episode), target {:.0} s -> {}\n",
                p.wall_s,
                p.training_s,
                p.episodes,
                per_episode(p.training_s),
                p.target_full_s,
                pass(p.wall_s <= p.target_full_s)
            ));
        } else {
            s.push_str(&format!(
                "reproduce --quick: {:.1} s (training and evaluation {:.1} s, {} episodes); `--full-reproduce` \
                 times the full default run against its {:.0} s target\n",
                p.wall_s, p.training_s, p.episodes, p.target_full_s
            ));
        }
    }
    for n in &r.notes {
        s.push_str(&format!("note: {n}\n"));
    }
    s.push_str(&format!(
        "machine: {}, {} cores, {}\n",
        r.machine.cpu, r.machine.cores, r.machine.os
    ));
    s
}

fn pass(ok: bool) -> &'static str {
    if ok {
        "PASS"
    } else {
        "FAIL"
    }
}

/// The peer comparison: per strategy, every master's step-loop time, overhead per step over the floor, ratios to
/// ours, and the economy check; then the targets.
fn peers_table(r: &BenchReport) -> String {
    if r.cases.iter().all(|c| c.peers.is_none()) {
        return String::new();
    }
    let mut s = format!(
        "\npeer masters, {} ({} steps), median step loop [ms] and overhead per step over the floor [ns]:\n\
         {:<30} {:<14} {:>9} {:>10} {:>11} {:>9} {:>10} {:>10}  {}\n",
        r.cycle,
        r.steps,
        "case",
        "master",
        "loop ms",
        "episode ms",
        "ovh ns/step",
        "x floor",
        "ovh/ours",
        "loop/ours",
        "economy (fuel, SOC to 1e-6)"
    );
    let mut targets = Vec::new();
    for c in &r.cases {
        let Some(p) = &c.peers else { continue };
        let ours = |label: &str, loop_s: f64, ep: f64, ovh: f64, eco: String| {
            format!(
                "{:<30} {:<14} {:>9.3} {:>10.3} {:>11.1} {:>9.3} {:>10} {:>10}  {}\n",
                c.name,
                label,
                loop_s * 1e3,
                ep * 1e3,
                ovh,
                loop_s / c.floor_loop_s,
                "",
                "",
                eco
            )
        };
        s.push_str(&ours(
            "hevsim",
            c.master_loop_s,
            c.master_episode_s,
            c.loop_overhead_per_step_ns,
            format!(
                "fuel {:.6} g, SOC {:.6}",
                c.fuel_master_g, c.soc_final_master
            ),
        ));
        s.push_str(&ours(
            "floor",
            c.floor_loop_s,
            c.floor_episode_s,
            0.0,
            format!(
                "= hevsim to 1e-9 g: {}",
                pass((c.fuel_master_g - c.fuel_floor_g).abs() <= 1e-9)
            ),
        ));
        for m in &p.masters {
            let eco = if m.name == "fastsim" {
                format!(
                    "{}, {:.1} m: {}",
                    m.reference, m.distance_m, "stock 2016 Prius, run() = walk()"
                )
            } else if m.economy_diff.is_nan() {
                format!(
                    "fuel {:.6} g, SOC {:.6} (other order)",
                    m.fuel_g, m.soc_final
                )
            } else {
                format!(
                    "vs {}: {:.1e} {}",
                    m.reference,
                    m.economy_diff,
                    pass(m.equal)
                )
            };
            s.push_str(&format!(
                "{:<30} {:<14} {:>9.3} {:>10.3} {:>11.1} {:>9.3} {:>10.1} {:>10.2}  {}\n",
                c.name,
                m.name,
                m.loop_median_s * 1e3,
                m.episode_median_s * 1e3,
                m.overhead_per_step_ns,
                m.loop_median_s / c.floor_loop_s,
                m.overhead_ratio_vs_ours,
                m.loop_ratio_vs_ours,
                eco
            ));
        }
        let find = |n: &str| p.masters.iter().find(|m| m.name == n);
        if let Some(f) = find("fmpy") {
            targets.push(format!(
                "{}: fmpy overhead / ours = {:.0} (target >= {}) {}",
                c.name,
                f.overhead_ratio_vs_ours,
                TARGET_FMPY_OVERHEAD_RATIO,
                pass(f.overhead_ratio_vs_ours >= TARGET_FMPY_OVERHEAD_RATIO)
            ));
            if c.name.starts_with("qlearning") {
                targets.push(format!(
                    "{}: fmpy loop / ours = {:.1} (target >= {}) {}",
                    c.name,
                    f.loop_ratio_vs_ours,
                    TARGET_FMPY_EPISODE_RATIO,
                    pass(f.loop_ratio_vs_ours >= TARGET_FMPY_EPISODE_RATIO)
                ));
            }
        }
        if let Some(f) = find("fastsim") {
            let x = f.loop_median_s / c.master_episode_s;
            targets.push(format!(
                "{}: FASTSim 3 HEV walk() / our whole episode through both FMUs = {:.1} ({:.3} ms / {:.3} ms, \
                 target >= {}) {}",
                c.name,
                x,
                f.loop_median_s * 1e3,
                c.master_episode_s * 1e3,
                TARGET_FASTSIM_RATIO,
                pass(x >= TARGET_FASTSIM_RATIO)
            ));
        }
        if let Some(l) = find("libcosim") {
            targets.push(format!(
                "{}: libcosim overhead / ours = {:.1} (target > 1) {}",
                c.name,
                l.overhead_ratio_vs_ours,
                pass(l.overhead_ratio_vs_ours > 1.0)
            ));
        }
        let x = c.master_loop_s / c.floor_loop_s;
        targets.push(format!(
            "{}: ours / floor = {:.3} step loop, {:.3} whole episode (target <= {}) {}",
            c.name,
            x,
            c.master_episode_s / c.floor_episode_s,
            TARGET_FLOOR_RATIO,
            pass(x <= TARGET_FLOOR_RATIO)
        ));
    }
    s.push_str(
        "  hevsim/fmpy: Gauss-Seidel, controller first, reference v(t) + slope; fmpy_delayed/libcosim: Jacobi \
         (libcosim's fixed-step algorithm), command applied one step later, reference v(t+h) held; ovh = (loop - \
         floor loop) / steps; episode = loop + per-run set-up (libcosim: building the execution, it has no reset)\n",
    );
    s.push_str("targets:\n");
    for t in targets {
        s.push_str(&format!("  {t}\n"));
    }
    s
}
