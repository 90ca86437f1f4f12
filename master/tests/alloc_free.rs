//! The hot calls of a co-simulation step (set_real, do_step, get_real, get_integer, set_boolean) make no heap
//! allocation on the master side.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};

use hevsim::{Fmu, InstanceOptions, LogSink};

struct Counting;

// Per thread: the harness runs other tests (and its own threads) concurrently, and their allocations must not count.
thread_local! {
    static COUNTING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    static ALLOCS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

fn count() {
    if COUNTING.try_with(|c| c.get()).unwrap_or(false) {
        let _ = ALLOCS.try_with(|a| a.set(a.get() + 1));
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn step_loop_does_not_allocate() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(common::gain_fmu(dir.path())).unwrap();
    let mut inst = fmu
        .instantiate_with(
            "hot",
            &InstanceOptions {
                sink: LogSink::Silent,
                ..InstanceOptions::default()
            },
        )
        .unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let (vr_in, vr_out) = ([0u32], [1u32, 2]);
    let mut out = [0.0; 2];
    let mut steps = [0i32];
    let mut flag = [false];

    COUNTING.with(|c| c.set(true));
    for i in 0..10_000 {
        let t = i as f64;
        inst.set_real(&vr_in, &[t % 100.0]).unwrap();
        inst.set_boolean(&[0], &[i % 2 == 0]).unwrap();
        inst.do_step(t, 1.0).unwrap();
        inst.get_real(&vr_out, &mut out).unwrap();
        inst.get_integer(&[0], &mut steps).unwrap();
        inst.get_boolean(&[0], &mut flag).unwrap();
    }
    COUNTING.with(|c| c.set(false));
    assert_eq!(ALLOCS.with(|a| a.get()), 0);
    assert_eq!(steps[0], 10_000);
    assert_eq!(out[0], 2.0 * 99.0);
}
