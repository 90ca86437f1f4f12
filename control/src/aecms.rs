//! Adaptive ECMS: ECMS whose equivalence factor follows the state of charge.
//!
//! # The law
//!
//! At a supervisory step with state of charge `soc` (error `e = soc_target - soc`):
//!
//! ```text
//! I_k  = I_{k-1} + e * dt                              (integral of the SOC error, [s])
//! s(t) = clamp(s0 + kp * e + ki * I_k,  s_min, s_max)
//! ```
//!
//! with conditional integration (anti-windup): while the unclamped factor is beyond a bound in the direction the
//! error pushes it, the integral is frozen. `dt` is the supervisory step of the reward constants (1 s).
//!
//! # The equivalent fuel
//!
//! The instantaneous cost is paper eq. 26 with `S_dis = S_chg = s(t)` in place of the fixed 3:
//!
//! ```text
//! m_eq = m_ice + m_bat,   m_bat = (c * s(t) / eta_dis + (1 - c) * s(t) * eta_chg) * P_bat / Q_LHV
//! ```
//!
//! (`c = 1` when discharging). Below the target SOC the factor rises, electric energy becomes dearer and the engine
//! charges; above it the factor falls and the EM assists more. The candidate set, the selection rule (feasibility,
//! meet the demand first, ties) and the model are those of [`crate::ecms`].
//!
//! # Defaults
//!
//! `soc_target` 0.6 (the plant's `soc_init`), `s0` 3.2, `kp` 20, `ki` 0, `s` in [1, 6], electric candidate on,
//! chosen on the quasi-static model of the shipped vehicle (hevsim-optimal's `qss`, 1 N.m grid -100..250 plus the
//! electric candidate): see [`AecmsParams::default`].

use serde::{Deserialize, Serialize};

use crate::ecms::{Ecms, PowertrainModel};
use crate::error::ControlError;
use crate::reward::RewardParams;

/// Constants of the adaptive equivalence factor (see the module documentation for the law).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AecmsParams {
    /// SOC the factor steers to \[1\], in (0, 1). Default 0.6 (= the plant's `soc_init`).
    pub soc_target: f64,
    /// Proportional gain \[1 per unit SOC\], >= 0: `s` rises by `kp * 0.01` per 1 % of SOC below the target.
    pub kp: f64,
    /// Integral gain \[1 per (unit SOC . s)\], >= 0 (0: pure P law).
    pub ki: f64,
    /// Factor at the target SOC \[1\] (the paper's fixed ECMS uses 3).
    pub s0: f64,
    /// Lower bound of the factor \[1\], >= 0.
    pub s_min: f64,
    /// Upper bound of the factor \[1\], >= `s_min`.
    pub s_max: f64,
    /// Also consider the EM torque that meets the whole demand with the engine off ([`crate::ecms`], "Electric
    /// candidate"). Default true: without it the engine never stops while the car moves.
    pub electric_candidate: bool,
}

impl Default for AecmsParams {
    /// Chosen on the quasi-static model (UDDS, HWFET, WLTC Class 3b, from SOC 0.6). `s0 = 3.2`: the fuel value of
    /// charge that the DP optimum implies is 1 J of stored energy per 1/(0.30 LHV) kg of fuel on all three cycles,
    /// i.e. `s / eta_dis = 1/0.30` for terminal energy, `s` about 3.2; with a constant `s` (kp = 0) the best
    /// corrected fuel lies at s = 3.2..3.3 on every cycle. `kp = 20` (1 % of SOC error moves `s` by 0.2) is the
    /// smallest gain that keeps |NEC| below 1 % of the fuel energy (SAE J1711) on all three cycles; smaller gains
    /// save a little corrected fuel but leave WLTC at the J1711 limit (figures in docs/benchmarks.md). The bounds only
    /// matter far from the target (0.1 of SOC error moves `s` by 2).
    fn default() -> Self {
        AecmsParams {
            soc_target: 0.6,
            kp: 20.0,
            ki: 0.0,
            s0: 3.2,
            s_min: 1.0,
            s_max: 6.0,
            electric_candidate: true,
        }
    }
}

