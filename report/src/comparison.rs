//! Controllers compared on the runs that followed the trace: means over seeds that say how many they leave out,
//! the ranking on the charge-balanced figure, the count of runs off the trace, and the names in the tables.

use serde::Serialize;

use crate::results::{Economy, Results, Trained, CYCLES};
use crate::stats::mean_sd;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{balanced_run, close, run, trained};
    use hevsim_optimal::charge_balance::Method;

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
}
