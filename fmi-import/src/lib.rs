//! FMI 2.0 and 3.0 Co-Simulation import: load a third-party or our own `.fmu` and drive its instances through the
//! C interface, with nothing of the model linked in.
//!
//! What it imports: FMI 2.0 (any `fmiVersion` 2.0.x) Co-Simulation FMUs with a binary for this platform
//! (`binaries/<platform>/<modelIdentifier>.so`) built for the "default" platform types; the functions tied to a
//! capability flag (FMU state, serialization, directional and input/output derivatives) are optional unless the
//! flag is set. FMI 3.0 Co-Simulation FMUs (`binaries/<arch>-<os>/`) through the same API: their Float64, Int32,
//! Boolean, String and Enumeration scalars, initialisation, steps (Step Mode, without event mode or early
//! return), termination, reset, and input derivatives as FMI 3.0 derivative inputs (`instance3.rs`,
//! `model_description3.rs`); FMU state, directional derivatives and status getters are FMI 2.0 only.
//!
//! What it refuses, with an [`ImportError`] naming the `.fmu` and the entry, element, variable, library or symbol at
//! fault: archives that are not zip files or are unsafe to unpack (entries escaping the folder, symlinks,
//! duplicates, sizes or ratios over [`ExtractLimits`]); a missing or malformed `modelDescription.xml`, one with a
//! DTD or entities, FMI 1.0, other FMI 3.0 types and arrays, Model-Exchange-only and source-only FMUs; libraries that do not load, lack a
//! required function, or report another FMI version or platform types.
//!
//! - [`archive`]: unzip a `.fmu` into a private temporary folder, refusing unsafe archives.
//! - [`model_description`]: parse `modelDescription.xml` into a [`ParsedModelDescription`] (roxmltree; DTDs and
//!   entities refused).
//! - [`library`]: dlopen `binaries/<platform>/<modelIdentifier>.so` and resolve the FMI 2.0 functions once, typed
//!   with the C function types of `hevsim-fmi2-types`, the same declarations the export layer is checked against.
//! - [`instance`]: [`FmuInstance`], a safe wrapper around one `fmi2Component`, with a logger that forwards the
//!   FMU's messages to a Rust sink.
//! - [`connections`]: name resolution and unit scaling for connecting FMUs by variable name.
//!
//! [`Fmu`] ties the first three together: `Fmu::load(path)?.instantiate("plant")?`.
//!
//! The parsed description is called [`ParsedModelDescription`], not `ModelDescription`, because the export layer
//! (`hevsim-fmi2`) has a `ModelDescription` of its own: the static variable table an FMU of ours is generated from.
//! The two are unrelated (one is read from any FMU's XML, the other writes our XML), and a reader of code that
//! uses both must never have to guess which is meant.
//!
//! The XML is read with roxmltree rather than `fmi-schema` (0.8): `fmi-schema` refuses valid FMI 2.0 files that
//! other tools write (XML Schema instance attributes on the root, `<Annotations>` of a variable, attributes it does
//! not know, numbers with surrounding whitespace), where a master should read what it needs and ignore the rest
//! (`tests/description_variants.rs` holds these cases).

pub mod archive;
pub mod connections;
pub mod instance;
pub mod library;
pub mod model_description;
mod model_description3;

use std::collections::HashMap;
use std::ffi::CString;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

pub use archive::{ExtractLimits, ExtractedFmu};
pub use connections::{ConnectionError, ScaleSource, UnitScale, UnitSpec};
pub use instance::{
    FmiError, FmuInstance, FmuState, InstanceOptions, LogMessage, LogSink, Status, StatusKind,
};
pub use library::FmuLibrary;
pub use model_description::{
    Causality, CoSimulation, ModelDescriptionError, ParsedModelDescription, ScalarType,
    ScalarVariable, StartValue, Unit, Variability,
};

/// Why an FMU could not be loaded. Every variant names the `.fmu` file (and the entry, element, variable, library
/// or symbol at fault).
#[derive(Debug)]
pub enum ImportError {
    /// Reading or writing a file failed.
    Io {
        path: PathBuf,
        action: String,
        source: std::io::Error,
    },
    /// The file is not a readable zip archive.
    NotAZip { path: PathBuf, reason: String },
    /// An archive entry is refused (path escaping the folder, symlink, duplicate, too large, ...).
    UnsafeEntry {
        fmu: PathBuf,
        entry: String,
        reason: String,
    },
    /// The archive as a whole is refused (too many entries, total size over the limit).
    ArchiveTooLarge { fmu: PathBuf, reason: String },
    /// The archive has no `modelDescription.xml` at its root.
    MissingModelDescription { fmu: PathBuf },
    /// `modelDescription.xml` is malformed, refused (DTD/entities) or not an FMI 2.0 Co-Simulation description.
    ModelDescription {
        fmu: PathBuf,
        error: ModelDescriptionError,
    },
    /// `binaries/<platform>/<modelIdentifier>.so` is not in the archive.
    MissingBinary {
        fmu: PathBuf,
        expected: String,
        /// Every file under `binaries/` in the archive.
        found: Vec<String>,
    },
    /// dlopen failed.
    LoadLibrary {
        fmu: PathBuf,
        library: PathBuf,
        reason: String,
    },
    /// A required FMI 2.0 function is not exported by the shared library.
    MissingSymbol {
        fmu: PathBuf,
        library: PathBuf,
        symbol: &'static str,
        reason: String,
    },
    /// The library is not an FMI 2.0 library for the default platform types.
    Incompatible { fmu: PathBuf, reason: String },
}

