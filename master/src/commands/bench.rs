//! `hevsim bench`: master overhead per step against the no-FMI floor and the peers (fmpy, libcosim, FASTSim 3), model
//! costs, training and reproduce wall times (see [`crate::bench`]).

use std::path::PathBuf;

use clap::Args;

use super::{load_system, write_json, SystemArgs};
use crate::bench::{self, BenchConfig, BenchReport};
use crate::error::Result;

#[derive(Debug, Clone, Args)]
pub struct BenchArgs {
    /// Measured episodes per case
    #[arg(long, default_value_t = 31)]
    pub runs: usize,
    /// Iterations of the training benchmark (1 seed, UDDS); 0 skips it
    #[arg(long, default_value_t = 5000)]
    pub train_iterations: u64,
    /// Measured episodes per peer (bench/peers.py: fmpy, fmpy in libcosim's order, libcosim, FASTSim 3)
    #[arg(long, default_value_t = 11)]
    pub peer_runs: usize,
    /// Skip the peer masters
    #[arg(long)]
    pub no_peers: bool,
    /// Skip timing `hevsim reproduce --quick`
    #[arg(long)]
    pub no_reproduce: bool,
    /// Time the full default `hevsim reproduce` instead of `--quick` (about 2 minutes on 2 cores), against its
    /// 2-minute target
    #[arg(long, conflicts_with = "no_reproduce")]
    pub full_reproduce: bool,
    /// Also write the figures as JSON
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    #[command(flatten)]
    pub system: SystemArgs,
}

pub fn run(args: &BenchArgs) -> Result<BenchReport> {
    let sys = load_system(&args.system)?;
    let report = bench::run(
        &sys,
        &BenchConfig {
            runs: args.runs,
            train_iterations: args.train_iterations,
            peers: !args.no_peers,
            peer_runs: args.peer_runs,
            reproduce: match (args.no_reproduce, args.full_reproduce) {
                (true, _) => bench::ReproduceTiming::Off,
                (false, false) => bench::ReproduceTiming::Quick,
                (false, true) => bench::ReproduceTiming::Full,
            },
        },
    )?;
    if let Some(p) = &args.json {
        write_json(p, &report)?;
    }
    Ok(report)
}
