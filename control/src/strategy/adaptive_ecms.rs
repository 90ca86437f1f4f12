//! Adaptive ECMS (`strategy = aecms`, [`crate::aecms`]) on the fine grid, its equivalence factor
//! `s(t) = clamp(s0 + kp (soc_target - soc) + ki * integral, s_min, s_max)` from
//! [`Settings::aecms`](crate::Settings::aecms); no learning, no file. Rewards use the fixed constants of the
//! configuration, so that returns stay comparable between strategies.

use super::{nearest_index, Action, RunOutcome, Strategy, StrategyInputs};
use crate::aecms::AdaptiveEcms;
use crate::controller::{Observation, RunKind};
use crate::ecms::PowertrainModel;
use crate::error::ControlError;
use crate::qtable::Transition;

/// Adaptive ECMS on the fine grid.
pub struct AdaptiveEcmsStrategy {
    aecms: AdaptiveEcms,
    model: Box<dyn PowertrainModel + Send>,
}

impl AdaptiveEcmsStrategy {
    pub fn build(inputs: StrategyInputs) -> Result<Box<dyn Strategy + Send>, ControlError> {
        let model = inputs.model.ok_or_else(|| {
            ControlError::setting(
                "strategy",
                "aecms",
                "needs a powertrain model (Settings::model) for ECMS",
            )
        })?;
        let aecms = AdaptiveEcms::new(inputs.grid, inputs.config.reward.clone(), inputs.aecms);
        Ok(Box::new(AdaptiveEcmsStrategy { aecms, model }))
    }
}

impl Strategy for AdaptiveEcmsStrategy {
    fn begin_episode(&mut self) -> Result<RunKind, ControlError> {
        self.aecms.reset(&*self.model);
        Ok(RunKind::Aecms)
    }

    #[inline]
    fn act(&mut self, obs: &Observation, _state: u32) -> Action {
        let t =
            self.aecms
                .choose_torque(&*self.model, obs.vehicle_speed, obs.torque_demand, obs.soc);
        Action {
            index: nearest_index(self.aecms.torques(), t),
            torque_nm: t,
        }
    }

    #[inline]
    fn record(&mut self, _transition: Transition) {}

    fn finish_episode(&mut self) -> Result<RunOutcome, ControlError> {
        Ok(RunOutcome::default())
    }

    fn abort_episode(&mut self) {}

    fn equivalence_factor(&self) -> Option<f64> {
        Some(self.aecms.factor())
    }
}
