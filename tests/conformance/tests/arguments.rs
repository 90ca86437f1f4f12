//! Invalid arguments through the C interface of both FMUs: null and foreign components, null arrays, unknown value
//! references, wrong types, NaN and infinity, values outside the declared [min, max], parameters after
//! initialisation, bad step sizes and communication points, bad fmi2Instantiate arguments, bad log categories,
//! unsupported functions and the status functions. Expected (FMI 2.0 and the export layer's documented contract,
//! docs/platforms.md "FMI conventions"): fmi2Error with a message naming the function and the problem, no crash, and the state
//! and values unchanged, so the importer can correct the call and go on.

use hevsim_conformance::*;
use hevsim_fmi2::VarType;
use std::ffi::CString;
use std::ptr::{null, null_mut};
use St::*;

fn p_vr(name: &str) -> u32 {
    vr(Kind::Plant, name)
}
fn c_vr(name: &str) -> u32 {
    vr(Kind::Controller, name)
}

/// Calls every function that takes a component with `c` and otherwise valid arguments; returns (name, status).
unsafe fn call_everything(api: &Api, c: fmi2Component) -> Vec<(&'static str, fmi2Status)> {
    let r: u32 = 0;
    let (mut x, mut i, mut s): (f64, i32, fmi2String) = (0.0, 0, null());
    let cat = CString::new("logAll").unwrap();
    let catp = cat.as_ptr();
    let mut st: fmi2FMUstate = null_mut();
    let mut n = 0usize;
    let mut buf = [0u8; 64];
    let one = 1;
    vec![
        (
            "fmi2SetDebugLogging",
            (api.set_debug_logging)(c, 1, 1, &catp),
        ),
        (
            "fmi2SetupExperiment",
            (api.setup_experiment)(c, 0, 0.0, 0.0, 0, 0.0),
        ),
        (
            "fmi2EnterInitializationMode",
            (api.enter_initialization_mode)(c),
        ),
        (
            "fmi2ExitInitializationMode",
            (api.exit_initialization_mode)(c),
        ),
        ("fmi2Terminate", (api.terminate)(c)),
        ("fmi2Reset", (api.reset)(c)),
        ("fmi2GetReal", (api.get_real)(c, &r, 1, &mut x)),
        ("fmi2GetInteger", (api.get_integer)(c, &r, 1, &mut i)),
        ("fmi2GetBoolean", (api.get_boolean)(c, &r, 1, &mut i)),
        ("fmi2GetString", (api.get_string)(c, &r, 1, &mut s)),
        ("fmi2SetReal", (api.set_real)(c, &r, 1, &x)),
        ("fmi2SetInteger", (api.set_integer)(c, &r, 1, &i)),
        ("fmi2SetBoolean", (api.set_boolean)(c, &r, 1, &i)),
        ("fmi2SetString", (api.set_string)(c, &r, 1, &catp)),
        ("fmi2GetFMUstate", (api.get_fmu_state)(c, &mut st)),
        ("fmi2SetFMUstate", (api.set_fmu_state)(c, st)),
        ("fmi2FreeFMUstate", (api.free_fmu_state)(c, &mut st)),
        (
            "fmi2SerializedFMUstateSize",
            (api.serialized_fmu_state_size)(c, st, &mut n),
        ),
        (
            "fmi2SerializeFMUstate",
            (api.serialize_fmu_state)(c, st, buf.as_mut_ptr() as *mut fmi2Byte, buf.len()),
        ),
        (
            "fmi2DeSerializeFMUstate",
            (api.de_serialize_fmu_state)(c, buf.as_ptr() as *const fmi2Byte, buf.len(), &mut st),
        ),
        (
            "fmi2GetDirectionalDerivative",
            (api.get_directional_derivative)(c, &r, 1, &r, 1, &x, &mut x),
        ),
        (
            "fmi2SetRealInputDerivatives",
            (api.set_real_input_derivatives)(c, &r, 1, &one, &x),
        ),
        (
            "fmi2GetRealOutputDerivatives",
            (api.get_real_output_derivatives)(c, &r, 1, &one, &mut x),
        ),
        ("fmi2DoStep", (api.do_step)(c, 0.0, 1.0, 1)),
        ("fmi2CancelStep", (api.cancel_step)(c)),
        (
            "fmi2GetStatus",
            (api.get_status)(c, fmi2DoStepStatus, &mut i),
        ),
        (
            "fmi2GetRealStatus",
            (api.get_real_status)(c, fmi2LastSuccessfulTime, &mut x),
        ),
        (
            "fmi2GetIntegerStatus",
            (api.get_integer_status)(c, fmi2DoStepStatus, &mut i),
        ),
        (
            "fmi2GetBooleanStatus",
            (api.get_boolean_status)(c, fmi2Terminated, &mut i),
        ),
        (
            "fmi2GetStringStatus",
            (api.get_string_status)(c, fmi2PendingStatus, &mut s),
        ),
    ]
}

#[test]
fn null_component_is_an_error_everywhere() {
    for fmu in both() {
        let results = unsafe { call_everything(&fmu.api, null_mut()) };
        assert_eq!(
            results.len(),
            FUNCTION_NAMES.len() - 4,
            "every component function"
        );
        for (f, s) in results {
            assert_eq!(s, fmi2Error, "{} {f}(NULL, ...)", fmu.kind.id());
        }
        unsafe { (fmu.api.free_instance)(null_mut()) };
    }
}

#[test]
fn garbage_and_foreign_components_are_errors() {
    // A pointer to memory that is not an instance (random bytes, zeros), and an instance of the other FMU: the
    // layer recognises its instances by a magic number and must refuse anything else.
    for fmu in both() {
        for seed in [1, 2, 3] {
            let mut g = garbage(seed);
            let results = unsafe { call_everything(&fmu.api, g.as_mut_ptr() as fmi2Component) };
            for (f, s) in results {
                assert_eq!(s, fmi2Error, "{} {f}(garbage, ...)", fmu.kind.id());
            }
            unsafe { (fmu.api.free_instance)(g.as_mut_ptr() as fmi2Component) };
        }
        let mut zeros = vec![0u64; 8192];
        let results = unsafe { call_everything(&fmu.api, zeros.as_mut_ptr() as fmi2Component) };
        for (f, s) in results {
            assert_eq!(s, fmi2Error, "{} {f}(zeros, ...)", fmu.kind.id());
        }
    }
    // BUG (export layer, entry.rs instance() / INSTANCE_MAGIC): the magic is the same for every model and is read at
    // the offset the field has in this model's Instance<M> (default Rust layout), so a component of the other
    // hevsim FMU is read out of bounds: valgrind (valgrind.sh arguments) reports "Invalid read of size 8 ... 16 bytes
    // after a block of size 208" in hevsim_fmi2::entry::call when HevController's fmi2SetDebugLogging and
    // fmi2CancelStep get a HevPlant component. The statuses below are right only because the bytes read happen
    // not to be the magic; with layouts that put the magic at the same offset, the foreign instance would be
    // accepted and used as this model's (memory corruption). Fix: #[repr(C)], magic first, one magic per model.
    let p = instance_in(plant(), StepComplete).unwrap();
    let c = instance_in(controller(), StepComplete).unwrap();
    // Only calls that cannot corrupt the other instance if it were (wrongly) accepted.
    for (fmu, other) in [(plant(), &c), (controller(), &p)] {
        let s = unsafe { (fmu.api.set_debug_logging)(other.c, fmi2True, 0, null()) };
        assert_eq!(
            s,
            fmi2Error,
            "{}: accepted a {} component",
            fmu.kind.id(),
            other.kind().id()
        );
        let s = unsafe { (fmu.api.cancel_step)(other.c) };
        assert_eq!(s, fmi2Error);
    }
    assert_eq!(p.state(), StepComplete);
    assert_eq!(c.state(), StepComplete);
}

