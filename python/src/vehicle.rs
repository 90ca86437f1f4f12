//! One vehicle of the environment: the forward plant driven along a cycle one 1 s supervisory step at a time, the
//! reward of each step, and the figures of the episode at its end. No FMI: this is the plant code the HevPlant FMU
//! wraps, stepped the way our master steps the FMU (reference at the step start with its slope, command held over
//! the step), so a command sequence gives the same run here and through the FMU.

use std::sync::Arc;

use hevsim_control::{QConfig, RewardParams};
use hevsim_optimal::economy::{
    battery_energy_from_soc, FuelEconomy, DEFAULT_EQUIVALENCE_EFFICIENCY,
};
use hevsim_powertrain::drive_quality::{self, RoadLoad};
use hevsim_powertrain::maps::Maps;
use hevsim_powertrain::params::PlantParams;
use hevsim_powertrain::plant::{Plant, PlantOutputs};

use crate::cycle_feed::Feed;
use crate::limits::Limits;
use crate::spaces::{ActionSpace, Feature};

/// Names accepted by [`reward_named`].
pub const REWARDS: &[&str] = &["paper", "learning"];

/// The reward constants of a learning configuration (`paper`: eqs. 26-28; `learning`: its offset and distance
/// credit), bound to the plant's fuel heating value as the controller FMU binds them.
pub fn reward_named(name: &str, params: &PlantParams) -> Result<RewardParams, String> {
    let mut r = match name {
        "paper" => QConfig::paper().reward,
        "learning" => QConfig::learning().reward,
        _ => {
            return Err(format!(
                "reward {name:?}: not one of {}",
                REWARDS.join(", ")
            ))
        }
    };
    r.q_lhv_j_per_kg = params.fuel_lhv;
    Ok(r)
}

/// How one vehicle is set up.
#[derive(Clone, Debug)]
pub struct VehicleSpec {
    pub params: PlantParams,
    pub feed: Arc<Feed>,
    pub actions: ActionSpace,
    pub reward: RewardParams,
    pub features: Vec<Feature>,
}

/// What one step gives back besides the observation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutcome {
    pub reward: f64,
    /// The cycle is over.
    pub terminated: bool,
    /// The EM torque command applied \[N.m\].
    pub em_torque_cmd: f64,
    /// Mean fuel rate \[g/s\] and battery terminal power \[W\] over the step.
    pub fuel_rate: f64,
    pub battery_power: f64,
}

/// The figures of a finished episode (also of an unfinished one, over the steps driven so far).
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeInfo {
    pub steps: usize,
    pub fuel_g: f64,
    pub distance_m: f64,
    pub soc_initial: f64,
    pub soc_final: f64,
    /// Chemical energy the battery gave \[J\] (NEC, from the SOC change; positive = drained).
    pub battery_energy_j: f64,
    /// Energy at the battery terminals \[J\] (the sum of the steps' mean power x 1 s; positive = discharged).
    pub battery_terminal_energy_j: f64,
    pub episode_return: f64,
    /// The fuel-only and the 0.30-corrected economy.
    pub economy: FuelEconomy,
    /// EPA speed tolerance: no excursion of 2 s or more (`powertrain::drive_quality`).
    pub trace_followed: bool,
    pub rmsse_kmh: f64,
    pub longest_excursion_s: f64,
    /// Tractive energy at the wheels \[J\] (powertrain and friction brakes: the kinetic energy gained plus the
    /// road load's work), summed over the steps where it was positive and, as a negative number, where it was
    /// negative; `None` unless the vehicle tracks energy ([`Vehicle::set_track_energy`]).
    pub tractive_j: Option<(f64, f64)>,
}

impl EpisodeInfo {
    /// (name, value) pairs, for a Python dict.
    pub fn fields(&self) -> Vec<(&'static str, f64)> {
        let e = &self.economy;
        let mut f = vec![
            ("steps", self.steps as f64),
            ("fuel_g", self.fuel_g),
            ("distance_m", self.distance_m),
            ("soc_initial", self.soc_initial),
            ("soc_final", self.soc_final),
            ("battery_energy_j", self.battery_energy_j),
            ("battery_terminal_energy_j", self.battery_terminal_energy_j),
            ("episode_return", self.episode_return),
            ("nec_fraction", e.nec_fraction),
            ("corrected_fuel_g", e.corrected_fuel_g),
            ("mpg", e.mpg),
            ("corrected_mpg", e.corrected_mpg),
            ("rmsse_kmh", self.rmsse_kmh),
            ("longest_excursion_s", self.longest_excursion_s),
        ];
        if let Some((pos, neg)) = self.tractive_j {
            f.push(("tractive_positive_j", pos));
            f.push(("tractive_negative_j", neg));
        }
        f
    }
}

