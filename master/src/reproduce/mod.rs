//! `hevsim reproduce`: the paper's experiments end to end (Section IV), through the FMUs.
//!
//! 1. Training: cold, heuristic and ECMS warm starts, K seeds each, for every configuration of `--configs`:
//!    Q-learning's (`paper` = Table 2 literally; `learning` = the configuration that learns, see
//!    control/src/config.rs) on UDDS, and the `supervisor` strategy (control/src/supervisor.rs) trained on UDDS
//!    (`supervisor`) and on UDDS, HWFET and WLTC in turn (`supervisor-mix`).
//! 2. Evaluation with learning off: every trained table on UDDS, WLTC Class 3b and HWFET; ECMS, adaptive ECMS,
//!    predictive adaptive ECMS and the dynamic-programming bound on the same cycles (the DP's control sequence
//!    also replayed through the plant FMU).
//! 3. The report: DIR/report.md with the paper's tables beside ours and the targets stated as met or not
//!    (`hevsim_report::targets`), DIR/summary.json and DIR/targets.json with the same numbers, and the figures in
//!    DIR/figures/. This module runs the models and hands their plain results (`hevsim_report::results`) to the
//!    report crate, which computes the means, rankings and convergence and writes the text.
//!
//! Every economy is reported raw (fuel only), SOC-corrected (net battery energy charged at the stated
//! equivalence, `hevsim_optimal::economy`) and charge-balanced, with the final SOC beside it.

pub mod dp;
pub mod figures;

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::commands::{run_once_balanced, write_json, RunRequest, Summary, SystemArgs};
use crate::error::{io_error, Error, Result};
use crate::paths;
use crate::system::metrics::Metrics;
use crate::system::{ControllerSetup, LoadedSystem};
use crate::training::{self, curve, TrainConfig};
use clap::Args;
use hevsim_powertrain::powertrain::Powertrain;
use hevsim_report::learning_stats::RunSet;
use hevsim_report::results::{
    Baseline, DpResult, Economy, Results, Timings, Trained, CYCLES, WARM_STARTS,
};
use hevsim_report::{reproduce_report, targets};

/// The cycles of the mixed training: UDDS, HWFET and WLTC in turn.
pub const MIX: &str = "udds,hwfet,wltc";

/// How an entry of `--configs` is trained: the controller's strategy, its Q-learning configuration (none for the
/// supervisor) and the training cycles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Learner<'a> {
    pub strategy: &'static str,
    pub learning_config: Option<&'a str>,
    pub cycle: &'static str,
    /// At most this many iterations, whatever `--iterations` asks.
    pub max_iterations: Option<u64>,
}

/// The supervisor's sets train for at most this many iterations: its exploration ends at iteration 400
/// (`SupervisorConfig::epsilon_last_iteration`), and 600 greedy iterations after it show the economy settled; the
/// Q-learning configurations keep the paper's 5000, which they need.
pub const SUPERVISOR_ITERATIONS: u64 = 1000;

/// `supervisor` (trained on UDDS, as the paper) and `supervisor-mix` (UDDS, HWFET and WLTC in turn) are the
/// `supervisor` strategy; every other name is a Q-learning configuration trained on UDDS.
pub fn learner(config: &str) -> Learner<'_> {
    match config {
        "supervisor" => Learner {
            strategy: "supervisor",
            learning_config: None,
            cycle: "udds",
            max_iterations: Some(SUPERVISOR_ITERATIONS),
        },
        "supervisor-mix" => Learner {
            strategy: "supervisor",
            learning_config: None,
            cycle: MIX,
            max_iterations: Some(SUPERVISOR_ITERATIONS),
        },
        other => Learner {
            strategy: "qlearning",
            learning_config: Some(other),
            cycle: "udds",
            max_iterations: None,
        },
    }
}

#[derive(Debug, Clone, Args)]
pub struct ReproduceArgs {
    /// Learning iterations per training [default: 5000, or 200 with --quick]
    #[arg(long)]
    pub iterations: Option<u64>,
    /// Seeds per warm start [default: 5, or 2 with --quick]
    #[arg(long)]
    pub seeds: Option<u64>,
    /// Output folder
    #[arg(long, default_value = "out/reproduce")]
    pub out: PathBuf,
    /// A small setting for CI that exercises every step (200 iterations, 2 seeds)
    #[arg(long)]
    pub quick: bool,
    /// Learning configurations to train, comma-separated: Q-learning's (paper, learning), supervisor (trained on
    /// UDDS), supervisor-mix (trained on UDDS, HWFET and WLTC in turn)
    #[arg(
        long,
        default_value = "paper,learning,supervisor,supervisor-mix",
        value_delimiter = ','
    )]
    pub configs: Vec<String>,
    /// Worker threads of the training pool [default: the available cores]
    #[arg(long)]
    pub jobs: Option<usize>,
    /// SOC points of the dynamic-programming grid
    #[arg(long, default_value_t = 2001)]
    pub dp_soc_points: usize,
    #[command(flatten)]
    pub system: SystemArgs,
}

