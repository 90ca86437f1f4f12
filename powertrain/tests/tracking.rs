//! The driver PI with the baseline rule-based split follows the shipped cycles within 2 mph at every communication
//! point, with a largest error below 1 mph, in both torque-arbitration modes, when fed the reference at t and its
//! slope over [t, t+1] (ARCHITECTURE.md step semantics): what docs/plant.md states.

mod common;
use common::*;
use hevsim_powertrain::params::Arbitration;
use hevsim_powertrain::units::{mpg, MPH_TO_MPS};
use hevsim_powertrain::{DriveCycle, PlantParams};

fn track(name: &str) {
    for arbitration in [Arbitration::Hold, Arbitration::Follow] {
        track_with(name, arbitration);
    }
}

fn track_with(name: &str, arbitration: Arbitration) {
    let c = DriveCycle::builtin(name).unwrap();
    let p = PlantParams {
        arbitration,
        ..PlantParams::default()
    };
    let mut plant = plant(p.clone());
    let r = run_cycle(&mut plant, &c, |_| {});
    let o = plant.outputs();
    eprintln!(
        "tracking {name}: {:.2} % of {} steps within 2 mph, max error {:.2} mph, rms {:.3} mph; distance {:.1} m \
         (cycle {:.1} m); SOC {:.3}..{:.3}, final {:.3}; fuel {:.1} g ({:.1} mpg raw) [kp {}, ki {}, kd {}, substep {} s]",
        100.0 * r.fraction_within(),
        r.steps,
        r.max_err_mph,
        r.rms_err_mph,
        o.distance,
        c.distance(),
        r.soc_min,
        r.soc_max,
        o.soc,
        o.fuel_mass,
        mpg(o.distance, o.fuel_mass),
        p.driver_kp,
        p.driver_ki,
        p.driver_kd,
        p.substep
    );
    assert_eq!(
        r.within_2mph,
        r.steps,
        "{name} ({arbitration:?}): only {:.2} % within 2 mph",
        100.0 * r.fraction_within()
    );
    assert!(
        r.max_err_mph < 1.0,
        "{name} ({arbitration:?}): largest error {:.3} mph",
        r.max_err_mph
    );
    assert!((o.distance - c.distance()).abs() < 0.01 * c.distance());
}

#[test]
fn tracks_udds() {
    track("udds");
}

#[test]
fn tracks_hwfet() {
    track("hwfet");
}

#[test]
fn tracks_wltc_class3b() {
    track("wltc_class3b");
}

/// Measured: a reference held at the start-of-step value over the whole step (no derivative)
/// lags by one second and tracking falls well short; the recommended fallback (end-of-step value, held) recovers.
#[test]
fn held_reference_lags_and_end_of_step_value_recovers() {
    let c = DriveCycle::builtin("udds").unwrap();
    let frac = |end_of_step: bool| {
        let mut pl = plant(PlantParams::default());
        let mut ok = 0;
        for k in 0..c.len() - 1 {
            let out = pl.outputs();
            let cmd = hevsim_powertrain::baseline::rule_based_em_torque(pl.powertrain(), &out);
            let r = if end_of_step {
                c.speed_mps[k + 1]
            } else {
                c.speed_mps[k]
            };
            pl.step(c.time_s[k], 1.0, r, 0.0, cmd).unwrap();
            if (pl.outputs().vehicle_speed - c.speed_mps[k + 1]).abs() <= 2.0 * MPH_TO_MPS {
                ok += 1;
            }
        }
        ok as f64 / (c.len() - 1) as f64
    };
    let (held, end) = (frac(false), frac(true));
    eprintln!("udds, reference held without derivative: start-of-step value {:.2} %, end-of-step value {:.2} %", 100.0 * held, 100.0 * end);
    assert!(held < 0.97, "{held}");
    assert!(end > held);
}