impl AecmsParams {
    /// Check every value; the error names the setting (`aecms_<field>`) and its value.
    pub fn validate(&self) -> Result<(), ControlError> {
        let soc = self.soc_target;
        if !(soc.is_finite() && soc > 0.0 && soc < 1.0) {
            return Err(ControlError::setting(
                "aecms_soc_target",
                soc,
                "must be in (0, 1)",
            ));
        }
        for (name, v) in [
            ("aecms_kp", self.kp),
            ("aecms_ki", self.ki),
            ("aecms_s_min", self.s_min),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ControlError::setting(
                    name,
                    v,
                    "must be a finite number >= 0",
                ));
            }
        }
        if !(self.s_max.is_finite() && self.s_max >= self.s_min) {
            return Err(ControlError::setting(
                "aecms_s_max",
                self.s_max,
                format!("must be finite and >= aecms_s_min = {}", self.s_min),
            ));
        }
        if !(self.s0.is_finite() && self.s0 >= self.s_min && self.s0 <= self.s_max) {
            return Err(ControlError::setting(
                "aecms_s0",
                self.s0,
                format!(
                    "must be within [aecms_s_min, aecms_s_max] = [{}, {}]",
                    self.s_min, self.s_max
                ),
            ));
        }
        Ok(())
    }

    /// The factor before clamping for an SOC and an error integral \[s\].
    #[inline]
    pub fn unclamped_factor(&self, soc: f64, integral: f64) -> f64 {
        self.s0 + self.kp * (self.soc_target - soc) + self.ki * integral
    }

    /// `s = clamp(s0 + kp (soc_target - soc) + ki * integral, s_min, s_max)`.
    #[inline]
    pub fn factor(&self, soc: f64, integral: f64) -> f64 {
        self.unclamped_factor(soc, integral)
            .clamp(self.s_min, self.s_max)
    }
}

/// ECMS with the SOC-feedback equivalence factor; keeps the error integral and its own gear estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct AdaptiveEcms {
    params: AecmsParams,
    ecms: Ecms,
    base: RewardParams,
    integral: f64,
    factor: f64,
}

impl AdaptiveEcms {
    /// Over the candidate `torques` \[N.m\]; `base` gives eta_dis, eta_chg, Q_LHV and the step `dt_s` (its S factors
    /// are replaced by `s(t)` at every step).
    pub fn new(torques: Vec<f64>, base: RewardParams, params: AecmsParams) -> Self {
        let mut ecms = Ecms::new(torques, base.clone());
        ecms.set_electric_candidate(params.electric_candidate);
        AdaptiveEcms {
            factor: params.s0,
            ecms,
            base,
            params,
            integral: 0.0,
        }
    }

    pub fn params(&self) -> &AecmsParams {
        &self.params
    }

    /// The candidate torques \[N.m\].
    pub fn torques(&self) -> &[f64] {
        self.ecms.torques()
    }

    /// Start of an episode: integral to 0, factor to `s0`, gear to the model's initial gear.
    pub fn reset(&mut self, model: &dyn PowertrainModel) {
        self.integral = 0.0;
        self.factor = self.params.s0;
        self.ecms.reset(model);
    }

    /// The factor used at the last step (`s0` before the first).
    pub fn factor(&self) -> f64 {
        self.factor
    }

    /// The SOC-error integral \[s\].
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// The gear the chooser currently assumes.
    pub fn gear(&self) -> u8 {
        self.ecms.gear()
    }

    /// Advances the law by one step at `soc` (integral with anti-windup) and returns `s(t)`.
    pub fn update_factor(&mut self, soc: f64) -> f64 {
        let p = &self.params;
        let e = p.soc_target - soc;
        let integral = self.integral + e * self.base.dt_s;
        let raw = p.unclamped_factor(soc, integral);
        let saturated = (raw > p.s_max && e > 0.0) || (raw < p.s_min && e < 0.0);
        if !saturated {
            self.integral = integral;
        }
        self.factor = p.factor(soc, self.integral);
        self.factor
    }

    /// Index of the chosen grid torque: updates `s(t)` from `soc`, then ECMS with `S_dis = S_chg = s(t)` (grid
    /// candidates only; [`AdaptiveEcms::choose_torque`] adds the electric candidate).
    pub fn choose(
        &mut self,
        model: &dyn PowertrainModel,
        speed_mps: f64,
        torque_demand_nm: f64,
        soc: f64,
    ) -> usize {
        let s = self.update_factor(soc);
        self.ecms.set_factors(s, s);
        self.ecms.choose(model, speed_mps, torque_demand_nm, soc)
    }

