//! Property-based fuzzing of random FMI call sequences with random (valid and invalid) arguments on both FMUs.
//!
//! Invariants, after every call: no crash; the status is fmi2OK, fmi2Warning, fmi2Discard or fmi2Error (never
//! fmi2Fatal or anything else); a non-OK status comes with a message of that status naming the function (logging is
//! on and is only ever switched further on here: switching categories off is tested in arguments.rs); the state
//! changes only as the standard prescribes (a call that returns fmi2Error changes it only if the model failed in
//! fmi2ExitInitializationMode, fmi2DoStep, fmi2Terminate or fmi2Reset, and then to the error state). At the end every
//! FMU state can be freed, fmi2Reset recovers the instance from whatever state it is in, a short run works, and the
//! instance can be freed.
//!
//! Bounded: `PROPTEST_CASES` (default 256) sequences of up to 40 calls per FMU. A failure prints the shrunk call
//! sequence, which replays deterministically.

#![allow(non_upper_case_globals)]

use hevsim_conformance::*;
use proptest::prelude::*;
use std::ffi::CString;
use std::ptr::{null, null_mut};

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(256)
}

/// Deterministic by default (a fixed seed, so CI runs the same cases every time); `PROPTEST_RNG_SEED=<n>` and
/// `PROPTEST_CASES=<n>` explore further.
fn config() -> ProptestConfig {
    let mut c = ProptestConfig {
        cases: cases(),
        failure_persistence: None,
        max_shrink_iters: 2000,
        ..ProptestConfig::default()
    };
    if std::env::var_os("PROPTEST_RNG_SEED").is_none() {
        c.rng_seed = proptest::test_runner::RngSeed::Fixed(0x4845_5653_494d_4632);
    }
    c
}

/// A value reference: mostly one of the model's, sometimes anything.
#[derive(Clone, Copy, Debug)]
enum Vr {
    Known(usize),
    Raw(u32),
}

/// String arguments; `Tmp` is a Q-table file in the case's temporary folder.
const STRINGS: &[&str] = &[
    "qlearning",
    "ecms",
    "cold",
    "heuristic",
    "ecms",
    "train",
    "off",
    "paper",
    "wheel",
    "",
    "bogus",
    "100%s%n",
    "/nonexistent-dir/q.json",
];

#[derive(Clone, Copy, Debug)]
enum Str {
    Lit(usize),
    Tmp,
    NonUtf8,
    Null,
}

#[derive(Clone, Copy, Debug)]
enum Time {
    /// The FMU's current time (fmi2LastSuccessfulTime when available, else 0).
    Current,
    Value(f64),
}

/// Which FMU state to pass.
#[derive(Clone, Copy, Debug)]
enum StateRef {
    Slot(usize),
    Null,
    Garbage,
}

#[derive(Clone, Debug)]
enum Mutation {
    None,
    Truncate(usize),
    Flip(usize, u8),
    Random(Vec<u8>),
}

#[derive(Clone, Debug)]
enum Op {
    DebugLogging {
        cats: Vec<usize>,
        null_array: bool,
    },
    Setup {
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    },
    Enter,
    Exit,
    Terminate,
    Reset,
    GetReal {
        vrs: Vec<Vr>,
        null_vr: bool,
        null_values: bool,
    },
    GetInteger {
        vrs: Vec<Vr>,
        null_vr: bool,
        null_values: bool,
    },
    GetBoolean {
        vrs: Vec<Vr>,
        null_vr: bool,
        null_values: bool,
    },
    GetString {
        vrs: Vec<Vr>,
        null_vr: bool,
        null_values: bool,
    },
    SetReal {
        vals: Vec<(Vr, f64)>,
        null_vr: bool,
        null_values: bool,
    },
    SetInteger {
        vals: Vec<(Vr, i32)>,
        null_vr: bool,
        null_values: bool,
    },
    SetBoolean {
        vals: Vec<(Vr, i32)>,
        null_vr: bool,
        null_values: bool,
    },
    SetString {
        vals: Vec<(Vr, Str)>,
        null_vr: bool,
        null_values: bool,
    },
    GetFmuState {
        slot: usize,
    },
    SetFmuState {
        target: StateRef,
    },
    FreeFmuState {
        target: StateRef,
    },
    Serialize {
        target: StateRef,
        size_delta: i64,
    },
    Deserialize {
        blob: usize,
        mutation: Mutation,
        slot: usize,
    },
    DirectionalDerivative {
        n_unknown: usize,
        n_known: usize,
        nulls: bool,
    },
    SetInputDerivatives {
        vals: Vec<(Vr, i32, f64)>,
        nulls: bool,
    },
    GetOutputDerivatives {
        vals: Vec<(Vr, i32)>,
        nulls: bool,
    },
    DoStep {
        t: Time,
        h: f64,
    },
    CancelStep,
    Status {
        which: u8,
        kind: i32,
        null_value: bool,
    },
}

