//! One learning run of HevPlant + HevController over UDDS, twice (the second run reads the Q-table file the first
//! wrote and replaces it), on the platform of this build: the same FMUs on linux64 and on win64 give the same fuel
//! and final SOC.
//!
//! The linux64 build records its results in `<FMU folder>/udds-episode.linux64.json`, with the CRC-32 of the two
//! linux64 binaries it ran. The win64 build (run under Wine by `cargo xtask test`, after `cargo test`) runs the
//! same episodes with the win64 DLLs of the same FMUs and compares with that record to 1e-6 relative (the platforms'
//! maths libraries may differ in the last bits); a missing record or one of other binaries fails it, naming the
//! command that writes it. The aarch64-linux build (under qemu-user, with the aarch64 binaries of the FMI 3.0 FMUs)
//! compares with the same record in the same way. The Q-table file lives in a folder whose name holds a space and a non-ASCII letter, given
//! to the controller as a path of the platform (`C:\...` on Windows).

use hevsim_conformance::*;
use hevsim_powertrain::cycle::DriveCycle;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// Relative tolerance between the platforms.
const REL_TOL: f64 = 1e-6;
const RUNS: usize = 2;

fn record_path() -> PathBuf {
    fmu_dir().join("udds-episode.linux64.json")
}

/// CRC-32 of each FMU's linux64 binary, as its archive records it.
fn linux64_binaries() -> Value {
    let mut out = serde_json::Map::new();
    for kind in [Kind::Plant, Kind::Controller] {
        let path = fmu_dir().join(format!("{}.fmu", kind.id()));
        let file = std::fs::File::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut zip =
            zip::ZipArchive::new(file).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let name = format!("binaries/linux64/{}.so", kind.id());
        let crc = zip
            .by_name(&name)
            .unwrap_or_else(|e| panic!("{}: {name}: {e}", path.display()))
            .crc32();
        out.insert(kind.id().to_string(), json!(crc));
    }
    Value::Object(out)
}

/// One run: plant and controller from instantiation to termination over the whole cycle.
fn run(cycle: &DriveCycle, qtable: &Path) -> Value {
    let p = Instance::new(plant(), false);
    let k = Instance::new(controller(), false);
    let path = qtable.to_str().expect("a UTF-8 path");
    assert_eq!(
        k.set_string(vr(Kind::Controller, "qtable_path"), path),
        fmi2OK,
        "{:?}",
        k.messages()
    );
    assert_eq!(
        k.set_string(vr(Kind::Controller, "warm_start"), "ecms"),
        fmi2OK,
        "{:?}",
        k.messages()
    );
    assert_eq!(
        k.set_string(vr(Kind::Controller, "learning"), "train"),
        fmi2OK
    );
    p.init();
    k.init();
    let seconds = cycle.duration() as usize;
    closed_loop(&p, &k, seconds, |t| (cycle.speed_at(t), cycle.slope_at(t)));
    let (s, fuel) = p.get_real(vr(Kind::Plant, "fuel_mass"));
    assert_eq!(s, fmi2OK);
    let (s, soc) = p.get_real(vr(Kind::Plant, "soc"));
    assert_eq!(s, fmi2OK);
    assert_eq!(k.terminate(), fmi2OK, "{:?}", k.messages());
    assert_eq!(p.terminate(), fmi2OK, "{:?}", p.messages());
    assert!(fuel.is_finite() && fuel > 0.0, "fuel {fuel} g over UDDS");
    assert!((0.0..=1.0).contains(&soc), "final SOC {soc}");
    let state = hevsim_control::persist::load(qtable)
        .unwrap_or_else(|e| panic!("the Q-table file the controller wrote: {e}"));
    json!({
        "fuel_g": fuel,
        "final_soc": soc,
        "r_tot": state.r_tot,
        "iteration": state.iteration,
        "updates": state.updates,
    })
}

fn episodes() -> Vec<Value> {
    let cycle = DriveCycle::builtin("udds").unwrap();
    let dir = tempfile::Builder::new()
        .prefix("hevsim q é-")
        .tempdir()
        .unwrap();
    let qtable = dir.path().join("q table.json");
    let mut out = Vec::new();
    let mut previous: Option<Vec<u8>> = None;
    for _ in 0..RUNS {
        out.push(run(&cycle, &qtable));
        let bytes = std::fs::read(&qtable).unwrap();
        if let Some(old) = &previous {
            assert_ne!(
                old,
                &bytes,
                "the second run did not replace {}",
                qtable.display()
            );
        }
        previous = Some(bytes);
    }
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        ["q table.json"],
        "only the Q-table file remains (no temporary file)"
    );
    out
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= REL_TOL * a.abs().max(b.abs())
}

#[test]
fn udds_runs_give_the_same_fuel_and_soc_on_every_platform() {
    let here = episodes();
    let platform = if cfg!(windows) {
        "win64"
    } else {
        "aarch64-linux"
    };
    if cfg!(windows) || cfg!(target_arch = "aarch64") {
        let path = record_path();
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
            panic!(
                "{}: {e}: the linux64 record is written by `cargo test --release -p hevsim-conformance --test \
                 udds_episode` on Linux with the same FMUs (`cargo xtask test` runs it first)",
                path.display()
            )
        });
        let record: Value =
            serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(
            record["linux64_binaries"],
            linux64_binaries(),
            "{} was written with other linux64 binaries than those in the FMUs now: run the linux64 test again",
            path.display()
        );
        let theirs = record["episodes"].as_array().expect("episodes");
        assert_eq!(theirs.len(), here.len());
        for (i, (w, l)) in here.iter().zip(theirs).enumerate() {
            for key in ["fuel_g", "final_soc", "r_tot"] {
                let (a, b) = (w[key].as_f64().unwrap(), l[key].as_f64().unwrap());
                // Whether the platforms agree to the bit is a measurement, shown with --nocapture.
                let same = if a.to_bits() == b.to_bits() {
                    "identical"
                } else {
                    "differ"
                };
                eprintln!(
                    "run {}: {key}: {platform} {a:?}, linux64 {b:?}: {same}",
                    i + 1
                );
                assert!(
                    close(a, b),
                    "run {}: {key}: {platform} {a} vs linux64 {b}",
                    i + 1
                );
            }
            for key in ["iteration", "updates"] {
                assert_eq!(w[key], l[key], "run {}: {key}", i + 1);
            }
        }
    } else {
        // The same FMUs give the same runs again in one process; the record is what the win64 run compares with.
        assert_eq!(
            here,
            episodes(),
            "two linux64 runs of the same episodes differ"
        );
        let record = json!({ "linux64_binaries": linux64_binaries(), "episodes": here });
        let path = record_path();
        let tmp = path.with_extension("json.tmp");
        std::fs::write(&tmp, serde_json::to_string_pretty(&record).unwrap())
            .and_then(|_| std::fs::rename(&tmp, &path))
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }
}
