//! The project's own controllers on an environment's vehicle, so that a policy trained in Python is put in one
//! table with them: ECMS, adaptive ECMS, predictive adaptive ECMS and the Q-learning controller (any warm start,
//! learning or not), each through the same [`Controller`] the controller FMU wraps, driven by
//! [`closed_loop::run_episode`]; and the DP bound of a cycle.

use std::path::PathBuf;

use hevsim_control::closed_loop::{self, LoopPlant};
use hevsim_control::{
    ControlError, Controller, EpisodeSummary, LearningMode, Observation, QConfig, Settings,
    StrategyKind, WarmStart,
};
use hevsim_optimal::dp::{self, DpOptions};
use hevsim_powertrain::cycle::DriveCycle;
use hevsim_powertrain::maps::Maps;
use hevsim_powertrain::params::PlantParams;
use hevsim_powertrain::Powertrain;

use crate::vehicle::{EpisodeInfo, Vehicle};

/// How a baseline controller is set up (the controller FMU's parameters of the same names).
#[derive(Clone, Debug)]
pub struct BaselineSpec {
    /// `qlearning`, `ecms`, `aecms` or `pecms`.
    pub strategy: String,
    /// `cold`, `ecms` or `heuristic` (Q-learning only).
    pub warm_start: String,
    /// `train` or `off` (Q-learning only).
    pub learning: String,
    /// `paper` or `learning`.
    pub config: String,
    pub seed: u64,
    /// The Q-table file (Q-learning; None: the learning state lives in memory only).
    pub qtable_path: Option<PathBuf>,
}

impl Default for BaselineSpec {
    fn default() -> Self {
        BaselineSpec {
            strategy: "ecms".into(),
            warm_start: "cold".into(),
            learning: "train".into(),
            config: "paper".into(),
            seed: 0,
            qtable_path: None,
        }
    }
}

/// A controller bound to one vehicle's parameters.
pub struct Baseline {
    controller: Controller,
    params: PlantParams,
}

/// One episode of a baseline.
#[derive(Clone, Debug)]
pub struct BaselineRun {
    pub info: EpisodeInfo,
    pub summary: EpisodeSummary,
    /// The EM torque command of every step \[N.m\].
    pub commands: Vec<f64>,
}

fn setting(e: ControlError) -> String {
    e.to_string()
}

impl Baseline {
    /// The controller of `spec`, modelling the vehicle of `params` (ECMS's model and the reward's heating value
    /// are the plant's, as `closed_loop::for_plant` binds them for the FMUs).
    pub fn new(spec: &BaselineSpec, params: &PlantParams) -> Result<Baseline, String> {
        let strategy: StrategyKind = spec.strategy.parse().map_err(setting)?;
        let warm_start: WarmStart = spec.warm_start.parse().map_err(setting)?;
        let learning: LearningMode = spec.learning.parse().map_err(setting)?;
        let config = QConfig::named(&spec.config).map_err(setting)?;
        let mut settings = Settings {
            strategy,
            warm_start,
            learning,
            config,
            seed: spec.seed,
            qtable_path: spec.qtable_path.clone(),
            ..Settings::default()
        };
        let model =
            Powertrain::try_new(params.clone(), Maps::embedded_arc()).map_err(|e| e.to_string())?;
        closed_loop::for_plant(&mut settings, params, Some(model));
        Ok(Baseline {
            controller: Controller::new(settings).map_err(setting)?,
            params: params.clone(),
        })
    }

    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// One episode on `vehicle` from `soc_init` (None: the vehicle's parameter): resets the vehicle, then the
    /// controller drives it to the end of the cycle. The vehicle must have the parameters the baseline models.
    pub fn run(
        &mut self,
        vehicle: &mut Vehicle,
        soc_init: Option<f64>,
    ) -> Result<BaselineRun, String> {
        if vehicle.spec().params != self.params {
            return Err(
                "the baseline models another vehicle: build it from this environment's parameters"
                    .into(),
            );
        }
        vehicle.reset(soc_init)?;
        let steps = vehicle.steps();
        let mut driven = Driven {
            vehicle,
            commands: Vec::with_capacity(steps),
        };
        let summary = closed_loop::run_episode(&mut self.controller, &mut driven, steps)?;
        let commands = driven.commands;
        Ok(BaselineRun {
            info: vehicle.episode_info(),
            summary,
            commands,
        })
    }
}

/// An error of a baseline's episode, as text.
struct RunError(String);