/// The plant along its cycle.
#[derive(Clone, Debug)]
pub struct Vehicle {
    spec: VehicleSpec,
    plant: Plant,
    /// Communication points passed (0 after reset, `feed.steps` at the end).
    k: usize,
    soc_initial: f64,
    speed_before: f64,
    engine_on: bool,
    /// Vehicle speed at every communication point so far, for the drive-quality rating.
    driven: Vec<f64>,
    battery_terminal_energy_j: f64,
    episode_return: f64,
    /// `Some((positive, negative))` tractive energy so far when energy is tracked.
    tractive_j: Option<(f64, f64)>,
}

/// The part of the plant's energy ledger that is the work at the wheels: kinetic energy and road load \[J\].
fn wheel_work(plant: &Plant) -> f64 {
    let l = plant.ledger();
    l.kinetic + l.aero + l.rolling + l.grade
}

impl Vehicle {
    pub fn new(spec: VehicleSpec) -> Result<Vehicle, String> {
        let plant = new_plant(spec.params.clone())?;
        let mut driven = Vec::with_capacity(spec.feed.steps + 1);
        driven.push(0.0);
        Ok(Vehicle {
            soc_initial: spec.params.soc_init,
            spec,
            plant,
            k: 0,
            speed_before: 0.0,
            engine_on: false,
            driven,
            battery_terminal_energy_j: 0.0,
            episode_return: 0.0,
            tractive_j: None,
        })
    }

    /// Integrate the plant's energy ledger and sum the tractive energy at the wheels by sign, step by step (1 s,
    /// as a backward model's time step), from the next reset on. Off by default: it costs part of every sub-step.
    pub fn set_track_energy(&mut self, on: bool) {
        self.tractive_j = on.then_some((0.0, 0.0));
        self.plant.set_keep_ledger(on);
    }

    pub fn spec(&self) -> &VehicleSpec {
        &self.spec
    }

    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The physical limits that bound the observations.
    pub fn limits(&self) -> Limits {
        Limits::of(self.plant.powertrain())
    }

    /// (engine torque, EM torque) \[N.m\] at the current point, as the plant's outputs give them (the operating
    /// point the coming step's first sub-step applies).
    pub fn torques(&self) -> (f64, f64) {
        let [engine, _, em] = self.plant.deferred_outputs();
        (engine, em)
    }

    /// Steps of one episode.
    pub fn steps(&self) -> usize {
        self.spec.feed.steps
    }

    /// Communication points passed since the reset.
    pub fn step_index(&self) -> usize {
        self.k
    }

    pub fn is_done(&self) -> bool {
        self.k >= self.spec.feed.steps
    }

    /// Back to the start of the cycle, at rest, with `soc_init` (None: the parameters').
    pub fn reset(&mut self, soc_init: Option<f64>) -> Result<(), String> {
        let soc = soc_init.unwrap_or(self.spec.params.soc_init);
        if soc != self.plant.params().soc_init {
            let mut p = self.spec.params.clone();
            crate::plant_params::set(
                &mut p,
                "soc_init",
                &crate::plant_params::ParamValue::Real(soc),
            )?;
            self.plant = new_plant(p)?;
            self.plant.set_keep_ledger(self.tractive_j.is_some());
        } else {
            self.plant.reset();
        }
        if self.tractive_j.is_some() {
            self.tractive_j = Some((0.0, 0.0));
        }
        self.k = 0;
        self.soc_initial = soc;
        self.speed_before = 0.0;
        self.engine_on = false;
        self.driven.clear();
        self.driven.push(self.outputs().vehicle_speed);
        self.battery_terminal_energy_j = 0.0;
        self.episode_return = 0.0;
        Ok(())
    }

    /// The plant's outputs at the current point, without the three that need an evaluation of their own (engine
    /// torque and speed, EM torque), which no observation uses.
    #[inline]
    pub fn outputs(&self) -> &PlantOutputs {
        self.plant.outputs_except_operating_point()
    }

    /// Writes the observation into `out` (one value per feature).
    #[inline]
    pub fn observe(&self, out: &mut [f64]) {
        let o = self.outputs();
        for (x, f) in out.iter_mut().zip(&self.spec.features) {
            *x = match f {
                Feature::VehicleSpeed => o.vehicle_speed,
                Feature::TorqueDemand => o.torque_demand,
                Feature::Soc => o.soc,
                Feature::Acceleration => (o.vehicle_speed - self.speed_before) / self.spec.feed.h,
                Feature::EngineOn => f64::from(u8::from(self.engine_on)),
                Feature::Gear => o.gear as f64,
            };
        }
    }

