//! Charge-balanced fuel economy: the fuel a strategy burns over a cycle when its battery ends where it started,
//! measured from runs of the strategy itself instead of priced at an assumed engine efficiency.
//!
//! [`crate::economy`] prices the net battery energy (NEC) of one run at a fixed 0.30 efficiency. That is a fair
//! correction for small NEC, but a strategy that over-charges is credited with fuel it would never have saved at
//! 0.30 (an engine-only run that stores regenerated braking energy scores above ECMS that way), and one that drains
//! is charged for energy it might have replaced more cheaply. To rank strategies the battery must be taken out of
//! the comparison without assuming how fuel and charge trade: this module does it with the two procedures SAE
//! J1711 (charge-sustaining HEV tests) uses.
//!
//! # J1711's charge-balance regression ([`j1711_regression`])
//!
//! Run the same cycle from several initial SOCs, so that the NEC of the runs brackets zero; fit fuel against NEC by
//! least squares; the charge-balanced fuel is the line's value at NEC = 0. J1711-2010 accepts a single test only
//! when |NEC| is at most 1 % of the fuel energy and otherwise corrects to NEC = 0 from fuel-versus-NEC results of
//! several tests; J1711-2023 replaces that vehicle-specific correction by a standard "S-factor", the dimensionless
//! ratio of marginal fuel change to marginal NEC change (SAE paper 2026-01-0422, "Establishing a Standard
//! S-Factor", whose abstract states both rules; the charge-correction curves of Argonne's dynamometer tests are
//! such lines). The line here is that vehicle- and strategy-specific ratio, measured: fuel energy \[J\] against NEC
//! \[J\], so that the slope is dimensionless (`-slope` is the S-factor: fuel energy saved per joule taken from the
//! battery, `-1 / slope` the efficiency at which this strategy actually trades the two). As in J1711, the NEC is
//! judged relative to the fuel energy: the spread of the runs and the 1 % criterion are in `NEC / (fuel x LHV)`.
//!
//! # Back to back repeats ([`repeat_until_sustaining`])
//!
//! A strategy whose NEC does not depend on the initial SOC (ECMS with a fixed equivalence factor, a learned table
//! that ignores SOC over the range, an engine-only rule) gives a regression with no spread in NEC. J1711's other
//! answer is to repeat the test until it is charge-sustaining: the cycle is driven again with the SOC carried over
//! from the end of the previous repeat, until one repeat has |NEC| <= 1 % of its fuel energy
//! ([`J1711_NEC_LIMIT`]); that repeat's fuel is the result. Such a strategy keeps moving the SOC in the same
//! direction until a limit of the pack stops it (a drained pack cannot assist, a full one cannot take regenerated
//! energy), where it is charge-sustaining by force: the figure is then what it burns in steady repeated use, which
//! is the honest comparison. The bound [`MAX_REPEATS`] is sized for that walk (see its documentation).
//!
//! # Back to back in one continuous simulation ([`back_to_back`])
//!
//! A plant whose initial SOC cannot be set (a third-party FMU without such a parameter) can neither be run from
//! the plan's SOCs nor restarted from the SOC a repeat ended at. J1711's repeated test is then run as on a
//! dynamometer: the cycle driven again and again in one continuous simulation (no reset between repeats, so every
//! state of the plant and the controller carries over), until a repeat is charge-sustaining; that repeat's fuel is
//! the result (method `back_to_back`). The first repeat starts from the plant's own initial state.
//!
//! # Which one ([`charge_balanced`], [`BalancePlan`])
//!
//! Run from the initial SOCs of the plan (0.57, 0.6, 0.63 by default). Use the regression when it is well
//! conditioned: at least 3 runs, NEC spread at least 2 % of the fuel energy, R² at least 0.9, and NEC = 0 inside the
//! measured NEC range or beyond it by at most half the spread. Else repeat from the nominal SOC (0.6; its run is the
//! first repeat). If neither gives a figure the method is `none` and the fuel is absent. Every result keeps the raw
//! and the 0.30-corrected mpg of the nominal run beside the balanced one, and says which method produced it.

use std::fmt;

use hevsim_powertrain::units::mpg;
use serde::{Deserialize, Serialize};

use crate::economy::{FuelEconomy, J1711_NEC_LIMIT};

/// Most repeats [`repeat_until_sustaining`] drives before giving up.
///
/// A repeat that is not charge-sustaining moves the SOC by more than 1 % of its fuel energy divided by the pack's
/// energy: on the shipped vehicle (250 x 6.5 Ah LFP cells, about 19 MJ between empty and full) a strategy burning
/// 300 g of fuel or more per cycle (12.8 MJ; the shipped cycles take more in charge-sustaining operation) moves
/// more than 0.0066 of SOC per repeat, so 50 repeats walk more than 0.3 of SOC: from 0.6 to either limit of the
/// usable window [0.3, 0.9], where the pack itself forces charge balance (a strategy that burns less drains the
/// pack faster). A strategy still not charge-sustaining after that is oscillating, not walking, and more repeats
/// would not settle it.
pub const MAX_REPEATS: usize = 50;

/// One run of the cycle: where its SOC started and ended and its economy (fuel, distance, NEC, raw and
/// 0.30-corrected mpg).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BalanceRun {
    pub soc_initial: f64,
    pub soc_final: f64,
    pub economy: FuelEconomy,
    /// The run followed the drive cycle's trace (`None`: not rated). A balanced figure built on a run that did not
    /// is not a fuel economy of the cycle ([`ChargeBalanced::trace_followed`]).
    #[serde(default)]
    pub trace_followed: Option<bool>,
}

impl BalanceRun {
    /// |NEC| <= 1 % of the fuel energy (SAE J1711).
    pub fn is_charge_sustaining(&self) -> bool {
        !self.economy.nec_flag
    }
}

