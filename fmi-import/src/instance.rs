//! [`FmuInstance`]: a safe wrapper around one `fmi2Component`.
//!
//! Every status other than `fmi2OK` becomes an [`FmiError`] naming the FMU, the instance, the function, the
//! status and quoting the FMU's last log messages; `fmi2Warning` is logged to the sink and passed. After
//! `fmi2Fatal` no function is called any more (as the standard requires), not even `fmi2FreeInstance`.
//!
//! The logger callback (`logger.c`, variadic) formats each message and hands it to [`LogSink`] and to a ring
//! buffer of the instance's last messages. `#r12#`-style value-reference references are replaced by variable
//! names, as FMI 2.0 section 2.1.5 describes.
//!
//! `get_real`, `set_real`, `do_step` (and the Integer/Boolean variants) make no allocation: one length check,
//! one function-pointer call, one status compare.

use std::borrow::Cow;
use std::cell::Cell;
use std::collections::VecDeque;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::fmt;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use crate::library::{Api, Fmi2Api, Fmi3Api};
use crate::model_description::ParsedModelDescription;
use crate::FmuInner;
use hevsim_fmi2_types::{fmi2CallbackFunctions, fmi2Component, fmi2FMUstate};

/// `fmi2Status`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Status {
    Ok,
    Warning,
    Discard,
    Error,
    Fatal,
    Pending,
}

impl Status {
    pub fn from_raw(raw: c_int) -> Option<Status> {
        Some(match raw {
            0 => Status::Ok,
            1 => Status::Warning,
            2 => Status::Discard,
            3 => Status::Error,
            4 => Status::Fatal,
            5 => Status::Pending,
            _ => return None,
        })
    }
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "fmi2OK",
            Status::Warning => "fmi2Warning",
            Status::Discard => "fmi2Discard",
            Status::Error => "fmi2Error",
            Status::Fatal => "fmi2Fatal",
            Status::Pending => "fmi2Pending",
        }
    }
}

impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// `fmi2StatusKind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StatusKind {
    DoStepStatus = 0,
    PendingStatus = 1,
    LastSuccessfulTime = 2,
    Terminated = 3,
}

/// One message of an FMU's logger.
#[derive(Debug, Clone, PartialEq)]
pub struct LogMessage {
    pub instance: String,
    pub status: Status,
    pub category: String,
    pub message: String,
}

impl fmt::Display for LogMessage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "[{}] {} {}: {}",
            self.instance, self.status, self.category, self.message
        )
    }
}

/// Where an instance's log messages go (besides its ring buffer, which always gets them).
#[derive(Clone, Default)]
pub enum LogSink {
    /// Every message to stderr.
    #[default]
    Stderr,
    /// Warnings and worse to stderr, the rest only to the ring buffer.
    StderrProblems,
    /// Only the ring buffer.
    Silent,
    /// A function, called from whatever thread the FMU logs on.
    Custom(Arc<dyn Fn(&LogMessage) + Send + Sync>),
}

impl fmt::Debug for LogSink {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            LogSink::Stderr => "Stderr",
            LogSink::StderrProblems => "StderrProblems",
            LogSink::Silent => "Silent",
            LogSink::Custom(_) => "Custom(..)",
        })
    }
}

/// How to instantiate.
#[derive(Debug, Clone)]
pub struct InstanceOptions {
    /// `loggingOn` of fmi2Instantiate.
    pub logging_on: bool,
    /// `visible` of fmi2Instantiate.
    pub visible: bool,
    pub sink: LogSink,
    /// How many of the last messages the instance keeps (and an error quotes up to 16 of).
    pub history: usize,
    /// If not empty: fmi2SetDebugLogging(true, these categories) right after instantiation.
    pub debug_categories: Vec<String>,
}

impl Default for InstanceOptions {
    fn default() -> Self {
        InstanceOptions {
            logging_on: false,
            visible: false,
            sink: LogSink::Stderr,
            history: 64,
            debug_categories: Vec::new(),
        }
    }
}

/// A failed FMI call.
#[derive(Debug, Clone)]
pub struct FmiError {
    /// modelIdentifier.
    pub model: String,
    pub instance: String,
    /// The FMI function, e.g. `fmi2DoStep`.
    pub function: &'static str,
    /// The status returned; `None` when there is none (fmi2Instantiate returned NULL, a precondition of the
    /// wrapper failed, an unknown status code).
    pub status: Option<Status>,
    pub detail: Option<String>,
    /// The FMU's last log messages (oldest first).
    pub messages: Vec<LogMessage>,
}

impl FmiError {
    /// `fmi2Discard`: e.g. fmi2DoStep could not complete the step (check `get_boolean_status(Terminated)`).
    pub fn is_discard(&self) -> bool {
        self.status == Some(Status::Discard)
    }
}

impl fmt::Display for FmiError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "FMU {} (instance {:?}): {}",
            self.model, self.instance, self.function
        )?;
        match self.status {
            Some(s) => write!(f, " returned {s}")?,
            None => write!(f, " failed")?,
        }
        if let Some(d) = &self.detail {
            write!(f, ": {d}")?;
        }
        if !self.messages.is_empty() {
            write!(f, "\n  last FMU messages:")?;
            for m in &self.messages {
                write!(f, "\n    {} {}: {}", m.status, m.category, m.message)?;
            }
        }
        Ok(())
    }
}

impl std::error::Error for FmiError {}

const QUOTED_MESSAGES: usize = 16;

