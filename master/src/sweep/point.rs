//! One point: its training (`hevsim train`'s files, in `train/`) and its charge-balanced evaluations (`hevsim
//! evaluate`'s files, in `evaluate_<cycle>/`), built in `DIR/.partial/<name>` and renamed into `DIR/<name>` once
//! whole.
//!
//! `point.json` is written last inside the partial folder, and the rename of the folder is the commit: `DIR/<name>`
//! exists only whole, so a killed sweep never leaves a partial point in DIR, and a point is finished exactly when its
//! folder holds `point.json`. The partial folder of an interrupted point is kept: its training resumes from its last
//! commit (`hevsim train`'s resume, byte-identical to an uninterrupted training), its evaluations are redone.
//!
//! The evaluations' `summary.json` name the files of the machine that ran them (the FMUs, the Q table where it was
//! built), as `hevsim evaluate`'s do; everything else a point writes depends on its settings only.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::spec::{eval_folder, Point, Sweep};
use crate::commands::evaluate::{self, EvaluateArgs};
use crate::commands::{
    load_system, run_once_balanced, write_json, RunRequest, Summary, SystemArgs,
};
use crate::error::{io_error, Error, Result};
use crate::system::ControllerSetup;
use crate::training::{self, curve, TrainConfig};
use hevsim_report::learning_stats::{smoothing_window, trailing_mean_of_finite};
use hevsim_report::results::Economy;

/// The folder under DIR where points are built.
pub const PARTIAL: &str = ".partial";
/// The file that marks a point finished (written last).
pub const MARKER: &str = "point.json";

/// A point's evaluation on one cycle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CycleResult {
    /// As the sweep file names it.
    pub cycle: String,
    /// Charge-balanced mpg (`None`: no balanced figure, see `balance_method`).
    pub balanced_mpg: Option<f64>,
    pub balance_method: String,
    /// The nominal run's SOC-corrected and raw mpg (`None` where infinite: no fuel burnt).
    pub corrected_mpg: Option<f64>,
    pub mpg: Option<f64>,
    /// The nominal run and every run the balanced figure is made of followed the trace.
    pub trace_followed: bool,
}

/// DIR/<name>/point.json: the point, its results, and what it cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointResult {
    #[serde(flatten)]
    pub point: Point,
    pub evaluations: Vec<CycleResult>,
    /// Iterations to converge: the first iteration from which the greedy policy's SOC-corrected mpg, smoothed by
    /// the trailing mean of the reproduce report, stays at or above 99 % of its own final smoothed value (a point
    /// has no cold start of its own to measure against). `None` without training, or if it never does.
    pub iterations_to_converge: Option<usize>,
    /// The last greedy run of the training, SOC-corrected.
    pub final_greedy_corrected_mpg: Option<f64>,
    /// Wall time of the invocation that finished the point \[s\].
    pub wall_seconds: f64,
    /// CPU time of its threads \[s\] (`None` where the platform does not tell it per thread).
    pub cpu_seconds: Option<f64>,
}

/// Whether `DIR/<name>` is a finished point.
pub fn finished(out: &Path, name: &str) -> bool {
    out.join(name).join(MARKER).is_file()
}

/// Reads a finished point.
pub fn read(out: &Path, name: &str) -> Result<PointResult> {
    let path = out.join(name).join(MARKER);
    let text = std::fs::read_to_string(&path).map_err(|e| io_error(&path, "cannot read", e))?;
    serde_json::from_str(&text)
        .map_err(|e| Error::new(format!("{}: not a sweep point file: {e}", path.display())))
}

/// CPU time of the calling thread \[s\].
pub fn thread_cpu_seconds() -> Option<f64> {
    #[cfg(target_os = "linux")]
    {
        let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
        // SAFETY: getrusage writes a rusage into the struct it is given, which lives for the call.
        let rc = unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut ru) };
        if rc != 0 {
            return None;
        }
        let t = |tv: libc::timeval| tv.tv_sec as f64 + tv.tv_usec as f64 * 1e-6;
        Some(t(ru.ru_utime) + t(ru.ru_stime))
    }
    #[cfg(not(target_os = "linux"))]
    {
        None
    }
}

/// The system arguments of a point: the command's FMUs and mapping, the point's assignments.
fn point_system(system: &SystemArgs, p: &Point) -> SystemArgs {
    let mut a = system.clone();
    a.set = p.settings.set.clone();
    a
}

