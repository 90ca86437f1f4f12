//! The FMI 2.0 Co-Simulation state machine (standard section 4.2.4), table-driven: every function is called with
//! valid arguments in every reachable state of both FMUs. Where the standard allows the call, the expected status
//! is what the function does (fmi2OK, or the documented refusal of an unsupported feature); where it does not, the
//! call must be refused with fmi2Error. Every non-OK status must come with a message naming the function, under the
//! category of its status; a refused call must leave the state unchanged, and an accepted one must make the
//! transition the standard prescribes.
//!
//! Also here: fmi2FreeInstance in every state, getters after fmi2Terminate, and fmi2Reset from every state followed
//! by a full run that must equal a fresh instance's bit for bit.

use hevsim_conformance::*;
use hevsim_powertrain::cycle::DriveCycle;
use std::ffi::CString;
use std::sync::OnceLock;
use St::*;

/// States in which the standard allows each group of functions (FMI 2.0.4, section 4.2.4, state table; the
/// stepInProgress and stepCanceled states cannot be reached because fmi2DoStep is synchronous).
const EVERY: &[St] = &[
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
];
const GETTERS: &[St] = &[
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
];
const SETTERS: &[St] = &[Instantiated, InitializationMode, StepComplete];
const STATUS: &[St] = &[StepComplete, StepFailed, Terminated];
/// fmi2GetRealOutputDerivatives: not in initialization mode (unlike the other getters).
const OUTPUT_DERIVATIVES: &[St] = &[StepComplete, StepFailed, Terminated, Error];
/// A fixed parameter: settable before and during initialisation only (the state table's notes 1, 3 and 6).
const PARAMETER: &[St] = &[Instantiated, InitializationMode];

type Run = fn(&Instance) -> fmi2Status;

struct Row {
    /// The function under test (its name must appear in the message of a non-OK status).
    func: &'static str,
    /// What the row calls, for failure reports.
    what: &'static str,
    allowed: &'static [St],
    /// The status where allowed.
    when_allowed: fn(Kind, St) -> fmi2Status,
    /// The state after an fmi2OK (None: unchanged).
    next: Option<St>,
    run: Run,
}

fn ok(_: Kind, _: St) -> fmi2Status {
    fmi2OK
}
fn error(_: Kind, _: St) -> fmi2Status {
    fmi2Error
}
fn discard(_: Kind, _: St) -> fmi2Status {
    fmi2Discard
}
/// Supported by the plant only (FMU state, input derivatives).
fn plant_only(k: Kind, _: St) -> fmi2Status {
    match k {
        Kind::Plant => fmi2OK,
        Kind::Controller => fmi2Error,
    }
}

fn real_var(k: Kind) -> u32 {
    match k {
        Kind::Plant => vr(k, "vehicle_speed"),
        Kind::Controller => vr(k, "em_torque_cmd"),
    }
}
fn real_input(k: Kind) -> u32 {
    match k {
        Kind::Plant => vr(k, "speed_ref"),
        Kind::Controller => vr(k, "vehicle_speed"),
    }
}
fn integer_var(k: Kind) -> u32 {
    match k {
        Kind::Plant => vr(k, "gear"),
        Kind::Controller => vr(k, "iteration"),
    }
}
/// (Integer parameter, a valid value for it).
fn integer_param(k: Kind) -> (u32, i32) {
    match k {
        Kind::Plant => (vr(k, "cells_series"), 250),
        Kind::Controller => (vr(k, "seed"), 7),
    }
}
fn string_param(k: Kind) -> (u32, &'static str) {
    match k {
        Kind::Plant => (vr(k, "split"), "wheel"),
        Kind::Controller => (vr(k, "strategy"), "qlearning"),
    }
}

/// Bytes of a plant FMU state serialized in stepComplete at t = 0 by another instance.
fn plant_state_bytes() -> &'static [u8] {
    static B: OnceLock<Vec<u8>> = OnceLock::new();
    B.get_or_init(|| {
        let p = Instance::new(plant(), false);
        p.init();
        let (s, st) = p.get_fmu_state();
        assert_eq!(s, fmi2OK);
        let b = p.serialize(st).expect("serialize");
        assert_eq!(p.free_fmu_state(st), fmi2OK);
        b
    })
}

