//! The FMI 2.0 Co-Simulation entry points, generic over the [`Model`]; [`crate::export_fmu!`] binds them to the
//! exported C symbols. Every function checks its pointers and the state machine (FMI 2.0 section 4.2.4), logs why it
//! refuses a call, and never lets a panic cross the C boundary. A refused call changes nothing: the instance stays in
//! the state it was in, so an importer can correct the call and go on.

use crate::ffi::*;
use crate::logger::{Category, Logger};
use crate::model::{InstantiateContext, Model, StepError};
use crate::variables::{SetPhase, Var, VarType};
use std::ffi::{CStr, CString};
use std::os::raw::c_void;
use std::panic::{catch_unwind, AssertUnwindSafe};

const INSTANCE_MAGIC: u64 = 0x4845_5653_494d_4932; // "HEVSIMI2"
const SNAPSHOT_MAGIC: u64 = 0x4845_5653_494d_5332; // "HEVSIMS2"

/// A tag per model (the address of its description, mixed with a constant), first in every instance and snapshot:
/// a handle of another FMU in the same process, or a freed one, is refused instead of being used.
fn tag<M: Model>(magic: u64) -> u64 {
    magic ^ (M::description() as *const _ as usize as u64)
}
const SERIAL_MAGIC: &[u8; 8] = b"HEVSIMFS";

/// The FMI 2.0 Co-Simulation states (fmi2DoStep is synchronous here, so there is no stepInProgress).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
}

impl State {
    const fn bit(self) -> u8 {
        1 << self as u8
    }
    fn name(self) -> &'static str {
        match self {
            State::Instantiated => "instantiated",
            State::InitializationMode => "initializationMode",
            State::StepComplete => "stepComplete",
            State::StepFailed => "stepFailed",
            State::Terminated => "terminated",
            State::Error => "error",
        }
    }
}

const fn mask(states: &[State]) -> u8 {
    let mut m = 0;
    let mut i = 0;
    while i < states.len() {
        m |= states[i].bit();
        i += 1;
    }
    m
}

use State::*;
const ANY: u8 = mask(&[
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
]);
const GETTABLE: u8 = mask(&[
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
]);
const SETTABLE: u8 = mask(&[Instantiated, InitializationMode, StepComplete]);
const STATUS: u8 = mask(&[StepComplete, StepFailed, Terminated]);

fn allowed_names(m: u8) -> String {
    [
        Instantiated,
        InitializationMode,
        StepComplete,
        StepFailed,
        Terminated,
        Error,
    ]
    .iter()
    .filter(|s| m & s.bit() != 0)
    .map(|s| s.name())
    .collect::<Vec<_>>()
    .join(", ")
}

/// One instance behind an `fmi2Component`.
#[repr(C)]
pub struct Instance<M: Model> {
    magic: u64,
    state: State,
    log: Logger,
    ctx: InstantiateContext,
    start_time: f64,
    stop_time: Option<f64>,
    time: f64,
    /// Keeps the strings fmi2GetString returned alive until the next call, as the standard requires.
    strings: Vec<CString>,
    model: M,
}

pub(crate) fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    }
}

unsafe fn instance<'a, M: Model>(c: fmi2Component) -> Option<&'a mut Instance<M>> {
    if c.is_null() {
        return None;
    }
    let inst = &mut *(c as *mut Instance<M>);
    (inst.magic == tag::<M>(INSTANCE_MAGIC)).then_some(inst)
}

/// Runs `body` on the instance if `c` is one of ours and the call is allowed in its state; turns a panic into a
/// logged fmi2Error and the error state.
#[inline]
fn call<M: Model>(
    c: fmi2Component,
    func: &str,
    allowed: u8,
    body: impl FnOnce(&mut Instance<M>) -> fmi2Status,
) -> fmi2Status {
    let Some(inst) = (unsafe { instance::<M>(c) }) else {
        return fmi2Error;
    };
    if allowed & inst.state.bit() == 0 {
        inst.log.error(&format!(
            "{func}: not allowed in state {} (allowed in: {})",
            inst.state.name(),
            allowed_names(allowed)
        ));
        return fmi2Error;
    }
    let raw: *mut Instance<M> = inst;
    match catch_unwind(AssertUnwindSafe(|| body(unsafe { &mut *raw }))) {
        Ok(s) => s,
        Err(p) => {
            let inst = unsafe { &mut *raw };
            inst.state = State::Error;
            inst.log.log(
                Category::Error,
                &format!("{func}: internal error: {}", panic_text(&*p)),
            );
            fmi2Error
        }
    }
}

fn fail<M: Model>(inst: &Instance<M>, func: &str, msg: &str) -> fmi2Status {
    inst.log.error(&format!("{func}: {msg}"));
    fmi2Error
}

