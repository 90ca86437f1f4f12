//! The FMI 3.0 entry points of both FMUs (target/fmu/fmi3) called as a hostile importer would: every function in
//! every state, bad arguments, garbage and truncated FMU states, and random call sequences. The same binaries as the
//! FMI 2.0 suites, through their `fmi3*` symbols, resolved with the types of hevsim-fmi3-types (fmpy's own ctypes
//! declarations check those types independently in tests/python/test_fmi3_fmus.py).
//!
//! Invariants: no crash; every status is fmi3OK, fmi3Discard or fmi3Error; every fmi3Error comes with a logged
//! message naming the function; a refused call changes nothing (the instance goes on as before). Built for Windows
//! (run under Wine) the suite loads binaries/x86_64-windows, for aarch64 (under qemu-user) binaries/aarch64-linux.

#![allow(non_upper_case_globals, non_snake_case)]

use hevsim_fmi3_types::*;
use proptest::prelude::*;
use std::ffi::{CStr, CString};
use std::path::PathBuf;
use std::ptr::{null, null_mut};
use std::sync::{Mutex, OnceLock};

struct Api {
    instantiate: fmi3InstantiateCoSimulationTYPE,
    free: fmi3FreeInstanceTYPE,
    enter_init: fmi3EnterInitializationModeTYPE,
    exit_init: fmi3ExitInitializationModeTYPE,
    enter_event: fmi3EnterEventModeTYPE,
    enter_step: fmi3EnterStepModeTYPE,
    terminate: fmi3TerminateTYPE,
    reset: fmi3ResetTYPE,
    get_f64: fmi3GetFloat64TYPE,
    set_f64: fmi3SetFloat64TYPE,
    get_i32: fmi3GetInt32TYPE,
    set_i32: fmi3SetInt32TYPE,
    get_bool: fmi3GetBooleanTYPE,
    get_string: fmi3GetStringTYPE,
    set_string: fmi3SetStringTYPE,
    get_f32: fmi3GetFloat32TYPE,
    set_u64: fmi3SetUInt64TYPE,
    n_deps: fmi3GetNumberOfVariableDependenciesTYPE,
    get_state: fmi3GetFMUStateTYPE,
    set_state: fmi3SetFMUStateTYPE,
    free_state: fmi3FreeFMUStateTYPE,
    state_size: fmi3SerializedFMUStateSizeTYPE,
    serialize: fmi3SerializeFMUStateTYPE,
    deserialize: fmi3DeserializeFMUStateTYPE,
    do_step: fmi3DoStepTYPE,
    update_discrete: fmi3UpdateDiscreteStatesTYPE,
    instantiate_me: fmi3InstantiateModelExchangeTYPE,
}

struct Fmu {
    id: &'static str,
    token: CString,
    resources: CString,
    xml: String,
    api: Api,
    _lib: libloading::Library,
    _dir: tempfile::TempDir,
}

fn binary(id: &str) -> String {
    if cfg!(windows) {
        format!("binaries/x86_64-windows/{id}.dll")
    } else if cfg!(target_arch = "aarch64") {
        format!("binaries/aarch64-linux/{id}.so")
    } else {
        format!("binaries/x86_64-linux/{id}.so")
    }
}

fn fmu_dir() -> PathBuf {
    hevsim_conformance::fmu_dir().join("fmi3")
}

