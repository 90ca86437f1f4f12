//! The quasi-static split: wheel-consistent by default, literal eq 19 as an option; the plant uses it verbatim.

mod common;
use common::*;
use hevsim_powertrain::{DriveCycle, Maps, PlantParams, Powertrain, SplitMode};

fn pt(split: SplitMode) -> Powertrain {
    Powertrain::new(
        PlantParams {
            split,
            ..PlantParams::default()
        },
        Maps::embedded_arc(),
    )
}

#[test]
fn wheel_split_gives_the_same_wheel_force_for_any_em_command() {
    let pt = pt(SplitMode::Wheel);
    for (v, gear, tdmd) in [
        (12.0, 2u8, 90.0),
        (15.0, 3, 80.0),
        (25.0, 4, 60.0),
        (5.0, 1, 30.0),
        (1.0, 1, 40.0),
    ] {
        let f_dmd = pt.gearbox.wheel_force(tdmd, gear);
        let mut n_as_commanded = 0;
        for cmd in [-80.0, -40.0, -10.0, 0.0, 5.0, 20.0, 45.0, 70.0] {
            let op = pt.operating_point(v, gear, tdmd, cmd, 0.6);
            assert!(!op.em_limited, "v={v} cmd={cmd} hit an EM limit");
            // Whatever the command, the demand is met (it is feasible at these points).
            assert!(op.demand_met, "v={v} cmd={cmd}");
            assert!(
                (op.wheel_force - f_dmd).abs() < 1e-9 * f_dmd,
                "v={v} cmd={cmd}: {} vs {f_dmd}",
                op.wheel_force
            );
            assert!((op.wheel_force_demand - f_dmd).abs() < 1e-9 * f_dmd);
            if op.em_overridden {
                // Only a command that would leave the engine outside [0, full load] is overridden.
                let need = pt.engine_need(gear, tdmd, cmd);
                assert!(need < 0.0 || need > op.engine_torque_max, "v={v} cmd={cmd}");
            } else {
                assert_eq!(op.em_torque, cmd);
                n_as_commanded += 1;
            }
        }
        assert!(
            n_as_commanded >= 3,
            "v={v}: only {n_as_commanded} commands applied as given"
        );
    }
    // The EM's share is worth its engine-shaft equivalent: taking all of the demand switches the engine off.
    let all = pt.em_torque_for_input_torque(3, 80.0);
    let op = pt.operating_point(15.0, 3, 80.0, all, 0.6);
    assert!(op.engine_torque_demand.abs() < 1e-9 && !op.engine_on && op.demand_met);
    // More EM torque than the demand: the EM gives exactly the demand, the engine stays off.
    let op = pt.operating_point(15.0, 3, 80.0, all + 50.0, 0.6);
    assert!(op.demand_met && op.em_overridden && !op.engine_on);
    assert!((op.em_torque - all).abs() < 1e-6);
    // More demand than the engine can give with the command: the engine at full load, the EM gives the rest.
    let op = pt.operating_point(15.0, 3, 300.0, 0.0, 0.6);
    assert!(op.demand_met && op.em_overridden, "{op:?}");
    assert!(
        (op.engine_torque - op.engine_torque_max).abs() < 1e-9,
        "{op:?}"
    );
    assert!((op.wheel_force - op.wheel_force_demand).abs() < 1e-6);
    // Beyond engine and EM together: both at their limits, the shortfall visible.
    let op = pt.operating_point(15.0, 3, 2000.0, -100.0, 0.6);
    assert!(!op.demand_met && op.engine_torque == op.engine_torque_max);
    assert!(op.em_torque >= op.em_torque_peak - 1e-9 || op.battery_power_w > 1e4);
    assert!(op.wheel_force < op.wheel_force_demand);
}

#[test]
fn wheel_split_lets_the_engine_fill_an_em_shortfall() {
    let pt = pt(SplitMode::Wheel);
    // At soc_min the EM cannot discharge: the supervisor's +60 N.m is cut and the engine covers the demand.
    let op = pt.operating_point(15.0, 3, 80.0, 60.0, 0.3);
    assert!(op.em_limited && op.em_torque <= 0.0 && op.battery_power_w <= 0.0);
    assert!(op.demand_met);
    assert!((op.wheel_force - pt.gearbox.wheel_force(80.0, 3)).abs() < 1e-6);
}

