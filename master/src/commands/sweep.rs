//! `hevsim sweep FILE --out DIR`: every point of a sweep file (see [`crate::sweep::spec`]), locally or with
//! `--ray ADDRESS` on a Ray cluster, then DIR/results.csv and DIR/report.md. A rerun skips the finished points.

use std::path::PathBuf;

use clap::Args;

use super::SystemArgs;
use crate::bail;
use crate::error::{io_error, Result};
use crate::fmi::Fmu;
use crate::sweep::progress::Progress;
use crate::sweep::{local, point, ray, results, PointResult, Sweep};

#[derive(Debug, Clone, Args)]
pub struct SweepArgs {
    /// The sweep: a base and axes (TOML or JSON; see examples/sweep.toml)
    #[arg(value_name = "FILE.toml|FILE.json")]
    pub file: PathBuf,
    /// Output folder: one folder per point, results.csv, report.md, figures/. An existing one is resumed.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Run the points as tasks on the Ray cluster at ADDRESS (HOST:PORT, or auto for the one started on this
    /// machine) instead of on local threads
    #[arg(long, value_name = "ADDRESS")]
    pub ray: Option<String>,
    /// Points run at once locally [default: the available cores]
    #[arg(long)]
    pub jobs: Option<usize>,
    /// No progress output
    #[arg(long)]
    pub quiet: bool,
    /// Run only the point named NAME into DIR/NAME (what a Ray worker runs); writes no results.csv
    #[arg(long, hide = true, value_name = "NAME")]
    pub point: Option<String>,
    #[command(flatten)]
    pub system: SystemArgs,
}

/// What a sweep did.
#[derive(Debug, Clone)]
pub struct SweepOutcome {
    pub out: PathBuf,
    /// Every point, in sweep order.
    pub results: Vec<PointResult>,
    /// Points run by this invocation (the others were finished before).
    pub ran: usize,
}

/// Runs the sweep. The process works in the sweep file's folder (every path of the command is made absolute
/// first): the cycle files the sweep names are relative to that folder, and are handed to `hevsim train` and
/// `evaluate` exactly as the file writes them, so that the files a point writes (the training manifest names its
/// cycle) are the same on any machine that runs it, a Ray worker among them.
pub fn run(args: &SweepArgs) -> Result<SweepOutcome> {
    let mut args = args.clone();
    let spec = args.system.spec()?;
    let abs = |p: &std::path::Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let (plant_path, controller_path) = (abs(&spec.plant), abs(&spec.controller));
    args.system.plant = Some(plant_path.clone());
    args.system.controller = Some(controller_path.clone());
    args.system.system = args.system.system.as_deref().map(abs);
    args.out = abs(&args.out);
    let file = abs(&args.file);
    if let Some(dir) = file.parent() {
        std::env::set_current_dir(dir)
            .map_err(|e| io_error(dir, "cannot work in the sweep file's folder", e))?;
    }
    let sweep = Sweep::read(&file, &args.system.set)?;
    if sweep.points.is_empty() {
        bail!("{}: the sweep has no points", args.file.display());
    }
    let args = &args;
    if let Some(name) = &args.point {
        // A point sent by a sweep that checked the whole file before any work: its runs resolve every name again.
        crate::paths::output_dir(&args.out)?;
        let r = if point::finished(&args.out, name) {
            point::read(&args.out, name)?
        } else {
            point::run(&sweep, sweep.point(name)?, &args.system, &args.out)?
        };
        return Ok(SweepOutcome {
            out: args.out.clone(),
            results: vec![r],
            ran: 1,
        });
    }
    // Bad input stops here, before any work.
    let plant = Fmu::load(&plant_path)?;
    let controller = Fmu::load(&controller_path)?;
    sweep.validate(plant.description(), controller.description())?;
    drop((plant, controller));
    // The mapping and the first point's assignments, resolved as its runs will resolve them.
    let mut first = args.system.clone();
    first.set = sweep.points[0].settings.set.clone();
    crate::system::LoadedSystem::load(&first.spec()?)?;
    if let Some(address) = &args.ray {
        ray::check_address(address)?;
    }
    crate::paths::output_dir(&args.out)?;

    // One sweep per folder at a time.
    let lock_path = args.out.join(".lock");
    let lock = std::fs::File::create(&lock_path)
        .map_err(|e| io_error(&lock_path, "cannot create the lock file", e))?;
    if lock.try_lock().is_err() {
        bail!(
            "{}: another hevsim sweep is running in this folder",
            args.out.display()
        );
    }
    let pending: Vec<_> = sweep
        .points
        .iter()
        .filter(|p| !point::finished(&args.out, &p.name))
        .collect();
    let total = sweep.points.len() as u64;
    let progress = Progress::new(total, total - pending.len() as u64, args.quiet);
    if !pending.is_empty() {
        match &args.ray {
            Some(address) => ray::run(
                &sweep,
                &pending,
                &args.system,
                &args.out,
                address,
                &progress,
                args.quiet,
            )?,
            None => {
                let jobs = args
                    .jobs
                    .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
                local::run(&sweep, &pending, &args.system, &args.out, jobs, &progress)?
            }
        }
    }
    progress.finish();
    // Only when empty: a point that another sweep file left half-built there stays resumable.
    let _ = std::fs::remove_dir(args.out.join(point::PARTIAL));
    let results = sweep
        .points
        .iter()
        .map(|p| point::read(&args.out, &p.name))
        .collect::<Result<Vec<_>>>()?;
    results::write(&sweep, &results, &args.out)?;
    Ok(SweepOutcome {
        out: args.out.clone(),
        results,
        ran: pending.len(),
    })
}

/// The closing lines: how many points, the best one, where the files are.
pub fn describe(o: &SweepOutcome) -> String {
    let mut s = format!(
        "swept {} points ({} run now, {} finished before) into {}\n",
        o.results.len(),
        o.ran,
        o.results.len() - o.ran,
        o.out.display()
    );
    if let Some(&(r, m)) = results::ranked(&o.results).first() {
        let values: Vec<String> = r
            .point
            .values
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        s.push_str(&format!(
            "  best: {} ({}), {m:.2} mpg charge-balanced, mean over the evaluation cycles\n",
            r.point.name,
            if values.is_empty() {
                "the base".to_string()
            } else {
                values.join(", ")
            }
        ));
    }
    s.push_str(&format!(
        "  {}/results.csv, {}/report.md\n",
        o.out.display(),
        o.out.display()
    ));
    s
}
