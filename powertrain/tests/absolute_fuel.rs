//! Absolute fuel use of the plant against values derived here, independently of the plant's code: the road load,
//! gear, engine speed and torque come from the documented parameters (docs/plant.md, the parameter table), and the fuel rate
//! from data/maps/engine_fuel_map_grid.csv read and interpolated bilinearly by this file (not by `maps`). A fuel
//! map read or scaled wrongly, a wrong gear, ratio, efficiency or road-load term moves the plant's fuel away from
//! these figures by more than the tolerances argued below.

mod common;

use hevsim_powertrain::params::{Arbitration, ShiftLogic};
use hevsim_powertrain::{DriveCycle, PlantParams};
use std::f64::consts::PI;

// The documented parameters (docs/plant.md, the parameter table), written out rather than taken from `PlantParams::default()`:
// `documented_defaults` checks that the plant's defaults are these.
const MASS: f64 = 1636.0;
const DRAG_COEFFICIENT: f64 = 0.30;
const FRONTAL_AREA: f64 = 2.2;
const ROLLING_RESISTANCE: f64 = 0.009;
const AIR_DENSITY: f64 = 1.2;
const GRAVITY: f64 = 9.81;
const WHEEL_RADIUS: f64 = 0.31;
const GEAR_RATIOS: [f64; 4] = [2.847, 1.552, 1.000, 0.700];
const FINAL_DRIVE: f64 = 4.13;
const TRANSMISSION_EFFICIENCY: f64 = 0.95;
const SHIFT_UP_RPM: f64 = 3000.0;
const SHIFT_DOWN_RPM: f64 = 1300.0;
const IDLE_RPM: f64 = 800.0;
const MAX_RPM: f64 = 6000.0;
/// Kick-down's documented thresholds: upshift at most at 90 % of the upper gear's full load, land at most at 90 %
/// of the maximum speed.
const UPSHIFT_LOAD: f64 = 0.9;
const KICKDOWN_LANDING_RPM: f64 = 0.9 * MAX_RPM;
const EM_REDUCTION: f64 = 6.0;

const RAD_S_PER_RPM: f64 = PI / 30.0;

#[test]
fn documented_defaults() {
    let p = PlantParams::default();
    assert_eq!(p.mass, MASS);
    assert_eq!(p.drag_coefficient, DRAG_COEFFICIENT);
    assert_eq!(p.frontal_area, FRONTAL_AREA);
    assert_eq!(p.rolling_resistance, ROLLING_RESISTANCE);
    assert_eq!(p.air_density, AIR_DENSITY);
    assert_eq!(p.gravity, GRAVITY);
    assert_eq!(p.road_grade, 0.0);
    assert_eq!(p.wheel_radius, WHEEL_RADIUS);
    assert_eq!(p.gear_ratios, GEAR_RATIOS);
    assert_eq!(p.final_drive_ratio, FINAL_DRIVE);
    assert_eq!(p.transmission_efficiency, TRANSMISSION_EFFICIENCY);
    assert_eq!(p.shift_up_speed, SHIFT_UP_RPM);
    assert_eq!(p.shift_down_speed, SHIFT_DOWN_RPM);
    assert_eq!(p.engine_idle_speed, IDLE_RPM);
    assert_eq!(p.engine_max_speed, MAX_RPM);
    assert_eq!(p.shift_logic, ShiftLogic::Kickdown);
    assert_eq!(p.em_reduction_ratio, EM_REDUCTION);
}

/// Rows of a CSV file of data/maps as numbers (the header dropped; empty cells become NaN).
fn csv_rows(file: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let path = common::data_dir().join("maps").join(file);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(|s| s.trim().to_string())
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|c| c.trim().parse::<f64>().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    (header, rows)
}

