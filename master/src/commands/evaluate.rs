//! `hevsim evaluate`: a learned Q table on any cycle, greedy, learning off (the table is never written), with the
//! settings the file records ([`super::table_settings`]), on the plant it records ([`super::plant_settings`]).

use std::path::PathBuf;

use clap::Args;

use super::plant_settings;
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
    pub file_plant: super::plant_settings::FilePlantArgs,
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
    let file_plant = recorded.plant.as_ref();
    let applied = plant_settings::apply(
        file_plant,
        &mut spec,
        &args.qtable,
        args.file_plant.ignore_file_plant,
    );
    let sys =
        load_spec(&spec).map_err(|e| plant_settings::load_context(e, applied, &args.qtable))?;
    let learned = plant_settings::compare(file_plant, &sys, &args.qtable, applied);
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
            learned_plant: Some(learned),
        },
        args.charge_balanced,
    )
}
