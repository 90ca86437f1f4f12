//! The paper's learning loop (Table 2) driven through the controller FMU's run protocol, one seed per thread.
//!
//! One run is one episode. Per seed, the master repeats runs with `learning = train`, `seed = k` and the seed's
//! working Q-table file ([`checkpoint`]); the controller decides what each run is (`run_kind`: exploration, greedy,
//! ECMS warm start) from its file and reports after fmi2Terminate `iteration`, `r_tot`, `updates`, `q_updated`.
//! An iteration is complete when the controller's `iteration` increases: after an exploration run that was not
//! accepted, or after the greedy run that follows an accepted one. Training stops when `iteration` reaches N.
//!
//! Seeds run in parallel on `jobs` threads (std::thread::scope), each thread with its own plant and controller
//! instances of the once-loaded FMUs, reset between episodes. [`train_many`] puts the seeds of several trainings in
//! one pool (`hevsim reproduce`), so that a core never waits for the last seed of one training while another
//! training has seeds left.

pub mod checkpoint;
pub mod curve;
pub mod fault;
pub mod progress;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::bail;
use crate::error::{io_error, Error, Result};
use crate::paths;
use crate::system::reference::{self, ReferenceFeed};
use crate::system::{run_kind, ControllerSetup, Episode, LoadedSystem, System, STEP};
use checkpoint::Checkpoint;
use curve::{CurveWriter, Greedy, Row};
use progress::Progress;

/// Iterations between the master's greedy evaluations after iteration 100, for learning configurations without
/// Table 2's greedy run.
pub const GREEDY_EVAL_EVERY: u64 = 10;

/// What to train.
#[derive(Debug, Clone)]
pub struct TrainConfig {
    /// The controller's `strategy` of the training runs: `qlearning` (its `learning_config` decides which
    /// configuration) or `supervisor`.
    pub strategy: String,
    /// Built-in cycle name or CSV path; several, comma-separated, are a mix: iteration i runs on cycle
    /// `(i - 1) mod n` of the list (so a resumed training sees the same cycles), and the greedy evaluations of the
    /// learning curve always run on the first.
    pub cycle: String,
    /// `cold`, `ecms` or `heuristic`.
    pub warm_start: String,
    /// Target number of completed iterations per seed.
    pub iterations: u64,
    pub seeds: Vec<u64>,
    /// Threads (at most the number of seeds).
    pub jobs: usize,
    pub out: PathBuf,
    /// No progress output.
    pub quiet: bool,
}

/// Where a seed ended.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SeedResult {
    pub seed: u64,
    pub iterations: u64,
    pub updates: u64,
    pub r_tot: f64,
    /// Of the last greedy run.
    pub greedy_mpg: Option<f64>,
    pub greedy_fuel_g: Option<f64>,
    pub greedy_soc_final: Option<f64>,
    pub greedy_battery_energy_j: Option<f64>,
    /// Whether the last greedy run followed the drive cycle's trace (`None`: no greedy run, or not known).
    pub greedy_trace_followed: Option<bool>,
    /// Episodes run in this invocation.
    pub episodes: u64,
    /// Wall time of their step loops \[s\] (the rest: reset, initialisation, the Q-table file, the curve).
    pub loop_seconds: f64,
}

/// The result of `train`.
#[derive(Debug, Clone, Serialize)]
pub struct TrainOutcome {
    pub cycle: String,
    pub warm_start: String,
    pub iterations: u64,
    pub seeds: Vec<SeedResult>,
    pub wall_seconds: f64,
    pub episodes: u64,
    /// Sum over seeds of the step loops' wall time \[s\].
    pub loop_seconds: f64,
}

/// DIR/training.json: what the folder was trained with, so that a resume cannot mix experiments.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Manifest {
    format: String,
    cycle: String,
    warm_start: String,
}

const MANIFEST_FORMAT: &str = "hevsim-training";

fn check_manifest(out: &Path, cfg: &TrainConfig) -> Result<()> {
    let path = out.join("training.json");
    let ours = Manifest {
        format: MANIFEST_FORMAT.into(),
        cycle: cfg.cycle.clone(),
        warm_start: cfg.warm_start.clone(),
    };
    match std::fs::read_to_string(&path) {
        Ok(text) => {
            let theirs: Manifest = serde_json::from_str(&text).map_err(|e| {
                Error::new(format!(
                    "{}: not a hevsim training manifest: {e}",
                    path.display()
                ))
            })?;
            if theirs.cycle != ours.cycle {
                bail!(
                    "{}: this folder was trained on cycle {:?}, not {:?}; use another --out to start a new training",
                    out.display(),
                    theirs.cycle,
                    ours.cycle
                );
            }
            if theirs.warm_start != ours.warm_start {
                bail!(
                    "{}: this folder was trained with --warm-start {}, not {}; use another --out to start a new \
                     training",
                    out.display(),
                    theirs.warm_start,
                    ours.warm_start
                );
            }
            Ok(())
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            crate::commands::write_json(&path, &ours)
        }
        Err(e) => Err(io_error(&path, "cannot read", e)),
    }
}

