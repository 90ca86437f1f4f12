//! Braking as docs/plant.md states it (eqs. 20-21): full brake asks the EM's rated −400 N.m (about 8.0 kN at the
//! wheels, 0.5 g); friction brakes take what the EM or the battery cannot, and
//! the EM's share fades out linearly below 1 m/s, so friction brakes take all of it at standstill.

use hevsim_powertrain::powertrain::REGEN_FADE_SPEED;
use hevsim_powertrain::{Maps, PlantParams, Powertrain};

fn pt() -> Powertrain {
    Powertrain::new(PlantParams::default(), Maps::embedded_arc())
}

#[test]
fn full_brake_asks_the_em_for_its_rated_minus_400_nm() {
    let pt = pt();
    let p = PlantParams::default();
    for (v, gear) in [(5.0, 1u8), (10.0, 2), (15.0, 3), (20.0, 3)] {
        let op = pt.operating_point_braking(v, gear, 0.0, 0.0, 1.0, 0.6);
        if v <= 10.0 {
            assert!(
                (op.em_torque + 400.0).abs() < 1e-9,
                "v = {v}: EM torque {} at full brake",
                op.em_torque
            );
            assert!(
                op.friction_brake_force < 1e-6,
                "v = {v}: the EM takes all of it"
            );
        } else {
            // Above about 110 kW of regeneration the battery's 200 A limit cuts the EM; friction takes the rest.
            assert!(
                op.em_torque > -400.0 && op.friction_brake_force > 1.0,
                "v = {v}: EM {} N.m, friction {} N",
                op.em_torque,
                op.friction_brake_force
            );
        }
        assert!(
            (op.wheel_force - op.friction_brake_force - op.wheel_force_demand).abs()
                < 1e-6 * op.wheel_force_demand.abs(),
            "v = {v}: EM {} N and friction {} N make the request {} N",
            op.wheel_force,
            op.friction_brake_force,
            op.wheel_force_demand
        );
        // About 8.0 kN at the wheels, half a g for the 1636 kg car.
        let decel_g = -op.wheel_force_demand / (p.mass * p.gravity);
        assert!(
            (-op.wheel_force_demand - 8.0e3).abs() < 0.05e3 && (decel_g - 0.5).abs() < 0.01,
            "v = {v}: full brake asks {} N ({decel_g} g)",
            -op.wheel_force_demand
        );
        assert!(!op.engine_on, "no traction torque on the brake pedal");
        // Half the pedal asks half the torque (within the limits at every speed here).
        let half = pt.operating_point_braking(v, gear, 0.0, 0.0, 0.5, 0.6);
        assert!(
            (half.em_torque + 200.0).abs() < 1e-9,
            "v = {v}: {}",
            half.em_torque
        );
    }
}

#[test]
fn below_1_m_s_friction_brakes_take_over_and_all_of_it_at_standstill() {
    let pt = pt();
    assert_eq!(REGEN_FADE_SPEED, 1.0);
    let request = pt
        .operating_point_braking(10.0, 2, 0.0, 0.0, 1.0, 0.6)
        .wheel_force_demand;
    for v in [0.0, 0.25, 0.5, 0.75, 0.999] {
        let op = pt.operating_point_braking(v, 1, 0.0, 0.0, 1.0, 0.6);
        let share = v / REGEN_FADE_SPEED;
        assert!(
            (op.em_torque + 400.0 * share).abs() < 1e-6,
            "v = {v}: EM torque {}, expected {}",
            op.em_torque,
            -400.0 * share
        );
        // Friction supplies the rest of the same request.
        assert!(
            (op.friction_brake_force - (1.0 - share) * -request).abs() < 1e-6 * -request,
            "v = {v}: friction {} N of {} N",
            op.friction_brake_force,
            -request
        );
    }
    let standstill = pt.operating_point_braking(0.0, 1, 0.0, 0.0, 1.0, 0.6);
    assert_eq!(standstill.em_torque, 0.0);
    assert!((standstill.friction_brake_force + request).abs() < 1e-6 * -request);
}