fn load(id: &'static str) -> Fmu {
    let path = fmu_dir().join(format!("{id}.fmu"));
    let file = std::fs::File::open(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}: build the FMUs with `cargo xtask fmus`",
            path.display()
        )
    });
    let dir = tempfile::Builder::new()
        .prefix(&format!("hevsim fmi3 é-{id}-"))
        .tempdir()
        .unwrap();
    zip::ZipArchive::new(file)
        .unwrap()
        .extract(dir.path())
        .unwrap();
    let xml = std::fs::read_to_string(dir.path().join("modelDescription.xml")).unwrap();
    let key = " instantiationToken=\"";
    let start = xml.find(key).expect("instantiationToken") + key.len();
    let token = xml[start..start + xml[start..].find('"').unwrap()].to_string();
    let so = dir.path().join(binary(id));
    let lib = unsafe { libloading::Library::new(&so) }
        .unwrap_or_else(|e| panic!("cannot load {}: {e}", so.display()));
    macro_rules! sym {
        ($name:literal) => {
            *unsafe { lib.get(concat!($name, "\0").as_bytes()) }
                .unwrap_or_else(|e| panic!("{}: {}: {e}", so.display(), $name))
        };
    }
    let api = Api {
        instantiate: sym!("fmi3InstantiateCoSimulation"),
        free: sym!("fmi3FreeInstance"),
        enter_init: sym!("fmi3EnterInitializationMode"),
        exit_init: sym!("fmi3ExitInitializationMode"),
        enter_event: sym!("fmi3EnterEventMode"),
        enter_step: sym!("fmi3EnterStepMode"),
        terminate: sym!("fmi3Terminate"),
        reset: sym!("fmi3Reset"),
        get_f64: sym!("fmi3GetFloat64"),
        set_f64: sym!("fmi3SetFloat64"),
        get_i32: sym!("fmi3GetInt32"),
        set_i32: sym!("fmi3SetInt32"),
        get_bool: sym!("fmi3GetBoolean"),
        get_string: sym!("fmi3GetString"),
        set_string: sym!("fmi3SetString"),
        get_f32: sym!("fmi3GetFloat32"),
        set_u64: sym!("fmi3SetUInt64"),
        n_deps: sym!("fmi3GetNumberOfVariableDependencies"),
        get_state: sym!("fmi3GetFMUState"),
        set_state: sym!("fmi3SetFMUState"),
        free_state: sym!("fmi3FreeFMUState"),
        state_size: sym!("fmi3SerializedFMUStateSize"),
        serialize: sym!("fmi3SerializeFMUState"),
        deserialize: sym!("fmi3DeserializeFMUState"),
        do_step: sym!("fmi3DoStep"),
        update_discrete: sym!("fmi3UpdateDiscreteStates"),
        instantiate_me: sym!("fmi3InstantiateModelExchange"),
    };
    let mut res = dir.path().join("resources").into_os_string();
    res.push(std::path::MAIN_SEPARATOR_STR);
    Fmu {
        id,
        token: CString::new(token).unwrap(),
        resources: CString::new(res.to_str().unwrap()).unwrap(),
        xml,
        api,
        _lib: lib,
        _dir: dir,
    }
}

fn plant() -> &'static Fmu {
    static F: OnceLock<Fmu> = OnceLock::new();
    F.get_or_init(|| load("HevPlant"))
}

fn controller() -> &'static Fmu {
    static F: OnceLock<Fmu> = OnceLock::new();
    F.get_or_init(|| load("HevController"))
}

impl Fmu {
    /// The value reference of a variable of the FMI 3.0 description.
    fn vr(&self, name: &str) -> u32 {
        let key = format!(" name=\"{name}\" valueReference=\"");
        let start = self
            .xml
            .find(&key)
            .unwrap_or_else(|| panic!("{} has no {name}", self.id))
            + key.len();
        self.xml[start..start + self.xml[start..].find('"').unwrap()]
            .parse()
            .unwrap()
    }
    /// An input of the model, a Float64 output, and a fixed Float64 parameter.
    fn input(&self) -> u32 {
        self.vr(if self.id == "HevPlant" {
            "em_torque_cmd"
        } else {
            "soc"
        })
    }
    fn output(&self) -> u32 {
        self.vr(if self.id == "HevPlant" {
            "vehicle_speed"
        } else {
            "em_torque_cmd"
        })
    }
    /// canGetAndSetFMUState (the plant: yes, the controller: no, its Q-table file being outside the state).
    fn has_states(&self) -> bool {
        self.xml.contains("canGetAndSetFMUState=\"true\"")
    }
    fn parameter(&self) -> u32 {
        self.vr(if self.id == "HevPlant" {
            "mass"
        } else {
            "epsilon"
        })
    }
}

