//! Torque arbitration: the driver's demand has priority over the supervisor's command whenever the powertrain can
//! deliver it, and under `Arbitration::Hold` the engine keeps, inside a step, the state the step's start gave it.
//!
//! Feasibility is decided here independently of the arbitration code: by scanning EM torques on a fine grid
//! between the one that leaves the engine its full load and the one that leaves it nothing, and asking the EM
//! model whether each is within the EM and battery limits as it stands.

use hevsim_powertrain::powertrain::HeldEngine;
use hevsim_powertrain::{Maps, PlantParams, Powertrain, SplitMode};
use proptest::prelude::*;

fn powertrain(split: SplitMode) -> Powertrain {
    Powertrain::new(
        PlantParams {
            split,
            ..PlantParams::default()
        },
        Maps::embedded_arc(),
    )
}

/// EM torques within the EM and battery limits at this point, on a 0.25 N.m grid over [lo, hi].
fn feasible_em_torques(pt: &Powertrain, v: f64, soc: f64, lo: f64, hi: f64) -> Vec<f64> {
    if lo > hi {
        return Vec::new();
    }
    let maps = &*pt.maps;
    let ems = pt.em.at_speed(maps, pt.em.speed(v));
    let bat = pt.battery.at_soc(maps, soc, pt.params.substep);
    let n = ((hi - lo) / 0.25).ceil().max(0.0) as usize;
    (0..=n)
        .map(|k| (lo + k as f64 * 0.25).min(hi))
        .filter(|&t| {
            let op = pt.em.limit(maps, &ems, t, bat.p_min, bat.p_max);
            op.torque == t && !op.limited
        })
        .collect()
}

/// Whether some EM torque strictly inside the range that leaves the engine within [0, full load] is feasible
/// (strictly: a grid point away from the ends, so that rounding at the boundary cannot decide).
fn demand_feasible(pt: &Powertrain, v: f64, gear: u8, soc: f64, demand: f64) -> bool {
    let w_in = pt.transmission_input_speed(v, gear);
    let t_max = pt.engine_max_torque(w_in);
    let lo = pt.em_for_engine_torque(gear, demand, t_max);
    let hi = pt.em_for_engine_torque(gear, demand, 0.0);
    feasible_em_torques(pt, v, soc, lo + 0.5, hi - 0.5)
        .into_iter()
        .next()
        .is_some()
}

fn gear_for(pt: &Powertrain, v: f64, from: u8, demand: f64) -> u8 {
    pt.select_gear(v, from, demand)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    /// At the step start (and at every sub-step under `Follow`): for random speeds, SOCs, demands and commands the
    /// wheel force equals the demand whenever it is feasible; when it is not, the engine is at full load and the EM
    /// gives the most assist available.
    #[test]
    fn the_demand_is_met_whenever_feasible(
        v in 0.5f64..42.0,
        from in 1u8..=4,
        soc in 0.3f64..0.9,
        demand in 0.0f64..400.0,
        cmd in -150.0f64..300.0,
        paper in any::<bool>(),
    ) {
        let pt = powertrain(if paper { SplitMode::Paper } else { SplitMode::Wheel });
        let gear = gear_for(&pt, v, from, demand);
        let op = pt.operating_point(v, gear, demand, cmd, soc);
        let delivered = pt.engine_need(gear, demand, op.em_torque);
        if demand_feasible(&pt, v, gear, soc, demand) {
            prop_assert!(op.demand_met, "not met: {op:?}");
            // The engine gives what the split leaves it: the demand is delivered (engine-shaft terms).
            prop_assert!((delivered - op.engine_torque).abs() < 1e-6 * (1.0 + demand), "{delivered} vs {op:?}");
            if !paper {
                prop_assert!((op.wheel_force - op.wheel_force_demand).abs() < 1e-6 * (1.0 + op.wheel_force_demand));
            }
        } else if delivered > op.engine_torque_max + 1e-6 {
            // Short of the demand: full load, and no feasible EM torque above the one applied.
            prop_assert!(op.engine_torque == op.engine_torque_max, "{op:?}");
            let more = feasible_em_torques(&pt, v, soc, op.em_torque + 0.5, op.em_torque_peak);
            prop_assert!(more.is_empty(), "EM could give {:?} more than {op:?}", more.first());
        }
    }

    /// Inside a step under `Hold`: the engine keeps its held state and torque whenever the EM can cover the rest of
    /// the demand; a stopped engine starts only when the EM alone cannot serve the demand; the demand is met
    /// whenever it is feasible.
    #[test]
    fn a_held_engine_changes_only_where_the_em_cannot_cover(
        v in 0.5f64..42.0,
        from in 1u8..=4,
        soc in 0.3f64..0.9,
        demand in 0.0f64..400.0,
        on in any::<bool>(),
        held_torque in 1.0f64..115.0,
    ) {
        let pt = powertrain(SplitMode::Wheel);
        let gear = gear_for(&pt, v, from, demand);
        let held = HeldEngine { on, torque: if on { held_torque } else { 0.0 } };
        let cmd = hevsim_powertrain::em::EmCommand::new(&pt.maps, 0.0);
        let mut hints = Default::default();
        let op = pt.evaluate_held(v, gear, demand, cmd, held, 0.0, soc, pt.params.substep, &mut hints);
        let w_in = pt.transmission_input_speed(v, gear);
        let t_max = pt.engine_max_torque(w_in);
        let keep = if on { held_torque.min(t_max) } else { 0.0 };
        let em_needed = pt.em_for_engine_torque(gear, demand, keep);
        let em_can = !feasible_em_torques(&pt, v, soc, em_needed, em_needed).is_empty();
        if em_can {
            if on && keep > 0.0 {
                prop_assert!(op.engine_on && op.engine_torque == keep, "{op:?}");
            } else {
                prop_assert!(!op.engine_on, "engine started although the EM alone serves: {op:?}");
                prop_assert_eq!(op.fuel_rate_gps, 0.0);
            }
        }
        if demand_feasible(&pt, v, gear, soc, demand) {
            prop_assert!(op.demand_met, "not met: {op:?}");
            prop_assert!((op.wheel_force - op.wheel_force_demand).abs() < 1e-6 * (1.0 + op.wheel_force_demand), "{op:?}");
        }
    }
}

/// A command far below what the driver needs (the generator at its largest) cannot stall the car: the engine at
/// full load, and the EM turned round to assist.
#[test]
fn a_charging_command_under_full_demand_is_overridden() {
    let pt = powertrain(SplitMode::Wheel);
    let v = 20.0;
    let gear = pt.select_gear(v, 3, 400.0);
    let op = pt.operating_point(v, gear, 400.0, -100.0, 0.6);
    assert!(op.em_overridden && op.em_torque > 0.0, "{op:?}");
    assert_eq!(op.engine_torque, op.engine_torque_max);
    let engine_alone = pt.gearbox.wheel_force(op.engine_torque_max, gear);
    assert!(op.wheel_force > engine_alone + 1000.0, "{op:?}");
}