pub(crate) unsafe fn c_str<'a>(p: fmi2String) -> Option<&'a str> {
    if p.is_null() {
        None
    } else {
        CStr::from_ptr(p).to_str().ok()
    }
}

pub use crate::resource_uri::{resource_path, resource_path_on};

/// # Safety
/// Called by the importer through `fmi2Instantiate` with the arguments the FMI 2.0 standard prescribes.
pub unsafe fn instantiate<M: Model>(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    if functions.is_null() {
        return std::ptr::null_mut();
    }
    let f = *functions;
    let name = c_str(instance_name).unwrap_or("");
    let log = Logger::new(f.logger, f.componentEnvironment, name, logging_on != 0);
    let result = catch_unwind(AssertUnwindSafe(|| -> Result<Instance<M>, String> {
        let md = M::description();
        if name.is_empty() {
            return Err("instanceName is null or empty".into());
        }
        if fmu_type != fmi2CoSimulation {
            return Err(format!(
                "fmuType {fmu_type}: {} supports Co-Simulation only (fmi2CoSimulation = 1)",
                md.model_identifier
            ));
        }
        let expected = md.guid();
        match c_str(guid) {
            None => return Err(format!("fmuGUID is null; expected {expected}")),
            Some(g) if g != expected => {
                return Err(format!(
                    "fmuGUID {g} does not match this binary's {expected}: modelDescription.xml and binary are from different builds"
                ))
            }
            _ => {}
        }
        // A location in a Windows code page rather than UTF-8 would otherwise read as no location at all.
        if !resource_location.is_null() && c_str(resource_location).is_none() {
            return Err(format!(
                "fmuResourceLocation {:?} is not UTF-8; a file: URI writes other bytes as %XX escapes",
                CStr::from_ptr(resource_location).to_string_lossy()
            ));
        }
        let loc = c_str(resource_location).map(str::to_owned);
        let ctx = InstantiateContext {
            instance_name: name.to_owned(),
            resources: loc.as_deref().and_then(resource_path),
            resource_location: loc,
        };
        let model = M::instantiate(&ctx, &log)?;
        Ok(Instance {
            magic: tag::<M>(INSTANCE_MAGIC),
            state: State::Instantiated,
            log: Logger::new(f.logger, f.componentEnvironment, name, logging_on != 0),
            ctx,
            start_time: 0.0,
            stop_time: None,
            time: 0.0,
            strings: Vec::new(),
            model,
        })
    }));
    match result {
        Ok(Ok(inst)) => {
            inst.log.event("instantiated");
            Box::into_raw(Box::new(inst)) as fmi2Component
        }
        Ok(Err(msg)) => {
            log.error(&format!("fmi2Instantiate: {msg}"));
            std::ptr::null_mut()
        }
        Err(p) => {
            log.error(&format!(
                "fmi2Instantiate: internal error: {}",
                panic_text(&*p)
            ));
            std::ptr::null_mut()
        }
    }
}

/// # Safety
/// `c` must be null or a component returned by [`instantiate`] of the same model and not yet freed.
pub unsafe fn free_instance<M: Model>(c: fmi2Component) {
    if let Some(inst) = instance::<M>(c) {
        inst.magic = 0;
        let boxed = Box::from_raw(inst as *mut Instance<M>);
        let _ = catch_unwind(AssertUnwindSafe(move || drop(boxed)));
    }
}

/// # Safety
/// FMI 2.0 `fmi2SetDebugLogging`.
pub unsafe fn set_debug_logging<M: Model>(
    c: fmi2Component,
    on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    const F: &str = "fmi2SetDebugLogging";
    call::<M>(c, F, ANY, |inst| {
        if n == 0 {
            inst.log.set_all(on != 0);
            return fmi2OK;
        }
        if categories.is_null() {
            return fail(inst, F, "categories is null but nCategories > 0");
        }
        let known: Vec<&str> = M::description()
            .log_categories
            .iter()
            .map(|c| c.0)
            .collect();
        let mut names = Vec::with_capacity(n);
        for &p in std::slice::from_raw_parts(categories, n) {
            match c_str(p) {
                None => return fail(inst, F, "a category name is null or not UTF-8"),
                Some(name) if !known.contains(&name) => {
                    let msg = format!(
                        "unknown log category {name:?} (known: {})",
                        known.join(", ")
                    );
                    return fail(inst, F, &msg);
                }
                Some(name) => names.push(name),
            }
        }
        // Only once every name is known: a refused call changes nothing.
        for name in names {
            inst.log.set_category(name, on != 0);
        }
        fmi2OK
    })
}

