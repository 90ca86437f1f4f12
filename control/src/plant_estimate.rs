//! What the `supervisor` learns of a plant its model does not describe: a correction of its powertrain model,
//! estimated from what a control unit measures (the step means of fuel rate and battery power, the vehicle speed
//! and the driver's demand), never from the plant's parameters.
//!
//! # Why these two corrections
//!
//! A model-based supervisor loses on a plant it was not calibrated for where its model's *ranking* of the
//! candidate splits is wrong. Two errors of the quasi-static model change that ranking, and both can be seen in
//! the step means:
//!
//! - **The EM's effect at the engine shaft** (`em_effectiveness`, ρ): the split leaves the engine
//!   `T_dmd − ρ k T_em`, where `k` is the model's ratio of EM torque to engine-shaft torque (gear ratios, the EM's
//!   reduction gear and the transmission's efficiencies). A less efficient EM gear or transmission than modelled
//!   makes ρ < 1: the EM torque the model computes to drive with the engine off falls short, the plant starts the
//!   engine for the remainder at near-idle efficiency, and every engine-on split leaves the engine more torque than
//!   the model priced. Electric steps reveal ρ: with the engine off the whole step (no fuel), the EM delivered the
//!   driver's demand itself, so the battery power measured is that of the EM torque the plant needed. The ratio of
//!   the measured to the predicted battery power over a run's electric steps moves ρ by a secant step between runs
//!   (the model's battery power is monotone in ρ), to the ρ at which the model predicts what was measured.
//! - **The engine's fuel map** (`fuel`): another engine, or the same one aged, burns another fuel rate at the
//!   same speed and torque. The residual of the measured fuel rate against the model's, on steps where the engine
//!   ran, is fitted by recursive least squares on Willans-line features of the engine's operating point
//!   (`[1, ω, P, P²]` scaled, the engine on): a friction offset growing with speed, an indicated efficiency and its
//!   curvature. Forgetting (λ) lets the fit follow ρ as it moves.
//!
//! What these signals cannot tell apart stays: a lossier EM (more battery power for the same torque) looks like a
//! weaker one on electric steps and moves ρ. Fitting the EM's losses on engine-on steps as well was tried: under
//! `hold` the EM follows the driver inside the step, and the step mean predicted from its two ends missed the
//! measured one by about 8 % even on the plant the model describes, so that fit misled ρ and the search and was
//! left out. Another shift schedule is removed from the mismatch where the controller reads the plant's gear;
//! where it does not, the margins the supervisor learns on top are what is left.
//!
//! The correction is frozen over a run (the model the run acts on is built once at its start, so a step never
//! allocates); the estimate learns from every training run, and a run with learning off uses the file's.

use serde::{Deserialize, Serialize};

/// Number of fuel-residual features.
pub const FUEL_FEATURES: usize = 4;
/// Scale of the engine speed in the features \[rad/s\] (about 2900 rpm), so the fit is well conditioned.
const SPEED_SCALE: f64 = 300.0;
/// Scale of the engine power in the features \[W\].
const POWER_SCALE: f64 = 20_000.0;
/// Forgetting factor of the fuel fit per sample: a memory of about two UDDS runs' engine-on steps.
const FORGETTING: f64 = 0.999;
/// Prior variance of each fuel coefficient \[(g/s)²\]: a weak ridge, so a few hundred steps decide the fit.
const PRIOR_VARIANCE: f64 = 1.0;
/// The fuel correction applied is at most this fraction of the model's fuel rate.
pub const MAX_FUEL_RESIDUAL: f64 = 0.25;
/// ρ is kept inside this range (a plant more than 40 % off is not a calibration error).
pub const EFFECTIVENESS_RANGE: (f64, f64) = (0.6, 1.4);
/// Electric steps below this predicted battery power \[W\] are not used for ρ: the EM's no-load loss dominates
/// them, and the ratio says little of the torque.
const MIN_ELECTRIC_POWER_W: f64 = 2_000.0;
/// A run whose measured electric energy is within this fraction of the model's leaves ρ where it is: on the plant
/// the model describes, what happens inside a step (the demand and speed change, the EM's power is convex in its
/// torque) puts the ratio about 1 % above 1, which is not an error of the EM's effect.
const RATIO_DEAD_BAND: f64 = 0.02;
/// Electric battery energy \[J\] a run must have measured before ρ moves.
const MIN_ELECTRIC_ENERGY_J: f64 = 200_000.0;

/// The correction a model applies: see the module documentation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlantCorrection {
    /// ρ: the EM's torque at the engine shaft is `ρ` times the model's.
    pub em_effectiveness: f64,
    /// Fuel-rate residual coefficients \[g/s\] on [`fuel_features`].
    pub fuel: [f64; FUEL_FEATURES],
}

impl Default for PlantCorrection {
    fn default() -> Self {
        PlantCorrection {
            em_effectiveness: 1.0,
            fuel: [0.0; FUEL_FEATURES],
        }
    }
}

