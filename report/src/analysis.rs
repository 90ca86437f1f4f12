//! The numbers of the report: means over the runs that followed the trace, rankings, per-seed curves and
//! convergence, the paper's tables and the diagnosis of the learning.

use serde::Serialize;

use crate::results::{model, CurveRow, Economy, Results, Trained, CYCLES};
use crate::stats;
use hevsim_powertrain::powertrain::Powertrain;

/// The cell of a "trace" column for one run.
pub fn trace_cell(e: &Economy) -> &'static str {
    match e.trace_followed {
        Some(true) => "followed",
        Some(false) => "NOT followed",
        None => "not known",
    }
}

/// Mean and standard deviation over the runs that did not fail the trace, and how many were left out.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ValidMean {
    pub mean: f64,
    pub sd: f64,
    /// Runs in the mean.
    pub runs: usize,
    /// Runs left out because they did not follow the trace.
    pub excluded: usize,
}

impl ValidMean {
    /// Mean of the runs' charge-balanced mpg over the runs whose figure is valid (a figure exists and every run it
    /// is made of followed the trace); `excluded` counts the others.
    pub fn balanced(runs: &[Economy]) -> ValidMean {
        let xs: Vec<f64> = runs
            .iter()
            .map(Economy::rankable_balanced_mpg)
            .filter(|x| x.is_finite())
            .collect();
        ValidMean::over(&xs, runs.len())
    }

    pub fn of(runs: &[Economy], f: impl Fn(&Economy) -> f64) -> ValidMean {
        let xs: Vec<f64> = runs.iter().filter(|e| !e.invalid()).map(f).collect();
        ValidMean::over(&xs, runs.len())
    }

    /// The mean of the `xs` kept out of `all` runs.
    fn over(xs: &[f64], all: usize) -> ValidMean {
        let (mean, sd) = mean_sd(xs);
        ValidMean {
            mean,
            sd,
            runs: xs.len(),
            excluded: all - xs.len(),
        }
    }

    pub fn pair(&self) -> (f64, f64) {
        (self.mean, self.sd)
    }
}

/// The cell of a "trace" column for several runs (seeds): `followed`, or how many did not.
pub fn trace_cell_of(runs: &[Economy]) -> String {
    let bad = runs.iter().filter(|e| e.invalid()).count();
    let unknown = runs.iter().filter(|e| e.trace_followed.is_none()).count();
    match (bad, unknown) {
        (0, 0) => "followed".into(),
        (0, u) => format!("not known for {u} of {}", runs.len()),
        (b, _) => format!(
            "NOT followed by {b} of {} (excluded from the means)",
            runs.len()
        ),
    }
}

/// A controller on one cycle, as the ranking sees it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Candidate {
    pub name: String,
    /// Mean charge-balanced mpg over its runs whose balanced figure is valid ([`ValidMean::balanced`]): what it
    /// is ranked on.
    pub balanced_mpg: ValidMean,
    /// Mean 0.30-corrected mpg over its runs that followed the trace (shown, not ranked on).
    pub corrected_mpg: ValidMean,
}

impl Candidate {
    pub fn of(name: &str, runs: &[Economy]) -> Candidate {
        Candidate {
            name: name.into(),
            balanced_mpg: ValidMean::balanced(runs),
            corrected_mpg: ValidMean::of(runs, |e| e.corrected_mpg),
        }
    }
}

/// Controllers ranked on charge-balanced economy, best first, over the runs whose balanced figure is valid only; a
/// controller with no such run is not ranked (`excluded`). Ties keep the input order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Ranking {
    pub ranked: Vec<Candidate>,
    pub excluded: Vec<Candidate>,
}

pub fn rank(candidates: Vec<Candidate>) -> Ranking {
    let (mut ranked, excluded): (Vec<_>, Vec<_>) = candidates
        .into_iter()
        .partition(|c| c.balanced_mpg.runs > 0 && c.balanced_mpg.mean.is_finite());
    ranked.sort_by(|a, b| b.balanced_mpg.mean.total_cmp(&a.balanced_mpg.mean));
    Ranking { ranked, excluded }
}

/// Every causal controller of the report on cycle `i` of [`CYCLES`]: the baselines and the trained sets (their
/// seeds). The DP (the bound) and its replay (a reference that knows the cycle) are not candidates.
pub fn candidates(r: &Results, i: usize) -> Vec<Candidate> {
    let mut c = Vec::new();
    for b in &r.baselines {
        c.push(Candidate::of(baseline_label(&b.name), &[b.per_cycle[i]]));
    }
    for tr in &r.trained {
        let runs: Vec<Economy> = tr.eval.iter().map(|c| c[i]).collect();
        c.push(Candidate::of(&trained_label(tr), &runs));
    }
    c
}

/// A trained set's name in the tables: `Q-learning `paper`, cold start`, `supervisor `supervisor-mix`, ecms start`.
pub fn trained_label(tr: &Trained) -> String {
    let strategy = match tr.strategy.as_str() {
        "qlearning" => "Q-learning",
        other => other,
    };
    format!("{strategy} `{}`, {} start", tr.config, tr.warm_start)
}

pub fn baseline_label(name: &str) -> &'static str {
    match name {
        "aecms" => "adaptive ECMS",
        "pecms" => "predictive adaptive ECMS",
        "ecms" => "ECMS",
        _ => "baseline",
    }
}

