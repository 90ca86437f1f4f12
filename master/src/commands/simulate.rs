//! `hevsim simulate`: one run (learning off, or one training episode on the warm start's table) of a plant and the
//! controller on a cycle.

use std::path::PathBuf;

use clap::Args;

use super::{load_spec, plant_settings, run_once_balanced, RunRequest, Summary, SystemArgs};
use crate::bail;
use crate::error::Result;
use crate::system::ControllerSetup;

#[derive(Debug, Clone, Args)]
pub struct SimulateArgs {
    /// Drive cycle: udds, hwfet, wltc (= wltc_class3b), or a time_s,speed_mps CSV file
    #[arg(long, default_value = "udds")]
    pub cycle: String,
    /// Supervisory strategy: qlearning, ecms, aecms, pecms or supervisor
    #[arg(long, default_value = "qlearning", value_parser = super::strategy_names(false))]
    pub strategy: String,
    /// Q table to drive greedily (qlearning); without it, the warm start's initial table
    #[arg(long, value_name = "FILE.json")]
    pub qtable: Option<PathBuf>,
    /// Initial table when no --qtable is given (qlearning)
    #[arg(long, default_value = "cold", value_parser = ["cold", "ecms", "heuristic"])]
    pub warm_start: String,
    /// Learning during the run: off, or train (the episode a training's first iteration runs on the table, as
    /// the controller's start values ask: an exploration run on the warm start's table, not saved; not with
    /// --qtable)
    #[arg(long, default_value = "off", value_parser = ["off", "train"])]
    pub learning: String,
    /// Output folder (timeseries.csv, summary.json)
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Also the charge-balanced economy (SAE J1711 regression over initial SOCs 0.57/0.6/0.63, or repeats until
    /// charge-sustaining), added to summary.json as `charge_balanced`
    #[arg(long)]
    pub charge_balanced: bool,
    /// (with --qtable)
    #[command(flatten)]
    pub file_plant: super::plant_settings::FilePlantArgs,
    #[command(flatten)]
    pub system: SystemArgs,
}

pub fn run(args: &SimulateArgs) -> Result<Summary> {
    if let Some(q) = &args.qtable {
        let learners = super::learning_strategies();
        if !learners.contains(&args.strategy.as_str()) {
            bail!(
                "--qtable is for a strategy that learns ({}), not {}",
                learners.join(", "),
                args.strategy
            );
        }
        if !q.is_file() {
            bail!("{}: no such Q-table file", q.display());
        }
    }
    if args.learning == "train" && args.qtable.is_some() {
        bail!("--learning train runs on the warm start's table and saves nothing: it takes no --qtable");
    }
    let mut spec = args.system.spec()?;
    let mut learned = None;
    let sys = match &args.qtable {
        Some(q) => {
            let file_plant = plant_settings::recorded_plant(q)?;
            let ignore = args.file_plant.ignore_file_plant;
            let applied = plant_settings::apply(file_plant.as_ref(), &mut spec, q, ignore);
            let sys = load_spec(&spec).map_err(|e| plant_settings::load_context(e, applied, q))?;
            learned = Some(plant_settings::compare(
                file_plant.as_ref(),
                &sys,
                q,
                applied,
            ));
            sys
        }
        None => load_spec(&spec)?,
    };
    run_once_balanced(
        &sys,
        &RunRequest {
            cycle: &args.cycle,
            setup: ControllerSetup {
                strategy: args.strategy.clone(),
                warm_start: args.warm_start.clone(),
                learning: args.learning.clone(),
                seed: 1,
                qtable_path: args
                    .qtable
                    .as_ref()
                    .map(|p| p.display().to_string())
                    .unwrap_or_default(),
            },
            qtable: args.qtable.as_deref(),
            out: &args.out,
            learned_plant: learned,
        },
        args.charge_balanced,
    )
}