/// # Safety
/// FMI 2.0 `fmi2SetupExperiment`.
pub unsafe fn setup_experiment<M: Model>(
    c: fmi2Component,
    _tolerance_defined: fmi2Boolean,
    _tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> fmi2Status {
    call::<M>(c, "fmi2SetupExperiment", Instantiated.bit(), |inst| {
        if !start_time.is_finite() {
            return fail(
                inst,
                "fmi2SetupExperiment",
                &format!("startTime {start_time} is not finite"),
            );
        }
        if stop_time_defined != 0 && !(stop_time.is_finite() && stop_time >= start_time) {
            return fail(
                inst,
                "fmi2SetupExperiment",
                &format!(
                    "stopTime {stop_time} is not a finite time at or after startTime {start_time}"
                ),
            );
        }
        inst.start_time = start_time;
        inst.time = start_time;
        inst.stop_time = (stop_time_defined != 0).then_some(stop_time);
        fmi2OK
    })
}

/// # Safety
/// FMI 2.0 `fmi2EnterInitializationMode`.
pub unsafe fn enter_initialization_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(
        c,
        "fmi2EnterInitializationMode",
        Instantiated.bit(),
        |inst| {
            inst.state = InitializationMode;
            fmi2OK
        },
    )
}

/// # Safety
/// FMI 2.0 `fmi2ExitInitializationMode`.
pub unsafe fn exit_initialization_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(
        c,
        "fmi2ExitInitializationMode",
        InitializationMode.bit(),
        |inst| {
            match inst.model.exit_initialization(inst.start_time, &inst.log) {
                Ok(()) => {
                    inst.state = StepComplete;
                    inst.time = inst.start_time;
                    inst.log
                        .event(&format!("initialized at t = {}", inst.start_time));
                    fmi2OK
                }
                // Initialisation failed on the parameters: the importer may correct them after fmi2Reset.
                Err(msg) => {
                    inst.state = State::Error;
                    fail(inst, "fmi2ExitInitializationMode", &msg)
                }
            }
        },
    )
}

/// # Safety
/// FMI 2.0 `fmi2Terminate`.
pub unsafe fn terminate<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(
        c,
        "fmi2Terminate",
        mask(&[StepComplete, StepFailed]),
        |inst| match inst.model.terminate(&inst.log) {
            Ok(()) => {
                inst.state = Terminated;
                inst.log.event("terminated");
                fmi2OK
            }
            Err(msg) => {
                inst.state = State::Error;
                fail(inst, "fmi2Terminate", &msg)
            }
        },
    )
}

/// # Safety
/// FMI 2.0 `fmi2Reset`.
pub unsafe fn reset<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(c, "fmi2Reset", ANY, |inst| {
        match M::instantiate(&inst.ctx, &inst.log) {
            Ok(m) => {
                inst.model = m;
                inst.state = Instantiated;
                inst.start_time = 0.0;
                inst.stop_time = None;
                inst.time = 0.0;
                inst.log.event("reset");
                fmi2OK
            }
            Err(msg) => {
                inst.state = State::Error;
                fail(inst, "fmi2Reset", &msg)
            }
        }
    })
}

#[inline]
fn lookup<M: Model>(
    inst: &Instance<M>,
    func: &str,
    vr: u32,
    ty: VarType,
) -> Result<&'static Var, fmi2Status> {
    match M::description().variable(vr, ty) {
        Some(v) => Ok(v),
        None => Err(no_variable(inst, func, vr, ty)),
    }
}

#[cold]
fn no_variable<M: Model>(inst: &Instance<M>, func: &str, vr: u32, ty: VarType) -> fmi2Status {
    let other: Vec<String> = M::description()
        .variables
        .iter()
        .filter(|v| v.vr == vr)
        .map(|v| format!("{} is {}", v.name, v.ty.xml_name()))
        .collect();
    let hint = if other.is_empty() {
        String::new()
    } else {
        format!(" ({})", other.join(", "))
    };
    fail(
        inst,
        func,
        &format!(
            "no {} variable has value reference {vr}{hint}",
            ty.xml_name()
        ),
    )
}

fn set_phase(s: State) -> SetPhase {
    match s {
        Instantiated => SetPhase::Instantiated,
        InitializationMode => SetPhase::Initialization,
        _ => SetPhase::Stepping,
    }
}

#[inline]
fn check_pointers<M: Model>(
    inst: &Instance<M>,
    func: &str,
    n: usize,
    vr: *const u32,
    values: *const c_void,
) -> bool {
    if n > 0 && (vr.is_null() || values.is_null()) {
        fail(
            inst,
            func,
            &format!("null pointer for value references or values (nvr = {n})"),
        );
        return false;
    }
    true
}

