//! The export layer driven through its generic entry points with a small model, as an importer would call it.

use hevsim_fmi2::entry::{self as e};
use hevsim_fmi2::ffi::*;
use hevsim_fmi2::{
    variables, Capabilities, InstantiateContext, Logger, Model, ModelDescription, StepError, Var,
};
use std::ffi::{CStr, CString};
use std::os::raw::c_void;
use std::sync::Mutex;

variables! {
    mod vr;
    static VARS = {
        U = 0 => Var::real("u").input().start_real(0.0),
        Y = 1 => Var::real("y").output(),
        K = 2 => Var::real("k").parameter().start_real(2.0).range(0.0, 10.0),
        N = 3 => Var::integer("n").output(),
        NAME = 4 => Var::string("label").parameter().start_string("gain"),
        G = 5 => Var::real("g").tunable().start_real(1.0),
    }
}

static MD: ModelDescription = ModelDescription {
    model_name: "Gain",
    model_identifier: "Gain",
    description: "y = k * g * integral of u",
    version: "1",
    author: "test",
    license: "MIT",
    capabilities: Capabilities {
        can_handle_variable_communication_step_size: true,
        can_interpolate_inputs: false,
        max_output_derivative_order: 0,
        can_get_and_set_fmu_state: true,
        can_serialize_fmu_state: true,
    },
    log_categories: hevsim_fmi2::LOG_CATEGORIES,
    default_experiment: None,
    variables: VARS,
    index: hevsim_fmi2::variables::VarIndex::new(),
};

struct Gain {
    u: f64,
    y: f64,
    k: f64,
    g: f64,
    n: i32,
    label: String,
}

impl Model for Gain {
    fn description() -> &'static ModelDescription {
        &MD
    }
    fn instantiate(_: &InstantiateContext, _: &Logger) -> Result<Self, String> {
        Ok(Gain {
            u: 0.0,
            y: 0.0,
            k: 2.0,
            g: 1.0,
            n: 0,
            label: "gain".into(),
        })
    }
    fn get_real(&self, r: u32) -> f64 {
        match r {
            vr::U => self.u,
            vr::Y => self.y,
            vr::K => self.k,
            _ => self.g,
        }
    }
    fn set_real(&mut self, r: u32, v: f64) -> Result<(), String> {
        match r {
            vr::U => self.u = v,
            vr::K => self.k = v,
            _ => self.g = v,
        }
        Ok(())
    }
    fn get_integer(&self, _: u32) -> i32 {
        self.n
    }
    fn get_string(&self, _: u32) -> String {
        self.label.clone()
    }
    fn set_string(&mut self, _: u32, v: &str) -> Result<(), String> {
        self.label = v.into();
        Ok(())
    }
    fn exit_initialization(&mut self, _: f64, _: &Logger) -> Result<(), String> {
        Ok(())
    }
    fn do_step(&mut self, _t: f64, h: f64, _: &Logger) -> Result<(), StepError> {
        if self.u > 1e6 {
            return Err(StepError::Discard("u too large".into()));
        }
        if self.u < -1e6 {
            panic!("deliberate panic");
        }
        self.y += self.k * self.g * self.u * h;
        self.n += 1;
        Ok(())
    }
    fn save_state(&self) -> Result<Vec<u8>, String> {
        let mut b = Vec::new();
        for x in [self.u, self.y, self.k, self.g] {
            b.extend_from_slice(&x.to_le_bytes());
        }
        b.extend_from_slice(&self.n.to_le_bytes());
        Ok(b)
    }
    fn restore_state(&mut self, b: &[u8]) -> Result<(), String> {
        if b.len() != 36 {
            return Err("bad length".into());
        }
        let f = |i: usize| f64::from_le_bytes(b[i * 8..i * 8 + 8].try_into().unwrap());
        (self.u, self.y, self.k, self.g) = (f(0), f(1), f(2), f(3));
        self.n = i32::from_le_bytes(b[32..36].try_into().unwrap());
        Ok(())
    }
}

/// The messages of each test, kept apart by a per-instance environment pointer.
struct Sink(Mutex<Vec<(i32, String, String)>>);

/// Non-variadic, as Python importers declare it; the layer passes the whole message as the format string.
unsafe extern "C" fn plain_logger(
    env: fmi2ComponentEnvironment,
    _name: fmi2String,
    status: fmi2Status,
    cat: fmi2String,
    msg: fmi2String,
) {
    let sink = &*(env as *const Sink);
    let cat = CStr::from_ptr(cat).to_string_lossy().into_owned();
    let msg = CStr::from_ptr(msg).to_string_lossy().into_owned();
    sink.0.lock().unwrap().push((status, cat, msg));
}

