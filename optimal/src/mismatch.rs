//! The mismatch suite: controllers on plants their model does not describe.
//!
//! Every controller here keeps the **nominal** vehicle as its model (the shipped parameters and maps); the plant
//! that runs is a [`Variant`]: the same car with one thing changed on physical grounds (an aged pack, a worn EM
//! gear, lossier transmission, another shift calibration, an aged engine, payload, a grade, or another set of
//! component maps). For each variant and cycle the suite measures, charge-balanced and with the trace rated:
//!
//! - the bound of **that** plant: the DP on the variant's own parameters and maps;
//! - adaptive ECMS with the nominal model and with the true one (the variant's), and predictive adaptive ECMS
//!   with the nominal model: what model-based control loses by the mismatch;
//! - the `supervisor` with the nominal model, trained on one cycle for a few iterations from each start and seed,
//!   then evaluated with learning off on every cycle (the cycles it never trained on count too), and its learning
//!   curve (greedy economy after each training iteration) for the iterations to converge.
//!
//! The suite drives our plant and controller code in one process, without FMI (the FMUs wrap the same code: the
//! master's tests hold their results equal); the same variants run through the FMUs with `hevsim sweep`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use hevsim_control::closed_loop::{self, LoopPlant};
use hevsim_control::{
    ControlError, Controller, LearningMode, Observation, Settings, StrategyKind, WarmStart,
};
use hevsim_powertrain::drive_quality::{self, RoadLoad};
use hevsim_powertrain::{DriveCycle, Maps, Plant, PlantParams, Powertrain};
use serde::{Deserialize, Serialize};

use crate::charge_balance::{charge_balanced, BalancePlan, BalanceRun, ChargeBalanced};
use crate::dp::{solve, DpOptions};
use crate::economy::FuelEconomy;
use crate::DEFAULT_EQUIVALENCE_EFFICIENCY;

/// A plant the controller's model does not describe.
#[derive(Clone)]
pub struct Variant {
    /// Short name (`em-gear-0.90`).
    pub name: String,
    /// What changed and why such a plant exists.
    pub grounds: String,
    pub params: PlantParams,
    pub maps: Arc<Maps>,
}

impl Variant {
    fn of(name: &str, grounds: &str, change: impl FnOnce(&mut PlantParams)) -> Variant {
        let mut params = PlantParams::default();
        change(&mut params);
        Variant {
            name: name.to_string(),
            grounds: grounds.to_string(),
            params,
            maps: Maps::embedded_arc(),
        }
    }

    /// A plant with the nominal parameters and the component maps of `dir` (the files [`Maps::from_dir`] reads).
    pub fn with_maps(name: &str, grounds: &str, dir: &Path) -> Result<Variant, String> {
        let maps = Maps::from_dir(dir).map_err(|e| format!("variant {name}: {e}"))?;
        Ok(Variant {
            name: name.to_string(),
            grounds: grounds.to_string(),
            params: PlantParams::default(),
            maps: Arc::new(maps),
        })
    }
}

/// A map set of `data/maps-variants/` (their README.md says how each was derived), embedded so that the suite runs
/// from the binary alone.
fn embedded_variant_maps(folder: &str) -> Arc<Maps> {
    macro_rules! files {
        ($dir:literal) => {
            |f: &str| -> &'static str {
                match f {
                    "battery_cell.csv" => include_str!(concat!(
                        "../../data/maps-variants/",
                        $dir,
                        "/battery_cell.csv"
                    )),
                    "em_efficiency_map.csv" => include_str!(concat!(
                        "../../data/maps-variants/",
                        $dir,
                        "/em_efficiency_map.csv"
                    )),
                    "em_max_torque.csv" => include_str!(concat!(
                        "../../data/maps-variants/",
                        $dir,
                        "/em_max_torque.csv"
                    )),
                    "engine_fuel_map_grid.csv" => include_str!(concat!(
                        "../../data/maps-variants/",
                        $dir,
                        "/engine_fuel_map_grid.csv"
                    )),
                    "engine_full_load.csv" => include_str!(concat!(
                        "../../data/maps-variants/",
                        $dir,
                        "/engine_full_load.csv"
                    )),
                    _ => "",
                }
            }
        };
    }
    let text: fn(&str) -> &'static str = match folder {
        "other-engine" => files!("other-engine"),
        _ => files!("other-em"),
    };
    // The variant folders hold the same files as data/maps; a file missing there is a build of a broken tree.
    Arc::new(
        Maps::from_texts(|f| Ok(text(f).to_string()))
            .unwrap_or_else(|e| panic!("data/maps-variants/{folder}: {e}")),
    )
}

