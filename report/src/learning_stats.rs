//! The trained sets' learning curves over seeds: the figures of the paper's Table 3, the convergence measure
//! against the cold start, and the diagnosis of the experience evaluation.

use serde::Serialize;

use crate::results::{model, CurveRow, Economy, Results, Trained};
use crate::stats::{self, mean_sd};
use hevsim_powertrain::powertrain::Powertrain;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_data::{close, pieces, results, trained};
    use hevsim_powertrain::params::PlantParams;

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
}
