//! Helpers of the FMI 2.0 conformance suite (tests in `tests/`): the C types and function signatures of the FMI 2.0
//! Co-Simulation interface declared here (not taken from `hevsim-fmi2`, so the tests see the binaries as any importer
//! does), loading of `HevPlant.fmu` / `HevController.fmu` from an extracted archive with `libloading`, a logger that
//! records every message per instance, and a thin [`Instance`] wrapper whose calls still take raw pointers so that
//! tests can pass null pointers and garbage.
//!
//! The FMUs are read from `$HEVSIM_FMU_DIR`, else `<workspace>/target/fmu`; build them with `cargo xtask fmus`
//! (`cargo xtask test` does, and sets `HEVSIM_FMU_DIR`). A missing or stale FMU (GUID not that of the current
//! variable table) fails the tests with that advice. The test files:
//!
//! - `state_machine.rs`: every function in every state (FMI 2.0 section 4.2.4), getters after terminate, reset.
//! - `arguments.rs`: invalid arguments of every kind, fmi2Instantiate, logging, status functions.
//! - `fmu_state.rs`: FMU states and their serialisation, garbage and truncated states.
//! - `fuzz_calls.rs`: proptest over random call sequences of both FMUs.
//! - `fuzz_parsers.rs`: proptest over the cycle CSV, Q-table JSON, modelDescription.xml and `.fmu` parsers.
//! - `threads.rs`: concurrent instances equal sequential runs bit for bit.
//! - `udds_episode.rs`: learning runs over UDDS, the same on linux64 and win64.
//! - `win64_binaries.rs`: the win64 DLLs' export and import tables (read on the build machine).
//!
//! Built for `aarch64-unknown-linux-gnu` (run under qemu-user), they load `binaries/aarch64-linux/*.so` of the FMI
//! 3.0 FMUs in `fmi3/`.
//! Built for `x86_64-pc-windows-gnu`, the suites load `binaries/win64/*.dll` instead of `binaries/linux64/*.so`;
//! `wine/run.sh` runs them under Wine (`cargo xtask test` does, see its `platform::WINE_SUITES`).
//!
//! The proptest files use a fixed seed and `PROPTEST_CASES` (default 256) cases; set `PROPTEST_RNG_SEED` and
//! `PROPTEST_CASES` to explore further. `valgrind.sh` runs test files under valgrind's memcheck (by default the
//! argument, state-machine, FMU-state and random call-sequence tests, with 64 proptest cases).
#![allow(non_camel_case_types, non_snake_case, non_upper_case_globals)]
// The helpers pass pointers through to the FMU on purpose (tests hand it null and garbage): not `unsafe fn`.
#![allow(clippy::missing_safety_doc, clippy::not_unsafe_ptr_arg_deref)]

use hevsim_fmi2::{ModelDescription, VarType};
use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

// ---------------------------------------------------------------------------------------------------------------
// fmi2TypesPlatform.h / fmi2FunctionTypes.h
// ---------------------------------------------------------------------------------------------------------------

pub type fmi2Component = *mut c_void;
pub type fmi2ComponentEnvironment = *mut c_void;
pub type fmi2FMUstate = *mut c_void;
pub type fmi2ValueReference = c_uint;
pub type fmi2Real = f64;
pub type fmi2Integer = c_int;
pub type fmi2Boolean = c_int;
pub type fmi2String = *const c_char;
pub type fmi2Byte = c_char;
/// An enum in C, received as an int so that any value the FMU returns can be inspected.
pub type fmi2Status = c_int;
pub type fmi2Type = c_int;
pub type fmi2StatusKind = c_int;

pub const fmi2OK: fmi2Status = 0;
pub const fmi2Warning: fmi2Status = 1;
pub const fmi2Discard: fmi2Status = 2;
pub const fmi2Error: fmi2Status = 3;
pub const fmi2Fatal: fmi2Status = 4;
pub const fmi2Pending: fmi2Status = 5;

pub const fmi2ModelExchange: fmi2Type = 0;
pub const fmi2CoSimulation: fmi2Type = 1;

pub const fmi2DoStepStatus: fmi2StatusKind = 0;
pub const fmi2PendingStatus: fmi2StatusKind = 1;
pub const fmi2LastSuccessfulTime: fmi2StatusKind = 2;
pub const fmi2Terminated: fmi2StatusKind = 3;

pub const fmi2True: fmi2Boolean = 1;
pub const fmi2False: fmi2Boolean = 0;

/// The logger as C declares it (variadic).
pub type fmi2CallbackLogger = unsafe extern "C" fn(
    fmi2ComponentEnvironment,
    fmi2String,
    fmi2Status,
    fmi2String,
    fmi2String,
    ...
);
/// Our logger: the five fixed arguments only. The FMUs pass the whole message as the format string (with `%`
/// doubled), so the variadic arguments are never needed.
pub type PlainLogger =
    unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String);

#[repr(C)]
#[derive(Clone, Copy)]
pub struct fmi2CallbackFunctions {
    pub logger: Option<fmi2CallbackLogger>,
    pub allocateMemory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    pub freeMemory: Option<unsafe extern "C" fn(*mut c_void)>,
    pub stepFinished: Option<unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2Status)>,
    pub componentEnvironment: fmi2ComponentEnvironment,
}