/// The getter and setter functions with explicit pointers: (name, call).
type Access = (
    &'static str,
    unsafe fn(&Instance, *const u32, usize, bool) -> fmi2Status,
);

/// Each getter/setter, called with `vr` (length `n`) and either a valid or a null value array.
fn accessors() -> Vec<Access> {
    unsafe fn get_real(i: &Instance, vr: *const u32, n: usize, null_values: bool) -> fmi2Status {
        let mut v = vec![0.0; n.max(1)];
        let p = if null_values {
            null_mut()
        } else {
            v.as_mut_ptr()
        };
        (i.api().get_real)(i.c, vr, n, p)
    }
    unsafe fn get_integer(i: &Instance, vr: *const u32, n: usize, nv: bool) -> fmi2Status {
        let mut v = vec![0; n.max(1)];
        let p = if nv { null_mut() } else { v.as_mut_ptr() };
        (i.api().get_integer)(i.c, vr, n, p)
    }
    unsafe fn get_boolean(i: &Instance, vr: *const u32, n: usize, nv: bool) -> fmi2Status {
        let mut v = vec![0; n.max(1)];
        let p = if nv { null_mut() } else { v.as_mut_ptr() };
        (i.api().get_boolean)(i.c, vr, n, p)
    }
    unsafe fn get_string(i: &Instance, vr: *const u32, n: usize, nv: bool) -> fmi2Status {
        let mut v = vec![null(); n.max(1)];
        let p = if nv { null_mut() } else { v.as_mut_ptr() };
        (i.api().get_string)(i.c, vr, n, p)
    }
    unsafe fn set_real(i: &Instance, vr: *const u32, n: usize, nv: bool) -> fmi2Status {
        let v = vec![0.0; n.max(1)];
        let p = if nv { null() } else { v.as_ptr() };
        (i.api().set_real)(i.c, vr, n, p)
    }
    unsafe fn set_integer(i: &Instance, vr: *const u32, n: usize, nv: bool) -> fmi2Status {
        let v = vec![1; n.max(1)];
        let p = if nv { null() } else { v.as_ptr() };
        (i.api().set_integer)(i.c, vr, n, p)
    }
    unsafe fn set_boolean(i: &Instance, vr: *const u32, n: usize, nv: bool) -> fmi2Status {
        let v = vec![0; n.max(1)];
        let p = if nv { null() } else { v.as_ptr() };
        (i.api().set_boolean)(i.c, vr, n, p)
    }
    unsafe fn set_string(i: &Instance, vr: *const u32, n: usize, nv: bool) -> fmi2Status {
        let s = CString::new("wheel").unwrap();
        let v = vec![s.as_ptr(); n.max(1)];
        let p = if nv { null() } else { v.as_ptr() };
        (i.api().set_string)(i.c, vr, n, p)
    }
    vec![
        ("fmi2GetReal", get_real),
        ("fmi2GetInteger", get_integer),
        ("fmi2GetBoolean", get_boolean),
        ("fmi2GetString", get_string),
        ("fmi2SetReal", set_real),
        ("fmi2SetInteger", set_integer),
        ("fmi2SetBoolean", set_boolean),
        ("fmi2SetString", set_string),
    ]
}

#[test]
fn null_arrays_with_n_above_zero_are_errors_and_n_zero_is_fine() {
    for fmu in both() {
        let inst = instance_in(fmu, InitializationMode).unwrap();
        let r = [0u32];
        for (name, f) in accessors() {
            for (vr, null_values) in [(null(), false), (r.as_ptr(), true), (null(), true)] {
                let out = inst.expect(fmi2Error, name, |_, _| unsafe {
                    f(&inst, vr, 1, null_values)
                });
                assert!(
                    out.msgs.iter().any(|m| m.text.contains("null")),
                    "{name}: {:?}",
                    out.msgs
                );
            }
            inst.expect(fmi2OK, name, |_, _| unsafe { f(&inst, null(), 0, true) });
            inst.expect(fmi2OK, name, |_, _| unsafe {
                f(&inst, r.as_ptr(), 0, false)
            });
        }
        assert_eq!(inst.state(), InitializationMode);
    }
}

#[test]
fn unknown_value_references_are_errors_naming_them() {
    for fmu in both() {
        let inst = instance_in(fmu, InitializationMode).unwrap();
        for bad in [999u32, 50, u32::MAX, 100_000] {
            for (name, f) in accessors() {
                let out = inst.expect(fmi2Error, name, |_, _| unsafe { f(&inst, &bad, 1, false) });
                assert!(
                    out.msgs.iter().any(|m| m.text.contains(&bad.to_string())),
                    "{name} vr {bad}: {:?}",
                    out.msgs
                );
            }
        }
        assert_eq!(inst.state(), InitializationMode);
    }
}

#[test]
fn a_setter_of_the_wrong_type_is_an_error_naming_the_variable() {
    let p = instance_in(plant(), Instantiated).unwrap();
    // cells_series is an Integer, split a String, mass a Real.
    let out = p.expect(fmi2Error, "fmi2SetReal", |_, _| {
        p.set_real(p_vr("cells_series"), 100.0)
    });
    assert!(
        out.msgs[0].text.contains("cells_series is Integer"),
        "{:?}",
        out.msgs
    );
    let out = p.expect(fmi2Error, "fmi2SetReal", |_, _| {
        p.set_real(p_vr("split"), 1.0)
    });
    assert!(
        out.msgs[0].text.contains("split is String"),
        "{:?}",
        out.msgs
    );
    let out = p.expect(fmi2Error, "fmi2SetInteger", |_, _| {
        p.set_integer(p_vr("mass"), 1000)
    });
    assert!(out.msgs[0].text.contains("mass is Real"), "{:?}", out.msgs);
    p.expect(fmi2Error, "fmi2SetString", |_, _| {
        p.set_string(p_vr("mass"), "1000")
    });
    let v = 1;
    let r = p_vr("mass");
    p.expect(fmi2Error, "fmi2SetBoolean", |a, c| unsafe {
        (a.set_boolean)(c, &r, 1, &v)
    });
}

