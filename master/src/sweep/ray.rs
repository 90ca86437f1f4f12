//! The Ray executor: the same points as Ray tasks, through the driver of the `hevsim_ray` Python package
//! (`tools/hevsim_ray/`).
//!
//! The master writes a job file and runs `python -m hevsim_ray JOB` with the project's Python (`$HEVSIM_PYTHON`,
//! else the workspace's `.venv`, else `python3`). The driver sends this hevsim binary, the two FMUs, the sweep file
//! and the cycle files it names to the workers in Ray's runtime environment (`working_dir`), runs one point per task
//! as `hevsim sweep FILE --point NAME` into a temporary folder on the worker, and moves each returned point into DIR
//! the way the local executor does (built beside DIR's points, renamed into place whole) as soon as it arrives. A
//! task whose worker died is retried by Ray (`max_retries`). The driver prints one JSON line per finished point,
//! which drives the progress bar here.
//!
//! Because a worker runs the very code the local executor runs, on the same settings, a point's files are the same
//! whichever executor ran it; the workers must be x86-64 Linux machines like this one (the binary is this one).

use std::io::{BufRead, BufReader};
use std::net::{TcpStream, ToSocketAddrs};
use std::path::{Component, Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use serde::Serialize;

use super::progress::Progress;
use super::spec::{Point, Sweep};
use crate::bail;
use crate::commands::SystemArgs;
use crate::error::{Error, Result};

/// How many times Ray reruns a point whose worker died.
pub const MAX_RETRIES: u32 = 3;

/// Ray's default ports: the head node's (GCS), and the Ray Client server's for `ray://` addresses.
const DEFAULT_PORT: u16 = 6379;
const CLIENT_PORT: u16 = 10001;

/// Checks that `address` (`HOST[:PORT]`, `ray://HOST[:PORT]`, or `auto`) answers, so that an unreachable cluster is an error before any
/// work. `auto` is left to Ray, which looks for a cluster started on this machine and fails at once without one.
pub fn check_address(address: &str) -> Result<()> {
    if address == "auto" {
        return Ok(());
    }
    let (hostport, port) = match address.strip_prefix("ray://") {
        Some(a) => (a, CLIENT_PORT),
        None => (address, DEFAULT_PORT),
    };
    let with_port = if hostport
        .rsplit_once(':')
        .is_some_and(|(_, p)| p.parse::<u16>().is_ok())
    {
        hostport.to_string()
    } else {
        format!("{hostport}:{port}")
    };
    let addrs: Vec<_> = with_port
        .to_socket_addrs()
        .map_err(|e| Error::new(format!("--ray {address}: not a reachable address: {e}")))?
        .collect();
    let mut last = None;
    for a in &addrs {
        match TcpStream::connect_timeout(a, Duration::from_secs(5)) {
            Ok(_) => return Ok(()),
            Err(e) => last = Some(e),
        }
    }
    bail!(
        "--ray {address}: no Ray cluster answers at {with_port}{} (start one with `ray start --head`, or give its \
         address)",
        last.map(|e| format!(": {e}")).unwrap_or_default()
    )
}

#[derive(Serialize)]
struct Job<'a> {
    address: &'a str,
    /// Destination name in the workers' folder -> file here. The binary is `hevsim`.
    files: Vec<(String, PathBuf)>,
    sweep_file: String,
    /// Arguments after `hevsim sweep FILE --point NAME --out TMP`.
    args: Vec<String>,
    points: Vec<&'a str>,
    out: PathBuf,
    max_retries: u32,
}