macro_rules! api {
    ($( $field:ident = $sym:literal : $ty:ty ),* $(,)?) => {
        /// Every FMI 2.0 Co-Simulation function, resolved from the shared library with its exact C signature.
        #[derive(Clone, Copy)]
        pub struct Api { $( pub $field: $ty, )* }

        impl Api {
            unsafe fn load(lib: &libloading::Library) -> Result<Api, String> {
                Ok(Api { $( $field: *lib.get::<$ty>($sym).map_err(|e| format!("symbol {}: {e}", $sym))?, )* })
            }
        }

        /// The names of every function of [`Api`].
        pub const FUNCTION_NAMES: &[&str] = &[ $( $sym ),* ];
    };
}

type Comp = fmi2Component;
type St_ = fmi2Status;

api! {
    get_types_platform = "fmi2GetTypesPlatform": unsafe extern "C" fn() -> fmi2String,
    get_version = "fmi2GetVersion": unsafe extern "C" fn() -> fmi2String,
    set_debug_logging = "fmi2SetDebugLogging": unsafe extern "C" fn(Comp, fmi2Boolean, usize, *const fmi2String) -> St_,
    instantiate = "fmi2Instantiate": unsafe extern "C" fn(
        fmi2String, fmi2Type, fmi2String, fmi2String, *const fmi2CallbackFunctions, fmi2Boolean, fmi2Boolean,
    ) -> Comp,
    free_instance = "fmi2FreeInstance": unsafe extern "C" fn(Comp),
    setup_experiment = "fmi2SetupExperiment": unsafe extern "C" fn(Comp, fmi2Boolean, f64, f64, fmi2Boolean, f64) -> St_,
    enter_initialization_mode = "fmi2EnterInitializationMode": unsafe extern "C" fn(Comp) -> St_,
    exit_initialization_mode = "fmi2ExitInitializationMode": unsafe extern "C" fn(Comp) -> St_,
    terminate = "fmi2Terminate": unsafe extern "C" fn(Comp) -> St_,
    reset = "fmi2Reset": unsafe extern "C" fn(Comp) -> St_,
    get_real = "fmi2GetReal": unsafe extern "C" fn(Comp, *const fmi2ValueReference, usize, *mut fmi2Real) -> St_,
    get_integer = "fmi2GetInteger": unsafe extern "C" fn(Comp, *const fmi2ValueReference, usize, *mut fmi2Integer) -> St_,
    get_boolean = "fmi2GetBoolean": unsafe extern "C" fn(Comp, *const fmi2ValueReference, usize, *mut fmi2Boolean) -> St_,
    get_string = "fmi2GetString": unsafe extern "C" fn(Comp, *const fmi2ValueReference, usize, *mut fmi2String) -> St_,
    set_real = "fmi2SetReal": unsafe extern "C" fn(Comp, *const fmi2ValueReference, usize, *const fmi2Real) -> St_,
    set_integer = "fmi2SetInteger": unsafe extern "C" fn(Comp, *const fmi2ValueReference, usize, *const fmi2Integer) -> St_,
    set_boolean = "fmi2SetBoolean": unsafe extern "C" fn(Comp, *const fmi2ValueReference, usize, *const fmi2Boolean) -> St_,
    set_string = "fmi2SetString": unsafe extern "C" fn(Comp, *const fmi2ValueReference, usize, *const fmi2String) -> St_,
    get_fmu_state = "fmi2GetFMUstate": unsafe extern "C" fn(Comp, *mut fmi2FMUstate) -> St_,
    set_fmu_state = "fmi2SetFMUstate": unsafe extern "C" fn(Comp, fmi2FMUstate) -> St_,
    free_fmu_state = "fmi2FreeFMUstate": unsafe extern "C" fn(Comp, *mut fmi2FMUstate) -> St_,
    serialized_fmu_state_size = "fmi2SerializedFMUstateSize": unsafe extern "C" fn(Comp, fmi2FMUstate, *mut usize) -> St_,
    serialize_fmu_state = "fmi2SerializeFMUstate": unsafe extern "C" fn(Comp, fmi2FMUstate, *mut fmi2Byte, usize) -> St_,
    de_serialize_fmu_state = "fmi2DeSerializeFMUstate": unsafe extern "C" fn(Comp, *const fmi2Byte, usize, *mut fmi2FMUstate) -> St_,
    get_directional_derivative = "fmi2GetDirectionalDerivative": unsafe extern "C" fn(
        Comp, *const fmi2ValueReference, usize, *const fmi2ValueReference, usize, *const f64, *mut f64,
    ) -> St_,
    set_real_input_derivatives = "fmi2SetRealInputDerivatives": unsafe extern "C" fn(
        Comp, *const fmi2ValueReference, usize, *const fmi2Integer, *const f64,
    ) -> St_,
    get_real_output_derivatives = "fmi2GetRealOutputDerivatives": unsafe extern "C" fn(
        Comp, *const fmi2ValueReference, usize, *const fmi2Integer, *mut f64,
    ) -> St_,
    do_step = "fmi2DoStep": unsafe extern "C" fn(Comp, f64, f64, fmi2Boolean) -> St_,
    cancel_step = "fmi2CancelStep": unsafe extern "C" fn(Comp) -> St_,
    get_status = "fmi2GetStatus": unsafe extern "C" fn(Comp, fmi2StatusKind, *mut fmi2Status) -> St_,
    get_real_status = "fmi2GetRealStatus": unsafe extern "C" fn(Comp, fmi2StatusKind, *mut f64) -> St_,
    get_integer_status = "fmi2GetIntegerStatus": unsafe extern "C" fn(Comp, fmi2StatusKind, *mut fmi2Integer) -> St_,
    get_boolean_status = "fmi2GetBooleanStatus": unsafe extern "C" fn(Comp, fmi2StatusKind, *mut fmi2Boolean) -> St_,
    get_string_status = "fmi2GetStringStatus": unsafe extern "C" fn(Comp, fmi2StatusKind, *mut fmi2String) -> St_,
}

