//! Four-speed gearbox and final drive (eqs 6, 10) with a speed-based shift schedule with hysteresis.

use crate::params::PlantParams;
use crate::units::RPM_TO_RAD_S;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gearbox {
    /// Overall ratio gear x final drive, 1st..4th.
    pub overall: [f64; 4],
    pub efficiency: f64,
    pub wheel_radius: f64,
    /// rad/s of the transmission input per m/s, per gear.
    input_per_speed: [f64; 4],
    /// N at the wheels per N.m at the transmission input, per gear.
    force_per_torque: [f64; 4],
    torque_per_force: [f64; 4],
    /// m/s: above `up_speed[g-1]` in gear g the engine would exceed `shift_up_speed`.
    pub up_speed: [f64; 4],
    /// m/s: below `down_speed[g-1]` in gear g the engine would fall below `shift_down_speed`.
    pub down_speed: [f64; 4],
}

impl Gearbox {
    pub fn new(p: &PlantParams) -> Gearbox {
        let overall = p.gear_ratios.map(|r| r * p.final_drive_ratio);
        let v_at = |rpm: f64, k: f64| rpm * RPM_TO_RAD_S / k * p.wheel_radius;
        Gearbox {
            overall,
            efficiency: p.transmission_efficiency,
            wheel_radius: p.wheel_radius,
            input_per_speed: overall.map(|k| k / p.wheel_radius),
            force_per_torque: overall.map(|k| k * p.transmission_efficiency / p.wheel_radius),
            torque_per_force: overall.map(|k| p.wheel_radius / (k * p.transmission_efficiency)),
            up_speed: overall.map(|k| v_at(p.shift_up_speed, k)),
            down_speed: overall.map(|k| v_at(p.shift_down_speed, k)),
        }
    }

    /// Overall ratio of a 1-based gear (clamped to 1..=4).
    #[inline]
    pub fn ratio(&self, gear: u8) -> f64 {
        self.overall[gear.clamp(1, 4) as usize - 1]
    }

    /// Transmission-input (engine side) speed [rad/s] at vehicle speed [m/s].
    #[inline]
    pub fn input_speed(&self, speed: f64, gear: u8) -> f64 {
        speed * self.input_per_speed[gear.clamp(1, 4) as usize - 1]
    }

    /// Wheel force \[N\] of a torque at the transmission input (engine torque is never negative).
    #[inline]
    pub fn wheel_force(&self, input_torque: f64, gear: u8) -> f64 {
        input_torque * self.force_per_torque[gear.clamp(1, 4) as usize - 1]
    }

    /// Transmission-input torque [N.m] that gives `force` \[N\] at the wheels (inverse of [`Self::wheel_force`]).
    #[inline]
    pub fn torque_for_wheel_force(&self, force: f64, gear: u8) -> f64 {
        force * self.torque_per_force[gear.clamp(1, 4) as usize - 1]
    }

    /// Gear (1-based) for `speed` given the current gear: upshift above `shift_up_speed`, downshift below
    /// `shift_down_speed`, otherwise hold (the hysteresis band). Several gears may change at once (a pure function:
    /// callers without the plant's history can start from gear 1).
    #[inline]
    pub fn select_gear(&self, speed: f64, current: u8) -> u8 {
        let mut g = current.clamp(1, 4) as usize;
        while g < 4 && speed > self.up_speed[g - 1] {
            g += 1;
        }
        while g > 1 && speed < self.down_speed[g - 1] {
            g -= 1;
        }
        g as u8
    }
}