#[test]
fn paper_split_follows_eq_19() {
    let pt = pt(SplitMode::Paper);
    let wheel = self::pt(SplitMode::Wheel);
    let mut forces = Vec::new();
    for cmd in [-30.0, 0.0, 20.0, 50.0] {
        let op = pt.operating_point(15.0, 3, 70.0, cmd, 0.6);
        assert!(!op.em_overridden);
        assert_eq!(op.engine_torque_demand, 70.0 - cmd, "T_ice = T_dmd - T_em");
        assert_eq!(op.engine_torque, 70.0 - cmd);
        assert_eq!(op.em_torque, cmd);
        forces.push(op.wheel_force);
    }
    // The EM acts through r_EM (6.0) rather than the gearbox (4.13 in 3rd): the wheel force depends on the split.
    assert!(forces.windows(2).all(|w| w[1] > w[0]), "{forces:?}");
    // At zero EM torque both splits agree.
    let a = pt.operating_point(15.0, 3, 70.0, 0.0, 0.6);
    let b = wheel.operating_point(15.0, 3, 70.0, 0.0, 0.6);
    assert_eq!(a, b);
}

#[test]
fn plant_outputs_match_the_pure_operating_point() {
    let c = DriveCycle::builtin("udds").unwrap();
    let mut pl = plant(PlantParams::default());
    let pt = pl.powertrain().clone();
    let mut checked = 0;
    for k in 0..c.len() - 1 {
        let out = pl.outputs();
        let cmd = hevsim_powertrain::baseline::rule_based_em_torque(&pt, &out);
        pl.step(
            c.time_s[k],
            1.0,
            c.speed_mps[k],
            c.slope_at(c.time_s[k]),
            cmd,
        )
        .unwrap();
        let o = pl.outputs();
        if o.torque_demand > 0.0 {
            let op = pt.operating_point(o.vehicle_speed, o.gear as u8, o.torque_demand, cmd, o.soc);
            assert_eq!(op.engine_torque, o.engine_torque);
            assert_eq!(op.engine_speed, o.engine_speed);
            assert_eq!(op.em_torque, o.em_torque);
            assert_eq!(op.em_speed, o.em_speed);
            assert_eq!(
                pt.select_gear(o.vehicle_speed, o.gear as u8, o.torque_demand),
                o.gear as u8
            );
            checked += 1;
        }
    }
    assert!(checked > 500);
}

#[test]
fn gear_schedule_has_hysteresis_and_keeps_the_engine_in_range() {
    let pt = pt(SplitMode::Wheel);
    let rpm =
        |v: f64, g: u8| pt.transmission_input_speed(v, g) * hevsim_powertrain::units::RAD_S_TO_RPM;
    let mut g = 1;
    let mut shifts = 0;
    // Sweep up to 45 m/s and back down.
    for i in (0..=900).chain((0..=900).rev()) {
        let v = i as f64 * 0.05;
        let ng = pt.select_gear(v, g, 0.0);
        if ng != g {
            shifts += 1;
        }
        g = ng;
        if g > 1 {
            assert!(
                (1300.0 - 1e-9..=3000.0 + 1e-9).contains(&rpm(v, g))
                    || (g == 4 && rpm(v, g) <= 6000.0),
                "v={v} g={g}"
            );
        } else {
            assert!(rpm(v, g) <= 3000.0 + 1e-9);
        }
    }
    assert_eq!(shifts, 6, "3 upshifts and 3 downshifts");
    // Hysteresis: between the thresholds the current gear is kept.
    let v = 12.0; // 2nd: 2366 rpm; 3rd: 1524 rpm
    assert_eq!(pt.select_gear(v, 2, 0.0), 2);
    assert_eq!(pt.select_gear(v, 3, 0.0), 3);
    assert_eq!(pt.select_gear(0.0, 4, 0.0), 1);
    assert_eq!(pt.select_gear(40.0, 1, 0.0), 4);
}