/// Runs that did not follow the trace, per controller and cycle.
#[derive(Debug, Clone, Serialize)]
pub struct InvalidCount {
    pub controller: String,
    pub cycle: String,
    pub runs: usize,
    pub not_followed: usize,
    /// The longest excursion among them \[s\].
    pub longest_excursion_s: f64,
}

pub fn invalid_counts(r: &Results) -> Vec<InvalidCount> {
    let mut out = Vec::new();
    let mut add = |controller: String, cycle: &str, runs: &[Economy]| {
        let bad: Vec<&Economy> = runs.iter().filter(|e| e.invalid()).collect();
        out.push(InvalidCount {
            controller,
            cycle: cycle.into(),
            runs: runs.len(),
            not_followed: bad.len(),
            longest_excursion_s: bad
                .iter()
                .filter_map(|e| e.longest_excursion_s)
                .fold(0.0, f64::max),
        });
    };
    for (i, (cycle, _)) in CYCLES.iter().enumerate() {
        if let Some(d) = r.dp.get(i) {
            add(
                "DP replayed through the plant FMU".into(),
                cycle,
                &[d.replay],
            );
        }
        for b in &r.baselines {
            add(baseline_label(&b.name).into(), cycle, &[b.per_cycle[i]]);
        }
        for tr in &r.trained {
            let runs: Vec<Economy> = tr.eval.iter().map(|c| c[i]).collect();
            add(trained_label(tr), cycle, &runs);
        }
    }
    out
}

/// Per trained set: the per-seed curves and the figures the tables are built from.
#[derive(Debug, Clone, Serialize)]
pub struct SetStats {
    pub config: String,
    pub warm_start: String,
    /// Greedy-policy corrected mpg per iteration, one row per seed.
    #[serde(skip)]
    pub corrected: Vec<Vec<f64>>,
    #[serde(skip)]
    pub raw: Vec<Vec<f64>>,
    /// Greedy return (R_tot) per iteration, one row per seed.
    #[serde(skip)]
    pub greedy_return: Vec<Vec<f64>>,
    #[serde(skip)]
    pub exploration_return: Vec<Vec<f64>>,
    /// (mean, standard deviation over seeds) of: iteration 1 and final, raw and corrected.
    pub first_raw: (f64, f64),
    pub first_corrected: (f64, f64),
    pub final_raw: (f64, f64),
    pub final_corrected: (f64, f64),
    pub final_soc: (f64, f64),
    /// The smoothed final corrected mpg (the convergence target).
    pub final_smoothed: (f64, f64),
    #[serde(skip)]
    pub smoothed: Vec<Vec<f64>>,
    /// Mean over the first 100 iterations (or all, if fewer) of the greedy corrected mpg, over seeds.
    pub early_corrected: (f64, f64),
    /// Iterations to converge, per seed (None: never): the first iteration from which the greedy corrected mpg,
    /// smoothed by a trailing mean over [`smoothing_window`] iterations, stays at or above 99 % of the cold start's
    /// final value (the paper's measure) and of the run's own final value; "final" is the smoothed value at the
    /// last iteration.
    pub to_99_of_cold: Vec<Option<usize>>,
    pub to_99_of_own: Vec<Option<usize>>,
    /// Accepted experiences per seed.
    pub updates: Vec<u64>,
    /// Exploration return minus the R_tot it had to beat (iterations 2..N, all seeds): min, median, max, and how
    /// many were > 0.
    pub gap_min: f64,
    pub gap_median: f64,
    pub gap_max: f64,
    pub gap_positive: usize,
    pub gap_count: usize,
    /// Iterations (all seeds) whose greedy policy did not follow the trace: left out of the curves and means.
    pub invalid_greedy_rows: usize,
    /// Seeds whose final greedy run did not follow the trace (left out of the final means).
    pub final_invalid: usize,
}

fn finite_mean(xs: &[f64]) -> f64 {
    let v: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
    stats::mean(&v)
}

/// The trailing mean over `window` points of the finite values only (NaN where the window holds none), so that a
/// greedy evaluation left out of a curve does not poison the rest of it.
pub fn trailing_mean_of_finite(curve: &[f64], window: usize) -> Vec<f64> {
    let w = window.max(1);
    let (mut sum, mut count) = (0.0, 0usize);
    let mut out = Vec::with_capacity(curve.len());
    for i in 0..curve.len() {
        if curve[i].is_finite() {
            sum += curve[i];
            count += 1;
        }
        if i >= w && curve[i - w].is_finite() {
            sum -= curve[i - w];
            count -= 1;
        }
        out.push(if count == 0 {
            f64::NAN
        } else {
            sum / count as f64
        });
    }
    out
}

/// The trailing-mean window of the convergence measure: 100 iterations, or a tenth of a shorter run.
pub fn smoothing_window(iterations: usize) -> usize {
    (iterations / 10).clamp(1, 100)
}

pub fn mean_sd(xs: &[f64]) -> (f64, f64) {
    (stats::mean(xs), stats::std_dev(xs))
}

fn mean_opt(xs: &[Option<usize>]) -> Option<f64> {
    let v: Vec<f64> = xs
        .iter()
        .map(|x| x.map(|i| i as f64))
        .collect::<Option<Vec<_>>>()?;
    Some(stats::mean(&v))
}

