//! Project tasks.
//!
//! - `cargo xtask fmus [--debug] [--platform linux64|win64|aarch64-linux]`: builds the FMU cdylibs and writes
//!   target/fmu/<modelIdentifier>.fmu, each with binaries/linux64/<modelIdentifier>.so and
//!   binaries/win64/<modelIdentifier>.dll, the modelDescription.xml generated from its variable table, and
//!   resources/ (the component maps with their provenance); and the FMI 3.0 FMUs target/fmu/fmi3/<modelIdentifier>.fmu
//!   from the same binaries (binaries/x86_64-linux/, binaries/x86_64-windows/) and the FMI 3.0 description of the
//!   same variable table. The Windows DLLs are cross-compiled for
//!   `x86_64-pc-windows-gnu` with mingw-w64 (see `platform.rs`); by default they are built when that toolchain is
//!   present and left out, with a note saying how to install it, when it is not. `--platform` builds one only.
//! - `cargo xtask wheel`: builds the Python package `hevsim` (python/) as an abi3 wheel (CPython 3.9 and later,
//!   one wheel for every version) into target/wheels with maturin from the project's Python environment, and
//!   prints its path: `pip install` it where there is no Rust toolchain.
//! - `cargo xtask reproduce [ARGS]`: the main job: builds the FMUs and the master, then runs
//!   `hevsim reproduce ARGS` (the paper's experiments; defaults inside the binary).
//! - `cargo xtask cross-check [--out DIR]`: the FMUs and our importer's results in the FMI cross-check layout (see
//!   `cross_check.rs`).
//! - `cargo xtask test`: every test. Creates the Python environment the FMU tests need (.venv, from
//!   tests/python/requirements.txt) if it is missing or stale, builds the FMUs, runs `cargo test --workspace
//!   --release`, the conformance suite's argument, state-machine, FMU-state and random call-sequence tests under
//!   valgrind, the same suites, the thread suite and UDDS runs built for Windows and run under Wine against the
//!   win64 DLLs (`platform::WINE_SUITES`; also the Q-table file's unit tests, `platform::WINE_UNIT_TESTS`), then
//!   the pytest harness in tests/python against target/fmu and the wheel of `cargo xtask wheel`. First it installs
//!   the system packages it needs (valgrind, mingw-w64, wine64; `system_packages`, with sudo when not root) and the
//!   Rust target of the win64 binaries when they are missing, so no test is skipped; where it cannot install them
//!   it fails naming them. It also runs the UDDS runs built for aarch64-linux under qemu-user against the aarch64
//!   binaries of the FMI 3.0 FMUs (`platform::QEMU_SUITES`), installing that toolchain
//!   (`platform::ensure_aarch64_toolchain`) when it is missing.
//! - `cargo xtask test --rl` (or `HEVSIM_RL=1 cargo xtask test`): also installs tests/python/requirements-rl.txt
//!   (stable-baselines3 and torch, several GB, kept out of the default run) and runs the deep-RL smoke test, which
//!   tests/python/conftest.py collects only then.

use hevsim_fmi2::fmi3::Fmi3Variables;
use hevsim_fmi2::ModelDescription;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

mod cross_check;
mod platform;
mod system_packages;
use platform::{Platform, Platforms};

struct FmuSpec {
    package: &'static str,
    description: &'static ModelDescription,
    fmi3: &'static Fmi3Variables,
}

fn fmus() -> Vec<FmuSpec> {
    vec![
        FmuSpec {
            package: "fmu-plant",
            description: &hevsim_model_description::plant::DESCRIPTION,
            fmi3: &hevsim_model_description::plant::FMI3,
        },
        FmuSpec {
            package: "fmu-controller",
            description: &hevsim_model_description::controller::DESCRIPTION,
            fmi3: &hevsim_model_description::controller::FMI3,
        },
    ]
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives in the workspace")
        .to_owned()
}

fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("target"))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("fmus") => match fmus_args(&args[1..]).and_then(|(debug, p)| build_fmus(debug, p)) {
            Ok(paths) => {
                for p in paths {
                    println!("{}", p.display());
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("xtask fmus: {e}");
                ExitCode::FAILURE
            }
        },
        Some("test") => match run_tests(&args[1..]) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("xtask test: {e}");
                ExitCode::FAILURE
            }
        },
        Some("reproduce") => match reproduce(&args[1..]) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("xtask reproduce: {e}");
                ExitCode::FAILURE
            }
        },
        Some("wheel") => match python_env().and_then(|py| build_wheel(&py)) {
            Ok(p) => {
                println!("{}", p.display());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("xtask wheel: {e}");
                ExitCode::FAILURE
            }
        },
        Some("cross-check") => {
            match cross_check::args(&args[1..]).and_then(|d| cross_check::cross_check(&d)) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("xtask cross-check: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Some("venv") => match python_env() {
            Ok(py) => {
                println!("{}", py.display());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("xtask venv: {e}");
                ExitCode::FAILURE
            }
        },
        _ => {
            eprintln!("usage: cargo xtask fmus [--debug] [--platform linux64|win64|aarch64-linux] | reproduce [hevsim reproduce args] | test [--rl] [pytest args] | cross-check [--out DIR] | venv | wheel");
            ExitCode::FAILURE
        }
    }
}

