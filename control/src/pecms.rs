//! Predictive adaptive ECMS: adaptive ECMS ([`crate::aecms`]) evaluated at a prediction of the coming step's
//! operating point instead of the one observed at its start.
//!
//! # Why
//!
//! The supervisor's EM torque is held over the whole step [t, t + dt] while the plant's driver keeps changing its
//! torque demand and the car its speed. Adaptive ECMS ranks the candidates at the demand and speed of t, which
//! during an acceleration or a deceleration is where the step starts, not where it spends its time. The predictor
//! extrapolates the trend of the last step to the step's middle, which is the step mean of a linear trend.
//!
//! # The predictor (strictly causal)
//!
//! From the observations at t and at the previous step t - dt only (no knowledge of the cycle):
//!
//! ```text
//! a      = (v(t) - v(t - dt)) / dt                      measured acceleration over the last step
//! v_pred = max(v(t) + a * speed_horizon, 0)
//! d_pred = clamp(d(t) + (d(t) - d(t - dt)) / dt * demand_horizon,  min(d(t), 0),  max(d(t), demand_max))
//! ```
//!
//! At the first step of an episode there is no previous observation: the prediction is the observation itself.
//! The clamp keeps an extrapolated demand from crossing zero (a rising demand from coasting stays >= 0, a falling
//! one does not turn into a braking demand the driver never asked) or exceeding the full-accelerator demand. With
//! both horizons 0 the strategy is adaptive ECMS exactly.
//!
//! # The cost
//!
//! Adaptive ECMS's: the SOC-feedback factor `s(t)` from the SOC measured at t ([`crate::aecms::AecmsParams`], the
//! same constants as `strategy = aecms`), the equivalent fuel `m_ice + m_bat` with `S_dis = S_chg = s(t)`, the
//! selection rule of [`crate::ecms`] (feasibility, the demand met first, else the most wheel force), over the same
//! candidates, at `(v_pred, d_pred)`. The gear estimate follows the predicted speed. Deterministic: the same
//! observations give the same torques.

use serde::{Deserialize, Serialize};

use crate::aecms::{AdaptiveEcms, AecmsParams};
use crate::ecms::PowertrainModel;
use crate::error::ControlError;
use crate::reward::RewardParams;

/// Constants of the predictor (see the module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PecmsParams {
    /// How far ahead the measured acceleration is extrapolated \[s\], in [0, 10] (0.5: the middle of a 1 s step,
    /// the step's mean speed if the acceleration persists). Default 0: chosen among 0, 0.5 and 1 s with the plant
    /// FMU on the three shipped cycles, charge-balanced, where a longer horizon never helped in either arbitration
    /// mode (the plant reports the demand it applies when the step starts).
    pub speed_horizon_s: f64,
    /// How far ahead the demand's last change is extrapolated \[s\], in [0, 10]. Default 0.25, chosen among 0, 0.25
    /// and 0.5 s in the same way (best under the default `arbitration = hold`; under `follow` 0 is best). A quarter
    /// of the step, not its middle, because the driver's demand is a PI controller's output whose change over one
    /// step partly reverses over the next.
    pub demand_horizon_s: f64,
    /// Upper bound of a predicted demand that rises beyond the current one \[N.m\], > 0. Default 400 N.m, the
    /// plant's full-accelerator demand (`torque_ref`).
    pub demand_max_nm: f64,
}

impl Default for PecmsParams {
    fn default() -> Self {
        PecmsParams {
            speed_horizon_s: 0.0,
            demand_horizon_s: 0.25,
            demand_max_nm: 400.0,
        }
    }
}

