//! Quasi-static (backward-looking) runs of any strategy over [`CycleSteps`]: the speed follows the cycle exactly,
//! each step is one [`Powertrain::evaluate`] at the step's mean speed with the step's demand (or brake pedal) and
//! the strategy's EM command, SOC integrates the resulting battery current over the step. The DP, ECMS, adaptive
//! ECMS and the rule-based split are all compared on this one model, so differences are the strategies' own.
//!
//! A strategy sees, at step k: the mean speed and the torque demand of the step (what the plant's outputs would
//! show for that step), the SOC at its start and the means of the previous step (fuel rate, battery power).

use hevsim_control::closed_loop::{self, LoopPlant};
use hevsim_control::{AecmsParams, ControlError, Controller, Observation, Settings, StrategyKind};
use hevsim_powertrain::baseline::rule_based_em_torque;
use hevsim_powertrain::plant::PlantOutputs;
use hevsim_powertrain::powertrain::{OperatingPoint, Powertrain};
use serde::{Deserialize, Serialize};

use crate::economy::{FuelEconomy, DEFAULT_EQUIVALENCE_EFFICIENCY};
use crate::steps::{CycleSteps, Step, StepKind};

/// One step applied to the quasi-static model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Applied {
    pub op: OperatingPoint,
    /// g over the step.
    pub fuel_g: f64,
    /// SOC at the end of the step.
    pub soc_next: f64,
    /// J, terminal energy out of the battery over the step.
    pub battery_terminal_j: f64,
    /// J, chemical energy out of the battery (Uoc * I * dt, as the plant's ledger).
    pub battery_chemical_j: f64,
    /// J, work at the engine crankshaft.
    pub engine_work_j: f64,
    /// The wheels delivered the step's force (within 1e-6 relative): the cycle is followed.
    pub followed: bool,
}

/// Brake pedal for a braking step under a supervisor command: a driver brakes harder when the supervisor motors
/// (the request `T_cmd + theta * T_EM,min` must still give the step's force); a charging command is compensated by
/// the engine under the wheel split, so the pedal is the step's own.
#[inline]
fn pedal(pt: &Powertrain, step: &Step, em_cmd: f64) -> f64 {
    if step.kind != StepKind::Braking || em_cmd <= 0.0 {
        return step.brake;
    }
    let t_req = pt.em.torque_for_wheel_force(step.wheel_force);
    ((t_req - em_cmd) / pt.em.torque_min_rated).clamp(0.0, 1.0)
}

/// Applies `em_cmd` \[N.m\] over `step` from `soc`.
#[inline]
pub fn apply(pt: &Powertrain, step: &Step, em_cmd: f64, soc: f64) -> Applied {
    let op = pt.evaluate(
        step.v_mean,
        step.gear,
        step.torque_demand,
        em_cmd,
        pedal(pt, step, em_cmd),
        soc,
        step.dt,
    );
    let i = op.battery_current;
    let delivered = op.wheel_force - op.friction_brake_force;
    let followed = step.kind == StepKind::Standstill
        || (delivered - step.wheel_force).abs() <= 1e-6 * (1.0 + step.wheel_force.abs());
    Applied {
        op,
        fuel_g: op.fuel_rate_gps * step.dt,
        soc_next: soc + pt.battery.soc_rate(i) * step.dt,
        battery_terminal_j: op.battery_power_w * step.dt,
        battery_chemical_j: op.battery_ocv * i * step.dt,
        engine_work_j: op.engine_torque * op.engine_speed * step.dt,
        followed,
    }
}

/// What a strategy sees at step `k`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PolicyInput<'a> {
    pub k: usize,
    pub step: &'a Step,
    /// SOC at the start of the step.
    pub soc: f64,
    /// g/s, mean fuel rate of the previous step (0 at the first).
    pub prev_fuel_rate: f64,
    /// W, mean battery power of the previous step (0 at the first).
    pub prev_battery_power: f64,
}

/// A quasi-static run: time series and totals.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct QssRun {
    pub strategy: String,
    pub cycle: String,
    /// s, `steps + 1` sample times.
    pub time_s: Vec<f64>,
    /// SOC at each sample time.
    pub soc: Vec<f64>,
    /// N.m, the strategy's command per step.
    pub em_torque_cmd: Vec<f64>,
    /// N.m, EM torque actually produced per step (limits and regenerative braking included).
    pub em_torque: Vec<f64>,
    /// N.m, engine torque per step.
    pub engine_torque: Vec<f64>,
    pub gear: Vec<u8>,
    /// g per step.
    pub fuel_g_step: Vec<f64>,
    pub fuel_g: f64,
    pub distance_m: f64,
    pub soc_init: f64,
    pub soc_final: f64,
    /// J, terminal energy out of the battery (includes the I²R losses; not used for the correction).
    pub battery_terminal_j: f64,
    /// J, sum of Uoc * I * dt (cross-check of the NEC from the SOCs).
    pub battery_chemical_j: f64,
    /// J, work at the crankshaft.
    pub engine_work_j: f64,
    /// Engine work / fuel energy (0 without fuel).
    pub engine_efficiency_mean: f64,
    /// Steps where the wheels did not deliver the cycle's force.
    pub unmet_steps: usize,
    /// Steps where the EM/battery limits cut the strategy's command.
    pub limited_steps: usize,
    /// Economy with the NEC from the initial and final SOC ([`FuelEconomy::from_soc`]).
    pub economy: FuelEconomy,
}

