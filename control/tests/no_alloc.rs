//! `Controller::step` for Q-learning performs no heap allocation (the episode buffer is preallocated).
//! Its own test binary, with the per-thread counting allocator of `support/counting_alloc.rs`.

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocs;

use hevsim_control::{Controller, Observation, Settings, MPH_TO_MPS};

#[test]
fn step_does_not_allocate() {
    let obs: Vec<Observation> = (0..1370)
        .map(|k| Observation {
            vehicle_speed: 25.0 * MPH_TO_MPS * (1.0 + (k as f64 * 0.01).sin()),
            torque_demand: 150.0 + 200.0 * (k as f64 * 0.3).sin(),
            soc: 0.6,
            fuel_rate: 0.5,
            battery_power: 1000.0 * (k as f64 * 0.2).cos(),
            gear: 0,
        })
        .collect();
    let mut c = Controller::new(Settings::default()).unwrap();
    for _ in 0..3 {
        c.begin_episode().unwrap();
        let before = allocs();
        for o in &obs {
            std::hint::black_box(c.step(o).unwrap());
        }
        assert_eq!(allocs(), before, "step() allocated");
        c.finish_episode(&obs[0]).unwrap();
    }
}