const CATEGORIES: &[&str] = &[
    "logEvents",
    "logStatusWarning",
    "logStatusDiscard",
    "logStatusError",
    "logStatusFatal",
    "logAll",
    "logBogus",
    "",
];

fn real() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -10.0..10.0f64,
        2 => prop::sample::select(vec![
            0.0, -0.0, 1.0, 0.5, 0.3, 0.6, 0.9, 0.95, 1.5, 1e-4, 2000.0, 1e12, -1e12, 1e300, -1e300,
            f64::MIN_POSITIVE, f64::MAX, f64::NAN, f64::INFINITY, f64::NEG_INFINITY,
        ]),
        1 => any::<f64>(),
    ]
}

fn step_size() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => Just(1.0),
        2 => prop::sample::select(vec![0.5, 0.1, 2.0, 10.0, 0.0, -1.0, 1e12, f64::NAN, f64::INFINITY, 1e-9, 0.25]),
    ]
}

fn vr() -> impl Strategy<Value = Vr> {
    prop_oneof![6 => (0usize..64).prop_map(Vr::Known), 1 => any::<u32>().prop_map(Vr::Raw), 1 => (0u32..400).prop_map(Vr::Raw)]
}

fn string() -> impl Strategy<Value = Str> {
    prop_oneof![
        8 => (0..STRINGS.len()).prop_map(Str::Lit),
        2 => Just(Str::Tmp),
        1 => Just(Str::NonUtf8),
        1 => Just(Str::Null),
    ]
}

fn state_ref() -> impl Strategy<Value = StateRef> {
    prop_oneof![6 => (0usize..3).prop_map(StateRef::Slot), 1 => Just(StateRef::Null), 1 => Just(StateRef::Garbage)]
}

fn flags() -> impl Strategy<Value = (bool, bool)> {
    prop_oneof![8 => Just((false, false)), 1 => Just((true, false)), 1 => Just((false, true)), 1 => Just((true, true))]
}

fn op() -> impl Strategy<Value = Op> {
    let vrs = || prop::collection::vec(vr(), 0..4);
    prop_oneof![
        1 => (prop::collection::vec(0..CATEGORIES.len(), 0..3), prop::bool::weighted(0.1))
            .prop_map(|(cats, null_array)| Op::DebugLogging { cats, null_array }),
        2 => (prop::option::of(real()), prop_oneof![4 => Just(0.0), 1 => real()], prop::option::weighted(0.3, real()))
            .prop_map(|(tolerance, start, stop)| Op::Setup { tolerance, start, stop }),
        3 => Just(Op::Enter),
        3 => Just(Op::Exit),
        1 => Just(Op::Terminate),
        1 => Just(Op::Reset),
        2 => (vrs(), flags()).prop_map(|(vrs, (a, b))| Op::GetReal { vrs, null_vr: a, null_values: b }),
        1 => (vrs(), flags()).prop_map(|(vrs, (a, b))| Op::GetInteger { vrs, null_vr: a, null_values: b }),
        1 => (vrs(), flags()).prop_map(|(vrs, (a, b))| Op::GetBoolean { vrs, null_vr: a, null_values: b }),
        1 => (vrs(), flags()).prop_map(|(vrs, (a, b))| Op::GetString { vrs, null_vr: a, null_values: b }),
        4 => (prop::collection::vec((vr(), real()), 0..4), flags())
            .prop_map(|(vals, (a, b))| Op::SetReal { vals, null_vr: a, null_values: b }),
        1 => (prop::collection::vec((vr(), prop_oneof![Just(1), Just(250), Just(0), Just(-1), any::<i32>()]), 0..3), flags())
            .prop_map(|(vals, (a, b))| Op::SetInteger { vals, null_vr: a, null_values: b }),
        1 => (prop::collection::vec((vr(), prop_oneof![Just(0), Just(1), any::<i32>()]), 0..3), flags())
            .prop_map(|(vals, (a, b))| Op::SetBoolean { vals, null_vr: a, null_values: b }),
        2 => (prop::collection::vec((vr(), string()), 0..3), flags())
            .prop_map(|(vals, (a, b))| Op::SetString { vals, null_vr: a, null_values: b }),
        2 => (0usize..3).prop_map(|slot| Op::GetFmuState { slot }),
        2 => state_ref().prop_map(|target| Op::SetFmuState { target }),
        1 => state_ref().prop_map(|target| Op::FreeFmuState { target }),
        2 => (state_ref(), prop_oneof![4 => Just(0i64), 1 => -3i64..3]).prop_map(|(target, size_delta)| Op::Serialize { target, size_delta }),
        2 => (0usize..4, prop_oneof![
                3 => Just(Mutation::None),
                1 => (0usize..4096).prop_map(Mutation::Truncate),
                2 => (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::Flip(i, b)),
                1 => prop::collection::vec(any::<u8>(), 0..300).prop_map(Mutation::Random),
            ], 0usize..3)
            .prop_map(|(blob, mutation, slot)| Op::Deserialize { blob, mutation, slot }),
        1 => (0usize..3, 0usize..3, any::<bool>())
            .prop_map(|(n_unknown, n_known, nulls)| Op::DirectionalDerivative { n_unknown, n_known, nulls }),
        2 => (prop::collection::vec((vr(), prop_oneof![4 => Just(1), 1 => -1..4i32], real()), 0..3), prop::bool::weighted(0.1))
            .prop_map(|(vals, nulls)| Op::SetInputDerivatives { vals, nulls }),
        1 => (prop::collection::vec((vr(), 0..3i32), 0..3), any::<bool>())
            .prop_map(|(vals, nulls)| Op::GetOutputDerivatives { vals, nulls }),
        8 => (prop_oneof![8 => Just(Time::Current), 1 => real().prop_map(Time::Value)], step_size())
            .prop_map(|(t, h)| Op::DoStep { t, h }),
        1 => Just(Op::CancelStep),
        2 => (0u8..5, prop_oneof![Just(0), Just(1), Just(2), Just(3), -2..6i32], prop::bool::weighted(0.1))
            .prop_map(|(which, kind, null_value)| Op::Status { which, kind, null_value }),
    ]
}

