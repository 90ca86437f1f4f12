//! Bad input to the commands: each error names the file, variable, row or value at fault.

#[path = "../../fmi-import/tests/common/mod.rs"]
mod common;
mod support;

use std::path::Path;

use support::*;

fn simulate_err(dir: &Path, extra: &[&str]) -> String {
    let out = dir.join("out");
    let mut a = vec!["simulate", "--out", s(&out)];
    a.extend_from_slice(extra);
    hevsim_err(&a)
}

#[test]
fn fmu_that_is_not_a_zip() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("Broken.fmu");
    std::fs::write(&bad, b"this is not a zip archive").unwrap();
    let e = simulate_err(dir.path(), &["--plant", s(&bad)]);
    assert!(e.contains("Broken.fmu") && e.contains("not a zip"), "{e}");
}

#[test]
fn fmu_without_model_description() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("NoMd.fmu");
    rewrite_fmu(&plant_fmu(), &bad, |n, d| {
        (n != "modelDescription.xml").then_some(d)
    });
    let e = simulate_err(dir.path(), &["--plant", s(&bad)]);
    assert!(
        e.contains("NoMd.fmu") && e.contains("no modelDescription.xml"),
        "{e}"
    );
}

#[test]
fn fmu_without_linux64_binary() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("NoBin.fmu");
    rewrite_fmu(&controller_fmu(), &bad, |n, d| {
        (!n.starts_with("binaries/")).then_some(d)
    });
    let e = simulate_err(dir.path(), &["--controller", s(&bad)]);
    assert!(
        e.contains("NoBin.fmu") && e.contains("binaries/linux64/HevController.so is missing"),
        "{e}"
    );
}

#[test]
fn fmu_with_guid_mismatch() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("WrongGuid.fmu");
    rewrite_fmu(&plant_fmu(), &bad, |n, d| {
        if n != "modelDescription.xml" {
            return Some(d);
        }
        let xml = String::from_utf8(d).unwrap();
        let i = xml.find("guid=\"{").unwrap() + 7;
        Some(format!("{}00000000{}", &xml[..i], &xml[i + 8..]).into_bytes())
    });
    let e = simulate_err(dir.path(), &["--plant", s(&bad)]);
    assert!(
        e.contains("WrongGuid.fmu") && e.contains("fmi2Instantiate"),
        "{e}"
    );
    assert!(
        e.contains("00000000") && e.contains("does not match"),
        "quotes the FMU's reason: {e}"
    );
}

#[test]
fn fmu_with_missing_symbols() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("NoDoStep.fmu");
    // A library that exports every FMI 2.0 function but fmi2DoStep, in place of HevPlant.so.
    let so = std::fs::read(common::compile_gain(&["OMIT_DOSTEP"])).unwrap();
    rewrite_fmu(&plant_fmu(), &bad, |n, d| {
        Some(if n == "binaries/linux64/HevPlant.so" {
            so.clone()
        } else {
            d
        })
    });
    let e = simulate_err(dir.path(), &["--plant", s(&bad)]);
    assert!(
        e.contains("NoDoStep.fmu") && e.contains("fmi2DoStep"),
        "{e}"
    );
}

#[test]
fn missing_default_fmus_say_how_to_build_them() {
    let dir = tempfile::tempdir().unwrap();
    let o = hevsim_cmd(&["simulate", "--out", s(&dir.path().join("o"))])
        .env("HEVSIM_FMU_DIR", dir.path().join("nothing-here"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("nothing-here/HevPlant.fmu") && e.contains("cargo xtask fmus"),
        "{e}"
    );
}

#[test]
fn mapping_to_an_unknown_variable_lists_close_matches() {
    let dir = tempfile::tempdir().unwrap();
    let e = simulate_err(dir.path(), &["--map", "vehicle_speed=vehicle_sped"]);
    assert!(
        e.contains("\"vehicle_sped\"")
            && e.contains("did you mean \"vehicle_speed\"")
            && e.contains("HevPlant"),
        "{e}"
    );
    let e = simulate_err(dir.path(), &["--map", "fuel_rat=fuel_rate"]);
    assert!(
        e.contains("\"fuel_rat\" is not one of our signal or parameter names")
            && e.contains("\"fuel_rate\""),
        "{e}"
    );
    let e = simulate_err(dir.path(), &["--map", "soc="]);
    assert!(e.contains("soc is required"), "{e}");
    let e = simulate_err(dir.path(), &["--map", "speed_ref=speed_ref*x"]);
    assert!(e.contains("\"x\" is not a number"), "{e}");
    // An output where an input is expected.
    let e = simulate_err(dir.path(), &["--map", "em_torque_cmd=em_torque"]);
    assert!(
        e.contains("\"em_torque\" has causality output, expected input"),
        "{e}"
    );
}

fn cycle_err(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    simulate_err(dir, &["--cycle", s(&p)])
}

#[test]
fn bad_cycles_name_the_file_and_row() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let e = cycle_err(d, "back.csv", "time_s,speed_mps\n0,0\n1,1\n1,2\n");
    assert!(
        e.contains("back.csv") && e.contains("line 4") && e.contains("does not increase"),
        "{e}"
    );
    let e = cycle_err(d, "nan.csv", "time_s,speed_mps\n0,0\n1,NaN\n");
    assert!(
        e.contains("nan.csv") && e.contains("line 3") && e.contains("\"NaN\""),
        "{e}"
    );
    let e = cycle_err(d, "neg.csv", "time_s,speed_mps\n0,0\n1,-2.5\n");
    assert!(
        e.contains("neg.csv") && e.contains("line 3") && e.contains("-2.5"),
        "{e}"
    );
    let e = cycle_err(d, "empty.csv", "time_s,speed_mps\n");
    assert!(e.contains("empty.csv") && e.contains("no rows"), "{e}");
    let e = cycle_err(d, "header.csv", "t,v\n0,0\n1,1\n");
    assert!(e.contains("header.csv") && e.contains("line 1"), "{e}");
    let e = simulate_err(d, &["--cycle", "ftp75"]);
    assert!(e.contains("\"ftp75\"") && e.contains("udds, hwfet"), "{e}");
}