impl PlantCorrection {
    /// Whether it changes nothing.
    pub fn is_identity(&self) -> bool {
        *self == PlantCorrection::default()
    }

    /// The fuel-rate residual applied to a model's fuel rate `model_fuel_gps` at an engine operating point: the
    /// fit, bounded to [`MAX_FUEL_RESIDUAL`] of the model's rate. A fit is trusted where it has data; the bound
    /// keeps its extrapolation (a quadratic in power) from ranking splits the runs never tried, and a plant more
    /// than that off the model is not one the model's search should be steered by a correction.
    #[inline]
    pub fn bounded_fuel_residual(
        &self,
        engine_speed_rad_s: f64,
        engine_torque_nm: f64,
        model_fuel_gps: f64,
    ) -> f64 {
        let bound = MAX_FUEL_RESIDUAL * model_fuel_gps.abs();
        self.fuel_residual(engine_speed_rad_s, engine_torque_nm)
            .clamp(-bound, bound)
    }

    /// The fuel-rate residual \[g/s\] at an engine operating point (engine on).
    #[inline]
    pub fn fuel_residual(&self, engine_speed_rad_s: f64, engine_torque_nm: f64) -> f64 {
        let phi = fuel_features(engine_speed_rad_s, engine_torque_nm);
        self.fuel.iter().zip(phi).map(|(c, f)| c * f).sum()
    }
}

/// The Willans-line features of an engine-on operating point: 1, speed, power and power squared, scaled.
#[inline]
pub fn fuel_features(engine_speed_rad_s: f64, engine_torque_nm: f64) -> [f64; FUEL_FEATURES] {
    let w = engine_speed_rad_s / SPEED_SCALE;
    let p = engine_speed_rad_s * engine_torque_nm / POWER_SCALE;
    [1.0, w, p, p * p]
}

/// The learned estimate: the correction in use and what moves it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantEstimate {
    pub correction: PlantCorrection,
    /// The previous run's (ρ, measured / predicted electric battery energy), for the secant step.
    pub previous_ratio: Option<(f64, f64)>,
    /// The last training run's measured / predicted electric energy (how well the model now predicts).
    #[serde(default)]
    pub last_ratio: Option<f64>,
    /// The fuel fit's inverse-information matrix, row-major.
    pub fuel_covariance: [f64; FUEL_FEATURES * FUEL_FEATURES],
    /// Samples the fuel fit has taken.
    pub fuel_samples: u64,
    /// Electric steps ρ has been estimated from.
    pub electric_samples: u64,
    /// This run's electric steps: predicted and measured battery energy \[J\] (not saved: a run's records).
    #[serde(skip)]
    run_predicted_j: f64,
    #[serde(skip)]
    run_measured_j: f64,
    #[serde(skip)]
    run_electric_steps: u64,
}

impl Default for PlantEstimate {
    fn default() -> Self {
        let mut cov = [0.0; FUEL_FEATURES * FUEL_FEATURES];
        for i in 0..FUEL_FEATURES {
            cov[i * FUEL_FEATURES + i] = PRIOR_VARIANCE;
        }
        PlantEstimate {
            correction: PlantCorrection::default(),
            previous_ratio: None,
            last_ratio: None,
            fuel_covariance: cov,
            fuel_samples: 0,
            electric_samples: 0,
            run_predicted_j: 0.0,
            run_measured_j: 0.0,
            run_electric_steps: 0,
        }
    }
}

impl PlantEstimate {
    /// Start of a run: its electric records cleared.
    pub fn begin_run(&mut self) {
        self.run_predicted_j = 0.0;
        self.run_measured_j = 0.0;
        self.run_electric_steps = 0;
    }

    /// An electric step (engine off the whole step, demand positive): the model's and the measured mean battery
    /// power over it \[W\] and its length \[s\].
    #[inline]
    pub fn observe_electric(&mut self, predicted_w: f64, measured_w: f64, dt_s: f64) {
        if predicted_w >= MIN_ELECTRIC_POWER_W && measured_w.is_finite() && measured_w > 0.0 {
            self.run_predicted_j += predicted_w * dt_s;
            self.run_measured_j += measured_w * dt_s;
            self.run_electric_steps += 1;
        }
    }

    /// An engine-on step: the engine's operating point the model predicted, the model's fuel rate there without
    /// the fuel correction, and the measured mean fuel rate \[g/s\]. One recursive least-squares update with
    /// forgetting; allocation-free.
    #[inline]
    pub fn observe_fuel(
        &mut self,
        engine_speed_rad_s: f64,
        engine_torque_nm: f64,
        model_fuel_gps: f64,
        measured_fuel_gps: f64,
    ) {
        let y = measured_fuel_gps - model_fuel_gps;
        if !y.is_finite() || !engine_speed_rad_s.is_finite() || !engine_torque_nm.is_finite() {
            return;
        }
        const N: usize = FUEL_FEATURES;
        let phi = fuel_features(engine_speed_rad_s, engine_torque_nm);
        let p = &mut self.fuel_covariance;
        let mut pphi = [0.0; N];
        for i in 0..N {
            pphi[i] = (0..N).map(|j| p[i * N + j] * phi[j]).sum();
        }
        let denom = FORGETTING + (0..N).map(|i| phi[i] * pphi[i]).sum::<f64>();
        if !(denom.is_finite() && denom > 0.0) {
            return;
        }
        let err = y - self
            .correction
            .fuel_residual(engine_speed_rad_s, engine_torque_nm);
        for (c, g) in self.correction.fuel.iter_mut().zip(pphi) {
            *c += g / denom * err;
        }
        for i in 0..N {
            for j in 0..N {
                p[i * N + j] = (p[i * N + j] - pphi[i] * pphi[j] / denom) / FORGETTING;
            }
        }
        self.fuel_samples += 1;
    }

