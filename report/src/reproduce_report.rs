//! The text of `hevsim reproduce`'s DIR/report.md and the contents of its DIR/summary.json, from the results the
//! caller ran and the figures it wrote; the caller writes the files.

use std::fmt::Write as _;

use serde::Serialize;

use crate::cells::{decimal2_cell, iteration_cell, iterations_cell, mean_sd_cell};
use crate::comparison::{
    self, baseline_label, eval_stats, trace_cell, trace_cell_of, trained_label, ValidMean,
};
use crate::learning_stats::{self, RunSet, SetStats};
use crate::paper;
use crate::qtable_figures::q_table_facts;
use crate::results::{
    cycle_label, Baseline, DpResult, Economy, Results, Timings, CYCLES, WARM_STARTS,
};
use crate::{targets, Figure, Table};
use hevsim_optimal::charge_balance::Method;

/// A mean over seeds, with how many seeds it leaves out for not following the trace.
fn pm_valid(v: &ValidMean) -> String {
    let m = mean_sd_cell(v.pair());
    if v.excluded == 0 {
        m
    } else {
        format!("{m} ({} of {} excluded)", v.excluded, v.excluded + v.runs)
    }
}

/// A mean of balanced figures over seeds, with how many seeds it leaves out (no valid balanced figure).
fn pm_valid_balanced(v: &ValidMean) -> String {
    let m = mean_sd_cell(v.pair());
    if v.excluded == 0 {
        m
    } else {
        format!(
            "{m} ({} of {} without a valid figure)",
            v.excluded,
            v.excluded + v.runs
        )
    }
}

/// `[regression]`, `[repeats]` or `[none]`: how a run's balanced figure was obtained.
fn method_tag(e: &Economy) -> &'static str {
    match e.balance_method {
        Some(Method::J1711Regression) => "[J1711 regression]",
        Some(Method::RepeatUntilSustaining) => "[repeats]",
        Some(Method::BackToBack) => "[back-to-back]",
        Some(Method::None) => "[none]",
        None => "[not evaluated]",
    }
}

/// One run's balanced figure with its method and validity.
fn balanced_cell(e: &Economy) -> String {
    match e.balance_method {
        Some(Method::None) => "none: not charge-sustaining after the repeats".into(),
        None => "not evaluated".into(),
        Some(_) if !e.balanced_trace_followed => {
            format!(
                "{} {} — a run NOT followed",
                decimal2_cell(e.balanced_mpg),
                method_tag(e)
            )
        }
        Some(_) => format!("{} {}", decimal2_cell(e.balanced_mpg), method_tag(e)),
    }
}

/// The balanced figure over seeds: the mean over the valid ones and the methods used.
fn balanced_of(runs: &[Economy]) -> String {
    let v = ValidMean::balanced(runs);
    let mut methods: Vec<&str> = runs.iter().map(method_tag).collect();
    methods.sort_unstable();
    methods.dedup();
    format!("{} {}", pm_valid_balanced(&v), methods.join(" "))
}

/// ` (`c`: N)` for every configuration whose sets trained for fewer iterations than the run's, else nothing.
fn fewer_iterations(r: &Results) -> String {
    let mut fewer: Vec<String> = Vec::new();
    for t in &r.trained {
        let item = format!("`{}`: {}", t.config, t.iterations);
        if t.iterations < r.iterations && !fewer.contains(&item) {
            fewer.push(item);
        }
    }
    if fewer.is_empty() {
        String::new()
    } else {
        format!(" ({})", fewer.join(", "))
    }
}