/// The built-in variants, the nominal plant first. Each changes one thing by an amount such a vehicle has
/// (docs/mismatch.md gives the grounds); the names are those of `examples/mismatch.toml`, which runs the same
/// plants through the FMUs.
pub fn builtin_variants() -> Vec<Variant> {
    let mut aged_engine = Maps::embedded();
    for z in aged_engine.engine_fuel.z.iter_mut() {
        *z *= AGED_ENGINE_FUEL_FACTOR;
    }
    let with_maps = |name: &str, grounds: &str, maps: Arc<Maps>| Variant {
        name: name.to_string(),
        grounds: grounds.to_string(),
        params: PlantParams::default(),
        maps,
    };
    vec![
        Variant::of("nominal", "the plant the controller's model describes", |_| {}),
        Variant::of(
            "em_mech_090",
            "a lossier EM reduction gear (0.90 instead of 0.97): a cheaper gear set, or a worn one",
            |p| p.em_mech_efficiency = 0.90,
        ),
        Variant::of(
            "transmission_090",
            "a lossier transmission (0.90 instead of 0.95): another gearbox, or cold oil",
            |p| p.transmission_efficiency = 0.90,
        ),
        Variant::of(
            "shift_2400_1100",
            "another shift calibration: up at 2400 rpm and down at 1100 rpm (an economy schedule) instead of 3000 / 1300",
            |p| {
                p.shift_up_speed = 2400.0;
                p.shift_down_speed = 1100.0;
            },
        ),
        Variant::of(
            "aged_pack",
            "a pack past its end of life: 4.0 Ah cells instead of 6.5 Ah and 1.5 times the resistance",
            |p| {
                p.cell_capacity = 4.0;
                p.battery_resistance_scale = 1.5;
            },
        ),
        Variant::of(
            "combined",
            "EM gear 0.90, transmission 0.90 and 4.0 Ah cells together: another vehicle of the same layout",
            |p| {
                p.em_mech_efficiency = 0.90;
                p.transmission_efficiency = 0.90;
                p.cell_capacity = 4.0;
            },
        ),
        with_maps(
            "aged_engine",
            &format!(
                "the same engine after wear and deposits: {:.0} % more fuel at every speed and torque",
                100.0 * (AGED_ENGINE_FUEL_FACTOR - 1.0)
            ),
            Arc::new(aged_engine),
        ),
        with_maps(
            "other_engine",
            "another engine (data/maps-variants/other-engine: an older engine by its Willans line, more friction and 8 % lower indicated efficiency)",
            embedded_variant_maps("other-engine"),
        ),
        with_maps(
            "other_em",
            "another EM (data/maps-variants/other-em: an induction machine with the same torque envelope)",
            embedded_variant_maps("other-em"),
        ),
        Variant::of(
            "payload_300kg",
            "four passengers and luggage: 300 kg more mass",
            |p| p.mass += 300.0,
        ),
        Variant::of("grade_002", "a 0.02 rad climb over the whole cycle", |p| {
            p.road_grade = 0.02
        }),
    ]
}

/// The aged engine's fuel factor.
pub const AGED_ENGINE_FUEL_FACTOR: f64 = 1.10;

/// How the suite runs.
#[derive(Clone)]
pub struct SuiteOptions {
    /// Cycles every controller is evaluated on.
    pub cycles: Vec<DriveCycle>,
    /// The cycle the supervisor trains on.
    pub train_cycle: DriveCycle,
    /// Training iterations of each supervisor run.
    pub iterations: usize,
    pub seeds: Vec<u64>,
    pub starts: Vec<WarmStart>,
    pub dp: DpOptions,
    pub plan: BalancePlan,
    /// Folder for the supervisor files (one per variant, start and seed).
    pub work_dir: PathBuf,
}

/// One controller's figure on one variant and cycle.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SuiteRow {
    pub variant: String,
    pub cycle: String,
    /// `aecms`, `aecms-true-model`, `pecms`, `supervisor` (with its start and seed).
    pub controller: String,
    pub start: Option<String>,
    pub seed: Option<u64>,
    pub balanced: ChargeBalanced,
}

/// A supervisor's learning curve on a variant: the greedy 0.30-corrected mpg on the training cycle after each
/// iteration, with whether that evaluation followed the trace.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LearningCurve {
    pub variant: String,
    pub start: String,
    pub seed: u64,
    pub corrected_mpg: Vec<f64>,
    pub trace_followed: Vec<bool>,
}

/// The bound of a variant's plant on a cycle.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Bound {
    pub variant: String,
    pub cycle: String,
    /// The DP's 0.30-corrected mpg (charge-sustaining by its terminal constraint).
    pub mpg: f64,
    pub unmet_steps: usize,
}