struct LogState {
    instance: String,
    sink: LogSink,
    capacity: usize,
    ring: Mutex<VecDeque<LogMessage>>,
    fmu: Arc<FmuInner>,
}

impl LogState {
    fn push(&self, msg: LogMessage) {
        match &self.sink {
            LogSink::Stderr => eprintln!("{msg}"),
            LogSink::StderrProblems if msg.status >= Status::Warning => eprintln!("{msg}"),
            LogSink::Custom(f) => f(&msg),
            _ => {}
        }
        if self.capacity == 0 {
            return;
        }
        let mut ring = self.ring.lock().unwrap_or_else(|p| p.into_inner());
        while ring.len() >= self.capacity {
            ring.pop_front();
        }
        ring.push_back(msg);
    }

    fn last(&self, n: usize) -> Vec<LogMessage> {
        let ring = self.ring.lock().unwrap_or_else(|p| p.into_inner());
        ring.iter()
            .skip(ring.len().saturating_sub(n))
            .cloned()
            .collect()
    }

    fn substitute<'a>(&self, msg: &'a str) -> Cow<'a, str> {
        if !msg.contains('#') {
            return Cow::Borrowed(msg);
        }
        let mut out = String::with_capacity(msg.len());
        let mut rest = msg;
        while let Some(i) = rest.find('#') {
            out.push_str(&rest[..i]);
            let tail = &rest[i + 1..];
            if let Some(t) = tail.strip_prefix('#') {
                out.push('#');
                rest = t;
                continue;
            }
            let b = tail.as_bytes();
            let digits = b.iter().skip(1).take_while(|c| c.is_ascii_digit()).count();
            if !b.is_empty()
                && b"ribs".contains(&b[0])
                && digits > 0
                && b.get(1 + digits) == Some(&b'#')
            {
                if let Ok(vr) = tail[1..1 + digits].parse::<u32>() {
                    if let Some(name) = self.fmu.names.get(&(b[0], vr)) {
                        out.push_str(name);
                        rest = &tail[digits + 2..];
                        continue;
                    }
                }
            }
            out.push('#');
            rest = tail;
        }
        out.push_str(rest);
        Cow::Owned(out)
    }
}

type SinkFn =
    unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char, usize);

/// The component environment. `#[repr(C)]` with the sink first: logger.c reads only that field.
#[repr(C)]
struct LogEnv {
    sink: SinkFn,
    state: LogState,
}

extern "C" {
    fn hevsim_fmi2_logger(
        env: *mut c_void,
        instance: *const c_char,
        status: c_int,
        category: *const c_char,
        message: *const c_char,
        ...
    );
    fn calloc(n: usize, size: usize) -> *mut c_void;
    fn free(p: *mut c_void);
}

unsafe fn lossy(p: *const c_char) -> String {
    if p.is_null() {
        String::new()
    } else {
        CStr::from_ptr(p).to_string_lossy().into_owned()
    }
}

/// Called by logger.c with the formatted message. Never unwinds into C.
unsafe extern "C" fn log_sink(
    env: *mut c_void,
    instance: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
    len: usize,
) {
    let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        // SAFETY: env is the LogEnv we passed as componentEnvironment; it outlives the component.
        let env = &*(env as *const LogEnv);
        let text = if message.is_null() {
            Cow::Borrowed("")
        } else {
            String::from_utf8_lossy(std::slice::from_raw_parts(message as *const u8, len))
        };
        let (status, prefix) = match Status::from_raw(status) {
            Some(s) => (s, String::new()),
            None => (Status::Error, format!("(unknown status code {status}) ")),
        };
        let instance = if instance.is_null() {
            env.state.instance.clone()
        } else {
            lossy(instance)
        };
        let message = format!("{prefix}{}", env.state.substitute(&text));
        env.state.push(LogMessage {
            instance,
            status,
            category: lossy(category),
            message,
        });
    }));
}

/// Where an instance is in the FMI 2.0 Co-Simulation state machine (as far as the master has seen).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    Instantiated,
    InitializationMode,
    StepMode,
    Terminated,
    /// A call returned fmi2Error: only reset, free and getters make sense.
    Error,
    /// A call returned fmi2Fatal: nothing is called any more.
    Fatal,
}

/// A saved FMU state (fmi2GetFMUstate / fmi2DeSerializeFMUstate). Belongs to the instance that made it; freed
/// with [`FmuInstance::free_fmu_state`] or, at the latest, when the instance is dropped.
#[derive(Debug)]
pub struct FmuState {
    ptr: fmi2FMUstate,
    owner: u64,
}

// SAFETY: the handle is only dereferenced by the FMU, through the owning (Send) instance.
unsafe impl Send for FmuState {}

static NEXT_ID: AtomicU64 = AtomicU64::new(1);

#[path = "instance3.rs"]
mod fmi3;

/// One instance of a loaded FMU. `Send` (it may move to another thread), not `Sync` (FMI forbids concurrent
/// calls on one instance). Dropping it terminates (if initialized) and frees it.
pub struct FmuInstance {
    component: fmi2Component,
    phase: Cell<Phase>,
    id: u64,
    states: Vec<fmi2FMUstate>,
    log: *mut LogEnv,
    callbacks: *mut fmi2CallbackFunctions,
    _name: CString,
    fmu: Arc<FmuInner>,
    /// FMI 3.0: its functions (every method dispatches on this); `None` for FMI 2.0.
    v3: Option<Fmi3Api>,
    /// FMI 3.0: tolerance, start and stop time of `setup_experiment`, passed to fmi3EnterInitializationMode.
    experiment: Cell<(Option<f64>, f64, Option<f64>)>,
    /// FMI 3.0: (input vr, vr of the input that is its derivative).
    der_inputs: Vec<(u32, u32)>,
}