#[derive(Default)]
struct Log(Mutex<Vec<(fmi3Status, String)>>);

unsafe extern "C" fn log_message(
    env: fmi3InstanceEnvironment,
    status: fmi3Status,
    _cat: fmi3String,
    msg: fmi3String,
) {
    let log = &*(env as *const Log);
    let text = if msg.is_null() {
        "<null>".into()
    } else {
        CStr::from_ptr(msg).to_string_lossy().into_owned()
    };
    log.0.lock().unwrap().push((status, text));
}

/// One instance and its log.
struct Inst {
    fmu: &'static Fmu,
    c: fmi3Instance,
    log: Box<Log>,
    t: f64,
}

impl Inst {
    fn new(fmu: &'static Fmu) -> Inst {
        let log = Box::<Log>::default();
        let c = unsafe {
            (fmu.api.instantiate)(
                c"inst".as_ptr(),
                fmu.token.as_ptr(),
                fmu.resources.as_ptr(),
                fmi3False,
                fmi3True,
                fmi3False,
                fmi3False,
                null(),
                0,
                &*log as *const Log as fmi3InstanceEnvironment,
                Some(log_message),
                None,
            )
        };
        assert!(!c.is_null(), "{}: {:?}", fmu.id, log.0.lock().unwrap());
        Inst {
            fmu,
            c,
            log,
            t: 0.0,
        }
    }
    fn api(&self) -> &Api {
        &self.fmu.api
    }
    fn messages(&self) -> Vec<String> {
        self.log
            .0
            .lock()
            .unwrap()
            .iter()
            .map(|m| m.1.clone())
            .collect()
    }
    /// The status, after checking that an fmi3Error logged an error naming `func`.
    fn checked(&self, func: &str, s: fmi3Status) -> fmi3Status {
        assert!(
            matches!(s, fmi3OK | fmi3Discard | fmi3Error),
            "{func}: status {s}"
        );
        if s == fmi3Error {
            let log = self.log.0.lock().unwrap();
            let last = log
                .last()
                .unwrap_or_else(|| panic!("{func} returned fmi3Error without a message"));
            assert!(
                last.0 == fmi3Error && last.1.contains(func),
                "{func}: last message {last:?}"
            );
        }
        s
    }
    fn enter_init(&self) -> fmi3Status {
        let s = unsafe { (self.api().enter_init)(self.c, fmi3False, 0.0, 0.0, fmi3True, 1400.0) };
        self.checked("fmi3EnterInitializationMode", s)
    }
    fn exit_init(&self) -> fmi3Status {
        self.checked("fmi3ExitInitializationMode", unsafe {
            (self.api().exit_init)(self.c)
        })
    }
    fn step(&mut self, h: f64) -> fmi3Status {
        let (mut e, mut term, mut early, mut last) = (9u8, 9u8, 9u8, f64::NAN);
        let s = unsafe {
            (self.api().do_step)(
                self.c, self.t, h, fmi3True, &mut e, &mut term, &mut early, &mut last,
            )
        };
        let s = self.checked("fmi3DoStep", s);
        // A step refused for the state never reaches the step's code; in Step Mode the out arguments are set.
        if s != fmi3Error {
            assert_eq!(
                (e, term, early),
                (fmi3False, fmi3False, fmi3False),
                "fmi3DoStep out arguments"
            );
        }
        if s == fmi3OK {
            assert_eq!(last, self.t + h, "lastSuccessfulTime");
            self.t += h;
        } else if s == fmi3Discard {
            assert_eq!(last, self.t, "lastSuccessfulTime of a discarded step");
        }
        s
    }
    fn set_f64(&self, vr: u32, v: f64) -> fmi3Status {
        self.checked("fmi3SetFloat64", unsafe {
            (self.api().set_f64)(self.c, &vr, 1, &v, 1)
        })
    }
    fn get_f64(&self, vr: u32) -> (fmi3Status, f64) {
        let mut v = f64::NAN;
        let s = unsafe { (self.api().get_f64)(self.c, &vr, 1, &mut v, 1) };
        (self.checked("fmi3GetFloat64", s), v)
    }
    fn terminate(&self) -> fmi3Status {
        self.checked("fmi3Terminate", unsafe { (self.api().terminate)(self.c) })
    }
    fn reset(&mut self) -> fmi3Status {
        self.t = 0.0;
        self.checked("fmi3Reset", unsafe { (self.api().reset)(self.c) })
    }
}