/// Index `i` with `xs[i] <= x <= xs[i + 1]` and the fraction of the way from `xs[i]`, clamped to the axis.
fn bracket(xs: &[f64], x: f64) -> (usize, f64) {
    let x = x.clamp(xs[0], xs[xs.len() - 1]);
    let i = (0..xs.len() - 1)
        .find(|&i| x <= xs[i + 1])
        .unwrap_or(xs.len() - 2);
    (i, (x - xs[i]) / (xs[i + 1] - xs[i]))
}

fn interp1(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let (i, f) = bracket(xs, x);
    ys[i] + f * (ys[i + 1] - ys[i])
}

/// The engine's fuel map (g/s over rpm x N.m) and full-load curve, read from the files.
struct EngineMap {
    rpm: Vec<f64>,
    torque: Vec<f64>,
    /// `fuel[i][j]` at `rpm[i]`, `torque[j]`.
    fuel: Vec<Vec<f64>>,
    full_load_rpm: Vec<f64>,
    full_load_nm: Vec<f64>,
}

impl EngineMap {
    fn read(fuel_scale: f64) -> EngineMap {
        let (header, rows) = csv_rows("engine_fuel_map_grid.csv");
        let torque = header[1..].iter().map(|s| s.parse().unwrap()).collect();
        let rpm = rows.iter().map(|r| r[0]).collect();
        let fuel = rows
            .iter()
            .map(|r| r[1..].iter().map(|g| g * fuel_scale).collect())
            .collect();
        let (header, rows) = csv_rows("engine_full_load.csv");
        assert_eq!(&header[..2], ["speed_rpm", "max_torque_nm"]);
        EngineMap {
            rpm,
            torque,
            fuel,
            full_load_rpm: rows.iter().map(|r| r[0]).collect(),
            full_load_nm: rows.iter().map(|r| r[1]).collect(),
        }
    }

    /// g/s, bilinear in (rpm, torque).
    fn fuel_rate(&self, rpm: f64, torque: f64) -> f64 {
        let (i, fx) = bracket(&self.rpm, rpm);
        let (j, fy) = bracket(&self.torque, torque);
        let f = &self.fuel;
        let lo = f[i][j] + fy * (f[i][j + 1] - f[i][j]);
        let hi = f[i + 1][j] + fy * (f[i + 1][j + 1] - f[i + 1][j]);
        lo + fx * (hi - lo)
    }

    fn full_load(&self, rpm: f64) -> f64 {
        interp1(&self.full_load_rpm, &self.full_load_nm, rpm)
    }
}

/// W, the EM's loss at zero torque (the map's zero-torque rows), linear in speed.
fn em_no_load_loss(rpm: f64) -> f64 {
    let (header, rows) = csv_rows("em_efficiency_map.csv");
    let (t, loss) = (
        header.iter().position(|h| h == "torque_nm").unwrap(),
        header.iter().position(|h| h == "p_loss_w").unwrap(),
    );
    let zero: Vec<&Vec<f64>> = rows.iter().filter(|r| r[t] == 0.0).collect();
    let xs: Vec<f64> = zero.iter().map(|r| r[0]).collect();
    let ys: Vec<f64> = zero.iter().map(|r| r[loss]).collect();
    interp1(&xs, &ys, rpm)
}

/// N, road load on level road at `v` m/s.
fn road_load(v: f64) -> f64 {
    0.5 * AIR_DENSITY * DRAG_COEFFICIENT * FRONTAL_AREA * v * v
        + ROLLING_RESISTANCE * MASS * GRAVITY
}

/// Transmission-input speed [rpm] at `v` m/s in 1-based `gear`.
fn input_rpm(v: f64, gear: usize) -> f64 {
    v / WHEEL_RADIUS * GEAR_RATIOS[gear - 1] * FINAL_DRIVE / RAD_S_PER_RPM
}