fn rows() -> Vec<Row> {
    vec![
        Row {
            func: "fmi2SetDebugLogging",
            what: "logAll on",
            allowed: EVERY,
            when_allowed: ok,
            next: None,
            run: |i| {
                let cat = CString::new("logAll").unwrap();
                let p = cat.as_ptr();
                unsafe { (i.api().set_debug_logging)(i.c, fmi2True, 1, &p) }
            },
        },
        Row {
            func: "fmi2SetDebugLogging",
            what: "all categories (nCategories = 0)",
            allowed: EVERY,
            when_allowed: ok,
            next: None,
            run: |i| unsafe { (i.api().set_debug_logging)(i.c, fmi2True, 0, std::ptr::null()) },
        },
        Row {
            func: "fmi2SetupExperiment",
            what: "start 0, no stop time",
            allowed: &[Instantiated],
            when_allowed: ok,
            next: None,
            run: |i| i.setup(0.0, None),
        },
        Row {
            func: "fmi2EnterInitializationMode",
            what: "",
            allowed: &[Instantiated],
            when_allowed: ok,
            next: Some(InitializationMode),
            run: |i| i.enter(),
        },
        Row {
            func: "fmi2ExitInitializationMode",
            what: "",
            allowed: &[InitializationMode],
            when_allowed: ok,
            next: Some(StepComplete),
            run: |i| i.exit(),
        },
        Row {
            func: "fmi2Terminate",
            what: "",
            allowed: &[StepComplete, StepFailed],
            when_allowed: ok,
            next: Some(Terminated),
            run: |i| i.terminate(),
        },
        Row {
            func: "fmi2Reset",
            what: "",
            allowed: EVERY,
            when_allowed: ok,
            next: Some(Instantiated),
            run: |i| i.reset(),
        },
        Row {
            func: "fmi2GetReal",
            what: "one output",
            allowed: GETTERS,
            when_allowed: ok,
            next: None,
            run: |i| i.get_real(real_var(i.kind())).0,
        },
        Row {
            func: "fmi2GetReal",
            what: "nvr = 0",
            allowed: GETTERS,
            when_allowed: ok,
            next: None,
            run: |i| unsafe { (i.api().get_real)(i.c, std::ptr::null(), 0, std::ptr::null_mut()) },
        },
        Row {
            func: "fmi2GetInteger",
            what: "one output",
            allowed: GETTERS,
            when_allowed: ok,
            next: None,
            run: |i| i.get_integer(integer_var(i.kind())).0,
        },
        Row {
            func: "fmi2GetBoolean",
            what: "nvr = 0",
            allowed: GETTERS,
            when_allowed: ok,
            next: None,
            run: |i| unsafe {
                (i.api().get_boolean)(i.c, std::ptr::null(), 0, std::ptr::null_mut())
            },
        },
        Row {
            func: "fmi2GetString",
            what: "one parameter",
            allowed: GETTERS,
            when_allowed: ok,
            next: None,
            run: |i| i.get_string(string_param(i.kind()).0).0,
        },
        Row {
            func: "fmi2SetReal",
            what: "one input",
            allowed: SETTERS,
            when_allowed: ok,
            next: None,
            run: |i| i.set_real(real_input(i.kind()), 0.0),
        },
        Row {
            func: "fmi2SetReal",
            what: "nvr = 0",
            allowed: SETTERS,
            when_allowed: ok,
            next: None,
            run: |i| unsafe { (i.api().set_real)(i.c, std::ptr::null(), 0, std::ptr::null()) },
        },
        Row {
            func: "fmi2SetInteger",
            what: "a fixed parameter",
            allowed: PARAMETER,
            when_allowed: ok,
            next: None,
            run: |i| {
                let (r, v) = integer_param(i.kind());
                i.set_integer(r, v)
            },
        },
        Row {
            func: "fmi2SetInteger",
            what: "nvr = 0",
            allowed: SETTERS,
            when_allowed: ok,
            next: None,
            run: |i| unsafe { (i.api().set_integer)(i.c, std::ptr::null(), 0, std::ptr::null()) },
        },
        Row {
            func: "fmi2SetBoolean",
            what: "nvr = 0",
            allowed: SETTERS,
            when_allowed: ok,
            next: None,
            run: |i| unsafe { (i.api().set_boolean)(i.c, std::ptr::null(), 0, std::ptr::null()) },
        },
        Row {
            func: "fmi2SetString",
            what: "a fixed parameter",
            allowed: PARAMETER,
            when_allowed: ok,
            next: None,
            run: |i| {
                let (r, v) = string_param(i.kind());
                i.set_string(r, v)
            },
        },
        Row {
            func: "fmi2SetString",
            what: "nvr = 0",
            allowed: SETTERS,
            when_allowed: ok,
            next: None,
            run: |i| unsafe { (i.api().set_string)(i.c, std::ptr::null(), 0, std::ptr::null()) },
        },
        Row {
            func: "fmi2GetFMUstate",
            what: "then free it",
            allowed: EVERY,
            when_allowed: plant_only,
            next: None,
            run: |i| {
                let (s, st) = i.get_fmu_state();
                if !st.is_null() {
                    assert_eq!(i.free_fmu_state(st), fmi2OK);
                }
                s
            },
        },
        Row {
            // BUG (fmu-plant restore_state): in the error state reached through a failed
            // fmi2ExitInitializationMode, the state fmi2GetFMUstate just returned cannot be restored (fmi2Error:
            // the plant rebuilds itself from the saved, inconsistent parameters). See fmu_state.rs.
            func: "fmi2SetFMUstate",
            what: "a state of this instance taken just before (controller: null)",
            allowed: EVERY,
            when_allowed: plant_only,
            next: None,
            run: |i| {
                let (_, st) = i.get_fmu_state();
                let s = unsafe { (i.api().set_fmu_state)(i.c, st) };
                if !st.is_null() {
                    assert_eq!(i.free_fmu_state(st), fmi2OK);
                }
                s
            },
        },
        Row {
            func: "fmi2FreeFMUstate",
            what: "a state of this instance (controller: a pointer it did not make)",
            allowed: EVERY,
            when_allowed: plant_only,
            next: None,
            run: |i| {
                let (_, st) = i.get_fmu_state();
                if st.is_null() {
                    let mut g = garbage(1);
                    i.free_fmu_state(g.as_mut_ptr() as fmi2FMUstate)
                } else {
                    i.free_fmu_state(st)
                }
            },
        },
        Row {
            func: "fmi2SerializedFMUstateSize",
            what: "of a state of this instance (controller: null)",
            allowed: EVERY,
            when_allowed: plant_only,
            next: None,
            run: |i| {
                let (_, st) = i.get_fmu_state();
                let mut n = 0usize;
                let s = unsafe { (i.api().serialized_fmu_state_size)(i.c, st, &mut n) };
                if !st.is_null() {
                    assert_eq!(i.free_fmu_state(st), fmi2OK);
                }
                s
            },
        },
        Row {
            func: "fmi2SerializeFMUstate",
            what: "a state of this instance into a 1 MiB buffer (controller: null)",
            allowed: EVERY,
            when_allowed: plant_only,
            next: None,
            run: |i| {
                let (_, st) = i.get_fmu_state();
                let mut buf = vec![0u8; 1 << 20];
                let s = unsafe {
                    (i.api().serialize_fmu_state)(
                        i.c,
                        st,
                        buf.as_mut_ptr() as *mut fmi2Byte,
                        buf.len(),
                    )
                };
                if !st.is_null() {
                    assert_eq!(i.free_fmu_state(st), fmi2OK);
                }
                s
            },
        },
        Row {
            func: "fmi2DeSerializeFMUstate",
            what: "bytes of a plant state (controller: another FMU's GUID)",
            allowed: EVERY,
            when_allowed: plant_only,
            next: None,
            run: |i| {
                let (s, st) = i.deserialize(plant_state_bytes());
                if !st.is_null() {
                    assert_eq!(i.free_fmu_state(st), fmi2OK);
                }
                s
            },
        },
        Row {
            func: "fmi2GetDirectionalDerivative",
            what: "one output w.r.t. one input (providesDirectionalDerivative = false)",
            allowed: GETTERS,
            when_allowed: error,
            next: None,
            run: |i| {
                let (u, z) = (real_var(i.kind()), real_input(i.kind()));
                let (dv, mut out) = (1.0, 0.0);
                unsafe { (i.api().get_directional_derivative)(i.c, &u, 1, &z, 1, &dv, &mut out) }
            },
        },
        Row {
            func: "fmi2SetRealInputDerivatives",
            what: "first derivative of an input (controller: canInterpolateInputs = false)",
            allowed: SETTERS,
            when_allowed: plant_only,
            next: None,
            run: |i| {
                let (r, o, v) = (real_input(i.kind()), 1, 0.5);
                unsafe { (i.api().set_real_input_derivatives)(i.c, &r, 1, &o, &v) }
            },
        },
        Row {
            func: "fmi2GetRealOutputDerivatives",
            what: "first derivative of an output (maxOutputDerivativeOrder = 0)",
            allowed: OUTPUT_DERIVATIVES,
            when_allowed: error,
            next: None,
            run: |i| {
                let (r, o, mut v) = (real_var(i.kind()), 1, 0.0);
                unsafe { (i.api().get_real_output_derivatives)(i.c, &r, 1, &o, &mut v) }
            },
        },
        Row {
            // BUG (export layer, entry.rs get_real_output_derivatives): allowed in GETTABLE, which includes
            // initializationMode; the standard's state table does not allow fmi2GetRealOutputDerivatives there,
            // so nvr = 0 in initializationMode returns fmi2OK instead of fmi2Error.
            func: "fmi2GetRealOutputDerivatives",
            what: "nvr = 0",
            allowed: OUTPUT_DERIVATIVES,
            when_allowed: ok,
            next: None,
            run: |i| unsafe {
                (i.api().get_real_output_derivatives)(
                    i.c,
                    std::ptr::null(),
                    0,
                    std::ptr::null(),
                    std::ptr::null_mut(),
                )
            },
        },
        Row {
            func: "fmi2DoStep",
            what: "t = 0, h = 1",
            allowed: &[StepComplete],
            when_allowed: ok,
            next: Some(StepComplete),
            run: |i| i.step(0.0, 1.0),
        },
        Row {
            func: "fmi2CancelStep",
            what: "(no step is ever in progress)",
            allowed: &[],
            when_allowed: error,
            next: None,
            run: |i| unsafe { (i.api().cancel_step)(i.c) },
        },
        Row {
            func: "fmi2GetStatus",
            what: "fmi2DoStepStatus (no asynchronous step: no information)",
            allowed: STATUS,
            when_allowed: discard,
            next: None,
            run: |i| {
                let mut v = -1;
                unsafe { (i.api().get_status)(i.c, fmi2DoStepStatus, &mut v) }
            },
        },
        Row {
            func: "fmi2GetRealStatus",
            what: "fmi2LastSuccessfulTime",
            allowed: STATUS,
            when_allowed: ok,
            next: None,
            run: |i| i.last_successful_time().0,
        },
        Row {
            func: "fmi2GetIntegerStatus",
            what: "fmi2DoStepStatus (no integer status exists)",
            allowed: STATUS,
            when_allowed: discard,
            next: None,
            run: |i| {
                let mut v = -1;
                unsafe { (i.api().get_integer_status)(i.c, fmi2DoStepStatus, &mut v) }
            },
        },
        Row {
            func: "fmi2GetBooleanStatus",
            what: "fmi2Terminated",
            allowed: STATUS,
            when_allowed: ok,
            next: None,
            run: |i| {
                let mut v = -1;
                unsafe { (i.api().get_boolean_status)(i.c, fmi2Terminated, &mut v) }
            },
        },
        Row {
            func: "fmi2GetStringStatus",
            what: "fmi2PendingStatus (never pending)",
            allowed: STATUS,
            when_allowed: discard,
            next: None,
            run: |i| {
                let mut v: fmi2String = std::ptr::null();
                unsafe { (i.api().get_string_status)(i.c, fmi2PendingStatus, &mut v) }
            },
        },
    ]
}

