//! SOC-corrected fuel economy, for every run that reports mpg.
//!
//! # Net battery energy (NEC)
//!
//! `battery_energy_j` is the **chemical (open-circuit) energy the cells gave** over the run, positive = the battery
//! was drained: `NEC = ∫ Uoc(SOC) I dt = Q ∫_{SOC_end}^{SOC_start} Uoc(s) ds` for the Rint pack (SOC' = -I/Q).
//! Why this and not the integral of terminal power: the chemical energy is a function of the two SOCs only, so a
//! run that returns to its initial SOC has NEC = 0 exactly, however hard it cycled the battery. The terminal-power
//! integral also contains the I²R losses of the run (`∫ P dt = NEC - ∫ I²R dt`): a charge-balanced run would look
//! as if it had charged the battery, and be credited with fuel for energy that is not stored anywhere (the losses
//! were already paid for with fuel during the run). It is also what SAE J1711 measures (ampere-hours times the
//! nominal voltage: the same thing for a flat OCV). [`battery_energy_from_soc`] computes it exactly (the OCV table
//! is piecewise linear in SOC, integrated segment by segment), so a master that only sees the SOC output of a plant
//! FMU gets the same number as the plant's own energy ledger (`EnergyLedger::battery_chemical`, up to the plant's
//! Euler step).
//!
//! # Charge-sustaining criterion
//!
//! SAE J1711: a charge-sustaining test is valid when |NEC| is at most 1 % of the fuel energy (`fuel_g * LHV`).
//! [`FuelEconomy::nec_flag`] is set when it is exceeded; the corrected figure is then the one to compare.
//!
//! # Correction
//!
//! `corrected_fuel_g = fuel_g + NEC / (eta_eq * LHV)`: energy taken from the battery is charged as fuel burnt at
//! the equivalence efficiency `eta_eq` (energy put into it is credited the same way). The default
//! [`DEFAULT_EQUIVALENCE_EFFICIENCY`] is a fixed, documented number, the same for every strategy (so a ranking never
//! depends on a strategy's own engine efficiency), calibrated on the DP optimum: see its documentation.
//! `corrected_mpg` is computed from `corrected_fuel_g`.

use hevsim_powertrain::powertrain::Powertrain;
use hevsim_powertrain::units::{mpg, G_PER_US_GALLON, L_PER_US_GALLON};
use serde::{Deserialize, Serialize};

/// SAE J1711 charge-sustaining criterion: |NEC| / fuel energy at most 1 %.
pub const J1711_NEC_LIMIT: f64 = 0.01;

/// Equivalence efficiency of the correction: 1 J of chemical battery energy = 1 / (0.30 x LHV) kg of fuel.
///
/// Calibration: the DP of this crate on the quasi-static model of the shipped vehicle (default options: 2001 SOC
/// points, full action set, final SOC within 0.005 of 0.6) values initial charge at 1495 g (UDDS), 1533 g (HWFET)
/// and 1489 g (WLTC Class 3b) of fuel per unit SOC: the optimal strategy turns fuel into stored chemical energy,
/// and stored energy back into saved fuel, at an efficiency of 0.303, 0.296 and 0.305 (0.305, 0.296, 0.306 with a
/// raw-fuel objective; `cargo run --release -p hevsim-optimal --example accuracy`). At 0.30 the correction prices
/// charge the way the optimum itself does on all three cycles (within 2 %): the DP's corrected fuel hardly depends
/// on where in its terminal window it ends (raw-fuel and corrected objectives differ by 0.26 g on UDDS), and no
/// strategy beats the DP bound by draining or over-charging the battery (tested on the three cycles). The mean
/// engine efficiency of the run, the other usual choice, happens to be close in the DP runs (0.297..0.305), but it
/// depends on the strategy being judged (an inefficient engine would earn a larger credit for the charge it stored,
/// and pay more for what it drained) and it leaves out the EM and battery losses between crankshaft and cells; a
/// fixed figure keeps the correction the same for every strategy and every report.
pub const DEFAULT_EQUIVALENCE_EFFICIENCY: f64 = 0.30;