/// Per-seed state carried between runs.
struct SeedState {
    seed: u64,
    checkpoint: Checkpoint,
    iteration: u64,
    greedy: Option<Greedy>,
    updates: u64,
    r_tot: f64,
    episodes: u64,
    loop_seconds: f64,
}

fn greedy_of(ep: &Episode) -> Greedy {
    Greedy {
        mpg: ep.metrics.mpg,
        fuel_g: ep.metrics.fuel_g,
        soc_final: ep.metrics.soc_final,
        battery_energy_j: ep.metrics.battery_energy_net_j,
        distance_m: ep.metrics.distance_m,
        trace_followed: Some(ep.metrics.trace_followed()),
    }
}

struct Shared<'a> {
    cfg: &'a TrainConfig,
    /// The training cycles (a mix when more than one); the greedy evaluations run on the first.
    feeds: &'a [ReferenceFeed],
    curve: Mutex<CurveWriter>,
    progress: Progress,
    /// Wall time between commits of a seed's completed iterations.
    commit_every: Duration,
    /// Set by the first failing seed of the pool; the others stop at their next run.
    cancel: &'a AtomicBool,
}

/// Train one seed to `cfg.iterations` on `system`.
fn train_seed(system: &mut System, st: &mut SeedState, sh: &Shared) -> Result<()> {
    let cfg = sh.cfg;
    if st.iteration >= cfg.iterations {
        return Ok(());
    }
    st.checkpoint.prepare()?;
    let setup = ControllerSetup {
        strategy: cfg.strategy.clone(),
        warm_start: cfg.warm_start.clone(),
        learning: "train".into(),
        seed: i32::try_from(st.seed).map_err(|_| {
            Error::new(format!(
                "seed {} does not fit the controller's Integer",
                st.seed
            ))
        })?,
        qtable_path: std::path::absolute(&st.checkpoint.work)
            .unwrap_or_else(|_| st.checkpoint.work.clone())
            .display()
            .to_string(),
    };
    let mut exploration: Option<(f64, bool)> = None;
    // Completed iterations not yet committed, and when the last commit was.
    let mut pending: Vec<Row> = Vec::new();
    let mut last_commit = Instant::now();
    loop {
        if sh.cancel.load(Ordering::Relaxed) {
            bail!("seed {}: stopped because another seed failed", st.seed);
        }
        let feed = &sh.feeds[(st.iteration % sh.feeds.len() as u64) as usize];
        let ep = system.run_episode(feed, &setup, None).map_err(|f| {
            f.error.context(format!(
                "training seed {}, iteration {}",
                st.seed,
                st.iteration + 1
            ))
        })?;
        st.episodes += 1;
        st.loop_seconds += ep.loop_seconds;
        let r = ep.report;
        if r.iteration_before as u64 != st.iteration {
            bail!(
                "seed {}: the controller's Q-table file {} holds iteration {}, the master expected {}",
                st.seed,
                st.checkpoint.work.display(),
                r.iteration_before,
                st.iteration
            );
        }
        match r.run_kind {
            run_kind::EXPLORATION
            | run_kind::ECMS_WARM_START
            | run_kind::SUPERVISOR_EXPLORATION
            | run_kind::SUPERVISOR_WARM_START => {
                exploration = Some((r.episode_return, r.q_updated));
            }
            run_kind::GREEDY => st.greedy = Some(greedy_of(&ep)),
            k => bail!(
                "seed {}: the controller ran a {} run (run_kind {k}) while training",
                st.seed,
                run_kind::name(k)
            ),
        }
        st.updates = r.updates as u64;
        st.r_tot = r.r_tot;
        if r.iteration as u64 > st.iteration {
            let Some((ret, accepted)) = exploration.take() else {
                bail!(
                    "seed {}: iteration {} completed without an exploration run",
                    st.seed,
                    r.iteration
                );
            };
            st.iteration = r.iteration as u64;
            // A configuration without Table 2's greedy criterion run (the controller accepted the run and no greedy
            // run follows): the master evaluates the updated table greedily itself, with learning off, so the
            // curve still shows the greedy policy's economy. Every iteration up to 100, then every
            // GREEDY_EVAL_EVERY and at the last; carried forward in between.
            let no_greedy_follows = matches!(
                r.run_kind,
                run_kind::EXPLORATION
                    | run_kind::ECMS_WARM_START
                    | run_kind::SUPERVISOR_EXPLORATION
                    | run_kind::SUPERVISOR_WARM_START
            ) && r.q_updated
                && !r.next_run_greedy;
            if no_greedy_follows
                && (st.iteration <= 100
                    || st.iteration.is_multiple_of(GREEDY_EVAL_EVERY)
                    || st.iteration == cfg.iterations)
            {
                let eval = ControllerSetup {
                    learning: "off".into(),
                    ..setup.clone()
                };
                let ev = system.run_episode(&sh.feeds[0], &eval, None).map_err(|f| {
                    f.error.context(format!(
                        "seed {}: greedy evaluation after iteration {}",
                        st.seed, st.iteration
                    ))
                })?;
                st.episodes += 1;
                st.loop_seconds += ev.loop_seconds;
                st.greedy = Some(greedy_of(&ev));
            }
            let row = Row {
                iteration: st.iteration,
                seed: st.seed,
                exploration_return: ret,
                accepted,
                greedy_return: r.r_tot,
                greedy: st.greedy,
                updates: st.updates,
            };
            pending.push(row);
            let last = st.iteration >= cfg.iterations;
            if last || last_commit.elapsed() >= sh.commit_every {
                // The curve first: it may be ahead of the committed table (a resume drops the rows), never behind.
                sh.curve
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .append(&pending)?;
                fault::reached(fault::Stage::CurveWritten)?;
                st.checkpoint.commit()?;
                pending.clear();
                last_commit = Instant::now();
            }
            sh.progress.inc(|| {
                format!(
                    "seed {}: greedy {}",
                    st.seed,
                    st.greedy.map_or("-".to_string(), |g| format!(
                        "{:.2} mpg, SOC {:.3}{}",
                        g.mpg,
                        g.soc_final,
                        if g.trace_followed == Some(false) {
                            ", TRACE NOT FOLLOWED"
                        } else {
                            ""
                        }
                    ))
                )
            });
            if last {
                return Ok(());
            }
        }
    }
}

