//! The platforms the FMUs carry binaries for, and the cross toolchains.
//!
//! linux64 is the host build. win64 is cross-compiled for the Rust target `x86_64-pc-windows-gnu`, linked by
//! Debian's mingw-w64 (`gcc-mingw-w64-x86-64`): no Windows machine is needed to build it. That target links the
//! C runtime pieces it needs (libgcc's unwinder, the mingw startup code) statically, so the DLL imports only DLLs
//! every Windows has (the conformance suite's `win64_binaries` test checks its import table). x86-64 Windows has
//! one C calling convention, the one FMI 2.0 prescribes there, which the `extern "C"` exports use.
//!
//! aarch64-linux (FMI 3.0 FMUs only: FMI 2.0 names no ARM platform) is cross-compiled for
//! `aarch64-unknown-linux-gnu`, linked by Debian's `gcc-aarch64-linux-gnu` (.cargo/config.toml names the linker)
//! and tested under qemu-user (`qemu-aarch64`, the runner in .cargo/config.toml). Like the x86-64 Linux binary it
//! needs only glibc's libc, libm and loader, and libgcc_s (GCC's unwinder, which the FMUs' panic containment needs
//! and the prebuilt Rust standard library links dynamically; it is part of every glibc system).

use std::path::{Path, PathBuf};
use std::process::Command;

/// The Rust target of the win64 binaries.
pub const WINDOWS_TARGET: &str = "x86_64-pc-windows-gnu";
/// The mingw-w64 C compiler that links them (and builds the Wine stand-in of the tests).
pub const MINGW_GCC: &str = "x86_64-w64-mingw32-gcc";
/// Cargo's runner variable for that target, and the script that runs the Windows test binaries under Wine.
pub const WINE_RUNNER_VAR: &str = "CARGO_TARGET_X86_64_PC_WINDOWS_GNU_RUNNER";
pub const WINE_RUNNER: &str = "tests/conformance/wine/run.sh";
/// The conformance test files run under Wine: the suites that call the FMUs as a hostile importer would, instances
/// in several threads, UDDS runs of both FMUs compared with the linux64 ones, and the FMI 3.0 entry points called
/// as a hostile importer would (against binaries/x86_64-windows of the FMI 3.0 FMUs). (fuzz_parsers tests the master's
/// parsers, which are built for Unix only; win64_binaries reads the DLLs on the build machine.)
pub const WINE_SUITES: [&str; 7] = [
    "arguments",
    "state_machine",
    "fmu_state",
    "fuzz_calls",
    "threads",
    "udds_episode",
    "fmi3_calls",
];
/// Crates whose unit tests also run under Wine: the Q-table file (atomic replacement, Windows paths and errors).
pub const WINE_UNIT_TESTS: [&str; 1] = ["hevsim-control"];
/// How to install the Windows toolchain, for the messages.
const INSTALL: &str =
    "rustup target add x86_64-pc-windows-gnu; apt-get install gcc-mingw-w64-x86-64 (Debian/Ubuntu)";
/// The Rust target of the aarch64-linux binaries, its linker and the user-mode emulator that runs its tests.
pub const AARCH64_TARGET: &str = "aarch64-unknown-linux-gnu";
const AARCH64_GCC: &str = "aarch64-linux-gnu-gcc";
const QEMU_AARCH64: &str = "qemu-aarch64";
const INSTALL_AARCH64: &str =
    "rustup target add aarch64-unknown-linux-gnu; apt-get install gcc-aarch64-linux-gnu qemu-user (Debian/Ubuntu)";
