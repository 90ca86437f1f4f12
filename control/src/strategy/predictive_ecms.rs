//! Predictive adaptive ECMS (`strategy = pecms`, [`crate::pecms`]): adaptive ECMS with the same law
//! ([`Settings::aecms`](crate::Settings::aecms)) at a one-step prediction of speed and demand from the last two
//! observations ([`Settings::pecms`](crate::Settings::pecms)); otherwise as adaptive ECMS.

use super::{nearest_index, Action, RunOutcome, Strategy, StrategyInputs};
use crate::controller::{Observation, RunKind};
use crate::ecms::PowertrainModel;
use crate::error::ControlError;
use crate::pecms::{Prediction, PredictiveEcms};
use crate::qtable::Transition;

/// Predictive adaptive ECMS on the fine grid.
pub struct PredictiveEcmsStrategy {
    pecms: PredictiveEcms,
    model: Box<dyn PowertrainModel + Send>,
}

impl PredictiveEcmsStrategy {
    pub fn build(inputs: StrategyInputs) -> Result<Box<dyn Strategy + Send>, ControlError> {
        let model = inputs.model.ok_or_else(|| {
            ControlError::setting(
                "strategy",
                "pecms",
                "needs a powertrain model (Settings::model) for ECMS",
            )
        })?;
        let pecms = PredictiveEcms::new(
            inputs.grid,
            inputs.config.reward.clone(),
            inputs.aecms,
            inputs.pecms,
        );
        Ok(Box::new(PredictiveEcmsStrategy { pecms, model }))
    }
}

impl Strategy for PredictiveEcmsStrategy {
    fn begin_episode(&mut self) -> Result<RunKind, ControlError> {
        self.pecms.reset(&*self.model);
        Ok(RunKind::Pecms)
    }

    #[inline]
    fn act(&mut self, obs: &Observation, _state: u32) -> Action {
        let t =
            self.pecms
                .choose_torque(&*self.model, obs.vehicle_speed, obs.torque_demand, obs.soc);
        Action {
            index: nearest_index(self.pecms.torques(), t),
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
        Some(self.pecms.factor())
    }

    fn prediction(&self) -> Option<Prediction> {
        self.pecms.last_prediction()
    }
}