/// The documented shift logic (`shift_logic = kickdown`, README and docs/shifting.md), for a driver asking
/// `demand` N.m at the transmission input: the speed schedule (upshift while the engine would exceed 3000 rpm,
/// downshift while it would fall below 1300 rpm), except that an upshift waits until the wheel force asked in the
/// current gear is at most 90 % of the upper gear's full-load wheel force (or the current gear would exceed 6000
/// rpm), and a kick-down goes down while the demand exceeds the engine's full-load torque at the gear's speed, the
/// lower gear keeps the engine at or below 5400 rpm and gives more full-load wheel force. Full load below idle is
/// the idle speed's (slipping clutch).
fn next_gear(v: f64, mut gear: usize, demand: f64, map: &EngineMap) -> usize {
    let full_load = |g: usize| map.full_load(input_rpm(v, g).max(IDLE_RPM));
    // Wheel force per N.m at the transmission input, up to the common factor eta / r_w.
    let ratio = |g: usize| GEAR_RATIOS[g - 1] * FINAL_DRIVE;
    while gear < 4
        && input_rpm(v, gear) > SHIFT_UP_RPM
        && (demand <= 0.0
            || demand * ratio(gear) <= UPSHIFT_LOAD * full_load(gear + 1) * ratio(gear + 1)
            || input_rpm(v, gear) > MAX_RPM)
    {
        gear += 1;
    }
    while gear > 1 && input_rpm(v, gear) < SHIFT_DOWN_RPM {
        gear -= 1;
    }
    while gear > 1
        && demand > full_load(gear)
        && input_rpm(v, gear - 1) <= KICKDOWN_LANDING_RPM
        && full_load(gear - 1) * ratio(gear - 1) > full_load(gear) * ratio(gear)
    {
        gear -= 1;
    }
    gear
}

/// N.m at the transmission input that gives `force` N at the wheels in `gear`.
fn input_torque(force: f64, gear: usize) -> f64 {
    force * WHEEL_RADIUS / (GEAR_RATIOS[gear - 1] * FINAL_DRIVE * TRANSMISSION_EFFICIENCY)
}