/// The conformance test files run under qemu-aarch64: the UDDS runs compared with the x86-64 ones, and the FMI 3.0
/// calls of a hostile importer.
pub const QEMU_SUITES: [&str; 2] = ["udds_episode", "fmi3_calls"];

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Platform {
    Linux64,
    Win64,
    Aarch64Linux,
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
            "aarch64-linux" => Ok(Platform::Aarch64Linux),
            other => Err(format!(
                "--platform {other:?}: expected linux64, win64 or aarch64-linux"
            )),
        }
    }

    /// The platform's name in messages and `--platform`: FMI 2.0's folder name, or FMI 3.0's for aarch64-linux.
    pub fn name(self) -> &'static str {
        match self {
            Platform::Linux64 => "linux64",
            Platform::Win64 => "win64",
            Platform::Aarch64Linux => "aarch64-linux",
        }
    }

    /// `--target` of the cargo build; `None` for the host.
    pub fn cross_target(self) -> Option<&'static str> {
        match self {
            Platform::Linux64 => None,
            Platform::Win64 => Some(WINDOWS_TARGET),
            Platform::Aarch64Linux => Some(AARCH64_TARGET),
        }
    }

    /// The binary's name inside the FMI 2.0 FMU: `binaries/<platform>/<modelIdentifier>.<so|dll>`, no `lib`
    /// prefix; `None` where FMI 2.0 defines no platform name (aarch64).
    pub fn binary_in_fmu(self, id: &str) -> Option<String> {
        match self {
            Platform::Linux64 => Some(format!("binaries/linux64/{id}.so")),
            Platform::Win64 => Some(format!("binaries/win64/{id}.dll")),
            Platform::Aarch64Linux => None,
        }
    }

    /// The FMI 3.0 platform tuple `<architecture>-<system>`.
    pub fn fmi3_name(self) -> &'static str {
        match self {
            Platform::Linux64 => "x86_64-linux",
            Platform::Win64 => "x86_64-windows",
            Platform::Aarch64Linux => "aarch64-linux",
        }
    }

    /// The binary's name inside the FMI 3.0 FMU: `binaries/<architecture>-<system>/<modelIdentifier>.<so|dll>`.
    pub fn fmi3_binary_in_fmu(self, id: &str) -> String {
        let ext = if self == Platform::Win64 { "dll" } else { "so" };
        format!("binaries/{}/{id}.{ext}", self.fmi3_name())
    }

    /// Where cargo writes the cdylib of `id`.
    pub fn built_binary(self, target_dir: &Path, profile: &str, id: &str) -> PathBuf {
        match self {
            Platform::Linux64 => target_dir.join(profile).join(format!("lib{id}.so")),
            Platform::Win64 => target_dir
                .join(WINDOWS_TARGET)
                .join(profile)
                .join(format!("{id}.dll")),
            Platform::Aarch64Linux => target_dir
                .join(AARCH64_TARGET)
                .join(profile)
                .join(format!("lib{id}.so")),
        }
    }

    /// What of this platform's build toolchain is missing, if anything, and how to install it.
    fn missing(self) -> Option<(String, &'static str)> {
        match self {
            Platform::Linux64 => None,
            Platform::Win64 => windows_toolchain_missing().map(|m| (m, INSTALL)),
            Platform::Aarch64Linux => aarch64_toolchain_missing().map(|m| (m, INSTALL_AARCH64)),
        }
    }
}

impl Platforms {
    /// The platforms to build, checking the cross toolchains of those among them.
    pub fn resolve(self) -> Result<Vec<Platform>, String> {
        let wanted = match self {
            Platforms::Only(p) => vec![p],
            Platforms::All | Platforms::Available => {
                vec![Platform::Linux64, Platform::Win64, Platform::Aarch64Linux]
            }
        };
        let mut out = Vec::new();
        for p in wanted {
            match (p.missing(), self) {
                (None, _) => out.push(p),
                (Some((m, how)), Platforms::Available) => eprintln!(
                    "xtask fmus: no {} binaries: {m} (to add them: {how}; `--platform linux64` builds linux64 \
                     only without this note)",
                    p.name()
                ),
                (Some((m, how)), _) => {
                    return Err(format!(
                        "cannot build the {} binaries: {m}; install it with: {how}",
                        p.name()
                    ))
                }
            }
        }
        Ok(out)
    }
}

pub fn on_path(program: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|paths| std::env::split_paths(&paths).any(|d| d.join(program).is_file()))
}

