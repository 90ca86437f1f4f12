//! The FMI 3.0 Co-Simulation entry points, generic over the model; [`crate::export_fmu3!`] binds them to the
//! exported C symbols. As in the FMI 2.0 layer, every function checks its pointers and the state machine (FMI 3.0
//! section 4.2, without Event Mode: `hasEventMode = false`), logs why it refuses a call, never lets a panic cross
//! the C boundary, and a refused call changes nothing.
//!
//! States: Instantiated -> (fmi3EnterInitializationMode) Initialization Mode -> (fmi3ExitInitializationMode) Step
//! Mode -> (fmi3Terminate) Terminated. A step that returns fmi3Discard leaves the instance in a discarded-step state
//! in which values can be read, an earlier FMU state restored, or the instance terminated; fmi3Error leaves it in an
//! error state from which only fmi3Reset and fmi3FreeInstance (and reading values for diagnosis) lead on.

use super::{xml, Fmi3};
use crate::entry::{c_str, panic_text};
use crate::logger::{Category, Logger};
use crate::model::{InstantiateContext, Model, StepError};
use crate::variables::{SetPhase, Var, VarType};
use hevsim_fmi3_types::*;
use std::ffi::{CStr, CString};
use std::os::raw::c_void;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

const INSTANCE_MAGIC: u64 = 0x4845_5653_494d_4933; // "HEVSIMI3"
const SNAPSHOT_MAGIC: u64 = 0x4845_5653_494d_5333; // "HEVSIMS3"
const SERIAL_MAGIC: &[u8; 8] = b"HEVSIMF3";

/// A tag per model and standard, first in every instance and snapshot: a handle of another FMU, of this FMU's FMI
/// 2.0 interface, or a freed one, is refused instead of being used.
fn tag<M: Model>(magic: u64) -> u64 {
    magic ^ (M::description() as *const _ as usize as u64)
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    Instantiated,
    InitializationMode,
    StepMode,
    StepDiscarded,
    Terminated,
    Error,
}

const ALL_STATES: [State; 6] = [
    State::Instantiated,
    State::InitializationMode,
    State::StepMode,
    State::StepDiscarded,
    State::Terminated,
    State::Error,
];