/// Everything the suite measured.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct SuiteResults {
    pub variants: Vec<(String, String)>,
    pub bounds: Vec<Bound>,
    pub rows: Vec<SuiteRow>,
    pub curves: Vec<LearningCurve>,
}

/// Our plant driven over a cycle, the vehicle speed recorded for the trace rating.
struct Forward<'a> {
    plant: Plant,
    cycle: &'a DriveCycle,
    speeds: Vec<f64>,
}

impl LoopPlant for Forward<'_> {
    type Error = SuiteError;

    fn observe(&mut self, _k: usize) -> Observation {
        let o = self.plant.outputs();
        self.speeds.push(o.vehicle_speed);
        Observation::from(&o)
    }

    fn apply(&mut self, k: usize, cmd: f64) -> Result<(), SuiteError> {
        let c = self.cycle;
        let t = c.time_s[k];
        let h = c.time_s[k + 1] - t;
        self.plant
            .step(t, h, c.speed_at(t), c.slope_at(t), cmd)
            .map_err(|e| SuiteError(format!("plant step at t = {t} s: {e}")))
    }
}

/// One run of `cycle` on the variant's plant from `soc_init`: its economy and whether it followed the trace.
pub fn run_once(
    variant: &Variant,
    ctrl: &mut Controller,
    cycle: &DriveCycle,
    soc_init: f64,
) -> Result<BalanceRun, String> {
    let params = PlantParams {
        soc_init,
        ..variant.params.clone()
    };
    let mut plant = Plant::new(params.clone(), variant.maps.clone()).map_err(|e| e.to_string())?;
    plant.update_outputs(cycle.speed_at(0.0), 0.0);
    let mut f = Forward {
        plant,
        cycle,
        speeds: Vec::with_capacity(cycle.len()),
    };
    closed_loop::run_episode(ctrl, &mut f, cycle.len() - 1).map_err(|e| e.0)?;
    let o = f.plant.outputs();
    let pt = Powertrain::new(params.clone(), variant.maps.clone());
    let economy = FuelEconomy::from_soc(
        &pt,
        o.fuel_mass,
        o.distance,
        soc_init,
        o.soc,
        DEFAULT_EQUIVALENCE_EFFICIENCY,
    );
    let target: Vec<f64> = cycle.time_s.iter().map(|&t| cycle.speed_at(t)).collect();
    let quality = drive_quality::evaluate(
        &cycle.time_s,
        &target,
        &f.speeds,
        &RoadLoad::from_params(&params),
    )
    .map_err(|e| e.to_string())?;
    Ok(BalanceRun {
        soc_initial: soc_init,
        soc_final: o.soc,
        economy,
        trace_followed: Some(quality.trace_followed),
    })
}

/// The controller settings of a strategy with `model` as its powertrain model.
fn settings(strategy: StrategyKind, model: &Variant) -> Settings {
    let mut s = Settings {
        strategy,
        learning: LearningMode::Off,
        ..Settings::default()
    };
    closed_loop::for_plant(
        &mut s,
        &model.params,
        Some(Powertrain::new(model.params.clone(), model.maps.clone())),
    );
    s
}

fn balanced(
    variant: &Variant,
    cycle: &DriveCycle,
    plan: &BalancePlan,
    mut make: impl FnMut() -> Result<Controller, String>,
) -> Result<ChargeBalanced, String> {
    charge_balanced(plan, |soc| -> Result<BalanceRun, SuiteError> {
        let mut c = make()?;
        Ok(run_once(variant, &mut c, cycle, soc)?)
    })
    .map_err(|e| e.0)
}

/// An error of the suite (the charge balance's, a run's).
struct SuiteError(String);

impl From<crate::charge_balance::ChargeBalanceError> for SuiteError {
    fn from(e: crate::charge_balance::ChargeBalanceError) -> Self {
        SuiteError(e.to_string())
    }
}

impl From<ControlError> for SuiteError {
    fn from(e: ControlError) -> Self {
        SuiteError(e.to_string())
    }
}

impl From<String> for SuiteError {
    fn from(e: String) -> Self {
        SuiteError(e)
    }
}

