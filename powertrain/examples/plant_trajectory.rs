//! The plant called directly (no FMI) over a shipped cycle with a constant EM command. The reference is fed as a
//! master with input derivatives does (`slope`: the value at t and the slope over [t, t+1]) or as one without
//! (`end`: the value at t+1, held). Prints one CSV row per communication point; the FMU test harness compares
//! HevPlant.fmu's trajectories in fmpy with it.
//!
//! `cargo run --release -p hevsim-powertrain --example plant_trajectory -- udds 20 slope`

use hevsim_powertrain::cycle::DriveCycle;
use hevsim_powertrain::maps::Maps;
use hevsim_powertrain::params::PlantParams;
use hevsim_powertrain::plant::{Plant, PlantOutputs};

fn row(t: f64, o: &PlantOutputs) -> String {
    format!(
        "{t},{},{},{},{},{},{},{},{},{},{},{},{}",
        o.vehicle_speed,
        o.torque_demand,
        o.soc,
        o.fuel_rate,
        o.battery_power,
        o.engine_torque,
        o.engine_speed,
        o.em_torque,
        o.em_speed,
        o.gear,
        o.fuel_mass,
        o.distance
    )
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let cycle = DriveCycle::builtin(args.first().map(String::as_str).unwrap_or("udds"))?;
    let em: f64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(0.0);
    let slope = match args.get(2).map(String::as_str).unwrap_or("slope") {
        "slope" => true,
        "end" => false,
        other => return Err(format!("reference mode {other:?}: expected slope or end").into()),
    };
    let mut plant = Plant::new(PlantParams::default(), Maps::embedded_arc())?;
    println!("time,vehicle_speed,torque_demand,soc,fuel_rate,battery_power,engine_torque,engine_speed,em_torque,em_speed,gear,fuel_mass,distance");
    println!("{}", row(cycle.time_s[0], &plant.outputs()));
    for k in 0..cycle.time_s.len() - 1 {
        let (t, h) = (cycle.time_s[k], cycle.time_s[k + 1] - cycle.time_s[k]);
        if slope {
            plant.step(t, h, cycle.speed_at(t), cycle.slope_at(t), em)?;
        } else {
            plant.step(t, h, cycle.speed_at(t + h), 0.0, em)?;
        }
        println!("{}", row(t + h, &plant.outputs()));
    }
    Ok(())
}