/// Input the regression refuses.
#[derive(Clone, Debug, PartialEq)]
pub enum ChargeBalanceError {
    /// Fewer than 2 runs: no line.
    TooFewRuns { runs: usize },
    /// A run's value is NaN or infinite.
    NonFinite {
        run: usize,
        what: &'static str,
        value: f64,
    },
    /// Every run has the same NEC: the slope is undetermined.
    EqualNec { nec_j: f64 },
    /// The runs do not share one fuel heating value (they are not runs of the same vehicle's fuel).
    MixedLhv { first: f64, run: usize, value: f64 },
    /// A plan with no initial SOC, an initial SOC outside [0, 1], or a nominal index outside the list.
    BadPlan(String),
}

impl fmt::Display for ChargeBalanceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ChargeBalanceError::TooFewRuns { runs } => write!(
                f,
                "charge-balance regression: {runs} run(s), at least 2 are needed for a line"
            ),
            ChargeBalanceError::NonFinite { run, what, value } => write!(
                f,
                "charge-balance regression: run {run} has {what} = {value}, not a finite number"
            ),
            ChargeBalanceError::EqualNec { nec_j } => write!(
                f,
                "charge-balance regression: every run has the same NEC ({nec_j} J), the slope of fuel against NEC \
                 is undetermined"
            ),
            ChargeBalanceError::MixedLhv { first, run, value } => write!(
                f,
                "charge-balance regression: run {run} has fuel_lhv_j_per_kg = {value}, run 0 has {first}: not the \
                 same fuel"
            ),
            ChargeBalanceError::BadPlan(why) => write!(f, "charge-balance plan: {why}"),
        }
    }
}

impl std::error::Error for ChargeBalanceError {}

/// An ordinary least-squares line `y = intercept + slope x`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LineFit {
    pub intercept: f64,
    pub slope: f64,
    /// Coefficient of determination, `1 - SSE / SST` (1 when every y is equal: the line through them is exact).
    pub r_squared: f64,
    pub n: usize,
    /// Largest |y - line(x)| over the points.
    pub max_abs_residual: f64,
}

/// Least-squares line through (xs, ys). Refuses fewer than 2 points, non-finite values and equal xs.
pub fn least_squares(xs: &[f64], ys: &[f64]) -> Result<LineFit, ChargeBalanceError> {
    assert_eq!(
        xs.len(),
        ys.len(),
        "least_squares: xs and ys differ in length"
    );
    let n = xs.len();
    if n < 2 {
        return Err(ChargeBalanceError::TooFewRuns { runs: n });
    }
    for (i, (&x, &y)) in xs.iter().zip(ys).enumerate() {
        for (what, value) in [("x", x), ("y", y)] {
            if !value.is_finite() {
                return Err(ChargeBalanceError::NonFinite {
                    run: i,
                    what,
                    value,
                });
            }
        }
    }
    // Centred sums: no cancellation between large means (fuel energies of ~1e7 J) and small deviations.
    let mx = xs.iter().sum::<f64>() / n as f64;
    let my = ys.iter().sum::<f64>() / n as f64;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for (&x, &y) in xs.iter().zip(ys) {
        let (dx, dy) = (x - mx, y - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    if sxx == 0.0 {
        return Err(ChargeBalanceError::EqualNec { nec_j: xs[0] });
    }
    // Equal ys: the line is flat exactly (the centred sums would leave a rounding residue in place of 0).
    let flat = ys.iter().all(|&y| y == ys[0]);
    let slope = if flat { 0.0 } else { sxy / sxx };
    let my = if flat { ys[0] } else { my };
    let syy = if flat { 0.0 } else { syy };
    let intercept = my - slope * mx;
    let mut sse = 0.0;
    let mut max_abs_residual: f64 = 0.0;
    for (&x, &y) in xs.iter().zip(ys) {
        let r = y - (intercept + slope * x);
        sse += r * r;
        max_abs_residual = max_abs_residual.max(r.abs());
    }
    let r_squared = if syy == 0.0 { 1.0 } else { 1.0 - sse / syy };
    Ok(LineFit {
        intercept,
        slope,
        r_squared,
        n,
        max_abs_residual,
    })
}

/// SAE J1711's charge-balance regression of a set of runs of one cycle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct J1711Regression {
    /// g, the line's fuel at NEC = 0: the charge-balanced fuel.
    pub fuel_g_at_zero_nec: f64,
    /// Fuel energy per NEC (dimensionless, usually negative: draining the battery saves fuel). `-slope` is the
    /// S-factor of this strategy on this cycle.
    pub slope: f64,
    /// g of fuel per MJ of NEC (the slope in fuel mass).
    pub slope_g_per_mj: f64,
    /// `-1 / slope`: the efficiency at which this strategy turns fuel into stored charge and back (compare with the
    /// fixed 0.30 of the single-run correction).
    pub implied_equivalence_efficiency: f64,
    pub r_squared: f64,
    /// Number of runs fitted.
    pub runs: usize,
    /// g, largest |fuel - line(NEC)| over the runs.
    pub max_abs_residual_g: f64,
    /// Smallest and largest NEC of the runs as a fraction of their fuel energy.
    pub nec_fraction_min: f64,
    pub nec_fraction_max: f64,
    /// NEC = 0 lies inside the runs' NEC range (interpolated); false: extrapolated.
    pub zero_nec_inside: bool,
    /// How far NEC = 0 lies outside the range, as a fraction of the range's width (0 when inside).
    pub extrapolation: f64,
    /// m, mean distance of the runs (they differ by the speed tracking only).
    pub distance_m: f64,
}

/// J1711's charge-balance method on runs of the same cycle from different initial SOCs (see the module): fuel
/// energy against NEC by least squares, the fuel at NEC = 0. Refuses fewer than 2 runs, non-finite values, runs with
/// different fuel heating values and runs that all have the same NEC.
pub fn j1711_regression(runs: &[BalanceRun]) -> Result<J1711Regression, ChargeBalanceError> {
    if runs.len() < 2 {
        return Err(ChargeBalanceError::TooFewRuns { runs: runs.len() });
    }
    let lhv = runs[0].economy.fuel_lhv_j_per_kg;
    for (i, r) in runs.iter().enumerate() {
        let e = &r.economy;
        for (what, value) in [
            ("fuel_g", e.fuel_g),
            ("battery_energy_j (NEC)", e.battery_energy_j),
            ("distance_m", e.distance_m),
            ("fuel_lhv_j_per_kg", e.fuel_lhv_j_per_kg),
        ] {
            if !value.is_finite() {
                return Err(ChargeBalanceError::NonFinite {
                    run: i,
                    what,
                    value,
                });
            }
        }
        if e.fuel_lhv_j_per_kg != lhv {
            return Err(ChargeBalanceError::MixedLhv {
                first: lhv,
                run: i,
                value: e.fuel_lhv_j_per_kg,
            });
        }
    }
    let xs: Vec<f64> = runs.iter().map(|r| r.economy.battery_energy_j).collect();
    let ys: Vec<f64> = runs.iter().map(|r| r.economy.fuel_g * 1e-3 * lhv).collect();
    let fit = least_squares(&xs, &ys)?;
    let fraction = |r: &BalanceRun| r.economy.battery_energy_j / (r.economy.fuel_g * 1e-3 * lhv);
    let nec_fraction_min = runs.iter().map(fraction).fold(f64::INFINITY, f64::min);
    let nec_fraction_max = runs.iter().map(fraction).fold(f64::NEG_INFINITY, f64::max);
    let (nec_min, nec_max) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        });
    let zero_nec_inside = nec_min <= 0.0 && 0.0 <= nec_max;
    let outside = if zero_nec_inside {
        0.0
    } else {
        nec_min.max(0.0) - nec_max.min(0.0)
    };
    Ok(J1711Regression {
        fuel_g_at_zero_nec: fit.intercept / lhv * 1e3,
        slope: fit.slope,
        slope_g_per_mj: fit.slope / lhv * 1e9,
        implied_equivalence_efficiency: -1.0 / fit.slope,
        r_squared: fit.r_squared,
        runs: fit.n,
        max_abs_residual_g: fit.max_abs_residual / lhv * 1e3,
        nec_fraction_min,
        nec_fraction_max,
        zero_nec_inside,
        extrapolation: outside / (nec_max - nec_min),
        distance_m: runs.iter().map(|r| r.economy.distance_m).sum::<f64>() / runs.len() as f64,
    })
}