#[test]
fn every_function_in_every_state() {
    let rows = rows();
    let mut problems = Vec::new();
    let mut checked = 0;
    for fmu in both() {
        for row in &rows {
            for &st in EVERY {
                let Some(inst) = instance_in(fmu, st) else {
                    continue;
                };
                let allowed = row.allowed.contains(&st);
                let expected = if allowed {
                    (row.when_allowed)(fmu.kind, st)
                } else {
                    fmi2Error
                };
                let out = inst.call(|_, _| (row.run)(&inst));
                let context = format!("[in {st:?}: {} {}]", row.func, row.what);
                for p in inst.problems(Some(expected), row.func, &out) {
                    problems.push(format!("{context} {p}"));
                }
                let after = if out.status == fmi2OK {
                    row.next.unwrap_or(st)
                } else {
                    st
                };
                let now = inst.state();
                if now != after && out.status == expected {
                    problems.push(format!(
                        "{context} {}: state {now:?} after the call, expected {after:?}",
                        fmu.kind.id()
                    ));
                }
                checked += 1;
            }
        }
    }
    assert!(checked > 300, "only {checked} calls checked");
    assert!(
        problems.is_empty(),
        "{} of {checked} state-machine checks failed:\n{}",
        problems.len(),
        problems.join("\n")
    );
}

