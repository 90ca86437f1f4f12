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

use std::path::Path;
use std::time::Instant;

use hevsim_control::{
    Controller, LearningMode, Observation, QConfig, Settings, Strategy, WarmStart,
};
use hevsim_powertrain::{Maps, Plant, PlantParams, Powertrain};
use serde::Serialize;

use crate::bail;
use crate::error::{Error, Result};
use crate::system::reference::{self, ReferenceFeed};
use crate::system::{ControllerSetup, LoadedSystem, STEP};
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
    pub target_overhead_per_step_ns: f64,
    pub target_train_s: f64,
}

/// Target: master overhead per communication step.
pub const TARGET_OVERHEAD_NS: f64 = 100.0;
/// Target: 5000 iterations, 1 seed, UDDS.
pub const TARGET_TRAIN_S: f64 = 15.0;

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
        let plant = Plant::new(params.clone(), maps.clone())
            .map_err(|e| Error::new(format!("bench floor: {e}")))?;
        let mut config = QConfig::paper();
        config.reward.q_lhv_j_per_kg = params.fuel_lhv;
        let model: Option<Box<dyn hevsim_control::PowertrainModel + Send>> = if ecms {
            Some(Box::new(
                Powertrain::try_new(params, maps)
                    .map_err(|e| Error::new(format!("bench floor: {e}")))?,
            ))
        } else {
            None
        };
        let controller = Controller::new(Settings {
            strategy: if ecms {
                Strategy::Ecms
            } else {
                Strategy::QLearning
            },
            warm_start: WarmStart::Cold,
            learning: LearningMode::Off,
            config,
            seed: 1,
            qtable_path: None,
            model,
            ..Settings::default()
        })
        .map_err(|e| Error::new(format!("bench floor: {e}")))?;
        Ok(Floor { plant, controller })
    }

    /// One episode; returns (fuel \[g\], loop seconds).
    fn episode(&mut self, feed: &ReferenceFeed) -> Result<(f64, f64)> {
        let err = |e: &dyn std::fmt::Display| Error::new(format!("bench floor: {e}"));
        self.plant.reset();
        self.controller.begin_episode().map_err(|e| err(&e))?;
        let obs = |p: &Plant| {
            let o = p.outputs();
            Observation {
                vehicle_speed: o.vehicle_speed,
                torque_demand: o.torque_demand,
                soc: o.soc,
                fuel_rate: o.fuel_rate,
                battery_power: o.battery_power,
            }
        };
        let t0 = Instant::now();
        for k in 0..feed.steps {
            let t = feed.time(k);
            let cmd = self
                .controller
                .step(&obs(&self.plant))
                .map_err(|e| err(&e))?;
            let (r, dr) = (feed.at_point[k], feed.slope[k]);
            self.plant
                .step(t, feed.h, r, dr, cmd)
                .map_err(|e| err(&e))?;
        }
        let loop_s = t0.elapsed().as_secs_f64();
        self.controller
            .finish_episode(&obs(&self.plant))
            .map_err(|e| err(&e))?;
        Ok((self.plant.outputs().fuel_mass, loop_s))
    }
}

/// Benchmark settings.
#[derive(Debug, Clone)]
pub struct BenchConfig {
    /// Measured runs per case (after 3 warm-up runs).
    pub runs: usize,
    /// Iterations of the training benchmark (0: skip it).
    pub train_iterations: u64,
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
        let (mut fuel_m, mut fuel_f) = (0.0, 0.0);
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
            fuel_m = ep.metrics.fuel_g;
            fuel_f = fuel;
            if r >= 3 {
                me.push(m_total);
                ml.push(ep.loop_seconds);
                fe.push(f_total);
                fl.push(f_loop);
                bl.push(b_loop);
            }
        }
        if (fuel_m - fuel_f).abs() > 1e-9 {
            bail!(
                "bench {name}: the master burnt {fuel_m} g, the floor {fuel_f} g: they do not run the same model"
            );
        }
        let steps = feed.steps as f64;
        let (me, ml, fe, fl, bl) = (median(me), median(ml), median(fe), median(fl), median(bl));
        cases.push(CaseResult {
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
        });
    }
    drop(system);
    let train = if cfg.train_iterations > 0 {
        let dir = tempfile::tempdir()
            .map_err(|e| Error::new(format!("bench: cannot create a temporary folder: {e}")))?;
        let t = Instant::now();
        let o = training::train(
            sys,
            &TrainConfig {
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
    Ok(BenchReport {
        cycle: "udds".into(),
        steps: feed.steps,
        runs,
        cases,
        train,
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
    s
}