/// Fuel-only and SOC-corrected economy of one run, side by side (serialisable for summary.json).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FuelEconomy {
    /// g of fuel burnt.
    pub fuel_g: f64,
    /// m driven.
    pub distance_m: f64,
    /// J/kg, fuel lower heating value used.
    pub fuel_lhv_j_per_kg: f64,
    /// J, `fuel_g * LHV`.
    pub fuel_energy_j: f64,
    /// J, NEC: chemical energy the battery gave over the run (positive = drained, negative = charged).
    pub battery_energy_j: f64,
    /// NEC / fuel energy (signed; infinite when no fuel was burnt and NEC != 0, 0 when both are 0).
    pub nec_fraction: f64,
    /// |NEC| > 1 % of the fuel energy (SAE J1711): not a valid charge-sustaining result on fuel alone.
    pub nec_flag: bool,
    /// Efficiency at which the NEC is converted to fuel.
    pub equivalence_efficiency: f64,
    /// g added to the fuel (negative when the battery was charged): `NEC / (eta_eq * LHV)`.
    pub fuel_correction_g: f64,
    /// g, `fuel_g + fuel_correction_g`.
    pub corrected_fuel_g: f64,
    /// Fuel-only miles per US gallon (infinite with no fuel).
    pub mpg: f64,
    /// Miles per US gallon on the corrected fuel (infinite when the corrected fuel is <= 0).
    pub corrected_mpg: f64,
}

impl FuelEconomy {
    /// From the run's fuel \[g\], distance \[m\], NEC \[J\] (chemical energy out of the battery, see the module), fuel
    /// LHV \[J/kg\] and the equivalence efficiency (e.g. [`DEFAULT_EQUIVALENCE_EFFICIENCY`]).
    pub fn new(
        fuel_g: f64,
        distance_m: f64,
        battery_energy_j: f64,
        fuel_lhv_j_per_kg: f64,
        equivalence_efficiency: f64,
    ) -> FuelEconomy {
        let fuel_energy_j = fuel_g * 1e-3 * fuel_lhv_j_per_kg;
        let nec_fraction = if battery_energy_j == 0.0 {
            0.0
        } else {
            battery_energy_j / fuel_energy_j
        };
        let fuel_correction_g =
            battery_energy_j / (equivalence_efficiency * fuel_lhv_j_per_kg) * 1e3;
        let corrected_fuel_g = fuel_g + fuel_correction_g;
        FuelEconomy {
            fuel_g,
            distance_m,
            fuel_lhv_j_per_kg,
            fuel_energy_j,
            battery_energy_j,
            nec_fraction,
            // NaN (no fuel and no NEC cannot give NaN: that case is 0 above) counts as flagged.
            nec_flag: nec_fraction.is_nan() || nec_fraction.abs() > J1711_NEC_LIMIT,
            equivalence_efficiency,
            fuel_correction_g,
            corrected_fuel_g,
            mpg: mpg_or_inf(distance_m, fuel_g),
            corrected_mpg: mpg_or_inf(distance_m, corrected_fuel_g),
        }
    }

    /// [`FuelEconomy::new`] with the NEC from the initial and final SOC of the powertrain's pack
    /// ([`battery_energy_from_soc`]) and the powertrain's LHV.
    pub fn from_soc(
        pt: &Powertrain,
        fuel_g: f64,
        distance_m: f64,
        soc_start: f64,
        soc_end: f64,
        equivalence_efficiency: f64,
    ) -> FuelEconomy {
        FuelEconomy::new(
            fuel_g,
            distance_m,
            battery_energy_from_soc(pt, soc_start, soc_end),
            pt.params.fuel_lhv,
            equivalence_efficiency,
        )
    }

    /// Litres per 100 km on fuel alone and corrected (density from [`G_PER_US_GALLON`]).
    pub fn l_per_100km(&self) -> (f64, f64) {
        let l_per_g = L_PER_US_GALLON / G_PER_US_GALLON;
        let per = |g: f64| g * l_per_g / (self.distance_m / 1e5);
        (per(self.fuel_g), per(self.corrected_fuel_g))
    }

    /// One line for logs and reports: `"54.3 mpg (SOC-corrected 53.1 mpg, NEC +1.2 % of fuel energy: > 1 %)"`.
    pub fn summary_line(&self) -> String {
        format!(
            "{:.1} mpg (SOC-corrected {:.1} mpg, NEC {:+.2} % of fuel energy{})",
            self.mpg,
            self.corrected_mpg,
            100.0 * self.nec_fraction,
            if self.nec_flag {
                ": > 1 %, not charge-sustaining (SAE J1711)"
            } else {
                ""
            }
        )
    }
}