impl SetStats {
    fn new(tr: &Trained, pt: &Powertrain) -> SetStats {
        let mut seeds: Vec<u64> = tr.rows.iter().map(|r| r.seed).collect();
        seeds.sort();
        seeds.dedup();
        let (mut corrected, mut raw, mut greedy_return, mut exploration_return) =
            (vec![], vec![], vec![], vec![]);
        let mut updates = vec![];
        let mut gaps = vec![];
        let (mut invalid_rows, mut final_invalid) = (0usize, 0usize);
        for &s in &seeds {
            let rows: Vec<&CurveRow> = tr.rows.iter().filter(|r| r.seed == s).collect();
            // A greedy evaluation that did not follow the trace is left out of the curve (NaN), of its smoothing
            // and of every mean below.
            let ec: Vec<Option<Economy>> = rows
                .iter()
                .map(|r| Economy::of_row(pt, r).filter(|e| !e.invalid()))
                .collect();
            invalid_rows += rows
                .iter()
                .filter(|r| r.greedy.is_some_and(|g| g.trace_followed == Some(false)))
                .count();
            final_invalid +=
                rows.last()
                    .and_then(|r| r.greedy)
                    .is_some_and(|g| g.trace_followed == Some(false)) as usize;
            corrected.push(
                ec.iter()
                    .map(|e| e.map_or(f64::NAN, |e| e.corrected_mpg))
                    .collect::<Vec<_>>(),
            );
            raw.push(
                ec.iter()
                    .map(|e| e.map_or(f64::NAN, |e| e.mpg))
                    .collect::<Vec<_>>(),
            );
            greedy_return.push(rows.iter().map(|r| r.greedy_return).collect::<Vec<_>>());
            exploration_return.push(
                rows.iter()
                    .map(|r| r.exploration_return)
                    .collect::<Vec<_>>(),
            );
            updates.push(rows.last().map_or(0, |r| r.updates));
            for w in rows.windows(2) {
                gaps.push(w[1].exploration_return - w[0].greedy_return);
            }
        }
        // Over the seeds with a value (a NaN is a greedy run that did not follow the trace, or none yet).
        let col = |m: &Vec<Vec<f64>>, f: &dyn Fn(&Vec<f64>) -> f64| {
            mean_sd(
                &m.iter()
                    .map(f)
                    .filter(|x| x.is_finite())
                    .collect::<Vec<_>>(),
            )
        };
        let last = |v: &Vec<f64>| *v.last().unwrap_or(&f64::NAN);
        let first = |v: &Vec<f64>| *v.first().unwrap_or(&f64::NAN);
        let early = |v: &Vec<f64>| finite_mean(&v[..v.len().min(100)]);
        let smoothed: Vec<Vec<f64>> = corrected
            .iter()
            .map(|c| trailing_mean_of_finite(c, smoothing_window(c.len())))
            .collect();
        let final_soc = mean_sd(
            &seeds
                .iter()
                .filter_map(|&s| {
                    tr.rows
                        .iter()
                        .rev()
                        .find(|r| r.seed == s)
                        .and_then(|r| r.greedy)
                })
                .filter(|g| g.trace_followed != Some(false))
                .map(|g| g.soc_final)
                .collect::<Vec<_>>(),
        );
        gaps.sort_by(f64::total_cmp);
        SetStats {
            config: tr.config.clone(),
            warm_start: tr.warm_start.clone(),
            first_raw: col(&raw, &first),
            first_corrected: col(&corrected, &first),
            final_raw: col(&raw, &last),
            final_corrected: col(&corrected, &last),
            final_soc,
            early_corrected: col(&corrected, &early),
            to_99_of_cold: vec![],
            final_smoothed: col(&smoothed, &last),
            to_99_of_own: smoothed
                .iter()
                .map(|c| stats::iterations_to_reach(c, last(c), 0.99))
                .collect(),
            smoothed,
            updates,
            gap_min: gaps.first().copied().unwrap_or(f64::NAN),
            gap_median: gaps.get(gaps.len() / 2).copied().unwrap_or(f64::NAN),
            gap_max: gaps.last().copied().unwrap_or(f64::NAN),
            gap_positive: gaps.iter().filter(|g| **g > 0.0).count(),
            gap_count: gaps.len(),
            invalid_greedy_rows: invalid_rows,
            final_invalid,
            corrected,
            raw,
            greedy_return,
            exploration_return,
        }
    }

    pub fn mean_to_99_of_cold(&self) -> Option<f64> {
        mean_opt(&self.to_99_of_cold)
    }
    pub fn mean_to_99_of_own(&self) -> Option<f64> {
        mean_opt(&self.to_99_of_own)
    }
}

/// The reduction of the iterations to converge that a warm start gives: `1 − warm / cold`, each the mean over its
/// seeds of the iterations to 99 % of the cold start's final value. `None` when either mean is not defined (a seed
/// never converged: counting it as converging at the last iteration would invent a number) or the cold start's is
/// not positive.
pub fn reduction_against_cold(cold: &SetStats, warm: &SetStats) -> Option<f64> {
    match (cold.mean_to_99_of_cold(), warm.mean_to_99_of_cold()) {
        (Some(a), Some(b)) if a > 0.0 => Some(1.0 - b / a),
        _ => None,
    }
}

/// The statistics of every trained set, with the convergence measure against the cold start of the same
/// configuration.
pub struct RunSet {
    pub sets: Vec<SetStats>,
}