/// Drives one instance through a call sequence and checks the invariants.
struct Runner {
    inst: Instance,
    known: Vec<u32>,
    slots: [fmi2FMUstate; 3],
    /// The state each slot was taken in (None: unknown, after a mutated deserialisation).
    slot_state: [Option<St>; 3],
    /// Serialized states with the state they were taken in.
    blobs: Vec<(Vec<u8>, St)>,
    garbage: Vec<u64>,
    tmp: tempfile::TempDir,
    log: Vec<String>,
}

impl Runner {
    fn new(fmu: &'static Fmu) -> Runner {
        let mut known: Vec<u32> = fmu
            .kind
            .description()
            .variables
            .iter()
            .map(|v| v.vr)
            .collect();
        known.sort();
        known.dedup();
        Runner {
            inst: Instance::new(fmu, true),
            known,
            slots: [null_mut(); 3],
            slot_state: [None; 3],
            blobs: Vec::new(),
            garbage: garbage(99),
            tmp: tempfile::tempdir().unwrap(),
            log: Vec::new(),
        }
    }

    fn vr(&self, v: Vr) -> u32 {
        match v {
            Vr::Known(i) => self.known[i % self.known.len()],
            Vr::Raw(r) => r,
        }
    }

    fn cstring(&self, s: Str) -> Option<CString> {
        match s {
            Str::Lit(i) => Some(CString::new(STRINGS[i]).unwrap()),
            Str::Tmp => {
                Some(CString::new(self.tmp.path().join("q.json").to_str().unwrap()).unwrap())
            }
            Str::NonUtf8 => Some(CString::from_vec_with_nul(vec![0xff, 0xfe, b'x', 0]).unwrap()),
            Str::Null => None,
        }
    }

    fn state_ptr(&mut self, r: StateRef) -> fmi2FMUstate {
        match r {
            StateRef::Slot(i) => self.slots[i],
            StateRef::Null => null_mut(),
            StateRef::Garbage => self.garbage.as_mut_ptr() as fmi2FMUstate,
        }
    }

    /// Checks one call's outcome; returns its status.
    fn check(&mut self, func: &str, out: &Outcome) -> Result<fmi2Status, TestCaseError> {
        let problems = self.inst.problems(None, func, out);
        if !problems.is_empty() {
            return Err(TestCaseError::fail(format!(
                "{}\ncalls so far:\n{}",
                problems.join("\n"),
                self.log.join("\n")
            )));
        }
        Ok(out.status)
    }

