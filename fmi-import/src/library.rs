//! Load `binaries/<platform>/<modelIdentifier>.so` and resolve every FMI 2.0 Co-Simulation function once (FMI
//! 3.0: `binaries/<arch>-<os>/`, the Co-Simulation functions the importer calls).
//!
//! Functions tied to a capability flag (FMU state, serialization, directional derivatives, input and output
//! derivatives) are required when the flag is set in modelDescription.xml and optional otherwise: many
//! third-party FMUs omit what they do not support. All others are always required.
//!
//! FMUs that embed Python (pythonfmu) link `libpython`; Python extension modules loaded later by that interpreter
//! need libpython's symbols to be global, which a plain `dlopen(RTLD_LOCAL)` of the FMU does not give. So before
//! loading such an FMU the importer dlopens the matching libpython with `RTLD_NOW | RTLD_GLOBAL`, found through the
//! interpreter named by `HEVSIM_PYTHON` (else `python3`): `sysconfig` LIBDIR with INSTSONAME / LDLIBRARY.

use std::collections::HashMap;
use std::ffi::{c_char, c_void, CStr};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

use libloading::os::unix::{Library, RTLD_GLOBAL, RTLD_LOCAL, RTLD_NOW};

use crate::archive::ExtractedFmu;
use crate::model_description::ParsedModelDescription;
use crate::ImportError;
use hevsim_fmi2_types::*;
use hevsim_fmi3_types::*;

/// The FMI 3.0 Co-Simulation functions this importer calls, resolved once (`Option`: capability-gated).
#[derive(Clone, Copy)]
pub struct Fmi3Api {
    pub get_version: fmi3GetVersionTYPE,
    pub set_debug_logging: fmi3SetDebugLoggingTYPE,
    pub instantiate_co_simulation: fmi3InstantiateCoSimulationTYPE,
    pub free_instance: fmi3FreeInstanceTYPE,
    pub enter_initialization_mode: fmi3EnterInitializationModeTYPE,
    pub exit_initialization_mode: fmi3ExitInitializationModeTYPE,
    pub enter_step_mode: fmi3EnterStepModeTYPE,
    pub terminate: fmi3TerminateTYPE,
    pub reset: fmi3ResetTYPE,
    pub get_float64: fmi3GetFloat64TYPE,
    pub get_int32: fmi3GetInt32TYPE,
    pub get_boolean: fmi3GetBooleanTYPE,
    pub get_string: fmi3GetStringTYPE,
    pub set_float64: fmi3SetFloat64TYPE,
    pub set_int32: fmi3SetInt32TYPE,
    pub set_boolean: fmi3SetBooleanTYPE,
    pub set_string: fmi3SetStringTYPE,
    pub do_step: fmi3DoStepTYPE,
    pub get_output_derivatives: Option<fmi3GetOutputDerivativesTYPE>,
}

/// The functions of the standard the FMU implements.
#[derive(Clone, Copy)]
pub enum Api {
    Fmi2(Fmi2Api),
    Fmi3(Fmi3Api),
}

/// The binaries folder of this build under FMI 3.0 (`<arch>-<os>`).
pub const PLATFORM3: &str = if cfg!(target_os = "macos") {
    if cfg!(target_arch = "aarch64") {
        "aarch64-darwin"
    } else {
        "x86_64-darwin"
    }
} else if cfg!(target_arch = "x86") {
    "x86-linux"
} else if cfg!(target_arch = "aarch64") {
    "aarch64-linux"
} else {
    "x86_64-linux"
};