/// A quasi-static run in progress: the loop's plant ([`LoopPlant`]) over `steps`, recording into its [`QssRun`].
struct QssPlant<'a> {
    pt: &'a Powertrain,
    steps: &'a CycleSteps,
    run: QssRun,
    soc: f64,
    prev_fuel_rate: f64,
    prev_battery_power: f64,
}

impl<'a> QssPlant<'a> {
    fn new(pt: &'a Powertrain, steps: &'a CycleSteps, soc0: f64, strategy: &str) -> Self {
        let n = steps.len();
        let mut run = QssRun {
            strategy: strategy.to_string(),
            cycle: steps.name.clone(),
            time_s: steps.time_s.clone(),
            soc: Vec::with_capacity(n + 1),
            em_torque_cmd: Vec::with_capacity(n),
            em_torque: Vec::with_capacity(n),
            engine_torque: Vec::with_capacity(n),
            gear: Vec::with_capacity(n),
            fuel_g_step: Vec::with_capacity(n),
            fuel_g: 0.0,
            distance_m: steps.distance(),
            soc_init: soc0,
            soc_final: soc0,
            battery_terminal_j: 0.0,
            battery_chemical_j: 0.0,
            engine_work_j: 0.0,
            engine_efficiency_mean: 0.0,
            unmet_steps: 0,
            limited_steps: 0,
            economy: FuelEconomy::new(0.0, 0.0, 0.0, 1.0, 1.0),
        };
        run.soc.push(soc0);
        QssPlant {
            pt,
            steps,
            run,
            soc: soc0,
            prev_fuel_rate: 0.0,
            prev_battery_power: 0.0,
        }
    }

    fn input(&self, k: usize) -> PolicyInput<'a> {
        PolicyInput {
            k,
            step: &self.steps.steps[k],
            soc: self.soc,
            prev_fuel_rate: self.prev_fuel_rate,
            prev_battery_power: self.prev_battery_power,
        }
    }

    fn step(&mut self, k: usize, cmd: f64) {
        let step = &self.steps.steps[k];
        let a = apply(self.pt, step, cmd, self.soc);
        let run = &mut self.run;
        run.em_torque_cmd.push(cmd);
        run.em_torque.push(a.op.em_torque);
        run.engine_torque.push(a.op.engine_torque);
        run.gear.push(step.gear);
        run.fuel_g_step.push(a.fuel_g);
        run.fuel_g += a.fuel_g;
        run.battery_terminal_j += a.battery_terminal_j;
        run.battery_chemical_j += a.battery_chemical_j;
        run.engine_work_j += a.engine_work_j;
        run.unmet_steps += usize::from(!a.followed || !step.brake_followable);
        run.limited_steps += usize::from(a.op.em_limited);
        self.prev_fuel_rate = a.op.fuel_rate_gps;
        self.prev_battery_power = a.op.battery_power_w;
        self.soc = a.soc_next;
        run.soc.push(self.soc);
    }

    fn finish(self) -> QssRun {
        let (pt, soc) = (self.pt, self.soc);
        let mut run = self.run;
        run.soc_final = soc;
        let fuel_j = run.fuel_g * 1e-3 * pt.params.fuel_lhv;
        run.engine_efficiency_mean = if fuel_j > 0.0 {
            run.engine_work_j / fuel_j
        } else {
            0.0
        };
        run.economy = FuelEconomy::from_soc(
            pt,
            run.fuel_g,
            run.distance_m,
            run.soc_init,
            soc,
            DEFAULT_EQUIVALENCE_EFFICIENCY,
        );
        run
    }
}