/// `--debug` and `--platform NAME` of `cargo xtask fmus`.
fn fmus_args(args: &[String]) -> Result<(bool, Platforms), String> {
    let mut debug = false;
    let mut platforms = Platforms::Available;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--debug" => debug = true,
            "--platform" => {
                let name = it
                    .next()
                    .ok_or("--platform needs a value: linux64, win64 or aarch64-linux")?;
                platforms = Platforms::Only(Platform::parse(name)?);
            }
            other => {
                return Err(format!(
                    "unknown argument {other:?}: expected --debug or --platform linux64|win64|aarch64-linux"
                ))
            }
        }
    }
    Ok((debug, platforms))
}

fn build_fmus(debug: bool, platforms: Platforms) -> Result<Vec<PathBuf>, String> {
    let specs = fmus();
    for s in &specs {
        s.fmi3
            .validate(s.description)
            .map_err(|e| format!("{}: variable table: {e}", s.description.model_identifier))?;
    }
    let chosen = platforms.resolve()?;
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    for platform in &chosen {
        let mut cmd = Command::new(&cargo);
        cmd.arg("build").current_dir(root());
        if !debug {
            cmd.arg("--release");
        }
        if let Some(triple) = platform.cross_target() {
            cmd.args(["--target", triple]);
        }
        for s in &specs {
            cmd.args(["-p", s.package]);
        }
        let status = cmd.status().map_err(|e| format!("cannot run cargo: {e}"))?;
        if !status.success() {
            return Err(format!(
                "cargo build for {} failed ({status})",
                platform.name()
            ));
        }
    }
    let profile = if debug { "debug" } else { "release" };
    let out_dir = target_dir().join("fmu");
    let out3 = out_dir.join("fmi3");
    std::fs::create_dir_all(&out3).map_err(|e| format!("{}: {e}", out3.display()))?;
    let mut written = Vec::new();
    for s in &specs {
        let id = s.description.model_identifier;
        let binaries: Vec<(String, PathBuf)> = chosen
            .iter()
            .filter_map(|p| {
                p.binary_in_fmu(id)
                    .map(|name| (name, p.built_binary(&target_dir(), profile, id)))
            })
            .collect();
        let fmu = out_dir.join(format!("{id}.fmu"));
        package(&s.description.xml(), &binaries, &fmu)?;
        written.push(fmu);
        // The FMI 3.0 FMU: the same binaries (they export both standards' functions) under FMI 3.0's platform
        // names, and the FMI 3.0 description of the same table.
        let binaries3: Vec<(String, PathBuf)> = chosen
            .iter()
            .map(|p| {
                (
                    p.fmi3_binary_in_fmu(id),
                    p.built_binary(&target_dir(), profile, id),
                )
            })
            .collect();
        let fmu3 = out_dir.join("fmi3").join(format!("{id}.fmu"));
        package(
            &hevsim_fmi2::fmi3::xml::xml(s.description, s.fmi3),
            &binaries3,
            &fmu3,
        )?;
        written.push(fmu3);
    }
    let fmi2: Vec<&str> = chosen
        .iter()
        .filter(|p| p.binary_in_fmu("").is_some())
        .map(|p| p.name())
        .collect();
    let fmi3: Vec<&str> = chosen.iter().map(|p| p.fmi3_name()).collect();
    eprintln!(
        "xtask fmus: binaries for {} in each FMI 2.0 FMU, for {} in each FMI 3.0 FMU",
        fmi2.join(" and "),
        fmi3.join(" and ")
    );
    Ok(written)
}

