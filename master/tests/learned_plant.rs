//! Every learned file records the plant it learned on, and `hevsim evaluate` (and `simulate --qtable`) runs the
//! plant the file records unless told otherwise, saying so, and warns about every difference.

mod support;

use std::path::Path;

use serde_json::Value;
use support::*;

/// The first 300 s of UDDS, as a cycle file.
fn short_cycle(dir: &Path) -> std::path::PathBuf {
    let udds = hevsim_powertrain::DriveCycle::builtin("udds").unwrap();
    let mut text = String::from("time_s,speed_mps\n");
    for t in 0..=300 {
        text.push_str(&format!("{t},{}\n", udds.speed_at(t as f64)));
    }
    let p = dir.join("udds300.csv");
    std::fs::write(&p, text).unwrap();
    p
}

/// `hevsim evaluate` of `q` on `cycle` into `out` with `extra` flags: (summary.json, stderr).
fn evaluate(q: &Path, cycle: &Path, out: &Path, extra: &[&str]) -> (Value, String) {
    let mut a = vec![
        "evaluate",
        "--qtable",
        s(q),
        "--cycle",
        s(cycle),
        "--out",
        s(out),
    ];
    a.extend_from_slice(extra);
    let o = hevsim_ok(&a);
    (read_json(&out.join("summary.json")), stderr(&o))
}

fn mpg(v: &Value) -> f64 {
    v["mpg"].as_f64().unwrap()
}