/// The report's Markdown: every table, the targets, the diagnosis, the reading and the list of `figs`.
pub fn markdown(r: &Results, sets: &RunSet, figs: &[Figure]) -> String {
    let mut md = String::new();
    let k = r.seeds.len();
    let _ = writeln!(
        md,
        "# hevsim reproduce: warm-start Q-learning for a parallel HEV (Xu et al.)\n"
    );
    let _ = writeln!(
        md,
        "{} learning iterations on UDDS per run{}, {k} seeds (1..{k}) per warm start, learning configurations: {}. \
         Every figure is `mean ± standard deviation over seeds`. Plant: torque arbitration `{}` (inside a 1 s step \
         {}), EM no-load loss `{}`, split `{}`. Economy: **balanced** = charge-balanced mpg, the figure controllers \
         are ranked on (`hevsim_optimal::charge_balance`: SAE J1711's regression of fuel against the net battery \
         energy change over runs from SOC 0.57 / 0.6 / 0.63, or back-to-back repeats of the cycle with the SOC \
         carried over until one is charge-sustaining; the method is named beside the figure); **raw** = fuel only; \
         **corrected** = the net battery energy (chemical, from the SOC change) charged as fuel at an engine \
         efficiency of 0.30 (`hevsim_optimal::economy`), which over-credits runs that charge and flatters runs that \
         drain; SOC starts at 0.6. Our component maps are public substitutes for the paper's \
         (data/maps/SOURCES.md), so absolute values differ from the paper's.\n",
        r.iterations,
        fewer_iterations(r),
        r.configs.join(", "),
        r.plant.arbitration.as_str(),
        match r.plant.arbitration {
            hevsim_powertrain::params::Arbitration::Hold => {
                "the supervisor's command at the step start fixes the engine, the EM follows the driver"
            }
            hevsim_powertrain::params::Arbitration::Follow => {
                "the EM command is held and the engine follows the driver, as in the paper's Simulink model"
            }
        },
        r.plant.em_no_load_loss.as_str(),
        r.plant.split.as_str(),
    );
    let _ = writeln!(
        md,
        "Run time: {:.1} s in all on {} cores: training and evaluating the tables {:.1} s, with the baselines ({:.1} s) \
         and the DP bound ({:.1} s) alongside; figures {:.1} s.\n",
        r.seconds.total,
        std::thread::available_parallelism().map_or(1, |n| n.get()),
        r.seconds.training,
        r.seconds.evaluation,
        r.seconds.dp,
        r.seconds.report,
    );

    let invalid = comparison::invalid_counts(r);
    let (bad, all) = invalid
        .iter()
        .fold((0, 0), |(b, a), c| (b + c.not_followed, a + c.runs));
    let _ = writeln!(
        md,
        "**Trace validity.** A run counts only if the car followed the drive cycle's speed trace: no excursion of 2 s \
         or more outside the band of 40 CFR 86.115(c) (2 mph above the highest and below the lowest trace speed \
         within 1 s), checked at every 1 s communication point. A run that did not is marked `NOT followed` in every \
         table and left out of every mean, best and ranking that compares controllers (means say how many seeds they \
         leave out); greedy evaluations of the learning curves that did not are left out of the curves, their \
         smoothing and the convergence measure. Evaluation runs that did not follow the trace: **{bad} of {all}** \
         (per controller and cycle: [Trace validity](#trace-validity)).\n"
    );

    // Table 3 and convergence.
    let _ = writeln!(md, "## Fuel economy during learning (paper Table 3)\n");
    let _ = writeln!(
        md,
        "Iteration 1 is the greedy run after the first iteration; the end is iteration {}{}. *Iterations to converge*: \
         the first iteration from which the greedy policy's corrected mpg, smoothed by a trailing mean over {} \
         iterations, stays at or above 99 % of the cold start's smoothed final value of the same configuration \
         (the paper's measure, computed the same way for every start), and, in brackets, of the run's own smoothed \
         final value. `not reached` if it never stays there.\n",
        r.iterations,
        fewer_iterations(r),
        learning_stats::smoothing_window(r.iterations as usize)
    );
    for config in &r.configs {
        let _ = writeln!(md, "### Configuration `{config}`\n");
        let mut t = Table::new(&[
            "start",
            "iteration 1 raw",
            "iteration 1 corrected",
            "end raw",
            "end corrected",
            "end SOC",
            "paper: iteration 1 → 5000",
            "updates per seed",
            "iterations to converge (per seed)",
            "mean",
            "trace",
        ]);
        for (ws, p1, p2) in paper::TABLE3 {
            let Some(s) = sets.get(config, ws) else {
                continue;
            };
            t.row(&[
                ws.to_string(),
                mean_sd_cell(s.first_raw),
                mean_sd_cell(s.first_corrected),
                mean_sd_cell(s.final_raw),
                mean_sd_cell(s.final_corrected),
                format!("{:.3} ± {:.3}", s.final_soc.0, s.final_soc.1),
                format!("{p1} → {p2} mpg"),
                s.updates
                    .iter()
                    .map(u64::to_string)
                    .collect::<Vec<_>>()
                    .join(", "),
                format!(
                    "{} ({})",
                    iterations_cell(&s.to_99_of_cold),
                    iterations_cell(&s.to_99_of_own)
                ),
                format!(
                    "{} ({})",
                    iteration_cell(s.mean_to_99_of_cold()),
                    iteration_cell(s.mean_to_99_of_own())
                ),
                if s.invalid_greedy_rows == 0 {
                    "followed".to_string()
                } else {
                    format!(
                        "NOT followed in {} iterations (all seeds; excluded); end: {} of {} seeds excluded",
                        s.invalid_greedy_rows,
                        s.final_invalid,
                        s.updates.len()
                    )
                },
            ]);
        }
        md.push_str(&t.markdown());
        let reduction = |ws: &str| -> String {
            let (Some(c), Some(w)) = (sets.get(config, "cold"), sets.get(config, ws)) else {
                return "–".into();
            };
            match learning_stats::reduction_against_cold(c, w) {
                Some(x) => format!("{:.1} %", 100.0 * x),
                None => "not defined (a start never converged)".into(),
            }
        };
        let _ = writeln!(
            md,
            "\nReduction of the iterations to converge against the cold start: ECMS start {}, heuristic start {} \
             (paper: {} → {} iterations, 68.8 % fewer with ECMS).\n",
            reduction("ecms"),
            reduction("heuristic"),
            paper::ITER_COLD,
            paper::ITER_ECMS
        );
    }

    // Table 4.
    let _ = writeln!(
        md,
        "## ECMS against the trained controller (paper Table 4)\n"
    );
    let _ = writeln!(
        md,
        "The UDDS-trained tables with learning off on UDDS and on two cycles they never saw. ECMS: fixed factors \
         S = 3 (eq. 26) on a 1 N.m grid over −100..250 N.m plus the engine-off torque.\n"
    );
    let mut t = Table::new(&[
        "cycle",
        "controller",
        "balanced mpg",
        "raw mpg",
        "corrected mpg",
        "final SOC",
        "paper (ECMS / Q)",
        "trace",
    ]);
    let ecms = r.baselines.iter().find(|b| b.name == "ecms");
    for (i, (cycle, label)) in CYCLES.iter().enumerate() {
        let pap = paper::TABLE4
            .iter()
            .find(|p| p.0 == *cycle)
            .map_or("–".into(), |p| format!("{} / {}", p.1, p.2));
        if let Some(b) = ecms {
            let e = &b.per_cycle[i];
            t.row(&[
                label.to_string(),
                "ECMS".into(),
                balanced_cell(e),
                decimal2_cell(e.mpg),
                decimal2_cell(e.corrected_mpg),
                format!("{:.3}", e.soc_final),
                pap.clone(),
                trace_cell(e).to_string(),
            ]);
        }
        for tr in &r.trained {
            let st = eval_stats(tr, i);
            t.row(&[
                label.to_string(),
                trained_label(tr),
                balanced_of(&st.runs),
                pm_valid(&st.raw),
                pm_valid(&st.corrected),
                if st.soc.runs == 0 {
                    "–".into()
                } else {
                    format!("{:.3} ± {:.3}", st.soc.mean, st.soc.sd)
                },
                String::new(),
                trace_cell_of(&st.runs),
            ]);
        }
    }
    md.push_str(&t.markdown());

    // Comparison with the optimum.
    let _ = writeln!(
        md,
        "\n## Against the optimum: DP, adaptive ECMS, ECMS and Q-learning\n"
    );
    let _ = writeln!(
        md,
        "Charge-balanced mpg and its percentage of the dynamic-programming **bound** (the DP minimises corrected fuel \
         on the quasi-static model with the cycle's speed followed exactly and final SOC = initial SOC ± 0.005, so \
         its corrected figure is a charge-balanced one). *DP decisions replayed*: a **reference**, not a bound: {} \
         with the driver in the loop; it knows the whole cycle, and a causal controller may come close to it or pass \
         it (the plant's driver does not drive the DP's exact speed profile). Its figure is 0.30-corrected (its final \
         SOC is given below). Adaptive ECMS: `s = clamp(3.2 + 20 (0.6 − SOC), 1, 6)`.\n",
        match r.plant.arbitration {
            hevsim_powertrain::params::Arbitration::Hold => {
                "the DP's engine torque of each step given to the plant FMU (the EM command that leaves the engine \
                 that torque at the driver's demand at the step start)"
            }
            hevsim_powertrain::params::Arbitration::Follow => {
                "the DP's EM torque sequence fed open-loop to the plant FMU"
            }
        }
    );
    let mut t = Table::new(&["strategy", "UDDS", "WLTC Class 3b", "HWFET"]);
    let dp_of = |i: usize| r.dp.get(i).map_or(f64::NAN, |d| d.model.corrected_mpg);
    let cell = |v: f64, i: usize| format!("{} ({:.1} %)", decimal2_cell(v), 100.0 * v / dp_of(i));
    // A run off the trace, or without a valid balanced figure, is shown, marked, and not set against the bound.
    let run_cell = |e: &Economy, i: usize| {
        if e.invalid() {
            format!("{} — NOT followed", decimal2_cell(e.balanced_mpg))
        } else if e.rankable_balanced_mpg().is_finite() {
            format!("{} {}", cell(e.balanced_mpg, i), method_tag(e))
        } else {
            format!("– ({})", balanced_cell(e))
        }
    };
    t.row(&[
        "DP (quasi-static model): the bound".to_string(),
        cell(dp_of(0), 0),
        cell(dp_of(1), 1),
        cell(dp_of(2), 2),
    ]);
    let replay: Vec<String> = (0..3)
        .map(|i| {
            r.dp.get(i).map_or("–".into(), |d| {
                if d.replay.invalid() {
                    format!("{} — NOT followed", decimal2_cell(d.replay.corrected_mpg))
                } else {
                    format!("{} corrected", cell(d.replay.corrected_mpg, i))
                }
            })
        })
        .collect();
    t.row(&[
        "DP decisions replayed through the plant FMU: a reference".to_string(),
        replay[0].clone(),
        replay[1].clone(),
        replay[2].clone(),
    ]);
    for b in &r.baselines {
        let name = baseline_label(&b.name);
        let cells: Vec<String> = (0..3).map(|i| run_cell(&b.per_cycle[i], i)).collect();
        t.row(&[
            name.to_string(),
            cells[0].clone(),
            cells[1].clone(),
            cells[2].clone(),
        ]);
    }
    for tr in &r.trained {
        let cells: Vec<String> = (0..3)
            .map(|i| {
                let c = ValidMean::balanced(&eval_stats(tr, i).runs);
                let v = cell(c.mean, i);
                if c.excluded == 0 {
                    v
                } else if c.runs == 0 {
                    format!("no valid balanced figure in {} seeds", c.excluded)
                } else {
                    format!(
                        "{v}, {} of {} seeds excluded",
                        c.excluded,
                        c.excluded + c.runs
                    )
                }
            })
            .collect();
        t.row(&[
            format!("{} (mean)", trained_label(tr)),
            cells[0].clone(),
            cells[1].clone(),
            cells[2].clone(),
        ]);
    }
    md.push_str(&t.markdown());
    let _ = writeln!(
        md,
        "\nFinal SOC of the DP decisions replayed: {}. Seeds are excluded when their run did not follow the trace, \
         or their charge balance found no charge-sustaining figure or used a run that did not follow the trace.\n",
        r.dp.iter()
            .map(|d| format!("{} {:.3}", cycle_label(&d.cycle), d.replay.soc_final))
            .collect::<Vec<_>>()
            .join(", ")
    );

    md.push_str(&targets::markdown(r, &targets::targets(r, sets)));
    // Trace validity and the ranking.
    let _ = writeln!(md, "## Trace validity\n");
    let _ = writeln!(
        md,
        "Runs per controller and cycle that did not follow the drive cycle's trace (an excursion of 2 s or more \
         outside 2 mph of 40 CFR 86.115(c)); the SAE J2951 ratings of every run are in its `eval/.../summary.json` \
         (`drive_quality`).\n"
    );
    let mut t = Table::new(&[
        "controller",
        "cycle",
        "runs",
        "not followed",
        "longest excursion among them",
        "trace",
    ]);
    for c in &invalid {
        t.row(&[
            c.controller.clone(),
            cycle_label(&c.cycle).to_string(),
            c.runs.to_string(),
            c.not_followed.to_string(),
            if c.not_followed > 0 {
                format!("{:.0} s", c.longest_excursion_s)
            } else {
                "–".into()
            },
            if c.not_followed == 0 {
                "followed".into()
            } else {
                "NOT followed".into()
            },
        ]);
    }
    md.push_str(&t.markdown());
    let _ = writeln!(
        md,
        "\n### Ranking on charge-balanced economy (valid runs only)\n\nThe causal controllers; the DP and its replay \
         know the cycle and are not ranked. A run counts when it followed the trace and its charge-balanced figure \
         exists and is made of runs that followed the trace.\n"
    );
    let mut t = Table::new(&[
        "cycle",
        "rank",
        "controller",
        "balanced mpg",
        "corrected mpg",
    ]);
    for (i, (_, label)) in CYCLES.iter().enumerate() {
        let ranking = comparison::rank(comparison::candidates(r, i));
        for (k, c) in ranking.ranked.iter().enumerate() {
            t.row(&[
                label.to_string(),
                (k + 1).to_string(),
                c.name.clone(),
                pm_valid_balanced(&c.balanced_mpg),
                pm_valid(&c.corrected_mpg),
            ]);
        }
        for c in &ranking.excluded {
            t.row(&[
                label.to_string(),
                "not ranked".into(),
                c.name.clone(),
                format!(
                    "no valid run ({} of {} runs excluded)",
                    c.balanced_mpg.excluded,
                    c.balanced_mpg.excluded + c.balanced_mpg.runs
                ),
                pm_valid(&c.corrected_mpg),
            ]);
        }
    }
    md.push_str(&t.markdown());
    md.push('\n');

    // Diagnosis.
    let _ = writeln!(md, "## What the learning does: diagnosis\n");
    let mut t = Table::new(&[
        "configuration",
        "start",
        "updates / iterations",
        "exploration return − R_tot: min / median / max",
        "runs that beat R_tot",
        "max |Q| at init → end (seed 1)",
        "greedy actions changed (seed 1, of 25+ states)",
    ]);
    for s in &sets.sets {
        let tr = r
            .trained
            .iter()
            .find(|t| t.config == s.config && t.warm_start == s.warm_start);
        let init = tr.map(|_| {
            r.out
                .join("init")
                .join(&s.config)
                .join(&s.warm_start)
                .join("qtable_seed1.json")
        });
        let fin = tr.map(|t| t.dir.join("qtable_seed1.json"));
        let (qi, qf) = (
            init.as_deref().and_then(q_table_facts),
            fin.as_deref().and_then(q_table_facts),
        );
        let (qmax, changed) = match (&qi, &qf) {
            (Some(a), Some(b)) => (
                format!("{:.3} → {:.3}", a.0, b.0),
                a.1.iter()
                    .zip(&b.1)
                    .filter(|(x, y)| x != y)
                    .count()
                    .to_string(),
            ),
            _ => ("–".into(), "–".into()),
        };
        t.row(&[
            s.config.clone(),
            s.warm_start.clone(),
            format!(
                "{} / {}",
                s.updates.iter().sum::<u64>(),
                r.iterations * s.updates.len() as u64
            ),
            format!("{:.4} / {:.4} / {:.4}", s.gap_min, s.gap_median, s.gap_max),
            format!("{} of {}", s.gap_positive, s.gap_count),
            qmax,
            changed,
        ]);
    }
    md.push_str(&t.markdown());
    md.push_str(&reading(r, sets));

    // Figures.
    let _ = writeln!(md, "\n## Figures\n");
    for f in figs {
        let _ = writeln!(md, "- [{}]({})", f.caption, f.file);
    }
    md
}

