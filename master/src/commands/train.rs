//! `hevsim train`: the paper's learning loop, K seeds in parallel, resumable.

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;

use super::{load_system, SystemArgs};
use crate::bail;
use crate::error::Result;
use crate::training::{self, TrainConfig, TrainOutcome};

#[derive(Debug, Clone, Args)]
pub struct TrainArgs {
    /// Drive cycle: udds, hwfet, wltc (= wltc_class3b), or a time_s,speed_mps CSV file; several, comma-separated,
    /// train on each in turn (the learning curve's greedy runs use the first)
    #[arg(long, default_value = "udds")]
    pub cycle: String,
    /// The learning strategy: qlearning (tabular Q-learning, --learning-config) or supervisor (adaptive ECMS with
    /// a learned EM margin)
    #[arg(long, default_value = "qlearning", value_parser = super::strategy_names(true))]
    pub strategy: String,
    /// Q-table initialisation and first iteration
    #[arg(long, default_value = "cold", value_parser = ["cold", "ecms", "heuristic"])]
    pub warm_start: String,
    /// Completed iterations per seed to reach (a resumed training continues up to it)
    #[arg(long, default_value_t = 5000)]
    pub iterations: u64,
    /// Number of seeds (seeds first-seed .. first-seed + K - 1)
    #[arg(long, default_value_t = 5)]
    pub seeds: u64,
    /// First seed
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// Named learning configuration of the controller: paper (Table 2 literally) or learning
    #[arg(long, default_value = "paper")]
    pub learning_config: String,
    /// Parallel threads [default: the available cores]
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Output folder: learning_curve.csv, qtable_seed{k}.json, summary.json. An existing one is resumed.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// No progress output
    #[arg(long)]
    pub quiet: bool,
    /// Wall time between commits of completed iterations [ms] (default 1000). A flag rather than an environment
    /// variable so that the setting shows in the command line it applies to, is checked by the parser, and is not
    /// inherited by other processes. Hidden: it exists for the crash tests, which need commits sooner than their
    /// kills; the results do not depend on it, and a user gains nothing by changing it (a shorter interval pays the
    /// commit's fsyncs more often, a longer one loses more work to a kill).
    #[arg(long, hide = true, value_name = "MS")]
    pub commit_every_ms: Option<u64>,
    #[command(flatten)]
    pub system: SystemArgs,
}

pub fn run(args: &TrainArgs) -> Result<TrainOutcome> {
    if args.seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    let mut system = args.system.clone();
    system.set.insert(
        0,
        format!("controller.learning_config={}", args.learning_config),
    );
    let sys = load_system(&system)?;
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let commit_every = args
        .commit_every_ms
        .map_or(training::checkpoint::COMMIT_EVERY, Duration::from_millis);
    training::train_committing_every(
        &sys,
        &TrainConfig {
            strategy: args.strategy.clone(),
            cycle: args.cycle.clone(),
            warm_start: args.warm_start.clone(),
            iterations: args.iterations,
            seeds: (args.first_seed..args.first_seed + args.seeds).collect(),
            jobs,
            out: args.out.clone(),
            quiet: args.quiet,
        },
        commit_every,
    )
}

/// The closing report: per seed and the mean over seeds.
pub fn describe(o: &TrainOutcome) -> String {
    let mut s = format!(
        "trained {} iterations on {} ({} warm start), {} episodes in {:.1} s\n",
        o.iterations, o.cycle, o.warm_start, o.episodes, o.wall_seconds
    );
    for r in &o.seeds {
        s.push_str(&format!(
            "  seed {}: iteration {}, {} updates, R_tot {:.3}, greedy {}\n",
            r.seed,
            r.iterations,
            r.updates,
            r.r_tot,
            match (r.greedy_mpg, r.greedy_soc_final) {
                (Some(m), Some(soc)) => format!(
                    "{m:.2} mpg, final SOC {soc:.4}, {}",
                    match r.greedy_trace_followed {
                        Some(true) => "trace followed",
                        Some(false) => "TRACE NOT FOLLOWED",
                        None => "trace not known",
                    }
                ),
                _ => "-".into(),
            }
        ));
    }
    // The mean compares economies: a seed whose greedy run did not follow the trace is left out of it.
    let mpg: Vec<f64> = o
        .seeds
        .iter()
        .filter(|r| r.greedy_trace_followed != Some(false))
        .filter_map(|r| r.greedy_mpg)
        .collect();
    let excluded = o
        .seeds
        .iter()
        .filter(|r| r.greedy_trace_followed == Some(false))
        .count();
    if mpg.len() > 1 {
        let n = mpg.len() as f64;
        let mean = mpg.iter().sum::<f64>() / n;
        let sd = (mpg.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        s.push_str(&format!(
            "  greedy mpg over seeds: {mean:.2} +- {sd:.2} (sd){}\n",
            if excluded > 0 {
                format!(", {excluded} seed(s) whose greedy run did not follow the trace excluded")
            } else {
                String::new()
            }
        ));
    } else if excluded > 0 {
        s.push_str(&format!(
            "  no mean over seeds: {excluded} seed(s) whose greedy run did not follow the trace excluded\n"
        ));
    }
    s
}