impl RunSet {
    pub fn new(r: &Results) -> RunSet {
        let pt = model(&r.plant);
        let mut sets: Vec<SetStats> = r.trained.iter().map(|t| SetStats::new(t, &pt)).collect();
        for i in 0..sets.len() {
            let cold = sets
                .iter()
                .find(|s| s.config == sets[i].config && s.warm_start == "cold")
                .map(|s| s.final_smoothed.0);
            if let Some(target) = cold {
                sets[i].to_99_of_cold = sets[i]
                    .smoothed
                    .iter()
                    .map(|c| stats::iterations_to_reach(c, target, 0.99))
                    .collect();
            }
        }
        RunSet { sets }
    }

    pub fn get(&self, config: &str, warm_start: &str) -> Option<&SetStats> {
        self.sets
            .iter()
            .find(|s| s.config == config && s.warm_start == warm_start)
    }
}

/// The learned tables' economy on one cycle, over the seeds whose run followed the trace.
#[derive(Debug, Clone)]
pub struct EvalStats {
    pub raw: ValidMean,
    pub corrected: ValidMean,
    pub soc: ValidMean,
    /// Every seed's run (for the trace column).
    pub runs: Vec<Economy>,
}

/// Mean and standard deviation over seeds of the learned tables' economy on cycle `i` of [`CYCLES`], leaving out
/// the seeds whose run did not follow the trace.
pub fn eval_stats(tr: &Trained, i: usize) -> EvalStats {
    let runs: Vec<Economy> = tr.eval.iter().map(|c| c[i]).collect();
    EvalStats {
        raw: ValidMean::of(&runs, |e| e.mpg),
        corrected: ValidMean::of(&runs, |e| e.corrected_mpg),
        soc: ValidMean::of(&runs, |e| e.soc_final),
        runs,
    }
}

/// The paper's numbers (Tables 3 and 4, Section IV).
pub mod paper {
    /// Table 3: (start, iteration 1 mpg, after 5000 iterations mpg).
    pub const TABLE3: [(&str, f64, f64); 3] = [
        ("cold", 36.6, 59.4),
        ("heuristic", 42.0, 59.6),
        ("ecms", 51.0, 59.5),
    ];
    /// Iterations to the converged economy: cold 800, ECMS warm start 250 (68.8 % fewer).
    pub const ITER_COLD: f64 = 800.0;
    pub const ITER_ECMS: f64 = 250.0;
    /// Table 4 and Section IV: (cycle, ECMS mpg, trained Q-learning mpg).
    pub const TABLE4: [(&str, f64, f64); 3] = [
        ("udds", 54.6, 59.0),
        ("wltc", 36.6, 42.5),
        ("hwfet", 53.1, 58.3),
    ];
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results::{Baseline, GreedyRun, Timings};
    use hevsim_optimal::charge_balance::Method;
    use hevsim_powertrain::params::PlantParams;
    use hevsim_powertrain::units::{G_PER_US_GALLON, M_PER_MILE};

    fn run(corrected_mpg: f64, followed: bool) -> Economy {
        Economy {
            mpg: corrected_mpg,
            corrected_mpg,
            fuel_g: 400.0,
            distance_m: 12000.0,
            soc_initial: 0.6,
            soc_final: 0.6,
            nec_j: 0.0,
            nec_flag: false,
            time_within_2mph: if followed { 1.0 } else { 0.7 },
            trace_followed: Some(followed),
            long_excursions: Some(if followed { 0 } else { 1 }),
            longest_excursion_s: Some(if followed { 0.0 } else { 29.0 }),
            balanced_mpg: corrected_mpg,
            balance_method: Some(Method::J1711Regression),
            balanced_trace_followed: followed,
        }
    }

    /// A run on the trace whose 0.30-corrected and charge-balanced figures differ.
    fn balanced_run(corrected_mpg: f64, balanced_mpg: f64) -> Economy {
        Economy {
            balanced_mpg,
            balance_method: Some(Method::RepeatUntilSustaining),
            ..run(corrected_mpg, true)
        }
    }

