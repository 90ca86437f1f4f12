//! The win64 DLLs inside HevPlant.fmu and HevController.fmu, read as Windows would load them: x86-64 PE files at
//! `binaries/win64/<modelIdentifier>.dll`, exporting every function of the FMI 2.0 Co-Simulation interface and
//! importing only DLLs that every Windows has (no MinGW runtime DLL such as libgcc_s_seh-1.dll or
//! libwinpthread-1.dll: the toolchain links those parts statically). The import and export tables are read with
//! mingw-w64's objdump (`x86_64-w64-mingw32-objdump -p`, Debian package binutils-mingw-w64-x86-64, which
//! `cargo xtask test` installs with gcc-mingw-w64-x86-64).
//!
//! Runs on the build machine (Linux); the Wine runs of the other suites load and call the same DLLs.
#![cfg(unix)]

use hevsim_conformance::*;
use std::io::Read;
use std::process::Command;

/// Every function of the FMI 2.0 Co-Simulation interface (fmi2Functions.h): the common ones and the CS ones.
const FMI2_CS_FUNCTIONS: [&str; 34] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

/// DLLs of Windows itself (lower case). `api-ms-win-*` names are API sets, which Windows resolves itself.
const SYSTEM_DLLS: [&str; 9] = [
    "kernel32.dll",
    "ntdll.dll",
    "msvcrt.dll",
    "advapi32.dll",
    "userenv.dll",
    "ws2_32.dll",
    "bcrypt.dll",
    "bcryptprimitives.dll",
    "ucrtbase.dll",
];

const OBJDUMP: &str = "x86_64-w64-mingw32-objdump";

struct Dll {
    id: &'static str,
    /// `objdump -p` of the DLL.
    dump: String,
}

/// The win64 DLL of `kind`, extracted from its FMU to a temporary file and dumped.
fn dll(kind: Kind) -> Dll {
    let path = fmu_dir().join(format!("{}.fmu", kind.id()));
    let file = std::fs::File::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut zip = zip::ZipArchive::new(file).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let name = format!("binaries/win64/{}.dll", kind.id());
    let mut bytes = Vec::new();
    zip.by_name(&name)
        .unwrap_or_else(|e| {
            panic!(
                "{}: {name}: {e}: the FMUs hold no win64 binary; build both platforms with `cargo xtask fmus` \
                 (it needs the Rust target x86_64-pc-windows-gnu and mingw-w64; `cargo xtask test` installs them)",
                path.display()
            )
        })
        .read_to_end(&mut bytes)
        .unwrap();
    assert_eq!(&bytes[..2], b"MZ", "{name} is not a PE file");
    let tmp = tempfile::Builder::new().suffix(".dll").tempfile().unwrap();
    std::fs::write(tmp.path(), &bytes).unwrap();
    let out = Command::new(OBJDUMP)
        .arg("-p")
        .arg(tmp.path())
        .output()
        .unwrap_or_else(|e| {
            panic!("cannot run {OBJDUMP}: {e} (Debian: apt-get install gcc-mingw-w64-x86-64, or cargo xtask test)")
        });
    assert!(
        out.status.success(),
        "{OBJDUMP} -p {name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Dll {
        id: kind.id(),
        dump: String::from_utf8_lossy(&out.stdout).into_owned(),
    }
}

impl Dll {
    /// The names of the DLLs it imports.
    fn imports(&self) -> Vec<String> {
        self.dump
            .lines()
            .filter_map(|l| l.trim().strip_prefix("DLL Name:"))
            .map(|n| n.trim().to_string())
            .collect()
    }

    /// The names in its export name table (`[ordinal] name` lines after "[Ordinal/Name Pointer] Table").
    fn exports(&self) -> Vec<String> {
        let table = self
            .dump
            .split("[Ordinal/Name Pointer] Table")
            .nth(1)
            .unwrap_or_else(|| panic!("{}.dll has no export name table", self.id));
        table
            .lines()
            .skip(1)
            .map_while(|l| {
                let l = l.trim();
                let rest = l.strip_prefix('[')?;
                let (_, name) = rest.split_once(']')?;
                Some(name.trim().to_string())
            })
            .collect()
    }
}

#[test]
fn the_dlls_are_x86_64_and_export_every_fmi2_cs_function() {
    for kind in [Kind::Plant, Kind::Controller] {
        let d = dll(kind);
        assert!(
            d.dump.contains("file format pei-x86-64"),
            "{}.dll is not an x86-64 PE DLL",
            d.id
        );
        let exports = d.exports();
        let missing: Vec<_> = FMI2_CS_FUNCTIONS
            .iter()
            .filter(|f| !exports.iter().any(|e| e == *f))
            .collect();
        assert!(
            missing.is_empty(),
            "{}.dll does not export {missing:?}",
            d.id
        );
        // Exported by their plain names: no stdcall decoration, no `lib` prefix in the file name.
        for e in exports.iter().filter(|e| e.contains("fmi2")) {
            assert!(
                e.starts_with("fmi2") && !e.contains('@'),
                "{}.dll exports {e:?}",
                d.id
            );
        }
    }
}

#[test]
fn the_dlls_import_only_windows_system_dlls() {
    for kind in [Kind::Plant, Kind::Controller] {
        let d = dll(kind);
        let imports = d.imports();
        assert!(
            imports
                .iter()
                .any(|n| n.eq_ignore_ascii_case("kernel32.dll")),
            "{}.dll: no import table found in the objdump output",
            d.id
        );
        for name in &imports {
            let lower = name.to_ascii_lowercase();
            assert!(
                SYSTEM_DLLS.contains(&lower.as_str()) || lower.starts_with("api-ms-win-"),
                "{}.dll imports {name}, which a Windows machine may lack (imports: {imports:?})",
                d.id
            );
        }
    }
}

#[test]
fn both_platforms_are_in_each_fmu() {
    for kind in [Kind::Plant, Kind::Controller] {
        let path = fmu_dir().join(format!("{}.fmu", kind.id()));
        let zip = zip::ZipArchive::new(std::fs::File::open(&path).unwrap()).unwrap();
        let mut binaries: Vec<String> = zip
            .file_names()
            .map(|n| n.unwrap().into_owned())
            .filter(|n| n.starts_with("binaries/"))
            .collect();
        binaries.sort();
        let id = kind.id();
        assert_eq!(
            binaries,
            [
                format!("binaries/linux64/{id}.so"),
                format!("binaries/win64/{id}.dll")
            ],
            "{}",
            path.display()
        );
    }
}
