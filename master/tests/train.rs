//! `hevsim train`: the learning loop through the controller FMU, parallel seeds, resume, and resume after SIGKILL.

mod support;

use std::path::Path;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use support::*;

fn train(out: &Path, extra: &[&str]) {
    let mut args = vec!["train", "--out", s(out), "--quiet"];
    args.extend_from_slice(extra);
    hevsim_ok(&args);
}

/// (seed, iteration) of every learning-curve row, in file order.
fn keys(out: &Path) -> Vec<(u64, u64)> {
    let (h, rows) = read_csv(&out.join("learning_curve.csv"));
    let it = column(&h, &rows, "iteration");
    let seed = column(&h, &rows, "seed");
    seed.iter()
        .zip(&it)
        .map(|(s, i)| (*s as u64, *i as u64))
        .collect()
}

fn assert_same_files(a: &Path, b: &Path, files: &[&str]) {
    for f in files {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(
            x == y,
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

#[test]
fn three_iterations_two_seeds() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t");
    train(&out, &["--iterations", "3", "--seeds", "2"]);
    let (h, rows) = read_csv(&out.join("learning_curve.csv"));
    for c in [
        "iteration",
        "seed",
        "exploration_return",
        "accepted",
        "greedy_return",
        "greedy_mpg",
        "greedy_fuel_g",
        "greedy_soc_final",
        "updates",
    ] {
        assert!(h.iter().any(|x| x == c), "column {c} missing: {h:?}");
    }
    assert_eq!(
        keys(&out),
        vec![(1, 1), (1, 2), (1, 3), (2, 1), (2, 2), (2, 3)]
    );
    // Iteration 1 of a cold start: R_tot = 0, so the exploration (return ~ +1 per step) is accepted and a greedy run
    // sets R_tot and the greedy figures.
    let accepted = column(&h, &rows, "accepted");
    let mpg = column(&h, &rows, "greedy_mpg");
    assert_eq!(accepted[0], 1.0);
    assert!(mpg.iter().all(|m| m.is_finite() && *m > 0.0), "{mpg:?}");
    for seed in [1, 2] {
        let q = out.join(format!("qtable_seed{seed}.json"));
        let st = hevsim_control::persist::load(&q).unwrap();
        assert_eq!((st.iteration, st.seed), (3, seed));
    }
    assert!(
        !out.join(".inprogress").exists(),
        "working files are removed at the end"
    );
    let sm = read_json(&out.join("summary.json"));
    assert_eq!(sm["seeds"].as_array().unwrap().len(), 2);
}

#[test]
fn resume_continues_bit_identically() {
    let dir = tempfile::tempdir().unwrap();
    let (straight, resumed) = (dir.path().join("straight"), dir.path().join("resumed"));
    train(&straight, &["--iterations", "4", "--seeds", "2"]);
    train(&resumed, &["--iterations", "2", "--seeds", "2"]);
    assert_eq!(keys(&resumed).len(), 4);
    train(&resumed, &["--iterations", "4", "--seeds", "2"]);
    let k = keys(&resumed);
    assert_eq!(
        k,
        vec![
            (1, 1),
            (1, 2),
            (1, 3),
            (1, 4),
            (2, 1),
            (2, 2),
            (2, 3),
            (2, 4)
        ],
        "rows 1..4 once each"
    );
    assert_same_files(
        &straight,
        &resumed,
        &[
            "learning_curve.csv",
            "qtable_seed1.json",
            "qtable_seed2.json",
        ],
    );
    // Asking for fewer iterations than done changes nothing.
    train(&resumed, &["--iterations", "3", "--seeds", "2"]);
    assert_same_files(
        &straight,
        &resumed,
        &["learning_curve.csv", "qtable_seed1.json"],
    );
    // A resume with other settings is refused.
    let e = hevsim_err(&[
        "train",
        "--out",
        s(&resumed),
        "--iterations",
        "5",
        "--seeds",
        "2",
        "--warm-start",
        "heuristic",
    ]);
    assert!(
        e.contains("--warm-start cold") && e.contains("heuristic"),
        "{e}"
    );
    let e = hevsim_err(&[
        "train",
        "--out",
        s(&resumed),
        "--iterations",
        "5",
        "--seeds",
        "2",
        "--cycle",
        "hwfet",
    ]);
    assert!(e.contains("\"udds\"") && e.contains("\"hwfet\""), "{e}");
}

#[test]
fn ecms_warm_start_first_iteration() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("e");
    train(
        &out,
        &["--iterations", "2", "--seeds", "1", "--warm-start", "ecms"],
    );
    let (h, rows) = read_csv(&out.join("learning_curve.csv"));
    assert_eq!(rows.len(), 2);
    assert_eq!(
        column(&h, &rows, "accepted")[0],
        1.0,
        "the ECMS episode updates Q from zeros"
    );
    assert!(column(&h, &rows, "updates")[0] >= 1.0);
    let st = hevsim_control::persist::load(&out.join("qtable_seed1.json")).unwrap();
    assert!(st.q.values().iter().any(|&v| v != 0.0));
}

/// A small deterministic "random" sequence (no rand crate): delays differ between test runs, and are printed.
fn delays(n: usize) -> Vec<u64> {
    let mut x = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
        | 1;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            60 + x % 240
        })
        .collect()
}

