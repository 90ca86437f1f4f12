//! Adaptive ECMS through the `Controller` on the quasi-static model of the shipped vehicle (the physics crate's
//! `Powertrain`, speed followed exactly, one evaluation per 1 s step at the step's mean speed), over the cold-start
//! phase of UDDS (first 505 s).
//!
//! Band: from the target SOC (0.6) adaptive ECMS ends within 0.01 of it (measured 0.6071 - closer than fixed ECMS,
//! which the always-running engine drives to 0.635); from 0.5 and 0.7 it removes at least 60 % of the error (SOC
//! feedback: below the target the factor rises and the engine charges, above it the factor falls).

use hevsim_control::{AecmsParams, Controller, Observation, Settings, StrategyKind};
use hevsim_powertrain::{DriveCycle, Maps, PlantParams, Powertrain};

/// Runs a controller over the cycle from `soc0`; returns the final SOC.
fn run(pt: &Powertrain, cycle: &DriveCycle, steps: usize, soc0: f64, ctrl: &mut Controller) -> f64 {
    ctrl.begin_episode().unwrap();
    let veh = &pt.vehicle;
    let (mut soc, mut gear) = (soc0, 1u8);
    let (mut fuel_rate, mut p_bat) = (0.0, 0.0);
    for k in 0..steps {
        let (v0, v1) = (cycle.speed_mps[k], cycle.speed_mps[k + 1]);
        let dt = cycle.time_s[k + 1] - cycle.time_s[k];
        let v = 0.5 * (v0 + v1);
        let force = if v > 0.0 {
            veh.mass * (v1 - v0) / dt
                + veh.aero_coeff * (v0 * v0 + v0 * v1 + v1 * v1) / 3.0
                + veh.rolling_force
                + veh.grade_force
        } else {
            0.0
        };
        gear = pt.select_gear(
            v,
            gear,
            pt.gearbox.torque_for_wheel_force(force.max(0.0), gear),
        );
        let (demand, brake) = if force >= 0.0 {
            (pt.gearbox.torque_for_wheel_force(force, gear), 0.0)
        } else {
            let t = pt.em.torque_for_wheel_force(force);
            (0.0, (t / pt.em.torque_min_rated).clamp(0.0, 1.0))
        };
        let cmd = ctrl
            .step(&Observation {
                vehicle_speed: v,
                torque_demand: demand,
                soc,
                fuel_rate,
                battery_power: p_bat,
                gear: 0,
            })
            .unwrap();
        let op = pt.evaluate(v, gear, demand, cmd, brake, soc, dt);
        fuel_rate = op.fuel_rate_gps;
        p_bat = op.battery_power_w;
        soc += pt.battery.soc_rate(op.battery_current) * dt;
    }
    ctrl.finish_episode(&Observation {
        soc,
        ..Observation::default()
    })
    .unwrap();
    soc
}

fn controller(pt: &Powertrain, strategy: StrategyKind) -> Controller {
    Controller::new(Settings {
        strategy,
        model: Some(Box::new(pt.clone())),
        ..Settings::default()
    })
    .unwrap()
}

#[test]
fn adaptive_ecms_sustains_charge_on_the_quasi_static_model() {
    let pt = Powertrain::new(PlantParams::default(), Maps::embedded_arc());
    let cycle = DriveCycle::builtin("udds").unwrap();
    let n = 505;
    let mut a = controller(&pt, StrategyKind::Aecms);
    let mut e = controller(&pt, StrategyKind::Ecms);
    let target = AecmsParams::default().soc_target;
    let soc_a = run(&pt, &cycle, n, 0.6, &mut a);
    let soc_e = run(&pt, &cycle, n, 0.6, &mut e);
    eprintln!("from 0.6: adaptive ECMS {soc_a:.4}, fixed ECMS {soc_e:.4}");
    assert!((soc_a - target).abs() < 0.01, "{soc_a}");
    assert!((soc_a - target).abs() < (soc_e - target).abs());
    let s = a.equivalence_factor().unwrap();
    assert!(
        s > 1.0 && s < 6.0,
        "factor {s} inside its bounds at the end"
    );
    assert_eq!(e.equivalence_factor(), None);
    for soc0 in [0.5, 0.7] {
        let soc = run(&pt, &cycle, n, soc0, &mut a);
        eprintln!("from {soc0}: adaptive ECMS {soc:.4}");
        assert!(
            (soc - target).abs() < 0.4 * (soc0 - target).abs(),
            "from {soc0}: {soc}"
        );
    }
}

#[test]
fn aecms_strategy_settings() {
    let pt = Powertrain::new(PlantParams::default(), Maps::embedded_arc());
    assert_eq!(
        "aecms".parse::<StrategyKind>().unwrap(),
        StrategyKind::Aecms
    );
    assert!("AECMS".parse::<StrategyKind>().is_err());
    assert!(StrategyKind::Aecms.needs_model());
    let e = Controller::new(Settings {
        strategy: StrategyKind::Aecms,
        ..Settings::default()
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("model"), "{e}");
    let e = Controller::new(Settings {
        strategy: StrategyKind::Aecms,
        model: Some(Box::new(pt.clone())),
        aecms: AecmsParams {
            s_min: 4.0,
            ..AecmsParams::default()
        },
        ..Settings::default()
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("aecms_s0"), "{e}");
    let mut c = controller(&pt, StrategyKind::Aecms);
    assert_eq!(c.begin_episode().unwrap().as_str(), "aecms");
    assert_eq!(c.begin_episode().unwrap().code(), 5);
    assert_eq!(c.equivalence_factor(), Some(AecmsParams::default().s0));
}