// ---------------------------------------------------------------------------------------------------------------
// Loading the FMUs
// ---------------------------------------------------------------------------------------------------------------

/// Which of the two FMUs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Plant,
    Controller,
}

impl Kind {
    pub fn id(self) -> &'static str {
        match self {
            Kind::Plant => "HevPlant",
            Kind::Controller => "HevController",
        }
    }
    /// The variable table the FMU was generated from.
    pub fn description(self) -> &'static ModelDescription {
        match self {
            Kind::Plant => &hevsim_model_description::plant::DESCRIPTION,
            Kind::Controller => &hevsim_model_description::controller::DESCRIPTION,
        }
    }
}

/// One loaded FMU: its extracted folder, its library and its functions.
pub struct Fmu {
    pub kind: Kind,
    pub api: Api,
    /// The GUID of the shipped modelDescription.xml.
    pub guid: String,
    /// `file://` URI of the extracted resources folder.
    pub resource_uri: String,
    /// The shipped modelDescription.xml.
    pub xml: String,
    /// The extraction folder (removed when the test process exits).
    pub dir: PathBuf,
    pub fmu_path: PathBuf,
    _lib: libloading::Library,
}

/// Where the FMUs are: `$HEVSIM_FMU_DIR`, else `<workspace>/target/fmu`.
pub fn fmu_dir() -> PathBuf {
    match std::env::var_os("HEVSIM_FMU_DIR") {
        Some(d) if !d.is_empty() => PathBuf::from(d),
        _ => workspace_root().join("target/fmu"),
    }
}

pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .expect("tests/conformance is two levels below the workspace root")
        .to_path_buf()
}

static EXTRACTED: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

extern "C" fn remove_extracted() {
    if let Ok(dirs) = EXTRACTED.lock() {
        for d in dirs.iter() {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

extern "C" {
    fn atexit(cb: extern "C" fn()) -> c_int;
}

fn register_cleanup(dir: PathBuf) {
    static HOOK: OnceLock<()> = OnceLock::new();
    HOOK.get_or_init(|| unsafe {
        atexit(remove_extracted);
    });
    EXTRACTED.lock().unwrap().push(dir);
}

/// `file://` URI of an absolute path, percent-encoding everything but unreserved characters and `/`. On Windows
/// the URI is `file:///C:/...` (separators as slashes), as FMI importers there write it.
pub fn file_uri(path: &Path) -> String {
    let mut uri = String::from("file://");
    #[cfg(unix)]
    let bytes = {
        use std::os::unix::ffi::OsStrExt;
        path.as_os_str().as_bytes().to_vec()
    };
    #[cfg(windows)]
    let bytes = format!("/{}", path.to_str().expect("a UTF-8 path"))
        .replace('\\', "/")
        .into_bytes();
    for &b in &bytes {
        if b.is_ascii_alphanumeric() || b"-._~/".contains(&b) {
            uri.push(b as char);
        } else {
            uri.push_str(&format!("%{b:02X}"));
        }
    }
    uri
}

/// The platform folder and file name of a model identifier's binary for the platform of this build: FMI 2.0's,
/// or on aarch64 FMI 3.0's (FMI 2.0 names no ARM platform; see [`load`]).
pub fn binary_in_fmu(id: &str) -> String {
    if cfg!(windows) {
        format!("binaries/win64/{id}.dll")
    } else if cfg!(target_arch = "aarch64") {
        format!("binaries/aarch64-linux/{id}.so")
    } else {
        format!("binaries/linux64/{id}.so")
    }
}

/// On aarch64 the binary comes from the FMI 3.0 FMU `fmi3/<id>.fmu` beside the FMI 2.0 one: it is the same binary,
/// exporting the FMI 2.0 functions these suites call as well, and FMI 2.0 has no aarch64 platform folder.
fn extract_aarch64_binary(dir: &Path, id: &str, out: &Path) {
    let path = dir.join("fmi3").join(format!("{id}.fmu"));
    let file = std::fs::File::open(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}: the aarch64 binaries are in the FMI 3.0 FMUs (`cargo xtask fmus`)",
            path.display()
        )
    });
    let mut zip = zip::ZipArchive::new(file)
        .unwrap_or_else(|e| panic!("{}: not a zip archive: {e}", path.display()));
    let name = binary_in_fmu(id);
    let mut entry = zip
        .by_name(&name)
        .unwrap_or_else(|e| panic!("{}: {name}: {e}", path.display()));
    let target = out.join(&name);
    std::fs::create_dir_all(target.parent().unwrap()).unwrap();
    let mut f =
        std::fs::File::create(&target).unwrap_or_else(|e| panic!("{}: {e}", target.display()));
    std::io::copy(&mut entry, &mut f).unwrap_or_else(|e| panic!("{}: {e}", target.display()));
}