/// What [`repeat_until_sustaining`] drove.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RepeatOutcome {
    /// Every repeat in order, each starting at the SOC the previous one ended at.
    pub repeats: Vec<BalanceRun>,
    /// 1-based number of the first charge-sustaining repeat (the last of `repeats`); None: none within the bound.
    pub sustaining_repeat: Option<usize>,
}

impl RepeatOutcome {
    /// The charge-sustaining repeat, if any.
    pub fn sustaining(&self) -> Option<&BalanceRun> {
        self.sustaining_repeat.map(|k| &self.repeats[k - 1])
    }
}

/// Drive the cycle back to back from `soc_start`, each repeat from the previous one's final SOC, until one is
/// charge-sustaining (|NEC| <= 1 % of its fuel energy) or `max_repeats` repeats are done. `first`: a run from
/// `soc_start` already made (it counts as repeat 1). `run(soc_init)` drives one repeat.
pub fn repeat_until_sustaining<E>(
    soc_start: f64,
    max_repeats: usize,
    first: Option<BalanceRun>,
    mut run: impl FnMut(f64) -> Result<BalanceRun, E>,
) -> Result<RepeatOutcome, E> {
    let mut repeats = Vec::new();
    let mut soc = soc_start;
    while repeats.len() < max_repeats {
        let r = match (repeats.is_empty(), first) {
            (true, Some(r)) => r,
            _ => run(soc)?,
        };
        repeats.push(r);
        if r.is_charge_sustaining() {
            let k = repeats.len();
            return Ok(RepeatOutcome {
                repeats,
                sustaining_repeat: Some(k),
            });
        }
        soc = r.soc_final;
    }
    Ok(RepeatOutcome {
        repeats,
        sustaining_repeat: None,
    })
}

/// How a charge-balanced figure was obtained.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    J1711Regression,
    RepeatUntilSustaining,
    /// Repeats in one continuous simulation (the plant's initial SOC cannot be set): [`back_to_back`].
    BackToBack,
    /// No charge-balanced figure: the regression was not usable and no repeat was charge-sustaining.
    None,
}

impl Method {
    pub fn as_str(self) -> &'static str {
        match self {
            Method::J1711Regression => "j1711_regression",
            Method::RepeatUntilSustaining => "repeat_until_sustaining",
            Method::BackToBack => "back_to_back",
            Method::None => "none",
        }
    }
}

/// The runs to make and the thresholds of the choice between the two methods.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BalancePlan {
    /// Initial SOCs of the regression runs.
    ///
    /// Default 0.57, 0.6, 0.63. Centred on the plant's default `soc_init` and the adaptive ECMS's SOC target (0.6),
    /// so a strategy that steers toward its target drains from above and charges from below and the runs bracket
    /// NEC = 0. Close to it because the line is a first-order model: fuel is convex in NEC (charging hard costs
    /// more fuel per joule than charging gently), so the chord through distant points lies above the curve at
    /// NEC = 0 and the intercept overstates the fuel, by an amount that grows with the square of the spread (runs
    /// 0.1 away from 0.6 put the intercept several times farther from the charge-sustaining repeat's fuel than
    /// runs 0.03 away). 0.03 of SOC is about 0.6 MJ of pack energy, several times the 1 % tolerance of the fuel
    /// energy of a cycle, so a strategy whose NEC responds to its SOC still passes the spread criterion, and the
    /// runs stay far inside the usable window [0.3, 0.9], where no SOC limit clips them. Three runs, not two, so
    /// that the R² says whether the points lie on a line.
    pub soc_inits: Vec<f64>,
    /// Index in `soc_inits` of the nominal run: its raw and corrected mpg are reported, and it is the first repeat.
    pub nominal: usize,
    /// Least NEC spread (largest minus smallest NEC fraction of fuel energy) for the regression: 2 %, twice the
    /// J1711 tolerance, so the line is drawn through points that differ by more than what J1711 calls balanced.
    pub min_nec_spread: f64,
    /// Least R² for the regression, 0.9: below it fuel is not a straight function of NEC over the runs (a run
    /// touching a SOC limit, a strategy switching modes) and the intercept means little.
    pub min_r_squared: f64,
    /// Farthest NEC = 0 may lie outside the runs' NEC range, as a fraction of the range's width: 0.5.
    /// Extrapolating half a spread beyond the measured points stays within the SOC range the runs explored.
    pub max_extrapolation: f64,
    /// Least number of runs for the regression (3).
    pub min_runs: usize,
    /// Bound on the repeats ([`MAX_REPEATS`]).
    pub max_repeats: usize,
}

