//! Engine and EM never leave their torque/speed envelopes and SOC stays in its window, checked at every sub-step
//! (communication step = sub-step), under the baseline split and under random, saturating EM commands from both
//! ends of the SOC window.

use hevsim_powertrain::units::RAD_S_TO_RPM;
use hevsim_powertrain::{baseline, DriveCycle, Maps, Plant, PlantParams, Powertrain};

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn check_outputs(pl: &Plant, maps: &Maps) {
    let p = pl.params();
    let o = pl.outputs();
    let eng_rpm = o.engine_speed * RAD_S_TO_RPM;
    if o.engine_torque > 0.0 {
        assert!(
            eng_rpm >= p.engine_idle_speed - 1e-9 && eng_rpm <= p.engine_max_speed + 1e-9,
            "engine speed {eng_rpm} rpm"
        );
        let tmax = maps.engine_max_torque.eval(eng_rpm);
        assert!(
            o.engine_torque <= tmax + 1e-9,
            "engine torque {} > {tmax} at {eng_rpm} rpm",
            o.engine_torque
        );
    } else {
        assert_eq!(o.engine_torque, 0.0, "negative engine torque");
        assert_eq!(o.engine_speed, 0.0, "engine off reports speed 0");
    }
    let em_rpm = o.em_speed * RAD_S_TO_RPM;
    assert!(
        em_rpm >= 0.0 && em_rpm <= maps.em_loss.x.last(),
        "EM speed {em_rpm} rpm outside its map"
    );
    let peak = maps.em_peak_torque.eval(em_rpm);
    assert!(
        o.em_torque.abs() <= peak + 1e-9,
        "EM torque {} beyond peak {peak} at {em_rpm} rpm",
        o.em_torque
    );
    assert!(
        o.soc >= p.soc_min - 1e-12 && o.soc <= p.soc_max + 1e-12,
        "SOC {} outside window",
        o.soc
    );
    assert!((1..=4).contains(&o.gear));
    assert!(o.vehicle_speed >= 0.0);
    // Mean battery power over a sub-step is the held power: 200 A at most through a pack of at most 3.6 V x 250 cells.
    assert!(
        o.battery_power.abs() <= 3.6 * 250.0 * 200.0 + 200.0 * 200.0 * 250.0 * 0.014,
        "P = {}",
        o.battery_power
    );
}

fn drive(cycle: &str, soc_init: f64, random: bool, seed: u64) {
    let maps = Maps::embedded_arc();
    let p = PlantParams {
        soc_init,
        ..PlantParams::default()
    };
    let sub = p.substep;
    let c = DriveCycle::builtin(cycle).unwrap();
    let mut pl = Plant::new(p.clone(), maps.clone()).unwrap();
    let mut rng = Lcg(seed);
    let (mut hit_min, mut hit_max) = (false, false);
    let mut cmd = 0.0;
    for k in 0..c.len() - 1 {
        let t = c.time_s[k];
        let out = pl.outputs();
        cmd = if random {
            // Biased to drain from a low SOC and to charge from a high one, and often beyond the envelope.
            let bias = if soc_init < 0.5 { 150.0 } else { -150.0 };
            if k % 5 == 0 {
                bias + 500.0 * (rng.next() - 0.5) * 2.0
            } else {
                cmd
            }
        } else {
            baseline::rule_based_em_torque(pl.powertrain(), &out)
        };
        let n = (1.0 / sub).round() as usize;
        for j in 0..n {
            let tau = t + j as f64 * sub;
            let r = c.speed_mps[k] + c.slope_at(t) * (tau - t);
            pl.step(tau, sub, r, c.slope_at(t), cmd).unwrap();
            check_outputs(&pl, &maps);
            let soc = pl.outputs().soc;
            hit_min |= soc < p.soc_min + 1e-3;
            hit_max |= soc > p.soc_max - 1e-3;
        }
    }
    if random {
        let hit = if soc_init < 0.5 { hit_min } else { hit_max };
        assert!(
            hit,
            "the stress run from SOC {soc_init} should reach its window edge"
        );
    }
}

#[test]
fn envelopes_hold_under_the_baseline_split() {
    for c in ["udds", "hwfet", "wltc"] {
        drive(c, 0.6, false, 0);
    }
}

#[test]
fn envelopes_and_soc_window_hold_under_saturating_random_commands() {
    drive("udds", 0.31, true, 1);
    drive("udds", 0.89, true, 2);
    drive("wltc", 0.32, true, 3);
    drive("wltc", 0.88, true, 4);
}

/// The pure split over a random sweep of its inputs: component envelopes, battery window and current limit.
#[test]
fn operating_point_respects_all_limits() {
    let maps = Maps::embedded_arc();
    let p = PlantParams::default();
    let pt = Powertrain::new(p.clone(), maps.clone());
    let mut rng = Lcg(7);
    for _ in 0..200_000 {
        let v = 45.0 * rng.next();
        let gear = 1 + (rng.next() * 4.0) as u8;
        let tdmd = 450.0 * rng.next();
        let cmd = 1000.0 * (rng.next() - 0.5);
        let brake = if rng.next() < 0.3 { rng.next() } else { 0.0 };
        let soc = 0.28 + 0.64 * rng.next();
        let op = pt.operating_point_braking(v, gear, tdmd, cmd, brake, soc);
        if op.engine_on {
            let rpm = op.engine_speed * RAD_S_TO_RPM;
            assert!((800.0 - 1e-9..=6000.0 + 1e-9).contains(&rpm));
            assert!(
                op.engine_torque > 0.0
                    && op.engine_torque <= maps.engine_max_torque.eval(rpm) + 1e-9
            );
            assert!(op.fuel_rate_gps > 0.0);
        } else {
            assert_eq!((op.engine_torque, op.fuel_rate_gps), (0.0, 0.0));
        }
        assert!(op.em_torque.abs() <= op.em_torque_peak + 1e-9);
        assert!(
            op.battery_current.abs() <= p.battery_current_max * (1.0 + 1e-9) + 1e-9,
            "I = {}",
            op.battery_current
        );
        if soc <= p.soc_min {
            assert!(
                op.battery_current <= 1e-9,
                "discharge at SOC {soc}: {}",
                op.battery_current
            );
        }
        if soc >= p.soc_max {
            assert!(
                op.battery_current >= -1e-9,
                "charge at SOC {soc}: {}",
                op.battery_current
            );
        }
        // Terminal power is consistent with the Rint current.
        let u = op.battery_ocv - op.battery_current * op.battery_resistance;
        assert!(
            (u * op.battery_current - op.battery_power_w).abs()
                < 1e-6 * (1.0 + op.battery_power_w.abs())
        );
        assert!(op.friction_brake_force >= 0.0);
        if brake == 0.0 {
            assert_eq!(op.friction_brake_force, 0.0);
        }
    }
}