fn attribute<'a>(xml: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let start = xml.find(&key)? + key.len();
    let len = xml[start..].find('"')?;
    Some(&xml[start..start + len])
}

fn load(kind: Kind) -> Fmu {
    let dir = fmu_dir();
    let path = dir.join(format!("{}.fmu", kind.id()));
    if !path.is_file() {
        panic!(
            "{} not found: build the FMUs first with `cargo xtask fmus` (or point HEVSIM_FMU_DIR at the folder \
             that holds HevPlant.fmu and HevController.fmu, e.g. $CARGO_TARGET_DIR/fmu when building with \
             CARGO_TARGET_DIR)",
            path.display()
        );
    }
    let file = std::fs::File::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut zip = zip::ZipArchive::new(file)
        .unwrap_or_else(|e| panic!("{}: not a zip archive: {e}", path.display()));
    let out = tempfile::Builder::new()
        // A space and a non-ASCII letter in the path, so that every test exercises their escaping in the URI.
        .prefix(&format!("hevsim conformance é-{}-", kind.id()))
        .tempdir()
        .expect("temporary folder")
        .keep();
    register_cleanup(out.clone());
    zip.extract(&out)
        .unwrap_or_else(|e| panic!("{}: cannot extract: {e}", path.display()));
    let xml = std::fs::read_to_string(out.join("modelDescription.xml"))
        .unwrap_or_else(|e| panic!("{}: modelDescription.xml: {e}", path.display()));
    let guid = attribute(&xml, "guid")
        .unwrap_or_else(|| panic!("{}: modelDescription.xml has no guid", path.display()))
        .to_string();
    let expected = kind.description().guid();
    if guid != expected {
        panic!(
            "{} is stale: its GUID {guid} is not the GUID {expected} of the current variable table; rebuild the \
             FMUs with `cargo xtask fmus`",
            path.display()
        );
    }
    if cfg!(target_arch = "aarch64") {
        extract_aarch64_binary(&dir, kind.id(), &out);
    }
    let so = out.join(binary_in_fmu(kind.id()));
    let lib = unsafe { libloading::Library::new(&so) }
        .unwrap_or_else(|e| panic!("cannot load {}: {e}", so.display()));
    let api = unsafe { Api::load(&lib) }.unwrap_or_else(|e| panic!("{}: {e}", so.display()));
    Fmu {
        kind,
        api,
        guid,
        resource_uri: file_uri(&out.join("resources")),
        xml,
        dir: out,
        fmu_path: path,
        _lib: lib,
    }
}

/// HevPlant.fmu, loaded once per test process.
pub fn plant() -> &'static Fmu {
    static F: OnceLock<Fmu> = OnceLock::new();
    F.get_or_init(|| load(Kind::Plant))
}

/// HevController.fmu, loaded once per test process.
pub fn controller() -> &'static Fmu {
    static F: OnceLock<Fmu> = OnceLock::new();
    F.get_or_init(|| load(Kind::Controller))
}

pub fn fmu(kind: Kind) -> &'static Fmu {
    match kind {
        Kind::Plant => plant(),
        Kind::Controller => controller(),
    }
}

pub fn both() -> [&'static Fmu; 2] {
    [plant(), controller()]
}

// ---------------------------------------------------------------------------------------------------------------
// The logger
// ---------------------------------------------------------------------------------------------------------------

/// One message an FMU sent to the logger.
#[derive(Clone, Debug)]
pub struct Msg {
    pub instance: String,
    pub status: fmi2Status,
    pub category: String,
    pub text: String,
}

/// Where the messages of one instance go (its address is the componentEnvironment).
#[derive(Default)]
pub struct Sink {
    pub msgs: Mutex<Vec<Msg>>,
}

fn lossy(p: fmi2String) -> String {
    if p.is_null() {
        "<null>".into()
    } else {
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

unsafe extern "C" fn record(
    env: fmi2ComponentEnvironment,
    name: fmi2String,
    status: fmi2Status,
    category: fmi2String,
    message: fmi2String,
) {
    let msg = Msg {
        instance: lossy(name),
        status,
        category: lossy(category),
        text: lossy(message),
    };
    if env.is_null() {
        // Not ours: the FMU lost the componentEnvironment. Reported by the checks through the missing message.
        eprintln!("logger called with a null componentEnvironment: {msg:?}");
        return;
    }
    let sink = &*(env as *const Sink);
    if let Ok(mut m) = sink.msgs.lock() {
        m.push(msg);
    }
}

/// Our recording logger as the variadic C type (see [`PlainLogger`]).
pub fn recording_logger() -> fmi2CallbackLogger {
    unsafe { std::mem::transmute::<PlainLogger, fmi2CallbackLogger>(record) }
}

/// The category the layer must use for a status.
pub fn category_of(status: fmi2Status) -> &'static str {
    match status {
        fmi2OK => "logEvents",
        fmi2Warning => "logStatusWarning",
        fmi2Discard => "logStatusDiscard",
        fmi2Error => "logStatusError",
        fmi2Fatal => "logStatusFatal",
        _ => "?",
    }
}

pub fn status_name(s: fmi2Status) -> String {
    match s {
        fmi2OK => "fmi2OK".into(),
        fmi2Warning => "fmi2Warning".into(),
        fmi2Discard => "fmi2Discard".into(),
        fmi2Error => "fmi2Error".into(),
        fmi2Fatal => "fmi2Fatal".into(),
        fmi2Pending => "fmi2Pending".into(),
        x => format!("invalid status {x}"),
    }
}

// ---------------------------------------------------------------------------------------------------------------
// Instances
// ---------------------------------------------------------------------------------------------------------------

/// The FMI 2.0 Co-Simulation states reachable with a synchronous fmi2DoStep.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum St {
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
}

