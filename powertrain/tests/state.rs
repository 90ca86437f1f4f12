//! state()/set_state() (also through JSON) reproduce the same trajectory bit for bit; step semantics.

mod common;
use common::*;
use hevsim_powertrain::{baseline, DriveCycle, Plant, PlantOutputs, PlantParams, PlantState};

fn run_from(
    pl: &mut Plant,
    c: &DriveCycle,
    from: usize,
    to: usize,
) -> Vec<(PlantOutputs, PlantState)> {
    (from..to)
        .map(|k| {
            let out = pl.outputs();
            let cmd = baseline::rule_based_em_torque(pl.powertrain(), &out);
            pl.step(
                c.time_s[k],
                1.0,
                c.speed_mps[k],
                c.slope_at(c.time_s[k]),
                cmd,
            )
            .unwrap();
            (pl.outputs(), pl.state())
        })
        .collect()
}

#[test]
fn state_round_trip_is_bit_exact() {
    let c = DriveCycle::builtin("udds").unwrap();
    let mut pl = plant(PlantParams::default());
    run_from(&mut pl, &c, 0, 300);
    let saved = pl.state();
    let json = serde_json::to_string(&saved).unwrap();
    assert!(json.len() < 2000, "state is small: {} bytes", json.len());
    let reference = run_from(&mut pl, &c, 300, 700);

    // Roll back in the same instance.
    pl.set_state(saved.clone());
    assert_eq!(run_from(&mut pl, &c, 300, 700), reference);

    // Restore a fresh instance from JSON.
    let mut other = plant(PlantParams::default());
    let restored: PlantState = serde_json::from_str(&json).unwrap();
    assert_eq!(restored, saved);
    other.set_state(restored);
    let replay = run_from(&mut other, &c, 300, 700);
    for (a, b) in replay.iter().zip(&reference) {
        // Bit for bit, not approximately.
        assert_eq!(a.0.vehicle_speed.to_bits(), b.0.vehicle_speed.to_bits());
        assert_eq!(a.0.soc.to_bits(), b.0.soc.to_bits());
        assert_eq!(a.0.fuel_mass.to_bits(), b.0.fuel_mass.to_bits());
    }
    assert_eq!(replay, reference);
}

#[test]
fn reset_restarts_the_episode() {
    let c = DriveCycle::builtin("hwfet").unwrap();
    let mut pl = plant(PlantParams::default());
    let first = run_from(&mut pl, &c, 0, 200);
    pl.reset();
    assert_eq!(run_from(&mut pl, &c, 0, 200), first);
}

#[test]
fn means_over_the_step_and_shortened_last_substep() {
    let c = DriveCycle::builtin("udds").unwrap();
    // Same trajectory with one 1 s step or ten 0.1 s steps (the reference is linear inside the step either way)
    // when the engine follows the driver at every sub-step (under `Hold` each step start re-decides the engine).
    let p = PlantParams {
        arbitration: hevsim_powertrain::params::Arbitration::Follow,
        ..PlantParams::default()
    };
    let mut a = plant(p.clone());
    let mut b = plant(p.clone());
    for k in 0..120 {
        let (t, r, d) = (c.time_s[k], c.speed_mps[k], c.slope_at(c.time_s[k]));
        a.step(t, 1.0, r, d, 30.0).unwrap();
        let (mut fuel, mut energy) = (0.0, 0.0);
        for j in 0..10 {
            let tau = t + 0.1 * j as f64;
            b.step(tau, 0.1, r + d * 0.1 * j as f64, d, 30.0).unwrap();
            fuel += b.outputs().fuel_rate * 0.1;
            energy += b.outputs().battery_power * 0.1;
        }
        let (oa, ob) = (a.outputs(), b.outputs());
        assert!((oa.vehicle_speed - ob.vehicle_speed).abs() < 1e-9);
        assert!(
            (oa.fuel_rate * 1.0 - fuel).abs() < 1e-9,
            "mean fuel rate x h = step fuel"
        );
        assert!((oa.battery_power * 1.0 - energy).abs() < 1e-6);
    }
    // fuel_rate * h is the step's fuel exactly.
    let mut p2 = plant(p.clone());
    let mut prev = 0.0;
    for k in 0..200 {
        let (t, r, d) = (c.time_s[k], c.speed_mps[k], c.slope_at(c.time_s[k]));
        p2.step(t, 1.0, r, d, 0.0).unwrap();
        let o = p2.outputs();
        assert!((o.fuel_rate - (o.fuel_mass - prev)).abs() < 1e-12);
        prev = o.fuel_mass;
    }
    // A step that is not a multiple of the sub-step: 0.25 s = 0.1 + 0.1 + 0.05.
    let mut q = plant(p.clone());
    q.step(0.0, 0.25, 2.0, 0.0, 0.0).unwrap();
    let mut r = plant(p);
    for (t, h) in [(0.0, 0.1), (0.1, 0.1), (0.2, 0.05)] {
        r.step(t, h, 2.0, 0.0, 0.0).unwrap();
    }
    assert!((q.outputs().vehicle_speed - r.outputs().vehicle_speed).abs() < 1e-12);
    assert!(q.step(0.25, -1.0, 0.0, 0.0, 0.0).is_err());
    assert!(q.step(0.25, 1.0, f64::NAN, 0.0, 0.0).is_err());
}
