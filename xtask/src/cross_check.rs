//! `cargo xtask cross-check [--out DIR]`: our FMUs and our importer's results in the layout of the FMI
//! cross-check repository (default DIR: target/cross-check), checked by fmpy's `validate_vendor_repo`.
//!
//! - `fmus/<fmi version>/cs/<platform>/hevsim/<version>/<model>/`, for each of our FMUs (target/fmu/*.fmu, FMI
//!   2.0, and target/fmu/fmi3/*.fmu, FMI 3.0, when built) and each platform it has binaries for: the FMU,
//!   `<model>_in.csv`, `<model>_ref.csv`, `<model>_ref.opt`, `<model>_cc.log` (fmpy's `validate_fmu`) and
//!   ReadMe.md. The inputs come from one run of the pair on the first 900 s of UDDS (ECMS): the plant gets that
//!   run's `speed_ref` and `em_torque_cmd`, the controller that run's plant outputs. The reference is
//!   `hevsim run-fmu` of the FMU alone with those inputs and its parameters at their start values (the controller:
//!   Q-learning, cold table, learning on: an exploration run, seed 1). The FMUs are deterministic and the win64
//!   binaries give the linux64 results bit for bit (the conformance suite's Wine runs check it), so each
//!   platform carries the same reference.
//! - `fmus/2.0/cs/linux64/pythonfmu/<version>/ThirdPartyCar/`: the pythonfmu plant of the master's tests, an FMU
//!   we did not write, with its reference computed by fmpy, and
//!   `results/2.0/cs/linux64/hevsim/<version>/pythonfmu/<version>/ThirdPartyCar/`: our importer's run of it
//!   (`hevsim run-fmu`), `passed` when fmpy's result check accepts it against that reference (else `failed`),
//!   and ReadMe.md.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::{build_fmus, python_env, root, run, target_dir, Platforms};

const TOOL: &str = "hevsim";
const VERSION: &str = env!("CARGO_PKG_VERSION");
/// The cross-check experiment: the first STOP seconds of UDDS at 1 s (fewer than 1000 samples, as the
/// cross-check asks of a reference).
const STOP: f64 = 900.0;
const STEP: f64 = 1.0;
const PLANT_INPUTS: [&str; 2] = ["speed_ref", "em_torque_cmd"];
const PLANT_OUTPUTS: [&str; 7] = [
    "vehicle_speed",
    "torque_demand",
    "soc",
    "fuel_rate",
    "battery_power",
    "fuel_mass",
    "distance",
];
const CAR_INPUTS: [&str; 2] = ["v_ref_kmh", "motor_torque"];
const CAR_OUTPUTS: [&str; 7] = [
    "speed_kmh",
    "driver_torque",
    "state_of_charge",
    "fuel_gps",
    "pbatt_kw",
    "fuel_total_g",
    "odometer_m",
];

/// `--out DIR`.
pub fn args(args: &[String]) -> Result<PathBuf, String> {
    match args {
        [] => Ok(target_dir().join("cross-check")),
        [flag, dir] if flag == "--out" => Ok(PathBuf::from(dir)),
        _ => Err("usage: cargo xtask cross-check [--out DIR]".into()),
    }
}

fn io(p: &Path) -> impl Fn(std::io::Error) -> String + '_ {
    move |e| format!("{}: {e}", p.display())
}

/// A CSV with a header as (names, rows).
fn read_csv(p: &Path) -> Result<(Vec<String>, Vec<Vec<String>>), String> {
    let text = std::fs::read_to_string(p).map_err(io(p))?;
    let mut lines = text.lines();
    let header = lines.next().ok_or(format!("{}: empty", p.display()))?;
    let names = header
        .split(',')
        .map(|s| s.trim_matches('"').to_string())
        .collect();
    let rows = lines
        .filter(|l| !l.is_empty())
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    Ok((names, rows))
}

