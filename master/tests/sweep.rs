//! `hevsim sweep` with the local executor: a small grid end to end, resumption after a kill, bad input refused
//! before any work. (The Ray executor is tested against this one in tests/python/test_sweep_ray.py.)

mod support;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use support::*;

/// A 60 s cycle (accelerate, cruise, brake, stop): the shortest piece that exercises every part of a point.
fn write_cycle(dir: &Path) {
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
    std::fs::write(dir.join("short.csv"), csv).unwrap();
}

/// 2 settings x 2 seeds x 20 iterations.
const SWEEP: &str = r#"
[base]
warm_start = "ecms"
learning_config = "learning"
cycle = "short.csv"
iterations = 20
evaluate = ["short.csv"]

[axes]
"controller.epsilon" = [0.1, 0.3]
seed = [1, 2]
"#;

fn setup(text: &str, name: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    write_cycle(dir.path());
    let file = dir.path().join(name);
    std::fs::write(&file, text).unwrap();
    (dir, file)
}

/// results.csv without the time columns (wall and CPU time are the only values that differ between runs).
fn results_without_times(out: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| header[i] != "wall_s" && header[i] != "cpu_s")
        .collect();
    std::iter::once(header.join(","))
        .chain(lines.map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            keep.iter().map(|&i| c[i]).collect::<Vec<_>>().join(",")
        }))
        .collect()
}

fn point_dirs(out: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(out)
        .map(|d| d.map(|e| e.unwrap().path()).collect())
        .unwrap_or_default();
    v.retain(|p| p.file_name().unwrap().to_str().unwrap().starts_with('p') && p.is_dir());
    v.sort();
    v
}

/// The files of a point that must be the same bit for bit whoever ran it.
const POINT_FILES: [&str; 3] = [
    "train/learning_curve.csv",
    "evaluate_short/timeseries.csv",
    "train/training.json",
];

#[test]
fn a_grid_gives_one_folder_and_row_per_point() {
    let (dir, file) = setup(SWEEP, "s.toml");
    let out = dir.path().join("out");
    let o = hevsim_ok(&["sweep", s(&file), "--out", s(&out), "--quiet"]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("swept 4 points (4 run now, 0 finished before)"),
        "{stdout}"
    );
    let points = point_dirs(&out);
    assert_eq!(points.len(), 4);
    for p in &points {
        for f in POINT_FILES
            .iter()
            .chain(&["point.json", "evaluate_short/summary.json"])
        {
            assert!(p.join(f).is_file(), "{} lacks {f}", p.display());
        }
        let seed = read_json(&p.join("point.json"))["settings"]["seed"]
            .as_u64()
            .unwrap();
        assert!(p.join(format!("train/qtable_seed{seed}.json")).is_file());
    }
    let rows = results_without_times(&out);
    assert_eq!(rows.len(), 5, "{rows:?}");
    assert!(
        rows[0].starts_with("point,controller.epsilon,seed,strategy,"),
        "{}",
        rows[0]
    );
    assert!(rows[0].contains("short_balanced_mpg") && rows[0].contains("iterations_to_converge"));
    let full = std::fs::read_to_string(out.join("results.csv")).unwrap();
    for line in full.lines().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        let wall: f64 = c[c.len() - 2].parse().unwrap();
        assert!(wall > 0.0, "{line}");
        assert!(c[8].parse::<f64>().unwrap() > 0.0, "a balanced mpg: {line}");
    }
    assert!(!out.join(".partial").exists(), "nothing half-built is left");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains("## Best points") && report.contains("| 1 |"),
        "{report}"
    );
    for axis in ["controller_epsilon", "seed"] {
        let svg = out.join(format!("figures/economy_vs_{axis}.svg"));
        assert!(
            std::fs::read_to_string(&svg).unwrap().contains("<svg"),
            "{}",
            svg.display()
        );
        assert!(report.contains(&format!("figures/economy_vs_{axis}.svg")));
    }

    // The same sweep written as JSON has the same points.
    let json = r#"{"base": {"warm_start": "ecms", "learning_config": "learning", "cycle": "short.csv",
        "iterations": 20, "evaluate": ["short.csv"]},
        "axes": {"controller.epsilon": [0.1, 0.3], "seed": [1, 2]}}"#;
    let jfile = dir.path().join("s.json");
    std::fs::write(&jfile, json).unwrap();
    let again = hevsim_ok(&["sweep", s(&jfile), "--out", s(&out), "--quiet"]);
    let stdout = String::from_utf8_lossy(&again.stdout);
    assert!(
        stdout.contains("(0 run now, 4 finished before)"),
        "{stdout}"
    );
}