    fn run(&mut self, op: &Op) -> Result<(), TestCaseError> {
        let before = self.inst.state();
        self.log.push(format!("{op:?} (in {before:?})"));
        let c = self.inst.c;
        let api = *self.inst.api();
        // (function, status, state allowed after the call)
        let (func, status, after): (&str, fmi2Status, Vec<St>) = match op {
            Op::DebugLogging { cats, null_array } => {
                let names: Vec<CString> = cats
                    .iter()
                    .map(|&i| CString::new(CATEGORIES[i]).unwrap())
                    .collect();
                let ptrs: Vec<fmi2String> = names.iter().map(|c| c.as_ptr()).collect();
                let p = if *null_array { null() } else { ptrs.as_ptr() };
                let out = self
                    .inst
                    .call(|a, c| unsafe { (a.set_debug_logging)(c, fmi2True, ptrs.len(), p) });
                (
                    "fmi2SetDebugLogging",
                    self.check("fmi2SetDebugLogging", &out)?,
                    vec![before],
                )
            }
            Op::Setup {
                tolerance,
                start,
                stop,
            } => {
                let out = self.inst.call(|a, c| unsafe {
                    (a.setup_experiment)(
                        c,
                        tolerance.is_some() as i32,
                        tolerance.unwrap_or(0.0),
                        *start,
                        stop.is_some() as i32,
                        stop.unwrap_or(0.0),
                    )
                });
                (
                    "fmi2SetupExperiment",
                    self.check("fmi2SetupExperiment", &out)?,
                    vec![before],
                )
            }
            Op::Enter => {
                let out = self
                    .inst
                    .call(|a, c| unsafe { (a.enter_initialization_mode)(c) });
                let s = self.check("fmi2EnterInitializationMode", &out)?;
                let next = if s == fmi2OK {
                    St::InitializationMode
                } else {
                    before
                };
                ("fmi2EnterInitializationMode", s, vec![next])
            }
            Op::Exit => {
                let out = self
                    .inst
                    .call(|a, c| unsafe { (a.exit_initialization_mode)(c) });
                let s = self.check("fmi2ExitInitializationMode", &out)?;
                let next = if s == fmi2OK {
                    vec![St::StepComplete]
                } else {
                    vec![before, St::Error]
                };
                ("fmi2ExitInitializationMode", s, next)
            }
            Op::Terminate => {
                let out = self.inst.call(|a, c| unsafe { (a.terminate)(c) });
                let s = self.check("fmi2Terminate", &out)?;
                let next = if s == fmi2OK {
                    vec![St::Terminated]
                } else {
                    vec![before, St::Error]
                };
                ("fmi2Terminate", s, next)
            }
            Op::Reset => {
                let out = self.inst.call(|a, c| unsafe { (a.reset)(c) });
                let s = self.check("fmi2Reset", &out)?;
                let next = if s == fmi2OK {
                    vec![St::Instantiated]
                } else {
                    vec![before, St::Error]
                };
                ("fmi2Reset", s, next)
            }
            Op::GetReal {
                vrs,
                null_vr,
                null_values,
            } => {
                let r: Vec<u32> = vrs.iter().map(|&v| self.vr(v)).collect();
                let mut v = vec![0.0; r.len().max(1)];
                let (rp, vp) = ptrs(&r, &mut v, *null_vr, *null_values);
                let out = self
                    .inst
                    .call(|a, c| unsafe { (a.get_real)(c, rp, r.len(), vp) });
                (
                    "fmi2GetReal",
                    self.check("fmi2GetReal", &out)?,
                    vec![before],
                )
            }
            Op::GetInteger {
                vrs,
                null_vr,
                null_values,
            } => {
                let r: Vec<u32> = vrs.iter().map(|&v| self.vr(v)).collect();
                let mut v = vec![0; r.len().max(1)];
                let (rp, vp) = ptrs(&r, &mut v, *null_vr, *null_values);
                let out = self
                    .inst
                    .call(|a, c| unsafe { (a.get_integer)(c, rp, r.len(), vp) });
                (
                    "fmi2GetInteger",
                    self.check("fmi2GetInteger", &out)?,
                    vec![before],
                )
            }
            Op::GetBoolean {
                vrs,
                null_vr,
                null_values,
            } => {
                let r: Vec<u32> = vrs.iter().map(|&v| self.vr(v)).collect();
                let mut v = vec![0; r.len().max(1)];
                let (rp, vp) = ptrs(&r, &mut v, *null_vr, *null_values);
                let out = self
                    .inst
                    .call(|a, c| unsafe { (a.get_boolean)(c, rp, r.len(), vp) });
                (
                    "fmi2GetBoolean",
                    self.check("fmi2GetBoolean", &out)?,
                    vec![before],
                )
            }
            Op::GetString {
                vrs,
                null_vr,
                null_values,
            } => {
                let r: Vec<u32> = vrs.iter().map(|&v| self.vr(v)).collect();
                let mut v: Vec<fmi2String> = vec![null(); r.len().max(1)];
                let (rp, vp) = ptrs(&r, &mut v, *null_vr, *null_values);
                let out = self
                    .inst
                    .call(|a, c| unsafe { (a.get_string)(c, rp, r.len(), vp) });
                let s = self.check("fmi2GetString", &out)?;
                if s == fmi2OK {
                    for (k, p) in v.iter().take(r.len()).enumerate() {
                        prop_assert!(!p.is_null(), "fmi2GetString OK with a null string at {k}");
                        let _ = unsafe { std::ffi::CStr::from_ptr(*p) }.to_bytes().len();
                    }
                }
                ("fmi2GetString", s, vec![before])
            }
            Op::SetReal {
                vals,
                null_vr,
                null_values,
            } => {
                let r: Vec<u32> = vals.iter().map(|&(v, _)| self.vr(v)).collect();
                let mut v: Vec<f64> = vals.iter().map(|&(_, x)| x).collect();
                v.push(0.0);
                let (rp, vp) = ptrs(&r, &mut v, *null_vr, *null_values);
                let out = self
                    .inst
                    .call(|a, c| unsafe { (a.set_real)(c, rp, r.len(), vp) });
                (
                    "fmi2SetReal",
                    self.check("fmi2SetReal", &out)?,
                    vec![before],
                )
            }
            Op::SetInteger {
                vals,
                null_vr,
                null_values,
            } => {
                let r: Vec<u32> = vals.iter().map(|&(v, _)| self.vr(v)).collect();
                let mut v: Vec<i32> = vals.iter().map(|&(_, x)| x).collect();
                v.push(0);
                let (rp, vp) = ptrs(&r, &mut v, *null_vr, *null_values);
                let out = self
                    .inst
                    .call(|a, c| unsafe { (a.set_integer)(c, rp, r.len(), vp) });
                (
                    "fmi2SetInteger",
                    self.check("fmi2SetInteger", &out)?,
                    vec![before],
                )
            }
            Op::SetBoolean {
                vals,
                null_vr,
                null_values,
            } => {
                let r: Vec<u32> = vals.iter().map(|&(v, _)| self.vr(v)).collect();
                let mut v: Vec<i32> = vals.iter().map(|&(_, x)| x).collect();
                v.push(0);
                let (rp, vp) = ptrs(&r, &mut v, *null_vr, *null_values);
                let out = self
                    .inst
                    .call(|a, c| unsafe { (a.set_boolean)(c, rp, r.len(), vp) });
                (
                    "fmi2SetBoolean",
                    self.check("fmi2SetBoolean", &out)?,
                    vec![before],
                )
            }
            Op::SetString {
                vals,
                null_vr,
                null_values,
            } => {
                let r: Vec<u32> = vals.iter().map(|&(v, _)| self.vr(v)).collect();
                let owned: Vec<Option<CString>> =
                    vals.iter().map(|&(_, s)| self.cstring(s)).collect();
                let mut v: Vec<fmi2String> = owned
                    .iter()
                    .map(|s| s.as_ref().map_or(null(), |s| s.as_ptr()))
                    .collect();
                v.push(null());
                let (rp, vp) = ptrs(&r, &mut v, *null_vr, *null_values);
                let out = self
                    .inst
                    .call(|a, c| unsafe { (a.set_string)(c, rp, r.len(), vp) });
                (
                    "fmi2SetString",
                    self.check("fmi2SetString", &out)?,
                    vec![before],
                )
            }
            Op::GetFmuState { slot } => {
                let mut s = self.slots[*slot];
                let out = self
                    .inst
                    .call(|a, c| unsafe { (a.get_fmu_state)(c, &mut s) });
                let st = self.check("fmi2GetFMUstate", &out)?;
                if st == fmi2OK {
                    prop_assert!(!s.is_null());
                    prop_assert!(
                        self.slots[*slot].is_null() || self.slots[*slot] == s,
                        "existing FMUstate not reused"
                    );
                    self.slots[*slot] = s;
                    self.slot_state[*slot] = Some(before);
                } else {
                    prop_assert_eq!(s, self.slots[*slot]);
                }
                ("fmi2GetFMUstate", st, vec![before])
            }
            Op::SetFmuState { target } => {
                let p = self.state_ptr(*target);
                let out = self.inst.call(|a, c| unsafe { (a.set_fmu_state)(c, p) });
                let s = self.check("fmi2SetFMUstate", &out)?;
                let next = match (s, target) {
                    (fmi2OK, StateRef::Slot(i)) => match self.slot_state[*i] {
                        Some(st) => vec![st],
                        None => ALL_STATES.to_vec(),
                    },
                    _ => vec![before],
                };
                ("fmi2SetFMUstate", s, next)
            }
            Op::FreeFmuState { target } => {
                let mut p = self.state_ptr(*target);
                let out = self
                    .inst
                    .call(|a, c| unsafe { (a.free_fmu_state)(c, &mut p) });
                let s = self.check("fmi2FreeFMUstate", &out)?;
                if let (fmi2OK, StateRef::Slot(i)) = (s, target) {
                    prop_assert!(p.is_null(), "fmi2FreeFMUstate OK left the pointer set");
                    self.slots[*i] = null_mut();
                    self.slot_state[*i] = None;
                }
                ("fmi2FreeFMUstate", s, vec![before])
            }
            Op::Serialize { target, size_delta } => {
                let p = self.state_ptr(*target);
                let mut n = 0usize;
                let out = self
                    .inst
                    .call(|a, c| unsafe { (a.serialized_fmu_state_size)(c, p, &mut n) });
                let s = self.check("fmi2SerializedFMUstateSize", &out)?;
                if s == fmi2OK {
                    prop_assert!(n > 0 && n < 1 << 24, "serialized size {}", n);
                    let size = (n as i64 + size_delta).max(0) as usize;
                    let mut buf = vec![0u8; size.max(1)];
                    let out = self.inst.call(|a, c| unsafe {
                        (a.serialize_fmu_state)(c, p, buf.as_mut_ptr() as *mut fmi2Byte, size)
                    });
                    let s2 = self.check("fmi2SerializeFMUstate", &out)?;
                    prop_assert_eq!(
                        s2 == fmi2OK,
                        size >= n,
                        "serialize into {} of {} bytes: {}",
                        size,
                        n,
                        s2
                    );
                    if s2 == fmi2OK {
                        buf.truncate(n);
                        let st = match target {
                            StateRef::Slot(i) => self.slot_state[*i],
                            _ => None,
                        };
                        if let Some(st) = st {
                            self.blobs.push((buf, st));
                        }
                    }
                }
                ("fmi2SerializedFMUstateSize", s, vec![before])
            }
            Op::Deserialize {
                blob,
                mutation,
                slot,
            } => {
                let (mut bytes, st) = match self.blobs.get(*blob) {
                    Some((b, st)) => (b.clone(), Some(*st)),
                    None => (Rng(*blob as u64).bytes(64), None),
                };
                let mutated = !matches!(mutation, Mutation::None);
                match mutation {
                    Mutation::None => {}
                    Mutation::Truncate(n) => bytes.truncate(*n),
                    Mutation::Flip(i, b) => {
                        if !bytes.is_empty() {
                            let k = i % bytes.len();
                            bytes[k] ^= b | 1;
                        }
                    }
                    Mutation::Random(r) => bytes = r.clone(),
                }
                let mut s = self.slots[*slot];
                let out = self.inst.call(|a, c| unsafe {
                    (a.de_serialize_fmu_state)(
                        c,
                        bytes.as_ptr() as *const fmi2Byte,
                        bytes.len(),
                        &mut s,
                    )
                });
                let status = self.check("fmi2DeSerializeFMUstate", &out)?;
                if status == fmi2OK {
                    prop_assert!(!s.is_null());
                    self.slots[*slot] = s;
                    self.slot_state[*slot] = if mutated { None } else { st };
                } else {
                    prop_assert_eq!(
                        s,
                        self.slots[*slot],
                        "a refused deserialisation changed the FMUstate pointer"
                    );
                }
                ("fmi2DeSerializeFMUstate", status, vec![before])
            }
            Op::DirectionalDerivative {
                n_unknown,
                n_known,
                nulls,
            } => {
                let (u, k) = (
                    vec![self.known[0]; *n_unknown],
                    vec![self.known[1]; *n_known],
                );
                let dv = vec![1.0; *n_known];
                let mut out_v = vec![0.0; *n_unknown];
                let out = self.inst.call(|a, c| unsafe {
                    if *nulls {
                        (a.get_directional_derivative)(
                            c,
                            null(),
                            *n_unknown,
                            null(),
                            *n_known,
                            null(),
                            null_mut(),
                        )
                    } else {
                        (a.get_directional_derivative)(
                            c,
                            u.as_ptr(),
                            u.len(),
                            k.as_ptr(),
                            k.len(),
                            dv.as_ptr(),
                            out_v.as_mut_ptr(),
                        )
                    }
                });
                (
                    "fmi2GetDirectionalDerivative",
                    self.check("fmi2GetDirectionalDerivative", &out)?,
                    vec![before],
                )
            }
            Op::SetInputDerivatives { vals, nulls } => {
                let r: Vec<u32> = vals.iter().map(|&(v, _, _)| self.vr(v)).collect();
                let o: Vec<i32> = vals.iter().map(|&(_, o, _)| o).collect();
                let v: Vec<f64> = vals.iter().map(|&(_, _, x)| x).collect();
                let out = self.inst.call(|a, c| unsafe {
                    if *nulls {
                        (a.set_real_input_derivatives)(c, null(), r.len(), null(), null())
                    } else {
                        (a.set_real_input_derivatives)(
                            c,
                            r.as_ptr(),
                            r.len(),
                            o.as_ptr(),
                            v.as_ptr(),
                        )
                    }
                });
                (
                    "fmi2SetRealInputDerivatives",
                    self.check("fmi2SetRealInputDerivatives", &out)?,
                    vec![before],
                )
            }
            Op::GetOutputDerivatives { vals, nulls } => {
                let r: Vec<u32> = vals.iter().map(|&(v, _)| self.vr(v)).collect();
                let o: Vec<i32> = vals.iter().map(|&(_, o)| o).collect();
                let mut v = vec![0.0; r.len()];
                let out = self.inst.call(|a, c| unsafe {
                    if *nulls {
                        (a.get_real_output_derivatives)(c, null(), r.len(), null(), null_mut())
                    } else {
                        (a.get_real_output_derivatives)(
                            c,
                            r.as_ptr(),
                            r.len(),
                            o.as_ptr(),
                            v.as_mut_ptr(),
                        )
                    }
                });
                (
                    "fmi2GetRealOutputDerivatives",
                    self.check("fmi2GetRealOutputDerivatives", &out)?,
                    vec![before],
                )
            }
            Op::DoStep { t, h } => {
                let t = match t {
                    Time::Value(x) => *x,
                    Time::Current => {
                        let mut x = 0.0;
                        let s = unsafe { (api.get_real_status)(c, fmi2LastSuccessfulTime, &mut x) };
                        if s == fmi2OK {
                            x
                        } else {
                            0.0
                        }
                    }
                };
                let out = self
                    .inst
                    .call(|a, c| unsafe { (a.do_step)(c, t, *h, fmi2True) });
                let s = self.check("fmi2DoStep", &out)?;
                let next = match s {
                    fmi2OK => vec![St::StepComplete],
                    fmi2Discard => vec![St::StepFailed],
                    _ => vec![before, St::Error],
                };
                ("fmi2DoStep", s, next)
            }
            Op::CancelStep => {
                let out = self.inst.call(|a, c| unsafe { (a.cancel_step)(c) });
                (
                    "fmi2CancelStep",
                    self.check("fmi2CancelStep", &out)?,
                    vec![before],
                )
            }
            Op::Status {
                which,
                kind,
                null_value,
            } => {
                let (mut s, mut x, mut i, mut b, mut p) = (0, 0.0, 0, 0, null());
                let nv = *null_value;
                let (func, out) = unsafe {
                    match which {
                        0 => (
                            "fmi2GetStatus",
                            self.inst.call(|a, c| {
                                (a.get_status)(c, *kind, if nv { null_mut() } else { &mut s })
                            }),
                        ),
                        1 => (
                            "fmi2GetRealStatus",
                            self.inst.call(|a, c| {
                                (a.get_real_status)(c, *kind, if nv { null_mut() } else { &mut x })
                            }),
                        ),
                        2 => (
                            "fmi2GetIntegerStatus",
                            self.inst.call(|a, c| {
                                (a.get_integer_status)(
                                    c,
                                    *kind,
                                    if nv { null_mut() } else { &mut i },
                                )
                            }),
                        ),
                        3 => (
                            "fmi2GetBooleanStatus",
                            self.inst.call(|a, c| {
                                (a.get_boolean_status)(
                                    c,
                                    *kind,
                                    if nv { null_mut() } else { &mut b },
                                )
                            }),
                        ),
                        _ => (
                            "fmi2GetStringStatus",
                            self.inst.call(|a, c| {
                                (a.get_string_status)(
                                    c,
                                    *kind,
                                    if nv { null_mut() } else { &mut p },
                                )
                            }),
                        ),
                    }
                };
                (func, self.check(func, &out)?, vec![before])
            }
        };
        let now = self.inst.state();
        prop_assert!(
            after.contains(&now),
            "{func} returned {} in {before:?}: state {now:?} afterwards, expected one of {after:?}\ncalls:\n{}",
            status_name(status),
            self.log.join("\n")
        );
        Ok(())
    }

