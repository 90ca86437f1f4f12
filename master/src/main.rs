//! The `hevsim` command line. Kept thin: flags are parsed here, everything else lives in the library.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use hevsim::commands::{
    self, bench, evaluate, export_ssp, mismatch, optimal, run_fmu, simulate, sweep, train,
};
use hevsim::reproduce;

/// Fixed-step (1 s) co-simulation of a plant FMU and the hevsim controller FMU on a drive cycle.
#[derive(Parser)]
#[command(name = "hevsim", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// One run (learning off): DIR/timeseries.csv and DIR/summary.json
    Simulate(simulate::SimulateArgs),
    /// The paper's learning loop: DIR/learning_curve.csv and DIR/qtable_seed{k}.json; resumes an existing DIR
    Train(train::TrainArgs),
    /// A learned Q table on a cycle, learning off: DIR/timeseries.csv and DIR/summary.json
    Evaluate(evaluate::EvaluateArgs),
    /// The dynamic-programming bound on a cycle, replayed through the plant FMU: DIR/dp_controls.csv, DIR/summary.json
    Optimal(optimal::OptimalArgs),
    /// Controllers on plants their model does not describe (no FMI): DIR/report.md, DIR/summary.json
    Mismatch(mismatch::MismatchArgs),
    /// The paper's experiments end to end: DIR/report.md, DIR/summary.json, DIR/figures/
    Reproduce(reproduce::ReproduceArgs),
    /// Trainings and evaluations over settings x seeds x cycles, locally or on a Ray cluster: DIR/results.csv
    Sweep(sweep::SweepArgs),
    /// Master overhead per step against a no-FMI floor, and the wall time of a training
    Bench(bench::BenchArgs),
    /// The system as an SSP archive (SystemStructure.ssd, the FMUs, the parameter set) for other SSP tools
    ExportSsp(export_ssp::ExportSspArgs),
    /// One FMU alone, its inputs from a CSV file (the FMI cross-check's procedure): OUT.csv with its outputs
    RunFmu(run_fmu::RunFmuArgs),
    /// Print an FMU's model description summary
    Inspect {
        /// The .fmu file
        fmu: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Simulate(a) => simulate::run(a).map(|s| println!("{}", commands::describe(&s))),
        Command::Evaluate(a) => evaluate::run(a).map(|s| println!("{}", commands::describe(&s))),
        Command::Train(a) => train::run(a).map(|o| print!("{}", train::describe(&o))),
        Command::Optimal(a) => optimal::run(a).map(|s| println!("{}", optimal::describe(&s))),
        Command::Sweep(a) => sweep::run(a).map(|o| {
            if a.point.is_none() {
                print!("{}", sweep::describe(&o))
            }
        }),
        Command::Mismatch(a) => mismatch::run(a).map(|r| println!("{}", mismatch::describe(&r))),
        Command::Reproduce(a) => reproduce::run(a).map(|_| ()),
        Command::Bench(a) => bench::run(a).map(|r| print!("{}", hevsim::bench::table(&r))),
        Command::ExportSsp(a) => export_ssp::run(a).map(|p| println!("{}", p.display())),
        Command::RunFmu(a) => run_fmu::run(a).map(|n| println!("{} steps: {}", n, a.out.display())),
        Command::Inspect { fmu } => hevsim::Fmu::load(fmu)
            .map(|f| print!("{}", f.description().summary()))
            .map_err(hevsim::Error::from),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hevsim: error: {e}");
            ExitCode::FAILURE
        }
    }
}
