//! `Controller::step` for Q-learning performs no heap allocation (the episode buffer is preallocated).
//! Its own test binary, with a counting global allocator and a single test, so nothing else allocates meanwhile.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use hevsim_control::{Controller, Observation, Settings, MPH_TO_MPS};

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn step_does_not_allocate() {
    let obs: Vec<Observation> = (0..1370)
        .map(|k| Observation {
            vehicle_speed: 25.0 * MPH_TO_MPS * (1.0 + (k as f64 * 0.01).sin()),
            torque_demand: 150.0 + 200.0 * (k as f64 * 0.3).sin(),
            soc: 0.6,
            fuel_rate: 0.5,
            battery_power: 1000.0 * (k as f64 * 0.2).cos(),
        })
        .collect();
    let mut c = Controller::new(Settings::default()).unwrap();
    for _ in 0..3 {
        c.begin_episode().unwrap();
        let before = ALLOCS.load(Ordering::SeqCst);
        for o in &obs {
            std::hint::black_box(c.step(o).unwrap());
        }
        assert_eq!(ALLOCS.load(Ordering::SeqCst), before, "step() allocated");
        c.finish_episode(&obs[0]).unwrap();
    }
}