// SAFETY: FMI 2.0 allows calling one instance from different threads as long as calls do not overlap, which
// `!Sync` and `&mut self` guarantee; the log environment is Sync (Mutex) and its sink is Send + Sync.
unsafe impl Send for FmuInstance {}

impl fmt::Debug for FmuInstance {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("FmuInstance")
            .field("model", &self.model())
            .field("name", &self.name())
            .field("phase", &self.phase.get())
            .finish()
    }
}

impl FmuInstance {
    pub(crate) fn new(
        fmu: Arc<FmuInner>,
        name: &str,
        opts: &InstanceOptions,
    ) -> Result<FmuInstance, FmiError> {
        let api = match fmu.library.api {
            Api::Fmi3(api) => return FmuInstance::new3(fmu, api, name, opts),
            Api::Fmi2(api) => api,
        };
        let model = fmu.description.co_simulation.model_identifier.clone();
        let fail = |detail: String, messages: Vec<LogMessage>| FmiError {
            model: model.clone(),
            instance: name.to_string(),
            function: "fmi2Instantiate",
            status: None,
            detail: Some(detail),
            messages,
        };
        let cs = &fmu.description.co_simulation;
        if cs.can_be_instantiated_only_once_per_process
            && fmu.live_instances.load(Ordering::SeqCst) > 0
        {
            return Err(fail(
                "the FMU declares canBeInstantiatedOnlyOncePerProcess and an instance of this loaded copy is \
                 alive; load the .fmu again (Fmu::load) for a separate copy"
                    .into(),
                vec![],
            ));
        }
        let cname = CString::new(name)
            .map_err(|_| fail("the instance name contains a NUL character".into(), vec![]))?;
        let log = Box::into_raw(Box::new(LogEnv {
            sink: log_sink,
            state: LogState {
                instance: name.to_string(),
                sink: opts.sink.clone(),
                capacity: opts.history,
                ring: Mutex::new(VecDeque::with_capacity(opts.history.min(1024))),
                fmu: fmu.clone(),
            },
        }));
        let callbacks = Box::into_raw(Box::new(fmi2CallbackFunctions {
            logger: Some(hevsim_fmi2_logger),
            allocateMemory: Some(calloc),
            freeMemory: Some(free),
            stepFinished: None,
            componentEnvironment: log as *mut c_void,
        }));
        // SAFETY: all pointers are valid C strings / the callback struct, alive for the instance's lifetime.
        let component = unsafe {
            (api.instantiate)(
                cname.as_ptr(),
                1, // fmi2CoSimulation
                fmu.guid.as_ptr(),
                fmu.resource_uri.as_ptr(),
                callbacks,
                opts.visible as c_int,
                opts.logging_on as c_int,
            )
        };
        if component.is_null() {
            // SAFETY: the FMU returned no component, so nothing refers to `log` or `callbacks` any more.
            let messages = unsafe { (*log).state.last(QUOTED_MESSAGES) };
            unsafe {
                drop(Box::from_raw(callbacks));
                drop(Box::from_raw(log));
            }
            return Err(fail(
                format!(
                    "it returned NULL: the FMU refused to instantiate (GUID {:?} from modelDescription.xml; a \
                     GUID mismatch between modelDescription.xml and the binary, or a missing resource, is the \
                     usual cause)",
                    fmu.description.guid
                ),
                messages,
            ));
        }
        fmu.live_instances.fetch_add(1, Ordering::SeqCst);
        let mut inst = FmuInstance {
            component,
            phase: Cell::new(Phase::Instantiated),
            id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
            states: Vec::new(),
            log,
            callbacks,
            _name: cname,
            fmu,
            v3: None,
            experiment: Cell::new((None, 0.0, None)),
            der_inputs: Vec::new(),
        };
        if !opts.debug_categories.is_empty() {
            let cats: Vec<&str> = opts.debug_categories.iter().map(String::as_str).collect();
            inst.set_debug_logging(true, &cats)?;
        }
        Ok(inst)
    }

    /// The FMI 2.0 functions; only reached by FMI 2.0 instances (every method dispatches FMI 3.0 first).
    #[inline]
    fn api(&self) -> &Fmi2Api {
        match &self.fmu.library.api {
            Api::Fmi2(a) => a,
            Api::Fmi3(_) => unreachable!("FMI 3.0 instances do not call FMI 2.0 functions"),
        }
    }

    /// FMI 3.0 `fmi3EnterStepMode`: only for an instance in Event Mode. This importer instantiates without event
    /// mode, so its instances are in Step Mode after initialisation and never need it.
    pub fn enter_step_mode(&mut self) -> Result<(), FmiError> {
        match self.v3 {
            Some(a) => self.simple3(
                "fmi3EnterStepMode",
                a.enter_step_mode,
                Some(Phase::StepMode),
            ),
            None => Err(self.error(
                "fmi3EnterStepMode",
                None,
                Some("not called: an FMI 2.0 FMU has no step mode function".into()),
            )),
        }
    }

    fn log_state(&self) -> &LogState {
        // SAFETY: `log` is valid until Drop.
        unsafe { &(*self.log).state }
    }