/// Train (or resume training) every seed of `cfg` into `cfg.out`.
pub fn train(sys: &LoadedSystem, cfg: &TrainConfig) -> Result<TrainOutcome> {
    train_committing_every(sys, cfg, checkpoint::COMMIT_EVERY)
}

/// [`train`], committing completed iterations every `commit_every` of wall time instead of
/// [`checkpoint::COMMIT_EVERY`] (`hevsim train --commit-every-ms`). The results do not depend on it, only how much
/// work a kill loses and how often the commit's fsyncs are paid.
pub fn train_committing_every(
    sys: &LoadedSystem,
    cfg: &TrainConfig,
    commit_every: Duration,
) -> Result<TrainOutcome> {
    let mut outcomes = pool(&[(sys, cfg)], cfg.jobs, commit_every, &|_, _| Ok(()))?;
    Ok(outcomes.remove(0))
}

/// Called on the worker thread when a seed of training `i` (its index in the list) has finished, with that seed:
/// work that needs the seed's final table (e.g. its evaluation) runs there, in the same pool.
pub type SeedDone<'a> = dyn Fn(usize, u64) -> Result<()> + Sync + 'a;

/// Several trainings at once: every (training, seed) is one job of a single pool of `jobs` threads, taken in list
/// order, so that no core idles while another training still has seeds to run.
/// Each training keeps its own folder, lock, curve and checkpoints, exactly as [`train`] would write them.
pub fn train_many(
    trainings: &[(&LoadedSystem, &TrainConfig)],
    jobs: usize,
    on_seed: &SeedDone,
) -> Result<Vec<TrainOutcome>> {
    pool(trainings, jobs, checkpoint::COMMIT_EVERY, on_seed)
}