    /// Frees the FMU states, resets, runs a few steps and frees the instance.
    fn finish(mut self) -> Result<(), TestCaseError> {
        for i in 0..3 {
            if !self.slots[i].is_null() {
                let mut p = self.slots[i];
                let s = unsafe { (self.inst.api().free_fmu_state)(self.inst.c, &mut p) };
                prop_assert_eq!(s, fmi2OK, "freeing slot {}: {:?}", i, self.inst.messages());
                self.slots[i] = null_mut();
            }
        }
        let out = self.inst.call(|a, c| unsafe { (a.reset)(c) });
        prop_assert_eq!(
            out.status,
            fmi2OK,
            "fmi2Reset at the end: {:?}\ncalls:\n{}",
            out.msgs,
            self.log.join("\n")
        );
        prop_assert_eq!(self.inst.state(), St::Instantiated);
        prop_assert_eq!(self.inst.setup(0.0, None), fmi2OK);
        prop_assert_eq!(self.inst.enter(), fmi2OK);
        prop_assert_eq!(
            self.inst.exit(),
            fmi2OK,
            "after reset: {:?}",
            self.inst.messages()
        );
        for k in 0..3 {
            prop_assert_eq!(self.inst.step(k as f64, 1.0), fmi2OK);
        }
        drop(self.inst); // fmi2FreeInstance
        Ok(())
    }
}