#[test]
fn an_interrupted_sweep_resumes_without_redoing_a_finished_point() {
    let (dir, file) = setup(SWEEP, "s.toml");
    let straight = dir.path().join("straight");
    hevsim_ok(&[
        "sweep",
        s(&file),
        "--out",
        s(&straight),
        "--quiet",
        "--jobs",
        "1",
    ]);

    // Killed once the first point is in DIR: every point folder in DIR is whole.
    let out = dir.path().join("resumed");
    let mut child = hevsim_cmd(&[
        "sweep",
        s(&file),
        "--out",
        s(&out),
        "--quiet",
        "--jobs",
        "1",
    ])
    .spawn()
    .unwrap();
    let t0 = Instant::now();
    while point_dirs(&out).is_empty() {
        assert!(t0.elapsed() < Duration::from_secs(60), "no point finished");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let before = point_dirs(&out);
    assert!(
        !before.is_empty() && before.len() < 4,
        "{before:?}: the kill came too late"
    );
    let mut kept = Vec::new();
    for p in &before {
        let marker = p.join("point.json");
        assert!(marker.is_file(), "{}: a partial point in DIR", p.display());
        kept.push((marker.clone(), std::fs::read(&marker).unwrap()));
    }
    assert!(!out.join("results.csv").exists());

    let o = hevsim_ok(&[
        "sweep",
        s(&file),
        "--out",
        s(&out),
        "--quiet",
        "--jobs",
        "1",
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    let redo = 4 - before.len();
    assert!(
        stdout.contains(&format!(
            "({redo} run now, {} finished before)",
            before.len()
        )),
        "{stdout}"
    );
    for (marker, bytes) in kept {
        assert_eq!(
            std::fs::read(&marker).unwrap(),
            bytes,
            "{}: redone",
            marker.display()
        );
    }
    assert_eq!(
        results_without_times(&out),
        results_without_times(&straight)
    );
    for p in point_dirs(&straight) {
        let name = p.file_name().unwrap();
        for f in POINT_FILES {
            assert_eq!(
                std::fs::read(p.join(f)).unwrap(),
                std::fs::read(out.join(name).join(f)).unwrap(),
                "{}/{f}",
                name.to_string_lossy()
            );
        }
    }
}

#[test]
fn bad_input_is_refused_before_any_work() {
    let cases: [(&str, &str, &[&str]); 5] = [
        (
            r#""plant.mas" = [1500.0, 1600.0]"#,
            "unknown parameter",
            &["mas", "mass"],
        ),
        (
            r#""controller.epsilon" = [0.1, 2.0]"#,
            "outside the declared range",
            &["controller.epsilon = 2.0", "[0, 1]"],
        ),
        (
            r#""controller.epsilon" = []"#,
            "no values",
            &["controller.epsilon", "no values"],
        ),
        (
            r#"warm_start = ["cold", "ecm"]"#,
            "unknown warm start",
            &["\"ecm\"", "ecms"],
        ),
        (r#"sed = [1, 2]"#, "unknown axis", &["\"sed\"", "seed"]),
    ];
    for (axis, what, needles) in cases {
        let text = format!("[base]\ncycle = \"short.csv\"\niterations = 20\n[axes]\n{axis}\n");
        let (dir, file) = setup(&text, "bad.toml");
        let out = dir.path().join("out");
        let e = hevsim_err(&["sweep", s(&file), "--out", s(&out), "--quiet"]);
        for n in needles {
            assert!(e.contains(n), "{what}: {n:?} not in {e}");
        }
        assert!(e.contains("bad.toml"), "{what}: the file is named: {e}");
        assert!(point_dirs(&out).is_empty(), "{what}: work was done");
    }

    // An unreachable Ray address (a closed port on loopback).
    let (dir, file) = setup(SWEEP, "s.toml");
    let out = dir.path().join("out");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let addr = format!("127.0.0.1:{port}");
    let e = hevsim_err(&["sweep", s(&file), "--out", s(&out), "--ray", &addr]);
    assert!(
        e.contains(&addr) && e.contains("no Ray cluster answers"),
        "{e}"
    );
    assert!(point_dirs(&out).is_empty());
}

#[test]
fn a_strategy_that_does_not_learn_is_only_evaluated() {
    let text = r#"
[base]
strategy = "aecms"
evaluate = ["short.csv"]
[axes]
"controller.aecms_soc_target" = [0.55, 0.6]
"#;
    let (dir, file) = setup(text, "a.toml");
    let out = dir.path().join("out");
    hevsim_ok(&["sweep", s(&file), "--out", s(&out), "--quiet"]);
    let points = point_dirs(&out);
    assert_eq!(points.len(), 2);
    for p in &points {
        assert!(!p.join("train").exists(), "{}: trained", p.display());
        let summary = read_json(&p.join("evaluate_short/summary.json"));
        assert_eq!(summary["strategy"], "aecms");
        assert!(summary["charge_balanced"].is_object());
        let point = read_json(&p.join("point.json"));
        assert!(point["iterations_to_converge"].is_null());
    }
    let rows = results_without_times(&out);
    assert_eq!(rows.len(), 3);
    assert!(rows[1].contains(",aecms,"), "{}", rows[1]);
}

#[test]
fn an_unknown_strategy_or_learning_configuration_or_a_missing_cycle_file_is_refused() {
    let cases: [(&str, &str, &[&str]); 5] = [
        (
            "[axes]\nstrategy = [\"qlearning\", \"qlerning\"]",
            "unknown strategy",
            &["\"qlerning\"", "qlearning", "supervisor"],
        ),
        (
            "[axes]\nlearning_config = [\"paper\", \"lerning\"]",
            "unknown learning configuration",
            &["\"lerning\"", "paper", "learning"],
        ),
        (
            "[axes]\ncycle = [\"short.csv\", \"nowhere.csv\"]",
            "missing training cycle",
            &["nowhere.csv", "no such file"],
        ),
        (
            "evaluate = [\"short.csv\", \"gone.csv\"]",
            "missing evaluation cycle",
            &["gone.csv", "no such file"],
        ),
        (
            "strategy = \"ecmss\"",
            "unknown strategy in the base",
            &["\"ecmss\"", "ecms"],
        ),
    ];
    for (section, what, needles) in cases {
        let base = "[base]\ncycle = \"short.csv\"\niterations = 20\n";
        let text = if section.starts_with("[axes]") {
            format!("{base}{section}\n")
        } else {
            format!("{base}{section}\n[axes]\nseed = [1, 2]\n")
        };
        let (dir, file) = setup(&text, "bad.toml");
        let out = dir.path().join("out");
        let e = hevsim_err(&["sweep", s(&file), "--out", s(&out), "--quiet"]);
        for n in needles {
            assert!(e.contains(n), "{what}: {n:?} not in {e}");
        }
        assert!(e.contains("bad.toml"), "{what}: the file is named: {e}");
        assert!(point_dirs(&out).is_empty(), "{what}: work was done");
    }
}
