//! Statistics over seeds and the convergence measure, defined once for every strategy.

/// Mean, minimum and maximum of each column over the rows (one row per seed, all of equal length).
pub fn mean_min_max(rows: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = rows.iter().map(Vec::len).min().unwrap_or(0);
    let mut mean = vec![0.0; n];
    let mut lo = vec![f64::INFINITY; n];
    let mut hi = vec![f64::NEG_INFINITY; n];
    for r in rows {
        for i in 0..n {
            mean[i] += r[i] / rows.len() as f64;
            lo[i] = lo[i].min(r[i]);
            hi[i] = hi[i].max(r[i]);
        }
    }
    (mean, lo, hi)
}

pub fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        f64::NAN
    } else {
        xs.iter().sum::<f64>() / xs.len() as f64
    }
}

/// Sample standard deviation (0 for fewer than two values).
pub fn std_dev(xs: &[f64]) -> f64 {
    if xs.len() < 2 {
        return 0.0;
    }
    let m = mean(xs);
    (xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (xs.len() - 1) as f64).sqrt()
}

/// Mean and sample standard deviation.
pub fn mean_sd(xs: &[f64]) -> (f64, f64) {
    (mean(xs), std_dev(xs))
}

/// Trailing mean over `window` values (fewer at the start): the greedy policy's economy jumps from one
/// iteration to the next, and convergence is judged on this smoothed curve.
pub fn trailing_mean(curve: &[f64], window: usize) -> Vec<f64> {
    let w = window.max(1);
    let mut out = Vec::with_capacity(curve.len());
    let mut sum = 0.0;
    for i in 0..curve.len() {
        sum += curve[i];
        if i >= w {
            sum -= curve[i - w];
        }
        out.push(sum / (i + 1).min(w) as f64);
    }
    out
}

/// Iterations to converge: the first iteration (1-based) from which the economy stays at or above `fraction` of
/// `target` for the rest of the run, or `None` if it never does. "Stays" rather than "first touches", so a single
/// lucky iteration does not count as convergence.
pub fn iterations_to_reach(curve: &[f64], target: f64, fraction: f64) -> Option<usize> {
    let bar = fraction * target;
    let mut first = None;
    for (i, &v) in curve.iter().enumerate() {
        if v >= bar {
            first.get_or_insert(i + 1);
        } else {
            first = None;
        }
    }
    first
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convergence_is_the_first_iteration_that_stays_above() {
        let c = [10.0, 99.5, 90.0, 99.0, 100.0, 99.2];
        assert_eq!(iterations_to_reach(&c, 100.0, 0.99), Some(4));
        assert_eq!(iterations_to_reach(&c, 200.0, 0.99), None);
        assert_eq!(iterations_to_reach(&[100.0], 100.0, 0.99), Some(1));
    }

    #[test]
    fn trailing_mean_averages_the_last_values() {
        assert_eq!(
            trailing_mean(&[1.0, 3.0, 5.0, 7.0], 2),
            vec![1.0, 2.0, 4.0, 6.0]
        );
    }

    #[test]
    fn mean_and_spread() {
        let (m, lo, hi) = mean_min_max(&[vec![1.0, 2.0], vec![3.0, 6.0]]);
        assert_eq!(
            (m, lo, hi),
            (vec![2.0, 4.0], vec![1.0, 2.0], vec![3.0, 6.0])
        );
        assert!((std_dev(&[1.0, 3.0]) - 2f64.sqrt()).abs() < 1e-12);
    }
}