    /// The instance name given at instantiation.
    pub fn name(&self) -> &str {
        &self.log_state().instance
    }

    /// modelIdentifier of the FMU.
    pub fn model(&self) -> &str {
        &self.fmu.description.co_simulation.model_identifier
    }

    /// The loaded FMU this is an instance of.
    pub fn fmu(&self) -> super::Fmu {
        super::Fmu {
            inner: self.fmu.clone(),
        }
    }

    /// The FMU's model description.
    pub fn description(&self) -> &ParsedModelDescription {
        &self.fmu.description
    }

    /// Where the instance is in the FMI state machine.
    pub fn phase(&self) -> Phase {
        self.phase.get()
    }

    /// The last `n` log messages, oldest first.
    pub fn last_messages(&self, n: usize) -> Vec<LogMessage> {
        self.log_state().last(n)
    }

    /// Forget the kept log messages.
    pub fn clear_messages(&self) {
        self.log_state()
            .ring
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clear();
    }

    fn error(
        &self,
        function: &'static str,
        status: Option<Status>,
        detail: Option<String>,
    ) -> FmiError {
        FmiError {
            model: self.model().to_string(),
            instance: self.name().to_string(),
            function,
            status,
            detail,
            messages: self.log_state().last(QUOTED_MESSAGES),
        }
    }

    #[inline]
    fn alive(&self, function: &'static str) -> Result<(), FmiError> {
        if self.phase.get() == Phase::Fatal {
            return Err(self.no_more_calls(function));
        }
        Ok(())
    }

    #[cold]
    fn no_more_calls(&self, function: &'static str) -> FmiError {
        self.error(
            function,
            None,
            Some(
                "not called: the FMU returned fmi2Fatal earlier, no FMI function may be called"
                    .into(),
            ),
        )
    }

    #[inline]
    fn check(&self, function: &'static str, raw: c_int) -> Result<(), FmiError> {
        if raw == 0 {
            Ok(())
        } else {
            self.check_slow(function, raw)
        }
    }

    #[cold]
    fn check_slow(&self, function: &'static str, raw: c_int) -> Result<(), FmiError> {
        match Status::from_raw(raw) {
            Some(Status::Ok) => Ok(()),
            Some(Status::Warning) => {
                self.log_state().push(LogMessage {
                    instance: self.name().to_string(),
                    status: Status::Warning,
                    category: "hevsim".into(),
                    message: format!(
                        "{function} returned {}Warning",
                        if self.v3.is_some() { "fmi3" } else { "fmi2" }
                    ),
                });
                Ok(())
            }
            Some(s) => {
                match s {
                    Status::Error => self.phase.set(Phase::Error),
                    Status::Fatal => self.phase.set(Phase::Fatal),
                    _ => {}
                }
                Err(self.error(function, Some(s), None))
            }
            None => {
                self.phase.set(Phase::Error);
                Err(self.error(
                    function,
                    None,
                    Some(format!("returned the unknown status code {raw}")),
                ))
            }
        }
    }

    #[cold]
    fn len_mismatch(&self, function: &'static str, a: usize, b: usize) -> FmiError {
        self.error(
            function,
            None,
            Some(format!("not called: {a} value references but {b} values")),
        )
    }

    fn missing(&self, function: &'static str, flag: &str) -> FmiError {
        self.error(
            function,
            None,
            Some(format!(
                "not called: the FMU does not export {function} ({flag} is false in modelDescription.xml)"
            )),
        )
    }