/// The supervisor of `start` and `seed` trained on the variant for the suite's iterations, with its learning
/// curve; returns the file it learned into.
fn train_supervisor(
    variant: &Variant,
    nominal: &Variant,
    opts: &SuiteOptions,
    start: WarmStart,
    seed: u64,
) -> Result<(PathBuf, LearningCurve), String> {
    let path = opts
        .work_dir
        .join(format!("{}-{}-{seed}.json", variant.name, start.as_str()));
    let _ = std::fs::remove_file(&path);
    let make = |learning: LearningMode| {
        let mut s = settings(StrategyKind::Supervisor, nominal);
        s.learning = learning;
        s.warm_start = start;
        s.seed = seed;
        s.qtable_path = Some(path.clone());
        s.qtable_sync = false;
        Controller::new(s).map_err(|e| e.to_string())
    };
    let mut trainer = make(LearningMode::Train)?;
    let soc = variant.params.soc_init;
    let mut curve = LearningCurve {
        variant: variant.name.clone(),
        start: start.as_str().to_string(),
        seed,
        corrected_mpg: Vec::with_capacity(opts.iterations),
        trace_followed: Vec::with_capacity(opts.iterations),
    };
    for _ in 0..opts.iterations {
        run_once(variant, &mut trainer, &opts.train_cycle, soc)?;
        let g = run_once(
            variant,
            &mut make(LearningMode::Off)?,
            &opts.train_cycle,
            soc,
        )?;
        curve.corrected_mpg.push(g.economy.corrected_mpg);
        curve.trace_followed.push(g.trace_followed == Some(true));
    }
    Ok((path, curve))
}

/// Runs the suite on `variants` (the first is taken as the nominal model every controller keeps). `progress` is
/// told each variant as it starts.
pub fn run_suite(
    variants: &[Variant],
    opts: &SuiteOptions,
    mut progress: impl FnMut(&str),
) -> Result<SuiteResults, String> {
    let nominal = builtin_variants().swap_remove(0);
    std::fs::create_dir_all(&opts.work_dir)
        .map_err(|e| format!("{}: {e}", opts.work_dir.display()))?;
    // Variants are independent: one thread each, at most the machine's cores at a time.
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(variants.len().max(1));
    let mut parts: Vec<Option<Result<SuiteResults, String>>> = vec![None; variants.len()];
    for (chunk, slots) in variants.chunks(threads).zip(parts.chunks_mut(threads)) {
        for v in chunk {
            progress(&v.name);
        }
        std::thread::scope(|scope| {
            let handles: Vec<_> = chunk
                .iter()
                .map(|v| scope.spawn(|| run_variant(v, &nominal, opts)))
                .collect();
            for (slot, h) in slots.iter_mut().zip(handles) {
                *slot = Some(
                    h.join()
                        .unwrap_or_else(|_| Err("a variant's thread panicked".into())),
                );
            }
        });
    }
    let mut out = SuiteResults::default();
    for p in parts.into_iter().flatten() {
        let p = p?;
        out.variants.extend(p.variants);
        out.bounds.extend(p.bounds);
        out.rows.extend(p.rows);
        out.curves.extend(p.curves);
    }
    Ok(out)
}

/// The suite's figures of one variant.
fn run_variant(
    v: &Variant,
    nominal: &Variant,
    opts: &SuiteOptions,
) -> Result<SuiteResults, String> {
    let mut out = SuiteResults::default();
    out.variants.push((v.name.clone(), v.grounds.clone()));
    let pt = Powertrain::new(v.params.clone(), v.maps.clone());
    for cycle in &opts.cycles {
        let dp = solve(&pt, cycle, &opts.dp).map_err(|e| format!("{}: DP: {e}", v.name))?;
        out.bounds.push(Bound {
            variant: v.name.clone(),
            cycle: cycle.name.clone(),
            mpg: dp.economy.corrected_mpg,
            unmet_steps: dp.unmet_steps,
        });
        for (label, strategy, model) in [
            ("aecms", StrategyKind::Aecms, nominal),
            ("aecms-true-model", StrategyKind::Aecms, v),
            ("pecms", StrategyKind::Pecms, nominal),
        ] {
            let b = balanced(v, cycle, &opts.plan, || {
                Controller::new(settings(strategy, model)).map_err(|e| e.to_string())
            })?;
            out.rows.push(SuiteRow {
                variant: v.name.clone(),
                cycle: cycle.name.clone(),
                controller: label.to_string(),
                start: None,
                seed: None,
                balanced: b,
            });
        }
    }
    for &start in &opts.starts {
        for &seed in &opts.seeds {
            let (path, curve) = train_supervisor(v, nominal, opts, start, seed)?;
            out.curves.push(curve);
            for cycle in &opts.cycles {
                let b = balanced(v, cycle, &opts.plan, || {
                    let mut s = settings(StrategyKind::Supervisor, nominal);
                    s.qtable_path = Some(path.clone());
                    Controller::new(s).map_err(|e| e.to_string())
                })?;
                out.rows.push(SuiteRow {
                    variant: v.name.clone(),
                    cycle: cycle.name.clone(),
                    controller: "supervisor".to_string(),
                    start: Some(start.as_str().to_string()),
                    seed: Some(seed),
                    balanced: b,
                });
            }
        }
    }
    Ok(out)
}