/// Writes the FMU archive: modelDescription.xml, each `(name in the archive, built file)` binary, and resources/.
fn package(
    model_description: &str,
    binaries: &[(String, PathBuf)],
    fmu: &Path,
) -> Result<(), String> {
    let tmp = fmu.with_extension("fmu.tmp");
    let file = std::fs::File::create(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .last_modified_time(zip::DateTime::default())
        .unix_permissions(0o644);
    let mut add = |name: &str, bytes: &[u8], mode: u32| -> Result<(), String> {
        zip.start_file(name, opts.unix_permissions(mode))
            .map_err(|e| format!("{name}: {e}"))?;
        zip.write_all(bytes).map_err(|e| format!("{name}: {e}"))
    };
    add("modelDescription.xml", model_description.as_bytes(), 0o644)?;
    for (name, built) in binaries {
        let binary = std::fs::read(built).map_err(|e| format!("{}: {e}", built.display()))?;
        add(name, &binary, 0o755)?;
    }
    let maps = root().join("data/maps");
    let mut entries: Vec<_> = std::fs::read_dir(&maps)
        .map_err(|e| format!("{}: {e}", maps.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .collect();
    entries.sort();
    for p in entries {
        let name = p
            .file_name()
            .and_then(|n| n.to_str())
            .ok_or("non-UTF-8 map file name")?;
        let bytes = std::fs::read(&p).map_err(|e| format!("{}: {e}", p.display()))?;
        add(&format!("resources/{name}"), &bytes, 0o644)?;
    }
    zip.finish()
        .map_err(|e| format!("{}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, fmu).map_err(|e| format!("{}: {e}", fmu.display()))
}

fn run(cmd: &mut Command) -> Result<(), String> {
    let shown = format!("{cmd:?}");
    let status = cmd
        .status()
        .map_err(|e| format!("cannot run {shown}: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("{shown} failed ({status})"))
    }
}

/// The interpreter of the project's Python environment, created and brought up to date with
/// tests/python/requirements.txt when needed (a stamp file records which requirements were installed).
fn python_env() -> Result<PathBuf, String> {
    let venv = std::env::var_os("HEVSIM_VENV")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join(".venv"));
    let py = venv.join("bin/python");
    let req = root().join("tests/python/requirements.txt");
    let wanted = std::fs::read_to_string(&req).map_err(|e| format!("{}: {e}", req.display()))?;
    let stamp = venv.join("hevsim-requirements.txt");
    if std::fs::read_to_string(&stamp).ok().as_deref() == Some(wanted.as_str()) && py.exists() {
        return Ok(py);
    }
    if !py.exists() {
        let base = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
        run(Command::new(base).args(["-m", "venv"]).arg(&venv))?;
    }
    run(Command::new(&py)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
            "-r",
        ])
        .arg(&req))?;
    // The Ray driver of `hevsim sweep --ray`, editable so that it follows the source tree.
    run(Command::new(&py)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
            "--no-deps",
            "-e",
        ])
        .arg(root().join("tools/hevsim_ray")))?;
    std::fs::write(&stamp, wanted).map_err(|e| format!("{}: {e}", stamp.display()))?;
    Ok(py)
}

/// The abi3 wheel of python/ (pyo3's `abi3-py39` feature, python/Cargo.toml), built by the maturin of the
/// project's Python environment `py` into target/wheels; returns its path.
fn build_wheel(py: &Path) -> Result<PathBuf, String> {
    let venv = py.parent().and_then(Path::parent).ok_or("no venv")?;
    let out = target_dir().join("wheels");
    // one wheel in the folder: the one just built
    if let Ok(entries) = std::fs::read_dir(&out) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with("hevsim-") && name.ends_with(".whl") {
                std::fs::remove_file(e.path()).map_err(|err| format!("{name}: {err}"))?;
            }
        }
    }
    run(Command::new(venv.join("bin/maturin"))
        .args([
            "build",
            "--release",
            "--quiet",
            "-m",
            "python/Cargo.toml",
            "--out",
        ])
        .arg(&out)
        .current_dir(root()))?;
    let wheel = std::fs::read_dir(&out)
        .map_err(|e| format!("{}: {e}", out.display()))?
        .flatten()
        .map(|e| e.path())
        .find(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("hevsim-") && n.ends_with(".whl"))
        })
        .ok_or_else(|| format!("maturin wrote no hevsim wheel into {}", out.display()))?;
    let name = wheel.file_name().and_then(|n| n.to_str()).unwrap_or("");
    if !name.contains("-abi3-") {
        return Err(format!("{name}: not an abi3 wheel"));
    }
    Ok(wheel)
}

/// Installs tests/python/requirements-rl.txt into the environment of `py` unless the stamp says it is there.
fn rl_env(py: &Path) -> Result<(), String> {
    let req = root().join("tests/python/requirements-rl.txt");
    let wanted = std::fs::read_to_string(&req).map_err(|e| format!("{}: {e}", req.display()))?;
    let venv = py.parent().and_then(Path::parent).ok_or("no venv")?;
    let stamp = venv.join("hevsim-requirements-rl.txt");
    if std::fs::read_to_string(&stamp).ok().as_deref() == Some(wanted.as_str()) {
        return Ok(());
    }
    run(Command::new(py)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
            "-r",
        ])
        .arg(&req))?;
    std::fs::write(&stamp, wanted).map_err(|e| format!("{}: {e}", stamp.display()))
}