/// Columns `cols` (with `time` first) of a CSV, each passed through `f(column index, value)`.
fn select(
    names: &[String],
    rows: &[Vec<String>],
    cols: &[(&str, &str)],
    f: impl Fn(usize, f64) -> f64,
) -> Result<String, String> {
    let idx = |n: &str| {
        names
            .iter()
            .position(|h| h == n)
            .ok_or(format!("no column {n} in the pair's timeseries"))
    };
    let t = idx("time")?;
    let js = cols
        .iter()
        .map(|(from, _)| idx(from))
        .collect::<Result<Vec<_>, _>>()?;
    let mut out = String::from("time");
    for (_, to) in cols {
        out.push(',');
        out.push_str(to);
    }
    out.push('\n');
    for r in rows {
        out.push_str(&r[t]);
        for (k, &j) in js.iter().enumerate() {
            let x: f64 = r[j].parse().map_err(|e| format!("{}: {e}", r[j]))?;
            out.push_str(&format!(",{:?}", f(k, x)));
        }
        out.push('\n');
    }
    Ok(out)
}

fn opt_text() -> String {
    format!("StartTime,0.0\nStopTime,{STOP:?}\nStepSize,{STEP:?}\nRelTol,1e-4\n")
}

/// fmiVersion and the binaries' platform folders of an FMU.
fn fmu_info(fmu: &Path) -> Result<(String, Vec<String>), String> {
    let mut z = zip::ZipArchive::new(std::fs::File::open(fmu).map_err(io(fmu))?)
        .map_err(|e| format!("{}: {e}", fmu.display()))?;
    let mut platforms = Vec::new();
    for i in 0..z.len() {
        let e = z
            .by_index(i)
            .map_err(|e| format!("{}: {e}", fmu.display()))?;
        let name = e.name().map(|n| n.to_string()).unwrap_or_default();
        let mut parts = name.split('/');
        if let (Some("binaries"), Some(p), Some(f)) = (parts.next(), parts.next(), parts.next()) {
            if !f.is_empty() && !platforms.iter().any(|q| q == p) {
                platforms.push(p.to_string());
            }
        }
    }
    let mut md = String::new();
    z.by_name("modelDescription.xml")
        .map_err(|e| format!("{}: {e}", fmu.display()))?
        .read_to_string(&mut md)
        .map_err(io(fmu))?;
    let version = md
        .split("fmiVersion=\"")
        .nth(1)
        .and_then(|s| s.split('"').next())
        .ok_or(format!("{}: no fmiVersion", fmu.display()))?
        .to_string();
    platforms.sort();
    Ok((version, platforms))
}

fn hevsim(py: &Path) -> Command {
    let mut c = Command::new(target_dir().join("release/hevsim"));
    c.env("HEVSIM_FMU_DIR", target_dir().join("fmu"))
        .env("HEVSIM_PYTHON", py);
    c
}

fn run_fmu(
    py: &Path,
    fmu: &Path,
    input: &Path,
    outputs: &[&str],
    out: &Path,
) -> Result<(), String> {
    run(hevsim(py)
        .arg("run-fmu")
        .arg(fmu)
        .arg("--in")
        .arg(input)
        .args([
            "--stop",
            &format!("{STOP:?}"),
            "--step",
            &format!("{STEP:?}"),
        ])
        .args(["--outputs", &outputs.join(",")])
        .arg("--out")
        .arg(out))
}

fn helper(py: &Path) -> Command {
    let mut c = Command::new(py);
    c.arg(root().join("xtask/python/cross_check.py"));
    c
}

fn write(p: &Path, text: &str) -> Result<(), String> {
    std::fs::write(p, text).map_err(io(p))
}

/// One model folder of fmus/: the FMU, its inputs, reference, options, compliance log and ReadMe. `strict`: a
/// problem fmpy's `validate_fmu` finds is an error (ours), else it is only logged (another tool's FMU).
#[allow(clippy::too_many_arguments)]
fn model_dir(
    strict: bool,
    py: &Path,
    dir: &Path,
    fmu: &Path,
    model: &str,
    inputs: &str,
    reference: &dyn Fn(&Path, &Path) -> Result<(), String>,
    readme: &str,
) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    std::fs::copy(fmu, dir.join(format!("{model}.fmu"))).map_err(io(fmu))?;
    let input = dir.join(format!("{model}_in.csv"));
    write(&input, inputs)?;
    write(&dir.join(format!("{model}_ref.opt")), &opt_text())?;
    reference(&input, &dir.join(format!("{model}_ref.csv")))?;
    run(helper(py)
        .arg("validate-fmu")
        .arg(dir.join(format!("{model}.fmu")))
        .arg(dir.join(format!("{model}_cc.log")))
        .args(strict.then_some("strict")))?;
    write(&dir.join("ReadMe.md"), readme)
}