/// One run's economy from the metrics of a run through the FMUs (a run that cannot be rated did not follow the
/// trace).
pub fn economy_of(pt: &Powertrain, m: &Metrics) -> Economy {
    let q = m.drive_quality;
    Economy {
        trace_followed: Some(m.trace_followed()),
        long_excursions: q.map(|q| q.long_excursions),
        longest_excursion_s: q.map(|q| q.longest_excursion_s),
        ..Economy::from_fuel(
            pt,
            m.fuel_g,
            m.distance_m,
            m.soc_initial,
            m.soc_final,
            m.time_within_2mph,
        )
    }
}

fn system_with(args: &SystemArgs, config: &str) -> Result<LoadedSystem> {
    let mut a = args.clone();
    if let Some(c) = learner(config).learning_config {
        a.set.push(format!("controller.learning_config={c}"));
    }
    crate::commands::load_system(&a)
}

fn evaluate(
    sys: &LoadedSystem,
    setup: ControllerSetup,
    cycle: &str,
    out: &Path,
) -> Result<(Summary, Economy)> {
    let qtable = (!setup.qtable_path.is_empty()).then(|| PathBuf::from(&setup.qtable_path));
    let s = run_once_balanced(
        sys,
        &RunRequest {
            cycle,
            setup,
            qtable: qtable.as_deref(),
            out,
            learned_plant: None,
        },
        true,
    )?;
    let e = economy_of(&*sys.plant_model()?, &s.metrics).with_balance(s.charge_balanced.as_ref());
    Ok((s, e))
}

fn setup(
    strategy: &str,
    warm_start: &str,
    learning: &str,
    seed: u64,
    qtable: &Path,
) -> ControllerSetup {
    ControllerSetup {
        strategy: strategy.into(),
        warm_start: warm_start.into(),
        learning: learning.into(),
        seed: seed as i32,
        qtable_path: qtable.display().to_string(),
    }
}

