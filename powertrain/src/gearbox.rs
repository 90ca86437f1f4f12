//! Four-speed gearbox and final drive (eqs 6, 10) and its shift logic: a speed schedule with hysteresis and, with
//! [`ShiftLogic::Kickdown`], the load-dependent lines of an automatic's shift map.
//!
//! The gear is a function of the vehicle speed, the previous gear and the driver's torque demand, never of the SOC
//! or the supervisor's command: the plant, ECMS's model and the DP (which gives the demand that its wheel force
//! implies in the engaged gear) then choose the same gear from the same inputs through [`Gearbox::select_gear`].
//!
//! Kick-down compares the demand with the engine's full load in the current gear, not with the engine's plus the
//! EM's: the gearbox sits between the engine and the front wheels only, so a shift changes only the engine's share
//! (the EM drives the rear axle through its fixed reduction), and what the EM can add depends on the battery and on
//! the supervisor, which the gear must not. Counting the EM's rated torque would never kick down when the pack is
//! drained, which is when the engine alone must carry the car.

use crate::params::{PlantParams, ShiftLogic};
use crate::units::RPM_TO_RAD_S;

/// Kick-down: downshift while the driver asks more than this fraction of the engine's full-load torque at the
/// current gear's speed. 1.0: only when the engine at full load in this gear cannot give what the driver asks (the
/// car falls behind unless the EM covers the rest); below it the gear can meet the demand and a downshift would only
/// raise the engine speed.
pub const KICKDOWN_LOAD: f64 = 1.0;

/// Upshift hysteresis: under kick-down, the speed schedule's upshift waits until the wheel force the driver asks in
/// the current gear is at most this fraction of the upper gear's full-load wheel force. The same pedal gives less
/// wheel force in a higher gear, so after the shift the driver presses further to keep the force; 0.9 leaves the
/// engine a 10 % reserve for that (and for the driver's ripple around a steady demand) below the kick-down line, so
/// an upshift is not followed by a kick-down back. A larger reserve holds low gears far longer: this engine needs
/// about 92 % of its full load in 2nd at 1635 rpm to accelerate the car at 1 m/s².
pub const UPSHIFT_LOAD: f64 = 0.9;

/// A kick-down must land the engine at most at this fraction of its maximum speed (above the maximum the upshift
/// is forced): a downshift landing within 10 % of the limit would be undone within seconds of accelerating, and the
/// band between landing and forced upshift keeps a car at that speed from shifting back and forth.
pub const KICKDOWN_SPEED_LIMIT: f64 = 0.9;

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
    pub shift_logic: ShiftLogic,
    /// rad/s, the engine's maximum speed.
    engine_max_speed: f64,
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
            shift_logic: p.shift_logic,
            engine_max_speed: p.engine_max_speed * RPM_TO_RAD_S,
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

    /// Gear (1-based) at `speed` [m/s] from the `current` gear when the driver asks `torque_demand` [N.m] at the
    /// transmission input (the plant's `torque_demand`, accelerator x `torque_ref`; <= 0 when not accelerating).
    /// `full_load` gives the engine's full-load torque [N.m] at a transmission-input speed [rad/s] (idle torque below
    /// idle, 0 above the maximum speed). Several gears may change at once; a pure function, so callers without the
    /// plant's history can start from gear 1.
    ///
    /// [`ShiftLogic::Speed`]: upshift above `shift_up_speed`, downshift below `shift_down_speed`, otherwise hold.
    ///
    /// [`ShiftLogic::Kickdown`], with `T_max(g)` the engine's full-load torque at gear g's speed and `cap(g)` its
    /// wheel force through gear g:
    /// 1. the schedule's upshift from g happens only if the wheel force the demand asks through gear g is at most
    ///    `UPSHIFT_LOAD * cap(g + 1)`, or if gear g would turn the engine beyond its maximum speed;
    /// 2. the schedule's downshift below `shift_down_speed`, as with `Speed`;
    /// 3. kick-down from g to g - 1 while `torque_demand > KICKDOWN_LOAD * T_max(g)` (the engine cannot give the
    ///    demand in gear g), gear g - 1 keeps the engine at or below `KICKDOWN_SPEED_LIMIT` of its maximum speed,
    ///    and `cap(g - 1) > cap(g)`.
    ///
    /// The demand is the driver's torque, so after a kick-down the same pedal asks more wheel force (the driver then
    /// eases off): step 3 therefore re-evaluates the demand in each lower gear, and the result is what the plant
    /// settles in at a constant demand, a fixed point. Step 3 never undoes step 1 (an upshifted demand is below
    /// `UPSHIFT_LOAD < KICKDOWN_LOAD` of the new gear's full load), and step 1 never undoes step 3 at the next call.
    #[inline]
    pub fn select_gear(
        &self,
        speed: f64,
        current: u8,
        torque_demand: f64,
        full_load: impl Fn(f64) -> f64,
    ) -> u8 {
        let mut g = current.clamp(1, 4) as usize;
        if self.shift_logic == ShiftLogic::Speed || torque_demand.is_nan() || torque_demand <= 0.0 {
            while g < 4 && speed > self.up_speed[g - 1] {
                g += 1;
            }
            while g > 1 && speed < self.down_speed[g - 1] {
                g -= 1;
            }
            return g as u8;
        }
        let w = |g: usize| speed.max(0.0) * self.input_per_speed[g - 1];
        let cap = |g: usize| full_load(w(g)) * self.force_per_torque[g - 1];
        while g < 4
            && speed > self.up_speed[g - 1]
            && (torque_demand * self.force_per_torque[g - 1] <= UPSHIFT_LOAD * cap(g + 1)
                || w(g) > self.engine_max_speed)
        {
            g += 1;
        }
        while g > 1 && speed < self.down_speed[g - 1] {
            g -= 1;
        }
        while g > 1
            && torque_demand > KICKDOWN_LOAD * full_load(w(g))
            && w(g - 1) <= KICKDOWN_SPEED_LIMIT * self.engine_max_speed
            && cap(g - 1) > cap(g)
        {
            g -= 1;
        }
        g as u8
    }
}