impl PecmsParams {
    /// Check every value; the error names the setting (`pecms_<field>`) and its value.
    pub fn validate(&self) -> Result<(), ControlError> {
        for (name, v) in [
            ("pecms_speed_horizon", self.speed_horizon_s),
            ("pecms_demand_horizon", self.demand_horizon_s),
        ] {
            if !(v.is_finite() && (0.0..=10.0).contains(&v)) {
                return Err(ControlError::setting(name, v, "must be within [0, 10] s"));
            }
        }
        let m = self.demand_max_nm;
        if !(m.is_finite() && m > 0.0) {
            return Err(ControlError::setting(
                "pecms_demand_max",
                m,
                "must be a finite number > 0",
            ));
        }
        Ok(())
    }
}

/// The predicted operating point of the coming step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// Predicted speed \[m/s\].
    pub speed_mps: f64,
    /// Predicted torque demand \[N.m\].
    pub torque_demand_nm: f64,
}

/// The one-step predictor: remembers the previous observation only.
#[derive(Debug, Clone, PartialEq)]
pub struct DemandPredictor {
    params: PecmsParams,
    dt_s: f64,
    prev: Option<(f64, f64)>,
}

impl DemandPredictor {
    /// A predictor for observations `dt_s` apart (the supervisory step, > 0).
    pub fn new(params: PecmsParams, dt_s: f64) -> Self {
        DemandPredictor {
            params,
            dt_s,
            prev: None,
        }
    }

    pub fn params(&self) -> &PecmsParams {
        &self.params
    }

    /// Start of an episode: no history.
    pub fn reset(&mut self) {
        self.prev = None;
    }

    /// Records the observation at t (speed \[m/s\], torque demand \[N.m\]) and predicts the coming step from it and
    /// the previous one.
    pub fn observe(&mut self, speed_mps: f64, torque_demand_nm: f64) -> Prediction {
        let p = &self.params;
        let (v, d) = (speed_mps, torque_demand_nm);
        let pred = match self.prev {
            None => Prediction {
                speed_mps: v,
                torque_demand_nm: d,
            },
            Some((v0, d0)) => {
                let accel = (v - v0) / self.dt_s;
                let trend = (d - d0) / self.dt_s;
                let lo = d.min(0.0);
                let hi = d.max(p.demand_max_nm);
                Prediction {
                    speed_mps: (v + accel * p.speed_horizon_s).max(0.0),
                    torque_demand_nm: (d + trend * p.demand_horizon_s).clamp(lo, hi),
                }
            }
        };
        self.prev = Some((v, d));
        pred
    }
}

/// Adaptive ECMS at the predicted operating point.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictiveEcms {
    predictor: DemandPredictor,
    aecms: AdaptiveEcms,
    last: Option<Prediction>,
}

impl PredictiveEcms {
    /// Over the candidate `torques` \[N.m\]; `base` gives eta_dis, eta_chg, Q_LHV and the step `dt_s`; `law` the
    /// SOC-feedback factor (with its electric-candidate switch); `params` the predictor.
    pub fn new(
        torques: Vec<f64>,
        base: RewardParams,
        law: AecmsParams,
        params: PecmsParams,
    ) -> Self {
        let dt = base.dt_s;
        PredictiveEcms {
            predictor: DemandPredictor::new(params, dt),
            aecms: AdaptiveEcms::new(torques, base, law),
            last: None,
        }
    }

    pub fn params(&self) -> &PecmsParams {
        self.predictor.params()
    }

    /// The SOC-feedback law in use.
    pub fn law(&self) -> &AecmsParams {
        self.aecms.params()
    }

    /// The candidate torques \[N.m\].
    pub fn torques(&self) -> &[f64] {
        self.aecms.torques()
    }

    /// The equivalence factor of the last step (`s0` before the first).
    pub fn factor(&self) -> f64 {
        self.aecms.factor()
    }

    /// The gear the chooser assumes (advanced to the predicted speed by the last choice).
    pub fn gear(&self) -> u8 {
        self.aecms.gear()
    }

    /// The prediction of the last step, if any.
    pub fn last_prediction(&self) -> Option<Prediction> {
        self.last
    }

    /// Start of an episode: no history, the law's integral to 0, the gear to the model's initial gear.
    pub fn reset(&mut self, model: &dyn PowertrainModel) {
        self.predictor.reset();
        self.aecms.reset(model);
        self.last = None;
    }

