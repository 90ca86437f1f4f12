//! The cells of the report's Markdown tables: numbers as they are printed, with `–` for a value that does not exist
//! (NaN or infinite), so that a missing figure never reads as a number.

/// `mean ± sd` with two decimals.
pub fn mean_sd_cell((m, s): (f64, f64)) -> String {
    if m.is_finite() {
        format!("{m:.2} ± {s:.2}")
    } else {
        "–".into()
    }
}

/// A number with two decimals.
pub fn decimal2_cell(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.2}")
    } else {
        "–".into()
    }
}

/// An iteration count (a mean over seeds, printed whole), or `not reached`.
pub fn iteration_cell(x: Option<f64>) -> String {
    x.map_or("not reached".into(), |v| format!("{v:.0}"))
}

/// Iteration counts per seed, `–` for a seed that never reached it.
pub fn iterations_cell(xs: &[Option<usize>]) -> String {
    xs.iter()
        .map(|x| x.map_or("–".to_string(), |v| v.to_string()))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_values_are_dashes() {
        assert_eq!(mean_sd_cell((1.234, 0.5)), "1.23 ± 0.50");
        assert_eq!(mean_sd_cell((f64::NAN, 0.5)), "–");
        assert_eq!(decimal2_cell(f64::INFINITY), "–");
        assert_eq!(iteration_cell(None), "not reached");
        assert_eq!(iteration_cell(Some(41.6)), "42");
        assert_eq!(iterations_cell(&[Some(3), None]), "3, –");
    }
}
