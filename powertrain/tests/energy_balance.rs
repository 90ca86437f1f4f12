//! Energy balance of a UDDS run (driver PI + baseline rule-based split): fuel energy + battery chemical energy
//! account for every loss, the road work, friction braking and the kinetic energy change.

mod common;
use common::*;
use hevsim_powertrain::{DriveCycle, PlantParams, SplitMode};

fn balance(name: &str, split: SplitMode) {
    let p = PlantParams {
        split,
        ..PlantParams::default()
    };
    let c = DriveCycle::builtin(name).unwrap();
    let mut pl = plant(p.clone());
    let mut battery_terminal = 0.0;
    let r = run_cycle(&mut pl, &c, |pl| {
        battery_terminal += pl.outputs().battery_power * 1.0
    });
    let l = *pl.ledger();
    let o = pl.outputs();
    let gross = l.fuel + l.battery_chemical.abs();
    let closure = l.residual().abs() / gross;
    eprintln!("energy balance {name} ({split:?}): sources {:.4} MJ (fuel {:.4}, battery chemical {:+.4}); residual {:.3e} J = {:.2e} of sources", l.sources() / 1e6, l.fuel / 1e6, l.battery_chemical / 1e6, l.residual(), closure);
    eprintln!(
        "  MJ: engine loss {:.4}, clutch slip {:.4}, transmission {:.4}, EM {:.4}, EM gear {:.4}, battery R {:.4}, aero {:.4}, rolling {:.4}, grade {:.4}, friction brake {:.4}, kinetic {:+.6}",
        l.engine_loss / 1e6, l.clutch_slip / 1e6, l.transmission_loss / 1e6, l.em_loss / 1e6, l.em_gear_loss / 1e6,
        l.battery_resistive / 1e6, l.aero / 1e6, l.rolling / 1e6, l.grade / 1e6, l.friction_brake / 1e6, l.kinetic / 1e6
    );
    assert!(closure < 0.01, "balance does not close: {closure}");
    assert!(
        closure < 1e-9,
        "closure should be at rounding level: {closure}"
    );
    // Every loss is a loss.
    for (n, x) in [
        ("engine", l.engine_loss),
        ("clutch", l.clutch_slip),
        ("transmission", l.transmission_loss),
        ("EM", l.em_loss),
        ("EM gear", l.em_gear_loss),
        ("battery R", l.battery_resistive),
        ("aero", l.aero),
        ("rolling", l.rolling),
        ("friction", l.friction_brake),
    ] {
        assert!(x >= 0.0, "{n} loss {x} < 0");
    }
    // Cross-checks against quantities computed independently of the ledger.
    assert!(
        (l.fuel - o.fuel_mass * 1e-3 * p.fuel_lhv).abs() < 1e-6 * l.fuel,
        "fuel energy vs fuel mass output"
    );
    let terminal = l.battery_chemical - l.battery_resistive;
    assert!(
        (terminal - battery_terminal).abs() < 1e-6 * gross,
        "terminal energy {terminal} vs mean battery_power x h {battery_terminal}"
    );
    assert!((l.kinetic - 0.5 * p.mass * o.vehicle_speed.powi(2)).abs() < 1e-6 * gross);
    // Road work equals the road-load formula integrated along the recorded distance for rolling (constant force).
    assert!(
        (l.rolling - p.rolling_resistance * p.mass * p.gravity * o.distance).abs()
            < 1e-9 * l.rolling
    );
    // The peak engine efficiency of the map is 0.32: the engine cannot deliver more than that of the fuel.
    assert!(l.fuel - l.engine_loss <= 0.32 * l.fuel);
    assert!(r.soc_min >= p.soc_min && r.soc_max <= p.soc_max);
}

#[test]
fn udds_energy_balance_closes() {
    balance("udds", SplitMode::Wheel);
}

#[test]
fn udds_energy_balance_closes_with_paper_split() {
    balance("udds", SplitMode::Paper);
}

#[test]
fn wltc_energy_balance_closes() {
    balance("wltc", SplitMode::Wheel);
}