type Plain =
    unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String);
type Variadic = unsafe extern "C" fn(
    fmi2ComponentEnvironment,
    fmi2String,
    fmi2Status,
    fmi2String,
    fmi2String,
    ...
);

fn logger() -> fmi2CallbackLogger {
    Some(unsafe { std::mem::transmute::<Plain, Variadic>(plain_logger) })
}

struct Fmu {
    c: fmi2Component,
    sink: Box<Sink>,
    _functions: Box<fmi2CallbackFunctions>,
}

impl Fmu {
    fn new(guid: &str) -> Result<Fmu, Vec<String>> {
        let sink = Box::new(Sink(Mutex::new(Vec::new())));
        let functions = Box::new(fmi2CallbackFunctions {
            logger: logger(),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: &*sink as *const Sink as *mut c_void,
        });
        let name = CString::new("inst").unwrap();
        let guid = CString::new(guid).unwrap();
        let c = unsafe {
            e::instantiate::<Gain>(
                name.as_ptr(),
                fmi2CoSimulation,
                guid.as_ptr(),
                std::ptr::null(),
                &*functions,
                0,
                0,
            )
        };
        if c.is_null() {
            return Err(sink.0.lock().unwrap().iter().map(|m| m.2.clone()).collect());
        }
        Ok(Fmu {
            c,
            sink,
            _functions: functions,
        })
    }
    fn ok() -> Fmu {
        Fmu::new(&MD.guid()).unwrap()
    }
    fn last(&self) -> String {
        self.sink
            .0
            .lock()
            .unwrap()
            .last()
            .map(|m| m.2.clone())
            .unwrap_or_default()
    }
    fn init(&self) {
        unsafe {
            assert_eq!(
                e::setup_experiment::<Gain>(self.c, 0, 0.0, 0.0, 0, 0.0),
                fmi2OK
            );
            assert_eq!(e::enter_initialization_mode::<Gain>(self.c), fmi2OK);
            assert_eq!(e::exit_initialization_mode::<Gain>(self.c), fmi2OK);
        }
    }
    fn set(&self, r: u32, v: f64) -> fmi2Status {
        unsafe { e::set_real::<Gain>(self.c, &r, 1, &v) }
    }
    fn get(&self, r: u32) -> (fmi2Status, f64) {
        let mut v = f64::NAN;
        let s = unsafe { e::get_real::<Gain>(self.c, &r, 1, &mut v) };
        (s, v)
    }
    fn step(&self, t: f64, h: f64) -> fmi2Status {
        unsafe { e::do_step::<Gain>(self.c, t, h, 1) }
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        unsafe { e::free_instance::<Gain>(self.c) }
    }
}

#[test]
fn wrong_guid_and_type_are_refused_with_a_message() {
    let msgs = Fmu::new("{not-the-guid}").err().expect("must fail");
    assert!(
        msgs.iter()
            .any(|m| m.contains("{not-the-guid}") && m.contains(&MD.guid())),
        "{msgs:?}"
    );
    let sink = Sink(Mutex::new(Vec::new()));
    let f = fmi2CallbackFunctions {
        logger: logger(),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: &sink as *const Sink as *mut c_void,
    };
    let (name, guid) = (CString::new("x").unwrap(), CString::new(MD.guid()).unwrap());
    let c = unsafe {
        e::instantiate::<Gain>(
            name.as_ptr(),
            fmi2ModelExchange,
            guid.as_ptr(),
            std::ptr::null(),
            &f,
            0,
            0,
        )
    };
    assert!(c.is_null());
    assert!(sink.0.lock().unwrap()[0].2.contains("Co-Simulation"));
    let c = unsafe {
        e::instantiate::<Gain>(
            name.as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            std::ptr::null(),
            std::ptr::null(),
            0,
            0,
        )
    };
    assert!(c.is_null(), "null callbacks must give NULL, not a crash");
}