#[test]
fn fmu_returning_error_mid_run() {
    // A scale that overflows makes our own plant refuse its input with fmi2Error.
    let dir = tempfile::tempdir().unwrap();
    let e = simulate_err(
        dir.path(),
        &[
            "--cycle",
            "hwfet",
            "--map",
            "em_torque_cmd=em_torque_cmd*1e308",
        ],
    );
    assert!(
        e.contains("HevPlant") && e.contains("returned fmi2Error") && e.contains("t = 0 s"),
        "{e}"
    );
    assert!(
        e.contains("em_torque_cmd: value inf is not finite"),
        "quotes the FMU: {e}"
    );
    let sm = read_json(&dir.path().join("out/summary.json"));
    assert_eq!(sm["completed"], false);
    assert_eq!(sm["steps"], 0);
}

#[test]
fn fmu_returning_discard_mid_run() {
    let car = third_party_car();
    let dir = tempfile::tempdir().unwrap();
    let mut a = vec!["--plant", s(&car), "--set", "plant.refuse_at=7"];
    a.extend_from_slice(CAR_MAP);
    let e = simulate_err(dir.path(), &a);
    assert!(
        e.contains("ThirdPartyCar") && e.contains("fmi2Discard") && e.contains("t = 7 s"),
        "{e}"
    );
    let (h, rows) = read_csv(&dir.path().join("out/timeseries.csv"));
    assert_eq!(column(&h, &rows, "time").len(), 8, "rows t = 0..7 are kept");
}

#[test]
fn training_stops_on_a_failing_plant_without_saving_a_partial_episode() {
    let car = third_party_car();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t");
    let mut a = vec![
        "train",
        "--plant",
        s(&car),
        "--iterations",
        "3",
        "--seeds",
        "1",
        "--quiet",
        "--out",
        s(&out),
    ];
    a.extend_from_slice(CAR_MAP);
    a.extend_from_slice(&["--set", "plant.fail_at=100"]);
    let e = hevsim_err(&a);
    assert!(
        e.contains("seed 1") && e.contains("t = 100 s") && e.contains("ThirdPartyCar"),
        "{e}"
    );
    assert!(
        !out.join("qtable_seed1.json").exists(),
        "no iteration completed, nothing committed"
    );
    let (_, rows) = read_csv(&out.join("learning_curve.csv"));
    assert!(rows.is_empty());
}

#[test]
fn strategies_come_from_the_controller_registry() {
    let dir = tempfile::tempdir().unwrap();
    // a file given to a strategy that does not learn names the ones that do
    let q = dir.path().join("q.json");
    std::fs::write(&q, "{}").unwrap();
    let e = simulate_err(dir.path(), &["--strategy", "ecms", "--qtable", s(&q)]);
    assert!(
        e.contains("--qtable is for a strategy that learns (qlearning, supervisor), not ecms"),
        "{e}"
    );
    // an unknown strategy lists every registered one
    let e = simulate_err(dir.path(), &["--strategy", "dqn"]);
    for name in ["qlearning", "ecms", "aecms", "pecms", "supervisor"] {
        assert!(e.contains(name), "{name}: {e}");
    }
    let e = hevsim_err(&[
        "train",
        "--strategy",
        "ecms",
        "--out",
        s(&dir.path().join("t")),
    ]);
    assert!(e.contains("qlearning, supervisor"), "{e}");
}