impl State {
    const fn bit(self) -> u8 {
        1 << self as u8
    }
    fn name(self) -> &'static str {
        match self {
            State::Instantiated => "Instantiated",
            State::InitializationMode => "Initialization Mode",
            State::StepMode => "Step Mode",
            State::StepDiscarded => "Step Mode after a discarded step",
            State::Terminated => "Terminated",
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
const ANY: u8 = mask(&ALL_STATES);
/// FMI 3.0 lets an importer read values in Instantiated as well (the start values; FMI 2.0 does not).
const GETTABLE: u8 = mask(&[
    Instantiated,
    InitializationMode,
    StepMode,
    StepDiscarded,
    Terminated,
    Error,
]);
const SETTABLE: u8 = mask(&[Instantiated, InitializationMode, StepMode]);

fn allowed_names(m: u8) -> String {
    ALL_STATES
        .iter()
        .filter(|s| m & s.bit() != 0)
        .map(|s| s.name())
        .collect::<Vec<_>>()
        .join(", ")
}

/// One instance behind an `fmi3Instance`.
#[repr(C)]
pub struct Instance<M: Model> {
    magic: u64,
    state: State,
    log: Logger,
    ctx: InstantiateContext,
    start_time: f64,
    stop_time: Option<f64>,
    time: f64,
    /// The values of the `der(...)` inputs of [`Fmi3Variables::input_derivatives`], as last set.
    derivatives: Vec<f64>,
    /// Keeps the strings fmi3GetString returned alive until the next call.
    strings: Vec<CString>,
    model: M,
}

unsafe fn instance<'a, M: Model>(c: fmi3Instance) -> Option<&'a mut Instance<M>> {
    if c.is_null() {
        return None;
    }
    let inst = &mut *(c as *mut Instance<M>);
    (inst.magic == tag::<M>(INSTANCE_MAGIC)).then_some(inst)
}

#[inline]
fn call<M: Model>(
    c: fmi3Instance,
    func: &str,
    allowed: u8,
    body: impl FnOnce(&mut Instance<M>) -> fmi3Status,
) -> fmi3Status {
    let Some(inst) = (unsafe { instance::<M>(c) }) else {
        return fmi3Error;
    };
    if allowed & inst.state.bit() == 0 {
        inst.log.error(&format!(
            "{func}: not allowed in state {} (allowed in: {})",
            inst.state.name(),
            allowed_names(allowed)
        ));
        return fmi3Error;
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
            fmi3Error
        }
    }
}

fn fail<M: Model>(inst: &Instance<M>, func: &str, msg: &str) -> fmi3Status {
    inst.log.error(&format!("{func}: {msg}"));
    fmi3Error
}

/// The instantiation token of this model's FMI 3.0 description.
pub fn token<M: Fmi3>() -> String {
    xml::instantiation_token(M::description(), M::fmi3_variables())
}

/// # Safety
/// Called by the importer through `fmi3InstantiateCoSimulation` with the arguments the FMI 3.0 standard prescribes.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate_co_simulation<M: Fmi3>(
    instance_name: fmi3String,
    instantiation_token: fmi3String,
    resource_path: fmi3String,
    _visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    event_mode_used: fmi3Boolean,
    _early_return_allowed: fmi3Boolean,
    required_intermediate: *const fmi3ValueReference,
    n_required_intermediate: usize,
    env: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
    _intermediate_update: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    const F: &str = "fmi3InstantiateCoSimulation";
    let name = c_str(instance_name).unwrap_or("");
    let log = Logger::new_fmi3(log_message, env, name, logging_on != 0);
    let result = catch_unwind(AssertUnwindSafe(|| -> Result<Instance<M>, String> {
        let md = M::description();
        if name.is_empty() {
            return Err("instanceName is null or empty".into());
        }
        let expected = token::<M>();
        match c_str(instantiation_token) {
            None => return Err(format!("instantiationToken is null; expected {expected}")),
            Some(g) if g != expected => {
                return Err(format!(
                    "instantiationToken {g} does not match this binary's {expected}: modelDescription.xml and binary are from different builds"
                ))
            }
            _ => {}
        }
        if event_mode_used != 0 {
            return Err(format!(
                "eventModeUsed = true, but {} has no Event Mode (hasEventMode = false)",
                md.model_identifier
            ));
        }
        if n_required_intermediate > 0 {
            let first = if required_intermediate.is_null() {
                String::new()
            } else {
                format!(" (first: {})", *required_intermediate)
            };
            return Err(format!(
                "{n_required_intermediate} requiredIntermediateVariables{first}, but no variable is an intermediate-update variable (providesIntermediateUpdate = false)"
            ));
        }
        if !resource_path.is_null() && c_str(resource_path).is_none() {
            return Err(format!(
                "resourcePath {:?} is not UTF-8",
                CStr::from_ptr(resource_path).to_string_lossy()
            ));
        }
        let path = c_str(resource_path)
            .filter(|p| !p.is_empty())
            .map(str::to_owned);
        let ctx = InstantiateContext {
            instance_name: name.to_owned(),
            resources: path.as_ref().map(PathBuf::from),
            resource_location: path,
        };
        let model = M::instantiate(&ctx, &log)?;
        Ok(Instance {
            magic: tag::<M>(INSTANCE_MAGIC),
            state: State::Instantiated,
            log: Logger::new_fmi3(log_message, env, name, logging_on != 0),
            ctx,
            start_time: 0.0,
            stop_time: None,
            time: 0.0,
            derivatives: vec![0.0; M::fmi3_variables().input_derivatives.len()],
            strings: Vec::new(),
            model,
        })
    }));
    match result {
        Ok(Ok(inst)) => {
            inst.log.event("instantiated (FMI 3.0 Co-Simulation)");
            Box::into_raw(Box::new(inst)) as fmi3Instance
        }
        Ok(Err(msg)) => {
            log.error(&format!("{F}: {msg}"));
            std::ptr::null_mut()
        }
        Err(p) => {
            log.error(&format!("{F}: internal error: {}", panic_text(&*p)));
            std::ptr::null_mut()
        }
    }
}

/// # Safety
/// `c` must be null or an instance returned by [`instantiate_co_simulation`] of the same model, not yet freed.
pub unsafe fn free_instance<M: Model>(c: fmi3Instance) {
    if let Some(inst) = instance::<M>(c) {
        inst.magic = 0;
        let boxed = Box::from_raw(inst as *mut Instance<M>);
        let _ = catch_unwind(AssertUnwindSafe(move || drop(boxed)));
    }
}