#[test]
fn wrong_type_getters_are_errors() {
    let p = instance_in(plant(), StepComplete).unwrap();
    let out = p.expect(fmi2Error, "fmi2GetReal", |_, _| p.get_real(p_vr("gear")).0);
    assert!(
        out.msgs[0].text.contains("gear is Integer"),
        "{:?}",
        out.msgs
    );
    p.expect(fmi2Error, "fmi2GetInteger", |_, _| {
        p.get_integer(p_vr("vehicle_speed")).0
    });
    p.expect(fmi2Error, "fmi2GetString", |_, _| {
        p.get_string(p_vr("mass")).0
    });
    let c = instance_in(controller(), StepComplete).unwrap();
    c.expect(fmi2Error, "fmi2GetReal", |_, _| {
        c.get_real(c_vr("iteration")).0
    });
    c.expect(fmi2Error, "fmi2GetInteger", |_, _| {
        c.get_integer(c_vr("improving")).0
    });
    c.expect(fmi2Error, "fmi2GetBoolean", |_, _| {
        c.get_boolean(c_vr("iteration")).0
    });
}

#[test]
fn non_finite_reals_are_refused_and_change_nothing() {
    for (fmu, names) in [
        (
            plant(),
            &[
                "speed_ref",
                "em_torque_cmd",
                "mass",
                "soc_init",
                "wheel_radius",
            ][..],
        ),
        (
            controller(),
            &[
                "vehicle_speed",
                "soc",
                "fuel_rate",
                "epsilon",
                "s_dis",
                "wheel_radius",
            ][..],
        ),
    ] {
        let inst = instance_in(fmu, InitializationMode).unwrap();
        for name in names {
            let r = vr(fmu.kind, name);
            let before = inst.get_real(r);
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -f64::NAN] {
                let out = inst.expect(fmi2Error, "fmi2SetReal", |_, _| inst.set_real(r, bad));
                let m = &out.msgs[0].text;
                assert!(m.contains(name) && m.contains("not finite"), "{m}");
                assert_eq!(
                    inst.get_real(r).1.to_bits(),
                    before.1.to_bits(),
                    "{name} changed"
                );
            }
            // Atomicity: a valid value followed by an invalid one in the same call applies neither.
            let out = inst.call(|a, c| unsafe {
                (a.set_real)(c, [r, r].as_ptr(), 2, [1.0, f64::NAN].as_ptr())
            });
            assert_eq!(out.status, fmi2Error);
            assert_eq!(
                inst.get_real(r).1.to_bits(),
                before.1.to_bits(),
                "{name} changed"
            );
        }
    }
}

#[test]
fn values_outside_the_declared_range_are_refused() {
    let cases: &[(Kind, &str, f64)] = &[
        (Kind::Plant, "soc_init", 1.5),
        (Kind::Plant, "soc_init", -0.1),
        (Kind::Plant, "speed_ref", -1.0),
        (Kind::Plant, "mass", 0.0),
        (Kind::Plant, "substep", 0.0),
        (Kind::Plant, "substep", 2.0),
        (Kind::Plant, "road_grade", 0.6),
        (Kind::Plant, "transmission_efficiency", 1.01),
        (Kind::Controller, "epsilon", -1.0),
        (Kind::Controller, "epsilon", 1.5),
        (Kind::Controller, "alpha", 2.0),
        (Kind::Controller, "gamma", -0.5),
        (Kind::Controller, "eta_dis", 0.0),
        (Kind::Controller, "s_chg", -3.0),
    ];
    for &(kind, name, bad) in cases {
        let inst = instance_in(fmu(kind), Instantiated).unwrap();
        let r = vr(kind, name);
        let out = inst.expect(fmi2Error, "fmi2SetReal", |_, _| inst.set_real(r, bad));
        let m = &out.msgs[0].text;
        assert!(
            m.contains(name) && m.contains("outside"),
            "{} {name} = {bad}: {m}",
            kind.id()
        );
        // Unchanged: the start value is still there (read in initialisation mode).
        assert_eq!(inst.enter(), fmi2OK);
        let start = match kind.description().by_name(name).unwrap().start {
            hevsim_fmi2::Start::Real(x) => x,
            _ => unreachable!(),
        };
        assert_eq!(inst.get_real(r), (fmi2OK, start), "{name}");
    }
    let int_cases: &[(Kind, &str, i32)] = &[
        (Kind::Plant, "cells_series", 0),
        (Kind::Plant, "cells_series", 10_001),
        (Kind::Plant, "cells_parallel", -1),
        (Kind::Controller, "seed", -1),
        (Kind::Controller, "cells_series", i32::MIN),
    ];
    for &(kind, name, bad) in int_cases {
        let inst = instance_in(fmu(kind), Instantiated).unwrap();
        let out = inst.expect(fmi2Error, "fmi2SetInteger", |_, _| {
            inst.set_integer(vr(kind, name), bad)
        });
        assert!(out.msgs[0].text.contains("outside"), "{:?}", out.msgs);
    }
    // The bounds themselves are inside.
    let c = instance_in(controller(), Instantiated).unwrap();
    for x in [0.0, 1.0] {
        assert_eq!(c.set_real(c_vr("epsilon"), x), fmi2OK);
    }
}

#[test]
fn parameters_after_initialisation_and_outputs_are_refused() {
    for (fmu, reals, strings, outputs) in [
        (
            plant(),
            &["mass", "soc_init", "substep"][..],
            &["split"][..],
            &["vehicle_speed", "soc"][..],
        ),
        (
            controller(),
            &["epsilon", "alpha", "wheel_radius"][..],
            &["strategy", "qtable_path"][..],
            &["reward"][..],
        ),
    ] {
        let k = fmu.kind;
        let init = instance_in(fmu, InitializationMode).unwrap();
        let sc = instance_in(fmu, StepComplete).unwrap();
        for name in reals {
            let r = vr(k, name);
            let (_, v) = init.get_real(r);
            assert_eq!(init.set_real(r, v), fmi2OK, "{name} in initialization mode");
            let out = sc.expect(fmi2Error, "fmi2SetReal", |_, _| sc.set_real(r, v));
            assert!(
                out.msgs[0]
                    .text
                    .contains("cannot be set in state stepComplete"),
                "{:?}",
                out.msgs
            );
        }
        for name in strings {
            let r = vr(k, name);
            let (_, v) = init.get_string(r);
            let v = v.unwrap();
            assert_eq!(init.set_string(r, &v), fmi2OK);
            sc.expect(fmi2Error, "fmi2SetString", |_, _| sc.set_string(r, &v));
        }
        for name in outputs {
            for i in [&init, &sc] {
                let out = i.expect(fmi2Error, "fmi2SetReal", |_, _| {
                    i.set_real(vr(k, name), 0.0)
                });
                assert!(out.msgs[0].text.contains(name), "{:?}", out.msgs);
            }
        }
        assert_eq!(sc.state(), StepComplete);
        assert_eq!(sc.step(0.0, 1.0), fmi2OK, "the run goes on");
    }
}