#[test]
fn version_and_platform_need_no_instance() {
    for fmu in both() {
        let v = unsafe { std::ffi::CStr::from_ptr((fmu.api.get_version)()) };
        assert_eq!(v.to_str().unwrap(), "2.0");
        let p = unsafe { std::ffi::CStr::from_ptr((fmu.api.get_types_platform)()) };
        assert_eq!(p.to_str().unwrap(), "default");
    }
}

#[test]
fn free_instance_in_every_state() {
    for fmu in both() {
        for &st in EVERY {
            if let Some(inst) = instance_in(fmu, st) {
                drop(inst); // fmi2FreeInstance
            }
        }
        // And with an FMU state still allocated: freeing the instance must not need it freed first.
        let p = instance_in(fmu, StepComplete).unwrap();
        let (_s, _st) = p.get_fmu_state();
        drop(p);
    }
}

#[test]
fn refused_calls_change_nothing_and_the_run_goes_on() {
    // An importer that makes a wrong call and corrects it must get the run it would have had without the wrong
    // call: refused calls before and during the run, then the same run as a clean instance.
    let reference = |t: f64| (10.0 + 5.0 * (t / 20.0).sin(), 0.25 * (t / 20.0).cos());
    let clean = pair(false);
    let a = closed_loop(&clean.0, &clean.1, 60, reference);

    let (p, c) = (
        Instance::new(plant(), false),
        Instance::new(controller(), false),
    );
    for i in [&p, &c] {
        // Refused before initialisation.
        assert_eq!(i.step(0.0, 1.0), fmi2Error);
        assert_eq!(i.terminate(), fmi2Error);
        assert_eq!(i.exit(), fmi2Error);
        assert_eq!(i.get_real(real_var(i.kind())).0, fmi2Error);
        i.init();
        // Refused after initialisation.
        assert_eq!(i.setup(0.0, None), fmi2Error);
        assert_eq!(i.enter(), fmi2Error);
        assert_eq!(i.exit(), fmi2Error);
        assert_eq!(i.step(5.0, 1.0), fmi2Error);
        assert_eq!(i.step(0.0, -1.0), fmi2Error);
        assert_eq!(i.step(0.0, f64::NAN), fmi2Error);
        assert_eq!(i.set_real(real_input(i.kind()), f64::NAN), fmi2Error);
        let (r, v) = integer_param(i.kind());
        assert_eq!(i.set_integer(r, v), fmi2Error);
        assert_eq!(i.state(), StepComplete);
    }
    let b = closed_loop(&p, &c, 60, reference);
    assert_eq!(a, b, "refused calls changed the run");
}