#[test]
fn calls_in_the_wrong_state_are_errors_that_change_nothing() {
    let f = Fmu::ok();
    assert_eq!(f.step(0.0, 1.0), fmi2Error);
    assert!(
        f.last().contains("fmi2DoStep") && f.last().contains("instantiated"),
        "{}",
        f.last()
    );
    assert_eq!(
        unsafe { e::exit_initialization_mode::<Gain>(f.c) },
        fmi2Error
    );
    assert_eq!(unsafe { e::terminate::<Gain>(f.c) }, fmi2Error);
    f.init();
    assert_eq!(
        unsafe { e::setup_experiment::<Gain>(f.c, 0, 0.0, 0.0, 0, 0.0) },
        fmi2Error
    );
    assert_eq!(f.set(vr::U, 1.0), fmi2OK);
    assert_eq!(f.step(0.0, 1.0), fmi2OK);
    assert_eq!(f.get(vr::Y), (fmi2OK, 2.0));
    assert_eq!(unsafe { e::terminate::<Gain>(f.c) }, fmi2OK);
    assert_eq!(f.step(1.0, 1.0), fmi2Error);
    assert!(f.last().contains("terminated"));
    assert_eq!(
        f.get(vr::Y),
        (fmi2OK, 2.0),
        "getters are allowed after terminate"
    );
    assert_eq!(unsafe { e::reset::<Gain>(f.c) }, fmi2OK);
    f.init();
    assert_eq!(f.get(vr::Y), (fmi2OK, 0.0), "reset restores start values");
}

#[test]
fn bad_values_and_references_are_rejected_and_named() {
    let f = Fmu::ok();
    assert_eq!(f.set(vr::K, f64::NAN), fmi2Error);
    assert!(
        f.last().contains("k") && f.last().contains("NaN"),
        "{}",
        f.last()
    );
    assert_eq!(f.set(vr::K, 11.0), fmi2Error);
    assert!(f.last().contains("outside"), "{}", f.last());
    assert_eq!(f.set(vr::Y, 1.0), fmi2Error, "outputs cannot be set");
    assert!(f.last().contains("y"), "{}", f.last());
    assert_eq!(f.set(99, 1.0), fmi2Error);
    assert!(f.last().contains("99"));
    assert_eq!(f.set(vr::N, 1.0), fmi2Error, "n is Integer, not Real");
    assert!(f.last().contains("n is Integer"), "{}", f.last());
    f.init();
    assert_eq!(f.set(vr::U, f64::INFINITY), fmi2Error);
    assert_eq!(
        f.set(vr::K, 3.0),
        fmi2Error,
        "fixed parameter after initialisation"
    );
    assert!(
        f.last().contains("cannot be set in state stepComplete"),
        "{}",
        f.last()
    );
    assert_eq!(
        f.set(vr::G, 3.0),
        fmi2OK,
        "tunable parameter after initialisation"
    );
    // Null pointers.
    assert_eq!(
        unsafe { e::get_real::<Gain>(f.c, std::ptr::null(), 1, std::ptr::null_mut()) },
        fmi2Error
    );
    assert_eq!(
        unsafe { e::do_step::<Gain>(std::ptr::null_mut(), 0.0, 1.0, 0) },
        fmi2Error
    );
    // An atomic multi-set: the valid first value is not applied when the second is rejected.
    let vrs = [vr::U, vr::U];
    let vals = [5.0, f64::NAN];
    assert_eq!(
        unsafe { e::set_real::<Gain>(f.c, vrs.as_ptr(), 2, vals.as_ptr()) },
        fmi2Error
    );
    assert_eq!(f.get(vr::U), (fmi2OK, 0.0));
}

#[test]
fn step_sizes_and_times_are_checked() {
    let f = Fmu::ok();
    f.init();
    assert_eq!(f.step(0.0, -1.0), fmi2Error);
    assert_eq!(f.step(0.0, 0.0), fmi2Error);
    assert_eq!(f.step(0.0, f64::NAN), fmi2Error);
    assert_eq!(f.step(5.0, 1.0), fmi2Error);
    assert!(f.last().contains("contiguous"), "{}", f.last());
    assert_eq!(f.step(0.0, 1.0), fmi2OK);
    assert_eq!(f.step(1.0, 0.5), fmi2OK);
}

#[test]
fn discard_and_panic_do_not_crash() {
    let f = Fmu::ok();
    f.init();
    f.set(vr::U, 2e6);
    assert_eq!(f.step(0.0, 1.0), fmi2Discard);
    let mut term = 0;
    assert_eq!(
        unsafe { e::get_boolean_status::<Gain>(f.c, fmi2Terminated, &mut term) },
        fmi2OK
    );
    assert_eq!(term, 1);
    let g = Fmu::ok();
    g.init();
    g.set(vr::U, -2e6);
    assert_eq!(g.step(0.0, 1.0), fmi2Error);
    assert!(g.last().contains("deliberate panic"), "{}", g.last());
    assert_eq!(g.step(1.0, 1.0), fmi2Error, "error state after a panic");
    assert_eq!(unsafe { e::reset::<Gain>(g.c) }, fmi2OK);
}