/// Steady cruise at 20 m/s, level road, EM command 0 N.m. Reached from rest by a 1 m/s² ramp, which ends in 2nd
/// (the upshift to 3rd waits for a 10 % reserve at full load in 3rd); at the cruise's road load the shift logic
/// upshifts to 3rd (2nd would turn at 3949 rpm) and stays there (4th needs 23.6 m/s). The engine alone carries the
/// road load through the transmission; the EM turns with the rear axle at zero torque and its no-load loss is drawn
/// from the battery, not from the engine.
///
/// Tolerance 0.01 % on the engine torque, the fuel rate and the battery power: the plant and this file interpolate
/// the same grid bilinearly, so what is left is the PI driver's settling (after 200 s at a constant reference its
/// integral time constant of 10 s has decayed twenty times over; measured residue about 1e-10) and rounding. A
/// scaled or misread map, another gear (4th would run at 1781 rpm and 34 N.m), a forgotten transmission
/// efficiency (5 % of the torque) or the no-load loss charged to the engine (1.5 kW against the engine's 6.4 kW)
/// each exceed it by far.
fn steady_cruise(arbitration: Arbitration) {
    let p = PlantParams {
        arbitration,
        ..PlantParams::default()
    };
    let mut plant = common::plant(p);
    let v_set = 20.0;
    let (ramp, hold) = (20, 200);
    let mut fuel_rates = Vec::new();
    let mut battery_powers = Vec::new();
    for k in 0..ramp + hold {
        let t = k as f64;
        let (r, slope) = if k < ramp { (t, 1.0) } else { (v_set, 0.0) };
        plant.step(t, 1.0, r, slope, 0.0).unwrap();
        if k >= ramp + hold - 20 {
            let o = plant.outputs();
            fuel_rates.push(o.fuel_rate);
            battery_powers.push(o.battery_power);
        }
    }
    let o = plant.outputs();
    assert!(
        (o.vehicle_speed - v_set).abs() < 1e-4,
        "speed {} m/s",
        o.vehicle_speed
    );
    // The ramp ends in 2nd (its 1.9 kN is beyond 90 % of 3rd's 1.3 kN at full load); the cruise's road load
    // upshifts to 3rd.
    let map = EngineMap::read(1.0);
    let full_load_force_3rd = map.full_load(input_rpm(v_set, 3)) / input_torque(1.0, 3);
    assert!(MASS * 1.0 + road_load(v_set) > UPSHIFT_LOAD * full_load_force_3rd);
    let gear = next_gear(v_set, 2, input_torque(road_load(v_set), 2), &map);
    assert_eq!(gear, 3, "the schedule puts 20 m/s in 3rd");
    assert_eq!(o.gear, gear as i32, "plant's gear at 20 m/s");
    let rpm = input_rpm(v_set, gear);
    let torque = input_torque(road_load(v_set), gear);
    let expected = EngineMap::read(1.0).fuel_rate(rpm, torque);
    let rel = |got: f64, want: f64| (got - want).abs() / want.abs();
    assert!(
        rel(o.engine_speed / RAD_S_PER_RPM, rpm) < 1e-6,
        "engine speed {} rpm, expected {rpm} rpm",
        o.engine_speed / RAD_S_PER_RPM
    );
    assert!(
        rel(o.engine_torque, torque) < 1e-4,
        "engine torque {} N.m, expected {torque} N.m (road load {} N in gear {gear})",
        o.engine_torque,
        road_load(v_set)
    );
    assert!(o.em_torque.abs() < 1e-9, "EM torque {} N.m", o.em_torque);
    let fuel_rate = fuel_rates.iter().sum::<f64>() / fuel_rates.len() as f64;
    eprintln!(
        "{arbitration:?}: fuel rate {fuel_rate} g/s, map {expected} g/s; torque {} N.m, expected {torque} N.m",
        o.engine_torque
    );
    assert!(
        rel(fuel_rate, expected) < 1e-4,
        "{arbitration:?}: steady fuel rate {fuel_rate} g/s at 20 m/s, expected {expected} g/s from the map at \
         {rpm:.1} rpm, {torque:.3} N.m ({:+.2} %)",
        100.0 * (fuel_rate / expected - 1.0)
    );
    // The battery supplies the EM's no-load loss: its terminal power is that loss at the EM's speed.
    let em_rpm = v_set / WHEEL_RADIUS * EM_REDUCTION / RAD_S_PER_RPM;
    let loss = em_no_load_loss(em_rpm);
    let battery_power = battery_powers.iter().sum::<f64>() / battery_powers.len() as f64;
    eprintln!("battery power {battery_power} W, no-load loss {loss} W at {em_rpm:.0} rpm");
    assert!(
        rel(battery_power, loss) < 1e-4,
        "battery power {battery_power} W at zero EM torque, expected the no-load loss {loss} W at {em_rpm:.0} rpm"
    );
}

#[test]
fn steady_cruise_fuel_rate_matches_the_map_hold() {
    steady_cruise(Arbitration::Hold);
}

#[test]
fn steady_cruise_fuel_rate_matches_the_map_follow() {
    steady_cruise(Arbitration::Follow);
}

/// Fuel [g] of the cycle driven exactly, engine only, quasi-statically: on 0.1 s intervals of the linearly
/// interpolated trace (the plant's sub-step), the wheel force `m a + F_road(v)` at the interval's mean speed, the
/// gear by the schedule, the engine torque through the transmission clamped to full load (the EM gives the rest),
/// the engine at idle speed below it (slipping clutch), off when the force is not positive.
fn quasi_static_engine_only_fuel(c: &DriveCycle, map: &EngineMap) -> f64 {
    let n_sub = 10;
    let mut gear = 1;
    let mut fuel = 0.0;
    for k in 0..c.len() - 1 {
        let h = c.time_s[k + 1] - c.time_s[k];
        let (v0, v1) = (c.speed_mps[k], c.speed_mps[k + 1]);
        let a = (v1 - v0) / h;
        let dt = h / n_sub as f64;
        for s in 0..n_sub {
            let v = v0 + a * dt * (s as f64 + 0.5);
            let force = MASS * a + road_load(v);
            gear = next_gear(v, gear, input_torque(force.max(0.0), gear), map);
            if v <= 0.0 || force <= 0.0 {
                continue;
            }
            let rpm = input_rpm(v, gear).max(IDLE_RPM);
            let torque = input_torque(force, gear).min(map.full_load(rpm));
            fuel += map.fuel_rate(rpm, torque) * dt;
        }
    }
    fuel
}

