//! What a run is judged by, accumulated at each communication point with no allocation: fuel, distance, SOC,
//! battery energy and speed tracking. The reference and the vehicle speed at every point are kept (in buffers
//! allocated once per run for every point of the cycle) for the drive-quality rating at the end
//! ([`hevsim_powertrain::drive_quality`]: the EPA speed tolerance and the SAE J2951 ratings), which says whether the
//! run followed the trace at all.

use hevsim_powertrain::drive_quality::{self, DriveQuality, RoadLoad};
use hevsim_powertrain::units;
use serde::Serialize;

use super::signals::idx;

/// Tracking tolerance of `time_within_2mph` \[m/s\]: the drive-quality band's.
pub const TRACKING_TOLERANCE_MPS: f64 = hevsim_powertrain::drive_quality::SPEED_TOLERANCE_MPS;

/// Running totals of one run.
#[derive(Debug, Clone)]
pub struct Accumulator {
    points: usize,
    within: usize,
    max_error: f64,
    fuel_integrated: f64,
    energy: f64,
    distance_trapezoid: f64,
    prev_speed: f64,
    soc_initial: f64,
    soc_final: f64,
    fuel_mass: Option<f64>,
    distance: Option<f64>,
    /// The plant's `fuel_mass` and `distance` at the first point: its totals are counted from there (a run that
    /// continues a simulation, as the charge balance's back-to-back repeats, starts from non-zero totals).
    fuel_mass_start: f64,
    distance_start: f64,
    /// `points` at the last observation that included `fuel_mass` and `distance`.
    exact_at: usize,
    /// Time, reference and vehicle speed at every point observed, for [`drive_quality::evaluate`].
    time: Vec<f64>,
    target: Vec<f64>,
    driven: Vec<f64>,
    road: RoadLoad,
}

impl Accumulator {
    /// `has_fuel_mass` / `has_distance`: whether the plant's own `fuel_mass` / `distance` are connected (exact),
    /// else they are integrated from `fuel_rate` (a mean over the step, so exact too) and `vehicle_speed`
    /// (trapezoidal). `points`: the communication points the run will observe (steps + 1), so that the speed
    /// buffers never grow in the step loop. `road`: the vehicle's road load for the J2951 energy ratings.
    pub fn new(
        has_fuel_mass: bool,
        has_distance: bool,
        points: usize,
        road: RoadLoad,
    ) -> Accumulator {
        Accumulator {
            points: 0,
            within: 0,
            max_error: 0.0,
            fuel_integrated: 0.0,
            energy: 0.0,
            distance_trapezoid: 0.0,
            prev_speed: 0.0,
            soc_initial: 0.0,
            soc_final: 0.0,
            fuel_mass: has_fuel_mass.then_some(0.0),
            distance: has_distance.then_some(0.0),
            fuel_mass_start: 0.0,
            distance_start: 0.0,
            exact_at: 0,
            time: Vec::with_capacity(points),
            target: Vec::with_capacity(points),
            driven: Vec::with_capacity(points),
            road,
        }
    }

    /// The plant's outputs at communication point k, time `t` (our units), the reference there and the step `h`
    /// that led to it (ignored at k = 0). `all`: `values` holds every connected output, not only the controller's
    /// inputs.
    #[inline]
    pub fn observe(&mut self, k: usize, t: f64, speed_ref: f64, values: &[f64], h: f64, all: bool) {
        let v = values[idx::VEHICLE_SPEED];
        let err = (speed_ref - v).abs();
        self.points += 1;
        self.time.push(t);
        self.target.push(speed_ref);
        self.driven.push(v);
        if err <= TRACKING_TOLERANCE_MPS {
            self.within += 1;
        }
        if err > self.max_error || err.is_nan() {
            self.max_error = err;
        }
        if k == 0 {
            self.soc_initial = values[idx::SOC];
        } else {
            self.fuel_integrated += values[idx::FUEL_RATE] * h;
            self.energy += values[idx::BATTERY_POWER] * h;
            self.distance_trapezoid += 0.5 * (self.prev_speed + v) * h;
        }
        self.prev_speed = v;
        self.soc_final = values[idx::SOC];
        if all {
            if k == 0 {
                if self.fuel_mass.is_some() {
                    self.fuel_mass_start = values[idx::FUEL_MASS];
                }
                if self.distance.is_some() {
                    self.distance_start = values[idx::DISTANCE];
                }
            }
            self.exact_at = self.points;
            if let Some(f) = &mut self.fuel_mass {
                *f = values[idx::FUEL_MASS];
            }
            if let Some(d) = &mut self.distance {
                *d = values[idx::DISTANCE];
            }
        }
    }

    /// The totals so far.
    pub fn summary(&self) -> Metrics {
        // The plant's own totals when they are up to date, else the master's integrals.
        let exact = self.exact_at == self.points;
        let fuel_g = self
            .fuel_mass
            .filter(|_| exact)
            .map_or(self.fuel_integrated, |f| f - self.fuel_mass_start);
        let distance_m = self
            .distance
            .filter(|_| exact)
            .map_or(self.distance_trapezoid, |d| d - self.distance_start);
        Metrics {
            mpg: units::mpg(distance_m, fuel_g),
            fuel_g,
            distance_m,
            soc_initial: self.soc_initial,
            soc_final: self.soc_final,
            battery_energy_net_j: self.energy,
            max_speed_error_mps: self.max_error,
            time_within_2mph: if self.points == 0 {
                0.0
            } else {
                self.within as f64 / self.points as f64
            },
            points: self.points,
            drive_quality: rate(&self.time, &self.target, &self.driven, &self.road),
        }
    }
}

/// The drive quality of the points observed; `None` when they cannot be rated (no point, or a speed that is not
/// finite: the message goes to stderr).
pub fn rate(time: &[f64], target: &[f64], driven: &[f64], road: &RoadLoad) -> Option<DriveQuality> {
    if time.is_empty() {
        return None;
    }
    match drive_quality::evaluate(time, target, driven, road) {
        Ok(q) => Some(q),
        Err(e) => {
            eprintln!("hevsim: warning: {e}; the run's trace is not rated");
            None
        }
    }
}

/// The phrase of a terminal line about the trace.
pub fn trace_verdict(q: Option<&DriveQuality>) -> String {
    q.map_or("trace not rated".to_string(), DriveQuality::verdict)
}

/// The outcome of a run (so far).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Metrics {
    /// Miles per US gallon, fuel only: distance_m / 1609.344 / (fuel_g / 2835) (infinite, written as null, when no
    /// fuel was burnt). Read it beside `soc_final` and `battery_energy_net_j`.
    pub mpg: f64,
    pub fuel_g: f64,
    pub distance_m: f64,
    pub soc_initial: f64,
    pub soc_final: f64,
    /// Battery terminal energy delivered over the run, `battery_power` integrated \[J\] (positive = discharged).
    pub battery_energy_net_j: f64,
    /// Largest |speed_ref - vehicle_speed| at a communication point \[m/s\].
    pub max_speed_error_mps: f64,
    /// Fraction of the communication points where |speed_ref - vehicle_speed| <= 2 mph.
    pub time_within_2mph: f64,
    /// Communication points observed (steps + 1 for a complete run).
    pub points: usize,
    /// The EPA speed tolerance and the SAE J2951 ratings of the points observed (`None`: not rated).
    pub drive_quality: Option<DriveQuality>,
}

impl Metrics {
    /// The run followed the drive cycle's speed trace (40 CFR 86.115(c)); a run that cannot be rated did not.
    pub fn trace_followed(&self) -> bool {
        self.drive_quality.is_some_and(|q| q.trace_followed)
    }
}