/// Every FMI 2.0 Co-Simulation function, resolved once. `Option` fields are the capability-gated ones.
#[derive(Clone, Copy)]
pub struct Fmi2Api {
    pub get_types_platform: fmi2GetTypesPlatformTYPE,
    pub get_version: fmi2GetVersionTYPE,
    pub set_debug_logging: fmi2SetDebugLoggingTYPE,
    pub instantiate: fmi2InstantiateTYPE,
    pub free_instance: fmi2FreeInstanceTYPE,
    pub setup_experiment: fmi2SetupExperimentTYPE,
    pub enter_initialization_mode: fmi2EnterInitializationModeTYPE,
    pub exit_initialization_mode: fmi2ExitInitializationModeTYPE,
    pub terminate: fmi2TerminateTYPE,
    pub reset: fmi2ResetTYPE,
    pub get_real: fmi2GetRealTYPE,
    pub get_integer: fmi2GetIntegerTYPE,
    pub get_boolean: fmi2GetBooleanTYPE,
    pub get_string: fmi2GetStringTYPE,
    pub set_real: fmi2SetRealTYPE,
    pub set_integer: fmi2SetIntegerTYPE,
    pub set_boolean: fmi2SetBooleanTYPE,
    pub set_string: fmi2SetStringTYPE,
    pub get_fmu_state: Option<fmi2GetFMUstateTYPE>,
    pub set_fmu_state: Option<fmi2SetFMUstateTYPE>,
    pub free_fmu_state: Option<fmi2FreeFMUstateTYPE>,
    pub serialized_fmu_state_size: Option<fmi2SerializedFMUstateSizeTYPE>,
    pub serialize_fmu_state: Option<fmi2SerializeFMUstateTYPE>,
    pub de_serialize_fmu_state: Option<fmi2DeSerializeFMUstateTYPE>,
    pub get_directional_derivative: Option<fmi2GetDirectionalDerivativeTYPE>,
    pub set_real_input_derivatives: Option<fmi2SetRealInputDerivativesTYPE>,
    pub get_real_output_derivatives: Option<fmi2GetRealOutputDerivativesTYPE>,
    pub do_step: fmi2DoStepTYPE,
    pub cancel_step: fmi2CancelStepTYPE,
    pub get_status: fmi2GetStatusTYPE,
    pub get_real_status: fmi2GetRealStatusTYPE,
    pub get_integer_status: fmi2GetIntegerStatusTYPE,
    pub get_boolean_status: fmi2GetBooleanStatusTYPE,
    pub get_string_status: fmi2GetStringStatusTYPE,
}

/// The platform folder and library suffix of this build.
pub const PLATFORM: &str = if cfg!(target_os = "macos") {
    "darwin64"
} else if cfg!(target_arch = "x86") {
    "linux32"
} else if cfg!(target_arch = "aarch64") {
    "aarch64-linux"
} else {
    "linux64"
};
pub const LIBRARY_SUFFIX: &str = if cfg!(target_os = "macos") {
    ".dylib"
} else {
    ".so"
};

/// The loaded shared library of one FMU.
pub struct FmuLibrary {
    pub(crate) api: Api,
    path: PathBuf,
    version: String,
    types_platform: String,
    libpython: Option<PathBuf>,
    // Last: the handle is closed after everything above (plain data) is gone.
    _lib: Library,
}

impl std::fmt::Debug for FmuLibrary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FmuLibrary")
            .field("path", &self.path)
            .field("version", &self.version)
            .field("libpython", &self.libpython)
            .finish()
    }
}

impl FmuLibrary {
    /// Path of the loaded `.so` (inside the extraction folder).
    pub fn path(&self) -> &Path {
        &self.path
    }
    /// `fmi2GetVersion()` (`fmi3GetVersion()`).
    pub fn version(&self) -> &str {
        &self.version
    }
    /// `fmi2GetTypesPlatform()` (`"default"` for FMI 3.0, which has one set of types).
    pub fn types_platform(&self) -> &str {
        &self.types_platform
    }
    /// The libpython preloaded for this FMU, if it links one.
    pub fn libpython(&self) -> Option<&Path> {
        self.libpython.as_deref()
    }
    /// The resolved FMI 2.0 function table (`None` for an FMI 3.0 FMU: [`Self::api3`]).
    pub fn api(&self) -> Option<&Fmi2Api> {
        match &self.api {
            Api::Fmi2(a) => Some(a),
            Api::Fmi3(_) => None,
        }
    }
    /// The resolved FMI 3.0 function table (`None` for an FMI 2.0 FMU).
    pub fn api3(&self) -> Option<&Fmi3Api> {
        match &self.api {
            Api::Fmi3(a) => Some(a),
            Api::Fmi2(_) => None,
        }
    }
    /// Whether the FMU takes input derivatives: fmi2SetRealInputDerivatives (FMI 2.0, `canInterpolateInputs`), or
    /// an input declared as the derivative of another input (FMI 3.0).
    pub fn takes_input_derivatives(&self) -> bool {
        match &self.api {
            Api::Fmi2(a) => a.set_real_input_derivatives.is_some(),
            Api::Fmi3(_) => true,
        }
    }