#[test]
fn step_sizes_huge_negative_zero_and_non_finite() {
    // Plant: too many sub-steps in one step is fmi2Discard (stepFailed); the importer may retry from a saved state.
    let p = instance_in(plant(), StepComplete).unwrap();
    let out = p.expect(fmi2Discard, "fmi2DoStep", |_, _| p.step(0.0, 1e12));
    assert!(out.msgs[0].text.contains("sub-steps"), "{:?}", out.msgs);
    assert_eq!(p.state(), StepFailed);
    let mut term = 0;
    assert_eq!(
        unsafe { (p.api().get_boolean_status)(p.c, fmi2Terminated, &mut term) },
        fmi2OK
    );
    assert_eq!(
        term, fmi2True,
        "after fmi2Discard the plant asks to terminate"
    );
    assert_eq!(p.last_successful_time(), (fmi2OK, 0.0));
    p.expect(fmi2Error, "fmi2DoStep", |_, _| p.step(0.0, 1.0));
    p.expect(fmi2OK, "fmi2Terminate", |_, _| p.terminate());

    for fmu in both() {
        let i = instance_in(fmu, StepComplete).unwrap();
        assert_eq!(i.step(0.0, 1.0), fmi2OK);
        for h in [
            -1.0,
            -1e12,
            0.0,
            -0.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            -f64::MIN_POSITIVE,
        ] {
            let out = i.expect(fmi2Error, "fmi2DoStep", |_, _| i.step(1.0, h));
            assert!(
                out.msgs[0].text.contains("communicationStepSize"),
                "{:?}",
                out.msgs
            );
            assert_eq!(
                i.state(),
                StepComplete,
                "refused step h = {h} changed the state"
            );
        }
        assert_eq!(i.last_successful_time(), (fmi2OK, 1.0));
        assert_eq!(i.step(1.0, 1.0), fmi2OK, "{:?}", i.messages());
    }

    // Controller: it acts every 1 s; another positive step size is an error of the model (error state), and the
    // message says what to use.
    for h in [1e12, 0.5, 2.0, 1.0 + 1e-6] {
        let c = instance_in(controller(), StepComplete).unwrap();
        let out = c.expect(fmi2Error, "fmi2DoStep", |_, _| c.step(0.0, h));
        assert!(out.msgs[0].text.contains("every 1 s"), "{:?}", out.msgs);
        assert!(
            out.msgs[0]
                .text
                .contains("canHandleVariableCommunicationStepSize"),
            "{:?}",
            out.msgs
        );
        assert_eq!(c.state(), Error);
        assert_eq!(c.reset(), fmi2OK);
    }
}