#[test]
fn sigkill_and_resume_equals_an_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let (straight, killed) = (dir.path().join("straight"), dir.path().join("killed"));
    let args = ["--iterations", "500", "--seeds", "1"];
    train(&straight, &args);
    let ds = delays(6);
    eprintln!("kill delays [ms]: {ds:?}");
    let mut interrupted = 0;
    for d in ds {
        let mut child = hevsim_cmd(&[
            "train",
            "--out",
            s(&killed),
            "--quiet",
            args[0],
            args[1],
            args[2],
            args[3],
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
        let t = Instant::now();
        while t.elapsed() < Duration::from_millis(d) {
            if child.try_wait().unwrap().is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        if child.try_wait().unwrap().is_none() {
            child.kill().unwrap(); // SIGKILL
            interrupted += 1;
        }
        child.wait().unwrap();
        // Whatever the moment of the kill, the committed table loads and the curve is at or ahead of it.
        let q = killed.join("qtable_seed1.json");
        if q.exists() {
            let st = hevsim_control::persist::load(&q)
                .unwrap_or_else(|e| panic!("after a kill at {d} ms: {e}"));
            let rows = keys(&killed);
            assert!(
                rows.len() as u64 >= st.iteration,
                "after a kill at {d} ms: {} rows, table at iteration {}",
                rows.len(),
                st.iteration
            );
        }
    }
    eprintln!("{interrupted} runs were killed before they finished");
    assert!(
        interrupted >= 3,
        "only {interrupted} of the runs were killed mid-training"
    );
    train(&killed, &args);
    let k = keys(&killed);
    assert_eq!(k, (1..=500).map(|i| (1, i)).collect::<Vec<_>>());
    assert_same_files(
        &straight,
        &killed,
        &["learning_curve.csv", "qtable_seed1.json"],
    );
}

#[test]
fn one_training_per_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("busy");
    let mut first = hevsim_cmd(&[
        "train",
        "--out",
        s(&out),
        "--quiet",
        "--iterations",
        "5000",
        "--seeds",
        "1",
    ])
    .stdout(std::process::Stdio::null())
    .stderr(std::process::Stdio::null())
    .spawn()
    .unwrap();
    let t = Instant::now();
    while !out.join(".inprogress").exists() && t.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let e = hevsim_err(&[
        "train",
        "--out",
        s(&out),
        "--quiet",
        "--iterations",
        "5000",
        "--seeds",
        "1",
    ]);
    first.kill().unwrap();
    first.wait().unwrap();
    assert!(e.contains("another hevsim train is running"), "{e}");
}