/// Whether rustc has the standard library of `target`.
fn rust_target_installed(target: &str) -> bool {
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    Command::new(rustc)
        .args(["--print", "target-libdir", "--target", target])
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
    if !rust_target_installed(WINDOWS_TARGET) {
        missing.push(format!("the Rust target {WINDOWS_TARGET}"));
    }
    if !on_path(MINGW_GCC) {
        missing.push(format!("the mingw-w64 linker {MINGW_GCC}"));
    }
    not_installed(missing)
}

fn not_installed(missing: Vec<String>) -> Option<String> {
    let verb = if missing.len() > 1 { "are" } else { "is" };
    (!missing.is_empty()).then(|| format!("{} {verb} not installed", missing.join(" and ")))
}

/// What of the aarch64-linux build toolchain is missing, if anything.
fn aarch64_toolchain_missing() -> Option<String> {
    let mut missing = Vec::new();
    if !rust_target_installed(AARCH64_TARGET) {
        missing.push(format!("the Rust target {AARCH64_TARGET}"));
    }
    if !on_path(AARCH64_GCC) {
        missing.push(format!("the linker {AARCH64_GCC}"));
    }
    not_installed(missing)
}

pub fn wine_installed() -> bool {
    on_path("wine64") || Path::new("/usr/lib/wine/wine64").is_file()
}

/// Adds the Rust target of the win64 binaries when it is missing (rustup, no root needed); the Debian packages
/// (mingw-w64, Wine) are installed with the others by [`crate::system_packages`].
pub fn ensure_windows_toolchain() -> Result<(), String> {
    ensure_rust_target(WINDOWS_TARGET, "the win64 FMU binaries")?;
    let mut packages = Vec::new();
    if !on_path(MINGW_GCC) {
        packages.push("gcc-mingw-w64-x86-64");
    }
    if !wine_installed() {
        packages.push("wine64");
    }
    apt_install(&packages, "the win64 tests")
}

/// Installs what building the aarch64-linux binaries and running their tests under qemu-user needs and is missing:
/// the Rust target, Debian's cross linker (with the arm64 glibc it links against) and qemu-user.
pub fn ensure_aarch64_toolchain() -> Result<(), String> {
    ensure_rust_target(AARCH64_TARGET, "the aarch64-linux FMU binaries")?;
    let mut packages = Vec::new();
    if !on_path(AARCH64_GCC) {
        packages.push("gcc-aarch64-linux-gnu");
    }
    if !on_path(QEMU_AARCH64) {
        packages.push("qemu-user");
    }
    apt_install(&packages, "the aarch64-linux build and tests")
}

fn ensure_rust_target(target: &str, what: &str) -> Result<(), String> {
    if rust_target_installed(target) {
        return Ok(());
    }
    eprintln!("xtask test: installing the Rust target {target}");
    super::run(Command::new("rustup").args(["target", "add", target]))
        .map_err(|e| format!("{e}; {what} need the Rust target {target}"))
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

/// `apt-get install` of Debian packages, through sudo when not root; an error names the packages to install.
fn apt_install(packages: &[&str], what: &str) -> Result<(), String> {
    if packages.is_empty() {
        return Ok(());
    }
    eprintln!("xtask test: installing {} with apt-get", packages.join(" "));
    let sudo = !is_root();
    if sudo && !on_path("sudo") {
        return Err(format!(
            "{what} need the Debian packages {}: not root and no sudo; install them, then run again",
            packages.join(" ")
        ));
    }
    let apt = |args: &[&str]| -> Result<(), String> {
        let mut c = if sudo {
            let mut c = Command::new("sudo");
            c.args(["-n", "env", "DEBIAN_FRONTEND=noninteractive", "apt-get"]);
            c
        } else {
            Command::new("apt-get")
        };
        super::run(c.args(args).env("DEBIAN_FRONTEND", "noninteractive")).map_err(|e| {
            format!(
                "{e}; {what} need the Debian packages {} (install them, then run again)",
                packages.join(" ")
            )
        })
    };
    apt(&["update", "-qq"])?;
    apt(&[&["install", "-y", "-qq"][..], packages].concat())
}