/// The vr and value pointers of a call, either valid or null as asked.
fn ptrs<T>(r: &[u32], v: &mut [T], null_vr: bool, null_values: bool) -> (*const u32, *mut T) {
    (
        if null_vr { null() } else { r.as_ptr() },
        if null_values {
            null_mut()
        } else {
            v.as_mut_ptr()
        },
    )
}

/// Calls that bring a fresh instance to one of the states (checked like any other call), so that every state gets
/// its share of the random calls: 0 instantiated, 1 initialization mode, 2 stepComplete, 3 stepFailed (plant; the
/// controller goes to the error state), 4 terminated, 5 error. With `save`, an FMU state is taken and serialized
/// first, so that the state and deserialisation calls have something valid to work on.
fn prelude(kind: Kind, target: usize, save: bool) -> Vec<Op> {
    let setup = Op::Setup {
        tolerance: None,
        start: 0.0,
        stop: None,
    };
    let step = |h| Op::DoStep {
        t: Time::Current,
        h,
    };
    let mut ops = match target {
        0 => vec![],
        1 => vec![setup, Op::Enter],
        2 => vec![setup, Op::Enter, Op::Exit, step(1.0)],
        3 => vec![setup, Op::Enter, Op::Exit, step(1.0), step(1e12)],
        4 => vec![setup, Op::Enter, Op::Exit, step(1.0), Op::Terminate],
        _ => match kind {
            Kind::Plant => vec![
                Op::SetReal {
                    vals: vec![(
                        Vr::Raw(hevsim_conformance::vr(Kind::Plant, "soc_min")),
                        0.95,
                    )],
                    null_vr: false,
                    null_values: false,
                },
                setup,
                Op::Enter,
                Op::Exit,
            ],
            Kind::Controller => vec![setup, Op::Enter, Op::Exit, step(2.0)],
        },
    };
    if save {
        ops.insert(0, Op::GetFmuState { slot: 0 });
        ops.insert(
            1,
            Op::Serialize {
                target: StateRef::Slot(0),
                size_delta: 0,
            },
        );
        ops.push(Op::GetFmuState { slot: 1 });
        ops.push(Op::Serialize {
            target: StateRef::Slot(1),
            size_delta: 0,
        });
    }
    ops
}