pub const ALL_STATES: [St; 6] = [
    St::Instantiated,
    St::InitializationMode,
    St::StepComplete,
    St::StepFailed,
    St::Terminated,
    St::Error,
];

/// Arguments of fmi2Instantiate.
#[derive(Clone, Debug)]
pub struct InstantiateArgs {
    pub name: Option<CString>,
    pub fmu_type: fmi2Type,
    pub guid: Option<CString>,
    pub resource_location: Option<CString>,
    pub logging_on: bool,
    /// Pass a null `functions` pointer.
    pub null_callbacks: bool,
    /// Pass `functions` with a null logger.
    pub null_logger: bool,
}

impl InstantiateArgs {
    pub fn valid(fmu: &Fmu, logging_on: bool) -> InstantiateArgs {
        InstantiateArgs {
            name: Some(CString::new(format!("{}-instance", fmu.kind.id())).unwrap()),
            fmu_type: fmi2CoSimulation,
            guid: Some(CString::new(fmu.guid.clone()).unwrap()),
            resource_location: Some(CString::new(fmu.resource_uri.clone()).unwrap()),
            logging_on,
            null_callbacks: false,
            null_logger: false,
        }
    }
}

fn opt_ptr(s: &Option<CString>) -> fmi2String {
    s.as_ref().map_or(std::ptr::null(), |s| s.as_ptr())
}

/// What one call returned and logged.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub status: fmi2Status,
    pub msgs: Vec<Msg>,
}

/// One instance of a loaded FMU with its own logger sink. Freed on drop.
pub struct Instance {
    pub fmu: &'static Fmu,
    pub c: fmi2Component,
    pub name: String,
    pub sink: Box<Sink>,
    _callbacks: Box<fmi2CallbackFunctions>,
}

/// A component may be handed to another thread (one thread at a time), as FMI allows.
unsafe impl Send for Instance {}

impl Instance {
    /// fmi2Instantiate with valid arguments; panics with the FMU's messages on NULL.
    pub fn new(fmu: &'static Fmu, logging_on: bool) -> Instance {
        Instance::with(fmu, &InstantiateArgs::valid(fmu, logging_on)).unwrap_or_else(|msgs| {
            panic!("{}: fmi2Instantiate returned NULL: {msgs:?}", fmu.kind.id())
        })
    }