/// Runs point `p` of `sweep` into `out/<name>` (see the module doc). `system` carries the FMUs and mapping; its
/// `--set` assignments are already part of the point's settings.
pub fn run(sweep: &Sweep, p: &Point, system: &SystemArgs, out: &Path) -> Result<PointResult> {
    let t0 = Instant::now();
    let cpu0 = thread_cpu_seconds();
    let work = out.join(PARTIAL).join(&p.name);
    crate::paths::output_dir(&work)?;
    let s = &p.settings;
    let args = point_system(system, p);
    let mut evaluations = Vec::new();
    let (mut converge, mut final_greedy, mut train_cpu) = (None, None, Some(0.0));
    let context = |e: Error| e.context(format!("sweep point {}", p.name));
    if s.trains() {
        let mut targs = args.clone();
        targs.set.insert(
            0,
            format!("controller.learning_config={}", s.learning_config),
        );
        let sys = load_system(&targs).map_err(context)?;
        let cfg = TrainConfig {
            strategy: s.strategy.clone(),
            cycle: sweep.cycle_path(&s.cycle),
            warm_start: s.warm_start.clone(),
            iterations: s.iterations,
            seeds: vec![s.seed],
            jobs: 1,
            out: work.join("train"),
            quiet: true,
        };
        // The seed's thread is new: its CPU time when the seed is done is the training's.
        let seed_cpu: Mutex<Option<f64>> = Mutex::new(None);
        training::train_many(&[(&sys, &cfg)], 1, &|_, _| {
            *seed_cpu.lock().unwrap_or_else(|p| p.into_inner()) = thread_cpu_seconds();
            Ok(())
        })
        .map_err(context)?;
        train_cpu = seed_cpu.into_inner().unwrap_or_else(|p| p.into_inner());
        let rows = curve::read(&cfg.out.join("learning_curve.csv"))?;
        let pt = sys.plant_model().map_err(context)?;
        let corrected: Vec<f64> = rows
            .iter()
            .map(|r| {
                Economy::of_row(&pt, &r.report_row())
                    .filter(|e| !e.invalid())
                    .map_or(f64::NAN, |e| e.corrected_mpg)
            })
            .collect();
        let smoothed = trailing_mean_of_finite(&corrected, smoothing_window(corrected.len()));
        if let Some(&last) = smoothed.last().filter(|x| x.is_finite()) {
            converge = hevsim_report::stats::iterations_to_reach(&smoothed, last, 0.99);
        }
        final_greedy = corrected.last().copied().filter(|x| x.is_finite());
        let table = cfg.out.join(format!("qtable_seed{}.json", s.seed));
        for c in &s.evaluate {
            let dir = fresh(&work.join(eval_folder(c)))?;
            let summary = evaluate::run(&EvaluateArgs {
                qtable: table.clone(),
                cycle: sweep.cycle_path(c),
                out: dir,
                charge_balanced: true,
                file_plant: Default::default(),
                system: args.clone(),
            })
            .map_err(context)?;
            evaluations.push(cycle_result(c, &summary));
        }
    } else {
        let sys = load_system(&args).map_err(context)?;
        for c in &s.evaluate {
            let dir = fresh(&work.join(eval_folder(c)))?;
            let summary = run_once_balanced(
                &sys,
                &RunRequest {
                    cycle: &sweep.cycle_path(c),
                    setup: ControllerSetup {
                        strategy: s.strategy.clone(),
                        warm_start: s.warm_start.clone(),
                        learning: "off".into(),
                        seed: s.seed as i32,
                        qtable_path: String::new(),
                    },
                    qtable: None,
                    out: &dir,
                    learned_plant: None,
                },
                true,
            )
            .map_err(context)?;
            evaluations.push(cycle_result(c, &summary));
        }
    }
    let cpu_seconds = match (cpu0, thread_cpu_seconds(), train_cpu) {
        (Some(a), Some(b), Some(t)) => Some(b - a + t),
        _ => None,
    };
    let result = PointResult {
        point: p.clone(),
        evaluations,
        iterations_to_converge: converge,
        final_greedy_corrected_mpg: final_greedy,
        wall_seconds: t0.elapsed().as_secs_f64(),
        cpu_seconds,
    };
    write_json(&work.join(MARKER), &result)?;
    commit(&work, &out.join(&p.name))?;
    Ok(result)
}

/// An empty folder at `dir` (a previous attempt's files removed).
fn fresh(dir: &Path) -> Result<PathBuf> {
    if dir.exists() {
        std::fs::remove_dir_all(dir).map_err(|e| io_error(dir, "cannot remove", e))?;
    }
    crate::paths::output_dir(dir)?;
    Ok(dir.to_path_buf())
}

/// Renames the whole folder `from` to `to` (same file system: atomic), then makes the rename durable.
pub fn commit(from: &Path, to: &Path) -> Result<()> {
    std::fs::rename(from, to).map_err(|e| {
        io_error(
            to,
            &format!("cannot move the finished point from {} to", from.display()),
            e,
        )
    })?;
    if let Some(parent) = to.parent() {
        if let Ok(d) = std::fs::File::open(parent) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

fn cycle_result(cycle: &str, s: &Summary) -> CycleResult {
    let cb = s.charge_balanced.as_ref();
    CycleResult {
        cycle: cycle.to_string(),
        balanced_mpg: cb.and_then(|c| c.mpg),
        balance_method: cb.map_or("none", |c| c.method.as_str()).to_string(),
        corrected_mpg: Some(s.economy.corrected_mpg).filter(|x| x.is_finite()),
        mpg: Some(s.metrics.mpg).filter(|x| x.is_finite()),
        trace_followed: s.metrics.trace_followed() && cb.is_some_and(|c| c.trace_followed),
    }
}
