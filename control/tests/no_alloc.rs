//! `Controller::step` for Q-learning performs no heap allocation (the episode buffer is preallocated).
//! Its own test binary, with a global allocator that counts the allocations of each thread: the test harness's
//! own threads may allocate meanwhile (they do on a loaded machine), and must not count.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use hevsim_control::{Controller, Observation, Settings, MPH_TO_MPS};

struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

fn allocs() -> usize {
    ALLOCS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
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
        let before = allocs();
        for o in &obs {
            std::hint::black_box(c.step(o).unwrap());
        }
        assert_eq!(allocs(), before, "step() allocated");
        c.finish_episode(&obs[0]).unwrap();
    }
}