/// Checks every (vr, value) first, against the table and then with the model's own `check_*`, and applies them only
/// if all are valid, so a refused call changes nothing.
#[allow(clippy::too_many_arguments)]
#[inline]
unsafe fn set_values<M: Model, T: Copy>(
    c: fmi2Component,
    func: &str,
    ty: VarType,
    vr: *const fmi2ValueReference,
    n: usize,
    values: *const T,
    check: impl Fn(&Var, T) -> Result<(), String>,
    model_check: impl Fn(&M, u32, T) -> Result<(), String>,
    apply: impl Fn(&mut M, u32, T) -> Result<(), String>,
) -> fmi2Status {
    call::<M>(c, func, SETTABLE, |inst| {
        if !check_pointers(inst, func, n, vr, values as *const c_void) {
            return fmi2Error;
        }
        if n == 0 {
            return fmi2OK;
        }
        let vrs = std::slice::from_raw_parts(vr, n);
        let vals = std::slice::from_raw_parts(values, n);
        let phase = set_phase(inst.state);
        for (&r, &v) in vrs.iter().zip(vals) {
            let var = match lookup(inst, func, r, ty) {
                Ok(var) => var,
                Err(s) => return s,
            };
            if !var.settable_in(phase) {
                return fail(
                    inst,
                    func,
                    &format!(
                        "{} ({} {}) cannot be set in state {}",
                        var.name,
                        var.variability.xml_name(),
                        var.causality.xml_name(),
                        inst.state.name()
                    ),
                );
            }
            if let Err(msg) = check(var, v).and_then(|()| model_check(&inst.model, r, v)) {
                return fail(inst, func, &format!("{}: {msg}", var.name));
            }
        }
        for (&r, &v) in vrs.iter().zip(vals) {
            // The model accepted every value in its check: a refusal now is a bug of the model, reported as such.
            if let Err(msg) = apply(&mut inst.model, r, v) {
                inst.state = State::Error;
                return fail(
                    inst,
                    func,
                    &format!("internal error: the model refused a value it had accepted: {msg}"),
                );
            }
        }
        fmi2OK
    })
}

#[inline]
unsafe fn get_values<M: Model, T>(
    c: fmi2Component,
    func: &str,
    ty: VarType,
    vr: *const fmi2ValueReference,
    n: usize,
    values: *mut T,
    read: impl Fn(&mut Instance<M>, u32) -> T,
) -> fmi2Status {
    call::<M>(c, func, GETTABLE, |inst| {
        if !check_pointers(inst, func, n, vr, values as *const c_void) {
            return fmi2Error;
        }
        if n == 0 {
            return fmi2OK;
        }
        let vrs = std::slice::from_raw_parts(vr, n);
        let out = std::slice::from_raw_parts_mut(values, n);
        // On an unknown reference the call fails; values already written are then not defined (FMI 2.0 §2.1.7).
        for (o, &r) in out.iter_mut().zip(vrs) {
            if let Err(s) = lookup(inst, func, r, ty) {
                return s;
            }
            *o = read(inst, r);
        }
        fmi2OK
    })
}

/// # Safety
/// FMI 2.0 `fmi2GetReal`.
pub unsafe fn get_real<M: Model>(
    c: fmi2Component,
    vr: *const u32,
    n: usize,
    v: *mut f64,
) -> fmi2Status {
    get_values::<M, f64>(c, "fmi2GetReal", VarType::Real, vr, n, v, |i, r| {
        i.model.get_real(r)
    })
}
/// # Safety
/// FMI 2.0 `fmi2GetInteger`.
pub unsafe fn get_integer<M: Model>(
    c: fmi2Component,
    vr: *const u32,
    n: usize,
    v: *mut i32,
) -> fmi2Status {
    get_values::<M, i32>(c, "fmi2GetInteger", VarType::Integer, vr, n, v, |i, r| {
        i.model.get_integer(r)
    })
}
/// # Safety
/// FMI 2.0 `fmi2GetBoolean`.
pub unsafe fn get_boolean<M: Model>(
    c: fmi2Component,
    vr: *const u32,
    n: usize,
    v: *mut fmi2Boolean,
) -> fmi2Status {
    get_values::<M, fmi2Boolean>(c, "fmi2GetBoolean", VarType::Boolean, vr, n, v, |i, r| {
        i.model.get_boolean(r) as fmi2Boolean
    })
}
/// # Safety
/// FMI 2.0 `fmi2GetString`.
pub unsafe fn get_string<M: Model>(
    c: fmi2Component,
    vr: *const u32,
    n: usize,
    v: *mut fmi2String,
) -> fmi2Status {
    if let Some(inst) = instance::<M>(c) {
        inst.strings.clear();
    }
    get_values::<M, fmi2String>(c, "fmi2GetString", VarType::String, vr, n, v, |i, r| {
        let s = CString::new(i.model.get_string(r).replace('\0', "")).unwrap_or_default();
        let p = s.as_ptr();
        i.strings.push(s);
        p
    })
}