impl Default for BalancePlan {
    fn default() -> Self {
        BalancePlan {
            soc_inits: vec![0.57, 0.6, 0.63],
            nominal: 1,
            min_nec_spread: 2.0 * J1711_NEC_LIMIT,
            min_r_squared: 0.9,
            max_extrapolation: 0.5,
            min_runs: 3,
            max_repeats: MAX_REPEATS,
        }
    }
}

impl BalancePlan {
    /// Refuse a plan that cannot be run: no SOC, a SOC outside [0, 1] or not finite, a nominal index outside.
    pub fn validate(&self) -> Result<(), ChargeBalanceError> {
        if self.soc_inits.is_empty() {
            return Err(ChargeBalanceError::BadPlan("no initial SOC".into()));
        }
        if let Some(s) = self
            .soc_inits
            .iter()
            .find(|s| !(s.is_finite() && (0.0..=1.0).contains(*s)))
        {
            return Err(ChargeBalanceError::BadPlan(format!(
                "initial SOC {s} is outside [0, 1]"
            )));
        }
        if self.nominal >= self.soc_inits.len() {
            return Err(ChargeBalanceError::BadPlan(format!(
                "nominal run {} of {} initial SOCs",
                self.nominal,
                self.soc_inits.len()
            )));
        }
        if self.max_repeats == 0 {
            return Err(ChargeBalanceError::BadPlan("max_repeats is 0".into()));
        }
        Ok(())
    }

    /// Why the regression is not usable (None: it is).
    pub fn regression_refusal(&self, reg: &J1711Regression) -> Option<String> {
        let spread = reg.nec_fraction_max - reg.nec_fraction_min;
        if reg.runs < self.min_runs {
            Some(format!(
                "{} runs, the regression needs {}",
                reg.runs, self.min_runs
            ))
        } else if spread < self.min_nec_spread {
            Some(format!(
                "NEC spread {:.2} % of fuel energy < {:.2} %: NEC hardly depends on the initial SOC",
                100.0 * spread,
                100.0 * self.min_nec_spread
            ))
        } else if reg.r_squared < self.min_r_squared {
            Some(format!(
                "R² {:.3} < {}: fuel is not a line in NEC over the runs",
                reg.r_squared, self.min_r_squared
            ))
        } else if reg.extrapolation > self.max_extrapolation {
            Some(format!(
                "NEC = 0 lies {:.2} range widths outside the runs' NEC ({:+.2} % .. {:+.2} % of fuel energy), more \
                 than {}",
                reg.extrapolation,
                100.0 * reg.nec_fraction_min,
                100.0 * reg.nec_fraction_max,
                self.max_extrapolation
            ))
        } else {
            None
        }
    }
}

/// A charge-balanced result beside the nominal run's raw and corrected economy (summary.json's
/// `charge_balanced`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChargeBalanced {
    pub method: Method,
    /// g, the charge-balanced fuel (None with method `none`).
    pub fuel_g: Option<f64>,
    /// m, the distance the balanced fuel is for.
    pub distance_m: f64,
    /// Miles per US gallon on the balanced fuel (None with method `none`; infinite, written as null, with no fuel).
    pub mpg: Option<f64>,
    /// Raw (fuel-only) and 0.30-corrected mpg of the nominal run, for comparison.
    pub raw_mpg: f64,
    pub corrected_mpg: f64,
    /// Initial SOC of the nominal run.
    pub nominal_soc: f64,
    /// Why this method (and, for `none`, why there is no figure).
    pub reason: String,
    /// The regression of the SOC runs (also when refused, to show why).
    pub regression: Option<J1711Regression>,
    /// The runs from the plan's initial SOCs.
    pub runs: Vec<BalanceRun>,
    /// The back-to-back repeats when the regression was refused (the first is the nominal run).
    pub repeats: Vec<BalanceRun>,
    /// 1-based number of the charge-sustaining repeat.
    pub sustaining_repeat: Option<usize>,
    /// Every run the figure is made of followed the trace (the plan's runs for the regression, the sustaining
    /// repeat for the repeats); `false` also when a run was not rated or there is no figure.
    pub trace_followed: bool,
    /// What the figure could not check, each with why (e.g. the plant has no fuel mass output, its initial SOC
    /// cannot be set); empty when everything was checked.
    #[serde(default)]
    pub not_checked: Vec<String>,
}

impl ChargeBalanced {
    /// One line for the terminal: `"charge-balanced 55.1 mpg (j1711_regression, 3 runs, R² 0.998)"`.
    pub fn summary_line(&self) -> String {
        let line = match (self.method, self.mpg) {
            (Method::J1711Regression, Some(m)) => {
                let r = self.regression.as_ref().expect("regression result");
                format!(
                    "charge-balanced {m:.2} mpg (j1711_regression, {} runs, R² {:.4}, NEC = 0 {})",
                    r.runs,
                    r.r_squared,
                    if r.zero_nec_inside {
                        "inside the runs"
                    } else {
                        "extrapolated"
                    }
                )
            }
            (Method::RepeatUntilSustaining, Some(m)) => format!(
                "charge-balanced {m:.2} mpg (repeat_until_sustaining, repeat {} of the cycle)",
                self.sustaining_repeat.unwrap_or(0)
            ),
            (Method::BackToBack, Some(m)) => format!(
                "charge-balanced {m:.2} mpg (back_to_back, repeat {} of the cycle in one continuous run)",
                self.sustaining_repeat.unwrap_or(0)
            ),
            _ => format!("charge-balanced: none ({})", self.reason),
        };
        if self.not_checked.is_empty() {
            line
        } else {
            format!("{line}; not checked: {}", self.not_checked.join("; "))
        }
    }
}