fn run_tests(args: &[String]) -> Result<(), String> {
    // `--rl` (or HEVSIM_RL=1): the deep-RL requirements and smoke test too; every other argument goes to pytest.
    let rl = args.iter().any(|a| a == "--rl") || std::env::var("HEVSIM_RL").is_ok_and(|v| v == "1");
    let pytest_args: Vec<&String> = args.iter().filter(|a| *a != "--rl").collect();
    // Before any work: a machine that lacks a system package and cannot install it fails here, naming it.
    system_packages::ensure(&system_packages::test_packages())?;
    let py = python_env()?;
    if rl {
        rl_env(&py)?;
    }
    platform::ensure_windows_toolchain()?;
    platform::ensure_aarch64_toolchain()?;
    build_fmus(false, Platforms::All)?;
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    // HEVSIM_PYTHON: the interpreter whose libpython the master loads for pythonfmu FMUs, and that builds them.
    run(Command::new(&cargo)
        .args(["test", "--workspace", "--release", "--no-fail-fast"])
        .env("HEVSIM_PYTHON", &py)
        .env("HEVSIM_FMU_DIR", target_dir().join("fmu"))
        .current_dir(root()))?;
    // The conformance tests that call the FMUs with bad arguments, in every state, with garbage FMU states and in
    // random call sequences, again under valgrind's memcheck (1 to 2 minutes; the proptest suite with 64 cases).
    run(Command::new("bash")
        .args([
            "tests/conformance/valgrind.sh",
            "arguments,state_machine,fmu_state,fuzz_calls,fmi3_calls",
        ])
        .env("HEVSIM_FMU_DIR", target_dir().join("fmu"))
        .current_dir(root()))?;
    // The same suites and the UDDS episode (compared with the linux64 episode `cargo test` just recorded), built
    // for Windows and run under Wine against the win64 DLLs.
    run(Command::new(&cargo)
        .args([
            "test",
            "--release",
            "--no-fail-fast",
            "-p",
            "hevsim-conformance",
        ])
        .args(["--target", platform::WINDOWS_TARGET])
        .args(platform::WINE_SUITES.iter().flat_map(|t| ["--test", t]))
        .env(
            platform::WINE_RUNNER_VAR,
            root().join(platform::WINE_RUNNER),
        )
        .env("HEVSIM_FMU_DIR", target_dir().join("fmu"))
        .current_dir(root()))?;
    run(Command::new(&cargo)
        .args(["test", "--release", "--no-fail-fast", "--lib"])
        .args(["--target", platform::WINDOWS_TARGET])
        .args(platform::WINE_UNIT_TESTS.iter().flat_map(|p| ["-p", p]))
        .env(
            platform::WINE_RUNNER_VAR,
            root().join(platform::WINE_RUNNER),
        )
        .current_dir(root()))?;
    // The UDDS runs again with the aarch64-linux binaries of the FMI 3.0 FMUs, under qemu-user (the runner in
    // .cargo/config.toml), compared with the linux64 record.
    run(Command::new(&cargo)
        .args([
            "test",
            "--release",
            "--no-fail-fast",
            "-p",
            "hevsim-conformance",
        ])
        .args(["--target", platform::AARCH64_TARGET])
        .args(platform::QEMU_SUITES.iter().flat_map(|t| ["--test", t]))
        .env("HEVSIM_FMU_DIR", target_dir().join("fmu"))
        .current_dir(root()))?;
    // The `hevsim` Python package (python/, the Gymnasium environment) into the same environment.
    let venv = py.parent().and_then(Path::parent).ok_or("no venv")?;
    run(Command::new(venv.join("bin/maturin"))
        .args(["develop", "--release", "-m", "python/Cargo.toml"])
        .env("VIRTUAL_ENV", venv)
        .current_dir(root()))?;
    // The wheel a user installs without Rust: tests/python/test_wheel.py installs it into a fresh environment.
    let wheel = build_wheel(&py)?;
    run(Command::new(&py)
        .args(["-m", "pytest", "-q", "tests/python"])
        .args(pytest_args)
        .env("HEVSIM_WHEEL", &wheel)
        .env("HEVSIM_RL", if rl { "1" } else { "0" })
        .env("HEVSIM_FMU_DIR", target_dir().join("fmu"))
        .env("HEVSIM_PYTHON", &py)
        .env("HEVSIM_ROOT", root())
        .current_dir(root()))
}

fn reproduce(args: &[String]) -> Result<(), String> {
    build_fmus(false, Platforms::Available)?;
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    run(Command::new(&cargo)
        .args(["build", "--release", "-p", "hevsim"])
        .current_dir(root()))?;
    run(Command::new(target_dir().join("release/hevsim"))
        .arg("reproduce")
        .args(args)
        .env("HEVSIM_FMU_DIR", target_dir().join("fmu"))
        .current_dir(root()))
}