/// Runs `pending` on the Ray cluster at `address` into `out`.
pub fn run(
    sweep: &Sweep,
    pending: &[&Point],
    system: &SystemArgs,
    out: &Path,
    address: &str,
    progress: &Progress,
    quiet: bool,
) -> Result<()> {
    if system.system.is_some() {
        bail!("--ray: a --system file is not sent to the workers; give --plant, --controller and --map instead");
    }
    let spec = system.spec()?;
    let exe = std::env::current_exe()
        .map_err(|e| Error::new(format!("cannot find the hevsim binary: {e}")))?;
    let sweep_name = sweep
        .file
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| Error::new(format!("{}: not a file name", sweep.file.display())))?
        .to_string();
    let plant_name = format!("plant-{}", file_name(&spec.plant)?);
    let controller_name = format!("controller-{}", file_name(&spec.controller)?);
    let mut files = vec![
        ("hevsim".to_string(), exe),
        (
            plant_name.clone(),
            std::path::absolute(&spec.plant).unwrap_or(spec.plant.clone()),
        ),
        (
            controller_name.clone(),
            std::path::absolute(&spec.controller).unwrap_or(spec.controller.clone()),
        ),
        (
            sweep_name.clone(),
            std::path::absolute(&sweep.file).unwrap_or(sweep.file.clone()),
        ),
    ];
    // The cycle files the points name, at the same place relative to the sweep file.
    let mut cycles: Vec<&str> = pending
        .iter()
        .flat_map(|p| {
            std::iter::once(p.settings.cycle.as_str())
                .chain(p.settings.evaluate.iter().map(String::as_str))
        })
        .filter(|c| !hevsim_powertrain::cycle::BUILTIN_CYCLES.contains(c))
        .collect();
    cycles.sort();
    cycles.dedup();
    for c in cycles {
        let rel = Path::new(c);
        if !rel.components().all(|k| matches!(k, Component::Normal(_))) {
            bail!(
                "--ray: cycle {c:?} must be a path inside the sweep file's folder (relative, without ..) to be sent \
                 to the workers"
            );
        }
        files.push((
            c.to_string(),
            std::path::absolute(c).unwrap_or_else(|_| PathBuf::from(c)),
        ));
    }
    let mut args = vec![
        "--plant".to_string(),
        plant_name,
        "--controller".to_string(),
        controller_name,
        "--quiet".to_string(),
    ];
    for s in &system.set {
        args.extend(["--set".to_string(), s.clone()]);
    }
    for m in &system.map {
        args.extend(["--map".to_string(), m.clone()]);
    }
    if system.verbose {
        args.push("--verbose".into());
    }
    args.extend(["--order".to_string(), system.order.as_str().to_string()]);
    let job = Job {
        address,
        files,
        sweep_file: sweep_name,
        args,
        points: pending.iter().map(|p| p.name.as_str()).collect(),
        out: std::path::absolute(out).unwrap_or(out.to_path_buf()),
        max_retries: MAX_RETRIES,
    };
    let job_path = out.join(".ray-job.json");
    crate::commands::write_json(&job_path, &job)?;

    let workspace = crate::bench::workspace();
    let python = crate::bench::python(workspace.as_deref());
    let mut cmd = Command::new(&python);
    cmd.args(["-m", "hevsim_ray"])
        .arg(&job_path)
        .stdout(Stdio::piped());
    // The package from the source tree when it is there, whether or not it is installed.
    if let Some(project) = workspace
        .map(|w| w.join("tools/hevsim_ray"))
        .filter(|t| t.join("hevsim_ray/driver.py").is_file())
    {
        let mut path = std::ffi::OsString::from(project);
        if let Some(old) = std::env::var_os("PYTHONPATH").filter(|p| !p.is_empty()) {
            path.push(":");
            path.push(old);
        }
        cmd.env("PYTHONPATH", path);
    }
    let mut child = cmd.spawn().map_err(|e| {
        Error::new(format!(
            "--ray: cannot run {} -m hevsim_ray (set HEVSIM_PYTHON to a Python with ray and the hevsim_ray package, \
             installed by `pip install tools/hevsim_ray`): {e}",
            python.display()
        ))
    })?;
    if let Some(stdout) = child.stdout.take() {
        for line in BufReader::new(stdout).lines().map_while(|l| l.ok()) {
            match serde_json::from_str::<serde_json::Value>(&line) {
                Ok(v) if v.get("connected_s").is_some() => {
                    if !quiet {
                        eprintln!(
                            "hevsim sweep: connected to the Ray cluster at {address} in {:.2} s",
                            v["connected_s"].as_f64().unwrap_or(f64::NAN)
                        );
                    }
                }
                Ok(v) if v.get("done").is_some() => progress.point_done(
                    v["done"].as_str().unwrap_or("?"),
                    v.get("wall_s").and_then(|w| w.as_f64()).unwrap_or(f64::NAN),
                ),
                _ => println!("{line}"),
            }
        }
    }
    let status = child
        .wait()
        .map_err(|e| Error::new(format!("--ray: the driver {}: {e}", python.display())))?;
    let _ = std::fs::remove_file(&job_path);
    if !status.success() {
        bail!("--ray {address}: the Ray driver failed ({status}); its messages are above");
    }
    Ok(())
}

fn file_name(p: &Path) -> Result<String> {
    p.file_name()
        .and_then(|n| n.to_str())
        .map(str::to_string)
        .ok_or_else(|| Error::new(format!("{}: not a file name", p.display())))
}