/// Drive the cycle back to back in one continuous simulation until a repeat is charge-sustaining (|NEC| <= 1 % of
/// its fuel energy), at most `max_repeats` repeats: `next()` drives the next repeat from the state the previous one
/// left. `why` says why this method (it begins the reason). The sustaining repeat's fuel is the figure; without
/// one, the method is `none`. Errors: `max_repeats` 0, or the first error of `next`.
pub fn back_to_back<E: From<ChargeBalanceError>>(
    max_repeats: usize,
    why: &str,
    mut next: impl FnMut() -> Result<BalanceRun, E>,
) -> Result<ChargeBalanced, E> {
    if max_repeats == 0 {
        return Err(ChargeBalanceError::BadPlan("max_repeats is 0".into()).into());
    }
    let mut repeats: Vec<BalanceRun> = Vec::new();
    while repeats.len() < max_repeats {
        let r = next()?;
        repeats.push(r);
        if r.is_charge_sustaining() {
            break;
        }
    }
    let first = repeats[0];
    let last = *repeats.last().expect("at least one repeat");
    let sustaining = last.is_charge_sustaining().then_some(repeats.len());
    let (method, fuel_g, reason) = match sustaining {
        Some(k) => (
            Method::BackToBack,
            Some(last.economy.fuel_g),
            format!(
                "{why}; repeat {k} of one continuous run is charge-sustaining (NEC {:+.2} % of fuel energy)",
                100.0 * last.economy.nec_fraction
            ),
        ),
        None => (
            Method::None,
            None,
            format!(
                "{why}; not charge-sustaining after {} repeats of one continuous run",
                repeats.len()
            ),
        ),
    };
    Ok(ChargeBalanced {
        method,
        fuel_g,
        distance_m: last.economy.distance_m,
        mpg: fuel_g.map(|f| mpg_or_inf(last.economy.distance_m, f)),
        raw_mpg: first.economy.mpg,
        corrected_mpg: first.economy.corrected_mpg,
        nominal_soc: first.soc_initial,
        reason,
        regression: None,
        runs: Vec::new(),
        repeats,
        sustaining_repeat: sustaining,
        trace_followed: sustaining.is_some() && last.trace_followed == Some(true),
        not_checked: Vec::new(),
    })
}

/// Apply the rule of the module: the plan's runs, J1711's regression when it is well conditioned, else repeats
/// from the nominal SOC. `run(soc_init)` drives the cycle once from that initial SOC. Errors: a bad plan, or the
/// first error of `run`.
pub fn charge_balanced<E: From<ChargeBalanceError>>(
    plan: &BalancePlan,
    mut run: impl FnMut(f64) -> Result<BalanceRun, E>,
) -> Result<ChargeBalanced, E> {
    plan.validate()?;
    let runs = plan
        .soc_inits
        .iter()
        .map(|&s| run(s))
        .collect::<Result<Vec<_>, E>>()?;
    let nominal = runs[plan.nominal];
    let regression = j1711_regression(&runs);
    let refusal = match &regression {
        Ok(reg) => plan.regression_refusal(reg),
        Err(e) => Some(e.to_string()),
    };
    let regression = regression.ok();
    let mut out = ChargeBalanced {
        method: Method::None,
        fuel_g: None,
        distance_m: nominal.economy.distance_m,
        mpg: None,
        raw_mpg: nominal.economy.mpg,
        corrected_mpg: nominal.economy.corrected_mpg,
        nominal_soc: plan.soc_inits[plan.nominal],
        reason: String::new(),
        regression,
        runs,
        repeats: Vec::new(),
        sustaining_repeat: None,
        trace_followed: false,
        not_checked: Vec::new(),
    };
    match (regression, refusal) {
        (Some(reg), None) => {
            out.method = Method::J1711Regression;
            out.fuel_g = Some(reg.fuel_g_at_zero_nec);
            out.distance_m = reg.distance_m;
            out.reason = format!(
                "NEC spread {:.2} % of fuel energy, R² {:.4}, NEC = 0 {}",
                100.0 * (reg.nec_fraction_max - reg.nec_fraction_min),
                reg.r_squared,
                if reg.zero_nec_inside {
                    "inside the runs".to_string()
                } else {
                    format!("extrapolated by {:.2} range widths", reg.extrapolation)
                }
            );
        }
        (_, refusal) => {
            let why = refusal.unwrap_or_default();
            let rep = repeat_until_sustaining(
                out.nominal_soc,
                plan.max_repeats,
                Some(nominal),
                &mut run,
            )?;
            match rep.sustaining() {
                Some(r) => {
                    out.method = Method::RepeatUntilSustaining;
                    out.fuel_g = Some(r.economy.fuel_g);
                    out.distance_m = r.economy.distance_m;
                    out.reason = format!(
                        "regression not used ({why}); repeat {} is charge-sustaining (NEC {:+.2} % of fuel energy)",
                        rep.sustaining_repeat.unwrap_or(0),
                        100.0 * r.economy.nec_fraction
                    );
                }
                None => {
                    out.reason = format!(
                        "regression not used ({why}); not charge-sustaining after {} repeats",
                        rep.repeats.len()
                    );
                }
            }
            out.sustaining_repeat = rep.sustaining_repeat;
            out.repeats = rep.repeats;
        }
    }
    out.mpg = out.fuel_g.map(|f| mpg_or_inf(out.distance_m, f));
    let followed = |r: &BalanceRun| r.trace_followed == Some(true);
    out.trace_followed = match out.method {
        Method::J1711Regression => out.runs.iter().all(followed),
        Method::RepeatUntilSustaining | Method::BackToBack => out
            .sustaining_repeat
            .and_then(|i| out.repeats.get(i - 1))
            .is_some_and(followed),
        Method::None => false,
    };
    Ok(out)
}