    /// End of a training run: ρ moves by a secant step on the run's ratio of measured to predicted electric
    /// energy (a plain ratio step the first time), if the run measured enough electric driving. Returns whether it
    /// moved.
    pub fn end_run(&mut self) -> bool {
        if self.run_predicted_j < MIN_ELECTRIC_ENERGY_J || self.run_measured_j <= 0.0 {
            return false;
        }
        let rho = self.correction.em_effectiveness;
        let ratio = self.run_measured_j / self.run_predicted_j;
        self.electric_samples += self.run_electric_steps;
        self.last_ratio = Some(ratio);
        if (ratio - 1.0).abs() <= RATIO_DEAD_BAND {
            return false;
        }
        // The model's electric battery power falls as ρ rises (less EM torque for the same demand), so the ratio
        // rises with ρ; r(ρ) = 1 is sought. The first step assumes r ∝ ρ; later ones use the slope between the last
        // two runs.
        let mut next = rho / ratio;
        if let Some((rho0, r0)) = self.previous_ratio {
            let slope = (ratio - r0) / (rho - rho0);
            if slope.is_finite() && slope > 0.0 && (rho - rho0).abs() > 1e-6 {
                next = rho + (1.0 - ratio) / slope;
            }
        }
        let (lo, hi) = EFFECTIVENESS_RANGE;
        let next = next.clamp(lo, hi);
        self.previous_ratio = Some((rho, ratio));
        self.correction.em_effectiveness = next;
        next != rho
    }

    /// Checks a loaded estimate (the problem, without the file name).
    pub fn validate(&self) -> Result<(), String> {
        let rho = self.correction.em_effectiveness;
        let (lo, hi) = EFFECTIVENESS_RANGE;
        if !(lo..=hi).contains(&rho) {
            return Err(format!("em_effectiveness {rho} is outside {lo}..{hi}"));
        }
        if let Some(i) = self.correction.fuel.iter().position(|x| !x.is_finite()) {
            return Err(format!("fuel[{i}] is not a finite number"));
        }
        if let Some(i) = self.fuel_covariance.iter().position(|x| !x.is_finite()) {
            return Err(format!("fuel_covariance[{i}] is not a finite number"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fuel_fit_recovers_a_willans_offset() {
        let mut e = PlantEstimate::default();
        // The plant burns 0.1 g/s more at every point, plus 0.2 g/s per 300 rad/s.
        for k in 0..3000 {
            let w = 100.0 + (k % 37) as f64 * 8.0;
            let t = 10.0 + (k % 23) as f64 * 4.0;
            let truth = 0.1 + 0.2 * w / SPEED_SCALE;
            e.observe_fuel(w, t, 1.0, 1.0 + truth);
        }
        let r = e.correction.fuel_residual(250.0, 50.0);
        assert!((r - (0.1 + 0.2 * 250.0 / SPEED_SCALE)).abs() < 1e-3, "{r}");
    }

    #[test]
    fn the_secant_finds_the_effectiveness() {
        // A plant whose EM gives 0.9 of the model's torque: the measured electric power at the model's ρ is that
        // of the torque demand / (0.9 k) plus a no-load loss, the predicted that of demand / (ρ k).
        let truth = 0.9;
        let power = |rho: f64| 1500.0 + 20_000.0 / rho;
        let mut e = PlantEstimate::default();
        for _ in 0..6 {
            e.begin_run();
            let rho = e.correction.em_effectiveness;
            for _ in 0..100 {
                e.observe_electric(power(rho), power(truth), 1.0);
            }
            e.end_run();
        }
        // It stops once the model predicts the measured energy within the dead band.
        let rho = e.correction.em_effectiveness;
        assert!(
            (power(truth) / power(rho) - 1.0).abs() <= RATIO_DEAD_BAND,
            "{rho}"
        );
        assert!((rho - truth).abs() < 0.03, "{rho}");
        assert!(e.previous_ratio.is_some());
    }

    #[test]
    fn too_little_electric_driving_moves_nothing() {
        let mut e = PlantEstimate::default();
        e.begin_run();
        e.observe_electric(5000.0, 6000.0, 1.0);
        assert!(!e.end_run());
        assert_eq!(e.correction.em_effectiveness, 1.0);
    }
}