    /// One step with action `a` of the action space.
    #[inline]
    pub fn step(&mut self, a: f64) -> Result<StepOutcome, String> {
        let torque = self.spec.actions.torque(a)?;
        self.step_torque(torque)
    }

    /// One step with the EM torque command `torque` \[N.m\] itself, whatever the action space (the baselines
    /// command any torque).
    #[inline]
    pub fn step_torque(&mut self, torque: f64) -> Result<StepOutcome, String> {
        let f = &self.spec.feed;
        if self.k >= f.steps {
            return Err(format!(
                "the episode ended after {} steps (the end of cycle {}): call reset",
                f.steps, f.cycle.name
            ));
        }
        if !torque.is_finite() {
            return Err(format!("EM torque command {torque} N.m is not finite"));
        }
        let k = self.k;
        self.speed_before = self.outputs().vehicle_speed;
        let work_before = self.tractive_j.map(|_| wheel_work(&self.plant));
        self.plant
            .step(f.time(k), f.h, f.at_point[k], f.slope[k], torque)
            .map_err(|e| e.to_string())?;
        if let (Some(w0), Some((pos, neg))) = (work_before, self.tractive_j.as_mut()) {
            let w = wheel_work(&self.plant) - w0;
            if w > 0.0 {
                *pos += w;
            } else {
                *neg += w;
            }
        }
        self.k += 1;
        let o = *self.outputs();
        self.engine_on = o.fuel_rate > 0.0;
        self.driven.push(o.vehicle_speed);
        self.battery_terminal_energy_j += o.battery_power * f.h;
        let reward = self
            .spec
            .reward
            .reward_at(o.fuel_rate, o.battery_power, o.vehicle_speed);
        self.episode_return += reward;
        Ok(StepOutcome {
            reward,
            terminated: self.k >= f.steps,
            em_torque_cmd: torque,
            fuel_rate: o.fuel_rate,
            battery_power: o.battery_power,
        })
    }

    /// The episode's figures over the steps driven so far.
    pub fn episode_info(&self) -> EpisodeInfo {
        let o = self.outputs();
        let pt = self.plant.powertrain();
        let f = &self.spec.feed;
        let n = self.driven.len();
        let time: Vec<f64> = (0..n).map(|k| f.time(k)).collect();
        let quality = drive_quality::evaluate(
            &time,
            &f.at_point[..n],
            &self.driven,
            &RoadLoad::from_params(&self.spec.params),
        );
        let (trace_followed, rmsse_kmh, longest_excursion_s) = match quality {
            Ok(q) => (q.trace_followed, q.rmsse_kmh, q.longest_excursion_s),
            Err(_) => (false, f64::NAN, f64::NAN),
        };
        EpisodeInfo {
            steps: self.k,
            fuel_g: o.fuel_mass,
            distance_m: o.distance,
            soc_initial: self.soc_initial,
            soc_final: o.soc,
            battery_energy_j: battery_energy_from_soc(pt, self.soc_initial, o.soc),
            battery_terminal_energy_j: self.battery_terminal_energy_j,
            episode_return: self.episode_return,
            economy: FuelEconomy::from_soc(
                pt,
                o.fuel_mass,
                o.distance,
                self.soc_initial,
                o.soc,
                DEFAULT_EQUIVALENCE_EFFICIENCY,
            ),
            trace_followed,
            rmsse_kmh,
            longest_excursion_s,
            tractive_j: self.tractive_j,
        }
    }
}

