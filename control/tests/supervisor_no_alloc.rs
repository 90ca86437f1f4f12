//! `Controller::step` for the `supervisor` performs no heap allocation (its records are preallocated), in exploration
//! runs and in the ECMS start's first run.
//! Its own test binary, with the per-thread counting allocator of `support/counting_alloc.rs`.

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocs;

use hevsim_control::{
    Controller, LearningMode, Observation, Settings, StrategyKind, WarmStart, MPH_TO_MPS,
};
use hevsim_powertrain::powertrain::Powertrain;
use hevsim_powertrain::{Maps, PlantParams};

#[test]
fn supervisor_step_does_not_allocate() {
    let obs: Vec<Observation> = (0..1800)
        .map(|k| Observation {
            vehicle_speed: 25.0 * MPH_TO_MPS * (1.0 + (k as f64 * 0.01).sin()),
            torque_demand: 60.0 + 80.0 * (k as f64 * 0.3).sin(),
            soc: 0.6 + 0.05 * (k as f64 * 0.002).sin(),
            fuel_rate: 0.5,
            battery_power: 1000.0 * (k as f64 * 0.2).cos(),
            gear: 0,
        })
        .collect();
    for warm_start in [WarmStart::Cold, WarmStart::Ecms] {
        let mut c = Controller::new(Settings {
            strategy: StrategyKind::Supervisor,
            warm_start,
            learning: LearningMode::Train,
            model: Some(Box::new(Powertrain::new(
                PlantParams::default(),
                Maps::embedded_arc(),
            ))),
            ..Settings::default()
        })
        .unwrap();
        for _ in 0..3 {
            c.begin_episode().unwrap();
            let before = allocs();
            for o in &obs {
                std::hint::black_box(c.step(o).unwrap());
            }
            assert_eq!(allocs(), before, "{warm_start}: step() allocated");
            c.finish_episode(&obs[0]).unwrap();
        }
    }
}
