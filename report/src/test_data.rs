//! Hand-made results for the tests: runs on and off the trace, learning curves, trained sets.

use std::path::PathBuf;

use crate::results::{CurveRow, Economy, GreedyRun, Results, Timings, Trained};
use hevsim_optimal::charge_balance::Method;
use hevsim_powertrain::params::PlantParams;
use hevsim_powertrain::units::{G_PER_US_GALLON, M_PER_MILE};

pub fn run(corrected_mpg: f64, followed: bool) -> Economy {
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
pub fn balanced_run(corrected_mpg: f64, balanced_mpg: f64) -> Economy {
    Economy {
        balanced_mpg,
        balance_method: Some(Method::RepeatUntilSustaining),
        ..run(corrected_mpg, true)
    }
}

/// A learning-curve row whose greedy run gives `mpg` (`None`: no greedy run yet), the SOC back at its start so
/// that the corrected figure equals the raw one.
pub fn row(seed: u64, iteration: u64, mpg: Option<f64>, followed: bool) -> CurveRow {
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
pub fn trained(config: &str, warm_start: &str, curves: &[Vec<(f64, bool)>]) -> Trained {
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
        iterations: n as u64,
        dir: PathBuf::new(),
        rows,
        eval: vec![],
    }
}

pub fn results(trained: Vec<Trained>) -> Results {
    Results {
        out: PathBuf::new(),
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
pub fn pieces(p: &[(usize, f64)]) -> Vec<(f64, bool)> {
    p.iter()
        .flat_map(|&(n, v)| std::iter::repeat_n((v, true), n))
        .collect()
}

pub fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * b.abs().max(1.0)
}