/// # Safety
/// FMI 2.0 `fmi2SetReal`.
pub unsafe fn set_real<M: Model>(
    c: fmi2Component,
    vr: *const u32,
    n: usize,
    v: *const f64,
) -> fmi2Status {
    set_values::<M, f64>(
        c,
        "fmi2SetReal",
        VarType::Real,
        vr,
        n,
        v,
        Var::check_real,
        |m, r, x| m.check_real(r, x),
        |m, r, x| m.set_real(r, x),
    )
}
/// # Safety
/// FMI 2.0 `fmi2SetInteger`.
pub unsafe fn set_integer<M: Model>(
    c: fmi2Component,
    vr: *const u32,
    n: usize,
    v: *const i32,
) -> fmi2Status {
    set_values::<M, i32>(
        c,
        "fmi2SetInteger",
        VarType::Integer,
        vr,
        n,
        v,
        |var, x| var.check_integer(i64::from(x)),
        |m, r, x| m.check_integer(r, x),
        |m, r, x| m.set_integer(r, x),
    )
}
/// # Safety
/// FMI 2.0 `fmi2SetBoolean`.
pub unsafe fn set_boolean<M: Model>(
    c: fmi2Component,
    vr: *const u32,
    n: usize,
    v: *const fmi2Boolean,
) -> fmi2Status {
    set_values::<M, fmi2Boolean>(
        c,
        "fmi2SetBoolean",
        VarType::Boolean,
        vr,
        n,
        v,
        |_, _| Ok(()),
        |m, r, x| m.check_boolean(r, x != 0),
        |m, r, x| m.set_boolean(r, x != 0),
    )
}
/// # Safety
/// FMI 2.0 `fmi2SetString`.
pub unsafe fn set_string<M: Model>(
    c: fmi2Component,
    vr: *const u32,
    n: usize,
    v: *const fmi2String,
) -> fmi2Status {
    set_values::<M, fmi2String>(
        c,
        "fmi2SetString",
        VarType::String,
        vr,
        n,
        v,
        |_, p| match c_str(p) {
            Some(_) => Ok(()),
            None => Err("string is null or not UTF-8".into()),
        },
        |m, r, p| m.check_string(r, c_str(p).unwrap_or("")),
        |m, r, p| m.set_string(r, c_str(p).unwrap_or("")),
    )
}

/// # Safety
/// FMI 2.0 `fmi2SetRealInputDerivatives`.
pub unsafe fn set_real_input_derivatives<M: Model>(
    c: fmi2Component,
    vr: *const u32,
    n: usize,
    order: *const fmi2Integer,
    value: *const f64,
) -> fmi2Status {
    const F: &str = "fmi2SetRealInputDerivatives";
    call::<M>(c, F, SETTABLE, |inst| {
        if n > 0 && (vr.is_null() || order.is_null() || value.is_null()) {
            return fail(inst, F, &format!("null pointer argument (nvr = {n})"));
        }
        if n == 0 {
            return fmi2OK;
        }
        if !M::description().capabilities.can_interpolate_inputs {
            return fail(
                inst,
                F,
                "this FMU does not interpolate inputs (canInterpolateInputs = false)",
            );
        }
        let (vrs, ords, vals) = (
            std::slice::from_raw_parts(vr, n),
            std::slice::from_raw_parts(order, n),
            std::slice::from_raw_parts(value, n),
        );
        for ((&r, &o), &x) in vrs.iter().zip(ords).zip(vals) {
            let var = match lookup(inst, F, r, VarType::Real) {
                Ok(v) => v,
                Err(s) => return s,
            };
            if var.causality != crate::variables::Causality::Input {
                return fail(inst, F, &format!("{} is not an input", var.name));
            }
            if o < 1 {
                return fail(
                    inst,
                    F,
                    &format!("{}: derivative order {o} must be at least 1", var.name),
                );
            }
            if !x.is_finite() {
                return fail(
                    inst,
                    F,
                    &format!("{}: derivative {x} is not finite", var.name),
                );
            }
        }
        for (&r, &o) in vrs.iter().zip(ords) {
            if let Err(msg) = inst.model.accepts_input_derivative(r, o) {
                return fail(inst, F, &msg);
            }
        }
        for ((&r, &o), &x) in vrs.iter().zip(ords).zip(vals) {
            inst.model.set_real_input_derivative(r, o, x);
        }
        fmi2OK
    })
}

