//! `hevsim reproduce --quick`: what must hold whatever the physics. Every table and figure is written and not
//! empty; the learning curves have one row per iteration and seed; iteration 1 of the ECMS warm start acts exactly as
//! ECMS on the action set does on the same cycle; the same seeds give the same numbers twice and different seeds
//! differ in their exploration. The paper's scientific claims are measured in the report, not asserted here.

mod support;

use std::path::Path;

use hevsim::commands::{run_once, RunRequest};
use hevsim::system::{ControllerSetup, LoadedSystem, SystemSpec};
use hevsim_control::{Ecms, QConfig};
use hevsim_powertrain::maps::Maps;
use hevsim_powertrain::params::PlantParams;
use hevsim_powertrain::powertrain::Powertrain;
use hevsim_report::read_csv;
use support::*;

/// What `--quick` means: 200 iterations, 2 seeds.
const ITERATIONS: usize = 200;

fn reproduce(out: &Path) {
    hevsim_ok(&[
        "reproduce",
        "--quick",
        "--dp-soc-points",
        "401",
        "--out",
        out.to_str().unwrap(),
    ]);
}

/// summary.json without the timings, which differ between runs.
fn numbers(out: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("seconds");
    for d in v["dp"].as_array_mut().unwrap() {
        d.as_object_mut().unwrap().remove("solve_seconds");
    }
    v
}

#[test]
fn quick_reproduce_writes_everything_and_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    reproduce(&a);

    // Every table of the report, and every figure it links, exists and is not empty.
    let report = std::fs::read_to_string(a.join("report.md")).unwrap();
    for heading in [
        "## Fuel economy during learning (paper Table 3)",
        "### Configuration `paper`",
        "### Configuration `learning`",
        "## ECMS against the trained controller (paper Table 4)",
        "## Against the optimum: DP, adaptive ECMS, ECMS and Q-learning",
        "## What the learning does: diagnosis",
        "## Reading",
        "## Figures",
    ] {
        let at = report
            .find(heading)
            .unwrap_or_else(|| panic!("report.md lacks {heading:?}"));
        assert!(
            report[at + heading.len()..].trim_start().len() > 50,
            "{heading} is empty"
        );
    }
    let figures: Vec<&str> = report
        .lines()
        .filter_map(|l| l.split("](").nth(1)?.strip_suffix(')'))
        .collect();
    assert!(figures.len() >= 60, "only {} figures linked", figures.len());
    for f in &figures {
        let text = std::fs::read_to_string(a.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(
            text.starts_with("<svg") && text.len() > 2000,
            "{f} is empty"
        );
    }
    for kind in [
        "learning_paper_mpg",
        "q_paper_ecms_init",
        "policy_learning_cold_final",
        "ops_engine_paper_cold_init",
        "ts_udds_ECMS",
    ] {
        assert!(figures.iter().any(|f| f.contains(kind)), "no {kind} figure");
    }

    // One learning-curve row per iteration and seed.
    let s = numbers(&a);
    assert_eq!(s["iterations"], ITERATIONS);
    let seeds = s["seeds"].as_array().unwrap().len();
    assert_eq!(seeds, 2);
    for config in ["paper", "learning"] {
        for ws in ["cold", "heuristic", "ecms"] {
            let curve = a
                .join("train")
                .join(config)
                .join(ws)
                .join("learning_curve.csv");
            let rows: Vec<String> = std::fs::read_to_string(&curve)
                .unwrap()
                .lines()
                .skip(1)
                .map(str::to_owned)
                .collect();
            assert_eq!(rows.len(), ITERATIONS * seeds, "{}", curve.display());
            for seed in 1..=seeds {
                let its: Vec<usize> = rows
                    .iter()
                    .filter(|r| r.split(',').nth(1) == Some(&seed.to_string()))
                    .map(|r| r.split(',').next().unwrap().parse().unwrap())
                    .collect();
                assert_eq!(
                    its,
                    (1..=ITERATIONS).collect::<Vec<_>>(),
                    "{} seed {seed}",
                    curve.display()
                );
            }
        }
    }

    // Different seeds differ in their exploration (the paper configuration, cold start, iterations 2..).
    let curve = std::fs::read_to_string(a.join("train/paper/cold/learning_curve.csv")).unwrap();
    let ret = |seed: &str| -> Vec<String> {
        curve
            .lines()
            .skip(1)
            .filter(|l| l.split(',').nth(1) == Some(seed))
            .map(|l| l.split(',').nth(2).unwrap().to_owned())
            .collect()
    };
    let (r1, r2) = (ret("1"), ret("2"));
    assert_eq!(r1.len(), ITERATIONS);
    assert_ne!(r1, r2, "seeds 1 and 2 explored identically");

    // The same seeds give the same numbers twice.
    reproduce(&b);
    assert_eq!(
        numbers(&a),
        numbers(&b),
        "two runs with the same seeds differ"
    );
}

/// Iteration 1 of the ECMS warm start is driven by ECMS restricted to the 20 actions: replaying the same
/// observations through `hevsim_control::Ecms` on the same action set gives the same command at every step.
#[test]
fn ecms_warm_start_iteration_one_acts_as_ecms_on_the_action_set() {
    let dir = tempfile::tempdir().unwrap();
    let q = dir.path().join("q.json");
    let out = dir.path().join("run");
    // learning = train with a new file: the run is iteration 1 of the ECMS warm start.
    let sys = LoadedSystem::load(&SystemSpec {
        plant: plant_fmu(),
        controller: controller_fmu(),
        ..SystemSpec::default()
    })
    .unwrap();
    let setup = ControllerSetup {
        strategy: "qlearning".into(),
        warm_start: "ecms".into(),
        learning: "train".into(),
        seed: 1,
        qtable_path: q.display().to_string(),
    };
    let summary = run_once(
        &sys,
        &RunRequest {
            cycle: "udds",
            setup,
            qtable: Some(&q),
            out: &out,
            learned_plant: None,
        },
    )
    .unwrap();
    assert_eq!(summary.run_kind, "ecms_warm_start");
    let ts = read_csv(&out.join("timeseries.csv")).unwrap();
    let (v, t, soc, cmd) = (
        ts.get("vehicle_speed"),
        ts.get("torque_demand"),
        ts.get("soc"),
        ts.get("em_torque_cmd"),
    );
    let config = QConfig::paper();
    let model = Powertrain::new(PlantParams::default(), Maps::embedded_arc());
    let mut ecms = Ecms::new(config.actions_nm.clone(), config.reward.clone());
    ecms.reset(&model);
    // Row k holds the plant's outputs at t_k and the command the controller chose from them for [t_k, t_k+1].
    for k in 0..cmd.len() - 1 {
        let expected = ecms.choose_torque(&model, v[k], t[k], soc[k]);
        assert_eq!(
            cmd[k], expected,
            "step {k}: warm start {} vs ECMS {expected}",
            cmd[k]
        );
    }
}
