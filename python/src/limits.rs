//! The physical limits of the vehicle that bound the observations, derived from its parameters and maps: RL
//! libraries scale observations by the space's bounds, so each bound is finite and one the plant cannot leave,
//! whatever the policy commands and whatever the drive cycle asks.

use hevsim_powertrain::powertrain::Powertrain;
use hevsim_powertrain::units::RPM_TO_RAD_S;

/// Speed resolution of the top-speed search \[m/s\].
const SPEED_STEP: f64 = 0.01;
/// Highest speed the search looks at \[m/s\] (1080 km/h: far above any road vehicle's top speed).
const SPEED_SEARCH_MAX: f64 = 300.0;

/// The bounds of the observation features for one vehicle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Top speed \[m/s\]: above it the road load (aerodynamic drag, rolling resistance and grade) takes more power
    /// than the engine's and the EM's most power together could give, so the car decelerates whatever the driver
    /// and the supervisor ask. Rounded up to the next whole m/s, which also covers the overshoot of one explicit
    /// Euler sub-step near it.
    pub top_speed: f64,
    /// Largest mean acceleration over a step \[m/s2\]: the engine's largest full-load torque in 1st gear plus the
    /// EM's peak torque at the wheels, plus the push of a downhill grade, over the mass (rolling resistance and
    /// drag, which only slow the car, are left out).
    pub max_acceleration: f64,
    /// Largest mean deceleration over a step \[m/s2\], as a negative number: full brake (the EM's rated torque at
    /// the wheels, friction brakes supplying what the EM cannot) on top of the most negative EM torque a supervisor
    /// can command (the peak torque), plus drag at the top speed, rolling resistance and an uphill grade.
    pub min_acceleration: f64,
    /// The battery's SOC window: SOC starts strictly inside it and the battery neither discharges below `soc_min`
    /// nor charges above `soc_max`.
    pub soc_min: f64,
    pub soc_max: f64,
    /// Full accelerator: the driver's demand is `theta_acc * torque_ref`, theta_acc in [0, 1] \[N.m\].
    pub torque_ref: f64,
    /// The number of gears.
    pub gears: f64,
}

impl Limits {
    pub fn of(pt: &Powertrain) -> Limits {
        let p = &pt.params;
        let maps = &*pt.maps;
        let veh = &pt.vehicle;
        // The engine's most power: its full-load curve sampled finely from idle to its maximum speed.
        let (w_idle, w_max) = (
            p.engine_idle_speed * RPM_TO_RAD_S,
            p.engine_max_speed * RPM_TO_RAD_S,
        );
        let engine_power = (0..=2000)
            .map(|i| {
                let w = w_idle + (w_max - w_idle) * i as f64 / 2000.0;
                w * pt.engine.max_torque(maps, w)
            })
            .fold(0.0, f64::max);
        // The EM's power at a vehicle speed: its peak torque there (the map's curve, held beyond its last speed as
        // the plant holds it) times its speed; its efficiency and the battery's limit would only lower it.
        let em_power = |v: f64| {
            let w = pt.em.speed(v);
            w * pt.em.at_speed(maps, w).peak_torque
        };
        let road_power = |v: f64| veh.road_load(v).total() * v;
        let last_reachable = (1..=(SPEED_SEARCH_MAX / SPEED_STEP) as usize)
            .rev()
            .map(|i| i as f64 * SPEED_STEP)
            .find(|&v| engine_power + em_power(v) >= road_power(v))
            .unwrap_or(SPEED_SEARCH_MAX);
        let top_speed = (last_reachable + SPEED_STEP).ceil();
        let engine_torque = maps.engine_max_torque.max_value();
        let em_torque = maps.em_peak_torque.max_value();
        let traction = pt.gearbox.wheel_force(engine_torque, 1) + pt.em.wheel_force(em_torque);
        let braking = -pt.em.wheel_force(-(em_torque - pt.em.torque_min_rated));
        let grade = veh.grade_force.abs();
        let load = veh.road_load(top_speed);
        Limits {
            top_speed,
            max_acceleration: (traction + grade) * veh.inv_mass,
            min_acceleration: -(braking + load.aero + load.rolling + grade) * veh.inv_mass,
            soc_min: p.soc_min,
            soc_max: p.soc_max,
            torque_ref: p.torque_ref,
            gears: p.gear_ratios.len() as f64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hevsim_powertrain::maps::Maps;
    use hevsim_powertrain::params::PlantParams;

    #[test]
    fn the_default_vehicle() {
        let pt = Powertrain::new(PlantParams::default(), Maps::embedded_arc());
        let l = Limits::of(&pt);
        // 64.6 kW + the EM's 138 N.m, held beyond the map's last speed (8532 rpm, 46 m/s) as the plant holds it,
        // against the road load 0.396 v^3 + 144 v: 91 m/s
        assert_eq!(l.top_speed, 91.0, "{l:?}");
        assert_eq!(l.top_speed.fract(), 0.0);
        assert!((6.0..9.0).contains(&l.max_acceleration), "{l:?}");
        assert!((-12.0..-8.0).contains(&l.min_acceleration), "{l:?}");
        assert_eq!(
            (l.soc_min, l.soc_max, l.torque_ref, l.gears),
            (0.3, 0.9, 400.0, 4.0)
        );
        // a heavier car is slower to accelerate and to brake; a draggier one is slower at the top
        let mut p = PlantParams::default();
        p.mass *= 2.0;
        p.drag_coefficient *= 2.0;
        let heavy = Limits::of(&Powertrain::new(p, Maps::embedded_arc()));
        assert!(heavy.top_speed < l.top_speed && heavy.max_acceleration < l.max_acceleration);
        assert!(heavy.min_acceleration > l.min_acceleration);
    }
}