impl fmt::Display for ImportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ImportError::Io {
                path,
                action,
                source,
            } => write!(f, "{}: {action}: {source}", path.display()),
            ImportError::NotAZip { path, reason } => write!(
                f,
                "{}: not an FMU: the file is not a zip archive ({reason})",
                path.display()
            ),
            ImportError::UnsafeEntry { fmu, entry, reason } => write!(
                f,
                "{}: refused archive entry {entry:?}: {reason}",
                fmu.display()
            ),
            ImportError::ArchiveTooLarge { fmu, reason } => {
                write!(f, "{}: refused archive: {reason}", fmu.display())
            }
            ImportError::MissingModelDescription { fmu } => write!(
                f,
                "{}: not an FMU: the archive has no modelDescription.xml at its root",
                fmu.display()
            ),
            ImportError::ModelDescription { fmu, error } => {
                write!(f, "{}: modelDescription.xml: {error}", fmu.display())
            }
            ImportError::MissingBinary {
                fmu,
                expected,
                found,
            } => {
                write!(
                    f,
                    "{}: the FMU has no binary for this platform: {expected} is missing",
                    fmu.display()
                )?;
                if found.is_empty() {
                    write!(
                        f,
                        "; binaries/ is empty or absent (source-only FMUs are not supported)"
                    )
                } else {
                    write!(f, "; binaries/ contains: {}", found.join(", "))
                }
            }
            ImportError::LoadLibrary {
                fmu,
                library,
                reason,
            } => write!(
                f,
                "{}: cannot load {}: {reason}",
                fmu.display(),
                library.display()
            ),
            ImportError::MissingSymbol {
                fmu,
                library,
                symbol,
                reason,
            } => write!(
                f,
                "{}: {} does not export the FMI 2.0 function {symbol} ({reason})",
                fmu.display(),
                library.display()
            ),
            ImportError::Incompatible { fmu, reason } => {
                write!(f, "{}: incompatible FMU: {reason}", fmu.display())
            }
        }
    }
}

impl std::error::Error for ImportError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ImportError::Io { source, .. } => Some(source),
            ImportError::ModelDescription { error, .. } => Some(error),
            _ => None,
        }
    }
}

/// How to load an FMU.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// Limits applied while unzipping.
    pub limits: ExtractLimits,
    /// Folder in which the private extraction folder is created (default: the system temp dir, `$TMPDIR`).
    pub temp_parent: Option<PathBuf>,
}

/// What every instance of a loaded FMU shares. Field order matters: the library is unloaded before the
/// extraction folder holding it is removed.
pub(crate) struct FmuInner {
    pub(crate) library: FmuLibrary,
    pub(crate) description: ParsedModelDescription,
    pub(crate) archive: ExtractedFmu,
    pub(crate) guid: CString,
    pub(crate) resource_uri: CString,
    /// (type letter r/i/b/s, value reference) -> variable name, for `#r12#` substitution in log messages.
    pub(crate) names: HashMap<(u8, u32), String>,
    pub(crate) live_instances: AtomicUsize,
}

/// A loaded FMU: the extracted archive, its model description and its shared library with every FMI 2.0
/// function resolved. Cheap to clone (shared); `Send + Sync`; instances keep it alive.
///
/// Each `Fmu::load` extracts and dlopens its own copy of the library, so two loads of the same `.fmu` share no
/// global state.
#[derive(Clone)]
pub struct Fmu {
    pub(crate) inner: Arc<FmuInner>,
}

impl fmt::Debug for Fmu {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Fmu")
            .field("path", &self.path())
            .field("model_identifier", &self.model_identifier())
            .field("extracted", &self.extracted_dir())
            .finish()
    }
}

impl Fmu {
    /// Load an FMU with the default limits: unzip, parse, check the binary, dlopen and resolve every function.
    pub fn load(path: impl AsRef<Path>) -> Result<Fmu, ImportError> {
        Fmu::load_with(path, &LoadOptions::default())
    }