    /// fmi2Instantiate with the given arguments: the instance, or the messages logged when it returned NULL.
    pub fn with(fmu: &'static Fmu, a: &InstantiateArgs) -> Result<Instance, Vec<Msg>> {
        let sink = Box::<Sink>::default();
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: (!a.null_logger).then(recording_logger),
            allocateMemory: Some(alloc_memory),
            freeMemory: Some(free_memory),
            stepFinished: None,
            componentEnvironment: &*sink as *const Sink as *mut c_void,
        });
        let functions: *const fmi2CallbackFunctions = if a.null_callbacks {
            std::ptr::null()
        } else {
            &*callbacks
        };
        let c = unsafe {
            (fmu.api.instantiate)(
                opt_ptr(&a.name),
                a.fmu_type,
                opt_ptr(&a.guid),
                opt_ptr(&a.resource_location),
                functions,
                fmi2False,
                a.logging_on as fmi2Boolean,
            )
        };
        if c.is_null() {
            return Err(sink.msgs.lock().unwrap().clone());
        }
        Ok(Instance {
            fmu,
            c,
            name: a
                .name
                .as_ref()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            sink,
            _callbacks: callbacks,
        })
    }

    pub fn api(&self) -> &'static Api {
        &self.fmu.api
    }
    pub fn kind(&self) -> Kind {
        self.fmu.kind
    }

    pub fn messages(&self) -> Vec<Msg> {
        self.sink.msgs.lock().unwrap().clone()
    }
    pub fn message_count(&self) -> usize {
        self.sink.msgs.lock().unwrap().len()
    }
    pub fn messages_since(&self, n: usize) -> Vec<Msg> {
        self.sink.msgs.lock().unwrap()[n..].to_vec()
    }
    pub fn last_message(&self) -> String {
        self.sink
            .msgs
            .lock()
            .unwrap()
            .last()
            .map(|m| m.text.clone())
            .unwrap_or_default()
    }

    /// Runs one raw call and returns its status with the messages it logged.
    pub fn call(&self, f: impl FnOnce(&Api, fmi2Component) -> fmi2Status) -> Outcome {
        let n = self.message_count();
        let status = f(self.api(), self.c);
        Outcome {
            status,
            msgs: self.messages_since(n),
        }
    }

    /// Runs one raw call and checks its status and, for any non-OK status, that a message naming `func` was
    /// logged with that status and its category. Returns the outcome for further checks.
    #[track_caller]
    pub fn expect(
        &self,
        expected: fmi2Status,
        func: &str,
        f: impl FnOnce(&Api, fmi2Component) -> fmi2Status,
    ) -> Outcome {
        let out = self.call(f);
        let problems = self.problems(Some(expected), func, &out);
        assert!(problems.is_empty(), "{}", problems.join("\n"));
        out
    }

    /// What is wrong with an outcome: a status other than `expected` (if given) or outside {OK, Warning, Discard,
    /// Error}; a message under the wrong category or instance name, empty, or reporting a panic; a non-OK status
    /// without a message of that status naming `func`.
    pub fn problems(&self, expected: Option<fmi2Status>, func: &str, out: &Outcome) -> Vec<String> {
        let id = self.kind().id();
        let mut p = Vec::new();
        if let Some(e) = expected {
            if out.status != e {
                p.push(format!(
                    "{id} {func}: returned {} instead of {}; messages: {:?}",
                    status_name(out.status),
                    status_name(e),
                    out.msgs
                ));
            }
        }
        if !(fmi2OK..=fmi2Error).contains(&out.status) {
            p.push(format!(
                "{id} {func}: returned {} (never allowed here); messages: {:?}",
                status_name(out.status),
                out.msgs
            ));
        }
        for m in &out.msgs {
            if m.category != category_of(m.status) {
                p.push(format!(
                    "{id} {func}: message logged under the wrong category: {m:?}"
                ));
            }
            if m.instance != self.name {
                p.push(format!(
                    "{id} {func}: message with the wrong instance name: {m:?}"
                ));
            }
            if m.text.trim().is_empty() {
                p.push(format!("{id} {func}: empty message: {m:?}"));
            }
            // The layer turns a panic into fmi2Error with "internal error: <panic message>": a safety net, never
            // an intended answer.
            if m.text.contains("internal error") {
                p.push(format!("{id} {func}: the FMU panicked: {m:?}"));
            }
        }
        if out.status != fmi2OK
            && !out
                .msgs
                .iter()
                .any(|m| m.status == out.status && m.text.contains(func))
        {
            p.push(format!(
                "{id} {func}: returned {} without logging a {} message naming {func}; messages: {:?}",
                status_name(out.status),
                category_of(out.status),
                out.msgs
            ));
        }
        p
    }

    // ----- convenience wrappers (valid pointers) -----

    pub fn setup(&self, start: f64, stop: Option<f64>) -> fmi2Status {
        unsafe {
            (self.api().setup_experiment)(
                self.c,
                fmi2False,
                0.0,
                start,
                stop.is_some() as fmi2Boolean,
                stop.unwrap_or(0.0),
            )
        }
    }
    pub fn enter(&self) -> fmi2Status {
        unsafe { (self.api().enter_initialization_mode)(self.c) }
    }
    pub fn exit(&self) -> fmi2Status {
        unsafe { (self.api().exit_initialization_mode)(self.c) }
    }
    pub fn terminate(&self) -> fmi2Status {
        unsafe { (self.api().terminate)(self.c) }
    }
    pub fn reset(&self) -> fmi2Status {
        unsafe { (self.api().reset)(self.c) }
    }
    pub fn step(&self, t: f64, h: f64) -> fmi2Status {
        unsafe { (self.api().do_step)(self.c, t, h, fmi2True) }
    }

    /// setupExperiment(0), enter and exit initialisation mode, all fmi2OK.
    #[track_caller]
    pub fn init(&self) {
        assert_eq!(self.setup(0.0, None), fmi2OK, "{:?}", self.messages());
        assert_eq!(self.enter(), fmi2OK, "{:?}", self.messages());
        assert_eq!(self.exit(), fmi2OK, "{:?}", self.messages());
    }

    pub fn set_real(&self, vr: u32, v: f64) -> fmi2Status {
        unsafe { (self.api().set_real)(self.c, &vr, 1, &v) }
    }
    pub fn set_reals(&self, vrs: &[u32], vs: &[f64]) -> fmi2Status {
        assert_eq!(vrs.len(), vs.len());
        unsafe { (self.api().set_real)(self.c, vrs.as_ptr(), vrs.len(), vs.as_ptr()) }
    }
    pub fn get_real(&self, vr: u32) -> (fmi2Status, f64) {
        let mut v = f64::NAN;
        let s = unsafe { (self.api().get_real)(self.c, &vr, 1, &mut v) };
        (s, v)
    }
    /// fmi2GetReal of several references, panicking unless fmi2OK.
    #[track_caller]
    pub fn reals(&self, vrs: &[u32]) -> Vec<f64> {
        let mut v = vec![f64::NAN; vrs.len()];
        let s = unsafe { (self.api().get_real)(self.c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr()) };
        assert_eq!(s, fmi2OK, "fmi2GetReal: {:?}", self.messages());
        v
    }
    pub fn set_integer(&self, vr: u32, v: i32) -> fmi2Status {
        unsafe { (self.api().set_integer)(self.c, &vr, 1, &v) }
    }
    pub fn get_integer(&self, vr: u32) -> (fmi2Status, i32) {
        let mut v = i32::MIN;
        let s = unsafe { (self.api().get_integer)(self.c, &vr, 1, &mut v) };
        (s, v)
    }
    pub fn get_boolean(&self, vr: u32) -> (fmi2Status, i32) {
        let mut v = -1;
        let s = unsafe { (self.api().get_boolean)(self.c, &vr, 1, &mut v) };
        (s, v)
    }
    pub fn set_string(&self, vr: u32, v: &str) -> fmi2Status {
        let s = CString::new(v).unwrap();
        let p = s.as_ptr();
        unsafe { (self.api().set_string)(self.c, &vr, 1, &p) }
    }
    pub fn get_string(&self, vr: u32) -> (fmi2Status, Option<String>) {
        let mut p: fmi2String = std::ptr::null();
        let s = unsafe { (self.api().get_string)(self.c, &vr, 1, &mut p) };
        let v = (!p.is_null()).then(|| lossy(p));
        (s, v)
    }
    pub fn last_successful_time(&self) -> (fmi2Status, f64) {
        let mut t = f64::NAN;
        let s = unsafe { (self.api().get_real_status)(self.c, fmi2LastSuccessfulTime, &mut t) };
        (s, t)
    }

    /// The current state, found with calls that change nothing (and may log refusals):
    /// fmi2GetReal and fmi2SetReal with no variables, fmi2GetRealStatus and fmi2GetBooleanStatus(fmi2Terminated).
    pub fn state(&self) -> St {
        let api = self.api();
        unsafe {
            let get = (api.get_real)(self.c, std::ptr::null(), 0, std::ptr::null_mut()) == fmi2OK;
            let set = (api.set_real)(self.c, std::ptr::null(), 0, std::ptr::null()) == fmi2OK;
            let mut t = 0.0;
            let status = (api.get_real_status)(self.c, fmi2LastSuccessfulTime, &mut t) == fmi2OK;
            let mut term = 0;
            let b = (api.get_boolean_status)(self.c, fmi2Terminated, &mut term);
            match (get, set, status) {
                (false, true, false) => St::Instantiated,
                (true, true, false) => St::InitializationMode,
                (true, true, true) => St::StepComplete,
                (true, false, true) if b == fmi2OK && term != 0 => St::StepFailed,
                (true, false, true) => St::Terminated,
                (true, false, false) => St::Error,
                other => panic!(
                    "{}: no FMI state answers the probe (GetReal, SetReal, GetRealStatus) = {other:?}",
                    self.kind().id()
                ),
            }
        }
    }

    /// fmi2GetFMUstate into a new state pointer.
    pub fn get_fmu_state(&self) -> (fmi2Status, fmi2FMUstate) {
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        let st = unsafe { (self.api().get_fmu_state)(self.c, &mut s) };
        (st, s)
    }
    /// fmi2SerializedFMUstateSize + fmi2SerializeFMUstate.
    pub fn serialize(&self, s: fmi2FMUstate) -> Result<Vec<u8>, fmi2Status> {
        let mut n = 0usize;
        let st = unsafe { (self.api().serialized_fmu_state_size)(self.c, s, &mut n) };
        if st != fmi2OK {
            return Err(st);
        }
        let mut buf = vec![0u8; n];
        let st = unsafe {
            (self.api().serialize_fmu_state)(self.c, s, buf.as_mut_ptr() as *mut fmi2Byte, n)
        };
        if st != fmi2OK {
            return Err(st);
        }
        Ok(buf)
    }
    /// fmi2DeSerializeFMUstate into a new state pointer.
    pub fn deserialize(&self, bytes: &[u8]) -> (fmi2Status, fmi2FMUstate) {
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        let st = unsafe {
            (self.api().de_serialize_fmu_state)(
                self.c,
                bytes.as_ptr() as *const fmi2Byte,
                bytes.len(),
                &mut s,
            )
        };
        (st, s)
    }
    pub fn free_fmu_state(&self, mut s: fmi2FMUstate) -> fmi2Status {
        unsafe { (self.api().free_fmu_state)(self.c, &mut s) }
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        unsafe { (self.fmu.api.free_instance)(self.c) }
    }
}