/// A plant and a controller (logging off), both initialised at t = 0.
fn pair(learning_off: bool) -> (Instance, Instance) {
    let p = Instance::new(plant(), false);
    let c = Instance::new(controller(), false);
    if learning_off {
        assert_eq!(
            c.set_string(vr(Kind::Controller, "learning"), "off"),
            fmi2OK
        );
    }
    p.init();
    c.init();
    (p, c)
}

fn udds() -> impl Fn(f64) -> (f64, f64) {
    let cycle = DriveCycle::builtin("udds").unwrap();
    move |t| (cycle.speed_at(t), cycle.slope_at(t))
}

#[test]
fn getters_work_after_terminate() {
    let (p, c) = pair(false);
    closed_loop(&p, &c, 120, udds());
    let p_real = vrs_of(Kind::Plant, hevsim_fmi2::VarType::Real);
    let c_real = vrs_of(Kind::Controller, hevsim_fmi2::VarType::Real);
    let before_p = p.reals(&p_real);
    assert_eq!(p.terminate(), fmi2OK);
    assert_eq!(c.terminate(), fmi2OK);
    assert_eq!(p.state(), Terminated);
    let after_p = p.reals(&p_real);
    assert_eq!(
        before_p.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        after_p.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        "plant outputs changed at fmi2Terminate"
    );
    c.reals(&c_real);
    for ty in [hevsim_fmi2::VarType::Integer, hevsim_fmi2::VarType::Boolean] {
        for (i, k) in [(&p, Kind::Plant), (&c, Kind::Controller)] {
            for r in vrs_of(k, ty) {
                let s = if ty == hevsim_fmi2::VarType::Integer {
                    i.get_integer(r).0
                } else {
                    i.get_boolean(r).0
                };
                assert_eq!(s, fmi2OK, "{} vr {r}: {:?}", k.id(), i.messages());
            }
        }
    }
    for (i, k) in [(&p, Kind::Plant), (&c, Kind::Controller)] {
        for r in vrs_of(k, hevsim_fmi2::VarType::String) {
            let (s, v) = i.get_string(r);
            assert_eq!(s, fmi2OK);
            assert!(v.is_some());
        }
    }
    // The run protocol's after-terminate outputs of the controller.
    let (s, it) = c.get_integer(vr(Kind::Controller, "iteration"));
    assert_eq!(s, fmi2OK);
    assert!(it >= 0);
    assert_eq!(c.get_boolean(vr(Kind::Controller, "q_updated")).0, fmi2OK);
    assert_eq!(
        c.get_boolean(vr(Kind::Controller, "next_run_greedy")).0,
        fmi2OK
    );
    assert_eq!(p.last_successful_time(), (fmi2OK, 120.0));
}