    /// The chosen EM torque \[N.m\] for the coming step, from the observation at t: predicts the step's speed and
    /// demand, updates `s(t)` from `soc`, and minimises adaptive ECMS's equivalent fuel at the prediction.
    ///
    /// What is kept of that choice depends on what the plant holds over the step. When it holds the EM command
    /// (`arbitration = follow`), the EM torque chosen at the prediction is the command. When it holds the engine
    /// (`arbitration = hold`: the engine torque is fixed at the step start from the demand it then sees, the
    /// observed one), the decision is the engine's operating point: the command is the EM torque that leaves the
    /// engine the torque chosen at the prediction, or the engine-off torque when the choice was electric.
    pub fn choose_torque(
        &mut self,
        model: &dyn PowertrainModel,
        speed_mps: f64,
        torque_demand_nm: f64,
        soc: f64,
    ) -> f64 {
        let p = self.predictor.observe(speed_mps, torque_demand_nm);
        self.last = Some(p);
        let t = self
            .aecms
            .choose_torque(model, p.speed_mps, p.torque_demand_nm, soc);
        let predicted_as_observed =
            p.speed_mps == speed_mps && p.torque_demand_nm == torque_demand_nm;
        if !model.holds_engine() || torque_demand_nm <= 0.0 || predicted_as_observed {
            return t;
        }
        let g_pred = self.aecms.gear();
        let g_now = model.select_gear(speed_mps, g_pred, torque_demand_nm);
        match model.engine_torque_left(g_pred, p.torque_demand_nm, t) {
            Some(engine) if engine > 0.0 => model
                .em_torque_leaving(g_now, torque_demand_nm, engine)
                .unwrap_or(t),
            Some(_) => model
                .electric_torque(speed_mps, g_now, torque_demand_nm)
                .unwrap_or(t),
            None => t,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ecms::fine_grid;

    fn predictor(speed_h: f64, demand_h: f64) -> DemandPredictor {
        DemandPredictor::new(
            PecmsParams {
                speed_horizon_s: speed_h,
                demand_horizon_s: demand_h,
                demand_max_nm: 400.0,
            },
            1.0,
        )
    }

    fn pair(p: Prediction) -> (f64, f64) {
        (p.speed_mps, p.torque_demand_nm)
    }

    #[test]
    fn predictor_on_hand_made_sequences() {
        let mut p = predictor(0.5, 0.5);
        // first step: no history, the observation itself
        assert_eq!(pair(p.observe(10.0, 100.0)), (10.0, 100.0));
        // +2 m/s and +40 N.m over the step: half of each ahead
        assert_eq!(pair(p.observe(12.0, 140.0)), (13.0, 160.0));
        // steady: the observation
        assert_eq!(pair(p.observe(12.0, 140.0)), (12.0, 140.0));
        // decelerating, demand falling: 12 -> 11 m/s, 140 -> 20 N.m: 10.5 m/s, 20 - 60 = -40 -> clamped at 0
        assert_eq!(pair(p.observe(11.0, 20.0)), (10.5, 0.0));
        // rising towards full accelerator: 20 -> 380 N.m: 380 + 180 -> clamped at 400
        assert_eq!(pair(p.observe(11.0, 380.0)), (11.0, 400.0));
        // above demand_max already (another plant's scale): never clamped below the observation
        assert_eq!(pair(p.observe(11.0, 500.0)), (11.0, 500.0));
        // a negative demand (another plant's convention) is not extrapolated further down: -50 after 500 -> -50
        assert_eq!(pair(p.observe(11.0, -50.0)), (11.0, -50.0));
        // stopping: 1 m/s after 11: 1 - 5 -> 0, never negative; the demand rises from -50 to 0: 0 + 25
        assert_eq!(pair(p.observe(1.0, 0.0)), (0.0, 25.0));
        // a reset forgets the history
        p.reset();
        assert_eq!(pair(p.observe(5.0, 50.0)), (5.0, 50.0));
        // other horizons and another step: dt = 2 s, a = 1 m/s^2, trend 10 N.m/s; horizons 1 s and 2 s
        let mut q = DemandPredictor::new(
            PecmsParams {
                speed_horizon_s: 1.0,
                demand_horizon_s: 2.0,
                demand_max_nm: 400.0,
            },
            2.0,
        );
        q.observe(4.0, 100.0);
        assert_eq!(pair(q.observe(6.0, 120.0)), (7.0, 140.0));
        // zero horizons: the observation, whatever the history
        let mut z = predictor(0.0, 0.0);
        z.observe(3.0, 10.0);
        assert_eq!(pair(z.observe(9.0, 300.0)), (9.0, 300.0));
    }

    #[test]
    fn validation_names_the_setting() {
        type Case = (fn(&mut PecmsParams), &'static str);
        let bad: Vec<Case> = vec![
            (|p| p.speed_horizon_s = -0.1, "pecms_speed_horizon"),
            (|p| p.demand_horizon_s = f64::NAN, "pecms_demand_horizon"),
            (|p| p.demand_horizon_s = 11.0, "pecms_demand_horizon"),
            (|p| p.demand_max_nm = 0.0, "pecms_demand_max"),
        ];
        for (f, name) in bad {
            let mut p = PecmsParams::default();
            f(&mut p);
            let e = p.validate().unwrap_err().to_string();
            assert!(e.contains(name), "{e}");
        }
        PecmsParams::default().validate().unwrap();
    }

    use crate::ecms::toy::Linear as Toy;

    #[test]
    fn chooses_at_the_predicted_demand_and_zero_horizons_are_adaptive_ecms() {
        let law = AecmsParams {
            electric_candidate: false,
            ..AecmsParams::default()
        };
        let grid = fine_grid(-100.0, 250.0, 1.0);
        let mut p = PredictiveEcms::new(
            grid.clone(),
            RewardParams::default(),
            law.clone(),
            PecmsParams::default(),
        );
        let mut a = AdaptiveEcms::new(grid.clone(), RewardParams::default(), law.clone());
        p.reset(&Toy);
        a.reset(&Toy);
        // Demand 80 then 120 N.m: the prediction is 130 N.m (default horizon 0.25 s), so the choice is adaptive
        // ECMS's at 130.
        p.choose_torque(&Toy, 10.0, 80.0, 0.6);
        a.choose_torque(&Toy, 10.0, 80.0, 0.6);
        let t = p.choose_torque(&Toy, 10.0, 120.0, 0.6);
        assert_eq!(pair(p.last_prediction().unwrap()), (10.0, 130.0));
        assert_eq!(t, a.choose_torque(&Toy, 10.0, 130.0, 0.6));
        assert_ne!(
            t,
            a.clone().choose_torque(&Toy, 10.0, 120.0, 0.6),
            "the prediction matters here"
        );
        assert_eq!(p.factor(), a.factor());
        // With zero horizons it is adaptive ECMS step for step.
        let zero = PecmsParams {
            speed_horizon_s: 0.0,
            demand_horizon_s: 0.0,
            ..PecmsParams::default()
        };
        let mut p = PredictiveEcms::new(grid.clone(), RewardParams::default(), law.clone(), zero);
        let mut a = AdaptiveEcms::new(grid, RewardParams::default(), law);
        p.reset(&Toy);
        a.reset(&Toy);
        for (k, (v, d, soc)) in [
            (0.0, 0.0, 0.6),
            (3.0, 150.0, 0.59),
            (6.0, 60.0, 0.58),
            (8.0, 10.0, 0.62),
        ]
        .into_iter()
        .enumerate()
        {
            assert_eq!(
                p.choose_torque(&Toy, v, d, soc),
                a.choose_torque(&Toy, v, d, soc),
                "step {k}"
            );
        }
    }
}
