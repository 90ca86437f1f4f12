//! Helpers for the command-level tests: where the FMUs are, running the `hevsim` binary, rewriting .fmu archives,
//! the pythonfmu third-party plant.
#![allow(dead_code)]

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// The folder with HevPlant.fmu and HevController.fmu: $HEVSIM_FMU_DIR, else <workspace>/target/fmu. Missing FMUs
/// fail the test (they are built by `cargo xtask fmus`, which `cargo xtask test` runs first).
pub fn fmu_dir() -> PathBuf {
    let dir = std::env::var_os("HEVSIM_FMU_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/fmu"));
    for f in ["HevPlant.fmu", "HevController.fmu"] {
        assert!(
            dir.join(f).is_file(),
            "{} is missing: build the FMUs with `cargo xtask fmus` (or set HEVSIM_FMU_DIR)",
            dir.join(f).display()
        );
    }
    dir
}

pub fn plant_fmu() -> PathBuf {
    fmu_dir().join("HevPlant.fmu")
}

pub fn controller_fmu() -> PathBuf {
    fmu_dir().join("HevController.fmu")
}

/// `hevsim ARGS` with HEVSIM_FMU_DIR pointing at the FMUs.
pub fn hevsim(args: &[&str]) -> Output {
    hevsim_cmd(args).output().expect("run hevsim")
}

pub fn hevsim_cmd(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hevsim"));
    c.args(args).env("HEVSIM_FMU_DIR", fmu_dir());
    c
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Run and require success.
pub fn hevsim_ok(args: &[&str]) -> Output {
    let o = hevsim(args);
    assert!(
        o.status.success(),
        "hevsim {} failed: {}\n{}",
        args.join(" "),
        stderr(&o),
        String::from_utf8_lossy(&o.stdout)
    );
    o
}

/// Run, require failure, return stderr.
pub fn hevsim_err(args: &[&str]) -> String {
    let o = hevsim(args);
    assert!(
        !o.status.success(),
        "hevsim {} succeeded but should have failed:\n{}",
        args.join(" "),
        String::from_utf8_lossy(&o.stdout)
    );
    stderr(&o)
}

pub fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

pub fn read_json(p: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A CSV file as (header, rows of numbers; empty fields are NaN).
pub fn read_csv(p: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|x| {
                    if x.is_empty() {
                        f64::NAN
                    } else {
                        x.parse().unwrap()
                    }
                })
                .collect()
        })
        .collect();
    (header, rows)
}

pub fn column(header: &[String], rows: &[Vec<f64>], name: &str) -> Vec<f64> {
    let j = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"));
    rows.iter().map(|r| r[j]).collect()
}

/// Copy the .fmu archive `src` to `dst`, passing each entry through `edit(name, bytes)`: `None` drops it.
pub fn rewrite_fmu(src: &Path, dst: &Path, edit: impl Fn(&str, Vec<u8>) -> Option<Vec<u8>>) {
    let mut z = zip::ZipArchive::new(std::fs::File::open(src).unwrap()).unwrap();
    let mut out = zip::ZipWriter::new(std::fs::File::create(dst).unwrap());
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    for i in 0..z.len() {
        let mut e = z.by_index(i).unwrap();
        if e.is_dir() {
            continue;
        }
        let name = e.name().unwrap().to_string();
        let mut data = Vec::new();
        e.read_to_end(&mut data).unwrap();
        if let Some(d) = edit(&name, data) {
            out.start_file(name.as_str(), opts).unwrap();
            out.write_all(&d).unwrap();
        }
    }
    out.finish().unwrap();
}

/// The python that has pythonfmu (and fmpy): $HEVSIM_PYTHON (set by `cargo xtask test` to the project's .venv),
/// else python3. Missing packages fail the test.
pub fn python() -> String {
    let python = std::env::var("HEVSIM_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = Command::new(&python)
        .args(["-c", "import pythonfmu, fmpy"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    assert!(
        ok,
        "{python} lacks pythonfmu or fmpy: run through `cargo xtask test` or set HEVSIM_PYTHON to the project's \
         .venv/bin/python"
    );
    python
}

/// ThirdPartyCar.fmu (tests/fixtures/third_party_car.py), built with pythonfmu once per test binary.
pub fn third_party_car() -> PathBuf {
    static FMU: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    FMU.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let script =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/third_party_car.py");
        let out = Command::new(python())
            .args(["-m", "pythonfmu", "build", "-f"])
            .arg(&script)
            .arg("-d")
            .arg(dir.path())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "pythonfmu build failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let fmu = dir.path().join("ThirdPartyCar.fmu");
        (dir, fmu)
    })
    .1
    .clone()
}

/// ThirdPartyCarSoc.fmu (tests/fixtures/third_party_car_soc.py): ThirdPartyCar with its initial SOC as the
/// parameter `soc0_pct` in percent, built with pythonfmu once per test binary (from the fixtures folder, where the
/// script finds the ThirdPartyCar it extends; that file goes into the FMU's resources).
pub fn third_party_car_soc() -> PathBuf {
    static FMU: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    FMU.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
        let out = Command::new(python())
            .current_dir(&fixtures)
            .args([
                "-m",
                "pythonfmu",
                "build",
                "-f",
                "third_party_car_soc.py",
                "third_party_car.py",
            ])
            .arg("-d")
            .arg(dir.path())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "pythonfmu build failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let fmu = dir.path().join("ThirdPartyCarSoc.fmu");
        (dir, fmu)
    })
    .1
    .clone()
}

/// The mapping of our names to ThirdPartyCar's, as --map flags. Speeds and torques scale through the units it
/// declares (km/h, N.m); its kW battery power declares no unit, so the factor is explicit.
pub const CAR_MAP: &[&str] = &[
    "--map",
    "speed_ref=v_ref_kmh",
    "--map",
    "em_torque_cmd=motor_torque",
    "--map",
    "vehicle_speed=speed_kmh",
    "--map",
    "torque_demand=driver_torque",
    "--map",
    "soc=state_of_charge",
    "--map",
    "fuel_rate=fuel_gps",
    "--map",
    "battery_power=pbatt_kw*0.001",
    "--map",
    "fuel_mass=fuel_total_g",
    "--map",
    "distance=odometer_m",
];