/// # Safety
/// FMI 3.0 `fmi3SetDebugLogging`.
pub unsafe fn set_debug_logging<M: Model>(
    c: fmi3Instance,
    on: fmi3Boolean,
    n: usize,
    categories: *const fmi3String,
) -> fmi3Status {
    const F: &str = "fmi3SetDebugLogging";
    call::<M>(c, F, ANY, |inst| {
        if n == 0 {
            inst.log.set_all(on != 0);
            return fmi3OK;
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
        for name in names {
            inst.log.set_category(name, on != 0);
        }
        fmi3OK
    })
}

/// # Safety
/// FMI 3.0 `fmi3EnterInitializationMode` (which takes the experiment's times, as fmi2SetupExperiment did).
pub unsafe fn enter_initialization_mode<M: Model>(
    c: fmi3Instance,
    _tolerance_defined: fmi3Boolean,
    _tolerance: f64,
    start_time: f64,
    stop_time_defined: fmi3Boolean,
    stop_time: f64,
) -> fmi3Status {
    const F: &str = "fmi3EnterInitializationMode";
    call::<M>(c, F, Instantiated.bit(), |inst| {
        if !start_time.is_finite() {
            return fail(inst, F, &format!("startTime {start_time} is not finite"));
        }
        if stop_time_defined != 0 && !(stop_time.is_finite() && stop_time >= start_time) {
            return fail(
                inst,
                F,
                &format!(
                    "stopTime {stop_time} is not a finite time at or after startTime {start_time}"
                ),
            );
        }
        inst.start_time = start_time;
        inst.time = start_time;
        inst.stop_time = (stop_time_defined != 0).then_some(stop_time);
        inst.state = InitializationMode;
        fmi3OK
    })
}

/// # Safety
/// FMI 3.0 `fmi3ExitInitializationMode`: without Event Mode, straight to Step Mode.
pub unsafe fn exit_initialization_mode<M: Model>(c: fmi3Instance) -> fmi3Status {
    const F: &str = "fmi3ExitInitializationMode";
    call::<M>(c, F, InitializationMode.bit(), |inst| {
        match inst.model.exit_initialization(inst.start_time, &inst.log) {
            Ok(()) => {
                inst.state = StepMode;
                inst.time = inst.start_time;
                inst.log
                    .event(&format!("initialized at t = {}", inst.start_time));
                fmi3OK
            }
            Err(msg) => {
                inst.state = State::Error;
                fail(inst, F, &msg)
            }
        }
    })
}

/// # Safety
/// FMI 3.0 `fmi3EnterEventMode`, `fmi3EnterStepMode`, `fmi3EvaluateDiscreteStates`, `fmi3UpdateDiscreteStates`:
/// the functions of Event Mode, which these FMUs do not have.
pub unsafe fn no_event_mode<M: Model>(c: fmi3Instance, func: &str) -> fmi3Status {
    call::<M>(c, func, ANY, |inst| {
        fail(
            inst,
            func,
            "this FMU has no Event Mode (hasEventMode = false): fmi3ExitInitializationMode enters Step Mode directly",
        )
    })
}

/// # Safety
/// A function whose capability flag is false in modelDescription.xml (`what` says which), refused with fmi3Error.
pub unsafe fn not_provided<M: Model>(c: fmi3Instance, func: &str, what: &str) -> fmi3Status {
    call::<M>(c, func, ANY, |inst| {
        fail(inst, func, &format!("not provided: {what}"))
    })
}

/// # Safety
/// FMI 3.0 `fmi3Terminate`.
pub unsafe fn terminate<M: Model>(c: fmi3Instance) -> fmi3Status {
    const F: &str = "fmi3Terminate";
    call::<M>(c, F, mask(&[StepMode, StepDiscarded]), |inst| {
        match inst.model.terminate(&inst.log) {
            Ok(()) => {
                inst.state = Terminated;
                inst.log.event("terminated");
                fmi3OK
            }
            Err(msg) => {
                inst.state = State::Error;
                fail(inst, F, &msg)
            }
        }
    })
}

/// # Safety
/// FMI 3.0 `fmi3Reset`.
pub unsafe fn reset<M: Fmi3>(c: fmi3Instance) -> fmi3Status {
    call::<M>(c, "fmi3Reset", ANY, |inst| {
        match M::instantiate(&inst.ctx, &inst.log) {
            Ok(m) => {
                inst.model = m;
                inst.state = Instantiated;
                inst.start_time = 0.0;
                inst.stop_time = None;
                inst.time = 0.0;
                inst.derivatives.iter_mut().for_each(|d| *d = 0.0);
                inst.log.event("reset");
                fmi3OK
            }
            Err(msg) => {
                inst.state = State::Error;
                fail(inst, "fmi3Reset", &msg)
            }
        }
    })
}

fn set_phase(s: State) -> SetPhase {
    match s {
        Instantiated => SetPhase::Instantiated,
        InitializationMode => SetPhase::Initialization,
        _ => SetPhase::Stepping,
    }
}

fn fmi3_type_name(ty: VarType) -> &'static str {
    match ty {
        VarType::Real => "Float64",
        VarType::Integer => "Int32",
        VarType::Boolean => "Boolean",
        VarType::String => "String",
    }
}

/// What a value reference names, among all FMI 3.0 variables.
fn describe<M: Fmi3>(vr: u32) -> Option<String> {
    let x = M::fmi3_variables();
    if vr == x.time_vr {
        return Some("time is Float64".into());
    }
    if let Some((_, d)) = x.input_derivative(vr) {
        return Some(format!("{} is Float64", d.name));
    }
    M::description()
        .variables
        .iter()
        .find(|v| v.vr == vr)
        .map(|v| format!("{} is {}", v.name, fmi3_type_name(v.ty)))
}