/// # Safety
/// FMI 2.0 `fmi2GetRealOutputDerivatives`.
pub unsafe fn get_real_output_derivatives<M: Model>(
    c: fmi2Component,
    _vr: *const u32,
    n: usize,
    _order: *const fmi2Integer,
    _value: *mut f64,
) -> fmi2Status {
    const AFTER_INIT: u8 = mask(&[StepComplete, StepFailed, Terminated, Error]);
    call::<M>(c, "fmi2GetRealOutputDerivatives", AFTER_INIT, |inst| {
        if n == 0 {
            return fmi2OK;
        }
        fail(
            inst,
            "fmi2GetRealOutputDerivatives",
            "output derivatives are not provided (maxOutputDerivativeOrder = 0)",
        )
    })
}

/// # Safety
/// FMI 2.0 `fmi2GetDirectionalDerivative`.
pub unsafe fn get_directional_derivative<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(c, "fmi2GetDirectionalDerivative", GETTABLE, |inst| {
        fail(
            inst,
            "fmi2GetDirectionalDerivative",
            "directional derivatives are not provided (providesDirectionalDerivative = false)",
        )
    })
}

/// # Safety
/// FMI 2.0 `fmi2DoStep`.
pub unsafe fn do_step<M: Model>(
    c: fmi2Component,
    t: f64,
    h: f64,
    _no_set_prior: fmi2Boolean,
) -> fmi2Status {
    const F: &str = "fmi2DoStep";
    call::<M>(c, F, StepComplete.bit(), |inst| {
        if !t.is_finite() || !h.is_finite() {
            return fail(
                inst,
                F,
                &format!(
                    "currentCommunicationPoint {t} and communicationStepSize {h} must be finite"
                ),
            );
        }
        if h <= 0.0 {
            return fail(
                inst,
                F,
                &format!("communicationStepSize {h} must be positive"),
            );
        }
        let tol = 1e-9 * inst.time.abs().max(1.0);
        if (t - inst.time).abs() > tol {
            return fail(
                inst,
                F,
                &format!("currentCommunicationPoint {t} is not the FMU's time {} (steps must be contiguous)", inst.time),
            );
        }
        if let Some(stop) = inst.stop_time {
            if t + h > stop + 1e-9 * stop.abs().max(1.0) {
                return fail(
                    inst,
                    F,
                    &format!("step to {} goes past stopTime {stop}", t + h),
                );
            }
        }
        match inst.model.do_step(t, h, &inst.log) {
            Ok(()) => {
                inst.time = t + h;
                fmi2OK
            }
            Err(StepError::Discard(msg)) => {
                inst.state = StepFailed;
                inst.log.log(Category::Discard, &format!("{F}: {msg}"));
                fmi2Discard
            }
            Err(StepError::Error(msg)) => {
                inst.state = State::Error;
                fail(inst, F, &msg)
            }
        }
    })
}

/// # Safety
/// FMI 2.0 `fmi2CancelStep`.
pub unsafe fn cancel_step<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(c, "fmi2CancelStep", ANY, |inst| {
        fail(
            inst,
            "fmi2CancelStep",
            "no step is in progress (fmi2DoStep is synchronous)",
        )
    })
}

/// # Safety
/// FMI 2.0 `fmi2GetStatus` and siblings: `write` stores the answer for the given kind.
pub unsafe fn get_status<M: Model, T>(
    c: fmi2Component,
    func: &str,
    kind: fmi2StatusKind,
    out: *mut T,
    answer: impl Fn(&Instance<M>, fmi2StatusKind) -> Option<T>,
) -> fmi2Status {
    call::<M>(c, func, STATUS, |inst| {
        if out.is_null() {
            return fail(inst, func, "value pointer is null");
        }
        match answer(inst, kind) {
            Some(v) => {
                *out = v;
                fmi2OK
            }
            None => {
                inst.log.log(
                    Category::Discard,
                    &format!("{func}: status kind {kind} is not available"),
                );
                fmi2Discard
            }
        }
    })
}

impl<M: Model> Instance<M> {
    pub fn time(&self) -> f64 {
        self.time
    }
    pub fn state(&self) -> State {
        self.state
    }
    fn terminated_by_model(&self) -> bool {
        self.state == StepFailed
    }
}