/// [`train_many`] with the commit interval given.
fn pool(
    trainings: &[(&LoadedSystem, &TrainConfig)],
    jobs: usize,
    commit_every: Duration,
    on_seed: &SeedDone,
) -> Result<Vec<TrainOutcome>> {
    let cancel = AtomicBool::new(false);
    let opened = trainings
        .iter()
        .map(|(sys, cfg)| Opened::open(sys, cfg))
        .collect::<Result<Vec<_>>>()?;
    let runs: Vec<Run> = opened
        .iter()
        .map(|o| o.run(&cancel, commit_every))
        .collect::<Result<Vec<_>>>()?;
    let tasks: Vec<(usize, usize)> = runs
        .iter()
        .enumerate()
        .flat_map(|(r, run)| (0..run.states.len()).map(move |i| (r, i)))
        .collect();
    let threads = jobs.max(1).min(tasks.len().max(1));
    let next = AtomicUsize::new(0);
    let errors: Mutex<Vec<Error>> = Mutex::new(Vec::new());
    let fail = |e: Error| {
        cancel.store(true, Ordering::Relaxed);
        errors.lock().unwrap_or_else(|p| p.into_inner()).push(e);
    };
    std::thread::scope(|scope| {
        for w in 0..threads {
            let (runs, tasks, next, fail, cancel) = (&runs, &tasks, &next, &fail, &cancel);
            scope.spawn(move || {
                // One instance pair per loaded system, created on first use and reset between episodes.
                let mut systems: Vec<(*const LoadedSystem, System)> = Vec::new();
                loop {
                    let n = next.fetch_add(1, Ordering::Relaxed);
                    if n >= tasks.len() || cancel.load(Ordering::Relaxed) {
                        return;
                    }
                    let (r, i) = tasks[n];
                    let run = &runs[r];
                    let mut st = run.states[i].lock().unwrap_or_else(|p| p.into_inner());
                    if st.iteration < run.shared.cfg.iterations {
                        let key: *const LoadedSystem = run.sys;
                        let k = match systems.iter().position(|(s, _)| *s == key) {
                            Some(k) => k,
                            None => match run.sys.instantiate(&format!("-{w}")) {
                                Ok(mut s) => {
                                    // Commits make the table durable (see checkpoint).
                                    s.set_qtable_sync(false);
                                    systems.push((key, s));
                                    systems.len() - 1
                                }
                                Err(e) => return fail(e),
                            },
                        };
                        if let Err(e) = train_seed(&mut systems[k].1, &mut st, &run.shared) {
                            return fail(e);
                        }
                    }
                    let seed = st.seed;
                    drop(st);
                    if let Err(e) = on_seed(r, seed) {
                        return fail(e);
                    }
                }
            });
        }
    });
    for run in &runs {
        run.shared.progress.finish();
    }
    let errors = errors.into_inner().unwrap_or_else(|p| p.into_inner());
    // The first error is the cause; the others say they stopped because of it.
    if let Some(e) = errors
        .iter()
        .find(|e| !e.message().contains("stopped because another seed failed"))
        .or(errors.first())
    {
        return Err(e.clone());
    }
    runs.into_iter().map(Run::finish).collect()
}

/// A training folder opened for training: locked, its manifest checked, its curve cut back to the committed
/// iterations.
struct Opened<'a> {
    sys: &'a LoadedSystem,
    cfg: &'a TrainConfig,
    t_start: Instant,
    feeds: Vec<ReferenceFeed>,
    curve_path: PathBuf,
    rows: Vec<Row>,
    committed: BTreeMap<u64, u64>,
    /// Held until the training ends; the lock goes with the process, also when it is killed.
    lock: std::fs::File,
}

/// An opened training with its seeds' states, ready for the pool.
struct Run<'a> {
    sys: &'a LoadedSystem,
    t_start: Instant,
    curve_path: PathBuf,
    shared: Shared<'a>,
    states: Vec<Mutex<SeedState>>,
    _lock: &'a std::fs::File,
}

impl<'a> Opened<'a> {
    fn open(sys: &'a LoadedSystem, cfg: &'a TrainConfig) -> Result<Opened<'a>> {
        let t_start = Instant::now();
        if cfg.seeds.is_empty() {
            bail!("no seeds to train");
        }
        let feeds = cfg
            .cycle
            .split(',')
            .map(|c| ReferenceFeed::new(&reference::load_cycle(c.trim())?, STEP))
            .collect::<Result<Vec<_>>>()?;
        paths::output_dir(&cfg.out)?;
        // One training per folder at a time.
        let lock_path = cfg.out.join(".lock");
        let lock = std::fs::File::create(&lock_path)
            .map_err(|e| io_error(&lock_path, "cannot create the lock file", e))?;
        if lock.try_lock().is_err() {
            bail!(
                "{}: another hevsim train is running in this folder",
                cfg.out.display()
            );
        }
        check_manifest(&cfg.out, cfg)?;