#[cold]
fn no_variable<M: Fmi3>(inst: &Instance<M>, func: &str, vr: u32, ty_name: &str) -> fmi3Status {
    let hint = describe::<M>(vr)
        .map(|d| format!(" ({d})"))
        .unwrap_or_default();
    fail(
        inst,
        func,
        &format!("no {ty_name} variable has value reference {vr}{hint}"),
    )
}

/// The pointer and count checks every get and set makes; `Ok(false)` when there is nothing to do.
#[inline]
fn check_arrays<M: Model>(
    inst: &Instance<M>,
    func: &str,
    n: usize,
    vr: *const u32,
    values: *const c_void,
    n_values: usize,
) -> Result<bool, fmi3Status> {
    if n > 0 && (vr.is_null() || values.is_null()) {
        return Err(fail(
            inst,
            func,
            &format!("null pointer for value references or values (nValueReferences = {n})"),
        ));
    }
    if n_values != n {
        return Err(fail(
            inst,
            func,
            &format!("nValues {n_values} is not nValueReferences {n} (every variable is a scalar)"),
        ));
    }
    Ok(n > 0)
}

/// A value reference of a Float64 call.
enum Float64Target {
    Time,
    Derivative(usize, u32),
    Table(&'static Var),
}

#[inline]
fn float64_target<M: Fmi3>(
    inst: &Instance<M>,
    func: &str,
    vr: u32,
) -> Result<Float64Target, fmi3Status> {
    if let Some(v) = M::description().variable(vr, VarType::Real) {
        return Ok(Float64Target::Table(v));
    }
    let x = M::fmi3_variables();
    if vr == x.time_vr {
        return Ok(Float64Target::Time);
    }
    match x.input_derivative(vr) {
        Some((i, d)) => Ok(Float64Target::Derivative(i, d.of)),
        None => Err(no_variable(inst, func, vr, "Float64")),
    }
}

#[inline]
unsafe fn get_values<M: Fmi3, T>(
    c: fmi3Instance,
    func: &str,
    vr: *const fmi3ValueReference,
    n: usize,
    values: *mut T,
    n_values: usize,
    read: impl Fn(&mut Instance<M>, u32) -> Result<T, fmi3Status>,
) -> fmi3Status {
    call::<M>(c, func, GETTABLE, |inst| {
        match check_arrays(inst, func, n, vr, values as *const c_void, n_values) {
            Err(s) => return s,
            Ok(false) => return fmi3OK,
            Ok(true) => {}
        }
        let vrs = std::slice::from_raw_parts(vr, n);
        let out = std::slice::from_raw_parts_mut(values, n);
        for (o, &r) in out.iter_mut().zip(vrs) {
            match read(inst, r) {
                Ok(v) => *o = v,
                Err(s) => return s,
            }
        }
        fmi3OK
    })
}

/// # Safety
/// FMI 3.0 `fmi3GetFloat64`.
pub unsafe fn get_float64<M: Fmi3>(
    c: fmi3Instance,
    vr: *const u32,
    n: usize,
    v: *mut f64,
    nv: usize,
) -> fmi3Status {
    const F: &str = "fmi3GetFloat64";
    get_values::<M, f64>(c, F, vr, n, v, nv, |i, r| {
        Ok(match float64_target(i, F, r)? {
            Float64Target::Table(_) => i.model.get_real(r),
            Float64Target::Time => i.time,
            Float64Target::Derivative(k, _) => i.derivatives[k],
        })
    })
}

fn lookup<M: Fmi3>(
    inst: &Instance<M>,
    func: &str,
    vr: u32,
    ty: VarType,
) -> Result<&'static Var, fmi3Status> {
    M::description()
        .variable(vr, ty)
        .ok_or_else(|| no_variable(inst, func, vr, fmi3_type_name(ty)))
}

/// # Safety
/// FMI 3.0 `fmi3GetInt32`.
pub unsafe fn get_int32<M: Fmi3>(
    c: fmi3Instance,
    vr: *const u32,
    n: usize,
    v: *mut i32,
    nv: usize,
) -> fmi3Status {
    const F: &str = "fmi3GetInt32";
    get_values::<M, i32>(c, F, vr, n, v, nv, |i, r| {
        lookup(i, F, r, VarType::Integer)?;
        Ok(i.model.get_integer(r))
    })
}

/// # Safety
/// FMI 3.0 `fmi3GetBoolean`.
pub unsafe fn get_boolean<M: Fmi3>(
    c: fmi3Instance,
    vr: *const u32,
    n: usize,
    v: *mut fmi3Boolean,
    nv: usize,
) -> fmi3Status {
    const F: &str = "fmi3GetBoolean";
    get_values::<M, fmi3Boolean>(c, F, vr, n, v, nv, |i, r| {
        lookup(i, F, r, VarType::Boolean)?;
        Ok(i.model.get_boolean(r) as fmi3Boolean)
    })
}