pub fn run(args: &ReproduceArgs) -> Result<Results> {
    let t_all = Instant::now();
    let iterations = args
        .iterations
        .unwrap_or(if args.quick { 200 } else { 5000 });
    let k = args.seeds.unwrap_or(if args.quick { 2 } else { 5 });
    if iterations == 0 || k == 0 {
        return Err(Error::new("--iterations and --seeds must be at least 1"));
    }
    let seeds: Vec<u64> = (1..=k).collect();
    let out = &args.out;
    paths::output_dir(out)?;
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let mut timings = Timings::default();

    // 1-3 in one pool: every (configuration, warm start, seed) training is a job, and each seed's table is evaluated
    // on the evaluation cycles by the worker that trained it as soon as it is complete; the baselines and the DP
    // bound run alongside on their own thread. Nothing waits for anything it does not use, so both cores stay busy
    // until the last seed ends.
    let t = Instant::now();
    let systems = args
        .configs
        .iter()
        .map(|c| system_with(&args.system, c))
        .collect::<Result<Vec<_>>>()?;
    let baseline_sys = system_with(&args.system, "paper")?;
    let mut plans = Vec::new();
    // Longest jobs first, so that the pool ends with short ones: a configuration without Table 2's greedy run gets
    // the master's own greedy evaluations, about 12 % more episodes per seed.
    let mut order: Vec<usize> = (0..args.configs.len()).collect();
    order.sort_by_key(|&ci| args.configs[ci] == "paper");
    for ci in order {
        let config = &args.configs[ci];
        for ws in WARM_STARTS {
            plans.push((
                ci,
                TrainConfig {
                    strategy: learner(config).strategy.into(),
                    cycle: learner(config).cycle.into(),
                    warm_start: ws.into(),
                    iterations: learner(config)
                        .max_iterations
                        .map_or(iterations, |m| iterations.min(m)),
                    seeds: seeds.clone(),
                    jobs,
                    out: out.join("train").join(config).join(ws),
                    quiet: true,
                },
            ));
        }
    }
    eprintln!(
        "hevsim reproduce: training {} configurations x {} warm starts x {k} seeds, {iterations} iterations each, on \
         {jobs} threads",
        args.configs.len(),
        WARM_STARTS.len()
    );
    let evals: Vec<Vec<std::sync::Mutex<Vec<Economy>>>> = plans
        .iter()
        .map(|_| seeds.iter().map(|_| Default::default()).collect())
        .collect();
    let evaluate_seed = |r: usize, seed: u64| -> Result<()> {
        let (ci, cfg) = &plans[r];
        let config = &args.configs[*ci];
        let q = cfg.out.join(format!("qtable_seed{seed}.json"));
        let mut per_cycle = Vec::new();
        for (cycle, _) in CYCLES {
            let dir = out
                .join("eval")
                .join(config)
                .join(&cfg.warm_start)
                .join(format!("seed{seed}"))
                .join(cycle);
            let (_, e) = evaluate(
                &systems[*ci],
                setup(learner(config).strategy, &cfg.warm_start, "off", seed, &q),
                cycle,
                &dir,
            )?;
            per_cycle.push(e);
        }
        let i = seeds
            .iter()
            .position(|&s| s == seed)
            .expect("a seed of the plan");
        *evals[r][i].lock().unwrap_or_else(|p| p.into_inner()) = per_cycle;
        Ok(())
    };
    let side = || -> Result<(Vec<Baseline>, f64, Vec<DpResult>, f64)> {
        let t = Instant::now();
        let mut baselines = Vec::new();
        for strategy in ["ecms", "aecms", "pecms"] {
            let mut per_cycle = Vec::new();
            for (cycle, _) in CYCLES {
                let dir = out.join("eval").join(strategy).join(cycle);
                let (_, e) = evaluate(
                    &baseline_sys,
                    setup(strategy, "cold", "off", 1, Path::new("")),
                    cycle,
                    &dir,
                )?;
                per_cycle.push(e);
            }
            baselines.push(Baseline {
                name: strategy.into(),
                per_cycle,
            });
        }
        let t_baselines = t.elapsed().as_secs_f64();
        // The DP bound, and its replay through the plant FMU.
        let t = Instant::now();
        let mut dp = Vec::new();
        for (cycle, _) in CYCLES {
            dp.push(dp::dp_bound(
                &baseline_sys,
                cycle,
                args.dp_soc_points,
                &out.join("dp").join(cycle),
            )?);
        }
        Ok((baselines, t_baselines, dp, t.elapsed().as_secs_f64()))
    };
    let trainings: Vec<(&LoadedSystem, &TrainConfig)> =
        plans.iter().map(|(ci, cfg)| (&systems[*ci], cfg)).collect();
    let (outcomes, side) = std::thread::scope(|scope| {
        let side = scope.spawn(side);
        let outcomes = training::train_many(&trainings, jobs, &evaluate_seed);
        let side = side
            .join()
            .unwrap_or_else(|_| Err(Error::new("the baseline and DP thread panicked")));
        (outcomes, side)
    });
    let outcomes = outcomes?;
    let (baselines, t_baselines, dp, t_dp) = side?;
    timings.training = t.elapsed().as_secs_f64();
    timings.evaluation = t_baselines;
    timings.dp = t_dp;
    let mut trained = Vec::new();
    let mut plans_done: Vec<_> = plans.iter().zip(outcomes).zip(evals).collect();
    // Back to the order of --configs and WARM_STARTS for the report.
    plans_done.sort_by_key(|(((ci, cfg), _), _)| {
        (*ci, WARM_STARTS.iter().position(|w| *w == cfg.warm_start))
    });
    // The outcomes' counts and timings are not in the report: the learning curves are.
    for (((ci, cfg), _outcome), ev) in plans_done {
        let rows = curve::read(&cfg.out.join("learning_curve.csv"))?;
        trained.push(Trained {
            config: args.configs[*ci].clone(),
            strategy: cfg.strategy.clone(),
            warm_start: cfg.warm_start.clone(),
            iterations: cfg.iterations,
            dir: cfg.out.clone(),
            rows: rows.iter().map(curve::Row::report_row).collect(),
            eval: ev
                .into_iter()
                .map(|m| m.into_inner().unwrap_or_else(|p| p.into_inner()))
                .collect(),
        });
    }

    // 4. Figures and the report.
    let t = Instant::now();
    let mut results = Results {
        out: out.clone(),
        iterations,
        seeds: seeds.clone(),
        configs: args.configs.clone(),
        trained,
        baselines,
        plant: baseline_sys.plant_params().unwrap_or_default(),
        dp,
        seconds: timings,
    };
    let figs = figures::all(&results, &args.system, out)?;
    results.seconds.report = t.elapsed().as_secs_f64();
    results.seconds.total = t_all.elapsed().as_secs_f64();
    let sets = RunSet::new(&results);
    let md = out.join("report.md");
    std::fs::write(&md, reproduce_report::markdown(&results, &sets, &figs))
        .map_err(|e| io_error(&md, "cannot write", e))?;
    write_json(
        &out.join("targets.json"),
        &targets::targets(&results, &sets),
    )?;
    write_json(
        &out.join("summary.json"),
        &reproduce_report::summary_json(&results, &sets),
    )?;
    eprintln!(
        "hevsim reproduce: {} in {:.1} s (training and evaluation {:.1} s, alongside: baselines {:.1} s, DP {:.1} s; \
         report {:.1} s)",
        out.join("report.md").display(),
        results.seconds.total,
        results.seconds.training,
        results.seconds.evaluation,
        results.seconds.dp,
        results.seconds.report
    );
    Ok(results)
}