    /// fmi2SetDebugLogging.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Result<(), FmiError> {
        const F: &str = "fmi2SetDebugLogging";
        if let Some(a) = self.v3 {
            return self.set_debug_logging3(&a, on, categories);
        }
        self.alive(F)?;
        let owned: Vec<CString> = categories
            .iter()
            .map(|c| CString::new(*c))
            .collect::<Result<_, _>>()
            .map_err(|_| self.error(F, None, Some("a category contains a NUL character".into())))?;
        let ptrs: Vec<*const c_char> = owned.iter().map(|c| c.as_ptr()).collect();
        let raw = unsafe {
            (self.api().set_debug_logging)(self.component, on as c_int, ptrs.len(), ptrs.as_ptr())
        };
        self.check(F, raw)
    }

    /// fmi2SetupExperiment.
    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), FmiError> {
        const F: &str = "fmi2SetupExperiment";
        if self.v3.is_some() {
            self.alive("fmi3EnterInitializationMode")?;
            self.experiment.set((tolerance, start_time, stop_time));
            return Ok(());
        }
        self.alive(F)?;
        let raw = unsafe {
            (self.api().setup_experiment)(
                self.component,
                tolerance.is_some() as c_int,
                tolerance.unwrap_or(0.0),
                start_time,
                stop_time.is_some() as c_int,
                stop_time.unwrap_or(0.0),
            )
        };
        self.check(F, raw)
    }

    /// fmi2EnterInitializationMode.
    pub fn enter_initialization_mode(&mut self) -> Result<(), FmiError> {
        const F: &str = "fmi2EnterInitializationMode";
        if let Some(a) = self.v3 {
            return self.enter_initialization_mode3(&a);
        }
        self.alive(F)?;
        let raw = unsafe { (self.api().enter_initialization_mode)(self.component) };
        self.check(F, raw)?;
        self.phase.set(Phase::InitializationMode);
        Ok(())
    }

    /// fmi2ExitInitializationMode.
    pub fn exit_initialization_mode(&mut self) -> Result<(), FmiError> {
        const F: &str = "fmi2ExitInitializationMode";
        if let Some(a) = self.v3 {
            return self.exit_initialization_mode3(&a);
        }
        self.alive(F)?;
        let raw = unsafe { (self.api().exit_initialization_mode)(self.component) };
        self.check(F, raw)?;
        self.phase.set(Phase::StepMode);
        Ok(())
    }

    /// fmi2DoStep(t, h, noSetFMUStatePriorToCurrentPoint = true).
    #[inline]
    pub fn do_step(&mut self, current_time: f64, step: f64) -> Result<(), FmiError> {
        self.do_step_with(current_time, step, true)
    }

    /// fmi2DoStep with an explicit noSetFMUStatePriorToCurrentPoint.
    #[inline]
    pub fn do_step_with(
        &mut self,
        current_time: f64,
        step: f64,
        no_set_fmu_state_prior: bool,
    ) -> Result<(), FmiError> {
        const F: &str = "fmi2DoStep";
        if let Some(a) = self.v3 {
            return self.do_step3(&a, current_time, step, no_set_fmu_state_prior);
        }
        self.alive(F)?;
        let raw = unsafe {
            (self.api().do_step)(
                self.component,
                current_time,
                step,
                no_set_fmu_state_prior as c_int,
            )
        };
        self.check(F, raw)
    }

    /// fmi2CancelStep.
    pub fn cancel_step(&mut self) -> Result<(), FmiError> {
        const F: &str = "fmi2CancelStep";
        if self.v3.is_some() {
            return Err(self.unsupported3(F));
        }
        self.alive(F)?;
        let raw = unsafe { (self.api().cancel_step)(self.component) };
        self.check(F, raw)
    }

    /// fmi2Terminate.
    pub fn terminate(&mut self) -> Result<(), FmiError> {
        const F: &str = "fmi2Terminate";
        if let Some(a) = self.v3 {
            return self.simple3("fmi3Terminate", a.terminate, Some(Phase::Terminated));
        }
        self.alive(F)?;
        let raw = unsafe { (self.api().terminate)(self.component) };
        self.check(F, raw)?;
        self.phase.set(Phase::Terminated);
        Ok(())
    }

    /// fmi2Reset: back to the state right after instantiation.
    pub fn reset(&mut self) -> Result<(), FmiError> {
        const F: &str = "fmi2Reset";
        if let Some(a) = self.v3 {
            return self.simple3("fmi3Reset", a.reset, Some(Phase::Instantiated));
        }
        self.alive(F)?;
        let raw = unsafe { (self.api().reset)(self.component) };
        self.check(F, raw)?;
        self.phase.set(Phase::Instantiated);
        Ok(())
    }

    /// fmi2GetReal.
    #[inline]
    pub fn get_real(&self, vrs: &[u32], values: &mut [f64]) -> Result<(), FmiError> {
        const F: &str = "fmi2GetReal";
        if vrs.len() != values.len() {
            return Err(self.len_mismatch(F, vrs.len(), values.len()));
        }
        self.alive(F)?;
        if let Some(a) = self.v3 {
            let raw = unsafe {
                (a.get_float64)(
                    self.component,
                    vrs.as_ptr(),
                    vrs.len(),
                    values.as_mut_ptr(),
                    values.len(),
                )
            };
            return self.check("fmi3GetFloat64", raw);
        }
        let raw = unsafe {
            (self.api().get_real)(self.component, vrs.as_ptr(), vrs.len(), values.as_mut_ptr())
        };
        self.check(F, raw)
    }

    /// fmi2SetReal.
    #[inline]
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), FmiError> {
        const F: &str = "fmi2SetReal";
        if vrs.len() != values.len() {
            return Err(self.len_mismatch(F, vrs.len(), values.len()));
        }
        self.alive(F)?;
        if let Some(a) = self.v3 {
            let raw = unsafe {
                (a.set_float64)(
                    self.component,
                    vrs.as_ptr(),
                    vrs.len(),
                    values.as_ptr(),
                    values.len(),
                )
            };
            return self.check("fmi3SetFloat64", raw);
        }
        let raw = unsafe {
            (self.api().set_real)(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr())
        };
        self.check(F, raw)
    }

    /// One Real by value reference.
    #[inline]
    pub fn get_real_value(&self, vr: u32) -> Result<f64, FmiError> {
        let mut v = [0.0];
        self.get_real(&[vr], &mut v)?;
        Ok(v[0])
    }

    /// Set one Real by value reference.
    #[inline]
    pub fn set_real_value(&mut self, vr: u32, value: f64) -> Result<(), FmiError> {
        self.set_real(&[vr], &[value])
    }

    /// fmi2GetInteger (also for Enumeration variables).
    #[inline]
    pub fn get_integer(&self, vrs: &[u32], values: &mut [i32]) -> Result<(), FmiError> {
        const F: &str = "fmi2GetInteger";
        if vrs.len() != values.len() {
            return Err(self.len_mismatch(F, vrs.len(), values.len()));
        }
        self.alive(F)?;
        if let Some(a) = self.v3 {
            let raw = unsafe {
                (a.get_int32)(
                    self.component,
                    vrs.as_ptr(),
                    vrs.len(),
                    values.as_mut_ptr(),
                    values.len(),
                )
            };
            return self.check("fmi3GetInt32", raw);
        }
        let raw = unsafe {
            (self.api().get_integer)(self.component, vrs.as_ptr(), vrs.len(), values.as_mut_ptr())
        };
        self.check(F, raw)
    }

    /// fmi2SetInteger (also for Enumeration variables).
    #[inline]
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), FmiError> {
        const F: &str = "fmi2SetInteger";
        if vrs.len() != values.len() {
            return Err(self.len_mismatch(F, vrs.len(), values.len()));
        }
        self.alive(F)?;
        if let Some(a) = self.v3 {
            let raw = unsafe {
                (a.set_int32)(
                    self.component,
                    vrs.as_ptr(),
                    vrs.len(),
                    values.as_ptr(),
                    values.len(),
                )
            };
            return self.check("fmi3SetInt32", raw);
        }
        let raw = unsafe {
            (self.api().set_integer)(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr())
        };
        self.check(F, raw)
    }

    /// fmi2GetBoolean (converted from fmi2Boolean through a stack buffer, in chunks of 64).
    pub fn get_boolean(&self, vrs: &[u32], values: &mut [bool]) -> Result<(), FmiError> {
        const F: &str = "fmi2GetBoolean";
        if vrs.len() != values.len() {
            return Err(self.len_mismatch(F, vrs.len(), values.len()));
        }
        self.alive(F)?;
        if let Some(a) = self.v3 {
            return self.get_boolean3(&a, vrs, values);
        }
        let mut buf = [0 as c_int; 64];
        for (vr, out) in vrs.chunks(64).zip(values.chunks_mut(64)) {
            let raw = unsafe {
                (self.api().get_boolean)(self.component, vr.as_ptr(), vr.len(), buf.as_mut_ptr())
            };
            self.check(F, raw)?;
            for (o, b) in out.iter_mut().zip(&buf) {
                *o = *b != 0;
            }
        }
        Ok(())
    }

    /// fmi2SetBoolean (in chunks of 64).
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<(), FmiError> {
        const F: &str = "fmi2SetBoolean";
        if vrs.len() != values.len() {
            return Err(self.len_mismatch(F, vrs.len(), values.len()));
        }
        self.alive(F)?;
        if let Some(a) = self.v3 {
            return self.set_boolean3(&a, vrs, values);
        }
        let mut buf = [0 as c_int; 64];
        for (vr, vals) in vrs.chunks(64).zip(values.chunks(64)) {
            for (b, v) in buf.iter_mut().zip(vals) {
                *b = *v as c_int;
            }
            let raw = unsafe {
                (self.api().set_boolean)(self.component, vr.as_ptr(), vr.len(), buf.as_ptr())
            };
            self.check(F, raw)?;
        }
        Ok(())
    }

    /// fmi2GetString (copied out at once: the FMU's pointers are valid only until its next call).
    pub fn get_string(&self, vrs: &[u32]) -> Result<Vec<String>, FmiError> {
        const F: &str = "fmi2GetString";
        self.alive(F)?;
        if let Some(a) = self.v3 {
            return self.get_string3(&a, vrs);
        }
        let mut ptrs: Vec<*const c_char> = vec![std::ptr::null(); vrs.len()];
        let raw = unsafe {
            (self.api().get_string)(self.component, vrs.as_ptr(), vrs.len(), ptrs.as_mut_ptr())
        };
        self.check(F, raw)?;
        Ok(ptrs.iter().map(|&p| unsafe { lossy(p) }).collect())
    }

    /// fmi2SetString.
    pub fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> Result<(), FmiError> {
        const F: &str = "fmi2SetString";
        if vrs.len() != values.len() {
            return Err(self.len_mismatch(F, vrs.len(), values.len()));
        }
        self.alive(F)?;
        if let Some(a) = self.v3 {
            return self.set_string3(&a, vrs, values);
        }
        let owned: Vec<CString> = values
            .iter()
            .map(|s| CString::new(*s))
            .collect::<Result<_, _>>()
            .map_err(|_| self.error(F, None, Some("a value contains a NUL character".into())))?;
        let ptrs: Vec<*const c_char> = owned.iter().map(|c| c.as_ptr()).collect();
        let raw = unsafe {
            (self.api().set_string)(self.component, vrs.as_ptr(), vrs.len(), ptrs.as_ptr())
        };
        self.check(F, raw)
    }

    /// fmi2SetRealInputDerivatives (needs canInterpolateInputs).
    pub fn set_real_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<(), FmiError> {
        const F: &str = "fmi2SetRealInputDerivatives";
        if let Some(a) = self.v3 {
            if vrs.len() != values.len() || vrs.len() != orders.len() {
                return Err(self.len_mismatch(F, vrs.len(), values.len().min(orders.len())));
            }
            self.alive(F)?;
            return self.set_input_derivatives3(&a, vrs, orders, values);
        }
        let f = self
            .api()
            .set_real_input_derivatives
            .ok_or_else(|| self.missing(F, "canInterpolateInputs"))?;
        if vrs.len() != values.len() || vrs.len() != orders.len() {
            return Err(self.len_mismatch(F, vrs.len(), values.len().min(orders.len())));
        }
        self.alive(F)?;
        let raw = unsafe {
            f(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                orders.as_ptr(),
                values.as_ptr(),
            )
        };
        self.check(F, raw)
    }

    /// fmi2GetRealOutputDerivatives (needs maxOutputDerivativeOrder > 0).
    pub fn get_real_output_derivatives(
        &self,
        vrs: &[u32],
        orders: &[i32],
        values: &mut [f64],
    ) -> Result<(), FmiError> {
        const F: &str = "fmi2GetRealOutputDerivatives";
        if self.v3.is_some() {
            return Err(self.unsupported3(F));
        }
        let f = self
            .api()
            .get_real_output_derivatives
            .ok_or_else(|| self.missing(F, "maxOutputDerivativeOrder > 0"))?;
        if vrs.len() != values.len() || vrs.len() != orders.len() {
            return Err(self.len_mismatch(F, vrs.len(), values.len().min(orders.len())));
        }
        self.alive(F)?;
        let raw = unsafe {
            f(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                orders.as_ptr(),
                values.as_mut_ptr(),
            )
        };
        self.check(F, raw)
    }

    /// fmi2GetDirectionalDerivative (needs providesDirectionalDerivative).
    pub fn get_directional_derivative(
        &self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<(), FmiError> {
        const F: &str = "fmi2GetDirectionalDerivative";
        if self.v3.is_some() {
            return Err(self.unsupported3(F));
        }
        let f = self
            .api()
            .get_directional_derivative
            .ok_or_else(|| self.missing(F, "providesDirectionalDerivative"))?;
        if knowns.len() != dv_known.len() || unknowns.len() != dv_unknown.len() {
            return Err(self.error(F, None, Some("not called: slice lengths differ".into())));
        }
        self.alive(F)?;
        let raw = unsafe {
            f(
                self.component,
                unknowns.as_ptr(),
                unknowns.len(),
                knowns.as_ptr(),
                knowns.len(),
                dv_known.as_ptr(),
                dv_unknown.as_mut_ptr(),
            )
        };
        self.check(F, raw)
    }

    /// fmi2GetFMUstate: a new saved state.
    pub fn get_fmu_state(&mut self) -> Result<FmuState, FmiError> {
        const F: &str = "fmi2GetFMUstate";
        if self.v3.is_some() {
            return Err(self.unsupported3(F));
        }
        let f = self
            .api()
            .get_fmu_state
            .ok_or_else(|| self.missing(F, "canGetAndSetFMUstate"))?;
        self.alive(F)?;
        let mut ptr: fmi2FMUstate = std::ptr::null_mut();
        let raw = unsafe { f(self.component, &mut ptr) };
        self.check(F, raw)?;
        self.states.push(ptr);
        Ok(FmuState {
            ptr,
            owner: self.id,
        })
    }

    /// fmi2GetFMUstate into an existing state (the FMU overwrites it).
    pub fn update_fmu_state(&mut self, state: &mut FmuState) -> Result<(), FmiError> {
        const F: &str = "fmi2GetFMUstate";
        if self.v3.is_some() {
            return Err(self.unsupported3(F));
        }
        self.own(F, state)?;
        let f = self
            .api()
            .get_fmu_state
            .ok_or_else(|| self.missing(F, "canGetAndSetFMUstate"))?;
        self.alive(F)?;
        let old = state.ptr;
        let raw = unsafe { f(self.component, &mut state.ptr) };
        if state.ptr != old {
            self.states.retain(|&p| p != old);
            self.states.push(state.ptr);
        }
        self.check(F, raw)
    }

    fn own(&self, function: &'static str, state: &FmuState) -> Result<(), FmiError> {
        if state.owner != self.id {
            return Err(self.error(
                function,
                None,
                Some("not called: the FMU state belongs to another instance".into()),
            ));
        }
        Ok(())
    }

    /// fmi2SetFMUstate.
    pub fn set_fmu_state(&mut self, state: &FmuState) -> Result<(), FmiError> {
        const F: &str = "fmi2SetFMUstate";
        if self.v3.is_some() {
            return Err(self.unsupported3(F));
        }
        self.own(F, state)?;
        let f = self
            .api()
            .set_fmu_state
            .ok_or_else(|| self.missing(F, "canGetAndSetFMUstate"))?;
        self.alive(F)?;
        let raw = unsafe { f(self.component, state.ptr) };
        self.check(F, raw)?;
        if matches!(self.phase.get(), Phase::Error) {
            self.phase.set(Phase::StepMode);
        }
        Ok(())
    }

    /// fmi2FreeFMUstate.
    pub fn free_fmu_state(&mut self, state: FmuState) -> Result<(), FmiError> {
        const F: &str = "fmi2FreeFMUstate";
        if self.v3.is_some() {
            return Err(self.unsupported3(F));
        }
        self.own(F, &state)?;
        let f = self
            .api()
            .free_fmu_state
            .ok_or_else(|| self.missing(F, "canGetAndSetFMUstate"))?;
        self.alive(F)?;
        let mut ptr = state.ptr;
        self.states.retain(|&p| p != state.ptr);
        let raw = unsafe { f(self.component, &mut ptr) };
        self.check(F, raw)
    }

    /// fmi2SerializedFMUstateSize + fmi2SerializeFMUstate.
    pub fn serialize_fmu_state(&mut self, state: &FmuState) -> Result<Vec<u8>, FmiError> {
        self.own("fmi2SerializeFMUstate", state)?;
        let size_fn = self
            .api()
            .serialized_fmu_state_size
            .ok_or_else(|| self.missing("fmi2SerializedFMUstateSize", "canSerializeFMUstate"))?;
        let ser = self
            .api()
            .serialize_fmu_state
            .ok_or_else(|| self.missing("fmi2SerializeFMUstate", "canSerializeFMUstate"))?;
        self.alive("fmi2SerializeFMUstate")?;
        let mut size = 0usize;
        let raw = unsafe { size_fn(self.component, state.ptr, &mut size) };
        self.check("fmi2SerializedFMUstateSize", raw)?;
        let mut buf = vec![0u8; size];
        let raw = unsafe {
            ser(
                self.component,
                state.ptr,
                buf.as_mut_ptr() as *mut c_char,
                size,
            )
        };
        self.check("fmi2SerializeFMUstate", raw)?;
        Ok(buf)
    }

    /// fmi2DeSerializeFMUstate: a new state from bytes made by [`Self::serialize_fmu_state`].
    pub fn deserialize_fmu_state(&mut self, bytes: &[u8]) -> Result<FmuState, FmiError> {
        const F: &str = "fmi2DeSerializeFMUstate";
        if self.v3.is_some() {
            return Err(self.unsupported3(F));
        }
        let f = self
            .api()
            .de_serialize_fmu_state
            .ok_or_else(|| self.missing(F, "canSerializeFMUstate"))?;
        self.alive(F)?;
        let mut ptr: fmi2FMUstate = std::ptr::null_mut();
        let raw = unsafe {
            f(
                self.component,
                bytes.as_ptr() as *const c_char,
                bytes.len(),
                &mut ptr,
            )
        };
        self.check(F, raw)?;
        self.states.push(ptr);
        Ok(FmuState {
            ptr,
            owner: self.id,
        })
    }

    /// fmi2GetStatus.
    pub fn get_status(&self, kind: StatusKind) -> Result<Status, FmiError> {
        const F: &str = "fmi2GetStatus";
        if self.v3.is_some() {
            return Err(self.unsupported3(F));
        }
        self.alive(F)?;
        let mut v: c_int = 0;
        let raw = unsafe { (self.api().get_status)(self.component, kind as c_int, &mut v) };
        self.check(F, raw)?;
        Status::from_raw(v)
            .ok_or_else(|| self.error(F, None, Some(format!("unknown status value {v}"))))
    }

    /// fmi2GetRealStatus (e.g. LastSuccessfulTime).
    pub fn get_real_status(&self, kind: StatusKind) -> Result<f64, FmiError> {
        const F: &str = "fmi2GetRealStatus";
        if self.v3.is_some() {
            return Err(self.unsupported3(F));
        }
        self.alive(F)?;
        let mut v = 0.0;
        let raw = unsafe { (self.api().get_real_status)(self.component, kind as c_int, &mut v) };
        self.check(F, raw)?;
        Ok(v)
    }

    /// fmi2GetIntegerStatus.
    pub fn get_integer_status(&self, kind: StatusKind) -> Result<i32, FmiError> {
        const F: &str = "fmi2GetIntegerStatus";
        if self.v3.is_some() {
            return Err(self.unsupported3(F));
        }
        self.alive(F)?;
        let mut v: c_int = 0;
        let raw = unsafe { (self.api().get_integer_status)(self.component, kind as c_int, &mut v) };
        self.check(F, raw)?;
        Ok(v)
    }

    /// fmi2GetBooleanStatus (e.g. Terminated after a discarded step).
    pub fn get_boolean_status(&self, kind: StatusKind) -> Result<bool, FmiError> {
        const F: &str = "fmi2GetBooleanStatus";
        if self.v3.is_some() {
            return Err(self.unsupported3(F));
        }
        self.alive(F)?;
        let mut v: c_int = 0;
        let raw = unsafe { (self.api().get_boolean_status)(self.component, kind as c_int, &mut v) };
        self.check(F, raw)?;
        Ok(v != 0)
    }

    /// fmi2GetStringStatus.
    pub fn get_string_status(&self, kind: StatusKind) -> Result<String, FmiError> {
        const F: &str = "fmi2GetStringStatus";
        if self.v3.is_some() {
            return Err(self.unsupported3(F));
        }
        self.alive(F)?;
        let mut v: *const c_char = std::ptr::null();
        let raw = unsafe { (self.api().get_string_status)(self.component, kind as c_int, &mut v) };
        self.check(F, raw)?;
        Ok(unsafe { lossy(v) })
    }
}