#[test]
fn a_supervisor_file_is_evaluated_on_the_plant_it_learned() {
    let dir = tempfile::tempdir().unwrap();
    let cycle = short_cycle(dir.path());
    let train = dir.path().join("train");
    hevsim_ok(&[
        "train",
        "--strategy",
        "supervisor",
        "--warm-start",
        "ecms",
        "--iterations",
        "2",
        "--seeds",
        "1",
        "--cycle",
        s(&cycle),
        "--set",
        "plant.arbitration=follow",
        "--quiet",
        "--out",
        s(&train),
    ]);
    let q = train.join("qtable_seed1.json");
    let file = read_json(&q);
    let plant = &file["plant"];
    assert_eq!(plant["model_name"], "HevPlant", "{plant}");
    assert_eq!(
        plant["file"], "HevPlant.fmu",
        "a file name, not a path: {plant}"
    );
    assert!(plant["guid"].as_str().unwrap().starts_with('{'), "{plant}");
    assert_eq!(plant["parameters"]["arbitration"], "follow", "{plant}");
    let (h, rows) = read_csv(&train.join("learning_curve.csv"));
    let trained_mpg = *column(&h, &rows, "greedy_mpg").last().unwrap();

    // Without the flag: the evaluation runs under follow, says so, and is the training's own greedy evaluation.
    let (sm, err) = evaluate(&q, &cycle, &dir.path().join("default"), &[]);
    assert!(
        err.contains("plant settings from") && err.contains("arbitration=follow"),
        "{err}"
    );
    assert!(!err.contains("warning"), "nothing differs: {err}");
    assert_eq!(sm["plant_record"]["parameters"]["arbitration"], "follow");
    assert_eq!(sm["learned_plant"]["applied"], true);
    assert_eq!(sm["learned_plant"]["recorded"], *plant);
    assert_eq!(mpg(&sm), trained_mpg, "the plant it learned on");
    // The same as giving the setting by hand (and no warning then either).
    let (by_hand, err) = evaluate(
        &q,
        &cycle,
        &dir.path().join("by_hand"),
        &["--set", "plant.arbitration=follow"],
    );
    assert_eq!(mpg(&by_hand), mpg(&sm));
    assert!(!err.contains("warning"), "{err}");

    // With the opt-out: hold (the plant's default), with a warning naming the field and both values.
    let (off, err) = evaluate(
        &q,
        &cycle,
        &dir.path().join("off"),
        &["--ignore-file-plant"],
    );
    assert!(err.contains("--ignore-file-plant: not applying"), "{err}");
    assert!(
        err.contains("warning")
            && err.contains("plant.arbitration = follow")
            && err.contains("start value hold"),
        "{err}"
    );
    assert!(off["plant_record"]["parameters"]
        .as_object()
        .unwrap()
        .is_empty());
    assert_eq!(off["learned_plant"]["applied"], false);
    let (hold, _) = evaluate(
        &q,
        &cycle,
        &dir.path().join("hold"),
        &["--ignore-file-plant", "--set", "plant.arbitration=hold"],
    );
    assert_eq!(mpg(&off), mpg(&hold), "the opt-out runs under hold");

    // A --set that contradicts the record wins, with a warning naming both values.
    let (set, err) = evaluate(
        &q,
        &cycle,
        &dir.path().join("set"),
        &["--set", "plant.arbitration=hold"],
    );
    assert!(
        err.contains("plant.arbitration = follow") && err.contains("plant.arbitration = hold"),
        "{err}"
    );
    assert_eq!(mpg(&set), mpg(&hold));
    assert_eq!(
        set["learned_plant"]["differences"]
            .as_array()
            .unwrap()
            .len(),
        1
    );

    // Another plant FMU file: the identity difference is named.
    let other = dir.path().join("OtherPlant.fmu");
    std::fs::copy(plant_fmu(), &other).unwrap();
    let (_, err) = evaluate(
        &q,
        &cycle,
        &dir.path().join("other"),
        &["--plant", s(&other)],
    );
    assert!(
        err.contains("file = \"HevPlant.fmu\"") && err.contains("\"OtherPlant.fmu\""),
        "{err}"
    );

    // simulate --qtable applies the record too.
    let sim = dir.path().join("sim");
    let o = hevsim_ok(&[
        "simulate",
        "--strategy",
        "supervisor",
        "--qtable",
        s(&q),
        "--cycle",
        s(&cycle),
        "--out",
        s(&sim),
    ]);
    assert!(stderr(&o).contains("plant settings from"), "{}", stderr(&o));
    assert_eq!(mpg(&read_json(&sim.join("summary.json"))), mpg(&sm));

    // A file without the record (older files) still loads: the plant is unknown and runs as given.
    let mut old = file.clone();
    old.as_object_mut().unwrap().remove("plant");
    let old_q = dir.path().join("old.json");
    std::fs::write(&old_q, serde_json::to_string_pretty(&old).unwrap()).unwrap();
    let (old_sm, err) = evaluate(&old_q, &cycle, &dir.path().join("old"), &[]);
    assert!(err.contains("records no plant"), "{err}");
    assert_eq!(mpg(&old_sm), mpg(&hold));
    assert!(old_sm["learned_plant"]["recorded"].is_null());
}

#[test]
fn a_q_table_file_records_its_plant() {
    let dir = tempfile::tempdir().unwrap();
    let cycle = short_cycle(dir.path());
    let train = dir.path().join("train");
    hevsim_ok(&[
        "train",
        "--iterations",
        "1",
        "--seeds",
        "1",
        "--cycle",
        s(&cycle),
        "--set",
        "plant.mass=1700",
        "--quiet",
        "--out",
        s(&train),
    ]);
    let q = train.join("qtable_seed1.json");
    let file = read_json(&q);
    assert_eq!(file["format"], "hevsim-qtable");
    assert_eq!(file["plant"]["parameters"]["mass"], "1700", "{file}");
    let (sm, err) = evaluate(&q, &cycle, &dir.path().join("ev"), &[]);
    assert!(err.contains("mass=1700"), "{err}");
    assert_eq!(sm["plant_record"]["parameters"]["mass"], "1700");
    // Continuing the training on another plant setting would mix two plants: refused, naming both values.
    let e = hevsim_err(&[
        "train",
        "--iterations",
        "2",
        "--seeds",
        "1",
        "--cycle",
        s(&cycle),
        "--set",
        "plant.mass=1500",
        "--quiet",
        "--out",
        s(&train),
    ]);
    assert!(
        e.contains("mass") && e.contains("1700") && e.contains("1500"),
        "{e}"
    );
}