/// # Safety
/// FMI 3.0 `fmi3GetString`.
pub unsafe fn get_string<M: Fmi3>(
    c: fmi3Instance,
    vr: *const u32,
    n: usize,
    v: *mut fmi3String,
    nv: usize,
) -> fmi3Status {
    const F: &str = "fmi3GetString";
    if let Some(inst) = instance::<M>(c) {
        inst.strings.clear();
    }
    get_values::<M, fmi3String>(c, F, vr, n, v, nv, |i, r| {
        lookup(i, F, r, VarType::String)?;
        let s = CString::new(i.model.get_string(r).replace('\0', "")).unwrap_or_default();
        let p = s.as_ptr();
        i.strings.push(s);
        Ok(p)
    })
}

/// Checks every (vr, value) of a set call against the table and the model before applying any.
#[allow(clippy::too_many_arguments)]
#[inline]
unsafe fn set_values<M: Fmi3, T: Copy>(
    c: fmi3Instance,
    func: &str,
    ty: VarType,
    vr: *const fmi3ValueReference,
    n: usize,
    values: *const T,
    n_values: usize,
    check: impl Fn(&Var, T) -> Result<(), String>,
    model_check: impl Fn(&M, u32, T) -> Result<(), String>,
    apply: impl Fn(&mut M, u32, T) -> Result<(), String>,
) -> fmi3Status {
    call::<M>(c, func, SETTABLE, |inst| {
        match check_arrays(inst, func, n, vr, values as *const c_void, n_values) {
            Err(s) => return s,
            Ok(false) => return fmi3OK,
            Ok(true) => {}
        }
        let vrs = std::slice::from_raw_parts(vr, n);
        let vals = std::slice::from_raw_parts(values, n);
        let phase = set_phase(inst.state);
        for (&r, &v) in vrs.iter().zip(vals) {
            let var = match lookup(inst, func, r, ty) {
                Ok(var) => var,
                Err(s) => return s,
            };
            if let Err(s) = settable(inst, func, var, phase) {
                return s;
            }
            if let Err(msg) = check(var, v).and_then(|()| model_check(&inst.model, r, v)) {
                return fail(inst, func, &format!("{}: {msg}", var.name));
            }
        }
        for (&r, &v) in vrs.iter().zip(vals) {
            if let Err(msg) = apply(&mut inst.model, r, v) {
                inst.state = State::Error;
                return fail(
                    inst,
                    func,
                    &format!("internal error: the model refused a value it had accepted: {msg}"),
                );
            }
        }
        fmi3OK
    })
}

fn settable<M: Model>(
    inst: &Instance<M>,
    func: &str,
    var: &Var,
    phase: SetPhase,
) -> Result<(), fmi3Status> {
    if var.settable_in(phase) {
        return Ok(());
    }
    Err(fail(
        inst,
        func,
        &format!(
            "{} ({} {}) cannot be set in state {}",
            var.name,
            var.variability.xml_name(),
            var.causality.xml_name(),
            inst.state.name()
        ),
    ))
}

/// # Safety
/// FMI 3.0 `fmi3SetFloat64`; a `der(...)` input is passed to the model as an input derivative of order 1.
pub unsafe fn set_float64<M: Fmi3>(
    c: fmi3Instance,
    vr: *const u32,
    n: usize,
    v: *const f64,
    nv: usize,
) -> fmi3Status {
    const F: &str = "fmi3SetFloat64";
    call::<M>(c, F, SETTABLE, |inst| {
        match check_arrays(inst, F, n, vr, v as *const c_void, nv) {
            Err(s) => return s,
            Ok(false) => return fmi3OK,
            Ok(true) => {}
        }
        let vrs = std::slice::from_raw_parts(vr, n);
        let vals = std::slice::from_raw_parts(v, n);
        let phase = set_phase(inst.state);
        let mut targets = Vec::with_capacity(n);
        for (&r, &x) in vrs.iter().zip(vals) {
            let t = match float64_target(inst, F, r) {
                Ok(t) => t,
                Err(s) => return s,
            };
            match &t {
                Float64Target::Time => {
                    return fail(
                        inst,
                        F,
                        "time is the independent variable and cannot be set",
                    )
                }
                Float64Target::Derivative(k, of) => {
                    let name = M::fmi3_variables().input_derivatives[*k].name;
                    if !x.is_finite() {
                        return fail(inst, F, &format!("{name}: value {x} is not finite"));
                    }
                    if let Err(msg) = inst.model.accepts_input_derivative(*of, 1) {
                        return fail(inst, F, &format!("{name}: {msg}"));
                    }
                }
                Float64Target::Table(var) => {
                    if let Err(s) = settable(inst, F, var, phase) {
                        return s;
                    }
                    if let Err(msg) = var.check_real(x).and_then(|()| inst.model.check_real(r, x)) {
                        return fail(inst, F, &format!("{}: {msg}", var.name));
                    }
                }
            }
            targets.push(t);
        }
        for (t, (&r, &x)) in targets.into_iter().zip(vrs.iter().zip(vals)) {
            match t {
                Float64Target::Table(_) => {
                    if let Err(msg) = inst.model.set_real(r, x) {
                        inst.state = State::Error;
                        return fail(
                            inst,
                            F,
                            &format!(
                                "internal error: the model refused a value it had accepted: {msg}"
                            ),
                        );
                    }
                }
                Float64Target::Derivative(k, of) => {
                    inst.model.set_real_input_derivative(of, 1, x);
                    inst.derivatives[k] = x;
                }
                Float64Target::Time => unreachable!("refused above"),
            }
        }
        fmi3OK
    })
}