    /// The chosen EM torque \[N.m\]: updates `s(t)`, then ECMS with `S_dis = S_chg = s(t)` over the grid and (if
    /// enabled) the electric candidate.
    pub fn choose_torque(
        &mut self,
        model: &dyn PowertrainModel,
        speed_mps: f64,
        torque_demand_nm: f64,
        soc: f64,
    ) -> f64 {
        let s = self.update_factor(soc);
        self.ecms.set_factors(s, s);
        self.ecms
            .choose_torque(model, speed_mps, torque_demand_nm, soc)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ecms::fine_grid;

    #[test]
    fn law_on_hand_values() {
        let p = AecmsParams {
            soc_target: 0.6,
            kp: 20.0,
            ki: 0.01,
            s0: 3.0,
            s_min: 1.5,
            s_max: 5.0,
            electric_candidate: false,
        };
        p.validate().unwrap();
        // soc 0.55: e = 0.05, s = 3 + 20 * 0.05 + 0.01 * 10 = 4.1
        assert!((p.factor(0.55, 10.0) - 4.1).abs() < 1e-12);
        // soc 0.65, no integral: 3 - 1 = 2
        assert!((p.factor(0.65, 0.0) - 2.0).abs() < 1e-12);
        // clamps: soc 0.4 -> 3 + 4 = 7 -> 5; soc 0.9 -> 3 - 6 = -3 -> 1.5
        assert_eq!(p.factor(0.4, 0.0), 5.0);
        assert_eq!(p.factor(0.9, 0.0), 1.5);

        // The stateful law: dt = 1 s, three steps at soc 0.58 (e = 0.02): I = 0.02, 0.04, 0.06;
        // s = 3 + 0.4 + 0.01 * I = 3.4002, 3.4004, 3.4006.
        let mut a = AdaptiveEcms::new(vec![0.0], RewardParams::default(), p.clone());
        for (k, want) in [3.4002, 3.4004, 3.4006].iter().enumerate() {
            let s = a.update_factor(0.58);
            assert!((s - want).abs() < 1e-12, "step {k}: {s}");
        }
        assert!((a.integral() - 0.06).abs() < 1e-15);
        // Anti-windup: at soc 0.4 the factor is clamped at s_max with a positive error: the integral is frozen.
        let s = a.update_factor(0.4);
        assert_eq!(s, 5.0);
        assert!(
            (a.integral() - 0.06).abs() < 1e-15,
            "frozen while saturated"
        );
        // A negative error is integrated even when the factor is at the upper bound (it unwinds).
        let mut p2 = p.clone();
        p2.s0 = 5.0;
        p2.kp = 0.0;
        let mut b = AdaptiveEcms::new(vec![0.0], RewardParams::default(), p2);
        b.update_factor(0.7);
        assert!((b.integral() + 0.1).abs() < 1e-15);
    }

    #[test]
    fn validation_names_the_setting() {
        type Case = (fn(&mut AecmsParams), &'static str);
        let bad: Vec<Case> = vec![
            (|p| p.soc_target = 1.0, "aecms_soc_target"),
            (|p| p.kp = -1.0, "aecms_kp"),
            (|p| p.ki = f64::NAN, "aecms_ki"),
            (|p| p.s_max = 0.5, "aecms_s_max"),
            (|p| p.s0 = 10.0, "aecms_s0"),
        ];
        for (f, name) in bad {
            let mut p = AecmsParams::default();
            f(&mut p);
            let e = p.validate().unwrap_err().to_string();
            assert!(e.contains(name), "{e}");
        }
        AecmsParams::default().validate().unwrap();
    }

    use crate::ecms::toy::Linear as Toy;

    #[test]
    fn factor_moves_the_choice() {
        // Demand 60 N.m, candidates -100..250 (only -40..60 meet the demand: engine 0..100 N.m).
        // soc 0.7: s = 3 + 30 * (-0.1) = 0 -> clamped to 1. Electric (T = 60, engine off): 1/0.95 * 6000/42.6e6
        //   = 1.4826e-4 kg/s; best with the engine on (T = 59): 6e-5 + 1/0.95 * 5900/42.6e6 = 2.058e-4 -> T = 60.
        // soc 0.4: s = 3 + 6 = 9 -> clamped to 6. Electric: 6/0.95 * 6000/42.6e6 = 8.896e-4; charging at T = -40
        //   (engine 100 N.m): 1.05e-3 - 6 * 0.95 * 4000/42.6e6 = 5.148e-4 (cost falls with T below 0, rises with T
        //   above 0 while the engine runs) -> T = -40.
        let p = AecmsParams {
            soc_target: 0.6,
            kp: 30.0,
            ki: 0.0,
            s0: 3.0,
            s_min: 1.0,
            s_max: 6.0,
            electric_candidate: false,
        };
        let mut a = AdaptiveEcms::new(fine_grid(-100.0, 250.0, 1.0), RewardParams::default(), p);
        a.reset(&Toy);
        assert_eq!(a.choose_torque(&Toy, 10.0, 60.0, 0.7), 60.0);
        assert_eq!(a.factor(), 1.0);
        assert_eq!(a.choose_torque(&Toy, 10.0, 60.0, 0.4), -40.0);
        assert_eq!(a.factor(), 6.0);
    }
}