/// The plant without the energy ledger, which nothing here reads (as in the FMU).
fn new_plant(params: PlantParams) -> Result<Plant, String> {
    let mut plant = Plant::new(params, Maps::embedded_arc()).map_err(|e| e.to_string())?;
    plant.set_keep_ledger(false);
    Ok(plant)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::cycle_feed::load_cycle;
    use crate::spaces::DEFAULT_FEATURES;

    pub(crate) fn spec(cycle: &str, actions: &str) -> VehicleSpec {
        let params = PlantParams::default();
        VehicleSpec {
            reward: reward_named("paper", &params).unwrap(),
            params,
            feed: Arc::new(Feed::new(load_cycle(cycle).unwrap()).unwrap()),
            actions: ActionSpace::named(actions, None).unwrap(),
            features: Feature::ALL.to_vec(),
        }
    }

    #[test]
    fn an_episode_against_the_plant_stepped_directly() {
        let mut v = Vehicle::new(spec("udds", "continuous")).unwrap();
        let feed = v.spec().feed.clone();
        let mut plant = Plant::new(PlantParams::default(), Maps::embedded_arc()).unwrap();
        let mut obs = vec![0.0; Feature::ALL.len()];
        let limits = v.limits();
        let (lo, hi): (Vec<f64>, Vec<f64>) = Feature::ALL.iter().map(|f| f.bounds(&limits)).unzip();
        let mut ret = 0.0;
        for k in 0..feed.steps {
            let cmd = 40.0 * ((k % 7) as f64 - 2.0);
            let out = v.step(cmd).unwrap();
            plant
                .step(k as f64, 1.0, feed.at_point[k], feed.slope[k], cmd)
                .unwrap();
            assert_eq!(out.terminated, k + 1 == feed.steps);
            assert_eq!(out.fuel_rate, plant.outputs().fuel_rate);
            ret += out.reward;
            v.observe(&mut obs);
            for (i, x) in obs.iter().enumerate() {
                assert!(
                    *x >= lo[i] && *x <= hi[i],
                    "{:?} = {x} at {k}",
                    Feature::ALL[i]
                );
            }
        }
        assert!(v.step(0.0).unwrap_err().contains("call reset"));
        let info = v.episode_info();
        assert_eq!(info.fuel_g, plant.outputs().fuel_mass);
        assert_eq!(info.soc_final, plant.outputs().soc);
        assert_eq!(info.episode_return, ret);
        assert!(info.trace_followed, "{info:?}");
        assert!(
            info.fuel_g > 100.0 && info.distance_m > 11_000.0,
            "{info:?}"
        );
        v.reset(Some(0.5)).unwrap();
        assert_eq!(v.outputs().soc, 0.5);
        assert!(v
            .reset(Some(1.5))
            .unwrap_err()
            .contains("soc_init: value 1.5"));
    }

    #[test]
    fn observations_stay_within_their_bounds_whatever_the_commands() {
        for cycle in ["udds", "hwfet", "wltc"] {
            for pattern in 0..3 {
                let mut s = spec(cycle, "continuous");
                s.actions = ActionSpace::named("continuous", Some((-1000.0, 1000.0))).unwrap();
                let mut v = Vehicle::new(s).unwrap();
                let limits = v.limits();
                let bounds: Vec<(f64, f64)> =
                    Feature::ALL.iter().map(|f| f.bounds(&limits)).collect();
                let mut obs = vec![0.0; bounds.len()];
                for k in 0..v.steps() {
                    let cmd = match pattern {
                        0 => -1000.0,
                        1 => 1000.0,
                        _ => 1000.0 * (k as f64 * 0.7).sin(),
                    };
                    v.step(cmd).unwrap();
                    v.observe(&mut obs);
                    for (i, (x, (lo, hi))) in obs.iter().zip(&bounds).enumerate() {
                        assert!(
                            lo.is_finite() && hi.is_finite() && x >= lo && x <= hi,
                            "{cycle} pattern {pattern} step {k}: {:?} = {x} outside [{lo}, {hi}]",
                            Feature::ALL[i]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn tractive_energy_is_the_ledger_work_at_the_wheels_by_sign() {
        let mut v = Vehicle::new(spec("udds", "paper")).unwrap();
        v.set_track_energy(true);
        v.reset(Some(0.55)).unwrap();
        while !v.is_done() {
            v.step(9.0).unwrap();
        }
        let (pos, neg) = v.episode_info().tractive_j.unwrap();
        let l = v.plant().ledger();
        // the car ends at rest: all the net work went into the road load
        assert!(pos > 4e6 && neg < -1e6, "{pos} {neg}");
        assert!(((pos + neg) - (l.kinetic + l.aero + l.rolling + l.grade)).abs() < 1e-6 * pos);
        assert!(l.residual().abs() < 1e-9 * l.fuel.max(1.0), "{l:?}");
        assert_eq!(
            Vehicle::new(spec("udds", "paper"))
                .unwrap()
                .episode_info()
                .tractive_j,
            None
        );
    }

    #[test]
    fn default_features_are_the_controller_inputs() {
        let mut s = spec("hwfet", "paper");
        s.features = DEFAULT_FEATURES.to_vec();
        let mut v = Vehicle::new(s).unwrap();
        v.step(9.0).unwrap();
        let mut obs = [0.0; 3];
        v.observe(&mut obs);
        let o = v.outputs();
        assert_eq!(obs, [o.vehicle_speed, o.torque_demand, o.soc]);
        assert!(v.step(20.0).unwrap_err().contains("action 20"));
    }
}
