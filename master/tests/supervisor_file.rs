//! A supervisor file (`hevsim train --strategy supervisor`) evaluated from the command line, as docs/controller.md
//! states: `hevsim evaluate --qtable FILE` reads the supervisor's format, runs it with learning off and applies the
//! settings the file records; a `--set` that contradicts the file is refused naming both values.

mod support;

use std::path::Path;

use support::*;

/// 60 s: accelerate, cruise, brake, stop.
fn write_cycle(path: &Path) {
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
    std::fs::write(path, csv).unwrap();
}

fn train(cycle: &Path, out: &Path, extra: &[&str]) -> std::path::PathBuf {
    let mut args = vec![
        "train",
        "--strategy",
        "supervisor",
        "--cycle",
        s(cycle),
        "--warm-start",
        "ecms",
        "--iterations",
        "3",
        "--seeds",
        "1",
        "--out",
        s(out),
        "--quiet",
        "--set",
        "plant.arbitration=follow",
    ];
    args.extend_from_slice(extra);
    hevsim_ok(&args);
    out.join("qtable_seed1.json")
}

fn evaluate(file: &Path, cycle: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "evaluate",
        "--qtable",
        s(file),
        "--cycle",
        s(cycle),
        "--out",
        s(out),
        "--set",
        "plant.arbitration=follow",
    ];
    args.extend_from_slice(extra);
    hevsim_ok(&args);
    read_json(&out.join("summary.json"))
}

#[test]
fn a_supervisor_file_is_evaluated_from_the_command_line_with_its_own_settings() {
    let dir = tempfile::tempdir().unwrap();
    let cycle = dir.path().join("short.csv");
    write_cycle(&cycle);
    let file = train(&cycle, &dir.path().join("train"), &[]);
    assert_eq!(read_json(&file)["format"], "hevsim-supervisor");
    let before = std::fs::read(&file).unwrap();

    let sm = evaluate(&file, &cycle, &dir.path().join("eval"), &[]);
    assert_eq!(sm["completed"], true, "{sm}");
    assert_eq!(sm["strategy"], "supervisor", "{sm}");
    assert_eq!(sm["run_kind"], "supervisor_evaluation", "{sm}");
    assert_eq!(sm["drive_quality"]["trace_followed"], true, "{sm}");
    assert!(sm["distance_m"].as_f64().unwrap() > 500.0, "{sm}");
    assert_eq!(
        std::fs::read(&file).unwrap(),
        before,
        "learning off: the file is not written"
    );
    // Learning off is deterministic: the same file gives the same run.
    let again = evaluate(&file, &cycle, &dir.path().join("eval2"), &[]);
    assert_eq!(again["fuel_g"], sm["fuel_g"]);
    assert_eq!(again["soc_final"], sm["soc_final"]);

    // The file's settings are applied: a file learned with another adaptive-ECMS gain evaluates with that gain
    // without being told (the same run as giving it explicitly), and runs differently from the default file.
    let other = train(
        &cycle,
        &dir.path().join("train_kp"),
        &["--set", "controller.aecms_kp=60"],
    );
    let own = evaluate(&other, &cycle, &dir.path().join("eval_kp"), &[]);
    let told = evaluate(
        &other,
        &cycle,
        &dir.path().join("eval_kp_told"),
        &["--set", "controller.aecms_kp=60"],
    );
    assert_eq!(own["soc_final"], told["soc_final"]);
    assert_eq!(own["fuel_g"], told["fuel_g"]);
    assert_ne!(
        own["soc_final"], sm["soc_final"],
        "the file's aecms_kp = 60 was not applied"
    );

    // A setting that contradicts the file is refused, naming the file, the setting and both values.
    let e = hevsim_err(&[
        "evaluate",
        "--qtable",
        s(&file),
        "--cycle",
        s(&cycle),
        "--out",
        s(&dir.path().join("bad")),
        "--set",
        "controller.aecms_kp=10",
    ]);
    assert!(
        e.contains("qtable_seed1.json")
            && e.contains("aecms_kp")
            && e.contains("10")
            && e.contains("20"),
        "{e}"
    );
}
