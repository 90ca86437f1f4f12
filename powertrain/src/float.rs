//! `max` and `min` of two `f64` as one SSE instruction each, for hot loops: the plant's sub-step, the maximum of a
//! Q-table row.
//!
//! `f64::max` and `f64::min` also return the other argument when the first is NaN; on x86 that takes four more
//! instructions than `maxsd`/`minsd` and lengthens the dependency chain, and a sub-step makes about twenty such
//! calls. For a first argument that is not NaN these give exactly what `a.max(b)` and `a.min(b)` give (ties,
//! signed zeros included, return `a`; a NaN `b` returns `a`). A NaN `a` is returned as is. The plant refuses
//! non-finite inputs and invalid parameters, so no NaN reaches them.

/// `a.max(b)` for `a` not NaN.
#[inline(always)]
pub fn max(a: f64, b: f64) -> f64 {
    if b > a {
        b
    } else {
        a
    }
}

/// `a.min(b)` for `a` not NaN.
#[inline(always)]
pub fn min(a: f64, b: f64) -> f64 {
    if b < a {
        b
    } else {
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_to_std_for_any_first_argument_that_is_not_nan() {
        let xs = [
            f64::NEG_INFINITY,
            -1e300,
            -2.5,
            -1.0,
            -f64::MIN_POSITIVE,
            -0.0,
            0.0,
            f64::MIN_POSITIVE,
            1.0,
            2.5,
            1e300,
            f64::INFINITY,
            f64::NAN,
        ];
        for &a in xs.iter().filter(|a| !a.is_nan()) {
            for &b in &xs {
                assert_eq!(max(a, b).to_bits(), a.max(b).to_bits(), "max({a}, {b})");
                assert_eq!(min(a, b).to_bits(), a.min(b).to_bits(), "min({a}, {b})");
            }
        }
        assert!(max(f64::NAN, 1.0).is_nan() && min(f64::NAN, 1.0).is_nan());
    }
}
