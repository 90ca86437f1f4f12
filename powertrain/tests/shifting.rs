//! The shift logic (`shift_logic`): kick-down downshifts when the driver asks more than the engine can give in the
//! current gear and a lower gear can take it, never turns the engine beyond its maximum speed, does not hunt over
//! a steady demand; and it is what lets a car with a drained pack follow WLTC's extra-high phase.

mod common;

use hevsim_powertrain::drive_quality::{self, RoadLoad};
use hevsim_powertrain::gearbox::{KICKDOWN_LOAD, KICKDOWN_SPEED_LIMIT};
use hevsim_powertrain::params::ShiftLogic;
use hevsim_powertrain::{DriveCycle, Maps, PlantParams, Powertrain};
use proptest::prelude::*;

fn powertrain(shift_logic: ShiftLogic) -> Powertrain {
    let p = PlantParams {
        shift_logic,
        ..PlantParams::default()
    };
    Powertrain::try_new(p, Maps::embedded_arc()).unwrap()
}

/// Engine speed [rad/s] and full-load torque [N.m] in `gear` at `v`.
fn engine_at(pt: &Powertrain, v: f64, gear: u8) -> (f64, f64) {
    let w = pt.transmission_input_speed(v, gear);
    (w, pt.engine_max_torque(w))
}

fn max_speed(pt: &Powertrain) -> f64 {
    pt.params.engine_max_speed * hevsim_powertrain::units::RPM_TO_RAD_S
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    /// From any gear, speed and demand, kick-down's gear: keeps the engine at or below its maximum speed; leaves
    /// no feasible kick-down undone (if the engine cannot give the demand in it, the next lower gear would
    /// over-rev or give no more wheel force); is a fixed point (the next call at the same speed and demand keeps
    /// it); and equals the speed schedule's gear when the driver asks nothing.
    #[test]
    fn kickdown_takes_the_lower_gear_when_the_engine_cannot_give_the_demand(
        v in 0.0f64..42.0,
        from in 1u8..=4,
        demand in -50.0f64..400.0,
    ) {
        let pt = powertrain(ShiftLogic::Kickdown);
        let g = pt.select_gear(v, from, demand);
        prop_assert!((1..=4).contains(&g));
        let (w, t_max) = engine_at(&pt, v, g);
        prop_assert!(w <= max_speed(&pt) * (1.0 + 1e-12), "gear {g} at {v} m/s: {w} rad/s");
        if g > 1 && demand > KICKDOWN_LOAD * t_max {
            let (w_low, _) = engine_at(&pt, v, g - 1);
            let more = pt.gearbox.wheel_force(pt.engine_max_torque(w_low), g - 1)
                > pt.gearbox.wheel_force(t_max, g);
            prop_assert!(
                w_low > KICKDOWN_SPEED_LIMIT * max_speed(&pt) || !more,
                "gear {g} at {v} m/s cannot give {demand} N.m (full load {t_max} N.m), and gear {} could",
                g - 1
            );
        }
        prop_assert_eq!(pt.select_gear(v, g, demand), g, "not a fixed point");
        let speed_only = powertrain(ShiftLogic::Speed);
        if demand <= 0.0 {
            prop_assert_eq!(g, speed_only.select_gear(v, from, demand));
        }
        prop_assert_eq!(speed_only.select_gear(v, from, demand), speed_only.select_gear(v, from, 0.0));
    }

    /// No hunting: at a steady speed, a demand that wanders within ±10 % of its level (the width of the upshift
    /// hysteresis) never shifts up after shifting down, nor down after shifting up.
    #[test]
    fn kickdown_does_not_hunt_over_a_steady_demand(
        v in 1.0f64..42.0,
        from in 1u8..=4,
        level in 20.0f64..400.0,
        ripple in prop::collection::vec(-0.1f64..0.1, 50),
    ) {
        let pt = powertrain(ShiftLogic::Kickdown);
        let mut g = from;
        let (mut down, mut up) = (false, false);
        for r in ripple {
            let next = pt.select_gear(v, g, level * (1.0 + r));
            down |= next < g;
            up |= next > g;
            prop_assert!(!(down && up), "hunted at {v} m/s around {level} N.m");
            g = next;
        }
    }
}