    pub(crate) fn load(
        fmu: &Path,
        archive: &ExtractedFmu,
        md: &ParsedModelDescription,
    ) -> Result<FmuLibrary, ImportError> {
        let id = &md.co_simulation.model_identifier;
        let fmi3 = md.is_fmi3();
        let platform = if fmi3 { PLATFORM3 } else { PLATFORM };
        let rel = format!("binaries/{platform}/{id}{LIBRARY_SUFFIX}");
        if !archive.has_file(&rel) {
            return Err(ImportError::MissingBinary {
                fmu: fmu.to_path_buf(),
                expected: rel,
                found: archive
                    .files()
                    .filter(|f| f.starts_with("binaries/"))
                    .map(str::to_string)
                    .collect(),
            });
        }
        let path = archive.root().join(&rel);

        let bytes = std::fs::read(&path).map_err(|source| ImportError::Io {
            path: path.clone(),
            action: "reading the FMU's shared library".into(),
            source,
        })?;
        let mut python_note = String::new();
        let mut libpython = None;
        if let Some(needed) = find_libpython_reference(&bytes) {
            match preload_libpython(needed.as_deref()) {
                Ok(p) => libpython = Some(p),
                Err(e) => {
                    python_note = format!(
                        "; the library references {} (an FMU embedding Python, e.g. pythonfmu) and preloading \
                         it failed: {e}. Set HEVSIM_PYTHON to the python interpreter the FMU was built for",
                        needed.as_deref().unwrap_or("libpython")
                    )
                }
            }
        }
        drop(bytes);

        // SAFETY: loading runs the library's initialisers; an FMU is trusted code by the nature of FMI.
        let lib = unsafe { Library::open(Some(&path), RTLD_NOW | RTLD_LOCAL) }.map_err(|e| {
            ImportError::LoadLibrary {
                fmu: fmu.to_path_buf(),
                library: path.clone(),
                reason: format!("{}{python_note}", error_chain(&e)),
            }
        })?;

        let cs = &md.co_simulation;
        if fmi3 {
            let req = |name: &'static str| resolve(&lib, name, fmu, &path, true);
            // SAFETY (all transmutes): each symbol is cast to the signature the FMI 3.0 standard gives it.
            let api = unsafe {
                Fmi3Api {
                    get_version: cast(req("fmi3GetVersion")?),
                    set_debug_logging: cast(req("fmi3SetDebugLogging")?),
                    instantiate_co_simulation: cast(req("fmi3InstantiateCoSimulation")?),
                    free_instance: cast(req("fmi3FreeInstance")?),
                    enter_initialization_mode: cast(req("fmi3EnterInitializationMode")?),
                    exit_initialization_mode: cast(req("fmi3ExitInitializationMode")?),
                    enter_step_mode: cast(req("fmi3EnterStepMode")?),
                    terminate: cast(req("fmi3Terminate")?),
                    reset: cast(req("fmi3Reset")?),
                    get_float64: cast(req("fmi3GetFloat64")?),
                    get_int32: cast(req("fmi3GetInt32")?),
                    get_boolean: cast(req("fmi3GetBoolean")?),
                    get_string: cast(req("fmi3GetString")?),
                    set_float64: cast(req("fmi3SetFloat64")?),
                    set_int32: cast(req("fmi3SetInt32")?),
                    set_boolean: cast(req("fmi3SetBoolean")?),
                    set_string: cast(req("fmi3SetString")?),
                    do_step: cast(req("fmi3DoStep")?),
                    get_output_derivatives: cast_opt(resolve(
                        &lib,
                        "fmi3GetOutputDerivatives",
                        fmu,
                        &path,
                        cs.max_output_derivative_order > 0,
                    )?),
                }
            };
            // SAFETY: takes no argument and returns a static C string.
            let version = unsafe { c_str((api.get_version)()) };
            if !version.starts_with("3.") {
                return Err(ImportError::Incompatible {
                    fmu: fmu.to_path_buf(),
                    reason: format!(
                        "fmi3GetVersion() returned {version:?}, not an FMI 3.x version"
                    ),
                });
            }
            return Ok(FmuLibrary {
                api: Api::Fmi3(api),
                path,
                version,
                types_platform: "default".into(),
                libpython,
                _lib: lib,
            });
        }
        let api = {
            let req = |name: &'static str| resolve(&lib, name, fmu, &path, true);
            let gated =
                |name: &'static str, required: bool| resolve(&lib, name, fmu, &path, required);
            let state = cs.can_get_and_set_fmu_state;
            let ser = cs.can_serialize_fmu_state;
            // SAFETY (all transmutes): each symbol is cast to the signature the FMI 2.0 standard gives it.
            unsafe {
                Fmi2Api {
                    get_types_platform: cast(req("fmi2GetTypesPlatform")?),
                    get_version: cast(req("fmi2GetVersion")?),
                    set_debug_logging: cast(req("fmi2SetDebugLogging")?),
                    instantiate: cast(req("fmi2Instantiate")?),
                    free_instance: cast(req("fmi2FreeInstance")?),
                    setup_experiment: cast(req("fmi2SetupExperiment")?),
                    enter_initialization_mode: cast(req("fmi2EnterInitializationMode")?),
                    exit_initialization_mode: cast(req("fmi2ExitInitializationMode")?),
                    terminate: cast(req("fmi2Terminate")?),
                    reset: cast(req("fmi2Reset")?),
                    get_real: cast(req("fmi2GetReal")?),
                    get_integer: cast(req("fmi2GetInteger")?),
                    get_boolean: cast(req("fmi2GetBoolean")?),
                    get_string: cast(req("fmi2GetString")?),
                    set_real: cast(req("fmi2SetReal")?),
                    set_integer: cast(req("fmi2SetInteger")?),
                    set_boolean: cast(req("fmi2SetBoolean")?),
                    set_string: cast(req("fmi2SetString")?),
                    get_fmu_state: cast_opt(gated("fmi2GetFMUstate", state)?),
                    set_fmu_state: cast_opt(gated("fmi2SetFMUstate", state)?),
                    free_fmu_state: cast_opt(gated("fmi2FreeFMUstate", state)?),
                    serialized_fmu_state_size: cast_opt(gated("fmi2SerializedFMUstateSize", ser)?),
                    serialize_fmu_state: cast_opt(gated("fmi2SerializeFMUstate", ser)?),
                    de_serialize_fmu_state: cast_opt(gated("fmi2DeSerializeFMUstate", ser)?),
                    get_directional_derivative: cast_opt(gated(
                        "fmi2GetDirectionalDerivative",
                        cs.provides_directional_derivative,
                    )?),
                    set_real_input_derivatives: cast_opt(gated(
                        "fmi2SetRealInputDerivatives",
                        cs.can_interpolate_inputs,
                    )?),
                    get_real_output_derivatives: cast_opt(gated(
                        "fmi2GetRealOutputDerivatives",
                        cs.max_output_derivative_order > 0,
                    )?),
                    do_step: cast(req("fmi2DoStep")?),
                    cancel_step: cast(req("fmi2CancelStep")?),
                    get_status: cast(req("fmi2GetStatus")?),
                    get_real_status: cast(req("fmi2GetRealStatus")?),
                    get_integer_status: cast(req("fmi2GetIntegerStatus")?),
                    get_boolean_status: cast(req("fmi2GetBooleanStatus")?),
                    get_string_status: cast(req("fmi2GetStringStatus")?),
                }
            }
        };

        // SAFETY: both functions take no argument and return a static C string.
        let version = unsafe { c_str((api.get_version)()) };
        let types_platform = unsafe { c_str((api.get_types_platform)()) };
        if !version.starts_with("2.") {
            return Err(ImportError::Incompatible {
                fmu: fmu.to_path_buf(),
                reason: format!("fmi2GetVersion() returned {version:?}, not an FMI 2.x version"),
            });
        }
        if types_platform != "default" {
            return Err(ImportError::Incompatible {
                fmu: fmu.to_path_buf(),
                reason: format!(
                    "fmi2GetTypesPlatform() returned {types_platform:?}; only the \"default\" types are supported"
                ),
            });
        }
        Ok(FmuLibrary {
            api: Api::Fmi2(api),
            path,
            version,
            types_platform,
            libpython,
            _lib: lib,
        })
    }
}