    /// Load an FMU with explicit options.
    pub fn load_with(path: impl AsRef<Path>, options: &LoadOptions) -> Result<Fmu, ImportError> {
        let path = path.as_ref();
        let archive = match &options.temp_parent {
            Some(parent) => ExtractedFmu::extract_in(path, parent, &options.limits)?,
            None => ExtractedFmu::extract(path, &options.limits)?,
        };
        let md_path = archive.root().join("modelDescription.xml");
        if !archive.has_file("modelDescription.xml") {
            return Err(ImportError::MissingModelDescription {
                fmu: path.to_path_buf(),
            });
        }
        let xml = std::fs::read(&md_path).map_err(|source| ImportError::Io {
            path: path.to_path_buf(),
            action: "reading the extracted modelDescription.xml".into(),
            source,
        })?;
        let description = ParsedModelDescription::parse_bytes(&xml).map_err(|error| {
            ImportError::ModelDescription {
                fmu: path.to_path_buf(),
                error,
            }
        })?;
        let library = FmuLibrary::load(path, &archive, &description)?;

        let resources = archive.root().join("resources");
        if !resources.exists() {
            std::fs::create_dir(&resources).map_err(|source| ImportError::Io {
                path: resources.clone(),
                action: "creating the (empty) resources folder".into(),
                source,
            })?;
        }
        let resource_uri =
            CString::new(file_uri(&resources)).map_err(|_| ImportError::Incompatible {
                fmu: path.to_path_buf(),
                reason: "the extraction path contains a NUL byte".into(),
            })?;
        let guid =
            CString::new(description.guid.clone()).map_err(|_| ImportError::ModelDescription {
                fmu: path.to_path_buf(),
                error: ModelDescriptionError::new("the guid contains a NUL character"),
            })?;
        let names = description
            .model_variables
            .iter()
            .map(|v| {
                let letter = match v.ty {
                    ScalarType::Real => b'r',
                    ScalarType::Integer | ScalarType::Enumeration => b'i',
                    ScalarType::Boolean => b'b',
                    ScalarType::String => b's',
                };
                ((letter, v.value_reference), v.name.clone())
            })
            .collect();
        Ok(Fmu {
            inner: Arc::new(FmuInner {
                library,
                description,
                archive,
                guid,
                resource_uri,
                names,
                live_instances: AtomicUsize::new(0),
            }),
        })
    }

    /// The parsed modelDescription.xml.
    pub fn description(&self) -> &ParsedModelDescription {
        &self.inner.description
    }

    /// The `.fmu` file this was loaded from.
    pub fn path(&self) -> &Path {
        self.inner.archive.source()
    }

    /// `CoSimulation/@modelIdentifier`.
    pub fn model_identifier(&self) -> &str {
        &self.inner.description.co_simulation.model_identifier
    }

    /// The private folder the archive was extracted to (removed when the last handle and instance are dropped).
    pub fn extracted_dir(&self) -> &Path {
        self.inner.archive.root()
    }

    /// The `file://` URI of the extracted `resources/` folder passed to `fmi2Instantiate`.
    pub fn resource_uri(&self) -> &str {
        self.inner.resource_uri.to_str().unwrap_or_default()
    }

    /// The loaded shared library (its path, `fmi2GetVersion`, `fmi2GetTypesPlatform`, optional functions).
    pub fn library(&self) -> &FmuLibrary {
        &self.inner.library
    }

    /// Number of instances of this loaded FMU currently alive.
    pub fn live_instances(&self) -> usize {
        self.inner.live_instances.load(Ordering::SeqCst)
    }

    /// Instantiate with default options (loggingOn false, messages to stderr and the ring buffer).
    pub fn instantiate(&self, instance_name: &str) -> Result<FmuInstance, FmiError> {
        self.instantiate_with(instance_name, &InstanceOptions::default())
    }

    /// Instantiate with explicit options.
    pub fn instantiate_with(
        &self,
        instance_name: &str,
        options: &InstanceOptions,
    ) -> Result<FmuInstance, FmiError> {
        FmuInstance::new(self.inner.clone(), instance_name, options)
    }
}

/// `file://` URI of an absolute path, percent-encoding every byte outside RFC 3986 unreserved characters and `/`.
pub fn file_uri(path: &Path) -> String {
    use std::os::unix::ffi::OsStrExt;
    let abs = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir()
            .map(|d| d.join(path))
            .unwrap_or_else(|_| path.to_path_buf())
    };
    let mut uri = String::from("file://");
    for &b in abs.as_os_str().as_bytes() {
        if b.is_ascii_alphanumeric() || b"-._~/".contains(&b) {
            uri.push(b as char);
        } else {
            uri.push_str(&format!("%{b:02X}"));
        }
    }
    uri
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_uri_encodes() {
        assert_eq!(
            file_uri(Path::new("/tmp/a b/résumé/resources")),
            "file:///tmp/a%20b/r%C3%A9sum%C3%A9/resources"
        );
    }

    #[test]
    fn fmu_is_send_sync() {
        fn check<T: Send + Sync>() {}
        check::<Fmu>();
    }
}
