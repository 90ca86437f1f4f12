//! The DP is a bound: no other strategy does better on SOC-corrected fuel over the same cycle on the same
//! quasi-static model (paper-style ECMS, ECMS with the electric candidate, adaptive ECMS with its defaults and with
//! constant factors around the optimum, the rule-based split), and the DP's replayed schedule reproduces it.
//!
//! Cycle: the first 505 s of UDDS (its cold-start phase) and the three whole cycles in a second test. All runs start at SOC 0.6; strategies end where they end and are compared on corrected fuel at the
//! default equivalence.
//!
//! Margin: the closest competitor is ECMS with a constant factor tuned to the cycle (electric candidate, s = 3.25):
//! within 0.05 % of the optimum, as Pontryagin's principle predicts for a charge-sustaining HEV whose SOC limits do
//! not bind. The DP at its default 2001 SOC points is 0.05 g (0.03 %) above its own converged value here (16 001
//! points: 160.658 g) and still 0.03 g below that ECMS (160.743 g); at 1001 points it would not be (160.808 g).

use hevsim_control::AecmsParams;
use hevsim_optimal::{dp, qss, CycleSteps, DpOptions, QssRun};
use hevsim_powertrain::{DriveCycle, Maps, PlantParams, Powertrain};

fn check(pt: &Powertrain, steps: &CycleSteps) {
    let sol = dp::solve_steps(pt, steps, &DpOptions::default()).unwrap();
    assert_eq!(sol.soc_points, 2001);
    assert_eq!(sol.unmet_steps, 0);
    assert!(
        (sol.soc_final - 0.6).abs() <= 0.005 + 1e-9,
        "{}",
        sol.soc_final
    );
    assert!(!sol.economy.nec_flag);
    let replay = sol.replay(pt, steps);
    assert_eq!(replay.fuel_g, sol.fuel_g);
    assert_eq!(replay.soc_final, sol.soc_final);

    let ecms_ev = {
        let mut s = hevsim_control::Settings {
            strategy: hevsim_control::StrategyKind::Ecms,
            ecms_electric_candidate: true,
            ..Default::default()
        };
        hevsim_control::closed_loop::for_plant(&mut s, &pt.params, Some(pt.clone()));
        let mut c = hevsim_control::Controller::new(s).unwrap();
        qss::run_controller(pt, steps, 0.6, &mut c).unwrap()
    };
    let mut runs: Vec<(String, QssRun)> = vec![
        ("ecms".into(), qss::run_ecms(pt, steps, 0.6)),
        ("ecms+electric".into(), ecms_ev),
        (
            "aecms".into(),
            qss::run_aecms(pt, steps, 0.6, AecmsParams::default()),
        ),
        ("rule_based".into(), qss::run_rule_based(pt, steps, 0.6)),
    ];
    for s0 in [2.8, 3.0, 3.2, 3.25, 3.3, 3.4, 3.6] {
        let p = AecmsParams {
            s0,
            kp: 0.0,
            ..AecmsParams::default()
        };
        runs.push((format!("ecms s={s0}"), qss::run_aecms(pt, steps, 0.6, p)));
    }
    let dp_corr = sol.economy.corrected_fuel_g;
    eprintln!(
        "{}: DP fuel {:.3} g, SOC {:.4}, corrected {:.3} g ({:.2} mpg)",
        steps.name, sol.fuel_g, sol.soc_final, dp_corr, sol.economy.corrected_mpg
    );
    for (name, r) in &runs {
        let c = r.economy.corrected_fuel_g;
        eprintln!(
            "  {name:<14} fuel {:>8.3} g, SOC {:.4}, corrected {:>8.3} g (+{:.3} g, {:.2} mpg)",
            r.fuel_g,
            r.soc_final,
            c,
            c - dp_corr,
            r.economy.corrected_mpg
        );
        assert!(
            c >= dp_corr,
            "{name}: corrected fuel {c} below the DP's {dp_corr}"
        );
        assert!(r.fuel_g.is_finite() && r.soc_final.is_finite());
    }
}

#[test]
fn dp_is_never_worse_on_corrected_fuel_udds_cold_phase() {
    let pt = Powertrain::new(PlantParams::default(), Maps::embedded_arc());
    let steps = CycleSteps::new(&pt, &DriveCycle::builtin("udds").unwrap()).truncated(505);
    check(&pt, &steps);
}

/// The whole of each cycle; `cargo xtask test` runs the suite in release, where this takes a few seconds.
#[test]
fn dp_is_never_worse_on_corrected_fuel_full_cycles() {
    let pt = Powertrain::new(PlantParams::default(), Maps::embedded_arc());
    for name in ["udds", "hwfet", "wltc"] {
        let steps = CycleSteps::new(&pt, &DriveCycle::builtin(name).unwrap());
        check(&pt, &steps);
    }
}