/// # Safety
/// FMI 3.0 `fmi3SetInt32`.
pub unsafe fn set_int32<M: Fmi3>(
    c: fmi3Instance,
    vr: *const u32,
    n: usize,
    v: *const i32,
    nv: usize,
) -> fmi3Status {
    set_values::<M, i32>(
        c,
        "fmi3SetInt32",
        VarType::Integer,
        vr,
        n,
        v,
        nv,
        |var, x| var.check_integer(i64::from(x)),
        |m, r, x| m.check_integer(r, x),
        |m, r, x| m.set_integer(r, x),
    )
}

/// # Safety
/// FMI 3.0 `fmi3SetBoolean`.
pub unsafe fn set_boolean<M: Fmi3>(
    c: fmi3Instance,
    vr: *const u32,
    n: usize,
    v: *const fmi3Boolean,
    nv: usize,
) -> fmi3Status {
    set_values::<M, fmi3Boolean>(
        c,
        "fmi3SetBoolean",
        VarType::Boolean,
        vr,
        n,
        v,
        nv,
        |_, _| Ok(()),
        |m, r, x| m.check_boolean(r, x != 0),
        |m, r, x| m.set_boolean(r, x != 0),
    )
}

/// # Safety
/// FMI 3.0 `fmi3SetString`.
pub unsafe fn set_string<M: Fmi3>(
    c: fmi3Instance,
    vr: *const u32,
    n: usize,
    v: *const fmi3String,
    nv: usize,
) -> fmi3Status {
    set_values::<M, fmi3String>(
        c,
        "fmi3SetString",
        VarType::String,
        vr,
        n,
        v,
        nv,
        |_, p| match c_str(p) {
            Some(_) => Ok(()),
            None => Err("string is null or not UTF-8".into()),
        },
        |m, r, p| m.check_string(r, c_str(p).unwrap_or("")),
        |m, r, p| m.set_string(r, c_str(p).unwrap_or("")),
    )
}

/// # Safety
/// The get and set functions of the types no variable of these FMUs has (Float32, Int8 ... UInt64, Binary,
/// Clock): an empty call succeeds, any value reference is refused naming what it is.
pub unsafe fn no_such_type<M: Fmi3>(
    c: fmi3Instance,
    func: &str,
    ty_name: &str,
    vr: *const u32,
    n: usize,
    allowed_in: u8,
) -> fmi3Status {
    call::<M>(c, func, allowed_in, |inst| {
        if n == 0 {
            return fmi3OK;
        }
        if vr.is_null() {
            return fail(
                inst,
                func,
                &format!("valueReferences is null (nValueReferences = {n})"),
            );
        }
        no_variable(inst, func, *vr, ty_name)
    })
}

/// The states in which variables may be read and written, for [`no_such_type`].
pub const GET_STATES: u8 = GETTABLE;
pub const SET_STATES: u8 = SETTABLE;

/// # Safety
/// FMI 3.0 `fmi3GetOutputDerivatives` (`maxOutputDerivativeOrder = 0`).
pub unsafe fn get_output_derivatives<M: Model>(c: fmi3Instance, n: usize) -> fmi3Status {
    const F: &str = "fmi3GetOutputDerivatives";
    call::<M>(
        c,
        F,
        mask(&[StepMode, StepDiscarded, Terminated, Error]),
        |inst| {
            if n == 0 {
                return fmi3OK;
            }
            fail(
                inst,
                F,
                "output derivatives are not provided (maxOutputDerivativeOrder = 0)",
            )
        },
    )
}

