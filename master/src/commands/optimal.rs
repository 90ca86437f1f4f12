//! `hevsim optimal`: the dynamic-programming bound of a cycle (perfect knowledge of the cycle, backward-looking,
//! final SOC = initial SOC), and, as a reference, its decisions replayed through the plant FMU with the driver in
//! the loop (the engine torque of each step under `arbitration = hold`, the EM torque sequence open loop under
//! `follow`).

use std::path::PathBuf;

use clap::Args;
use serde::Serialize;

use super::{write_json, SystemArgs};
use crate::error::Result;
use crate::reproduce::dp::dp_bound;
use hevsim_report::results::DpResult;

#[derive(Debug, Clone, Args)]
pub struct OptimalArgs {
    /// Built-in cycle (udds, hwfet, wltc) or a CSV file (time_s,speed_mps)
    #[arg(long, default_value = "udds")]
    pub cycle: String,
    /// Output folder
    #[arg(long)]
    pub out: PathBuf,
    /// SOC points of the DP grid
    #[arg(long, default_value_t = 2001)]
    pub soc_points: usize,
    #[command(flatten)]
    pub system: SystemArgs,
}

#[derive(Debug, Clone, Serialize)]
pub struct OptimalSummary {
    #[serde(flatten)]
    pub result: DpResult,
}

pub fn run(args: &OptimalArgs) -> Result<OptimalSummary> {
    let sys = super::load_system(&args.system)?;
    let result = dp_bound(&sys, &args.cycle, args.soc_points, &args.out)?;
    let s = OptimalSummary { result };
    write_json(&args.out.join("summary.json"), &s)?;
    Ok(s)
}

pub fn describe(s: &OptimalSummary) -> String {
    let r = &s.result;
    format!(
        "DP bound on {}: {:.2} mpg corrected ({:.2} raw, SOC {:.3} -> {:.3}) on the model in {:.2} s; its decisions \
         replayed through the plant FMU (a reference): {:.2} mpg corrected ({:.2} raw, final SOC {:.3}, {:.2} % \
         within 2 mph)",
        r.cycle,
        r.model.corrected_mpg,
        r.model.mpg,
        r.model.soc_initial,
        r.model.soc_final,
        r.solve_seconds,
        r.replay.corrected_mpg,
        r.replay.mpg,
        r.replay.soc_final,
        100.0 * r.replay.time_within_2mph
    )
}