    #[test]
    fn controllers_are_ranked_on_the_charge_balanced_figure() {
        // Drains the battery: flattered by the 0.30 correction, last once charge-balanced.
        let r = rank(vec![
            Candidate::of("drains", &[balanced_run(58.0, 52.0)]),
            Candidate::of("sustains", &[balanced_run(57.0, 57.0)]),
        ]);
        let names: Vec<&str> = r.ranked.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["sustains", "drains"]);
        // No balanced figure (not charge-sustaining after the repeats): not ranked.
        let none = Economy {
            balanced_mpg: f64::NAN,
            balance_method: Some(Method::None),
            ..run(60.0, true)
        };
        // A balanced figure made of a run that left the trace (e.g. a repeat at the SOC floor): not ranked either.
        let off_in_repeat = Economy {
            balanced_trace_followed: false,
            ..balanced_run(60.0, 60.0)
        };
        let r = rank(vec![
            Candidate::of("none", &[none]),
            Candidate::of("off in a repeat", &[off_in_repeat]),
            Candidate::of("sustains", &[balanced_run(57.0, 57.0)]),
        ]);
        assert_eq!(r.ranked.len(), 1);
        assert_eq!(r.ranked[0].name, "sustains");
        assert_eq!(r.excluded.len(), 2);
        assert!(r.excluded.iter().all(|c| c.balanced_mpg.excluded == 1));
    }

    #[test]
    fn a_run_off_the_trace_is_never_ranked_on_economy() {
        // The weak controller saves fuel by not driving the cycle: it would rank first.
        let r = rank(vec![
            Candidate::of("ECMS", &[run(56.0, true)]),
            Candidate::of("weak", &[run(90.0, false)]),
            Candidate::of("adaptive ECMS", &[run(57.0, true)]),
        ]);
        let names: Vec<&str> = r.ranked.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["adaptive ECMS", "ECMS"]);
        assert_eq!(r.excluded.len(), 1);
        assert_eq!(r.excluded[0].name, "weak");
        assert_eq!(r.excluded[0].balanced_mpg.excluded, 1);
    }

    #[test]
    fn a_mean_over_seeds_leaves_out_the_runs_off_the_trace_and_says_how_many() {
        let seeds = [run(50.0, true), run(90.0, false), run(54.0, true)];
        let m = ValidMean::of(&seeds, |e| e.corrected_mpg);
        assert_eq!((m.mean, m.runs, m.excluded), (52.0, 2, 1));
        assert_eq!(
            trace_cell_of(&seeds),
            "NOT followed by 1 of 3 (excluded from the means)"
        );
        assert_eq!(trace_cell(&seeds[1]), "NOT followed");
        assert_eq!(trace_cell(&seeds[0]), "followed");
        // Ranked on the valid seeds' mean: 52 beats a valid 51.
        let r = rank(vec![
            Candidate::of("baseline", &[run(51.0, true)]),
            Candidate::of("learned", &seeds),
        ]);
        assert_eq!(r.ranked[0].name, "learned");
        assert_eq!(r.ranked[0].balanced_mpg.mean, 52.0);
        assert!(r.excluded.is_empty());
    }

    #[test]
    fn a_curve_without_its_invalid_evaluations() {
        let c = [1.0, f64::NAN, 3.0, f64::NAN, f64::NAN, 5.0];
        let m = trailing_mean_of_finite(&c, 2);
        assert_eq!(&m[..4], &[1.0, 1.0, 3.0, 3.0]);
        assert!(m[4].is_nan(), "no valid value in the window");
        assert_eq!(m[5], 5.0);
        // On a curve with every value valid it is the plain trailing mean.
        let v = [1.0, 3.0, 5.0, 7.0];
        assert_eq!(trailing_mean_of_finite(&v, 2), stats::trailing_mean(&v, 2));
    }

    /// The convergence measure on exact numbers: the first iteration (1-based) from which the smoothed curve stays
    /// at or above 99 % of the target, not the first that touches it.
    #[test]
    fn convergence_is_the_first_iteration_from_which_the_smoothed_curve_stays_at_99_percent() {
        let target = 100.0;
        assert_eq!(0.99 * target, 99.0, "the edges below are exact");
        let converge = |c: &[f64]| {
            let smoothed = trailing_mean_of_finite(c, smoothing_window(c.len()));
            stats::iterations_to_reach(&smoothed, target, 0.99)
        };
        // Ten iterations: a window of 1, the curve itself.
        assert_eq!(smoothing_window(10), 1);
        // Touches 99 % at iteration 2 and dips: converged only from iteration 5, where it stays.
        let touch_and_dip = [
            90.0, 99.5, 98.0, 97.0, 99.0, 100.0, 100.0, 99.0, 100.0, 100.0,
        ];
        assert_eq!(converge(&touch_and_dip), Some(5));
        // Exactly 99 % counts; the largest value below it does not.
        let just_below = f64::from_bits(99.0f64.to_bits() - 1);
        let mut at_bar = [100.0; 10];
        at_bar[0] = 99.0;
        assert_eq!(converge(&at_bar), Some(1));
        at_bar[0] = just_below;
        assert_eq!(converge(&at_bar), Some(2));
        // Reached exactly at the last iteration: converged at the last iteration, not never.
        let at_last = [90.0, 95.0, 96.0, 97.0, 98.0, 98.5, 98.0, 98.5, 98.75, 99.0];
        assert_eq!(converge(&at_last), Some(10));
        // Dips below at the last iteration: never converged.
        let dips_at_last = [
            99.0, 100.0, 100.0, 100.0, 100.0, 100.0, 100.0, 100.0, 100.0, 98.0,
        ];
        assert_eq!(converge(&dips_at_last), None);

        // 1000 iterations: a window of 100. A step from 90 to 100 after iteration 500: the mean of the last 100 is
        // 100 − k/10 with k of them at 90, so it reaches 99 exactly at iteration 590 (k = 10) and stays.
        assert_eq!(smoothing_window(1000), 100);
        let step: Vec<f64> = (1..=1000)
            .map(|i| if i <= 500 { 90.0 } else { 100.0 })
            .collect();
        let smoothed = trailing_mean_of_finite(&step, 100);
        assert_eq!((smoothed[588], smoothed[589]), (98.9, 99.0));
        assert_eq!(converge(&step), Some(590));
        // The same curve against its own final value (100): the same iteration.
        assert_eq!(
            stats::iterations_to_reach(&smoothed, *smoothed.last().unwrap(), 0.99),
            Some(590)
        );
        // A single iteration of 90 at 700, after convergence, costs 0.1 in 100 windows: the smoothed curve stays at
        // 99.9, still converged at 590.
        let mut dip = step.clone();
        dip[699] = 90.0;
        assert_eq!(converge(&dip), Some(590));
        // Twelve at 90 (iterations 700..=711) take it to 98.8 until they leave the window: 11 left at iteration
        // 800 (98.9), 10 at 801 (99.0): converged from 801.
        for x in &mut dip[700..711] {
            *x = 90.0;
        }
        assert_eq!(converge(&dip), Some(801));
    }

    /// A learning-curve row whose greedy run gives `mpg` (`None`: no greedy run yet), the SOC back at its start so
    /// that the corrected figure equals the raw one.
    fn row(seed: u64, iteration: u64, mpg: Option<f64>, followed: bool) -> CurveRow {
        CurveRow {
            seed,
            exploration_return: 0.0,
            greedy_return: 0.0,
            greedy: mpg.map(|mpg| GreedyRun {
                fuel_g: 10.0 * G_PER_US_GALLON / mpg,
                soc_final: PlantParams::default().soc_init,
                distance_m: 10.0 * M_PER_MILE,
                trace_followed: Some(followed),
            }),
            updates: iteration,
        }
    }

    /// A trained set of `config` and `warm_start` with one learning curve per seed (seeds 1, 2, …; the rows of the
    /// seeds interleaved, as parallel seeds append them): (greedy mpg, followed the trace) per iteration.
    fn trained(config: &str, warm_start: &str, curves: &[Vec<(f64, bool)>]) -> Trained {
        let n = curves.iter().map(Vec::len).max().unwrap_or(0);
        let mut rows = Vec::new();
        for i in 0..n {
            for (k, c) in curves.iter().enumerate() {
                if let Some(&(mpg, followed)) = c.get(i) {
                    rows.push(row(k as u64 + 1, i as u64 + 1, Some(mpg), followed));
                }
            }
        }
        let strategy = if config.starts_with("supervisor") {
            "supervisor"
        } else {
            "qlearning"
        };
        Trained {
            config: config.into(),
            strategy: strategy.into(),
            warm_start: warm_start.into(),
            dir: std::path::PathBuf::new(),
            rows,
            eval: vec![],
        }
    }

    fn results(trained: Vec<Trained>) -> Results {
        Results {
            out: std::path::PathBuf::new(),
            iterations: 30,
            seeds: vec![1, 2],
            configs: vec!["learning".into()],
            trained,
            baselines: vec![],
            plant: PlantParams::default(),
            dp: vec![],
            seconds: Timings::default(),
        }
    }

    /// Piecewise-constant curve on the trace: (iterations, mpg) pieces.
    fn pieces(p: &[(usize, f64)]) -> Vec<(f64, bool)> {
        p.iter()
            .flat_map(|&(n, v)| std::iter::repeat_n((v, true), n))
            .collect()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-9 * b.abs().max(1.0)
    }

    #[test]
    fn each_start_converges_against_the_cold_starts_smoothed_final_value() {
        // 30 iterations: a trailing window of 3.
        assert_eq!(smoothing_window(30), 3);
        let cold1 = pieces(&[(10, 40.0), (20, 50.0)]);
        // The cold start's second seed leaves the trace at its last iteration, saving fuel: 60 mpg. Counted, it
        // would lift the target to 99 % of (50 + 53.3) / 2; left out, the target is 50.
        let mut cold2 = cold1.clone();
        cold2[29] = (60.0, false);
        // ECMS start: converged from iteration 1; its second seed dips at iteration 5 (smoothed 48.3 < 49.5 at
        // 5, 6, 7), so it converges at 8. A run off the trace at iteration 20 (30 mpg) is left out: counted, it
        // would pull the smoothed curve to 43.3 and move the convergence to 23.
        let mut ecms1 = pieces(&[(30, 50.0)]);
        ecms1[19] = (30.0, false);
        let mut ecms2 = pieces(&[(30, 50.0)]);
        ecms2[4] = (45.0, true);
        // Heuristic start: one seed at 50, one that settles at 44 (below 99 % of the cold start's 50).
        let heur1 = pieces(&[(30, 50.0)]);
        let heur2 = pieces(&[(30, 44.0)]);
        let r = results(vec![
            trained("learning", "cold", &[cold1, cold2]),
            trained("learning", "ecms", &[ecms1, ecms2]),
            trained("learning", "heuristic", &[heur1, heur2]),
        ]);
        let sets = RunSet::new(&r);
        let cold = sets.get("learning", "cold").unwrap();
        let ecms = sets.get("learning", "ecms").unwrap();
        let heur = sets.get("learning", "heuristic").unwrap();

        assert!(
            close(cold.final_smoothed.0, 50.0),
            "{:?}",
            cold.final_smoothed
        );
        // Smoothed at 11, 12, 13: 43.3, 46.7, 50: iteration 13 for both seeds.
        assert_eq!(cold.to_99_of_cold, [Some(13), Some(13)]);
        assert_eq!(cold.to_99_of_own, [Some(13), Some(13)]);
        assert_eq!(ecms.to_99_of_cold, [Some(1), Some(8)]);
        assert_eq!(heur.to_99_of_cold, [Some(1), None]);
        // Against its own final value (44) the second heuristic seed converged at once.
        assert_eq!(heur.to_99_of_own, [Some(1), Some(1)]);

        assert_eq!(cold.mean_to_99_of_cold(), Some(13.0));
        assert_eq!(ecms.mean_to_99_of_cold(), Some(4.5));
        // A seed that never converged leaves the mean undefined, not the mean of the others.
        assert_eq!(heur.mean_to_99_of_cold(), None);
        assert_eq!(heur.mean_to_99_of_own(), Some(1.0));

        // The reduction: 1 − 4.5 / 13; undefined with a seed that never converged.
        let red = reduction_against_cold(cold, ecms).unwrap();
        assert!(close(red, 1.0 - 4.5 / 13.0), "{red}");
        assert_eq!(reduction_against_cold(cold, heur), None);
        assert_eq!(reduction_against_cold(cold, cold), Some(0.0));
        // The cold start never converging leaves every reduction undefined.
        assert_eq!(reduction_against_cold(heur, ecms), None);

        // Invalid iterations are counted, and the final means leave the seed out.
        assert_eq!((cold.invalid_greedy_rows, cold.final_invalid), (1, 1));
        assert_eq!((ecms.invalid_greedy_rows, ecms.final_invalid), (1, 0));
        assert!(close(cold.final_corrected.0, 50.0) && cold.final_corrected.1 == 0.0);
        assert!(cold.corrected[1][29].is_nan());
        assert!(close(cold.smoothed[1][29], 50.0));
    }

    #[test]
    fn a_seed_whose_last_window_left_the_trace_has_no_final_value_and_never_converged() {
        // Iterations 28..=30 all off the trace: no valid value in the last window of 3.
        let mut off_at_end = pieces(&[(30, 50.0)]);
        for x in &mut off_at_end[27..] {
            x.1 = false;
        }
        let r = results(vec![trained(
            "learning",
            "cold",
            &[pieces(&[(30, 50.0)]), off_at_end],
        )]);
        let sets = RunSet::new(&r);
        let cold = sets.get("learning", "cold").unwrap();
        assert!(cold.smoothed[1][29].is_nan());
        // The target is the valid seed's; the other seed never converged, against it or its own.
        assert!(close(cold.final_smoothed.0, 50.0));
        assert_eq!(cold.to_99_of_cold, [Some(1), None]);
        assert_eq!(cold.to_99_of_own, [Some(1), None]);
        assert_eq!((cold.invalid_greedy_rows, cold.final_invalid), (3, 1));
        // "Final" is the last iteration: only the valid seed's is in the mean.
        assert!(close(cold.final_corrected.0, 50.0));
        assert_eq!(cold.final_corrected.1, 0.0);
    }

    #[test]
    fn spreads_over_seeds_are_the_mean_and_sample_standard_deviation() {
        let r = results(vec![trained(
            "paper",
            "cold",
            &[
                pieces(&[(1, 40.0), (29, 50.0)]),
                pieces(&[(1, 44.0), (29, 54.0)]),
                pieces(&[(1, 48.0), (29, 58.0)]),
            ],
        )]);
        let sets = RunSet::new(&r);
        let s = sets.get("paper", "cold").unwrap();
        // Sample standard deviation of (40, 44, 48): 4.
        assert!(close(s.first_corrected.0, 44.0) && close(s.first_corrected.1, 4.0));
        assert!(close(s.first_raw.0, 44.0) && close(s.first_raw.1, 4.0));
        assert!(close(s.final_corrected.0, 54.0) && close(s.final_corrected.1, 4.0));
        assert!(close(s.final_smoothed.0, 54.0) && close(s.final_smoothed.1, 4.0));
        // Early: the mean of each seed's first 100 iterations (here all 30), then over seeds.
        let early = |first: f64| (first + 29.0 * (first + 10.0)) / 30.0;
        assert!(close(s.early_corrected.0, early(44.0)));
        assert!(close(s.early_corrected.1, 4.0));
        assert_eq!(s.final_soc, (PlantParams::default().soc_init, 0.0));
        // One seed: no spread.
        let one = results(vec![trained("paper", "cold", &[pieces(&[(30, 50.0)])])]);
        let sets = RunSet::new(&one);
        assert_eq!(sets.get("paper", "cold").unwrap().final_corrected.1, 0.0);
    }

    #[test]
    fn diagnosis_counts_the_explorations_against_the_r_tot_they_had_to_beat() {
        let mut tr = trained(
            "paper",
            "cold",
            &[pieces(&[(4, 50.0)]), pieces(&[(4, 50.0)])],
        );
        // Per seed, per iteration: (exploration return, greedy return after it, updates so far). Rows are
        // interleaved by seed: a gap is taken within a seed only.
        let seed1 = [(1.0, 1.5, 1), (1.0, 1.5, 1), (2.0, 3.0, 2), (3.5, 3.0, 3)];
        let seed2 = [(9.0, 9.0, 1), (8.0, 9.0, 1), (7.0, 9.0, 1), (9.0, 9.0, 1)];
        for (j, r) in tr.rows.iter_mut().enumerate() {
            // Two seeds interleaved: row j is iteration j / 2 + 1.
            let (e, g, u) = if r.seed == 1 { seed1 } else { seed2 }[j / 2];
            (r.exploration_return, r.greedy_return, r.updates) = (e, g, u);
        }
        let sets = RunSet::new(&results(vec![tr]));
        let s = sets.get("paper", "cold").unwrap();
        // Seed 1: 1.0 − 1.5, 2.0 − 1.5, 3.5 − 3.0; seed 2: 8 − 9, 7 − 9, 9 − 9 (equal is not beating it).
        assert_eq!(s.gap_count, 6);
        assert_eq!(s.gap_positive, 2);
        assert_eq!((s.gap_min, s.gap_max), (-2.0, 0.5));
        // Sorted −2, −1, −0.5, 0, 0.5, 0.5: the element at len / 2.
        assert_eq!(s.gap_median, 0.0);
        assert_eq!(s.updates, [3, 1]);
        assert_eq!(s.greedy_return[0], [1.5, 1.5, 3.0, 3.0]);
        assert_eq!(s.exploration_return[1], [9.0, 8.0, 7.0, 9.0]);
    }

    #[test]
    fn a_row_without_a_greedy_run_yet_is_no_value() {
        // The first iterations of a `paper` run before its first greedy run have no greedy economy: NaN in the
        // curve, not 0, and left out of the smoothing.
        let mut tr = trained("paper", "cold", &[pieces(&[(30, 50.0)])]);
        tr.rows[0].greedy = None;
        tr.rows[1].greedy = None;
        let sets = RunSet::new(&results(vec![tr]));
        let s = sets.get("paper", "cold").unwrap();
        assert!(s.corrected[0][0].is_nan() && s.corrected[0][1].is_nan());
        assert!(s.smoothed[0][0].is_nan() && s.smoothed[0][1].is_nan());
        assert!(close(s.smoothed[0][2], 50.0));
        assert!(s.first_corrected.0.is_nan(), "no seed has a first value");
        assert_eq!(s.to_99_of_cold, [Some(3)]);
        // Not a run off the trace.
        assert_eq!(s.invalid_greedy_rows, 0);
    }

    #[test]
    fn eval_means_leave_out_the_seeds_off_the_trace_with_their_spread() {
        let mut tr = trained("learning", "ecms", &[]);
        let cycles = CYCLES.len();
        tr.eval = [(50.0, true), (90.0, false), (54.0, true), (52.0, true)]
            .iter()
            .map(|&(m, f)| vec![run(m, f); cycles])
            .collect();
        let e = eval_stats(&tr, 1);
        assert_eq!((e.corrected.runs, e.corrected.excluded), (3, 1));
        assert!(close(e.corrected.mean, 52.0) && close(e.corrected.sd, 2.0));
        assert_eq!(e.raw, e.corrected);
        assert_eq!(e.runs.len(), 4);
        // Everything off the trace: no mean (NaN), every run excluded.
        let all_off = ValidMean::of(&[run(50.0, false), run(60.0, false)], |e| e.mpg);
        assert!(all_off.mean.is_nan());
        assert_eq!((all_off.runs, all_off.excluded), (0, 2));
        assert_eq!(
            trace_cell_of(&[run(50.0, false), run(60.0, false)]),
            "NOT followed by 2 of 2 (excluded from the means)"
        );
    }

    /// The targets of a trained configuration from synthetic results: met and not met on hand-made figures.
    #[test]
    fn targets_are_met_or_not_on_the_measured_figures() {
        use crate::targets::targets;
        use hevsim_powertrain::params::Arbitration;
        // Cold start: 50 for 10 iterations, then 55; ECMS start: 55 from the start. Two seeds each.
        let cold_curve = pieces(&[(10, 50.0), (20, 55.0)]);
        let warm_curve = pieces(&[(30, 55.0)]);
        let mut cold = trained("supervisor", "cold", &[cold_curve.clone(), cold_curve]);
        let mut warm = trained("supervisor", "ecms", &[warm_curve.clone(), warm_curve]);
        // Evaluations: UDDS, WLTC, HWFET per seed.
        let seeds = [[55.0, 44.0, 48.0], [55.2, 44.1, 48.0]];
        for t in [&mut cold, &mut warm] {
            t.eval = seeds
                .iter()
                .map(|c| c.iter().map(|&m| run(m, true)).collect())
                .collect();
        }
        let baseline = |name: &str, v: [f64; 3]| Baseline {
            name: name.into(),
            per_cycle: v.iter().map(|&m| run(m, true)).collect(),
        };
        let mut r = results(vec![cold, warm]);
        r.configs = vec!["supervisor".into()];
        r.baselines = vec![
            baseline("ecms", [50.0, 40.0, 45.0]),
            baseline("pecms", [54.0, 44.2, 47.0]),
        ];
        r.plant.arbitration = Arbitration::Follow;
        let sets = RunSet::new(&r);
        let t = targets(&r, &sets);
        let met = |what: &str| {
            t.iter()
                .find(|x| x.target.contains(what))
                .unwrap_or_else(|| panic!("no target {what}: {t:?}"))
                .met
        };
        assert_eq!(met("followed the trace"), Some(true));
        assert_eq!(met("spread"), Some(true), "{t:?}");
        // 55.1 against 1.08 x 50 = 54
        assert_eq!(met("8 % above ECMS"), Some(true));
        assert_eq!(met("UDDS: at or above predictive"), Some(true));
        // WLTC 44.05 against 44.2
        assert_eq!(met("WLTC Class 3b: at or above predictive"), Some(false));
        assert_eq!(met("HWFET: at or above predictive"), Some(true));
        // The ECMS start converges at once, the cold start after 10 iterations (window 3): a third or less.
        assert_eq!(met("a third of the cold start"), Some(true), "{t:?}");

        // Under hold: the DP target is not measurable without the DP; a seed off the trace breaks validity and
        // leaves the spread to one seed.
        r.plant.arbitration = Arbitration::Hold;
        r.trained[1].eval[1][0] = run(55.2, false);
        let t = targets(&r, &RunSet::new(&r));
        let find = |what: &str| t.iter().find(|x| x.target.contains(what)).unwrap().clone();
        assert_eq!(find("followed the trace").met, Some(false));
        assert!(find("followed the trace").measured.starts_with("1 of 6"));
        assert_eq!(find("98 % of the quasi-static DP").met, None);
        assert!(t.iter().all(|x| !x.target.contains("8 % above ECMS")));
        assert_eq!(find("UDDS: at or above predictive").met, Some(true));
    }
}