/// # Safety
/// FMI 3.0 `fmi3DoStep`. The step is synchronous and never ends early or asks for event handling.
#[allow(clippy::too_many_arguments)]
pub unsafe fn do_step<M: Model>(
    c: fmi3Instance,
    t: f64,
    h: f64,
    _no_set_prior: fmi3Boolean,
    event_handling_needed: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
    early_return: *mut fmi3Boolean,
    last_successful_time: *mut f64,
) -> fmi3Status {
    const F: &str = "fmi3DoStep";
    call::<M>(c, F, StepMode.bit(), |inst| {
        if event_handling_needed.is_null()
            || terminate_simulation.is_null()
            || early_return.is_null()
            || last_successful_time.is_null()
        {
            return fail(
                inst,
                F,
                "null pointer for eventHandlingNeeded, terminateSimulation, earlyReturn or lastSuccessfulTime",
            );
        }
        *event_handling_needed = fmi3False;
        *terminate_simulation = fmi3False;
        *early_return = fmi3False;
        *last_successful_time = inst.time;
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
                &format!(
                    "currentCommunicationPoint {t} is not the FMU's time {} (steps must be contiguous)",
                    inst.time
                ),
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
                *last_successful_time = inst.time;
                fmi3OK
            }
            Err(StepError::Discard(msg)) => {
                inst.state = StepDiscarded;
                inst.log.log(Category::Discard, &format!("{F}: {msg}"));
                fmi3Discard
            }
            Err(StepError::Error(msg)) => {
                inst.state = State::Error;
                fail(inst, F, &msg)
            }
        }
    })
}

/// An FMU state: the layer's own fields and the model's bytes.
#[repr(C)]
struct Snapshot {
    magic: u64,
    state: State,
    start_time: f64,
    stop_time: Option<f64>,
    time: f64,
    derivatives: Vec<f64>,
    model: Vec<u8>,
}

fn take_snapshot<M: Model>(inst: &Instance<M>) -> Result<Snapshot, String> {
    Ok(Snapshot {
        magic: tag::<M>(SNAPSHOT_MAGIC),
        state: inst.state,
        start_time: inst.start_time,
        stop_time: inst.stop_time,
        time: inst.time,
        derivatives: inst.derivatives.clone(),
        model: inst.model.save_state()?,
    })
}

unsafe fn snapshot_ref<'a, M: Model>(s: fmi3FMUState) -> Option<&'a mut Snapshot> {
    if s.is_null() {
        return None;
    }
    let snap = &mut *(s as *mut Snapshot);
    (snap.magic == tag::<M>(SNAPSHOT_MAGIC)).then_some(snap)
}

/// # Safety
/// FMI 3.0 `fmi3GetFMUState`.
pub unsafe fn get_fmu_state<M: Model>(c: fmi3Instance, out: *mut fmi3FMUState) -> fmi3Status {
    const F: &str = "fmi3GetFMUState";
    call::<M>(c, F, ANY, |inst| {
        if out.is_null() {
            return fail(inst, F, "FMUState pointer is null");
        }
        let snap = match take_snapshot(inst) {
            Ok(s) => s,
            Err(msg) => return fail(inst, F, &msg),
        };
        match snapshot_ref::<M>(*out) {
            Some(existing) => *existing = snap,
            None => *out = Box::into_raw(Box::new(snap)) as fmi3FMUState,
        }
        fmi3OK
    })
}

/// # Safety
/// FMI 3.0 `fmi3SetFMUState`.
pub unsafe fn set_fmu_state<M: Model>(c: fmi3Instance, s: fmi3FMUState) -> fmi3Status {
    const F: &str = "fmi3SetFMUState";
    call::<M>(c, F, ANY, |inst| {
        let Some(snap) = snapshot_ref::<M>(s) else {
            return fail(inst, F, "FMUState is null or was not made by this FMU");
        };
        if snap.derivatives.len() != inst.derivatives.len() {
            return fail(inst, F, "FMUState was not made by this FMU");
        }
        if let Err(msg) = inst.model.restore_state(&snap.model) {
            return fail(inst, F, &msg);
        }
        inst.state = snap.state;
        inst.start_time = snap.start_time;
        inst.stop_time = snap.stop_time;
        inst.time = snap.time;
        inst.derivatives.clone_from(&snap.derivatives);
        fmi3OK
    })
}

/// # Safety
/// FMI 3.0 `fmi3FreeFMUState`.
pub unsafe fn free_fmu_state<M: Model>(c: fmi3Instance, s: *mut fmi3FMUState) -> fmi3Status {
    const F: &str = "fmi3FreeFMUState";
    call::<M>(c, F, ANY, |inst| {
        if s.is_null() {
            return fail(inst, F, "FMUState pointer is null");
        }
        if (*s).is_null() {
            return fmi3OK;
        }
        if snapshot_ref::<M>(*s).is_none() {
            return fail(inst, F, "FMUState was not made by this FMU");
        }
        let mut boxed = Box::from_raw(*s as *mut Snapshot);
        boxed.magic = 0;
        drop(boxed);
        *s = std::ptr::null_mut();
        fmi3OK
    })
}

