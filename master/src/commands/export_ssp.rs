//! `hevsim export-ssp OUT.ssp`: the system (the FMUs, their connections, the `--set` parameters and the cycle's
//! times) as an SSP 1.0 archive that other SSP tools run and `--system OUT.ssp` reads back.

use std::path::PathBuf;

use clap::Args;

use super::{load_spec, SystemArgs};
use crate::error::Result;
use crate::system::reference::{self, ReferenceFeed};
use crate::system::{ssp_archive, STEP};

#[derive(Debug, Clone, Args)]
pub struct ExportSspArgs {
    /// The archive to write
    #[arg(value_name = "OUT.ssp")]
    pub out: PathBuf,
    /// Drive cycle whose start and end times become the default experiment
    #[arg(long, default_value = "udds")]
    pub cycle: String,
    #[command(flatten)]
    pub system: SystemArgs,
}

pub fn run(args: &ExportSspArgs) -> Result<PathBuf> {
    let spec = args.system.spec()?;
    ssp_archive::sources(&spec)?;
    let sys = load_spec(&spec)?;
    let feed = ReferenceFeed::new(&reference::load_cycle(&args.cycle)?, STEP)?;
    ssp_archive::write(&args.out, &spec, &sys, feed.t0, feed.end_time())?;
    Ok(args.out.clone())
}