#[test]
fn fmu_state_round_trips_in_memory_and_serialized() {
    let f = Fmu::ok();
    f.init();
    f.set(vr::U, 1.0);
    f.step(0.0, 1.0);
    let mut s: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(unsafe { e::get_fmu_state::<Gain>(f.c, &mut s) }, fmi2OK);
    f.step(1.0, 1.0);
    assert_eq!(f.get(vr::Y).1, 4.0);
    assert_eq!(unsafe { e::set_fmu_state::<Gain>(f.c, s) }, fmi2OK);
    assert_eq!(f.get(vr::Y).1, 2.0);
    assert_eq!(f.step(1.0, 1.0), fmi2OK, "time restored with the state");
    let mut size = 0usize;
    assert_eq!(
        unsafe { e::serialized_fmu_state_size::<Gain>(f.c, s, &mut size) },
        fmi2OK
    );
    let mut buf = vec![0 as fmi2Byte; size];
    assert_eq!(
        unsafe { e::serialize_fmu_state::<Gain>(f.c, s, buf.as_mut_ptr(), size) },
        fmi2OK
    );
    assert_eq!(
        unsafe { e::serialize_fmu_state::<Gain>(f.c, s, buf.as_mut_ptr(), size - 1) },
        fmi2Error
    );
    let g = Fmu::ok();
    let mut s2: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(
        unsafe { e::deserialize_fmu_state::<Gain>(g.c, buf.as_ptr(), size, &mut s2) },
        fmi2OK
    );
    assert_eq!(unsafe { e::set_fmu_state::<Gain>(g.c, s2) }, fmi2OK);
    assert_eq!(g.get(vr::Y).1, 2.0);
    buf[0] ^= 1;
    let mut s3: fmi2FMUstate = std::ptr::null_mut();
    assert_eq!(
        unsafe { e::deserialize_fmu_state::<Gain>(g.c, buf.as_ptr(), size, &mut s3) },
        fmi2Error
    );
    assert_eq!(
        unsafe { e::deserialize_fmu_state::<Gain>(g.c, buf.as_ptr(), 10, &mut s3) },
        fmi2Error
    );
    for st in [&mut s, &mut s2] {
        assert_eq!(unsafe { e::free_fmu_state::<Gain>(f.c, st) }, fmi2OK);
        assert!(st.is_null());
    }
}

#[test]
fn strings_and_logging_categories() {
    let f = Fmu::ok();
    let (r, v) = (vr::NAME, CString::new("renamed 100%").unwrap());
    assert_eq!(
        unsafe { e::set_string::<Gain>(f.c, &r, 1, &v.as_ptr()) },
        fmi2OK
    );
    f.init();
    let mut p: fmi2String = std::ptr::null();
    assert_eq!(unsafe { e::get_string::<Gain>(f.c, &r, 1, &mut p) }, fmi2OK);
    assert_eq!(
        unsafe { CStr::from_ptr(p) }.to_str().unwrap(),
        "renamed 100%"
    );
    let bad = CString::new("logNothing").unwrap();
    assert_eq!(
        unsafe { e::set_debug_logging::<Gain>(f.c, 1, 1, &bad.as_ptr()) },
        fmi2Error
    );
    assert!(f.last().contains("logNothing") && f.last().contains("logEvents"));
    let good = CString::new("logEvents").unwrap();
    assert_eq!(
        unsafe { e::set_debug_logging::<Gain>(f.c, 1, 1, &good.as_ptr()) },
        fmi2OK
    );
    // '%' is doubled so that a printf-style logger prints the message verbatim.
    f.set(99, 0.0);
    assert!(!f.last().contains('%') || f.last().contains("%%"));
}

#[test]
fn instances_are_independent() {
    let (a, b) = (Fmu::ok(), Fmu::ok());
    a.init();
    b.init();
    a.set(vr::U, 1.0);
    b.set(vr::U, 3.0);
    a.step(0.0, 1.0);
    b.step(0.0, 1.0);
    assert_eq!(a.get(vr::Y).1, 2.0);
    assert_eq!(b.get(vr::Y).1, 6.0);
}

#[test]
fn model_description_is_valid_and_guid_follows_the_table() {
    MD.validate().unwrap();
    let xml = MD.xml();
    assert!(xml.contains("<Unknown index=\"2\" dependencies=\"\"/>"));
    assert!(xml.contains(&MD.guid()));
    assert!(xml.contains("causality=\"parameter\" variability=\"fixed\" initial=\"exact\""));
    assert_eq!(
        hevsim_fmi2::entry::resource_path("file:///a/b%20c/"),
        Some("/a/b c/".into())
    );
    assert_eq!(
        hevsim_fmi2::entry::resource_path("file:/x"),
        Some("/x".into())
    );
    assert_eq!(hevsim_fmi2::entry::resource_path("http://x"), None);
}
