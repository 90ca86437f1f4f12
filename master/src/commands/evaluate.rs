//! `hevsim evaluate`: a learned Q table on any cycle, greedy, learning off (the table is never written), with the
//! settings the file records ([`super::table_settings`]).

use std::path::PathBuf;

use clap::Args;

use super::table_settings::TableSettings;
use super::{load_spec, run_once_balanced, RunRequest, Summary, SystemArgs};
use crate::bail;
use crate::error::Result;
use crate::system::ControllerSetup;

#[derive(Debug, Clone, Args)]
pub struct EvaluateArgs {
    /// The Q table or supervisor file (e.g. DIR/qtable_seed1.json of `hevsim train`); its strategy, learning
    /// configuration, warm start and seed come from the file (a --set that contradicts it is an error)
    #[arg(long, value_name = "FILE.json")]
    pub qtable: PathBuf,
    /// Drive cycle: udds, hwfet, wltc (= wltc_class3b), or a time_s,speed_mps CSV file
    #[arg(long, default_value = "udds")]
    pub cycle: String,
    /// Output folder (timeseries.csv, summary.json)
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Also the charge-balanced economy (SAE J1711 regression over initial SOCs 0.57/0.6/0.63, or repeats until
    /// charge-sustaining), added to summary.json as `charge_balanced`
    #[arg(long)]
    pub charge_balanced: bool,
    #[command(flatten)]
    pub system: SystemArgs,
}

pub fn run(args: &EvaluateArgs) -> Result<Summary> {
    if !args.qtable.is_file() {
        bail!("{}: no such Q-table file", args.qtable.display());
    }
    let recorded = TableSettings::read(&args.qtable)?;
    let mut spec = args.system.spec()?;
    recorded.merge_into(&mut spec.controller_params, &args.qtable)?;
    let sys = load_spec(&spec)?;
    run_once_balanced(
        &sys,
        &RunRequest {
            cycle: &args.cycle,
            setup: ControllerSetup {
                strategy: recorded.strategy.into(),
                warm_start: recorded.warm_start.clone(),
                learning: "off".into(),
                seed: recorded.seed,
                qtable_path: args.qtable.display().to_string(),
            },
            qtable: Some(&args.qtable),
            out: &args.out,
        },
        args.charge_balanced,
    )
}