fn run_sequence(fmu: &'static Fmu, start: (usize, bool), ops: &[Op]) -> Result<(), TestCaseError> {
    let mut r = Runner::new(fmu);
    for op in prelude(fmu.kind, start.0, start.1).iter().chain(ops) {
        r.run(op)?;
    }
    r.finish()
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn random_call_sequences_on_the_plant(start in (0usize..6, any::<bool>()), ops in prop::collection::vec(op(), 1..40)) {
        run_sequence(plant(), start, &ops)?;
    }

    #[test]
    fn random_call_sequences_on_the_controller(start in (0usize..6, any::<bool>()), ops in prop::collection::vec(op(), 1..40)) {
        run_sequence(controller(), start, &ops)?;
    }

    /// Mostly valid runs: initialise, then many steps with random inputs, occasionally a bad call.
    #[test]
    fn long_runs_with_random_inputs(
        kind in prop_oneof![Just(Kind::Plant), Just(Kind::Controller)],
        steps in prop::collection::vec((prop::collection::vec((vr(), real()), 0..3), prop::bool::weighted(0.05)), 1..120),
    ) {
        let mut r = Runner::new(fmu(kind));
        for op in [Op::Setup { tolerance: None, start: 0.0, stop: None }, Op::Enter, Op::Exit] {
            r.run(&op)?;
        }
        for (vals, bad_step) in steps {
            r.run(&Op::SetReal { vals, null_vr: false, null_values: false })?;
            let h = if bad_step { -1.0 } else { 1.0 };
            r.run(&Op::DoStep { t: Time::Current, h })?;
        }
        r.run(&Op::Terminate)?;
        r.finish()?;
    }
}