fn serialize(snap: &Snapshot, token: &str) -> Vec<u8> {
    let mut b = Vec::with_capacity(80 + 8 * snap.derivatives.len() + snap.model.len());
    b.extend_from_slice(SERIAL_MAGIC);
    b.extend_from_slice(&(token.len() as u32).to_le_bytes());
    b.extend_from_slice(token.as_bytes());
    b.push(snap.state as u8);
    b.extend_from_slice(&snap.start_time.to_le_bytes());
    b.push(snap.stop_time.is_some() as u8);
    b.extend_from_slice(&snap.stop_time.unwrap_or(0.0).to_le_bytes());
    b.extend_from_slice(&snap.time.to_le_bytes());
    b.extend_from_slice(&(snap.derivatives.len() as u32).to_le_bytes());
    for d in &snap.derivatives {
        b.extend_from_slice(&d.to_le_bytes());
    }
    b.extend_from_slice(&(snap.model.len() as u64).to_le_bytes());
    b.extend_from_slice(&snap.model);
    b
}

fn deserialize<M: Model>(bytes: &[u8], token: &str, n_der: usize) -> Result<Snapshot, String> {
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
        fn u32(&mut self) -> Result<usize, String> {
            Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()) as usize)
        }
    }
    let mut r = R(bytes);
    if r.take(8)? != SERIAL_MAGIC {
        return Err("bytes are not a serialized hevsim FMI 3.0 FMU state".into());
    }
    let n = r.u32()?;
    let g = r.take(n)?;
    if g != token.as_bytes() {
        return Err(format!(
            "serialized state belongs to instantiation token {}, not {token}",
            String::from_utf8_lossy(g)
        ));
    }
    let code = r.take(1)?[0];
    let state = ALL_STATES
        .into_iter()
        .find(|s| *s as u8 == code)
        .ok_or("serialized FMU state has an unknown state code")?;
    let start_time = r.f64()?;
    let has_stop = r.take(1)?[0] != 0;
    let stop = r.f64()?;
    let time = r.f64()?;
    if r.u32()? != n_der {
        return Err("serialized FMU state has the wrong number of input derivatives".into());
    }
    let derivatives = (0..n_der).map(|_| r.f64()).collect::<Result<Vec<_>, _>>()?;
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
        derivatives,
        model,
    })
}

/// # Safety
/// FMI 3.0 `fmi3SerializedFMUStateSize`.
pub unsafe fn serialized_fmu_state_size<M: Fmi3>(
    c: fmi3Instance,
    s: fmi3FMUState,
    size: *mut usize,
) -> fmi3Status {
    const F: &str = "fmi3SerializedFMUStateSize";
    call::<M>(c, F, ANY, |inst| {
        let Some(snap) = snapshot_ref::<M>(s) else {
            return fail(inst, F, "FMUState is null or was not made by this FMU");
        };
        if size.is_null() {
            return fail(inst, F, "size pointer is null");
        }
        *size = serialize(snap, &token::<M>()).len();
        fmi3OK
    })
}

/// # Safety
/// FMI 3.0 `fmi3SerializeFMUState`.
pub unsafe fn serialize_fmu_state<M: Fmi3>(
    c: fmi3Instance,
    s: fmi3FMUState,
    out: *mut fmi3Byte,
    size: usize,
) -> fmi3Status {
    const F: &str = "fmi3SerializeFMUState";
    call::<M>(c, F, ANY, |inst| {
        let Some(snap) = snapshot_ref::<M>(s) else {
            return fail(inst, F, "FMUState is null or was not made by this FMU");
        };
        if out.is_null() {
            return fail(inst, F, "serializedState pointer is null");
        }
        let bytes = serialize(snap, &token::<M>());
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
        std::ptr::copy_nonoverlapping(bytes.as_ptr(), out, bytes.len());
        fmi3OK
    })
}

/// # Safety
/// FMI 3.0 `fmi3DeserializeFMUState`.
pub unsafe fn deserialize_fmu_state<M: Fmi3>(
    c: fmi3Instance,
    bytes: *const fmi3Byte,
    size: usize,
    out: *mut fmi3FMUState,
) -> fmi3Status {
    const F: &str = "fmi3DeserializeFMUState";
    call::<M>(c, F, ANY, |inst| {
        if bytes.is_null() || out.is_null() {
            return fail(inst, F, "serializedState or FMUState pointer is null");
        }
        let data = std::slice::from_raw_parts(bytes, size);
        let snap = match deserialize::<M>(data, &token::<M>(), inst.derivatives.len()) {
            Ok(s) => s,
            Err(msg) => return fail(inst, F, &msg),
        };
        match snapshot_ref::<M>(*out) {
            Some(existing) => *existing = snap,
            None => *out = Box::into_raw(Box::new(snap)) as fmi3FMUState,
        }
        fmi3OK
    })
}

/// # Safety
/// `fmi3InstantiateModelExchange` and `fmi3InstantiateScheduledExecution`: these FMUs are Co-Simulation only, so
/// the call is logged and no instance is made.
pub unsafe fn refuse_interface(
    env: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
    func: &str,
    interface: &str,
) -> fmi3Instance {
    Logger::new_fmi3(log_message, env, "", false).error(&format!(
        "{func}: this FMU supports Co-Simulation only, not {interface}"
    ));
    std::ptr::null_mut()
}
