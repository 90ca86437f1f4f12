//! Equivalent fuel consumption and the Q-learning reward (paper eqs. 26-28).
//!
//! One set of constants ([`RewardParams`]) serves both the reward and ECMS, so that the ECMS warm start optimises
//! exactly what Q-learning is later rewarded for.

use serde::{Deserialize, Serialize};

/// Constants of eqs. 26-28. Defaults are the paper's: S_dis = S_chg = 3, eta_dis = eta_chg = 0.95,
/// Q_LHV = 42.6 MJ/kg, offset +1, dt = 1 s, no distance credit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RewardParams {
    /// Discharge equivalence factor S_dis \[-\].
    pub s_dis: f64,
    /// Charge equivalence factor S_chg \[-\].
    pub s_chg: f64,
    /// Discharge efficiency eta_dis \[-\], in (0, 1].
    pub eta_dis: f64,
    /// Charge efficiency eta_chg \[-\], in (0, 1].
    pub eta_chg: f64,
    /// Fuel lower heating value Q_LHV \[J/kg\].
    pub q_lhv_j_per_kg: f64,
    /// Constant added to every reward (eq. 28's "+1"), keeps rewards positive so greedy selection favours visited
    /// actions over unvisited zeros.
    pub offset: f64,
    /// Supervisory time step dt \[s\] of eq. 28.
    pub dt_s: f64,
    /// Reward per metre driven \[kg/m\] (not in the paper: 0 there): [`RewardParams::reward_at`] adds
    /// `distance_credit * v * dt`, v the vehicle speed at the end of the step.
    #[serde(default)]
    pub distance_credit_kg_per_m: f64,
}

impl Default for RewardParams {
    fn default() -> Self {
        RewardParams {
            s_dis: 3.0,
            s_chg: 3.0,
            eta_dis: 0.95,
            eta_chg: 0.95,
            q_lhv_j_per_kg: hevsim_powertrain::units::GASOLINE_LHV_J_PER_KG,
            offset: 1.0,
            dt_s: 1.0,
            distance_credit_kg_per_m: 0.0,
        }
    }
}

impl RewardParams {
    /// Battery equivalent fuel rate m_bat \[kg/s\] (eq. 26): `(c S_dis / eta_dis + (1-c) S_chg eta_chg) P / Q_LHV`,
    /// c = 1 when discharging (P > 0, W), else 0. Negative while charging: charging earns fuel credit.
    #[inline]
    pub fn battery_equivalent_kgps(&self, battery_power_w: f64) -> f64 {
        let factor = if battery_power_w > 0.0 {
            self.s_dis / self.eta_dis
        } else {
            self.s_chg * self.eta_chg
        };
        factor * battery_power_w / self.q_lhv_j_per_kg
    }

    /// Total equivalent fuel rate m_ice + m_bat \[kg/s\]; `fuel_rate_gps` in g/s, `battery_power_w` in W
    /// (positive = discharge). This is what ECMS minimises.
    #[inline]
    pub fn equivalent_fuel_rate_kgps(&self, fuel_rate_gps: f64, battery_power_w: f64) -> f64 {
        fuel_rate_gps * 1e-3 + self.battery_equivalent_kgps(battery_power_w)
    }

    /// Reward of one step (eq. 28): `R = -(m_ice + m_bat) dt + offset`, from the step's mean fuel rate \[g/s\] and mean
    /// battery power \[W\].
    #[inline]
    pub fn reward(&self, fuel_rate_gps: f64, battery_power_w: f64) -> f64 {
        -self.equivalent_fuel_rate_kgps(fuel_rate_gps, battery_power_w) * self.dt_s + self.offset
    }

    /// Reward of one step with the distance credit: `R = offset - (m_ice + m_bat) dt + distance_credit * v * dt`,
    /// `speed_mps` the vehicle speed at the end of the step \[m/s\]. Without a credit (the paper) this is exactly
    /// [`RewardParams::reward`].
    #[inline]
    pub fn reward_at(&self, fuel_rate_gps: f64, battery_power_w: f64, speed_mps: f64) -> f64 {
        let r = self.reward(fuel_rate_gps, battery_power_w);
        if self.distance_credit_kg_per_m == 0.0 {
            r
        } else {
            r + self.distance_credit_kg_per_m * speed_mps * self.dt_s
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-15 * b.abs().max(1.0)
    }

    #[test]
    fn discharging_reward_by_hand() {
        let p = RewardParams::default();
        // 1.2 g/s fuel, 10 kW discharge:
        // m_ice = 0.0012 kg/s; m_bat = 3 / 0.95 * 10000 / 42.6e6 = 7.4128984432913e-4 kg/s
        // R = -(0.0012 + 0.00074128984432913) * 1 + 1 = 0.99805871015567087
        let m_bat = p.battery_equivalent_kgps(10_000.0);
        assert!(close(m_bat, 7.412_898_443_291_3e-4), "{m_bat}");
        let r = p.reward(1.2, 10_000.0);
        assert!(close(r, 0.998_058_710_155_670_8), "{r}");
    }

    #[test]
    fn charging_reward_by_hand() {
        let p = RewardParams::default();
        // engine off, 5 kW charge: m_bat = 3 * 0.95 * (-5000) / 42.6e6 = -3.3450704225352e-4 kg/s
        // R = 1 + 3.3450704225352e-4 = 1.00033450704225352
        let m_bat = p.battery_equivalent_kgps(-5_000.0);
        assert!(close(m_bat, -3.345_070_422_535_2e-4), "{m_bat}");
        let r = p.reward(0.0, -5_000.0);
        assert!(close(r, 1.000_334_507_042_253_6), "{r}");
        // 2 g/s with 5 kW charging, dt = 2 s: R = -(0.002 - 0.00033450704225352) * 2 + 1 = 0.99666901408450704
        let p2 = RewardParams {
            dt_s: 2.0,
            ..RewardParams::default()
        };
        assert!(close(p2.reward(2.0, -5_000.0), 0.996_669_014_084_507));
    }

    #[test]
    fn distance_credit_reward_by_hand() {
        // The learning preset's constants: offset 0.020 kg, credit 3e-5 kg/m, S = 3, eta = 0.95, dt 1 s.
        let p = crate::config::QConfig::learning().reward;
        // 1.2 g/s, 10 kW discharge, 10 m/s at the end of the step:
        // 0.020 - (0.0012 + 7.4128984432913e-4) + 3e-5 * 10 = 0.018058710155670870 + 0.0003 = 0.018358710155670870
        let r = p.reward_at(1.2, 10_000.0, 10.0);
        assert!((r - 0.018_358_710_155_670_87).abs() < 1e-15, "{r}");
        // standing still, engine off, nothing from the battery: exactly the offset
        assert_eq!(p.reward_at(0.0, 0.0, 0.0), 0.020);
        // dt = 2 s doubles both the fuel and the distance terms: 0.020 - 2 * 0.002 + 2 * 3e-5 * 20 = 0.0172
        let p2 = RewardParams { dt_s: 2.0, ..p };
        assert!((p2.reward_at(2.0, 0.0, 20.0) - 0.0172).abs() < 1e-15);
        // no credit (the paper): reward_at is reward, bit for bit, whatever the speed
        let paper = RewardParams::default();
        for v in [0.0, 13.4, -2.0] {
            assert_eq!(
                paper.reward_at(1.2, 10_000.0, v).to_bits(),
                paper.reward(1.2, 10_000.0).to_bits()
            );
        }
    }

    #[test]
    fn idle_reward_is_the_offset() {
        let p = RewardParams::default();
        assert_eq!(p.reward(0.0, 0.0), 1.0);
    }
}
