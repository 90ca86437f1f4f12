//! Coast-down: pedal 0 (driver gains 0) and EM command 0 from 30 m/s. The only forces are aero and rolling
//! resistance, so `m dv/dt = -(c v² + F_r)` with the closed form
//! `v(t) = sqrt(F_r/c) * tan(atan(v0 sqrt(c/F_r)) - t sqrt(c F_r)/m)`.

mod common;
use common::*;
use hevsim_powertrain::PlantParams;

fn coast(substep: f64) -> (f64, f64) {
    let p = PlantParams {
        driver_kp: 0.0,
        driver_ki: 0.0,
        driver_kd: 0.0,
        substep,
        ..PlantParams::default()
    };
    let c = 0.5 * p.air_density * p.drag_coefficient * p.frontal_area;
    let fr = p.rolling_resistance * p.mass * p.gravity;
    let v_exact = |v0: f64, t: f64| {
        (fr / c).sqrt() * ((v0 * (c / fr).sqrt()).atan() - t * (c * fr).sqrt() / p.mass).tan()
    };
    let mut pl = plant(p.clone());
    let v0 = 30.0;
    let mut s = pl.state();
    s.vehicle.speed = v0;
    pl.set_state(s);
    let (mut max_rel_decel, mut max_err) = (0.0f64, 0.0f64);
    let mut v_prev = v0;
    for k in 0..30 {
        pl.step(k as f64, 1.0, 0.0, 0.0, 0.0).unwrap();
        let o = pl.outputs();
        assert_eq!(o.engine_torque, 0.0, "engine off");
        assert_eq!(o.em_torque, 0.0, "EM idle");
        assert_eq!(o.fuel_rate, 0.0);
        let v = o.vehicle_speed;
        // Mean deceleration over the step vs the analytic one over the same step.
        let exact_decel = v_prev - v_exact(v_prev, 1.0);
        max_rel_decel = max_rel_decel.max(((v_prev - v) - exact_decel).abs() / exact_decel);
        max_err = max_err.max((v - v_exact(v0, (k + 1) as f64)).abs());
        v_prev = v;
    }
    let l = pl.ledger();
    assert_eq!(l.friction_brake, 0.0);
    // All the kinetic energy lost went into aero and rolling.
    assert!((-l.kinetic - l.aero - l.rolling).abs() < 1e-6 * l.kinetic.abs());
    (max_rel_decel, max_err)
}

#[test]
fn coast_down_matches_road_load() {
    let (rel, err) = coast(0.1);
    eprintln!("coast-down 30 m/s, 30 s, substep 0.1 s: step deceleration within {:.3e} (relative), speed within {:.2e} m/s", rel, err);
    assert!(rel < 2e-3, "{rel}");
    assert!(err < 5e-3, "{err}");
    let (rel, err) = coast(0.01);
    eprintln!(
        "coast-down substep 0.01 s: step deceleration within {:.3e}, speed within {:.2e} m/s",
        rel, err
    );
    assert!(rel < 2e-4 && err < 5e-4);
}

#[test]
fn first_substep_deceleration_is_the_road_load() {
    let p = PlantParams {
        driver_kp: 0.0,
        driver_ki: 0.0,
        ..PlantParams::default()
    };
    let mut pl = plant(p.clone());
    let mut s = pl.state();
    s.vehicle.speed = 25.0;
    pl.set_state(s);
    pl.step(0.0, p.substep, 0.0, 0.0, 0.0).unwrap();
    let a = (25.0 - pl.outputs().vehicle_speed) / p.substep;
    let expect = (0.5 * 1.2 * 0.30 * 2.2 * 25.0 * 25.0 + 0.009 * 1636.0 * 9.81) / 1636.0;
    assert!((a - expect).abs() < 1e-9 * expect, "{a} vs {expect}");
}
