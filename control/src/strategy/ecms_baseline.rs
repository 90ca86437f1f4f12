//! The ECMS baseline (`strategy = ecms`): ECMS on the fine grid every step; no learning, no file. The shell still
//! computes rewards and returns, so strategies can be compared on the same outputs.

use super::{nearest_index, Action, RunOutcome, Strategy, StrategyInputs};
use crate::controller::{Observation, RunKind};
use crate::ecms::{Ecms, PowertrainModel};
use crate::error::ControlError;
use crate::qtable::Transition;

/// ECMS on the fine grid.
pub struct EcmsStrategy {
    ecms: Ecms,
    model: Box<dyn PowertrainModel + Send>,
}

impl EcmsStrategy {
    pub fn build(inputs: StrategyInputs) -> Result<Box<dyn Strategy + Send>, ControlError> {
        let model = inputs.model.ok_or_else(|| {
            ControlError::setting(
                "strategy",
                "ecms",
                "needs a powertrain model (Settings::model) for ECMS",
            )
        })?;
        let mut ecms = Ecms::new(inputs.grid, inputs.config.reward.clone());
        ecms.set_electric_candidate(inputs.ecms_electric_candidate);
        Ok(Box::new(EcmsStrategy { ecms, model }))
    }
}

impl Strategy for EcmsStrategy {
    fn begin_episode(&mut self) -> Result<RunKind, ControlError> {
        self.ecms.reset(&*self.model);
        Ok(RunKind::Ecms)
    }

    #[inline]
    fn act(&mut self, obs: &Observation, _state: u32) -> Action {
        let t =
            self.ecms
                .choose_torque(&*self.model, obs.vehicle_speed, obs.torque_demand, obs.soc);
        Action {
            index: nearest_index(self.ecms.torques(), t),
            torque_nm: t,
        }
    }

    #[inline]
    fn record(&mut self, _transition: Transition) {}

    fn finish_episode(&mut self) -> Result<RunOutcome, ControlError> {
        Ok(RunOutcome::default())
    }

    fn abort_episode(&mut self) {}
}