/// The raw address of `name`, `None` if absent and not required.
fn resolve(
    lib: &Library,
    name: &'static str,
    fmu: &Path,
    path: &Path,
    required: bool,
) -> Result<Option<*mut c_void>, ImportError> {
    // SAFETY: the symbol is only read as an address here.
    match unsafe { lib.get::<*mut c_void>(name.as_bytes()) } {
        Ok(sym) => {
            let ptr = sym.as_raw_ptr();
            if ptr.is_null() {
                if required {
                    return Err(ImportError::MissingSymbol {
                        fmu: fmu.to_path_buf(),
                        library: path.to_path_buf(),
                        symbol: name,
                        reason: "the symbol resolves to NULL".into(),
                    });
                }
                return Ok(None);
            }
            Ok(Some(ptr))
        }
        Err(e) if required => Err(ImportError::MissingSymbol {
            fmu: fmu.to_path_buf(),
            library: path.to_path_buf(),
            symbol: name,
            reason: error_chain(&e),
        }),
        Err(_) => Ok(None),
    }
}

/// An error and its sources (libloading keeps dlerror()'s text in the source).
fn error_chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cur = e.source();
    while let Some(c) = cur {
        let t = c.to_string();
        if !s.contains(&t) {
            s.push_str(": ");
            s.push_str(&t);
        }
        cur = c.source();
    }
    s
}