/// Engine-only drive cycles (EM command 0 N.m) against [`quasi_static_engine_only_fuel`], in both arbitration modes.
///
/// Tolerance 2 % on the fuel mass, 0.5 % on the distance. The PI driver does not drive the exact trace: it lags the
/// reference by a fraction of a second and corrects with its integral, so its demand oscillates around the
/// trace's; where it overshoots it brakes (no fuel), where it undershoots it asks more later. The fuel map is
/// nearly affine in torque at a given speed, so these oscillations mostly cancel; what does not is the engine's
/// zero-torque intercept (0.1-0.4 g/s) over the sub-steps whose sign of demand differs from the trace's and the
/// distance differing from the trace's. Under `Hold` the engine keeps the torque of each second's first sub-step
/// and the EM (from the battery) gives the driver's change inside the second, which the estimate also ignores;
/// over a cycle the EM's positive and negative shares nearly cancel. Measured: within 0.5 % on all three cycles in
/// both modes. 2 % leaves room for those effects and still fails a map scaled by a few percent, or a
/// transmission efficiency lost on the torque (5 % of the torque, 3.8 % of the UDDS fuel).
#[test]
fn engine_only_fuel_matches_the_quasi_static_estimate() {
    for cycle in ["udds", "hwfet", "wltc"] {
        for arbitration in [Arbitration::Follow, Arbitration::Hold] {
            engine_only(cycle, arbitration);
        }
    }
}

fn engine_only(cycle: &str, arbitration: Arbitration) {
    let c = DriveCycle::builtin(cycle).unwrap();
    let p = PlantParams {
        arbitration,
        ..PlantParams::default()
    };
    let mut plant = common::plant(p);
    for k in 0..c.len() - 1 {
        let t = c.time_s[k];
        plant
            .step(t, c.time_s[k + 1] - t, c.speed_mps[k], c.slope_at(t), 0.0)
            .unwrap();
    }
    let o = plant.outputs();
    let trace_distance: f64 = (0..c.len() - 1)
        .map(|k| 0.5 * (c.speed_mps[k] + c.speed_mps[k + 1]) * (c.time_s[k + 1] - c.time_s[k]))
        .sum();
    assert!(
        (o.distance / trace_distance - 1.0).abs() < 5e-3,
        "distance {} m, the trace's integral {trace_distance} m",
        o.distance
    );
    let expected = quasi_static_engine_only_fuel(&c, &EngineMap::read(1.0));
    let rel = o.fuel_mass / expected - 1.0;
    eprintln!(
        "{cycle} {arbitration:?} engine only: fuel {} g, estimate {expected} g ({:+.3} %), distance {} m of {trace_distance} m",
        o.fuel_mass,
        100.0 * rel,
        o.distance
    );
    assert!(
        rel.abs() < 0.02,
        "{cycle} {arbitration:?}: engine-only fuel {} g, quasi-static estimate from the map {expected} g ({:+.2} %)",
        o.fuel_mass,
        100.0 * rel
    );
}

/// The estimate itself depends on the map: a map scaled by 1.3 scales it by 1.3 (a check of this file's reader).
#[test]
fn the_estimate_scales_with_the_map() {
    let c = DriveCycle::builtin("udds").unwrap();
    let one = quasi_static_engine_only_fuel(&c, &EngineMap::read(1.0));
    let scaled = quasi_static_engine_only_fuel(&c, &EngineMap::read(1.3));
    assert!((scaled / one - 1.3).abs() < 1e-12);
    assert!(one > 0.0);
}