/// # Safety
/// FMI 2.0 `fmi2GetBooleanStatus`.
pub unsafe fn get_boolean_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    v: *mut fmi2Boolean,
) -> fmi2Status {
    get_status::<M, fmi2Boolean>(c, "fmi2GetBooleanStatus", kind, v, |i, k| {
        (k == fmi2Terminated).then(|| i.terminated_by_model() as fmi2Boolean)
    })
}
/// # Safety
/// FMI 2.0 `fmi2GetRealStatus`.
pub unsafe fn get_real_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    v: *mut f64,
) -> fmi2Status {
    get_status::<M, f64>(c, "fmi2GetRealStatus", kind, v, |i, k| {
        (k == fmi2LastSuccessfulTime).then_some(i.time)
    })
}
/// # Safety
/// FMI 2.0 `fmi2GetStatus` (no asynchronous steps: never pending).
pub unsafe fn get_plain_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    v: *mut fmi2Status,
) -> fmi2Status {
    get_status::<M, fmi2Status>(c, "fmi2GetStatus", kind, v, |_, _| None)
}
/// # Safety
/// FMI 2.0 `fmi2GetIntegerStatus` (no integer status kinds exist).
pub unsafe fn get_integer_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    v: *mut fmi2Integer,
) -> fmi2Status {
    get_status::<M, fmi2Integer>(c, "fmi2GetIntegerStatus", kind, v, |_, _| None)
}
/// # Safety
/// FMI 2.0 `fmi2GetStringStatus`.
pub unsafe fn get_string_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    v: *mut fmi2String,
) -> fmi2Status {
    get_status::<M, fmi2String>(c, "fmi2GetStringStatus", kind, v, |_, _| None)
}

/// An FMU state: the layer's own fields and the model's bytes.
#[repr(C)]
struct Snapshot {
    magic: u64,
    state: State,
    start_time: f64,
    stop_time: Option<f64>,
    time: f64,
    model: Vec<u8>,
}

fn state_code(s: State) -> u8 {
    s as u8
}
fn state_from(code: u8) -> Option<State> {
    [
        Instantiated,
        InitializationMode,
        StepComplete,
        StepFailed,
        Terminated,
        Error,
    ]
    .into_iter()
    .find(|s| *s as u8 == code)
}

fn take_snapshot<M: Model>(inst: &Instance<M>) -> Result<Snapshot, String> {
    Ok(Snapshot {
        magic: tag::<M>(SNAPSHOT_MAGIC),
        state: inst.state,
        start_time: inst.start_time,
        stop_time: inst.stop_time,
        time: inst.time,
        model: inst.model.save_state()?,
    })
}

unsafe fn snapshot_ref<'a, M: Model>(s: fmi2FMUstate) -> Option<&'a mut Snapshot> {
    if s.is_null() {
        return None;
    }
    let snap = &mut *(s as *mut Snapshot);
    (snap.magic == tag::<M>(SNAPSHOT_MAGIC)).then_some(snap)
}

const STATE_CALLS: u8 = ANY;

/// # Safety
/// FMI 2.0 `fmi2GetFMUstate`.
pub unsafe fn get_fmu_state<M: Model>(c: fmi2Component, out: *mut fmi2FMUstate) -> fmi2Status {
    const F: &str = "fmi2GetFMUstate";
    call::<M>(c, F, STATE_CALLS, |inst| {
        if out.is_null() {
            return fail(inst, F, "FMUstate pointer is null");
        }
        let snap = match take_snapshot(inst) {
            Ok(s) => s,
            Err(msg) => return fail(inst, F, &msg),
        };
        match snapshot_ref::<M>(*out) {
            Some(existing) => *existing = snap,
            None => *out = Box::into_raw(Box::new(snap)) as fmi2FMUstate,
        }
        fmi2OK
    })
}

/// # Safety
/// FMI 2.0 `fmi2SetFMUstate`.
pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, s: fmi2FMUstate) -> fmi2Status {
    const F: &str = "fmi2SetFMUstate";
    call::<M>(c, F, STATE_CALLS, |inst| {
        let Some(snap) = snapshot_ref::<M>(s) else {
            return fail(inst, F, "FMUstate is null or was not made by this FMU");
        };
        if let Err(msg) = inst.model.restore_state(&snap.model) {
            return fail(inst, F, &msg);
        }
        inst.state = snap.state;
        inst.start_time = snap.start_time;
        inst.stop_time = snap.stop_time;
        inst.time = snap.time;
        fmi2OK
    })
}

/// # Safety
/// FMI 2.0 `fmi2FreeFMUstate`.
pub unsafe fn free_fmu_state<M: Model>(c: fmi2Component, s: *mut fmi2FMUstate) -> fmi2Status {
    const F: &str = "fmi2FreeFMUstate";
    call::<M>(c, F, STATE_CALLS, |inst| {
        if s.is_null() {
            return fail(inst, F, "FMUstate pointer is null");
        }
        if (*s).is_null() {
            return fmi2OK;
        }
        if snapshot_ref::<M>(*s).is_none() {
            return fail(inst, F, "FMUstate was not made by this FMU");
        }
        let mut boxed = Box::from_raw(*s as *mut Snapshot);
        boxed.magic = 0;
        drop(boxed);
        *s = std::ptr::null_mut();
        fmi2OK
    })
}