fn mpg_or_inf(distance_m: f64, fuel_g: f64) -> f64 {
    if fuel_g <= 0.0 {
        if distance_m > 0.0 {
            f64::INFINITY
        } else {
            0.0
        }
    } else {
        mpg(distance_m, fuel_g)
    }
}

/// Chemical energy \[J\] the pack gives when its SOC goes from `soc_start` to `soc_end` (positive when it falls):
/// `Q * cells_series * ∫_{soc_end}^{soc_start} OCV_cell(s) ds`, exact for the piecewise-linear OCV table (clamped
/// outside its SOC axis, as the plant evaluates it).
pub fn battery_energy_from_soc(pt: &Powertrain, soc_start: f64, soc_end: f64) -> f64 {
    let t = &pt.maps.battery;
    let ocv_integral = integrate_piecewise_linear(t.soc.points(), &t.ocv, soc_end, soc_start);
    pt.battery.capacity * pt.battery.cells_series * ocv_integral
}

/// `∫_a^b y(x) dx` of the piecewise-linear interpolant through (xs, ys), constant beyond the ends (negative when
/// b < a).
pub fn integrate_piecewise_linear(xs: &[f64], ys: &[f64], a: f64, b: f64) -> f64 {
    if b < a {
        return -integrate_piecewise_linear(xs, ys, b, a);
    }
    if a == b || xs.is_empty() {
        return 0.0;
    }
    let n = xs.len();
    let y_at = |x: f64| -> f64 {
        if x <= xs[0] {
            return ys[0];
        }
        if x >= xs[n - 1] {
            return ys[n - 1];
        }
        let i = xs.partition_point(|&p| p <= x).clamp(1, n - 1) - 1;
        ys[i] + (ys[i + 1] - ys[i]) * (x - xs[i]) / (xs[i + 1] - xs[i])
    };
    // Breakpoints strictly inside (a, b), then trapezoids (exact for a linear integrand on each piece).
    let mut total = 0.0;
    let mut x0 = a;
    let mut y0 = y_at(a);
    for &x in xs.iter().filter(|&&x| x > a && x < b) {
        let y = y_at(x);
        total += 0.5 * (y0 + y) * (x - x0);
        x0 = x;
        y0 = y;
    }
    let yb = y_at(b);
    total + 0.5 * (y0 + yb) * (b - x0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hevsim_powertrain::{Maps, PlantParams};

    #[test]
    fn hand_computed_case_is_exact() {
        // 300 g of fuel over 12 000 m, the battery gave 2.13 MJ, LHV 42.6 MJ/kg, eta_eq 0.25:
        //   fuel energy   = 0.3 kg * 42.6e6 = 12.78e6 J
        //   NEC fraction  = 2.13e6 / 12.78e6 = 1/6 = 0.1666...   (> 1 %: flagged)
        //   correction    = 2.13e6 / (0.25 * 42.6e6) kg = 0.2 kg = 200 g  -> corrected fuel 500 g
        //   mpg           = (12000 / 1609.344) / (300 / 2835) = 34 020 000 / 482 803.2 = 70.463493199714
        //   corrected mpg = 34 020 000 / (1609.344 * 500) = 42.278095919828
        let e = FuelEconomy::new(300.0, 12_000.0, 2.13e6, 42.6e6, 0.25);
        assert_eq!(e.fuel_energy_j, 12.78e6);
        assert!((e.nec_fraction - 1.0 / 6.0).abs() < 1e-15);
        assert!(e.nec_flag);
        assert!((e.fuel_correction_g - 200.0).abs() < 1e-12);
        assert!((e.corrected_fuel_g - 500.0).abs() < 1e-12);
        let miles = 12_000.0 / 1609.344;
        assert!((e.mpg - miles / (300.0 / 2835.0)).abs() < 1e-12);
        assert!((e.mpg - 70.463_493_199_714).abs() < 1e-9, "{}", e.mpg);
        assert!(
            (e.corrected_mpg - 42.278_095_919_828).abs() < 1e-9,
            "{}",
            e.corrected_mpg
        );
        // At the default equivalence (0.30): NEC = 10 % of the fuel energy = 1.278 MJ -> 1.278e6 / (0.3 * 42.6e6)
        // kg = 100 g -> 400 g corrected, 34 020 000 / (1609.344 * 400) = 52.847619899785 mpg.
        let e = FuelEconomy::new(
            300.0,
            12_000.0,
            1.278e6,
            42.6e6,
            DEFAULT_EQUIVALENCE_EFFICIENCY,
        );
        assert!(
            (e.fuel_correction_g - 100.0).abs() < 1e-12,
            "{}",
            e.fuel_correction_g
        );
        assert!(
            (e.corrected_mpg - 52.847_619_899_785).abs() < 1e-9,
            "{}",
            e.corrected_mpg
        );
        // Charged by 0.5 % of the fuel energy: not flagged, a credit.
        let e = FuelEconomy::new(300.0, 12_000.0, -63_900.0, 42.6e6, 0.25);
        assert!((e.nec_fraction + 0.005).abs() < 1e-15);
        assert!(!e.nec_flag);
        assert!(
            (e.fuel_correction_g + 6.0).abs() < 1e-12,
            "{}",
            e.fuel_correction_g
        );
        assert!((e.corrected_fuel_g - 294.0).abs() < 1e-12);
        // Exactly at the 1 % limit: not flagged.
        assert!(!FuelEconomy::new(300.0, 1.0, 127_800.0, 42.6e6, 0.25).nec_flag);
        // No fuel, no NEC: fraction 0; no fuel but drained: flagged, infinite fraction, finite corrected mpg.
        let e = FuelEconomy::new(0.0, 1000.0, 0.0, 42.6e6, 0.25);
        assert_eq!((e.nec_fraction, e.nec_flag), (0.0, false));
        assert!(e.mpg.is_infinite());
        let e = FuelEconomy::new(0.0, 1000.0, 1e5, 42.6e6, 0.25);
        assert!(e.nec_flag && e.nec_fraction.is_infinite() && e.corrected_mpg.is_finite());
        assert!(e.summary_line().contains("not charge-sustaining"));
    }

    #[test]
    fn piecewise_linear_integral_is_exact() {
        let xs = [0.0, 1.0, 3.0];
        let ys = [1.0, 3.0, 1.0];
        // ∫_0^3 = (1+3)/2*1 + (3+1)/2*2 = 2 + 4 = 6
        assert!((integrate_piecewise_linear(&xs, &ys, 0.0, 3.0) - 6.0).abs() < 1e-15);
        // ∫_0.5^2: y(0.5) = 2, y(1) = 3, y(2) = 2: 0.5*(2+3)/2 + 1*(3+2)/2 = 1.25 + 2.5 = 3.75
        assert!((integrate_piecewise_linear(&xs, &ys, 0.5, 2.0) - 3.75).abs() < 1e-15);
        assert!((integrate_piecewise_linear(&xs, &ys, 2.0, 0.5) + 3.75).abs() < 1e-15);
        // Constant beyond the ends: ∫_-1^0 = 1, ∫_3^4 = 1
        assert!((integrate_piecewise_linear(&xs, &ys, -1.0, 0.0) - 1.0).abs() < 1e-15);
        assert!((integrate_piecewise_linear(&xs, &ys, 3.0, 4.0) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn nec_from_soc_matches_the_pack() {
        let pt = Powertrain::new(PlantParams::default(), Maps::embedded_arc());
        // 0.6 -> 0.59: about Q * 250 * OCV(0.595) * 0.01 = 23400 * 250 * 3.3 * 0.01 = 193 kJ
        let e = battery_energy_from_soc(&pt, 0.6, 0.59);
        let (ocv, _, _) = pt.maps.battery.eval(0.595);
        let approx = 6.5 * 3600.0 * 250.0 * ocv * 0.01;
        assert!((e - approx).abs() < 1e-3 * approx, "{e} vs {approx}");
        assert_eq!(battery_energy_from_soc(&pt, 0.6, 0.6), 0.0);
        assert!(
            (battery_energy_from_soc(&pt, 0.5, 0.6) + battery_energy_from_soc(&pt, 0.6, 0.5)).abs()
                < 1e-9
        );
    }
}