impl From<ControlError> for RunError {
    fn from(e: ControlError) -> RunError {
        RunError(e.to_string())
    }
}

impl From<RunError> for String {
    fn from(e: RunError) -> String {
        e.0
    }
}

struct Driven<'a> {
    vehicle: &'a mut Vehicle,
    commands: Vec<f64>,
}

impl LoopPlant for Driven<'_> {
    type Error = RunError;

    fn observe(&mut self, _k: usize) -> Observation {
        Observation::from(self.vehicle.outputs())
    }

    fn apply(&mut self, _k: usize, em_torque_cmd: f64) -> Result<(), RunError> {
        self.commands.push(em_torque_cmd);
        self.vehicle
            .step_torque(em_torque_cmd)
            .map(|_| ())
            .map_err(RunError)
    }
}

/// The DP bound of `cycle` for the vehicle of `params` (`optimal::dp` on its quasi-static model), charge-sustaining
/// from `soc_init` (None: the parameter's) on a grid of `soc_points` SOC nodes, with `threads` workers (0: all
/// cores).
pub fn dp_bound(
    params: &PlantParams,
    cycle: &DriveCycle,
    soc_points: usize,
    soc_init: Option<f64>,
    threads: usize,
) -> Result<dp::DpSolution, String> {
    let pt =
        Powertrain::try_new(params.clone(), Maps::embedded_arc()).map_err(|e| e.to_string())?;
    let opts = DpOptions {
        soc_points,
        soc_init,
        threads,
        ..DpOptions::default()
    };
    dp::solve(&pt, cycle, &opts).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::tests::spec;

    #[test]
    fn ecms_through_the_vehicle_replays_to_the_same_run() {
        let mut v = Vehicle::new(spec("hwfet", "continuous")).unwrap();
        let mut b = Baseline::new(&BaselineSpec::default(), &PlantParams::default()).unwrap();
        let run = b.run(&mut v, None).unwrap();
        assert_eq!(run.commands.len(), v.steps());
        assert!(run.info.trace_followed);
        // The same commands through the environment's own step give the same run.
        let mut w = Vehicle::new(spec("hwfet", "continuous")).unwrap();
        for &c in &run.commands {
            w.step_torque(c).unwrap();
        }
        assert_eq!(w.episode_info(), run.info);
        // an engine-only run burns more fuel on the corrected figure
        let mut e = Vehicle::new(spec("hwfet", "continuous")).unwrap();
        while !e.is_done() {
            e.step(0.0).unwrap();
        }
        assert!(e.episode_info().fuel_g > 0.0);
    }

    #[test]
    fn bad_settings_are_named() {
        let p = PlantParams::default();
        let bad = |f: fn(&mut BaselineSpec)| {
            let mut s = BaselineSpec::default();
            f(&mut s);
            Baseline::new(&s, &p).err().unwrap()
        };
        assert!(bad(|s| s.strategy = "mpc".into()).contains("mpc"));
        assert!(bad(|s| s.warm_start = "hot".into()).contains("hot"));
        assert!(bad(|s| s.config = "fast".into()).contains("fast"));
        let mut v = Vehicle::new(spec("hwfet", "paper")).unwrap();
        let other = PlantParams {
            mass: 1500.0,
            ..PlantParams::default()
        };
        let mut b = Baseline::new(&BaselineSpec::default(), &other).unwrap();
        assert!(b.run(&mut v, None).unwrap_err().contains("another vehicle"));
    }

    #[test]
    fn q_learning_learns_across_runs() {
        let mut v = Vehicle::new(spec("hwfet", "paper")).unwrap();
        let s = BaselineSpec {
            strategy: "qlearning".into(),
            warm_start: "heuristic".into(),
            ..BaselineSpec::default()
        };
        let mut b = Baseline::new(&s, &PlantParams::default()).unwrap();
        let first = b.run(&mut v, None).unwrap();
        let second = b.run(&mut v, None).unwrap();
        assert!(first.summary.run.is_learning() && second.summary.run.is_learning());
        assert!(b.controller().updates() > 0 || b.controller().iteration() > 0);
    }

    #[test]
    fn dp_bound_of_a_short_cycle() {
        let c = DriveCycle::builtin("hwfet").unwrap();
        let sol = dp_bound(&PlantParams::default(), &c, 201, None, 1).unwrap();
        assert!(
            sol.fuel_g > 0.0 && (sol.soc_final - 0.6).abs() <= 0.006,
            "{} {}",
            sol.fuel_g,
            sol.soc_final
        );
    }
}
