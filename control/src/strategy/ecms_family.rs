//! The three model-based baselines, which share everything but their chooser: each step they ask the powertrain
//! model for the fine-grid torque of least equivalent fuel; none learns or writes a file. The shell still computes
//! rewards and returns, with the configuration's fixed constants, so strategies compare on the same outputs.
//!
//! - `strategy = ecms` ([`EcmsStrategy`]): ECMS with the configuration's fixed equivalence factors.
//! - `strategy = aecms` ([`AdaptiveEcmsStrategy`], [`crate::aecms`]): the factor
//!   `s(t) = clamp(s0 + kp (soc_target - soc) + ki * integral, s_min, s_max)` from
//!   [`Settings::aecms`](crate::Settings::aecms).
//! - `strategy = pecms` ([`PredictiveEcmsStrategy`], [`crate::pecms`]): adaptive ECMS with the same law at a
//!   one-step prediction of speed and demand from the last two observations
//!   ([`Settings::pecms`](crate::Settings::pecms)).

use super::{nearest_index, Action, RunOutcome, Strategy, StrategyInputs};
use crate::aecms::AdaptiveEcms;
use crate::controller::{Observation, RunKind};
use crate::ecms::{Ecms, PowertrainModel};
use crate::error::ControlError;
use crate::pecms::{Prediction, PredictiveEcms};
use crate::qtable::Transition;

/// What differs between the model-based baselines: how the chooser is built and what it reports.
pub trait Chooser: Send + Sized + 'static {
    /// The strategy's name, for the error when no model is given.
    const NAME: &'static str;
    /// The kind of every run.
    const RUN_KIND: RunKind;
    /// The chooser over the candidate torques `grid`, with the rest of the inputs.
    fn build(grid: Vec<f64>, inputs: &StrategyInputs) -> Self;
    fn reset(&mut self, model: &dyn PowertrainModel);
    fn choose_torque(&mut self, model: &dyn PowertrainModel, obs: &Observation) -> f64;
    /// The candidate torques \[N.m\].
    fn torques(&self) -> &[f64];
    fn factor(&self) -> Option<f64> {
        None
    }
    fn prediction(&self) -> Option<Prediction> {
        None
    }
}

/// A model-based baseline: its chooser and the powertrain model it asks.
pub struct ModelBased<C: Chooser> {
    chooser: C,
    model: Box<dyn PowertrainModel + Send>,
}

/// ECMS on the fine grid.
pub type EcmsStrategy = ModelBased<Ecms>;
/// Adaptive ECMS on the fine grid.
pub type AdaptiveEcmsStrategy = ModelBased<AdaptiveEcms>;
/// Predictive adaptive ECMS on the fine grid.
pub type PredictiveEcmsStrategy = ModelBased<PredictiveEcms>;

impl<C: Chooser> ModelBased<C> {
    pub fn build(mut inputs: StrategyInputs) -> Result<Box<dyn Strategy + Send>, ControlError> {
        let chooser = C::build(std::mem::take(&mut inputs.grid), &inputs);
        let model = inputs.model.ok_or_else(|| {
            ControlError::setting(
                "strategy",
                C::NAME,
                "needs a powertrain model (Settings::model) for ECMS",
            )
        })?;
        Ok(Box::new(ModelBased { chooser, model }))
    }
}

impl<C: Chooser> Strategy for ModelBased<C> {
    fn begin_episode(&mut self) -> Result<RunKind, ControlError> {
        self.chooser.reset(&*self.model);
        Ok(C::RUN_KIND)
    }

    #[inline]
    fn act(&mut self, obs: &Observation, _state: u32) -> Action {
        let t = self.chooser.choose_torque(&*self.model, obs);
        Action {
            index: nearest_index(self.chooser.torques(), t),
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
        self.chooser.factor()
    }

    fn prediction(&self) -> Option<Prediction> {
        self.chooser.prediction()
    }
}

impl Chooser for Ecms {
    const NAME: &'static str = "ecms";
    const RUN_KIND: RunKind = RunKind::Ecms;
    fn build(grid: Vec<f64>, inputs: &StrategyInputs) -> Self {
        let mut ecms = Ecms::new(grid, inputs.config.reward.clone());
        ecms.set_electric_candidate(inputs.ecms_electric_candidate);
        ecms
    }
    fn reset(&mut self, model: &dyn PowertrainModel) {
        Ecms::reset(self, model)
    }
    #[inline]
    fn choose_torque(&mut self, model: &dyn PowertrainModel, obs: &Observation) -> f64 {
        Ecms::choose_torque(self, model, obs.vehicle_speed, obs.torque_demand, obs.soc)
    }
    fn torques(&self) -> &[f64] {
        Ecms::torques(self)
    }
}

impl Chooser for AdaptiveEcms {
    const NAME: &'static str = "aecms";
    const RUN_KIND: RunKind = RunKind::Aecms;
    fn build(grid: Vec<f64>, inputs: &StrategyInputs) -> Self {
        AdaptiveEcms::new(grid, inputs.config.reward.clone(), inputs.aecms.clone())
    }
    fn reset(&mut self, model: &dyn PowertrainModel) {
        AdaptiveEcms::reset(self, model)
    }
    #[inline]
    fn choose_torque(&mut self, model: &dyn PowertrainModel, obs: &Observation) -> f64 {
        AdaptiveEcms::choose_torque(self, model, obs.vehicle_speed, obs.torque_demand, obs.soc)
    }
    fn torques(&self) -> &[f64] {
        AdaptiveEcms::torques(self)
    }
    fn factor(&self) -> Option<f64> {
        Some(AdaptiveEcms::factor(self))
    }
}

impl Chooser for PredictiveEcms {
    const NAME: &'static str = "pecms";
    const RUN_KIND: RunKind = RunKind::Pecms;
    fn build(grid: Vec<f64>, inputs: &StrategyInputs) -> Self {
        PredictiveEcms::new(
            grid,
            inputs.config.reward.clone(),
            inputs.aecms.clone(),
            inputs.pecms.clone(),
        )
    }
    fn reset(&mut self, model: &dyn PowertrainModel) {
        PredictiveEcms::reset(self, model)
    }
    #[inline]
    fn choose_torque(&mut self, model: &dyn PowertrainModel, obs: &Observation) -> f64 {
        PredictiveEcms::choose_torque(self, model, obs.vehicle_speed, obs.torque_demand, obs.soc)
    }
    fn torques(&self) -> &[f64] {
        PredictiveEcms::torques(self)
    }
    fn factor(&self) -> Option<f64> {
        Some(PredictiveEcms::factor(self))
    }
    fn prediction(&self) -> Option<Prediction> {
        self.last_prediction()
    }
}
