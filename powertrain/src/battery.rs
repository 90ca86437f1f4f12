//! Battery pack: Rint model of `cells_series x cells_parallel` cells (eqs 22-24).
//!
//! `U = Uoc - I*R`, terminal power `P = U*I`, so `I = 2P / (Uoc + sqrt(Uoc² - 4RP))` (the root that is continuous
//! through P = 0), with R the discharge or charge resistance by the sign of P. SOC' = -I/Q.
//! Limits: |I| <= `battery_current_max` (and I <= Uoc/2R, the matched load); no discharge below `soc_min` and no
//! charge above `soc_max`: the current allowed over a sub-step `dt` is also bounded by `(soc - soc_min) * Q / dt`
//! (resp. `(soc_max - soc) * Q / dt`), so SOC approaches the window edge without crossing it.

use crate::float;
use crate::maps::Maps;
use crate::params::PlantParams;
use crate::units::S_PER_H;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Battery {
    pub cells_series: f64,
    pub cells_parallel: f64,
    /// C (A.s), pack capacity Q.
    pub capacity: f64,
    inv_capacity: f64,
    /// A.
    pub current_max: f64,
    pub soc_min: f64,
    pub soc_max: f64,
    /// Cell-to-pack resistance factor `cells_series / cells_parallel`, times `battery_resistance_scale`.
    resistance_factor: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BatteryState {
    pub soc: f64,
}

/// The pack at one SOC: open-circuit voltage, resistances and the terminal-power window for the next `dt`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BatteryAtSoc {
    /// V, pack.
    pub ocv: f64,
    /// Ω, pack, discharging.
    pub r_dis: f64,
    /// Ω, pack, charging.
    pub r_chg: f64,
    /// W >= 0, largest discharge terminal power.
    pub p_max: f64,
    /// W <= 0, largest charge terminal power (most negative).
    pub p_min: f64,
}

impl Battery {
    pub fn new(p: &PlantParams) -> Battery {
        Battery {
            cells_series: p.cells_series as f64,
            cells_parallel: p.cells_parallel as f64,
            capacity: p.cell_capacity * p.cells_parallel as f64 * S_PER_H,
            inv_capacity: 1.0 / (p.cell_capacity * p.cells_parallel as f64 * S_PER_H),
            current_max: p.battery_current_max,
            soc_min: p.soc_min,
            soc_max: p.soc_max,
            resistance_factor: p.cells_series as f64 / p.cells_parallel as f64
                * p.battery_resistance_scale,
        }
    }

    /// Pack voltage, resistances and power window at `soc` for a sub-step of `dt` seconds.
    #[inline(always)]
    pub fn at_soc(&self, maps: &Maps, soc: f64, dt: f64) -> BatteryAtSoc {
        self.at_soc_from(maps, soc, dt, &mut 0)
    }

    /// [`Self::at_soc`] with a cell hint on the SOC axis ([`crate::maps::Axis::locate_from`]).
    #[inline(always)]
    pub fn at_soc_from(&self, maps: &Maps, soc: f64, dt: f64, hint: &mut usize) -> BatteryAtSoc {
        let (ocv, rd, rc) = maps.battery.eval_from(soc, hint);
        let ocv = ocv * self.cells_series;
        let k = self.resistance_factor;
        let (r_dis, r_chg) = (rd * k, rc * k);
        // Current bounds; the divisions are only taken when a bound can bind.
        let (q_dis, q_chg) = (
            float::max(soc - self.soc_min, 0.0) * self.capacity,
            float::max(self.soc_max - soc, 0.0) * self.capacity,
        );
        let i_max_dt = self.current_max * dt;
        let mut i_dis = if q_dis < i_max_dt {
            q_dis / dt
        } else {
            self.current_max
        };
        if 2.0 * r_dis * i_dis > ocv {
            i_dis = 0.5 * ocv / r_dis;
        }
        let i_chg = if q_chg < i_max_dt {
            q_chg / dt
        } else {
            self.current_max
        };
        BatteryAtSoc {
            ocv,
            r_dis,
            r_chg,
            p_max: ocv * i_dis - r_dis * i_dis * i_dis,
            p_min: -(ocv * i_chg + r_chg * i_chg * i_chg),
        }
    }

    /// Current \[A\] (positive = discharge) and the resistance used, for terminal power `p` \[W\].
    #[inline(always)]
    pub fn current(&self, b: &BatteryAtSoc, p: f64) -> (f64, f64) {
        let r = if p >= 0.0 { b.r_dis } else { b.r_chg };
        let disc = float::max(b.ocv * b.ocv - 4.0 * r * p, 0.0);
        (2.0 * p / (b.ocv + disc.sqrt()), r)
    }

    /// dSOC/dt [1/s] at current `i` (eq 22).
    #[inline(always)]
    pub fn soc_rate(&self, i: f64) -> f64 {
        -i * self.inv_capacity
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rint_current_solves_the_power_equation() {
        let maps = Maps::embedded();
        let b = Battery::new(&PlantParams::default());
        let s = b.at_soc(&maps, 0.6, 0.1);
        assert!(
            (s.ocv / 250.0 - 3.3).abs() < 0.05,
            "cell OCV {}",
            s.ocv / 250.0
        );
        assert!((s.r_dis - 1.35).abs() < 0.2, "pack R {}", s.r_dis);
        for p in [-60e3, -1.0, 0.0, 1.0, 50e3, s.p_max] {
            let (i, r) = b.current(&s, p);
            let u = s.ocv - i * r;
            assert!((u * i - p).abs() < 1e-6 * (1.0 + p.abs()), "p={p}");
        }
        let (i, _) = b.current(&s, s.p_max);
        assert!((i - 200.0).abs() < 1e-6);
        // SOC window: nothing out at soc_min, nothing in at soc_max.
        assert_eq!(b.at_soc(&maps, 0.3, 0.1).p_max, 0.0);
        assert_eq!(b.at_soc(&maps, 0.9, 0.1).p_min, 0.0);
    }
}
