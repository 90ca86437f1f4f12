//! Project tasks.
//!
//! - `cargo xtask fmus [--debug]`: builds the FMU cdylibs and writes target/fmu/<modelIdentifier>.fmu, each with
//!   binaries/linux64/<modelIdentifier>.so, the modelDescription.xml generated from its variable table, and
//!   resources/ (the component maps with their provenance).
//! - `cargo xtask reproduce [ARGS]`: the main job: builds the FMUs and the master, then runs
//!   `hevsim reproduce ARGS` (the paper's experiments; defaults inside the binary).
//! - `cargo xtask test`: every test. Creates the Python environment the FMU tests need (.venv, from
//!   tests/python/requirements.txt) if it is missing or stale, builds the FMUs, runs `cargo test --workspace
//!   --release`, the conformance suite's argument, state-machine, FMU-state and random call-sequence tests under
//!   valgrind, then the pytest harness in tests/python against target/fmu.

use hevsim_fmi2::ModelDescription;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

struct FmuSpec {
    package: &'static str,
    description: &'static ModelDescription,
}

fn fmus() -> Vec<FmuSpec> {
    vec![
        FmuSpec {
            package: "fmu-plant",
            description: &hevsim_model_description::plant::DESCRIPTION,
        },
        FmuSpec {
            package: "fmu-controller",
            description: &hevsim_model_description::controller::DESCRIPTION,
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
        Some("fmus") => match build_fmus(args.iter().any(|a| a == "--debug")) {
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
            eprintln!("usage: cargo xtask fmus [--debug] | reproduce [hevsim reproduce args] | test [pytest args] | venv");
            ExitCode::FAILURE
        }
    }
}

fn build_fmus(debug: bool) -> Result<Vec<PathBuf>, String> {
    let specs = fmus();
    for s in &specs {
        s.description
            .validate()
            .map_err(|e| format!("{}: variable table: {e}", s.description.model_identifier))?;
    }
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.arg("build").current_dir(root());
    if !debug {
        cmd.arg("--release");
    }
    for s in &specs {
        cmd.args(["-p", s.package]);
    }
    let status = cmd.status().map_err(|e| format!("cannot run cargo: {e}"))?;
    if !status.success() {
        return Err(format!("cargo build failed ({status})"));
    }
    let profile = if debug { "debug" } else { "release" };
    let out_dir = target_dir().join("fmu");
    std::fs::create_dir_all(&out_dir).map_err(|e| format!("{}: {e}", out_dir.display()))?;
    let mut written = Vec::new();
    for s in &specs {
        let id = s.description.model_identifier;
        let so = target_dir().join(profile).join(format!("lib{id}.so"));
        let fmu = out_dir.join(format!("{id}.fmu"));
        package(s.description, &so, &fmu)?;
        written.push(fmu);
    }
    Ok(written)
}

fn package(md: &ModelDescription, so: &Path, fmu: &Path) -> Result<(), String> {
    let id = md.model_identifier;
    let binary = std::fs::read(so).map_err(|e| format!("{}: {e}", so.display()))?;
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
    add("modelDescription.xml", md.xml().as_bytes(), 0o644)?;
    add(&format!("binaries/linux64/{id}.so"), &binary, 0o755)?;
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
    std::fs::write(&stamp, wanted).map_err(|e| format!("{}: {e}", stamp.display()))?;
    Ok(py)
}

fn run_tests(pytest_args: &[String]) -> Result<(), String> {
    let py = python_env()?;
    build_fmus(false)?;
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
            "arguments,state_machine,fmu_state,fuzz_calls",
        ])
        .env("HEVSIM_FMU_DIR", target_dir().join("fmu"))
        .current_dir(root()))?;
    // The `hevsim` Python package (python/, the Gymnasium environment) into the same environment.
    let venv = py.parent().and_then(Path::parent).ok_or("no venv")?;
    run(Command::new(venv.join("bin/maturin"))
        .args(["develop", "--release", "-m", "python/Cargo.toml"])
        .env("VIRTUAL_ENV", venv)
        .current_dir(root()))?;
    run(Command::new(&py)
        .args(["-m", "pytest", "-q", "tests/python"])
        .args(pytest_args)
        .env("HEVSIM_FMU_DIR", target_dir().join("fmu"))
        .env("HEVSIM_PYTHON", &py)
        .env("HEVSIM_ROOT", root())
        .current_dir(root()))
}

fn reproduce(args: &[String]) -> Result<(), String> {
    build_fmus(false)?;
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