pub fn cross_check(out: &Path) -> Result<(), String> {
    let py = python_env()?;
    build_fmus(false, Platforms::Available)?;
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    run(Command::new(&cargo)
        .args(["build", "--release", "-p", "hevsim"])
        .current_dir(root()))?;
    if out.exists() {
        std::fs::remove_dir_all(out).map_err(io(out))?;
    }
    let work = out.join(".work");
    std::fs::create_dir_all(&work).map_err(io(&work))?;

    // The inputs: one run of the pair on the first STOP s of UDDS.
    let (names, rows) = read_csv(&root().join("data/cycles/udds.csv"))?;
    let mut cycle = names.join(",") + "\n";
    for r in rows
        .iter()
        .filter(|r| r[0].parse::<f64>().is_ok_and(|t| t <= STOP))
    {
        cycle.push_str(&r.join(","));
        cycle.push('\n');
    }
    let cycle_file = work.join("udds_900.csv");
    write(&cycle_file, &cycle)?;
    let pair = work.join("pair");
    run(hevsim(&py)
        .args(["simulate", "--strategy", "ecms", "--cycle"])
        .arg(&cycle_file)
        .arg("--out")
        .arg(&pair))?;
    let (names, rows) = read_csv(&pair.join("timeseries.csv"))?;
    let ident = |_: usize, x: f64| x;
    let plant_in = select(&names, &rows, &PLANT_INPUTS.map(|n| (n, n)), ident)?;
    let ctrl_in = select(
        &names,
        &rows,
        &[
            "vehicle_speed",
            "torque_demand",
            "soc",
            "fuel_rate",
            "battery_power",
        ]
        .map(|n| (n, n)),
        ident,
    )?;
    let readme_ours = |model: &str, what: &str| {
        format!(
            "# {model}\n\n{what}\n\nExported by hevsim {VERSION} (FMI Co-Simulation). The inputs in `{model}_in.csv` \
             come from one run of HevPlant.fmu with HevController.fmu (ECMS) on the first {STOP} s of the UDDS drive \
             cycle at a 1 s step. `{model}_ref.csv` is `hevsim run-fmu` of this FMU alone with those inputs (each \
             applied at the start of the step, held over it) and every parameter at its start value. \
             `{model}_cc.log` is fmpy's `validate_fmu` of the FMU.\n"
        )
    };

    let fmu_dir = target_dir().join("fmu");
    let mut ours: Vec<PathBuf> = ["HevPlant.fmu", "HevController.fmu"]
        .iter()
        .map(|f| fmu_dir.join(f))
        .collect();
    for f in ["HevPlant.fmu", "HevController.fmu"] {
        let p = fmu_dir.join("fmi3").join(f);
        if p.is_file() {
            ours.push(p);
        }
    }
    for fmu in &ours {
        let model = fmu.file_stem().and_then(|s| s.to_str()).ok_or("FMU name")?;
        let (version, platforms) = fmu_info(fmu)?;
        let (inputs, outputs, what): (&str, &[&str], &str) = if model == "HevPlant" {
            (
                &plant_in,
                &PLANT_OUTPUTS,
                "The plant: a parallel hybrid electric vehicle (driver, engine, gearbox, electric machine, battery) \
                 following a speed reference under an EM torque command.",
            )
        } else {
            (
                &ctrl_in,
                &["em_torque_cmd"],
                "The supervisory controller: Q-learning (at its start values: cold table, learning on, seed 1, \
                 an exploration run), deciding the EM torque from the vehicle's state.",
            )
        };
        let reference = |input: &Path, out: &Path| run_fmu(&py, fmu, input, outputs, out);
        for platform in &platforms {
            let dir = out
                .join("fmus")
                .join(&version)
                .join("cs")
                .join(platform)
                .join(TOOL)
                .join(VERSION)
                .join(model);
            model_dir(
                true,
                &py,
                &dir,
                fmu,
                model,
                inputs,
                &reference,
                &readme_ours(model, what),
            )?;
        }
    }

    // An FMU we did not write: the pythonfmu plant of the master's tests; its reference by fmpy, our result.
    run(Command::new(&py)
        .args(["-m", "pythonfmu", "build", "-f"])
        .arg(root().join("master/tests/fixtures/third_party_car.py"))
        .arg("-d")
        .arg(&work))?;
    let car = work.join("ThirdPartyCar.fmu");
    let pythonfmu = String::from_utf8(
        Command::new(&py)
            .args(["-c", "import pythonfmu; print(pythonfmu.__version__)"])
            .output()
            .map_err(|e| format!("{}: {e}", py.display()))?
            .stdout,
    )
    .map_err(|e| e.to_string())?
    .trim()
    .to_string();
    let fmpy_version = String::from_utf8(
        Command::new(&py)
            .args(["-c", "import fmpy; print(fmpy.__version__)"])
            .output()
            .map_err(|e| format!("{}: {e}", py.display()))?
            .stdout,
    )
    .map_err(|e| e.to_string())?
    .trim()
    .to_string();
    let car_in = select(
        &names,
        &rows,
        &[
            ("speed_ref", CAR_INPUTS[0]),
            ("em_torque_cmd", CAR_INPUTS[1]),
        ],
        |k, x| if k == 0 { x * 3.6 } else { x },
    )?;
    let car_dir = out
        .join("fmus/2.0/cs/linux64/pythonfmu")
        .join(&pythonfmu)
        .join("ThirdPartyCar");
    let car_ref = |input: &Path, out: &Path| {
        run(helper(&py)
            .arg("reference")
            .arg(&car)
            .arg(input)
            .arg(car_dir.join("ThirdPartyCar_ref.opt"))
            .arg(out)
            .arg(CAR_OUTPUTS.join(",")))
    };
    model_dir(
        false,
        &py,
        &car_dir,
        &car,
        "ThirdPartyCar",
        &car_in,
        &car_ref,
        &format!(
            "# ThirdPartyCar\n\nA quasi-static parallel HEV with its own names and units (km/h, kW), built with \
             pythonfmu {pythonfmu} from the hevsim master's test fixture (master/tests/fixtures/third_party_car.py). \
             Its inputs are those of HevPlant's cross-check (the speed in km/h). `ThirdPartyCar_ref.csv` is fmpy \
             {fmpy_version}'s `simulate_fmu` of it: this FMU is here as the reference hevsim's result (under \
             results/) is checked against.\n"
        ),
    )?;
    let res_dir = out
        .join("results/2.0/cs/linux64")
        .join(TOOL)
        .join(VERSION)
        .join("pythonfmu")
        .join(&pythonfmu)
        .join("ThirdPartyCar");
    std::fs::create_dir_all(&res_dir).map_err(io(&res_dir))?;
    let res = res_dir.join("ThirdPartyCar_out.csv");
    run_fmu(
        &py,
        &car,
        &car_dir.join("ThirdPartyCar_in.csv"),
        &CAR_OUTPUTS,
        &res,
    )?;
    let verdict = helper(&py)
        .arg("verdict")
        .arg(&res)
        .arg(car_dir.join("ThirdPartyCar_ref.csv"))
        .arg(car_dir.join("ThirdPartyCar_ref.opt"))
        .output()
        .map_err(|e| format!("{}: {e}", py.display()))?;
    let verdict = String::from_utf8_lossy(&verdict.stdout).trim().to_string();
    let passed = verdict == "passed";
    write(&res_dir.join(if passed { "passed" } else { "failed" }), "")?;
    write(
        &res_dir.join("ReadMe.md"),
        &format!(
            "# ThirdPartyCar, imported by hevsim {VERSION}\n\n`hevsim run-fmu ThirdPartyCar.fmu --in \
             ThirdPartyCar_in.csv --stop {STOP} --step {STEP} --outputs {} --out ThirdPartyCar_out.csv`: the FMU \
             alone through hevsim's FMI 2.0 importer, fixed step, each input applied at the start of the step. \
             Checked against fmpy's reference with fmpy's cross-check band: {verdict}.\n",
            CAR_OUTPUTS.join(",")
        ),
    )?;
    std::fs::remove_dir_all(&work).map_err(io(&work))?;
    if !passed {
        return Err(format!(
            "{}: our result of ThirdPartyCar does not match fmpy's reference: {verdict}",
            res_dir.display()
        ));
    }
    eprintln!("xtask cross-check: {}", out.display());
    Ok(())
}
