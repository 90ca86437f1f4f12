//! The targets a learned configuration is held to, stated as met or not met with the measurement, for every
//! trained configuration of the report.
//!
//! Every figure is the ECMS start's: the mean over its seeds of the charge-balanced mpg with learning off after
//! training, over the seeds whose balanced figure is valid (every run it is made of followed the trace). A target
//! whose comparison figure is missing (a baseline off the trace, no balanced figure) is `not measurable`, never met.
//!
//! - Both plant modes: every run of the ECMS start followed the trace and its nominal run was charge-sustaining
//!   (|NEC| <= 1 % of the fuel energy); the spread over seeds at the end is at most 1 % of the mean on every cycle;
//!   the ECMS start reaches 99 % of its own converged economy in at most a third of the cold start's iterations
//!   (the mean over seeds of the iterations to 99 % of each run's own smoothed final value).
//! - `arbitration = hold` (the default plant mode): at or above predictive adaptive ECMS on every cycle, and at
//!   least 98 % of the quasi-static DP bound on UDDS.
//! - `arbitration = follow` (the paper's plant mode): at least 8 % above ECMS (S = 3) on UDDS, as the paper claims
//!   (59.0 against 54.6), and at or above predictive adaptive ECMS on every cycle.

use serde::Serialize;

use crate::comparison::{eval_stats, ValidMean};
use crate::learning_stats::RunSet;
use crate::results::{cycle_label, Results, CYCLES};
use hevsim_powertrain::params::Arbitration;

/// One target of one configuration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Target {
    pub config: String,
    pub target: String,
    pub measured: String,
    /// `None`: not measurable (a figure it needs is missing).
    pub met: Option<bool>,
}

fn at_least(config: &str, target: String, ours: f64, bound: f64, what: &str) -> Target {
    let measurable = ours.is_finite() && bound.is_finite();
    Target {
        config: config.into(),
        target,
        measured: if measurable {
            format!(
                "{ours:.3} against {what} {bound:.3} ({:+.2} %)",
                100.0 * (ours / bound - 1.0)
            )
        } else if !ours.is_finite() {
            "no valid balanced figure (every seed's run left the trace or has none)".into()
        } else {
            format!(
                "{ours:.3} against {what}: no valid figure (its run left the trace or has none)"
            )
        },
        met: measurable.then_some(ours >= bound),
    }
}

/// The targets of every configuration with an ECMS start in `r`.
pub fn targets(r: &Results, sets: &RunSet) -> Vec<Target> {
    let mut out = Vec::new();
    let baseline = |name: &str, i: usize| {
        r.baselines
            .iter()
            .find(|b| b.name == name)
            .map_or(f64::NAN, |b| b.per_cycle[i].rankable_balanced_mpg())
    };
    for config in &r.configs {
        let Some(tr) = r
            .trained
            .iter()
            .find(|t| &t.config == config && t.warm_start == "ecms")
        else {
            continue;
        };
        let means: Vec<ValidMean> = (0..CYCLES.len())
            .map(|i| ValidMean::balanced(&eval_stats(tr, i).runs))
            .collect();
        // Validity of every run.
        let runs = tr.eval.iter().flatten().count();
        let bad = tr
            .eval
            .iter()
            .flatten()
            .filter(|e| e.invalid() || !e.rankable_balanced_mpg().is_finite() || e.nec_flag)
            .count();
        out.push(Target {
            config: config.clone(),
            target: "every run followed the trace and was charge-sustaining".into(),
            measured: format!("{} of {runs} runs did not", bad),
            met: Some(bad == 0 && runs > 0),
        });
        // Spread over seeds.
        let worst = means
            .iter()
            .enumerate()
            .filter(|(_, m)| m.runs > 1 && (m.sd / m.mean).is_finite())
            .map(|(i, m)| (i, m.sd / m.mean))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        out.push(Target {
            config: config.clone(),
            target: "spread over seeds at the end at most 1 % of the mean".into(),
            measured: match worst {
                Some((i, x)) => {
                    format!("largest {:.2} % ({})", 100.0 * x, cycle_label(CYCLES[i].0))
                }
                None => "fewer than two valid seeds".into(),
            },
            met: worst.map(|(_, x)| x <= 0.01),
        });
        // Convergence of the ECMS start against the cold start.
        let (cold, warm) = (
            sets.get(config, "cold").and_then(|s| s.mean_to_99_of_own()),
            sets.get(config, "ecms").and_then(|s| s.mean_to_99_of_own()),
        );
        out.push(Target {
            config: config.clone(),
            target: "ECMS start at 99 % of its converged economy in at most a third of the cold start's iterations"
                .into(),
            measured: match (cold, warm) {
                (Some(c), Some(w)) if c <= 1.0 => format!(
                    "ECMS start {w:.1}, cold start {c:.1} iterations: the cold start is converged from its first \
                     iteration, there is nothing to reduce"
                ),
                (Some(c), Some(w)) => format!("ECMS start {w:.1}, cold start {c:.1} iterations"),
                _ => "a start never converged".into(),
            },
            met: match (cold, warm) {
                (Some(c), Some(w)) => Some(w <= c / 3.0),
                _ => None,
            },
        });
        match r.plant.arbitration {
            Arbitration::Hold => {
                for (i, (cycle, _)) in CYCLES.iter().enumerate() {
                    out.push(at_least(
                        config,
                        format!(
                            "{}: at or above predictive adaptive ECMS",
                            cycle_label(cycle)
                        ),
                        means[i].mean,
                        baseline("pecms", i),
                        "predictive adaptive ECMS",
                    ));
                }
                let dp = r.dp.first().map_or(f64::NAN, |d| d.model.corrected_mpg);
                out.push(at_least(
                    config,
                    "UDDS: at least 98 % of the quasi-static DP bound".into(),
                    means[0].mean,
                    0.98 * dp,
                    "98 % of the bound",
                ));
            }
            Arbitration::Follow => {
                out.push(at_least(
                    config,
                    "UDDS: at least 8 % above ECMS (S = 3)".into(),
                    means[0].mean,
                    1.08 * baseline("ecms", 0),
                    "1.08 × ECMS",
                ));
                for (i, (cycle, _)) in CYCLES.iter().enumerate() {
                    out.push(at_least(
                        config,
                        format!(
                            "{}: at or above predictive adaptive ECMS",
                            cycle_label(cycle)
                        ),
                        means[i].mean,
                        baseline("pecms", i),
                        "predictive adaptive ECMS",
                    ));
                }
            }
        }
    }
    out
}

/// The report's section.
pub fn markdown(r: &Results, targets: &[Target]) -> String {
    let mut md = format!(
        "## Targets\n\nThe ECMS start of each configuration: mean over seeds of the charge-balanced mpg with learning \
         off after training, plant mode `{}` (the targets of the other mode are in its own report: run with `--set \
         plant.arbitration={}`).\n\n| configuration | target | measured | |\n|---|---|---|---|\n",
        r.plant.arbitration.as_str(),
        match r.plant.arbitration {
            Arbitration::Hold => "follow",
            Arbitration::Follow => "hold",
        }
    );
    for t in targets {
        md.push_str(&format!(
            "| `{}` | {} | {} | {} |\n",
            t.config,
            t.target,
            t.measured,
            match t.met {
                Some(true) => "met",
                Some(false) => "NOT met",
                None => "not measurable",
            }
        ));
    }
    md.push('\n');
    md
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results::Baseline;
    use crate::test_data::{pieces, results, run, trained};

    /// The targets of a trained configuration from synthetic results: met and not met on hand-made figures.
    #[test]
    fn targets_are_met_or_not_on_the_measured_figures() {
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
