//! The FMI 2.0 platforms the FMUs carry binaries for, and the Windows cross toolchain.
//!
//! linux64 is the host build. win64 is cross-compiled for the Rust target `x86_64-pc-windows-gnu`, linked by
//! Debian's mingw-w64 (`gcc-mingw-w64-x86-64`): no Windows machine is needed to build it. That target links the
//! C runtime pieces it needs (libgcc's unwinder, the mingw startup code) statically, so the DLL imports only DLLs
//! every Windows has (the conformance suite's `win64_binaries` test checks its import table). x86-64 Windows has
//! one C calling convention, the one FMI 2.0 prescribes there, which the `extern "C"` exports use.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The Rust target of the win64 binaries.
pub const WINDOWS_TARGET: &str = "x86_64-pc-windows-gnu";
/// The mingw-w64 C compiler that links them (and builds the Wine stand-in of the tests).
const MINGW_GCC: &str = "x86_64-w64-mingw32-gcc";
/// Cargo's runner variable for that target, and the script that runs the Windows test binaries under Wine.
pub const WINE_RUNNER_VAR: &str = "CARGO_TARGET_X86_64_PC_WINDOWS_GNU_RUNNER";
pub const WINE_RUNNER: &str = "tests/conformance/wine/run.sh";
/// The conformance test files run under Wine: the suites that call the FMUs as a hostile importer would, instances
/// in several threads, and UDDS runs of both FMUs compared with the linux64 ones. (fuzz_parsers tests the master's
/// parsers, which are built for Unix only; win64_binaries reads the DLLs on the build machine.)
pub const WINE_SUITES: [&str; 6] = [
    "arguments",
    "state_machine",
    "fmu_state",
    "fuzz_calls",
    "threads",
    "udds_episode",
];
/// Crates whose unit tests also run under Wine: the Q-table file (atomic replacement, Windows paths and errors).
pub const WINE_UNIT_TESTS: [&str; 1] = ["hevsim-control"];
/// How to install the Windows toolchain, for the messages.
const INSTALL: &str =
    "rustup target add x86_64-pc-windows-gnu; apt-get install gcc-mingw-w64-x86-64 (Debian/Ubuntu)";

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Platform {
    Linux64,
    Win64,
}

/// Which platforms `cargo xtask fmus` builds.
#[derive(Clone, Copy, Debug)]
pub enum Platforms {
    /// linux64, and win64 when its toolchain is installed (a note says so when it is not).
    Available,
    /// Both; a missing Windows toolchain is an error.
    All,
    /// One (`--platform`).
    Only(Platform),
}

impl Platform {
    pub fn parse(name: &str) -> Result<Platform, String> {
        match name {
            "linux64" => Ok(Platform::Linux64),
            "win64" => Ok(Platform::Win64),
            other => Err(format!("--platform {other:?}: expected linux64 or win64")),
        }
    }

    /// The FMI 2.0 platform folder name.
    pub fn name(self) -> &'static str {
        match self {
            Platform::Linux64 => "linux64",
            Platform::Win64 => "win64",
        }
    }

    /// `--target` of the cargo build; `None` for the host.
    pub fn cross_target(self) -> Option<&'static str> {
        match self {
            Platform::Linux64 => None,
            Platform::Win64 => Some(WINDOWS_TARGET),
        }
    }

    /// The binary's name inside the FMU: `binaries/<platform>/<modelIdentifier>.<so|dll>`, no `lib` prefix.
    pub fn binary_in_fmu(self, id: &str) -> String {
        match self {
            Platform::Linux64 => format!("binaries/linux64/{id}.so"),
            Platform::Win64 => format!("binaries/win64/{id}.dll"),
        }
    }

    /// The binary's name inside the FMI 3.0 FMU: `binaries/<architecture>-<system>/<modelIdentifier>.<so|dll>`.
    pub fn fmi3_binary_in_fmu(self, id: &str) -> String {
        match self {
            Platform::Linux64 => format!("binaries/x86_64-linux/{id}.so"),
            Platform::Win64 => format!("binaries/x86_64-windows/{id}.dll"),
        }
    }

    /// Where cargo writes the cdylib of `id`.
    pub fn built_binary(self, target_dir: &Path, profile: &str, id: &str) -> PathBuf {
        match self {
            Platform::Linux64 => target_dir.join(profile).join(format!("lib{id}.so")),
            Platform::Win64 => target_dir
                .join(WINDOWS_TARGET)
                .join(profile)
                .join(format!("{id}.dll")),
        }
    }
}

