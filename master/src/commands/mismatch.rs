//! `hevsim mismatch`: the mismatch suite (`hevsim_optimal::mismatch`): every controller keeps the nominal
//! vehicle as its model and drives plants it does not describe; DIR/report.md and DIR/summary.json.

use std::fmt::Write as _;
use std::path::PathBuf;

use clap::Args;
use hevsim_control::WarmStart;
use hevsim_optimal::charge_balance::BalancePlan;
use hevsim_optimal::dp::DpOptions;
use hevsim_optimal::mismatch::{builtin_variants, run_suite, SuiteOptions, SuiteResults, Variant};
use hevsim_report::stats;

use super::write_json;
use crate::error::{Error, Result};
use crate::system::reference::load_cycle;

#[derive(Debug, Clone, Args)]
pub struct MismatchArgs {
    /// Output folder
    #[arg(long)]
    pub out: PathBuf,
    /// Cycles to evaluate on (built-in names or CSV files), comma-separated
    #[arg(long, default_value = "udds,wltc,hwfet", value_delimiter = ',')]
    pub cycles: Vec<String>,
    /// The cycle the supervisor trains on
    #[arg(long, default_value = "udds")]
    pub train_cycle: String,
    /// Training iterations of each supervisor run
    #[arg(long, default_value_t = 10)]
    pub iterations: usize,
    /// Seeds of each start
    #[arg(long, default_value_t = 10)]
    pub seeds: u64,
    /// Starts of the supervisor's margin table, comma-separated (cold, ecms, heuristic)
    #[arg(long, default_value = "cold,ecms,heuristic", value_delimiter = ',')]
    pub starts: Vec<String>,
    /// Only these variants (names from the report), comma-separated; default: all
    #[arg(long, value_delimiter = ',')]
    pub variants: Vec<String>,
    /// A further variant: the nominal plant with the component maps of a folder, NAME=DIR (repeatable)
    #[arg(long = "maps-variant")]
    pub maps_variants: Vec<String>,
    /// SOC points of the DP grid
    #[arg(long, default_value_t = 2001)]
    pub soc_points: usize,
}