/// # Safety
/// `F` must be a function pointer type matching the symbol.
unsafe fn cast<F: Copy>(p: Option<*mut c_void>) -> F {
    let p = p.expect("required symbol resolved");
    debug_assert_eq!(std::mem::size_of::<F>(), std::mem::size_of::<*mut c_void>());
    std::mem::transmute_copy(&p)
}

/// # Safety
/// As [`cast`].
unsafe fn cast_opt<F: Copy>(p: Option<*mut c_void>) -> Option<F> {
    p.map(|p| std::mem::transmute_copy(&p))
}

unsafe fn c_str(p: *const c_char) -> String {
    if p.is_null() {
        String::new()
    } else {
        CStr::from_ptr(p).to_string_lossy().into_owned()
    }
}

/// Whether a shared library needs libpython: `Some(Some(soname))` when it has a `DT_NEEDED` entry such as
/// `libpython3.11.so.1.0`, `Some(None)` when it uses Python's C API without naming the library (undefined
/// `Py*` symbols, as pythonfmu's binaries have: they expect the host to have loaded libpython), `None` otherwise.
/// Files that are not 64-bit little-endian ELF fall back to a search for "libpython" in the bytes.
pub fn find_libpython_reference(bytes: &[u8]) -> Option<Option<String>> {
    if let Some(info) = elf::dynamic_info(bytes) {
        if let Some(n) = info.needed.iter().find(|n| n.starts_with("libpython")) {
            return Some(Some(n.clone()));
        }
        let uses_c_api = info.undefined.iter().any(|s| {
            s.strip_prefix("Py")
                .and_then(|r| r.chars().next())
                .is_some_and(|c| c == '_' || c.is_ascii_uppercase())
        });
        return uses_c_api.then_some(None);
    }
    const NEEDLE: &[u8] = b"libpython";
    let mut found = false;
    let mut start = 0;
    while let Some(i) = find(&bytes[start..], NEEDLE) {
        found = true;
        let at = start + i;
        let end = bytes[at..]
            .iter()
            .take(64)
            .position(|&b| !(b.is_ascii_alphanumeric() || b == b'.' || b == b'_' || b == b'-'))
            .map(|n| at + n)
            .unwrap_or((at + 64).min(bytes.len()));
        let name = String::from_utf8_lossy(&bytes[at..end]).into_owned();
        if name.contains(".so") && name.len() > NEEDLE.len() + 3 {
            return Some(Some(name));
        }
        start = at + NEEDLE.len();
    }
    found.then_some(None)
}