#[test]
fn the_declared_step_size_capability_matches_the_behaviour() {
    // The controller refuses any step but 1 s: it declares a fixed step and a 1 s default experiment step, so a
    // tool that honours either steps it at 1 s, and a default stop time of 500 s, so a tool that takes stopTime / 500
    // (the FMU Compliance Checker) does too. The plant takes any positive step (sub-steps of `substep`).
    let c = &controller().xml;
    assert!(
        c.contains(r#"canHandleVariableCommunicationStepSize="false""#),
        "{c}"
    );
    assert!(
        c.contains(r#"<DefaultExperiment startTime="0" stopTime="500" stepSize="1"/>"#),
        "{c}"
    );
    let p = &plant().xml;
    assert!(
        p.contains(r#"canHandleVariableCommunicationStepSize="true""#),
        "{p}"
    );
    let i = instance_in(plant(), StepComplete).unwrap();
    for (t, h) in [(0.0, 0.5), (0.5, 2.0), (2.5, 0.3)] {
        assert_eq!(i.step(t, h), fmi2OK, "plant step {h} s: {:?}", i.messages());
    }
}

#[test]
fn communication_points_must_be_contiguous() {
    for fmu in both() {
        let i = instance_in(fmu, StepComplete).unwrap();
        for t in [5.0, -1.0, 1.0, 1e-6, f64::NAN, f64::INFINITY, 1e300] {
            let out = i.expect(fmi2Error, "fmi2DoStep", |_, _| i.step(t, 1.0));
            assert!(
                out.msgs[0].text.contains("currentCommunicationPoint"),
                "{:?}",
                out.msgs
            );
            assert_eq!(i.state(), StepComplete);
        }
        assert_eq!(i.step(0.0, 1.0), fmi2OK);
        assert_eq!(i.step(1.0, 1.0), fmi2OK);
        i.expect(fmi2Error, "fmi2DoStep", |_, _| i.step(1.0, 1.0));
        assert_eq!(i.step(2.0, 1.0), fmi2OK);
    }
}

#[test]
fn do_step_before_initialisation_and_after_terminate() {
    for fmu in both() {
        for st in [Instantiated, InitializationMode, Terminated] {
            let i = instance_in(fmu, st).unwrap();
            let out = i.expect(fmi2Error, "fmi2DoStep", |_, _| i.step(0.0, 1.0));
            assert!(
                out.msgs[0].text.contains("not allowed in state"),
                "{:?}",
                out.msgs
            );
            assert_eq!(i.state(), st);
        }
    }
}

#[test]
fn setup_experiment_times() {
    for fmu in both() {
        let i = instance_in(fmu, Instantiated).unwrap();
        for (start, stop) in [
            (f64::NAN, None),
            (f64::INFINITY, None),
            (0.0, Some(-1.0)),
            (0.0, Some(f64::NAN)),
        ] {
            i.expect(fmi2Error, "fmi2SetupExperiment", |_, _| {
                i.setup(start, stop)
            });
            assert_eq!(i.state(), Instantiated);
        }
        // A start time other than 0 and a stop time: steps past the stop time are refused.
        assert_eq!(i.setup(10.0, Some(13.0)), fmi2OK);
        assert_eq!(i.enter(), fmi2OK);
        assert_eq!(i.exit(), fmi2OK);
        assert_eq!(i.last_successful_time(), (fmi2OK, 10.0));
        i.expect(fmi2Error, "fmi2DoStep", |_, _| i.step(0.0, 1.0));
        assert_eq!(i.step(10.0, 1.0), fmi2OK);
        assert_eq!(i.step(11.0, 1.0), fmi2OK);
        let out = i.expect(fmi2Error, "fmi2DoStep", |_, _| i.step(12.0, 2.0));
        assert!(out.msgs[0].text.contains("stopTime"), "{:?}", out.msgs);
        assert_eq!(i.step(12.0, 1.0), fmi2OK);
        i.expect(fmi2Error, "fmi2DoStep", |_, _| i.step(13.0, 1.0));
        assert_eq!(i.terminate(), fmi2OK);
    }
}

#[test]
fn instantiate_refuses_bad_arguments_with_null_and_a_message() {
    for fmu in both() {
        let ok = InstantiateArgs::valid(fmu, false);
        let other_guid = if fmu.kind == Kind::Plant {
            &controller().guid
        } else {
            &plant().guid
        };
        let cases: Vec<(&str, InstantiateArgs, &str)> = vec![
            (
                "null GUID",
                InstantiateArgs {
                    guid: None,
                    ..ok.clone()
                },
                "fmuGUID is null",
            ),
            (
                "wrong GUID",
                InstantiateArgs {
                    guid: Some(CString::new("{00000000-0000-0000-0000-000000000000}").unwrap()),
                    ..ok.clone()
                },
                &fmu.guid,
            ),
            (
                "the other FMU's GUID",
                InstantiateArgs {
                    guid: Some(CString::new(other_guid.as_str()).unwrap()),
                    ..ok.clone()
                },
                "does not match",
            ),
            (
                "ModelExchange",
                InstantiateArgs {
                    fmu_type: fmi2ModelExchange,
                    ..ok.clone()
                },
                "Co-Simulation",
            ),
            (
                "fmuType 7",
                InstantiateArgs {
                    fmu_type: 7,
                    ..ok.clone()
                },
                "fmuType 7",
            ),
            (
                "fmuType -1",
                InstantiateArgs {
                    fmu_type: -1,
                    ..ok.clone()
                },
                "fmuType -1",
            ),
            (
                "null instance name",
                InstantiateArgs {
                    name: None,
                    ..ok.clone()
                },
                "instanceName",
            ),
            (
                "empty instance name",
                InstantiateArgs {
                    name: Some(CString::new("").unwrap()),
                    ..ok.clone()
                },
                "instanceName",
            ),
        ];
        for (what, args, needle) in cases {
            match Instance::with(fmu, &args) {
                Ok(_) => panic!("{} fmi2Instantiate with {what}: not NULL", fmu.kind.id()),
                Err(msgs) => assert!(
                    msgs.iter().any(|m| m.status == fmi2Error
                        && m.text.contains("fmi2Instantiate")
                        && m.text.contains(needle)),
                    "{} {what}: {msgs:?}",
                    fmu.kind.id()
                ),
            }
        }
        // Null callbacks: nothing to report to, but NULL and no crash.
        let r = Instance::with(
            fmu,
            &InstantiateArgs {
                null_callbacks: true,
                ..ok.clone()
            },
        );
        assert!(
            r.is_err(),
            "{}: null callbacks must give NULL",
            fmu.kind.id()
        );
        // A null logger inside the callbacks: no crash whatever the result; a run works if an instance is given.
        if let Ok(i) = Instance::with(
            fmu,
            &InstantiateArgs {
                null_logger: true,
                ..ok.clone()
            },
        ) {
            i.init();
            assert_eq!(i.step(0.0, 1.0), fmi2OK);
            assert_eq!(
                i.step(5.0, 1.0),
                fmi2Error,
                "refused without a logger to tell"
            );
        }
        let r = Instance::with(
            fmu,
            &InstantiateArgs {
                null_logger: true,
                guid: None,
                ..ok.clone()
            },
        );
        assert!(r.is_err());
    }
    // The plant needs its resources (component maps).
    let ok = InstantiateArgs::valid(plant(), false);
    let missing = plant().dir.join("no-such-folder");
    let cases: Vec<(&str, Option<String>, &str)> = vec![
        (
            "null resource location",
            None,
            "fmuResourceLocation is null",
        ),
        (
            "http URI",
            Some("http://example.invalid/resources".into()),
            "not a file: URI",
        ),
        ("relative path", Some("resources".into()), "not a file: URI"),
        ("missing folder", Some(file_uri(&missing)), "no-such-folder"),
    ];
    for (what, loc, needle) in cases {
        let args = InstantiateArgs {
            resource_location: loc.map(|l| CString::new(l).unwrap()),
            ..ok.clone()
        };
        match Instance::with(plant(), &args) {
            Ok(_) => panic!("HevPlant fmi2Instantiate with {what}: not NULL"),
            Err(msgs) => assert!(
                msgs.iter()
                    .any(|m| m.text.contains("fmi2Instantiate") && m.text.contains(needle)),
                "{what}: {msgs:?}"
            ),
        }
    }
    // A location that is not UTF-8 (e.g. in a Windows code page) is refused by both, with the reason.
    for fmu in both() {
        let args = InstantiateArgs {
            resource_location: Some(
                CString::new(b"file:///C:/caf\xE9/resources".to_vec()).unwrap(),
            ),
            ..InstantiateArgs::valid(fmu, false)
        };
        match Instance::with(fmu, &args) {
            Ok(_) => panic!(
                "{}: a non-UTF-8 fmuResourceLocation was accepted",
                fmu.kind.id()
            ),
            Err(msgs) => assert!(
                msgs.iter()
                    .any(|m| m.status == fmi2Error && m.text.contains("is not UTF-8")),
                "{}: {msgs:?}",
                fmu.kind.id()
            ),
        }
    }
    // The controller needs no resources unless ECMS runs: then fmi2ExitInitializationMode says why it cannot.
    let c = Instance::with(
        controller(),
        &InstantiateArgs {
            resource_location: None,
            ..InstantiateArgs::valid(controller(), false)
        },
    )
    .expect("controller without resources");
    assert_eq!(c.set_string(c_vr("strategy"), "ecms"), fmi2OK);
    assert_eq!(c.setup(0.0, None), fmi2OK);
    assert_eq!(c.enter(), fmi2OK);
    let out = c.expect(fmi2Error, "fmi2ExitInitializationMode", |_, _| c.exit());
    assert!(out.msgs[0].text.contains("maps"), "{:?}", out.msgs);
}

#[test]
fn several_instances_with_one_name_are_independent() {
    let a = Instance::new(plant(), false);
    let b = Instance::new(plant(), false);
    assert_eq!(a.set_real(p_vr("mass"), 2000.0), fmi2OK);
    a.init();
    b.init();
    assert_eq!(a.get_real(p_vr("mass")), (fmi2OK, 2000.0));
    assert_eq!(b.get_real(p_vr("mass")), (fmi2OK, 1636.0));
}

#[test]
fn set_debug_logging_categories() {
    for fmu in both() {
        let i = instance_in(fmu, Instantiated).unwrap();
        let cs = |names: &[&str]| {
            names
                .iter()
                .map(|n| CString::new(*n).unwrap())
                .collect::<Vec<_>>()
        };
        let unknown = cs(&["logNoSuchCategory"]);
        let ptrs: Vec<_> = unknown.iter().map(|c| c.as_ptr()).collect();
        let out = i.expect(fmi2Error, "fmi2SetDebugLogging", |a, c| unsafe {
            (a.set_debug_logging)(c, fmi2True, 1, ptrs.as_ptr())
        });
        let m = &out.msgs[0].text;
        assert!(
            m.contains("logNoSuchCategory") && m.contains("logEvents"),
            "{m}"
        );
        i.expect(fmi2Error, "fmi2SetDebugLogging", |a, c| unsafe {
            (a.set_debug_logging)(c, fmi2True, 2, null())
        });
        let with_null = [null()];
        i.expect(fmi2Error, "fmi2SetDebugLogging", |a, c| unsafe {
            (a.set_debug_logging)(c, fmi2True, 1, with_null.as_ptr())
        });
        for known in [
            "logEvents",
            "logStatusWarning",
            "logStatusDiscard",
            "logStatusError",
            "logStatusFatal",
            "logAll",
        ] {
            let n = cs(&[known]);
            let p = n[0].as_ptr();
            i.expect(fmi2OK, "fmi2SetDebugLogging", |a, c| unsafe {
                (a.set_debug_logging)(c, fmi2True, 1, &p)
            });
            i.expect(fmi2OK, "fmi2SetDebugLogging", |a, c| unsafe {
                (a.set_debug_logging)(c, fmi2False, 1, &p)
            });
        }

        // Events follow the switch; errors are always logged.
        let i = instance_in(fmu, Instantiated).unwrap();
        let ev = cs(&["logEvents"]);
        let evp = ev[0].as_ptr();
        assert_eq!(
            unsafe { (i.api().set_debug_logging)(i.c, fmi2False, 0, null()) },
            fmi2OK
        );
        let out = i.call(|_, _| i.reset());
        assert!(
            out.msgs.is_empty(),
            "events logged while logging is off: {:?}",
            out.msgs
        );
        i.expect(fmi2Error, "fmi2DoStep", |_, _| i.step(0.0, 1.0));
        assert_eq!(
            unsafe { (i.api().set_debug_logging)(i.c, fmi2True, 1, &evp) },
            fmi2OK
        );
        let out = i.call(|_, _| i.reset());
        assert!(
            out.msgs.iter().any(|m| m.category == "logEvents"),
            "{:?}",
            out.msgs
        );
        // Error cannot be switched off.
        let er = cs(&["logStatusError"]);
        let erp = er[0].as_ptr();
        assert_eq!(
            unsafe { (i.api().set_debug_logging)(i.c, fmi2False, 1, &erp) },
            fmi2OK
        );
        i.expect(fmi2Error, "fmi2DoStep", |_, _| i.step(0.0, 1.0));
    }
}

#[test]
fn a_refused_set_debug_logging_changes_nothing() {
    // BUG (export layer, entry.rs set_debug_logging): the categories are applied one by one, so a list with an
    // unknown category after a known one switches the known one and then returns fmi2Error. The layer's contract
    // is that a refused call changes nothing.
    for fmu in both() {
        let i = instance_in(fmu, Instantiated).unwrap();
        assert_eq!(
            unsafe { (i.api().set_debug_logging)(i.c, fmi2False, 0, null()) },
            fmi2OK
        );
        let names = [
            CString::new("logEvents").unwrap(),
            CString::new("logBogus").unwrap(),
        ];
        let ptrs: Vec<_> = names.iter().map(|c| c.as_ptr()).collect();
        i.expect(fmi2Error, "fmi2SetDebugLogging", |a, c| unsafe {
            (a.set_debug_logging)(c, fmi2True, 2, ptrs.as_ptr())
        });
        let out = i.call(|_, _| i.reset());
        assert!(
            out.msgs.is_empty(),
            "{}: the refused fmi2SetDebugLogging([logEvents, logBogus]) switched logEvents on: {:?}",
            fmu.kind.id(),
            out.msgs
        );
    }
}

#[test]
fn a_refused_multi_set_changes_nothing() {
    // BUG (export layer, entry.rs set_values; model apply in fmu-plant set_string): the layer checks type, state,
    // finiteness and range of every value first, but values the model itself rejects (split "bogus") are found
    // while applying, after the earlier values of the same call were applied.
    let p = instance_in(plant(), InitializationMode).unwrap();
    let r = p_vr("split");
    let vals = [
        CString::new("paper").unwrap(),
        CString::new("bogus").unwrap(),
    ];
    let ptrs: Vec<_> = vals.iter().map(|c| c.as_ptr()).collect();
    let out = p.expect(fmi2Error, "fmi2SetString", |a, c| unsafe {
        (a.set_string)(c, [r, r].as_ptr(), 2, ptrs.as_ptr())
    });
    assert!(out.msgs[0].text.contains("bogus"), "{:?}", out.msgs);
    assert_eq!(
        p.get_string(r),
        (fmi2OK, Some("wheel".to_string())),
        "the refused fmi2SetString([split, split], [\"paper\", \"bogus\"]) applied \"paper\""
    );
}

#[test]
fn a_refused_input_derivative_call_changes_nothing() {
    // BUG (export layer, entry.rs set_real_input_derivatives; fmu-plant set_real_input_derivative): the layer
    // checks that each reference is a Real input with a finite value and order >= 1, but the plant accepts only
    // speed_ref, order 1, and says so while applying: [speed_ref order 1 = 0.5, em_torque_cmd order 1 = 1] returns
    // fmi2Error after speed_ref's derivative was set. Seen in the serialized FMU state.
    let p = instance_in(plant(), StepComplete).unwrap();
    let (sr, em) = (p_vr("speed_ref"), p_vr("em_torque_cmd"));
    let out = p.expect(fmi2Error, "fmi2SetRealInputDerivatives", |a, c| unsafe {
        (a.set_real_input_derivatives)(
            c,
            [sr, em].as_ptr(),
            2,
            [1, 1].as_ptr(),
            [0.5, 1.0].as_ptr(),
        )
    });
    assert!(out.msgs[0].text.contains("speed_ref"), "{:?}", out.msgs);
    let (s, st) = p.get_fmu_state();
    assert_eq!(s, fmi2OK);
    let bytes = p.serialize(st).unwrap();
    p.free_fmu_state(st);
    let text = String::from_utf8_lossy(&bytes);
    assert!(
        text.contains("\"speed_ref_der\":0.0"),
        "the refused call set speed_ref's derivative: {}",
        &text[text.find("\"inputs\"").unwrap_or(0)..]
    );
    // The plain refusals, decided before anything is applied.
    for (r, o, v) in [
        (sr, 0, 1.0),
        (sr, -1, 1.0),
        (sr, 1, f64::NAN),
        (p_vr("vehicle_speed"), 1, 1.0),
        (999, 1, 1.0),
    ] {
        p.expect(fmi2Error, "fmi2SetRealInputDerivatives", |a, c| unsafe {
            (a.set_real_input_derivatives)(c, &r, 1, &o, &v)
        });
    }
    // The plant supports order 1 only.
    let out = p.expect(fmi2Error, "fmi2SetRealInputDerivatives", |a, c| unsafe {
        (a.set_real_input_derivatives)(c, &sr, 1, &2, &1.0)
    });
    assert!(out.msgs[0].text.contains("order 2"), "{:?}", out.msgs);
    for (vrp, op, vp) in [
        (null(), [1].as_ptr(), [1.0].as_ptr()),
        ([sr].as_ptr(), null(), [1.0].as_ptr()),
        ([sr].as_ptr(), [1].as_ptr(), null()),
    ] {
        p.expect(fmi2Error, "fmi2SetRealInputDerivatives", |a, c| unsafe {
            (a.set_real_input_derivatives)(c, vrp, 1, op, vp)
        });
    }
    p.expect(fmi2OK, "fmi2SetRealInputDerivatives", |a, c| unsafe {
        (a.set_real_input_derivatives)(c, null(), 0, null(), null())
    });
    let c = instance_in(controller(), StepComplete).unwrap();
    let r = c_vr("vehicle_speed");
    let out = c.expect(fmi2Error, "fmi2SetRealInputDerivatives", |a, cc| unsafe {
        (a.set_real_input_derivatives)(cc, &r, 1, &1, &1.0)
    });
    assert!(
        out.msgs[0].text.contains("canInterpolateInputs"),
        "{:?}",
        out.msgs
    );
}

#[test]
fn unsupported_derivatives_and_cancel_step_are_errors_with_a_message() {
    for fmu in both() {
        let i = instance_in(fmu, StepComplete).unwrap();
        let r = 10u32;
        let (mut out_v, dv) = (0.0, 1.0);
        let out = i.expect(fmi2Error, "fmi2GetDirectionalDerivative", |a, c| unsafe {
            (a.get_directional_derivative)(c, &r, 1, &r, 1, &dv, &mut out_v)
        });
        assert!(
            out.msgs[0].text.contains("providesDirectionalDerivative"),
            "{:?}",
            out.msgs
        );
        // Also with null arrays: still an error, not a crash.
        i.expect(fmi2Error, "fmi2GetDirectionalDerivative", |a, c| unsafe {
            (a.get_directional_derivative)(c, null(), 3, null(), 3, null(), null_mut())
        });
        let out = i.expect(fmi2Error, "fmi2GetRealOutputDerivatives", |a, c| unsafe {
            (a.get_real_output_derivatives)(c, &r, 1, &1, &mut out_v)
        });
        assert!(
            out.msgs[0].text.contains("maxOutputDerivativeOrder"),
            "{:?}",
            out.msgs
        );
        i.expect(fmi2Error, "fmi2GetRealOutputDerivatives", |a, c| unsafe {
            (a.get_real_output_derivatives)(c, null(), 2, null(), null_mut())
        });
        let out = i.expect(fmi2Error, "fmi2CancelStep", |a, c| unsafe {
            (a.cancel_step)(c)
        });
        assert!(
            out.msgs[0].text.contains("no step is in progress"),
            "{:?}",
            out.msgs
        );
        assert_eq!(i.state(), StepComplete);
    }
}

#[test]
fn status_functions() {
    for fmu in both() {
        let i = instance_in(fmu, StepComplete).unwrap();
        for t in 0..3 {
            assert_eq!(i.step(t as f64, 1.0), fmi2OK);
        }
        assert_eq!(i.last_successful_time(), (fmi2OK, 3.0));
        let mut b = -1;
        assert_eq!(
            unsafe { (i.api().get_boolean_status)(i.c, fmi2Terminated, &mut b) },
            fmi2OK
        );
        assert_eq!(b, fmi2False);
        // Null value pointers.
        unsafe {
            i.expect(fmi2Error, "fmi2GetStatus", |a, c| {
                (a.get_status)(c, fmi2DoStepStatus, null_mut())
            });
            i.expect(fmi2Error, "fmi2GetRealStatus", |a, c| {
                (a.get_real_status)(c, fmi2LastSuccessfulTime, null_mut())
            });
            i.expect(fmi2Error, "fmi2GetIntegerStatus", |a, c| {
                (a.get_integer_status)(c, 0, null_mut())
            });
            i.expect(fmi2Error, "fmi2GetBooleanStatus", |a, c| {
                (a.get_boolean_status)(c, fmi2Terminated, null_mut())
            });
            i.expect(fmi2Error, "fmi2GetStringStatus", |a, c| {
                (a.get_string_status)(c, fmi2PendingStatus, null_mut())
            });
        }
        // Kinds without information (and out-of-range kinds): fmi2Discard, logged (logging is on).
        for kind in [fmi2DoStepStatus, fmi2PendingStatus, fmi2Terminated, 99, -1] {
            let (mut s, mut x, mut n, mut str_) = (-1, 0.0, 0, null());
            unsafe {
                i.expect(fmi2Discard, "fmi2GetStatus", |a, c| {
                    (a.get_status)(c, kind, &mut s)
                });
                i.expect(fmi2Discard, "fmi2GetRealStatus", |a, c| {
                    (a.get_real_status)(c, kind, &mut x)
                });
                i.expect(fmi2Discard, "fmi2GetIntegerStatus", |a, c| {
                    (a.get_integer_status)(c, kind, &mut n)
                });
                i.expect(fmi2Discard, "fmi2GetStringStatus", |a, c| {
                    (a.get_string_status)(c, kind, &mut str_)
                });
            }
        }
        for kind in [
            fmi2DoStepStatus,
            fmi2PendingStatus,
            fmi2LastSuccessfulTime,
            99,
        ] {
            let mut n = 0;
            i.expect(fmi2Discard, "fmi2GetBooleanStatus", |a, c| unsafe {
                (a.get_boolean_status)(c, kind, &mut n)
            });
        }
        assert_eq!(i.state(), StepComplete);
    }
}

#[test]
fn with_logging_off_errors_are_still_logged_and_discards_are_not() {
    let p = Instance::new(plant(), false);
    p.init();
    let out = p.call(|_, _| p.step(0.0, 1e12));
    assert_eq!(out.status, fmi2Discard);
    assert!(
        out.msgs.is_empty(),
        "loggingOn = false: fmi2Discard must not be shown: {:?}",
        out.msgs
    );
    p.expect(fmi2Error, "fmi2DoStep", |_, _| p.step(0.0, 1.0));
    let c = Instance::new(controller(), false);
    c.expect(fmi2Error, "fmi2DoStep", |_, _| c.step(0.0, 1.0));
    c.expect(fmi2Error, "fmi2SetReal", |_, _| {
        c.set_real(c_vr("epsilon"), 7.0)
    });
}

#[test]
fn messages_pass_percent_signs_doubled() {
    // The message is the printf format: a '%' in it must arrive as "%%" so a printf-style logger prints it.
    let p = instance_in(plant(), Instantiated).unwrap();
    let out = p.expect(fmi2Error, "fmi2SetString", |_, _| {
        p.set_string(p_vr("split"), "100%s%n")
    });
    assert!(out.msgs[0].text.contains("100%%s%%n"), "{:?}", out.msgs);
    assert!(
        !out.msgs[0].text.replace("%%", "").contains('%'),
        "{:?}",
        out.msgs
    );
}

#[test]
fn strings_stay_valid_for_the_whole_call_and_other_strings_are_refused() {
    let c = instance_in(controller(), InitializationMode).unwrap();
    let vrs: Vec<u32> = vrs_of(Kind::Controller, VarType::String);
    let mut out = vec![null(); vrs.len()];
    assert_eq!(
        unsafe { (c.api().get_string)(c.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) },
        fmi2OK
    );
    let got: Vec<String> = out
        .iter()
        .map(|&p| {
            unsafe { std::ffi::CStr::from_ptr(p) }
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    assert!(
        got.contains(&"qlearning".to_string()) && got.contains(&"wheel".to_string()),
        "{got:?}"
    );
    // A string that is not UTF-8 is refused.
    let bad = [0xffu8, 0xfe, 0];
    let p = bad.as_ptr() as fmi2String;
    let r = c_vr("qtable_path");
    c.expect(fmi2Error, "fmi2SetString", |a, cc| unsafe {
        (a.set_string)(cc, &r, 1, &p)
    });
    let nul: fmi2String = null();
    c.expect(fmi2Error, "fmi2SetString", |a, cc| unsafe {
        (a.set_string)(cc, &r, 1, &nul)
    });
    assert_eq!(c.get_string(r), (fmi2OK, Some(String::new())));
}

#[test]
fn exit_initialisation_with_inconsistent_parameters_reports_them() {
    // Each parameter inside its declared range, the combination invalid: fmi2ExitInitializationMode names it.
    let p = instance_in(plant(), InitializationMode).unwrap();
    assert_eq!(p.set_real(p_vr("soc_min"), 0.95), fmi2OK);
    let out = p.expect(fmi2Error, "fmi2ExitInitializationMode", |_, _| p.exit());
    assert!(out.msgs[0].text.contains("soc"), "{:?}", out.msgs);
    assert_eq!(p.state(), Error);
    let c = instance_in(controller(), InitializationMode).unwrap();
    assert_eq!(c.set_string(c_vr("strategy"), "bogus"), fmi2OK);
    let out = c.expect(fmi2Error, "fmi2ExitInitializationMode", |_, _| c.exit());
    assert!(out.msgs[0].text.contains("bogus"), "{:?}", out.msgs);
    // A Q-table path in a folder that does not exist.
    let c = instance_in(controller(), InitializationMode).unwrap();
    assert_eq!(
        c.set_string(c_vr("qtable_path"), "/nonexistent-dir/q.json"),
        fmi2OK
    );
    let out = c.expect(fmi2Error, "fmi2ExitInitializationMode", |_, _| c.exit());
    assert!(
        out.msgs[0].text.contains("nonexistent-dir"),
        "{:?}",
        out.msgs
    );
}

#[test]
fn extreme_values_inside_the_declared_ranges_never_panic() {
    // Every Real input and parameter of both FMUs at finite extremes that its declared [min, max] admits: the set
    // may be accepted or refused, fmi2ExitInitializationMode may refuse the parameters, but nothing may panic
    // (the layer reports a panic as "internal error" and moves to the error state).
    // BUG (powertrain, found by fuzz_calls): HevPlant fmi2SetReal(em_reduction_ratio = 1.7976931348623157e308) in
    // instantiated state panics in the rebuild of the plant (Plant::new -> Plant::update_outputs ->
    // Powertrain::evaluate -> ElectricMachine::limit: f64::clamp with NaN bounds, "min > max, or either was NaN";
    // em_reduction_ratio / wheel_radius overflows to inf and inf * 0 m/s is NaN), so a setter returns fmi2Error
    // and leaves the instance in the error state; PlantParams::validate accepts the value (positive and finite).
    // HevController with strategy = ecms and the same em_reduction_ratio panics the same way in fmi2DoStep.
    let extremes = [
        f64::MAX,
        -f64::MAX,
        1e300,
        -1e300,
        1e30,
        f64::MIN_POSITIVE,
        5e-324,
        -5e-324,
    ];
    let mut problems = Vec::new();
    for fmu in both() {
        let k = fmu.kind;
        // The controller's powertrain constants only matter to ECMS.
        let strategies: &[&str] = if k == Kind::Controller {
            &["qlearning", "ecms"]
        } else {
            &[""]
        };
        for &strategy in strategies {
            for v in k.description().variables {
                let settable = matches!(
                    v.causality,
                    hevsim_fmi2::Causality::Input | hevsim_fmi2::Causality::Parameter
                );
                if !settable || !matches!(v.ty, VarType::Real | VarType::Integer) {
                    continue;
                }
                let values: Vec<f64> = if v.ty == VarType::Real {
                    extremes.to_vec()
                } else {
                    vec![
                        v.min.unwrap_or(i32::MIN as f64),
                        v.max.unwrap_or(i32::MAX as f64),
                        i32::MAX as f64,
                    ]
                };
                for x in values {
                    if v.min.is_some_and(|lo| x < lo) || v.max.is_some_and(|hi| x > hi) {
                        continue;
                    }
                    let what = format!("{} {} = {x:e} (strategy {strategy:?})", k.id(), v.name);
                    let i = Instance::new(fmu, true);
                    if !strategy.is_empty() {
                        assert_eq!(i.set_string(c_vr("strategy"), strategy), fmi2OK);
                    }
                    let mut check = |func: &str, out: Outcome| -> fmi2Status {
                        for p in i.problems(None, func, &out) {
                            problems.push(format!("{what}: {p}"));
                        }
                        out.status
                    };
                    let s = if v.ty == VarType::Real {
                        check("fmi2SetReal", i.call(|_, _| i.set_real(v.vr, x)))
                    } else {
                        check(
                            "fmi2SetInteger",
                            i.call(|_, _| i.set_integer(v.vr, x as i32)),
                        )
                    };
                    if s != fmi2OK {
                        if i.state() != Instantiated {
                            problems.push(format!(
                                "{what}: a refused setter changed the state to {:?}",
                                i.state()
                            ));
                        }
                        continue;
                    }
                    assert_eq!(i.setup(0.0, None), fmi2OK, "{what}");
                    assert_eq!(i.enter(), fmi2OK, "{what}");
                    if check("fmi2ExitInitializationMode", i.call(|_, _| i.exit())) != fmi2OK {
                        continue;
                    }
                    for t in 0..3 {
                        if k == Kind::Plant {
                            let sr = p_vr("speed_ref");
                            let cmd = p_vr("em_torque_cmd");
                            let _ = i.set_reals(&[sr, cmd], &[10.0 * t as f64, 50.0]);
                        }
                        if check("fmi2DoStep", i.call(|_, _| i.step(t as f64, 1.0))) != fmi2OK {
                            break;
                        }
                    }
                }
            }
        }
    }
    assert!(
        problems.is_empty(),
        "{} problems:\n{}",
        problems.len(),
        problems.join("\n")
    );
}