/// A short reading of the numbers, written from the numbers.
fn reading(r: &Results, sets: &RunSet) -> String {
    let mut s = String::from("\n## Reading\n\n");
    if let Some(p) = r.configs.iter().find(|c| c.as_str() == "paper") {
        let ups: Vec<String> = WARM_STARTS
            .iter()
            .filter_map(|ws| {
                sets.get(p, ws)
                    .map(|x| format!("{ws} {}", x.updates.iter().sum::<u64>()))
            })
            .collect();
        let _ = writeln!(
            s,
            "- **Table 2 taken literally** (`paper`): accepted experiences over all seeds: {}, out of {} iterations \
             per start. The exploration runs' return almost never beats R_tot (see the gap column): the plant is \
             deterministic and ε-greedy only perturbs the greedy episode, so the experience evaluation rejects it, \
             and with γ = 1 and rewards near +1 the values grow on self-transitions without changing the greedy \
             policy. The paper's Table 3 improvements cannot come from this rule on a deterministic plant.",
            ups.join(", "),
            r.iterations
        );
    }
    if let Some(l) = r.configs.iter().find(|c| c.as_str() == "learning") {
        let ecms = r.baselines.iter().find(|b| b.name == "ecms");
        let get = |ws: &str| sets.get(l, ws);
        if let (Some(c), Some(e), Some(h), Some(b)) =
            (get("cold"), get("ecms"), get("heuristic"), ecms)
        {
            let tr = |ws: &str| {
                r.trained
                    .iter()
                    .find(|t| &t.config == l && t.warm_start == ws)
            };
            // Means over the seeds that followed the trace; a target against a baseline run that did not follow
            // it is not met (there is nothing valid to compare with).
            let best = tr("ecms")
                .map(|t| {
                    (0..3)
                        .map(|i| ValidMean::balanced(&eval_stats(t, i).runs).mean)
                        .collect::<Vec<_>>()
                })
                .unwrap_or_default();
            let base = |i: usize| b.per_cycle[i].rankable_balanced_mpg();
            let target = |i: usize, tol: f64| {
                base(i).is_finite() && best.get(i).is_some_and(|v| *v >= base(i) * (1.0 - tol))
            };
            let yes = |b: bool| if b { "met" } else { "**not met**" };
            let third = match (e.mean_to_99_of_own(), c.mean_to_99_of_own()) {
                (Some(a), Some(b)) => a <= b / 3.0,
                _ => false,
            };
            let _ = writeln!(
                s,
                "- **Configuration `learning`** against the targets (ECMS start, learning off, charge-balanced mpg): \
                 UDDS ≥ ECMS: {} ({} vs {}); WLTC within 3 % of ECMS: {} ({} vs {}); HWFET within 3 %: {} ({} vs {}); ECMS start \
                 reaches 99 % of its final in ≤ 1/3 of the cold start's iterations: {} ({} vs {}); economy over the \
                 first 100 iterations higher with both warm starts than cold: {} (cold {}, heuristic {}, ECMS {}).",
                yes(target(0, 0.0)),
                decimal2_cell(best.first().copied().unwrap_or(f64::NAN)),
                decimal2_cell(base(0)),
                yes(target(1, 0.03)),
                decimal2_cell(best.get(1).copied().unwrap_or(f64::NAN)),
                decimal2_cell(base(1)),
                yes(target(2, 0.03)),
                decimal2_cell(best.get(2).copied().unwrap_or(f64::NAN)),
                decimal2_cell(base(2)),
                yes(third),
                iteration_cell(e.mean_to_99_of_own()),
                iteration_cell(c.mean_to_99_of_own()),
                yes(h.early_corrected.0 > c.early_corrected.0 && e.early_corrected.0 > c.early_corrected.0),
                decimal2_cell(c.early_corrected.0),
                decimal2_cell(h.early_corrected.0),
                decimal2_cell(e.early_corrected.0),
            );
        }
    }
    // The testbed's own targets: every run on the trace, the adaptive baselines near the bound.
    let invalid = comparison::invalid_counts(r);
    let off: usize = invalid.iter().map(|c| c.not_followed).sum();
    let all: usize = invalid.iter().map(|c| c.runs).sum();
    let mut near = Vec::new();
    for b in r.baselines.iter().filter(|b| b.name != "ecms") {
        for (i, (_, label)) in CYCLES.iter().enumerate() {
            let v = b.per_cycle[i].rankable_balanced_mpg();
            let dp = r.dp.get(i).map_or(f64::NAN, |d| d.model.corrected_mpg);
            let ok = v.is_finite() && v >= 0.96 * dp;
            near.push(format!(
                "{} {label} {} ({:.1} % of {})",
                baseline_label(&b.name),
                if ok { "met" } else { "**not met**" },
                100.0 * v / dp,
                decimal2_cell(dp)
            ));
        }
    }
    let _ = writeln!(
        s,
        "- **Validity targets**: every controller and seed on the trace on all three cycles: {} ({off} of {all} runs \
         did not follow it); adaptive baselines within 4 % of the DP bound on the charge-balanced figure: {}. ECMS \
         with the paper's fixed S = 3 is reported as it comes: its factor is below this vehicle's charge-neutral \
         one, so it drains the battery, and its balanced figure is what it burns once the pack is at its limit.",
        if off == 0 { "met" } else { "**not met**" },
        near.join("; ")
    );
    let _ = writeln!(
        s,
        "- **Raw, corrected and balanced economy**: compare the columns and the final SOC. A run whose final SOC is \
         far below 0.6 has a raw mpg that overstates it; the 0.30-corrected figure charges the energy taken from \
         the battery at an assumed efficiency; the balanced figure assumes none and is the one to compare."
    );
    s
}

