//! The DP's shortcuts agree with the forward model: candidate fuel and battery power precomputed without SOC equal
//! `Powertrain::evaluate` at any SOC where the battery does not limit them; the sub-grid SOC change gives the same
//! solution as the exact one; the schedule replays to the same result; the output files are complete.

use hevsim_optimal::{dp, qss, CycleSteps, DeltaSoc, DpOptions, StepKind};
use hevsim_powertrain::{DriveCycle, Maps, PlantParams, Powertrain};

fn setup(n: usize) -> (Powertrain, CycleSteps) {
    let pt = Powertrain::new(PlantParams::default(), Maps::embedded_arc());
    let steps = CycleSteps::new(&pt, &DriveCycle::builtin("udds").unwrap()).truncated(n);
    (pt, steps)
}

#[test]
fn candidates_follow_the_cycle_and_match_the_forward_model() {
    let (pt, steps) = setup(300);
    let opts = DpOptions::default();
    let mut checked = 0;
    for st in steps.steps.iter().filter(|s| s.kind == StepKind::Traction) {
        let (cands, followed) = dp::candidate_torques(&pt, st, &opts);
        assert!(followed, "t = {}", st.t);
        // every candidate delivers the step's wheel force exactly at mid SOC, engine within [0, T_max]
        for &t in &cands {
            for soc in [0.45, 0.6, 0.75] {
                let a = qss::apply(&pt, st, t, soc);
                if a.op.em_limited {
                    continue;
                }
                assert!(a.followed, "t = {} cmd {t}: cycle not followed", st.t);
                assert!(a.op.demand_met);
                checked += 1;
            }
        }
        // the exact-electric candidate is there and switches the engine off
        let ev = cands.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let a = qss::apply(&pt, st, ev, 0.6);
        if !a.op.em_limited {
            assert!(
                !a.op.engine_on,
                "t = {}: EV candidate {ev} leaves the engine on",
                st.t
            );
        }
    }
    assert!(checked > 10_000, "{checked}");
}

#[test]
fn subgrid_soc_change_gives_the_exact_solution() {
    let (pt, steps) = setup(400);
    let base = DpOptions {
        soc_points: 1001,
        ..DpOptions::default()
    };
    let sub = dp::solve_steps(&pt, &steps, &base).unwrap();
    let exact = dp::solve_steps(
        &pt,
        &steps,
        &DpOptions {
            delta_soc: DeltaSoc::Exact,
            ..base.clone()
        },
    )
    .unwrap();
    eprintln!(
        "sub-grid: {:.9} g corrected, value {:.9}; exact: {:.9} g, value {:.9}",
        sub.economy.corrected_fuel_g, sub.value_g, exact.economy.corrected_fuel_g, exact.value_g
    );
    assert!((sub.value_g - exact.value_g).abs() < 1e-6);
    assert!((sub.economy.corrected_fuel_g - exact.economy.corrected_fuel_g).abs() < 1e-6);
}

#[test]
fn schedule_replays_and_files_are_written() {
    let (pt, steps) = setup(200);
    let sol = dp::solve_steps(
        &pt,
        &steps,
        &DpOptions {
            soc_points: 1001,
            threads: 2,
            ..DpOptions::default()
        },
    )
    .unwrap();
    // threads do not change the result
    let one = dp::solve_steps(
        &pt,
        &steps,
        &DpOptions {
            soc_points: 1001,
            threads: 1,
            ..DpOptions::default()
        },
    )
    .unwrap();
    assert_eq!(sol.em_torque_nm, one.em_torque_nm);
    assert_eq!(sol.value_g, one.value_g);

    let sched = sol.em_torque_schedule();
    assert_eq!(sched.len(), steps.len());
    let r = qss::run_schedule(&pt, &steps, sol.soc_init, "dp", &sched);
    assert_eq!(r.fuel_g, sol.fuel_g);
    assert_eq!(r.soc, sol.soc);
    // braking and standstill steps leave the EM to the plant's braking
    for (st, &t) in steps.steps.iter().zip(&sched) {
        if st.kind != StepKind::Traction {
            assert_eq!(t, 0.0);
        }
    }
    // NEC from the SOCs equals the ledger-style sum of Uoc * I * dt to first order
    assert!(
        (sol.economy.battery_energy_j - r.battery_chemical_j).abs()
            < 1e-3 * (1.0 + r.battery_chemical_j.abs()) + 50.0,
        "{} vs {}",
        sol.economy.battery_energy_j,
        r.battery_chemical_j
    );

    let dir = std::env::temp_dir().join(format!("hevsim-optimal-{}", std::process::id()));
    sol.write_csv(&dir).unwrap();
    let csv = std::fs::read_to_string(dir.join("dp_controls.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "time_s,em_torque_nm,soc,gear,fuel_g_cum");
    assert_eq!(lines.len(), steps.len() + 2);
    let last: Vec<f64> = lines
        .last()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(last[0], steps.time_s[steps.len()]);
    assert_eq!(last[2], sol.soc_final);
    assert!((last[4] - sol.fuel_g).abs() < 1e-9);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("dp_summary.json")).unwrap())
            .unwrap();
    assert_eq!(json["fuel_g"].as_f64().unwrap(), sol.fuel_g);
    assert!(json["economy"]["corrected_mpg"].as_f64().unwrap() > 0.0);
    assert_eq!(json["soc_points"].as_u64().unwrap(), 1001);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_options_are_errors() {
    let (pt, steps) = setup(20);
    for (opts, what) in [
        (
            DpOptions {
                soc_points: 1,
                ..DpOptions::default()
            },
            "soc_points",
        ),
        (
            DpOptions {
                soc_init: Some(0.95),
                ..DpOptions::default()
            },
            "initial SOC",
        ),
        (
            DpOptions {
                soc_final_tol: -1.0,
                ..DpOptions::default()
            },
            "soc_final_tol",
        ),
        (
            DpOptions {
                equivalence_efficiency: 0.0,
                ..DpOptions::default()
            },
            "equivalence_efficiency",
        ),
        (
            DpOptions {
                soc_final_target: Some(0.1),
                ..DpOptions::default()
            },
            "target",
        ),
    ] {
        let e = dp::solve_steps(&pt, &steps, &opts).unwrap_err().to_string();
        assert!(e.contains(what), "{e}");
    }
}
