//! What `hevsim train` runs, as docs/controller.md states it: on a mix of cycles, iteration i runs on cycle
//! (i − 1) mod n of the list and the learning curve's greedy evaluations on the first; for a configuration without
//! Table 2's greedy run, the master evaluates the table greedily after every iteration up to 100, then every 10
//! iterations and at the last. Short synthetic cycles keep it cheap.

mod support;

use std::path::Path;

use support::*;

/// A cycle of `steps` seconds that accelerates to `v_max` and brakes to a stop.
fn write_cycle(path: &Path, steps: usize, v_max: f64) {
    let mut csv = String::from("time_s,speed_mps\n");
    let half = steps / 2;
    for t in 0..=steps {
        let v = if t <= half {
            v_max * t as f64 / half as f64
        } else {
            v_max * (steps - t) as f64 / (steps - half) as f64
        };
        csv.push_str(&format!("{t},{v}\n"));
    }
    std::fs::write(path, csv).unwrap();
}

#[test]
fn a_mix_trains_on_the_cycles_in_turn_and_evaluates_on_the_first() {
    let dir = tempfile::tempdir().unwrap();
    // Three cycles of 40, 20 and 30 steps. The paper's reward is 1 − the equivalent fuel in kg per step, so a run's
    // return is a little under its number of steps: the returns tell the cycles apart.
    let (a, b, c) = (
        dir.path().join("a.csv"),
        dir.path().join("b.csv"),
        dir.path().join("c.csv"),
    );
    write_cycle(&a, 40, 12.0);
    write_cycle(&b, 20, 6.0);
    write_cycle(&c, 30, 9.0);
    let out = dir.path().join("mix");
    let cycles = format!("{},{},{}", s(&a), s(&b), s(&c));
    hevsim_ok(&[
        "train",
        "--cycle",
        &cycles,
        "--learning-config",
        "paper",
        "--warm-start",
        "cold",
        "--iterations",
        "7",
        "--seeds",
        "1",
        "--out",
        s(&out),
        "--quiet",
    ]);
    let (h, rows) = read_csv(&out.join("learning_curve.csv"));
    let ret = column(&h, &rows, "exploration_return");
    let iteration = column(&h, &rows, "iteration");
    assert_eq!(iteration, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]);
    // Iteration i on cycle (i − 1) mod 3: 40, 20, 30, 40, 20, 30, 40 steps, each reward a little under 1.
    for (i, r) in ret.iter().enumerate() {
        let steps = [40.0, 20.0, 30.0][i % 3];
        assert!(
            *r < steps && *r > steps - 1.0,
            "iteration {}: return {r} is not that of the {steps}-step cycle",
            i + 1
        );
    }
    // Greedy evaluations on the first cycle: its distance (12 m/s peak over 40 s: 240 m).
    for d in column(&h, &rows, "greedy_distance_m") {
        assert!(
            (d - 240.0).abs() < 10.0,
            "greedy distance {d} m is not the first cycle's"
        );
    }
}

/// The greedy evaluations the master adds for `iterations` iterations: every iteration up to 100, then every 10th,
/// and the last.
fn scheduled_evaluations(iterations: u64) -> u64 {
    (1..=iterations)
        .filter(|&i| i <= 100 || i % 10 == 0 || i == iterations)
        .count() as u64
}

#[test]
fn the_master_evaluates_greedily_up_to_100_then_every_10_and_at_the_last() {
    assert_eq!(scheduled_evaluations(125), 100 + 2 + 1);
    let dir = tempfile::tempdir().unwrap();
    let cycle = dir.path().join("short.csv");
    write_cycle(&cycle, 12, 5.0);
    for iterations in [125u64, 130] {
        let out = dir.path().join(format!("t{iterations}"));
        hevsim_ok(&[
            "train",
            "--cycle",
            s(&cycle),
            "--learning-config",
            "learning",
            "--warm-start",
            "cold",
            "--iterations",
            &iterations.to_string(),
            "--seeds",
            "1",
            "--out",
            s(&out),
            "--quiet",
        ]);
        let summary = read_json(&out.join("summary.json"));
        // Every episode is a training run or a greedy evaluation: `learning` has no greedy run of its own.
        assert_eq!(
            summary["episodes"].as_u64().unwrap(),
            iterations + scheduled_evaluations(iterations),
            "{iterations} iterations: {summary}"
        );
        // Every row has a greedy result, carried forward between evaluations.
        let (h, rows) = read_csv(&out.join("learning_curve.csv"));
        assert_eq!(rows.len() as u64, iterations);
        assert!(column(&h, &rows, "greedy_distance_m")
            .iter()
            .all(|d| *d > 20.0));
    }
}