fn serialize(snap: &Snapshot, guid: &str) -> Vec<u8> {
    let mut b = Vec::with_capacity(64 + snap.model.len());
    b.extend_from_slice(SERIAL_MAGIC);
    b.extend_from_slice(&(guid.len() as u32).to_le_bytes());
    b.extend_from_slice(guid.as_bytes());
    b.push(state_code(snap.state));
    b.extend_from_slice(&snap.start_time.to_le_bytes());
    b.push(snap.stop_time.is_some() as u8);
    b.extend_from_slice(&snap.stop_time.unwrap_or(0.0).to_le_bytes());
    b.extend_from_slice(&snap.time.to_le_bytes());
    b.extend_from_slice(&(snap.model.len() as u64).to_le_bytes());
    b.extend_from_slice(&snap.model);
    b
}

fn deserialize<M: Model>(bytes: &[u8], guid: &str) -> Result<Snapshot, String> {
    struct R<'a>(&'a [u8]);
    impl<'a> R<'a> {
        fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
            if self.0.len() < n {
                return Err("serialized FMU state is truncated".into());
            }
            let (a, b) = self.0.split_at(n);
            self.0 = b;
            Ok(a)
        }
        fn f64(&mut self) -> Result<f64, String> {
            Ok(f64::from_le_bytes(self.take(8)?.try_into().unwrap()))
        }
    }
    let mut r = R(bytes);
    if r.take(8)? != SERIAL_MAGIC {
        return Err("bytes are not a serialized hevsim FMU state".into());
    }
    let n = u32::from_le_bytes(r.take(4)?.try_into().unwrap()) as usize;
    let g = r.take(n)?;
    if g != guid.as_bytes() {
        return Err(format!(
            "serialized state belongs to GUID {}, not {guid}",
            String::from_utf8_lossy(g)
        ));
    }
    let state =
        state_from(r.take(1)?[0]).ok_or("serialized FMU state has an unknown state code")?;
    let start_time = r.f64()?;
    let has_stop = r.take(1)?[0] != 0;
    let stop = r.f64()?;
    let time = r.f64()?;
    let len = u64::from_le_bytes(r.take(8)?.try_into().unwrap()) as usize;
    let model = r.take(len)?.to_vec();
    if !r.0.is_empty() {
        return Err("serialized FMU state has trailing bytes".into());
    }
    Ok(Snapshot {
        magic: tag::<M>(SNAPSHOT_MAGIC),
        state,
        start_time,
        stop_time: has_stop.then_some(stop),
        time,
        model,
    })
}

/// # Safety
/// FMI 2.0 `fmi2SerializedFMUstateSize`.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: fmi2Component,
    s: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    const F: &str = "fmi2SerializedFMUstateSize";
    call::<M>(c, F, STATE_CALLS, |inst| {
        let Some(snap) = snapshot_ref::<M>(s) else {
            return fail(inst, F, "FMUstate is null or was not made by this FMU");
        };
        if size.is_null() {
            return fail(inst, F, "size pointer is null");
        }
        *size = serialize(snap, &M::description().guid()).len();
        fmi2OK
    })
}

/// # Safety
/// FMI 2.0 `fmi2SerializeFMUstate`.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: fmi2Component,
    s: fmi2FMUstate,
    out: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    const F: &str = "fmi2SerializeFMUstate";
    call::<M>(c, F, STATE_CALLS, |inst| {
        let Some(snap) = snapshot_ref::<M>(s) else {
            return fail(inst, F, "FMUstate is null or was not made by this FMU");
        };
        if out.is_null() {
            return fail(inst, F, "serializedState pointer is null");
        }
        let bytes = serialize(snap, &M::description().guid());
        if size < bytes.len() {
            return fail(
                inst,
                F,
                &format!(
                    "buffer of {size} bytes is smaller than the {} needed",
                    bytes.len()
                ),
            );
        }
        std::ptr::copy_nonoverlapping(bytes.as_ptr(), out as *mut u8, bytes.len());
        fmi2OK
    })
}

/// # Safety
/// FMI 2.0 `fmi2DeSerializeFMUstate`.
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    out: *mut fmi2FMUstate,
) -> fmi2Status {
    const F: &str = "fmi2DeSerializeFMUstate";
    call::<M>(c, F, STATE_CALLS, |inst| {
        if bytes.is_null() || out.is_null() {
            return fail(inst, F, "serializedState or FMUstate pointer is null");
        }
        let data = std::slice::from_raw_parts(bytes as *const u8, size);
        let snap = match deserialize::<M>(data, &M::description().guid()) {
            Ok(s) => s,
            Err(msg) => return fail(inst, F, &msg),
        };
        match snapshot_ref::<M>(*out) {
            Some(existing) => *existing = snap,
            None => *out = Box::into_raw(Box::new(snap)) as fmi2FMUstate,
        }
        fmi2OK
    })
}