fn variants(args: &MismatchArgs) -> Result<Vec<Variant>> {
    let mut all = builtin_variants();
    for spec in &args.maps_variants {
        let (name, dir) = spec
            .split_once('=')
            .ok_or_else(|| Error::new(format!("--maps-variant {spec:?}: expected NAME=DIR")))?;
        all.push(
            Variant::with_maps(
                name,
                &format!("the nominal plant with the component maps of {dir}"),
                dir.as_ref(),
            )
            .map_err(Error::new)?,
        );
    }
    if args.variants.is_empty() {
        return Ok(all);
    }
    for n in &args.variants {
        if !all.iter().any(|v| &v.name == n) {
            return Err(Error::new(format!(
                "--variants: no variant named {n:?} (there are {})",
                all.iter()
                    .map(|v| v.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    }
    all.retain(|v| args.variants.contains(&v.name));
    Ok(all)
}

pub fn run(args: &MismatchArgs) -> Result<SuiteResults> {
    let variants = variants(args)?;
    let starts = args
        .starts
        .iter()
        .map(|s| {
            s.parse::<WarmStart>()
                .map_err(|_| Error::new(format!("--starts: {s:?} is not cold, ecms or heuristic")))
        })
        .collect::<Result<Vec<_>>>()?;
    if args.iterations == 0 || args.seeds == 0 {
        return Err(Error::new("--iterations and --seeds must be at least 1"));
    }
    let opts = SuiteOptions {
        cycles: args
            .cycles
            .iter()
            .map(|c| load_cycle(c))
            .collect::<Result<Vec<_>>>()?,
        train_cycle: load_cycle(&args.train_cycle)?,
        iterations: args.iterations,
        seeds: (1..=args.seeds).collect(),
        starts,
        dp: DpOptions {
            soc_points: args.soc_points,
            ..DpOptions::default()
        },
        plan: BalancePlan::default(),
        work_dir: args.out.join("supervisor_files"),
    };
    let started = std::time::Instant::now();
    let results =
        run_suite(&variants, &opts, |v| eprintln!("mismatch: {v}")).map_err(Error::new)?;
    let md = report(&results, &opts, started.elapsed().as_secs_f64());
    std::fs::create_dir_all(&args.out)
        .map_err(|e| Error::new(format!("{}: {e}", args.out.display())))?;
    std::fs::write(args.out.join("report.md"), md)
        .map_err(|e| Error::new(format!("{}: {e}", args.out.join("report.md").display())))?;
    write_json(&args.out.join("summary.json"), &results)?;
    Ok(results)
}

/// A balanced figure's cell: mpg, or why there is none, with its validity marks.
fn cell(b: &hevsim_optimal::charge_balance::ChargeBalanced, bound: f64) -> String {
    match b.mpg {
        Some(m) if b.trace_followed => format!("{m:.2} ({:.1} %)", 100.0 * m / bound),
        Some(m) => format!("{m:.2} NOT followed"),
        None => "none (not charge-sustaining)".to_string(),
    }
}

fn mean(xs: &[f64]) -> Option<f64> {
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
}

/// The report: the figures per variant and cycle, the targets, the convergence of each start.
pub fn report(r: &SuiteResults, opts: &SuiteOptions, seconds: f64) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Controllers on plants their model does not describe\n\n\
         Every controller keeps the nominal vehicle as its model; the plant is the variant. Figures: charge-balanced \
         mpg (SAE J1711 regression or repeats until charge-sustaining), with the percentage of that plant's DP bound \
         (its own parameters and maps); `NOT followed`: a run the figure is made of left the trace (left out of \
         every mean); `none`: not charge-sustaining. The supervisor trained {} iterations on {} from each start \
         and {} seeds, then ran with learning off; its column is the mean over the seeds of the ECMS start whose \
         figures are valid. {:.0} s in all.\n",
        opts.iterations,
        opts.train_cycle.name,
        opts.seeds.len(),
        seconds
    );
    let _ = writeln!(s, "## Variants\n\n| variant | what changed |\n|---|---|");
    for (n, g) in &r.variants {
        let _ = writeln!(s, "| {n} | {g} |");
    }
    let _ = writeln!(
        s,
        "\n## Economy\n\n| variant | cycle | DP bound | adaptive ECMS, nominal model | adaptive ECMS, true model | \
         predictive adaptive ECMS, nominal | supervisor (ECMS start), nominal | supervisor / true-model aECMS |\n\
         |---|---|---|---|---|---|---|---|"
    );
    let mut worst_true: Option<(f64, String)> = None;
    let mut worst_bound: Option<(f64, String)> = None;
    let mut nominal_vs_pecms = Vec::new();
    for b in &r.bounds {
        let row = |c: &str| {
            r.rows
                .iter()
                .find(|x| x.variant == b.variant && x.cycle == b.cycle && x.controller == c)
        };
        let sup: Vec<f64> = r
            .rows
            .iter()
            .filter(|x| {
                x.variant == b.variant
                    && x.cycle == b.cycle
                    && x.controller == "supervisor"
                    && x.start.as_deref() == Some("ecms")
                    && x.balanced.trace_followed
            })
            .filter_map(|x| x.balanced.mpg)
            .collect();
        let sup_mean = mean(&sup);
        let truth = row("aecms-true-model").and_then(|x| x.balanced.mpg);
        let ratio = match (sup_mean, truth) {
            (Some(a), Some(t)) => {
                let q = 100.0 * a / t;
                let label = format!("{} {}", b.variant, b.cycle);
                if worst_true.as_ref().is_none_or(|w| q < w.0) {
                    worst_true = Some((q, label.clone()));
                }
                let qb = 100.0 * a / b.mpg;
                if worst_bound.as_ref().is_none_or(|w| qb < w.0) {
                    worst_bound = Some((qb, label));
                }
                format!("{q:.1} %")
            }
            _ => "-".to_string(),
        };
        if b.variant == "nominal" {
            if let (Some(a), Some(p)) = (sup_mean, row("pecms").and_then(|x| x.balanced.mpg)) {
                nominal_vs_pecms.push((b.cycle.clone(), a, p));
            }
        }
        let c = |name: &str| row(name).map_or("-".to_string(), |x| cell(&x.balanced, b.mpg));
        let _ = writeln!(
            s,
            "| {} | {} | {:.2} | {} | {} | {} | {} | {ratio} |",
            b.variant,
            b.cycle,
            b.mpg,
            c("aecms"),
            c("aecms-true-model"),
            c("pecms"),
            sup_mean.map_or("-".to_string(), |m| format!(
                "{m:.2} ({:.1} %, {} of {} seeds valid)",
                100.0 * m / b.mpg,
                sup.len(),
                opts.seeds.len()
            )),
        );
    }
    let _ = writeln!(s, "\n## Targets\n");
    if let Some((q, at)) = &worst_true {
        let _ = writeln!(
            s,
            "- The supervisor at 99 % or more of adaptive ECMS given the true model on every variant and cycle: \
             {} (lowest {q:.2} %, {at}).",
            if *q >= 99.0 { "met" } else { "not met" }
        );
    }
    if let Some((q, at)) = &worst_bound {
        let _ = writeln!(
            s,
            "- The supervisor at 97 % or more of that plant's DP bound: {} (lowest {q:.2} %, {at}).",
            if *q >= 97.0 { "met" } else { "not met" }
        );
    }
    for (cycle, a, p) in &nominal_vs_pecms {
        let _ = writeln!(
            s,
            "- Nominal plant, {cycle}: supervisor {a:.3} against predictive adaptive ECMS {p:.3}: {}.",
            if a >= p { "at or above (met)" } else { "below (not met)" }
        );
    }
    let _ = writeln!(
        s,
        "\n## Learning time\n\nIterations until the greedy 0.30-corrected economy on {} stays at or above 99 % of \
         the run's own final value (mean and range over the seeds; `never`: a seed whose curve did not settle, \
         or whose greedy run left the trace at the end). Cold: the margin table starts empty; ECMS: it starts from \
         the model's prices; heuristic: from the paper's heuristic. The supervisor's model correction starts neutral \
         in every start. Reduction: (cold − start) / cold of the means.\n\n\
         | variant | start | iterations to 99 % | range | reduction against cold |\n|---|---|---|---|---|",
        opts.train_cycle.name
    );
    for (variant, _) in &r.variants {
        let to_99 = |start: &str| -> Vec<Option<usize>> {
            r.curves
                .iter()
                .filter(|c| &c.variant == variant && c.start == start)
                .map(|c| {
                    let valid = c.trace_followed.last() == Some(&true);
                    let last = *c.corrected_mpg.last()?;
                    valid
                        .then(|| stats::iterations_to_reach(&c.corrected_mpg, last, 0.99))
                        .flatten()
                })
                .collect()
        };
        // A start's mean is defined only when every seed converged.
        let mean_of = |its: &[Option<usize>]| -> Option<f64> {
            let ok: Vec<f64> = its.iter().flatten().map(|&i| i as f64).collect();
            if ok.len() == its.len() {
                mean(&ok)
            } else {
                None
            }
        };
        let cold_mean = mean_of(&to_99("cold"));
        for start in opts.starts.iter().map(|s| s.as_str()) {
            let its = to_99(start);
            let ok: Vec<f64> = its.iter().flatten().map(|&i| i as f64).collect();
            let m = mean_of(&its);
            let range = match (
                ok.iter().cloned().reduce(f64::min),
                ok.iter().cloned().reduce(f64::max),
            ) {
                (Some(a), Some(b)) => format!("{a:.0}-{b:.0}"),
                _ => "-".to_string(),
            };
            let reduction = match (cold_mean, m) {
                (Some(c), Some(w)) if start != "cold" && c > 0.0 => {
                    format!("{:.0} %", 100.0 * (c - w) / c)
                }
                _ => "-".to_string(),
            };
            let _ = writeln!(
                s,
                "| {variant} | {start} | {} | {range} | {reduction} |",
                m.map_or(
                    format!("never ({} of {} seeds)", its.len() - ok.len(), its.len()),
                    |x| format!("{x:.1}")
                ),
            );
        }
    }
    s
}

pub fn describe(r: &SuiteResults) -> String {
    format!(
        "mismatch suite: {} variants, {} figures, {} learning curves",
        r.variants.len(),
        r.rows.len(),
        r.curves.len()
    )
}
