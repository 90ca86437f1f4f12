//! The hot calls of a co-simulation step (set_real, do_step, get_real, get_integer, set_boolean) make no heap
//! allocation on the master side.

mod common;
mod counting_alloc;

use hevsim_fmi_import::{Fmu, InstanceOptions, LogSink};

#[global_allocator]
static GLOBAL: counting_alloc::Counting = counting_alloc::Counting;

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

    let ((), allocations) = counting_alloc::allocations_of(|| {
        for i in 0..10_000 {
            let t = i as f64;
            inst.set_real(&vr_in, &[t % 100.0]).unwrap();
            inst.set_boolean(&[0], &[i % 2 == 0]).unwrap();
            inst.do_step(t, 1.0).unwrap();
            inst.get_real(&vr_out, &mut out).unwrap();
            inst.get_integer(&[0], &mut steps).unwrap();
            inst.get_boolean(&[0], &mut flag).unwrap();
        }
    });
    assert_eq!(allocations, 0);
    assert_eq!(steps[0], 10_000);
    assert_eq!(out[0], 2.0 * 99.0);
}