        // Committed iterations of every seed, then the learning curve cut back to them.
        let curve_path = cfg.out.join("learning_curve.csv");
        let mut rows = curve::read(&curve_path)?;
        let mut committed: BTreeMap<u64, u64> = BTreeMap::new();
        for &s in cfg.seeds.iter().chain(rows.iter().map(|r| &r.seed)) {
            if let std::collections::btree_map::Entry::Vacant(e) = committed.entry(s) {
                e.insert(Checkpoint::new(&cfg.out, s).committed_iteration()?);
            }
        }
        let mut seen = std::collections::BTreeSet::new();
        rows.retain(|r| r.iteration <= committed[&r.seed] && seen.insert((r.seed, r.iteration)));
        rows.sort_by_key(|r| (r.seed, r.iteration));
        curve::rewrite(&curve_path, &rows)?;
        Ok(Opened {
            sys,
            cfg,
            t_start,
            feeds,
            curve_path,
            rows,
            committed,
            lock,
        })
    }

    fn run(&'a self, cancel: &'a AtomicBool, commit_every: Duration) -> Result<Run<'a>> {
        let cfg = self.cfg;
        let states: Vec<SeedState> = cfg
            .seeds
            .iter()
            .map(|&seed| {
                let last = self.rows.iter().rev().find(|r| r.seed == seed);
                let iteration = self.committed[&seed];
                if iteration > 0 && last.map(|r| r.iteration) != Some(iteration) {
                    eprintln!(
                        "hevsim train: warning: seed {seed}: learning_curve.csv lacks rows up to iteration \
                         {iteration} of {}; continuing without them",
                        Checkpoint::new(&cfg.out, seed).committed.display()
                    );
                }
                SeedState {
                    seed,
                    checkpoint: Checkpoint::new(&cfg.out, seed),
                    iteration,
                    greedy: last.and_then(|r| r.greedy),
                    updates: last.map_or(0, |r| r.updates),
                    r_tot: last.map_or(0.0, |r| r.greedy_return),
                    episodes: 0,
                    loop_seconds: 0.0,
                }
            })
            .collect();
        let total = cfg.iterations * cfg.seeds.len() as u64;
        let done: u64 = states.iter().map(|s| s.iteration.min(cfg.iterations)).sum();
        Ok(Run {
            sys: self.sys,
            t_start: self.t_start,
            curve_path: self.curve_path.clone(),
            shared: Shared {
                cfg,
                feeds: &self.feeds,
                curve: Mutex::new(CurveWriter::open(&self.curve_path)?),
                progress: Progress::new(total, done, cfg.quiet),
                commit_every,
                cancel,
            },
            states: states.into_iter().map(Mutex::new).collect(),
            _lock: &self.lock,
        })
    }
}

impl Run<'_> {
    /// The curve in (seed, iteration) order, the working files removed, DIR/summary.json written.
    fn finish(self) -> Result<TrainOutcome> {
        let cfg = self.shared.cfg;
        drop(self.shared);
        let mut rows = curve::read(&self.curve_path)?;
        rows.sort_by_key(|r| (r.seed, r.iteration));
        curve::rewrite(&self.curve_path, &rows)?;
        let _ = std::fs::remove_dir_all(cfg.out.join(checkpoint::WORK_DIR));
        let seeds: Vec<SeedResult> = self
            .states
            .into_iter()
            .map(|m| {
                let s = m.into_inner().unwrap_or_else(|p| p.into_inner());
                SeedResult {
                    seed: s.seed,
                    iterations: s.iteration,
                    updates: s.updates,
                    r_tot: s.r_tot,
                    greedy_mpg: s.greedy.map(|g| g.mpg),
                    greedy_fuel_g: s.greedy.map(|g| g.fuel_g),
                    greedy_soc_final: s.greedy.map(|g| g.soc_final),
                    greedy_battery_energy_j: s.greedy.map(|g| g.battery_energy_j),
                    greedy_trace_followed: s.greedy.and_then(|g| g.trace_followed),
                    episodes: s.episodes,
                    loop_seconds: s.loop_seconds,
                }
            })
            .collect();
        let outcome = TrainOutcome {
            cycle: cfg.cycle.clone(),
            warm_start: cfg.warm_start.clone(),
            iterations: cfg.iterations,
            episodes: seeds.iter().map(|s| s.episodes).sum(),
            loop_seconds: seeds.iter().map(|s| s.loop_seconds).sum(),
            seeds,
            wall_seconds: self.t_start.elapsed().as_secs_f64(),
        };
        crate::commands::write_json(&cfg.out.join("summary.json"), &outcome)?;
        Ok(outcome)
    }
}