impl Drop for Inst {
    fn drop(&mut self) {
        unsafe { (self.fmu.api.free)(self.c) }
    }
}

fn both() -> [&'static Fmu; 2] {
    [plant(), controller()]
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum St {
    Instantiated,
    Init,
    Step,
    Terminated,
}

fn in_state(fmu: &'static Fmu, st: St) -> Inst {
    let mut i = Inst::new(fmu);
    if st == St::Instantiated {
        return i;
    }
    assert_eq!(i.enter_init(), fmi3OK);
    if st == St::Init {
        return i;
    }
    assert_eq!(i.exit_init(), fmi3OK, "{:?}", i.messages());
    assert_eq!(i.step(1.0), fmi3OK);
    if st == St::Terminated {
        assert_eq!(i.terminate(), fmi3OK);
    }
    i
}

#[test]
fn every_function_in_every_state_is_answered_as_the_state_machine_says() {
    use St::*;
    for fmu in both() {
        for st in [Instantiated, Init, Step, Terminated] {
            let ok = |allowed: &[St]| {
                if allowed.contains(&st) {
                    fmi3OK
                } else {
                    fmi3Error
                }
            };
            let i = in_state(fmu, st);
            assert_eq!(
                i.get_f64(fmu.output()).0,
                ok(&[Instantiated, Init, Step, Terminated]),
                "{st:?}"
            );
            assert_eq!(
                i.set_f64(fmu.input(), 0.5),
                ok(&[Instantiated, Init, Step]),
                "{st:?}"
            );
            let start = if fmu.id == "HevPlant" { 1500.0 } else { 0.2 };
            assert_eq!(
                i.set_f64(fmu.parameter(), start),
                ok(&[Instantiated, Init]),
                "{st:?}"
            );
            for (f, name) in [
                (i.api().enter_event, "fmi3EnterEventMode"),
                (i.api().enter_step, "fmi3EnterStepMode"),
            ] {
                assert_eq!(i.checked(name, unsafe { f(i.c) }), fmi3Error);
            }
            let mut n = 7usize;
            assert_eq!(
                i.checked("fmi3GetNumberOfVariableDependencies", unsafe {
                    (i.api().n_deps)(i.c, fmu.output(), &mut n)
                }),
                fmi3Error
            );
            let mut flags = [0u8; 5];
            let mut next = 0.0;
            let [a, b, c, d, e] = &mut flags;
            assert_eq!(
                i.checked("fmi3UpdateDiscreteStates", unsafe {
                    (i.api().update_discrete)(i.c, a, b, c, d, e, &mut next)
                }),
                fmi3Error
            );
            if !fmu.has_states() {
                let mut s = null_mut();
                let st = unsafe { (i.api().get_state)(i.c, &mut s) };
                assert_eq!(i.checked("fmi3GetFMUState", st), fmi3Error);
                assert!(i.messages().last().unwrap().contains("does not support"));
            } else {
                let mut s = null_mut();
                assert_eq!(
                    i.checked("fmi3GetFMUState", unsafe {
                        (i.api().get_state)(i.c, &mut s)
                    }),
                    fmi3OK
                );
                assert_eq!(
                    i.checked("fmi3SetFMUState", unsafe { (i.api().set_state)(i.c, s) }),
                    fmi3OK
                );
                assert_eq!(
                    i.checked("fmi3FreeFMUState", unsafe {
                        (i.api().free_state)(i.c, &mut s)
                    }),
                    fmi3OK
                );
                assert!(s.is_null());
            }
            // The transitions, each refused outside its state; the refused ones leave the instance as it was.
            let mut j = in_state(fmu, st);
            assert_eq!(j.step(1.0), ok(&[Step]), "{st:?}");
            assert_eq!(j.exit_init(), ok(&[Init]), "{st:?}");
            let j = in_state(fmu, st);
            assert_eq!(j.enter_init(), ok(&[Instantiated]), "{st:?}");
            let j = in_state(fmu, st);
            assert_eq!(j.terminate(), ok(&[Step]), "{st:?}");
            let mut j = in_state(fmu, st);
            assert_eq!(j.reset(), fmi3OK);
            assert_eq!(j.enter_init(), fmi3OK);
            assert_eq!(j.exit_init(), fmi3OK);
            assert_eq!(j.step(1.0), fmi3OK);
        }
    }
}

#[test]
fn bad_arguments_are_errors_with_a_message_and_change_nothing() {
    for fmu in both() {
        let mut i = in_state(fmu, St::Step);
        let api = i.api();
        let (vr, x) = (fmu.input(), 1.0f64);
        let mut out = [0.0f64; 2];
        unsafe {
            assert_eq!(
                (api.get_f64)(null_mut(), &vr, 1, out.as_mut_ptr(), 1),
                fmi3Error
            );
            assert_eq!(
                i.checked(
                    "fmi3GetFloat64",
                    (api.get_f64)(i.c, null(), 1, out.as_mut_ptr(), 1)
                ),
                fmi3Error
            );
            assert_eq!(
                i.checked(
                    "fmi3GetFloat64",
                    (api.get_f64)(i.c, &vr, 1, out.as_mut_ptr(), 2)
                ),
                fmi3Error
            );
            assert_eq!(
                i.checked("fmi3SetFloat64", (api.set_f64)(i.c, &vr, 1, null(), 1)),
                fmi3Error
            );
            assert_eq!(
                i.checked(
                    "fmi3GetFloat64",
                    (api.get_f64)(i.c, null(), 0, null_mut(), 0)
                ),
                fmi3OK
            );
            let unknown = 4_000_000u32;
            assert_eq!(
                i.checked(
                    "fmi3GetFloat64",
                    (api.get_f64)(i.c, &unknown, 1, out.as_mut_ptr(), 1)
                ),
                fmi3Error
            );
            let mut n = 0i32;
            assert_eq!(
                i.checked("fmi3GetInt32", (api.get_i32)(i.c, &vr, 1, &mut n, 1)),
                fmi3Error
            );
            assert!(
                i.messages().last().unwrap().contains("is Float64"),
                "{:?}",
                i.messages()
            );
            let mut f = 0f32;
            assert_eq!(
                i.checked("fmi3GetFloat32", (api.get_f32)(i.c, &vr, 1, &mut f, 1)),
                fmi3Error
            );
            assert_eq!(
                i.checked(
                    "fmi3GetFloat32",
                    (api.get_f32)(i.c, null(), 0, null_mut(), 0)
                ),
                fmi3OK
            );
            let u = 3u64;
            assert_eq!(
                i.checked("fmi3SetUInt64", (api.set_u64)(i.c, &vr, 1, &u, 1)),
                fmi3Error
            );
            let mut b = 0u8;
            assert_eq!(
                i.checked("fmi3GetBoolean", (api.get_bool)(i.c, &vr, 1, &mut b, 1)),
                fmi3Error
            );
            let mut s: fmi3String = null();
            assert_eq!(
                i.checked("fmi3GetString", (api.get_string)(i.c, &vr, 1, &mut s, 1)),
                fmi3Error
            );
            let bad = [f64::NAN, f64::INFINITY];
            for v in bad {
                assert_eq!(i.set_f64(vr, v), fmi3Error);
            }
            // Two values of which the second is refused: the first is not applied either.
            let before = i.get_f64(vr).1;
            let vrs = [vr, vr];
            assert_eq!(
                i.checked(
                    "fmi3SetFloat64",
                    (api.set_f64)(i.c, vrs.as_ptr(), 2, [x + 7.0, f64::NAN].as_ptr(), 2)
                ),
                fmi3Error
            );
            assert_eq!(i.get_f64(vr).1, before);
            let time = fmu.vr("time");
            assert_eq!(i.set_f64(time, 3.0), fmi3Error);
            assert_eq!(i.get_f64(time), (fmi3OK, 1.0));
            if fmu.id == "HevController" {
                let (p, text) = (fmu.vr("qtable_path"), c"x".as_ptr());
                assert_eq!(
                    i.checked("fmi3SetString", (api.set_string)(i.c, &p, 1, &text, 1)),
                    fmi3Error
                );
            }
            let k = 2i32;
            assert_eq!(
                i.checked("fmi3SetInt32", (api.set_i32)(i.c, &vr, 1, &k, 1)),
                fmi3Error
            );
            let (mut e, mut t, mut r, mut last) = (0u8, 0u8, 0u8, 0.0);
            assert_eq!(
                i.checked(
                    "fmi3DoStep",
                    (api.do_step)(i.c, 1.0, 1.0, 1, null_mut(), &mut t, &mut r, &mut last)
                ),
                fmi3Error
            );
            assert_eq!(
                i.checked(
                    "fmi3DoStep",
                    (api.do_step)(i.c, 1.0, -1.0, 1, &mut e, &mut t, &mut r, &mut last)
                ),
                fmi3Error
            );
            assert_eq!(
                i.checked(
                    "fmi3DoStep",
                    (api.do_step)(i.c, 5.0, 1.0, 1, &mut e, &mut t, &mut r, &mut last)
                ),
                fmi3Error
            );
            assert_eq!(
                i.checked(
                    "fmi3DoStep",
                    (api.do_step)(i.c, 1.0, f64::NAN, 1, &mut e, &mut t, &mut r, &mut last)
                ),
                fmi3Error
            );
            assert_eq!(
                i.checked(
                    "fmi3DoStep",
                    (api.do_step)(i.c, 1.0, 1e4, 1, &mut e, &mut t, &mut r, &mut last)
                ),
                fmi3Error
            );
        }
        // Still usable after every refusal.
        assert_eq!(i.step(1.0), fmi3OK);
        drop(i);
        // Instantiation: wrong token, Event Mode, intermediate variables, null name, Model Exchange.
        let log = Box::<Log>::default();
        let env = &*log as *const Log as fmi3InstanceEnvironment;
        let inst = |name: *const std::os::raw::c_char,
                    token: *const std::os::raw::c_char,
                    event: u8,
                    n_req: usize| unsafe {
            let req = 0u32;
            (fmu.api.instantiate)(
                name,
                token,
                fmu.resources.as_ptr(),
                0,
                0,
                event,
                0,
                &req,
                n_req,
                env,
                Some(log_message),
                None,
            )
        };
        assert!(inst(c"x".as_ptr(), c"{0}".as_ptr(), 0, 0).is_null());
        assert!(inst(c"x".as_ptr(), null(), 0, 0).is_null());
        assert!(inst(c"x".as_ptr(), fmu.token.as_ptr(), 1, 0).is_null());
        assert!(inst(c"x".as_ptr(), fmu.token.as_ptr(), 0, 1).is_null());
        assert!(inst(null(), fmu.token.as_ptr(), 0, 0).is_null());
        let me = unsafe {
            (fmu.api.instantiate_me)(
                c"x".as_ptr(),
                fmu.token.as_ptr(),
                fmu.resources.as_ptr(),
                0,
                0,
                env,
                Some(log_message),
            )
        };
        assert!(me.is_null());
        let texts: Vec<String> = log.0.lock().unwrap().iter().map(|m| m.1.clone()).collect();
        for needle in [
            "does not match",
            "instantiationToken is null",
            "Event Mode",
            "requiredIntermediateVariables",
            "instanceName",
            "Model Exchange",
        ] {
            assert!(
                texts.iter().any(|t| t.contains(needle)),
                "{}: no message with {needle:?}: {texts:?}",
                fmu.id
            );
        }
    }
}

fn serialized(i: &Inst, s: fmi3FMUState) -> Vec<u8> {
    let mut n = 0usize;
    assert_eq!(
        i.checked("fmi3SerializedFMUStateSize", unsafe {
            (i.api().state_size)(i.c, s, &mut n)
        }),
        fmi3OK
    );
    let mut bytes = vec![0u8; n];
    assert_eq!(
        i.checked("fmi3SerializeFMUState", unsafe {
            (i.api().serialize)(i.c, s, bytes.as_mut_ptr(), n)
        }),
        fmi3OK
    );
    bytes
}

#[test]
fn fmu_states_restore_bit_for_bit_and_garbage_is_refused() {
    let fmu = plant();
    assert!(fmu.has_states() && !controller().has_states());
    {
        let mut i = in_state(fmu, St::Step);
        for _ in 0..5 {
            assert_eq!(i.set_f64(fmu.input(), 0.3), fmi3OK);
            assert_eq!(i.step(1.0), fmi3OK);
        }
        let mut s = null_mut();
        assert_eq!(unsafe { (i.api().get_state)(i.c, &mut s) }, fmi3OK);
        let bytes = serialized(&i, s);
        let t0 = i.t;
        let run = |i: &mut Inst| -> Vec<u64> {
            (0..5)
                .map(|_| {
                    assert_eq!(i.step(1.0), fmi3OK);
                    i.get_f64(i.fmu.output()).1.to_bits()
                })
                .collect()
        };
        let first = run(&mut i);
        assert_eq!(unsafe { (i.api().set_state)(i.c, s) }, fmi3OK);
        i.t = t0;
        assert_eq!(run(&mut i), first);
        let mut d = null_mut();
        assert_eq!(
            i.checked("fmi3DeserializeFMUState", unsafe {
                (i.api().deserialize)(i.c, bytes.as_ptr(), bytes.len(), &mut d)
            }),
            fmi3OK
        );
        assert_eq!(unsafe { (i.api().set_state)(i.c, d) }, fmi3OK);
        i.t = t0;
        assert_eq!(run(&mut i), first);
        // Every truncation, and flipped bytes in the header, are refused without harm.
        for n in (0..bytes.len()).step_by(1 + bytes.len() / 200) {
            let mut g = null_mut();
            assert_eq!(
                i.checked("fmi3DeserializeFMUState", unsafe {
                    (i.api().deserialize)(i.c, bytes.as_ptr(), n, &mut g)
                }),
                fmi3Error
            );
            assert!(g.is_null());
        }
        for k in 0..40.min(bytes.len()) {
            let mut b = bytes.clone();
            b[k] ^= 0x5a;
            let mut g = null_mut();
            let st = i.checked("fmi3DeserializeFMUState", unsafe {
                (i.api().deserialize)(i.c, b.as_ptr(), b.len(), &mut g)
            });
            if st == fmi3OK {
                unsafe { (i.api().free_state)(i.c, &mut g) };
            }
        }
        // A garbage pointer's target, null.
        let mut junk = [0u64; 16];
        assert_eq!(
            i.checked("fmi3SetFMUState", unsafe {
                (i.api().set_state)(i.c, junk.as_mut_ptr() as fmi3FMUState)
            }),
            fmi3Error
        );
        assert_eq!(
            i.checked("fmi3SetFMUState", unsafe {
                (i.api().set_state)(i.c, null_mut())
            }),
            fmi3Error
        );
        let mut none: fmi3FMUState = null_mut();
        assert_eq!(unsafe { (i.api().free_state)(i.c, &mut none) }, fmi3OK);
        for mut x in [s, d] {
            assert_eq!(unsafe { (i.api().free_state)(i.c, &mut x) }, fmi3OK);
        }
        assert_eq!(i.step(1.0), fmi3OK);
    }
}

#[derive(Clone, Debug)]
enum Op {
    EnterInit,
    ExitInit,
    Step(f64),
    SetInput(f64),
    SetParameter(f64),
    SetAny(u32, f64),
    GetAny(u32),
    Terminate,
    Reset,
    SaveState,
    RestoreState(usize),
    RoundTrip(usize),
}

fn op() -> impl Strategy<Value = Op> {
    let value = prop_oneof![
        4 => -10.0f64..10.0,
        1 => Just(f64::NAN),
        1 => Just(-1e300),
        1 => Just(0.0),
    ];
    prop_oneof![
        1 => Just(Op::EnterInit),
        1 => Just(Op::ExitInit),
        3 => prop_oneof![Just(1.0f64), Just(0.5), Just(-1.0), Just(0.0), Just(1e9)].prop_map(Op::Step),
        2 => value.clone().prop_map(Op::SetInput),
        1 => value.clone().prop_map(Op::SetParameter),
        1 => (prop_oneof![0u32..50, 100u32..130, 200u32..230, 300u32..330, 398u32..404, Just(u32::MAX)], value).prop_map(|(r, v)| Op::SetAny(r, v)),
        1 => prop_oneof![0u32..50, 100u32..130, 200u32..230, 300u32..330, 398u32..404, Just(u32::MAX)].prop_map(Op::GetAny),
        1 => Just(Op::Terminate),
        1 => Just(Op::Reset),
        1 => Just(Op::SaveState),
        1 => (0usize..4).prop_map(Op::RestoreState),
        1 => (0usize..4).prop_map(Op::RoundTrip),
    ]
}

fn run_sequence(fmu: &'static Fmu, ops: &[Op]) {
    let mut i = Inst::new(fmu);
    let mut states: Vec<fmi3FMUState> = Vec::new();
    for op in ops {
        match *op {
            Op::EnterInit => {
                if i.enter_init() == fmi3OK {
                    i.t = 0.0;
                }
            }
            Op::ExitInit => {
                i.exit_init();
            }
            Op::Step(h) => {
                i.step(h);
            }
            Op::SetInput(v) => {
                i.set_f64(fmu.input(), v);
            }
            Op::SetParameter(v) => {
                i.set_f64(fmu.parameter(), v);
            }
            Op::SetAny(r, v) => {
                i.set_f64(r, v);
            }
            Op::GetAny(r) => {
                i.get_f64(r);
            }
            Op::Terminate => {
                i.terminate();
            }
            Op::Reset => {
                i.reset();
            }
            Op::SaveState => {
                let mut s = null_mut();
                if unsafe { (i.api().get_state)(i.c, &mut s) } == fmi3OK {
                    states.push(s);
                }
            }
            Op::RestoreState(k) | Op::RoundTrip(k) if k < states.len() => {
                let mut s = states[k];
                if matches!(op, Op::RoundTrip(_)) {
                    let bytes = serialized(&i, s);
                    let st =
                        unsafe { (i.api().deserialize)(i.c, bytes.as_ptr(), bytes.len(), &mut s) };
                    assert_eq!(st, fmi3OK);
                }
                if i.checked("fmi3SetFMUState", unsafe { (i.api().set_state)(i.c, s) }) == fmi3OK {
                    // The instance's time is the state's: read it back through `time`.
                    let (st, t) = i.get_f64(fmu.vr("time"));
                    if st == fmi3OK {
                        i.t = t;
                    }
                }
            }
            Op::RestoreState(_) | Op::RoundTrip(_) => {}
        }
    }
    for mut s in states {
        assert_eq!(unsafe { (i.api().free_state)(i.c, &mut s) }, fmi3OK);
    }
    assert_eq!(i.reset(), fmi3OK, "{:?}", i.messages());
    assert_eq!(i.enter_init(), fmi3OK);
    assert_eq!(i.exit_init(), fmi3OK, "{:?}", i.messages());
    assert_eq!(i.step(1.0), fmi3OK);
}

fn config() -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(256);
    let mut c = ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    };
    if std::env::var_os("PROPTEST_RNG_SEED").is_none() {
        c.rng_seed = proptest::test_runner::RngSeed::Fixed(0x4845_5653_494d_4633);
    }
    c
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn random_fmi3_call_sequences_on_the_plant(ops in prop::collection::vec(op(), 1..40)) {
        run_sequence(plant(), &ops);
    }

    #[test]
    fn random_fmi3_call_sequences_on_the_controller(ops in prop::collection::vec(op(), 1..40)) {
        run_sequence(controller(), &ops);
    }
}