unsafe extern "C" fn alloc_memory(n: usize, size: usize) -> *mut c_void {
    extern "C" {
        fn calloc(n: usize, size: usize) -> *mut c_void;
    }
    calloc(n, size)
}
unsafe extern "C" fn free_memory(p: *mut c_void) {
    extern "C" {
        fn free(p: *mut c_void);
    }
    free(p)
}

// ---------------------------------------------------------------------------------------------------------------
// Variables and reaching states
// ---------------------------------------------------------------------------------------------------------------

/// The value reference of a variable of `kind` by name.
pub fn vr(kind: Kind, name: &str) -> u32 {
    kind.description()
        .by_name(name)
        .unwrap_or_else(|| panic!("{}: no variable {name}", kind.id()))
        .vr
}

/// Every value reference of a type.
pub fn vrs_of(kind: Kind, ty: VarType) -> Vec<u32> {
    kind.description()
        .variables
        .iter()
        .filter(|v| v.ty == ty)
        .map(|v| v.vr)
        .collect()
}

/// A fresh instance (logging on) driven into `state`; `None` if this FMU cannot reach it (the controller never
/// returns fmi2Discard, so it has no stepFailed state).
pub fn instance_in(fmu: &'static Fmu, state: St) -> Option<Instance> {
    let i = Instance::new(fmu, true);
    match state {
        St::Instantiated => {}
        St::InitializationMode => {
            assert_eq!(i.setup(0.0, None), fmi2OK);
            assert_eq!(i.enter(), fmi2OK);
        }
        St::StepComplete => i.init(),
        St::StepFailed => {
            if fmu.kind == Kind::Controller {
                return None;
            }
            i.init();
            // More sub-steps than the plant accepts in one step: fmi2Discard, stepFailed.
            assert_eq!(i.step(0.0, 1e12), fmi2Discard, "{:?}", i.messages());
        }
        St::Terminated => {
            i.init();
            assert_eq!(i.step(0.0, 1.0), fmi2OK, "{:?}", i.messages());
            assert_eq!(i.terminate(), fmi2OK, "{:?}", i.messages());
        }
        St::Error => match fmu.kind {
            Kind::Plant => {
                // soc_min above soc_max: both inside their declared ranges, inconsistent together, so
                // fmi2ExitInitializationMode fails and the instance is in the error state.
                assert_eq!(i.set_real(vr(Kind::Plant, "soc_min"), 0.95), fmi2OK);
                assert_eq!(i.setup(0.0, None), fmi2OK);
                assert_eq!(i.enter(), fmi2OK);
                assert_eq!(i.exit(), fmi2Error);
            }
            Kind::Controller => {
                // The controller acts every 1 s: another step size is fmi2Error (error state).
                i.init();
                assert_eq!(i.step(0.0, 2.0), fmi2Error, "{:?}", i.messages());
            }
        },
    }
    assert_eq!(
        i.state(),
        state,
        "{}: could not reach {state:?}",
        fmu.kind.id()
    );
    Some(i)
}

