//! The README's own-plant system file, `examples/own_plant/system.json`, parsed and run with a plant of another
//! tool (the pythonfmu car of tests/fixtures, whose names, km/h and kW the file maps): the file the README shows is
//! the file this test runs, so the two cannot drift apart.

mod support;

use std::path::{Path, PathBuf};

use support::*;

fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/own_plant/system.json")
}

#[test]
fn the_readme_shows_the_example_file_verbatim() {
    let file = std::fs::read_to_string(example()).unwrap();
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md"))
            .unwrap();
    assert!(
        readme.contains(&format!("```json\n{file}```")),
        "README.md must show examples/own_plant/system.json verbatim in a json block"
    );
}

/// The example's folder: the file, the third-party car as `car.fmu` beside it, and a 60 s cycle.
fn setup() -> (tempfile::TempDir, PathBuf, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(example(), dir.path().join("system.json")).unwrap();
    std::fs::copy(third_party_car(), dir.path().join("car.fmu")).unwrap();
    let mut csv = String::from("time_s,speed_mps\n");
    for t in 0..=60 {
        let v = match t {
            0..15 => t as f64,
            15..40 => 15.0,
            40..55 => 15.0 - (t - 40) as f64,
            _ => 0.0,
        };
        csv.push_str(&format!("{t},{v}\n"));
    }
    let cycle = dir.path().join("short.csv");
    std::fs::write(&cycle, csv).unwrap();
    let system = dir.path().join("system.json");
    (dir, system, cycle)
}

fn run(system: &Path, cycle: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "simulate",
        "--system",
        s(system),
        "--cycle",
        s(cycle),
        "--strategy",
        "ecms",
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    hevsim_ok(&args);
    read_json(&out.join("summary.json"))
}

#[test]
fn the_own_plant_example_runs_with_its_mapping_and_parameters() {
    let (dir, system, cycle) = setup();
    let out = dir.path().join("run");
    let sm = run(&system, &cycle, &out, &[]);
    assert_eq!(sm["completed"], true, "{sm}");
    assert_eq!(sm["steps"], 60, "{sm}");
    assert_eq!(sm["drive_quality"]["trace_followed"], true, "{sm}");
    // The plant and controller named in the file, relative to it.
    assert!(sm["plant"].as_str().unwrap().ends_with("car.fmu"), "{sm}");
    // km/h came back as m/s (the units say so), kW as W (the factor): the 15 m/s cruise, battery power in watts.
    let (h, rows) = read_csv(&out.join("timeseries.csv"));
    assert!(!h.contains(&"engine_speed".to_string()), "{h:?}");
    let v = column(&h, &rows, "vehicle_speed");
    let vmax = v.iter().copied().fold(0.0, f64::max);
    assert!((vmax - 15.0).abs() < 1.0, "max vehicle_speed {vmax} m/s");
    let p = column(&h, &rows, "battery_power");
    let pmax = p.iter().map(|x| x.abs()).fold(0.0, f64::max);
    assert!(pmax > 1000.0, "max |battery_power| {pmax} W");

    // plant_parameters and controller_parameters are set: overriding them with the file's own values changes
    // nothing, another mass changes the run.
    let same = run(
        &system,
        &cycle,
        &dir.path().join("same"),
        &[
            "--set",
            "plant.mass_kg=1500",
            "--set",
            "controller.s_dis=2.5",
        ],
    );
    assert_eq!(same["fuel_g"], sm["fuel_g"]);
    assert_eq!(same["soc_final"], sm["soc_final"]);
    let heavy = run(
        &system,
        &cycle,
        &dir.path().join("heavy"),
        &["--set", "plant.mass_kg=2500"],
    );
    assert_ne!(heavy["fuel_g"], sm["fuel_g"], "mass_kg was not set");
    // The controller parameters reach the controller: the same file with s_dis out of its declared range is
    // refused, naming the parameter and the value.
    let text = std::fs::read_to_string(&system).unwrap();
    assert!(text.contains(r#""s_dis": 2.5"#));
    let bad = dir.path().join("bad_system.json");
    std::fs::write(&bad, text.replace(r#""s_dis": 2.5"#, r#""s_dis": -7"#)).unwrap();
    let e = hevsim_err(&[
        "simulate",
        "--system",
        s(&bad),
        "--cycle",
        s(&cycle),
        "--out",
        s(&dir.path().join("bad")),
    ]);
    assert!(e.contains("s_dis") && e.contains("-7"), "{e}");
}