fn mpg_or_inf(distance_m: f64, fuel_g: f64) -> f64 {
    if fuel_g <= 0.0 {
        f64::INFINITY
    } else {
        mpg(distance_m, fuel_g)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::economy::DEFAULT_EQUIVALENCE_EFFICIENCY as ETA;

    const LHV: f64 = 42.6e6;

    fn run(soc_initial: f64, soc_final: f64, fuel_g: f64, nec_j: f64) -> BalanceRun {
        BalanceRun {
            trace_followed: Some(true),
            soc_initial,
            soc_final,
            economy: FuelEconomy::new(fuel_g, 12_000.0, nec_j, LHV, ETA),
        }
    }

    /// Fuel of a synthetic strategy: fuel energy = e0 + slope * NEC.
    fn on_line(e0: f64, slope: f64, nec: f64) -> f64 {
        (e0 + slope * nec) / LHV * 1e3
    }

    #[test]
    fn exact_line_is_recovered() {
        // Fuel energy 12.78 MJ at NEC = 0, slope -2.5 (the strategy trades at 0.4): three runs at NEC -1, 0.5, 2 MJ.
        let (e0, k) = (12.78e6, -2.5);
        let runs: Vec<_> = [-1e6, 0.5e6, 2e6]
            .iter()
            .map(|&n| run(0.6, 0.6, on_line(e0, k, n), n))
            .collect();
        let r = j1711_regression(&runs).unwrap();
        assert!((r.fuel_g_at_zero_nec - 300.0).abs() < 1e-10, "{r:?}");
        assert!((r.slope - k).abs() < 1e-12, "{r:?}");
        assert!((r.implied_equivalence_efficiency - 0.4).abs() < 1e-12);
        // -2.5 J of fuel per J of NEC = -2.5e6 J per MJ = 2.5e6 / 42.6e6 kg = 58.685... g per MJ.
        assert!((r.slope_g_per_mj + 2.5e9 / LHV).abs() < 1e-9, "{r:?}");
        assert!((r.r_squared - 1.0).abs() < 1e-12);
        assert!(r.max_abs_residual_g < 1e-9);
        assert_eq!(r.runs, 3);
        assert!(r.zero_nec_inside);
        assert_eq!(r.extrapolation, 0.0);
        assert_eq!(r.distance_m, 12_000.0);
        // NEC fractions: -1 MJ / (12.78 + 2.5) MJ and 2 MJ / (12.78 - 5) MJ.
        assert!((r.nec_fraction_min + 1e6 / 15.28e6).abs() < 1e-12);
        assert!((r.nec_fraction_max - 2e6 / 7.78e6).abs() < 1e-12);
    }

    #[test]
    fn noisy_points_give_the_hand_computed_fit() {
        // x = -2, -1, 1, 2; y = 1, 2, 2, 5: means 0 and 2.5, Sxx = 10, Sxy = 3 + 0.5 - 0.5 + 5 = 8, Syy = 9.
        // slope 0.8, intercept 2.5, residuals 0.1, 0.3, -1.3, 0.9, SSE 2.6, R² = 1 - 2.6/9 = 64/90.
        let f = least_squares(&[-2.0, -1.0, 1.0, 2.0], &[1.0, 2.0, 2.0, 5.0]).unwrap();
        assert!((f.slope - 0.8).abs() < 1e-15, "{f:?}");
        assert!((f.intercept - 2.5).abs() < 1e-15, "{f:?}");
        assert!((f.r_squared - 64.0 / 90.0).abs() < 1e-15, "{f:?}");
        assert!((f.max_abs_residual - 1.3).abs() < 1e-14, "{f:?}");
        assert_eq!(f.n, 4);
        // The same numbers in the regression's units: NEC in MJ, fuel energy in MJ above 12 MJ.
        let runs: Vec<_> = [(-2.0, 1.0), (-1.0, 2.0), (1.0, 2.0), (2.0, 5.0)]
            .iter()
            .map(|&(x, y)| run(0.6, 0.6, (12.0 + y) * 1e6 / LHV * 1e3, x * 1e6))
            .collect();
        let r = j1711_regression(&runs).unwrap();
        assert!(
            (r.fuel_g_at_zero_nec - 14.5e6 / LHV * 1e3).abs() < 1e-9,
            "{r:?}"
        );
        assert!((r.slope - 0.8).abs() < 1e-12);
        assert!((r.r_squared - 64.0 / 90.0).abs() < 1e-12);
        assert!((r.max_abs_residual_g - 1.3e6 / LHV * 1e3).abs() < 1e-9);
    }

    #[test]
    fn extrapolation_is_measured() {
        // NEC 1 and 3 MJ: zero lies 1 MJ below a 2 MJ wide range, half a width.
        let runs: Vec<_> = [1e6, 3e6]
            .iter()
            .map(|&n| run(0.6, 0.6, on_line(12e6, -3.0, n), n))
            .collect();
        let r = j1711_regression(&runs).unwrap();
        assert!(!r.zero_nec_inside);
        assert!((r.extrapolation - 0.5).abs() < 1e-15);
        assert!((r.fuel_g_at_zero_nec - 12e6 / LHV * 1e3).abs() < 1e-9);
    }

    #[test]
    fn degenerate_input_is_refused() {
        let one = [run(0.6, 0.6, 300.0, 0.0)];
        assert_eq!(
            j1711_regression(&one),
            Err(ChargeBalanceError::TooFewRuns { runs: 1 })
        );
        assert_eq!(
            j1711_regression(&[]),
            Err(ChargeBalanceError::TooFewRuns { runs: 0 })
        );
        let equal = [run(0.5, 0.49, 300.0, 1e5), run(0.7, 0.69, 310.0, 1e5)];
        let e = j1711_regression(&equal).unwrap_err();
        assert_eq!(e, ChargeBalanceError::EqualNec { nec_j: 1e5 });
        assert!(e.to_string().contains("same NEC"), "{e}");
        let nan = [run(0.5, 0.5, 300.0, 0.0), run(0.7, 0.7, f64::NAN, 1e5)];
        let e = j1711_regression(&nan).unwrap_err();
        assert!(
            matches!(
                e,
                ChargeBalanceError::NonFinite {
                    run: 1,
                    what: "fuel_g",
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(e.to_string().contains("run 1 has fuel_g = NaN"), "{e}");
        let inf = [
            run(0.5, 0.5, 300.0, f64::INFINITY),
            run(0.7, 0.7, 300.0, 1e5),
        ];
        assert!(matches!(
            j1711_regression(&inf),
            Err(ChargeBalanceError::NonFinite { run: 0, .. })
        ));
        let mut mixed = [run(0.5, 0.5, 300.0, 0.0), run(0.7, 0.7, 300.0, 1e5)];
        mixed[1].economy.fuel_lhv_j_per_kg = 43e6;
        assert!(matches!(
            j1711_regression(&mixed),
            Err(ChargeBalanceError::MixedLhv { run: 1, .. })
        ));
        // Equal fuel (a strategy that ignores SOC): the line is flat exactly, not a rounding residue.
        let flat = least_squares(&[1.1e5, 2.3e5, 3.7e5], &[15.5e6; 3]).unwrap();
        assert_eq!(
            (flat.slope, flat.intercept, flat.r_squared),
            (0.0, 15.5e6, 1.0)
        );
        assert!(matches!(
            least_squares(&[1.0], &[2.0]),
            Err(ChargeBalanceError::TooFewRuns { runs: 1 })
        ));
    }

    /// A strategy that charges a fixed 0.02 of SOC per repeat (2 % of its fuel energy) until SOC 0.64, where the pack
    /// caps it and it turns charge-sustaining.
    fn walking(calls: &mut Vec<f64>, soc: f64) -> Result<BalanceRun, ChargeBalanceError> {
        calls.push(soc);
        let fuel = 300.0;
        let fuel_energy = fuel * 1e-3 * LHV;
        if soc >= 0.639 {
            Ok(run(soc, soc - 0.0001, fuel, 0.005 * fuel_energy))
        } else {
            Ok(run(soc, soc + 0.02, fuel, -0.02 * fuel_energy))
        }
    }

    #[test]
    fn repeats_stop_at_the_first_sustaining_one() {
        let mut calls = Vec::new();
        let out = repeat_until_sustaining(0.6, 10, None, |s| walking(&mut calls, s)).unwrap();
        // 0.60 -> 0.62 -> 0.64 (not sustaining), the third from 0.64 is.
        assert_eq!(out.sustaining_repeat, Some(3));
        assert_eq!(out.repeats.len(), 3);
        assert_eq!(calls.len(), 3);
        for (c, want) in calls.iter().zip([0.6, 0.62, 0.64]) {
            assert!((c - want).abs() < 1e-12, "{calls:?}");
        }
        // The SOC is carried over: each repeat starts where the previous ended.
        for w in out.repeats.windows(2) {
            assert_eq!(w[1].soc_initial, w[0].soc_final);
        }
        let s = out.sustaining().unwrap();
        assert!(s.is_charge_sustaining() && s.economy.nec_fraction.abs() <= J1711_NEC_LIMIT);
        assert!(out.repeats[..2].iter().all(|r| !r.is_charge_sustaining()));

        // A run already made counts as repeat 1 and is not driven again.
        let mut calls = Vec::new();
        let first = walking(&mut Vec::new(), 0.6).unwrap();
        let out =
            repeat_until_sustaining(0.6, 10, Some(first), |s| walking(&mut calls, s)).unwrap();
        assert_eq!(out.sustaining_repeat, Some(3));
        assert_eq!(calls.len(), 2);
    }

    #[test]
    fn repeats_give_up_at_the_bound() {
        let mut n = 0;
        let out = repeat_until_sustaining(0.6, 7, None, |s| {
            n += 1;
            // Always drains 5 % of its fuel energy: never sustaining.
            Ok::<_, ChargeBalanceError>(run(s, s - 0.01, 300.0, 0.05 * 300e-3 * LHV))
        })
        .unwrap();
        assert_eq!(n, 7);
        assert_eq!(out.repeats.len(), 7);
        assert_eq!(out.sustaining_repeat, None);
        assert!(out.sustaining().is_none());
        assert!((out.repeats[6].soc_initial - 0.54).abs() < 1e-12);
        // Errors of a run stop the repeats.
        let e = repeat_until_sustaining(0.6, 7, None, |_| {
            Err::<BalanceRun, _>(ChargeBalanceError::BadPlan("boom".into()))
        });
        assert!(e.is_err());
    }

    #[test]
    fn rule_uses_the_regression_when_it_is_well_conditioned() {
        // A SOC-steering strategy: NEC = 10 MJ x (soc - 0.58), fuel energy = 12 MJ - 2.5 NEC.
        let mut socs = Vec::new();
        let out = charge_balanced(&BalancePlan::default(), |s| {
            socs.push(s);
            let nec = 10e6 * (s - 0.58);
            Ok::<_, ChargeBalanceError>(run(s, s - nec / 19e6, on_line(12e6, -2.5, nec), nec))
        })
        .unwrap();
        assert_eq!(socs, [0.57, 0.6, 0.63]);
        assert_eq!(out.method, Method::J1711Regression);
        let want = 12e6 / LHV * 1e3;
        assert!((out.fuel_g.unwrap() - want).abs() < 1e-9, "{out:?}");
        assert!((out.mpg.unwrap() - mpg(12_000.0, want)).abs() < 1e-9);
        assert_eq!(out.runs.len(), 3);
        assert!(out.repeats.is_empty());
        // Raw and corrected mpg of the nominal (0.6) run are kept.
        assert_eq!(out.raw_mpg, out.runs[1].economy.mpg);
        assert_eq!(out.corrected_mpg, out.runs[1].economy.corrected_mpg);
        assert!(
            out.summary_line().contains("j1711_regression"),
            "{}",
            out.summary_line()
        );
        let json = serde_json::to_value(&out).unwrap();
        assert_eq!(json["method"], "j1711_regression");
    }

    #[test]
    fn rule_falls_back_to_repeats_without_nec_spread() {
        // NEC independent of the initial SOC (fixed-factor ECMS): charges 2 % per cycle until SOC 0.64.
        // Runs from 0.5, 0.55 and 0.6 all charge the same: no line.
        let plan = BalancePlan {
            soc_inits: vec![0.5, 0.55, 0.6],
            nominal: 2,
            ..BalancePlan::default()
        };
        let mut calls = Vec::new();
        let out = charge_balanced(&plan, |s| walking(&mut calls, s)).unwrap();
        assert_eq!(out.method, Method::RepeatUntilSustaining, "{}", out.reason);
        assert!(out.reason.contains("same NEC"), "{}", out.reason);
        assert!(out.regression.is_none());
        // 3 SOC runs, then 2 more repeats from 0.62 and 0.64 (the 0.6 run is repeat 1).
        assert_eq!(calls.len(), 5);
        assert_eq!(out.sustaining_repeat, Some(3));
        assert_eq!(out.fuel_g, Some(300.0));
        let json = serde_json::to_value(&out).unwrap();
        assert_eq!(json["method"], "repeat_until_sustaining");

        // NEC that varies by less than 2 % of fuel energy over the SOC runs: the regression is reported, not used.
        let out = charge_balanced(&BalancePlan::default(), |s| {
            let nec = (0.005 + 0.01 * (s - 0.6)) * 300e-3 * LHV;
            Ok::<_, ChargeBalanceError>(run(s, s, 300.0 - 10.0 * (s - 0.6), nec))
        })
        .unwrap();
        assert_eq!(out.method, Method::RepeatUntilSustaining, "{}", out.reason);
        assert!(out.reason.contains("NEC spread"), "{}", out.reason);
        assert!(
            out.regression.is_some(),
            "the refused regression is reported"
        );
        assert_eq!(out.sustaining_repeat, Some(1));
        assert_eq!(out.fuel_g, Some(300.0));

        // Never sustaining: method none, no figure, the bound named.
        let plan = BalancePlan {
            max_repeats: 4,
            ..BalancePlan::default()
        };
        let out = charge_balanced(&plan, |s| {
            Ok::<_, ChargeBalanceError>(run(s, s - 0.01, 300.0, 0.05 * 300e-3 * LHV))
        })
        .unwrap();
        assert_eq!(out.method, Method::None);
        assert_eq!((out.fuel_g, out.mpg), (None, None));
        assert_eq!(out.repeats.len(), 4);
        assert!(
            out.reason.contains("not charge-sustaining after 4 repeats"),
            "{}",
            out.reason
        );
        assert!(out.summary_line().contains("none"));
        assert_eq!(serde_json::to_value(&out).unwrap()["method"], "none");
    }

    #[test]
    fn rule_refuses_a_far_extrapolation_and_a_bad_plan() {
        // NEC varies with SOC but stays far from zero (4..8 % of fuel): zero lies a full width outside.
        let plan = BalancePlan::default();
        let reg = j1711_regression(
            &[0.04, 0.06, 0.08].map(|f| run(0.6, 0.6, 300.0 + 100.0 * f, f * 300e-3 * LHV)),
        )
        .unwrap();
        assert!(reg.extrapolation > 0.5);
        assert!(plan.regression_refusal(&reg).unwrap().contains("outside"));
        for bad in [
            BalancePlan {
                soc_inits: vec![],
                ..BalancePlan::default()
            },
            BalancePlan {
                soc_inits: vec![0.5, 1.2],
                ..BalancePlan::default()
            },
            BalancePlan {
                nominal: 3,
                ..BalancePlan::default()
            },
        ] {
            let e = charge_balanced(&bad, |s| Ok(run(s, s, 300.0, 0.0))).unwrap_err();
            assert!(matches!(e, ChargeBalanceError::BadPlan(_)), "{e:?}");
        }
    }

    #[test]
    fn back_to_back_scores_the_first_sustaining_repeat() {
        // A strategy that drains 3 % of its fuel energy per repeat until the pack's floor, where it balances.
        let nec = [0.03, 0.03, 0.002];
        let mut k = 0;
        let cb =
            back_to_back::<ChargeBalanceError>(MAX_REPEATS, "initial SOC not settable", || {
                let f = nec[k];
                k += 1;
                Ok(run(
                    0.6 - 0.1 * k as f64,
                    0.5 - 0.1 * k as f64,
                    300.0 + k as f64,
                    f * 300e-3 * LHV,
                ))
            })
            .unwrap();
        assert_eq!(cb.method, Method::BackToBack);
        assert_eq!(cb.sustaining_repeat, Some(3));
        assert_eq!(cb.repeats.len(), 3);
        assert_eq!(cb.fuel_g, Some(303.0));
        assert_eq!(cb.nominal_soc, 0.5, "the first repeat's own start");
        assert!(cb.trace_followed && cb.runs.is_empty() && cb.regression.is_none());
        assert!(
            cb.reason.starts_with("initial SOC not settable; repeat 3"),
            "{}",
            cb.reason
        );
        assert!(
            cb.summary_line().contains("back_to_back, repeat 3"),
            "{}",
            cb.summary_line()
        );
        // never sustaining: no figure after the bound
        let cb = back_to_back::<ChargeBalanceError>(4, "why", || {
            Ok(run(0.6, 0.5, 300.0, 0.05 * 300e-3 * LHV))
        })
        .unwrap();
        assert_eq!(
            (cb.method, cb.fuel_g, cb.repeats.len()),
            (Method::None, None, 4)
        );
        assert!(!cb.trace_followed);
        assert!(
            back_to_back::<ChargeBalanceError>(0, "why", || Ok(run(0.6, 0.6, 1.0, 0.0))).is_err()
        );
    }
}