impl LoopPlant for QssPlant<'_> {
    type Error = ControlError;

    /// The step's mean speed and demand, the SOC at its start and the previous step's means, as the controller
    /// FMU sees a plant; after the last step, the final state (the cycle's end speed, no demand, the last step's
    /// mean fuel rate).
    fn observe(&mut self, k: usize) -> Observation {
        if let Some(step) = self.steps.steps.get(k) {
            return Observation {
                vehicle_speed: step.v_mean,
                torque_demand: step.torque_demand,
                soc: self.soc,
                fuel_rate: self.prev_fuel_rate,
                battery_power: self.prev_battery_power,
                gear: 0,
            };
        }
        let last = self.steps.steps.last();
        Observation {
            vehicle_speed: last.map_or(0.0, |s| s.v1),
            torque_demand: 0.0,
            soc: self.soc,
            fuel_rate: self
                .run
                .fuel_g_step
                .last()
                .map_or(0.0, |f| f / last.map_or(1.0, |s| s.dt)),
            battery_power: 0.0,
            gear: 0,
        }
    }

    fn apply(&mut self, k: usize, em_torque_cmd: f64) -> Result<(), ControlError> {
        self.step(k, em_torque_cmd);
        Ok(())
    }
}

/// Runs `policy` (returns the EM command in N.m) over `steps` from `soc0`.
pub fn simulate(
    pt: &Powertrain,
    steps: &CycleSteps,
    soc0: f64,
    strategy: &str,
    mut policy: impl FnMut(&PolicyInput) -> f64,
) -> QssRun {
    let mut plant = QssPlant::new(pt, steps, soc0, strategy);
    for k in 0..steps.len() {
        let cmd = policy(&plant.input(k));
        plant.step(k, cmd);
    }
    plant.finish()
}

impl QssRun {
    /// The same run's economy at another equivalence efficiency.
    pub fn economy_at(&self, pt: &Powertrain, equivalence_efficiency: f64) -> FuelEconomy {
        FuelEconomy::from_soc(
            pt,
            self.fuel_g,
            self.distance_m,
            self.soc_init,
            self.soc_final,
            equivalence_efficiency,
        )
    }
}

/// Replays a per-step EM command schedule (e.g. [`crate::dp::DpSolution::em_torque_schedule`]); missing entries are 0.
pub fn run_schedule(
    pt: &Powertrain,
    steps: &CycleSteps,
    soc0: f64,
    strategy: &str,
    schedule: &[f64],
) -> QssRun {
    simulate(pt, steps, soc0, strategy, |p| {
        schedule.get(p.k).copied().unwrap_or(0.0)
    })
}

/// The controller (any strategy) in the loop ([`closed_loop::run_episode`]) on the quasi-static model: at each step
/// it sees the step's mean speed and demand, the SOC at its start and the previous step's means, as the controller
/// FMU sees a plant; the episode is finished with the final state.
pub fn run_controller(
    pt: &Powertrain,
    steps: &CycleSteps,
    soc0: f64,
    ctrl: &mut Controller,
) -> Result<QssRun, ControlError> {
    let name = ctrl.strategy().map_or("unregistered", StrategyKind::as_str);
    let mut plant = QssPlant::new(pt, steps, soc0, name);
    closed_loop::run_episode(ctrl, &mut plant, steps.len())?;
    Ok(plant.finish())
}

fn model_controller(pt: &Powertrain, strategy: StrategyKind, aecms: AecmsParams) -> Controller {
    let mut settings = Settings {
        strategy,
        aecms,
        ..Settings::default()
    };
    closed_loop::for_plant(&mut settings, &pt.params, Some(pt.clone()));
    Controller::new(settings).expect("default ECMS settings are valid")
}

/// The project's ECMS baseline (paper's S = 3, 1 N.m grid over -100..250 N.m) through the controller.
pub fn run_ecms(pt: &Powertrain, steps: &CycleSteps, soc0: f64) -> QssRun {
    let mut c = model_controller(pt, StrategyKind::Ecms, AecmsParams::default());
    run_controller(pt, steps, soc0, &mut c).expect("ECMS on the quasi-static model")
}

/// Adaptive ECMS with `params` through the controller.
pub fn run_aecms(pt: &Powertrain, steps: &CycleSteps, soc0: f64, params: AecmsParams) -> QssRun {
    params.validate().expect("valid adaptive-ECMS parameters");
    let mut c = model_controller(pt, StrategyKind::Aecms, params);
    run_controller(pt, steps, soc0, &mut c).expect("adaptive ECMS on the quasi-static model")
}

/// The powertrain crate's rule-based split ([`rule_based_em_torque`]).
pub fn run_rule_based(pt: &Powertrain, steps: &CycleSteps, soc0: f64) -> QssRun {
    simulate(pt, steps, soc0, "rule_based", |p| {
        let out = PlantOutputs {
            vehicle_speed: p.step.v_mean,
            torque_demand: p.step.torque_demand,
            soc: p.soc,
            gear: p.step.gear as i32,
            ..PlantOutputs::default()
        };
        rule_based_em_torque(pt, &out)
    })
}
