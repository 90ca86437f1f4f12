#![allow(dead_code)]

use hevsim_powertrain::units::MPH_TO_MPS;
use hevsim_powertrain::{baseline, DriveCycle, Maps, Plant, PlantOutputs, PlantParams};
use std::path::PathBuf;

pub fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data")
}

pub fn plant(p: PlantParams) -> Plant {
    Plant::new(p, Maps::embedded_arc()).unwrap()
}

/// Figures of a cycle run by our master's order: outputs at t -> rule-based split -> step [t, t+1] with the
/// reference at t and its slope over the step.
#[derive(Debug, Default)]
pub struct Run {
    pub steps: usize,
    pub within_2mph: usize,
    pub max_err_mph: f64,
    pub rms_err_mph: f64,
    pub soc_min: f64,
    pub soc_max: f64,
    pub outputs: Vec<PlantOutputs>,
}

impl Run {
    pub fn fraction_within(&self) -> f64 {
        self.within_2mph as f64 / self.steps as f64
    }
}

pub fn run_cycle(plant: &mut Plant, c: &DriveCycle, mut check: impl FnMut(&Plant)) -> Run {
    let mut r = Run {
        soc_min: f64::INFINITY,
        soc_max: f64::NEG_INFINITY,
        ..Run::default()
    };
    let mut se = 0.0;
    for k in 0..c.len() - 1 {
        let t = c.time_s[k];
        let out = plant.outputs();
        let cmd = baseline::rule_based_em_torque(plant.powertrain(), &out);
        plant
            .step(t, c.time_s[k + 1] - t, c.speed_mps[k], c.slope_at(t), cmd)
            .unwrap();
        check(plant);
        let o = plant.outputs();
        let e = (o.vehicle_speed - c.speed_mps[k + 1]).abs() / MPH_TO_MPS;
        r.steps += 1;
        if e <= 2.0 {
            r.within_2mph += 1;
        }
        r.max_err_mph = r.max_err_mph.max(e);
        se += e * e;
        r.soc_min = r.soc_min.min(o.soc);
        r.soc_max = r.soc_max.max(o.soc);
        r.outputs.push(o);
    }
    r.rms_err_mph = (se / r.steps as f64).sqrt();
    r
}