impl Platforms {
    /// The platforms to build, checking the Windows toolchain when win64 is among them.
    pub fn resolve(self) -> Result<Vec<Platform>, String> {
        let missing = windows_toolchain_missing();
        match (self, missing) {
            (Platforms::Only(Platform::Linux64), _) => Ok(vec![Platform::Linux64]),
            (Platforms::Only(Platform::Win64), None) => Ok(vec![Platform::Win64]),
            (Platforms::All | Platforms::Available, None) => {
                Ok(vec![Platform::Linux64, Platform::Win64])
            }
            (Platforms::Only(Platform::Win64) | Platforms::All, Some(m)) => Err(format!(
                "cannot build the win64 binaries: {m}; install it with: {INSTALL}"
            )),
            (Platforms::Available, Some(m)) => {
                eprintln!(
                    "xtask fmus: building linux64 only: {m} (to add win64: {INSTALL}; \
                     `--platform linux64` builds linux64 only without this note)"
                );
                Ok(vec![Platform::Linux64])
            }
        }
    }
}

fn on_path(program: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|paths| std::env::split_paths(&paths).any(|d| d.join(program).is_file()))
}

/// Whether rustc has the standard library of the Windows target.
fn rust_target_installed() -> bool {
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    Command::new(rustc)
        .args(["--print", "target-libdir", "--target", WINDOWS_TARGET])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .and_then(|dir| std::fs::read_dir(dir.trim()).ok())
        .is_some_and(|mut entries| {
            entries.any(|e| e.is_ok_and(|e| e.file_name().to_string_lossy().starts_with("libstd-")))
        })
}

/// What of the Windows build toolchain is missing, if anything.
fn windows_toolchain_missing() -> Option<String> {
    let mut missing = Vec::new();
    if !rust_target_installed() {
        missing.push(format!("the Rust target {WINDOWS_TARGET}"));
    }
    if !on_path(MINGW_GCC) {
        missing.push(format!("the mingw-w64 linker {MINGW_GCC}"));
    }
    let verb = if missing.len() > 1 { "are" } else { "is" };
    (!missing.is_empty()).then(|| format!("{} {verb} not installed", missing.join(" and ")))
}

fn wine_installed() -> bool {
    on_path("wine64") || Path::new("/usr/lib/wine/wine64").is_file()
}

/// Installs what building and testing the win64 binaries needs and is missing: the Rust target (rustup), and
/// Debian's mingw-w64 and wine64 (apt-get, as CI installs valgrind), so that `cargo xtask test` never skips them.
pub fn ensure_windows_toolchain() -> Result<(), String> {
    if !rust_target_installed() {
        eprintln!("xtask test: installing the Rust target {WINDOWS_TARGET}");
        super::run(Command::new("rustup").args(["target", "add", WINDOWS_TARGET])).map_err(
            |e| format!("{e}; the win64 FMU binaries need the Rust target {WINDOWS_TARGET}"),
        )?;
    }
    let mut packages = Vec::new();
    if !on_path(MINGW_GCC) {
        packages.push("gcc-mingw-w64-x86-64");
    }
    if !wine_installed() {
        packages.push("wine64");
    }
    if packages.is_empty() {
        return Ok(());
    }
    eprintln!("xtask test: installing {} with apt-get", packages.join(" "));
    let quiet = |c: &mut Command| -> Result<(), String> {
        super::run(c.env("DEBIAN_FRONTEND", "noninteractive")).map_err(|e| {
            format!(
                "{e}; the win64 tests need the Debian packages {} (install them, then run again)",
                packages.join(" ")
            )
        })
    };
    quiet(Command::new("apt-get").args(["update", "-qq"]))?;
    quiet(
        Command::new("apt-get")
            .args(["install", "-y", "-qq"])
            .args(&packages),
    )
}