// ---------------------------------------------------------------------------------------------------------------
// Closed-loop runs (plant + controller, the co-simulation order of docs/ARCHITECTURE.md)
// ---------------------------------------------------------------------------------------------------------------

/// The plant outputs that feed the controller, in the controller's input order.
pub const COUPLED: [&str; 5] = [
    "vehicle_speed",
    "torque_demand",
    "soc",
    "fuel_rate",
    "battery_power",
];

/// Runs a plant and a controller (both initialised at t = 0) for `seconds` steps of 1 s following `reference`
/// (speed and slope at t). Returns the bit patterns of every plant output and controller output at every
/// communication point, for bit-for-bit comparisons.
pub fn closed_loop(
    plant: &Instance,
    ctrl: &Instance,
    seconds: usize,
    reference: impl Fn(f64) -> (f64, f64),
) -> Vec<u64> {
    let p_in: Vec<u32> = COUPLED.iter().map(|n| vr(Kind::Plant, n)).collect();
    let c_in: Vec<u32> = COUPLED.iter().map(|n| vr(Kind::Controller, n)).collect();
    let p_out = vrs_of_causality(Kind::Plant, hevsim_fmi2::Causality::Output, VarType::Real);
    let c_out = vrs_of_causality(
        Kind::Controller,
        hevsim_fmi2::Causality::Output,
        VarType::Real,
    );
    let speed_ref = vr(Kind::Plant, "speed_ref");
    let em_in = vr(Kind::Plant, "em_torque_cmd");
    let em_out = vr(Kind::Controller, "em_torque_cmd");
    let mut trace = Vec::with_capacity(seconds * (p_out.len() + c_out.len()));
    let feed = |t: f64| {
        let obs = plant.reals(&p_in);
        assert_eq!(
            ctrl.set_reals(&c_in, &obs),
            fmi2OK,
            "t = {t}: {:?}",
            ctrl.messages()
        );
    };
    for k in 0..seconds {
        let t = k as f64;
        feed(t);
        assert_eq!(
            ctrl.step(t, 1.0),
            fmi2OK,
            "controller t = {t}: {:?}",
            ctrl.messages()
        );
        let em = ctrl.reals(&[em_out])[0];
        let (v, slope) = reference(t);
        assert_eq!(plant.set_reals(&[speed_ref, em_in], &[v, em]), fmi2OK);
        let der_order = 1;
        let s = unsafe {
            (plant.api().set_real_input_derivatives)(plant.c, &speed_ref, 1, &der_order, &slope)
        };
        assert_eq!(s, fmi2OK, "{:?}", plant.messages());
        assert_eq!(
            plant.step(t, 1.0),
            fmi2OK,
            "plant t = {t}: {:?}",
            plant.messages()
        );
        trace.extend(plant.reals(&p_out).iter().map(|x| x.to_bits()));
        trace.extend(ctrl.reals(&c_out).iter().map(|x| x.to_bits()));
        let (s, gear) = plant.get_integer(vr(Kind::Plant, "gear"));
        assert_eq!(s, fmi2OK);
        trace.push(gear as u64);
    }
    feed(seconds as f64);
    trace
}

pub fn vrs_of_causality(kind: Kind, c: hevsim_fmi2::Causality, ty: VarType) -> Vec<u32> {
    kind.description()
        .variables
        .iter()
        .filter(|v| v.causality == c && v.ty == ty)
        .map(|v| v.vr)
        .collect()
}

/// A deterministic pseudo-random generator (SplitMix64) for garbage buffers.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    pub fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next_u64() as u8).collect()
    }
}

/// A buffer of random bytes, 8-aligned and large enough that reading any header field of a Rust struct from it
/// stays inside it: what an importer's stray pointer might point at.
pub fn garbage(seed: u64) -> Vec<u64> {
    let mut r = Rng(seed);
    (0..8192).map(|_| r.next_u64()).collect()
}