impl Drop for FmuInstance {
    fn drop(&mut self) {
        self.fmu.live_instances.fetch_sub(1, Ordering::SeqCst);
        if self.phase.get() == Phase::Fatal {
            // No FMI call is allowed any more: leak the component and what it may still refer to.
            return;
        }
        if matches!(
            self.phase.get(),
            Phase::InitializationMode | Phase::StepMode
        ) {
            let _ = self.terminate();
        }
        if self.phase.get() == Phase::Fatal {
            return;
        }
        if let Some(a) = self.v3 {
            // SAFETY: freed once; afterwards the FMU no longer uses the log environment.
            unsafe {
                (a.free_instance)(self.component);
                drop(Box::from_raw(self.log));
            }
            return;
        }
        if let Some(f) = self.api().free_fmu_state {
            for mut p in std::mem::take(&mut self.states) {
                unsafe {
                    f(self.component, &mut p);
                }
            }
        }
        // SAFETY: the component is freed once; afterwards the FMU no longer uses the callbacks or the env.
        unsafe {
            (self.api().free_instance)(self.component);
            drop(Box::from_raw(self.callbacks));
            drop(Box::from_raw(self.log));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instance_is_send() {
        fn check<T: Send>() {}
        check::<FmuInstance>();
        check::<FmuState>();
    }
}