/// Just enough ELF64 (little-endian) to read `DT_NEEDED` and the undefined dynamic symbols.
mod elf {
    pub struct DynamicInfo {
        pub needed: Vec<String>,
        pub undefined: Vec<String>,
    }

    fn u16_at(b: &[u8], o: usize) -> Option<u16> {
        Some(u16::from_le_bytes(b.get(o..o + 2)?.try_into().ok()?))
    }
    fn u32_at(b: &[u8], o: usize) -> Option<u32> {
        Some(u32::from_le_bytes(b.get(o..o + 4)?.try_into().ok()?))
    }
    fn u64_at(b: &[u8], o: usize) -> Option<u64> {
        Some(u64::from_le_bytes(b.get(o..o + 8)?.try_into().ok()?))
    }

    struct Section {
        ty: u32,
        offset: usize,
        size: usize,
        link: usize,
    }

    fn c_string(strtab: &[u8], off: usize) -> Option<String> {
        let s = strtab.get(off..)?;
        let end = s.iter().position(|&c| c == 0)?;
        Some(String::from_utf8_lossy(&s[..end]).into_owned())
    }

    pub fn dynamic_info(b: &[u8]) -> Option<DynamicInfo> {
        if b.get(0..4)? != b"\x7fELF" || *b.get(4)? != 2 || *b.get(5)? != 1 {
            return None;
        }
        let shoff = u64_at(b, 0x28)? as usize;
        let shentsize = u16_at(b, 0x3A)? as usize;
        let shnum = u16_at(b, 0x3C)? as usize;
        if shentsize < 64 {
            return None;
        }
        let sections: Vec<Section> = (0..shnum)
            .map(|i| {
                let h = shoff.checked_add(i.checked_mul(shentsize)?)?;
                Some(Section {
                    ty: u32_at(b, h + 4)?,
                    offset: u64_at(b, h + 24)? as usize,
                    size: u64_at(b, h + 32)? as usize,
                    link: u32_at(b, h + 40)? as usize,
                })
            })
            .collect::<Option<_>>()?;
        let data = |s: &Section| b.get(s.offset..s.offset.checked_add(s.size)?);
        let mut info = DynamicInfo {
            needed: Vec::new(),
            undefined: Vec::new(),
        };
        for s in &sections {
            match s.ty {
                6 => {
                    // SHT_DYNAMIC
                    let (dynamic, strtab) = (data(s)?, data(sections.get(s.link)?)?);
                    for e in dynamic.chunks_exact(16) {
                        let tag = u64_at(e, 0)?;
                        if tag == 0 {
                            break;
                        }
                        if tag == 1 {
                            // DT_NEEDED
                            info.needed.push(c_string(strtab, u64_at(e, 8)? as usize)?);
                        }
                    }
                }
                11 => {
                    // SHT_DYNSYM
                    let (syms, strtab) = (data(s)?, data(sections.get(s.link)?)?);
                    for sym in syms.chunks_exact(24).skip(1) {
                        if u16_at(sym, 6)? == 0 {
                            // SHN_UNDEF
                            let name = c_string(strtab, u32_at(sym, 0)? as usize)?;
                            if !name.is_empty() {
                                info.undefined.push(name);
                            }
                        }
                    }
                }
                _ => {}
            }
        }
        Some(info)
    }
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// Interpreter facts from `sysconfig`, asked once per process.
struct PythonInfo {
    libdir: String,
    instsoname: String,
    ldlibrary: String,
}

fn python_info() -> Result<&'static PythonInfo, String> {
    static INFO: OnceLock<Result<PythonInfo, String>> = OnceLock::new();
    INFO.get_or_init(|| {
        let python = std::env::var("HEVSIM_PYTHON").unwrap_or_else(|_| "python3".into());
        let out = std::process::Command::new(&python)
            .args([
                "-c",
                "import sysconfig as s\nfor k in ('LIBDIR','INSTSONAME','LDLIBRARY'): print(s.get_config_var(k) or '')",
            ])
            .stdin(std::process::Stdio::null())
            .output()
            .map_err(|e| format!("cannot run {python}: {e}"))?;
        if !out.status.success() {
            return Err(format!(
                "{python} failed: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            ));
        }
        let text = String::from_utf8_lossy(&out.stdout);
        let mut lines = text.lines().map(|l| l.trim().to_string());
        Ok(PythonInfo {
            libdir: lines.next().unwrap_or_default(),
            instsoname: lines.next().unwrap_or_default(),
            ldlibrary: lines.next().unwrap_or_default(),
        })
    })
    .as_ref()
    .map_err(Clone::clone)
}

/// dlopen libpython with RTLD_NOW | RTLD_GLOBAL (once per name; kept loaded for the life of the process).
fn preload_libpython(needed: Option<&str>) -> Result<PathBuf, String> {
    static LOADED: Mutex<Option<HashMap<String, (PathBuf, Library)>>> = Mutex::new(None);
    let key = needed.unwrap_or("").to_string();
    let mut guard = LOADED.lock().unwrap_or_else(|p| p.into_inner());
    let map = guard.get_or_insert_with(HashMap::new);
    if let Some((p, _)) = map.get(&key) {
        return Ok(p.clone());
    }
    let mut candidates: Vec<PathBuf> = Vec::new();
    let info = python_info();
    if let Ok(info) = info {
        let dir = Path::new(&info.libdir);
        match needed {
            Some(n) => candidates.push(dir.join(n)),
            None => {
                for n in [&info.instsoname, &info.ldlibrary] {
                    if n.contains(".so") || n.ends_with(".dylib") {
                        candidates.push(dir.join(n));
                    }
                }
            }
        }
    }
    if let Some(n) = needed {
        candidates.push(PathBuf::from(n)); // the dynamic linker's search path
    } else if let Ok(info) = info {
        for n in [&info.instsoname, &info.ldlibrary] {
            if n.contains(".so") {
                candidates.push(PathBuf::from(n));
            }
        }
    }
    let mut errors = Vec::new();
    if let Err(e) = info {
        errors.push(e.clone());
    }
    for c in candidates {
        if c.is_absolute() && !c.exists() {
            errors.push(format!("{} does not exist", c.display()));
            continue;
        }
        // SAFETY: loading libpython runs its initialisers, which only set up static data.
        match unsafe { Library::open(Some(&c), RTLD_NOW | RTLD_GLOBAL) } {
            Ok(lib) => {
                map.insert(key, (c.clone(), lib));
                return Ok(c);
            }
            Err(e) => errors.push(error_chain(&e)),
        }
    }
    Err(if errors.is_empty() {
        "no candidate libpython found".into()
    } else {
        errors.join("; ")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_elf_of_this_test_binary() {
        let exe = std::fs::read(std::env::current_exe().unwrap()).unwrap();
        let info = elf::dynamic_info(&exe).expect("an ELF64 LE executable");
        assert!(
            info.needed.iter().any(|n| n.starts_with("libc.so")),
            "{:?}",
            info.needed
        );
        assert!(
            info.undefined.iter().any(|n| n == "malloc"),
            "{:?}",
            info.undefined
        );
        assert_eq!(find_libpython_reference(&exe), None);
    }

    #[test]
    fn finds_libpython() {
        let mut so =
            b"\x7fELF....GLIBC_2.2.5\0libm.so.6\0libpython3.11.so.1.0\0libc.so.6\0".to_vec();
        assert_eq!(
            find_libpython_reference(&so),
            Some(Some("libpython3.11.so.1.0".into()))
        );
        so = b"\x7fELF... cannot load libpython\0".to_vec();
        assert_eq!(find_libpython_reference(&so), Some(None));
        assert_eq!(find_libpython_reference(b"\x7fELF libm.so.6\0"), None);
    }
}