#[test]
fn reset_from_every_state_then_reuse_equals_a_fresh_instance() {
    const SECONDS: usize = 300;
    let reference = udds();
    let fresh = pair(false);
    let want = closed_loop(&fresh.0, &fresh.1, SECONDS, &reference);
    assert_eq!(fresh.0.terminate(), fmi2OK);
    assert_eq!(fresh.1.terminate(), fmi2OK);

    // After a complete run with non-default parameters: reset restores the start values.
    let (p, c) = (
        Instance::new(plant(), false),
        Instance::new(controller(), false),
    );
    assert_eq!(p.set_real(vr(Kind::Plant, "mass"), 2000.0), fmi2OK);
    assert_eq!(c.set_integer(vr(Kind::Controller, "seed"), 99), fmi2OK);
    p.init();
    c.init();
    closed_loop(&p, &c, 50, &reference);
    assert_eq!(p.terminate(), fmi2OK);
    assert_eq!(c.terminate(), fmi2OK);
    for i in [&p, &c] {
        assert_eq!(i.reset(), fmi2OK, "{:?}", i.messages());
        assert_eq!(i.state(), Instantiated);
        i.init();
    }
    assert_eq!(
        closed_loop(&p, &c, SECONDS, &reference),
        want,
        "run after terminate + reset differs from a fresh instance"
    );

    for &st in EVERY {
        let p = instance_in(plant(), st).unwrap();
        let c = instance_in(controller(), st).or_else(|| instance_in(controller(), Error));
        let c = c.unwrap();
        for i in [&p, &c] {
            assert_eq!(i.reset(), fmi2OK, "reset in {st:?}: {:?}", i.messages());
            assert_eq!(i.state(), Instantiated);
            i.init();
        }
        assert_eq!(
            closed_loop(&p, &c, SECONDS, &reference),
            want,
            "run after a reset in {st:?} differs from a fresh instance"
        );
    }
}