/// Kick-down at a point worked out by hand: 30 m/s in 4th turns the engine at 2672 rpm (full load 106.3 N.m), so
/// 150 N.m is beyond it; 3rd (3817 rpm, 111.4 N.m) cannot give it either, 2nd (5924 rpm) would land above 90 % of
/// 6000 rpm: kick-down stops in 3rd. 100 N.m stays in 4th. Under `speed` nothing changes.
#[test]
fn kickdown_at_a_worked_point() {
    let pt = powertrain(ShiftLogic::Kickdown);
    let rpm = |g| pt.transmission_input_speed(30.0, g) * hevsim_powertrain::units::RAD_S_TO_RPM;
    assert!((rpm(4) - 2672.0).abs() < 1.0, "{}", rpm(4));
    assert!((rpm(3) - 3817.0).abs() < 1.0, "{}", rpm(3));
    assert!((rpm(2) - 5924.0).abs() < 1.0, "{}", rpm(2));
    assert_eq!(pt.select_gear(30.0, 4, 150.0), 3);
    assert_eq!(pt.select_gear(30.0, 4, 100.0), 4);
    assert_eq!(powertrain(ShiftLogic::Speed).select_gear(30.0, 4, 150.0), 4);
    // After the kick-down the upshift back waits until the wheel force asked in 3rd is within 90 % of 4th's
    // full load: 0.9 x 106.3 x 0.7 = 67.0 N.m in 3rd.
    assert_eq!(pt.select_gear(30.0, 3, 70.0), 3);
    assert_eq!(pt.select_gear(30.0, 3, 64.0), 4);
}

/// Outputs of a plant driven along `cycle` with the EM commanded 0 N.m, the reference at t with its slope.
fn drive(p: PlantParams, c: &DriveCycle) -> (Vec<f64>, f64) {
    let mut plant = common::plant(p);
    let mut driven = vec![plant.outputs().vehicle_speed];
    for k in 0..c.len() - 1 {
        let t = c.time_s[k];
        plant
            .step(t, c.time_s[k + 1] - t, c.speed_mps[k], c.slope_at(t), 0.0)
            .unwrap();
        driven.push(plant.outputs().vehicle_speed);
    }
    (driven, plant.outputs().soc)
}

/// WLTC's extra-high phase (from t = 1477 s, where the car stands, to the end), re-timed to start at 0.
fn wltc_extra_high() -> DriveCycle {
    let c = DriveCycle::builtin("wltc").unwrap();
    let i0 = c.time_s.iter().position(|&t| t >= 1477.0).unwrap();
    assert_eq!(c.speed_mps[i0], 0.0, "the extra-high phase starts at rest");
    DriveCycle {
        name: "wltc extra-high".into(),
        time_s: c.time_s[i0..].iter().map(|t| t - c.time_s[i0]).collect(),
        speed_mps: c.speed_mps[i0..].to_vec(),
    }
}

/// A car whose pack is drained (SOC 0.001 above `soc_min`, EM commanded 0 N.m, so the EM can assist only with
/// what braking recovers) follows WLTC's extra-high phase with kick-down and does not with the speed-only schedule:
/// the engine alone in 4th lacks the torque for its accelerations at 90..130 km/h, and only a downshift gives it.
/// (Over the whole WLTC from the same SOC, the energy the EM recovers in the earlier phases' braking is enough
/// for the assist, and both logics follow the trace: measured, docs/shifting.md.)
#[test]
fn a_drained_car_follows_the_wltc_extra_high_phase_only_with_kickdown() {
    let c = wltc_extra_high();
    let base = PlantParams::default();
    let quality = |shift_logic| {
        let p = PlantParams {
            shift_logic,
            soc_init: base.soc_min + 0.001,
            ..base.clone()
        };
        let (driven, soc_final) = drive(p.clone(), &c);
        let q =
            drive_quality::evaluate(&c.time_s, &c.speed_mps, &driven, &RoadLoad::from_params(&p))
                .unwrap();
        eprintln!("{shift_logic:?}: final SOC {soc_final:.4}, {}", q.verdict());
        q
    };
    let kickdown = quality(ShiftLogic::Kickdown);
    assert!(kickdown.trace_followed, "kick-down: {}", kickdown.verdict());
    let speed = quality(ShiftLogic::Speed);
    assert!(!speed.trace_followed, "speed-only: {}", speed.verdict());
}