#[derive(Serialize)]
struct Summary<'a> {
    iterations: u64,
    seeds: &'a [u64],
    configs: &'a [String],
    sets: &'a [SetStats],
    /// Every run's economy carries `trace_followed`; this counts the runs that did not follow the trace.
    trace_validity: Vec<comparison::InvalidCount>,
    /// Per cycle, the controllers ranked over the runs that followed the trace.
    ranking: Vec<(String, comparison::Ranking)>,
    evaluation: Vec<EvalRow>,
    baselines: &'a [Baseline],
    dp: &'a [DpResult],
    seconds: &'a Timings,
}

#[derive(Serialize)]
struct EvalRow {
    config: String,
    warm_start: String,
    cycle: String,
    per_seed: Vec<Economy>,
}

/// What DIR/summary.json holds: the same numbers as the report.
pub fn summary_json<'a>(r: &'a Results, sets: &'a RunSet) -> impl Serialize + 'a {
    let mut evaluation = Vec::new();
    for tr in &r.trained {
        for (i, (cycle, _)) in CYCLES.iter().enumerate() {
            evaluation.push(EvalRow {
                config: tr.config.clone(),
                warm_start: tr.warm_start.clone(),
                cycle: cycle.to_string(),
                per_seed: tr.eval.iter().map(|c| c[i]).collect(),
            });
        }
    }
    Summary {
        iterations: r.iterations,
        seeds: &r.seeds,
        configs: &r.configs,
        sets: &sets.sets,
        trace_validity: comparison::invalid_counts(r),
        ranking: CYCLES
            .iter()
            .enumerate()
            .map(|(i, (c, _))| {
                (
                    c.to_string(),
                    comparison::rank(comparison::candidates(r, i)),
                )
            })
            .collect(),
        evaluation,
        baselines: &r.baselines,
        dp: &r.dp,
        seconds: &r.seconds,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results::{CurveRow, GreedyRun, Trained};
    use crate::test_data::run;
    use hevsim_powertrain::params::PlantParams;
    use std::path::PathBuf;

    fn trained(warm_start: &str, eval: Vec<Vec<Economy>>) -> Trained {
        let rows = (0..10)
            .flat_map(|i| {
                [1, 2].map(|seed| CurveRow {
                    seed,
                    exploration_return: 0.0,
                    greedy_return: 0.0,
                    greedy: Some(GreedyRun {
                        fuel_g: 400.0,
                        distance_m: 12000.0,
                        soc_final: 0.6,
                        trace_followed: Some(true),
                    }),
                    updates: i,
                })
            })
            .collect();
        Trained {
            config: "learning".into(),
            strategy: "qlearning".into(),
            warm_start: warm_start.into(),
            iterations: 10,
            dir: PathBuf::from("no-such-folder"),
            rows,
            eval,
        }
    }

    fn results() -> Results {
        let seeds = |wltc_followed: bool| {
            vec![
                vec![run(50.0, true), run(40.0, true), run(45.0, true)],
                vec![run(52.0, true), run(60.0, wltc_followed), run(45.0, true)],
            ]
        };
        Results {
            out: PathBuf::from("no-such-folder"),
            iterations: 10,
            seeds: vec![1, 2],
            configs: vec!["learning".into()],
            trained: vec![trained("cold", seeds(true)), trained("ecms", seeds(false))],
            baselines: vec![Baseline {
                name: "ecms".into(),
                per_cycle: vec![run(48.0, true), run(41.0, true), run(44.0, true)],
            }],
            plant: PlantParams::default(),
            dp: vec![],
            seconds: Timings::default(),
        }
    }

    #[test]
    fn the_report_counts_and_marks_the_runs_off_the_trace_and_ranks_the_others() {
        let r = results();
        let sets = RunSet::new(&r);
        let figs = [Figure {
            caption: "a figure".into(),
            file: "figures/a.svg".into(),
        }];
        let md = markdown(&r, &sets, &figs);
        // Per cycle: the ECMS run and two sets of two seeds; the ECMS start's second seed left the trace on WLTC.
        assert!(
            md.contains("Evaluation runs that did not follow the trace: **1 of 15**"),
            "{md}"
        );
        assert!(md.contains(
            "| WLTC Class 3b | Q-learning `learning`, ecms start | 40.00 ± 0.00 (1 of 2 without a valid figure) [J1711 regression] |"
        ), "{md}");
        assert!(md.contains("NOT followed by 1 of 2 (excluded from the means)"));
        // On WLTC the cold start's mean (50) ranks above ECMS (41), and the ECMS start's valid seed (40) below it: its other seed
        // is out of the mean, not ranked on.
        assert!(md
            .contains("| WLTC Class 3b | 1 | Q-learning `learning`, cold start | 50.00 ± 14.14 |"));
        assert!(md.contains("| WLTC Class 3b | 3 | Q-learning `learning`, ecms start | 40.00 ± 0.00 (1 of 2 without a valid figure) | 40.00 ± 0.00 (1 of 2 excluded) |"));
        for section in [
            "## Targets",
            "## Trace validity",
            "## Reading",
            "## Figures",
        ] {
            assert!(md.contains(section), "no {section}");
        }
        assert!(md.contains("- [a figure](figures/a.svg)"));
        // No initial or final table on disk: the diagnosis says so rather than inventing values.
        assert!(
            md.contains(
                "| learning | ecms | 18 / 20 | 0.0000 / 0.0000 / 0.0000 | 0 of 18 | – | – |"
            ),
            "{md}"
        );
    }

    #[test]
    fn the_summary_holds_the_same_counts_and_rankings() {
        let r = results();
        let sets = RunSet::new(&r);
        let v = serde_json::to_value(summary_json(&r, &sets)).unwrap();
        let validity = v["trace_validity"].as_array().unwrap();
        assert_eq!(validity.len(), 9, "three controllers on three cycles");
        let off: u64 = validity
            .iter()
            .map(|c| c["not_followed"].as_u64().unwrap())
            .sum();
        assert_eq!(off, 1);
        let wltc = &v["ranking"][1];
        assert_eq!(wltc[0], "wltc");
        let names: Vec<&str> = wltc[1]["ranked"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["name"].as_str().unwrap())
            .collect();
        assert_eq!(
            names,
            [
                "Q-learning `learning`, cold start",
                "ECMS",
                "Q-learning `learning`, ecms start"
            ]
        );
        // Every seed's evaluation of every set on every cycle.
        assert_eq!(v["evaluation"].as_array().unwrap().len(), 6);
        assert_eq!(v["sets"].as_array().unwrap().len(), 2);
    }
}
