//! Accuracy of the DP against its SOC resolution, the fuel value of charge it implies (the calibration of the SOC
//! correction), and the best constant-factor ECMS for comparison, on UDDS, HWFET and WLTC Class 3b.
//! `cargo run --release -p hevsim-optimal --example accuracy [cycle...]`

use hevsim_control::AecmsParams;
use hevsim_optimal::{dp, qss, CycleSteps, DpOptions};
use hevsim_powertrain::{DriveCycle, Maps, PlantParams, Powertrain};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let cycles: Vec<&str> = if args.is_empty() {
        vec!["udds", "hwfet", "wltc"]
    } else {
        args.iter().map(|s| s.as_str()).collect()
    };
    let pt = Powertrain::new(PlantParams::default(), Maps::embedded_arc());
    for name in cycles {
        let steps = CycleSteps::new(&pt, &DriveCycle::builtin(name).expect("cycle"));
        println!("== {name}");
        for n in [1001, 2001, 4001, 8001] {
            let s = dp::solve_steps(
                &pt,
                &steps,
                &DpOptions {
                    soc_points: n,
                    ..DpOptions::default()
                },
            )
            .expect("dp");
            let r = s.replay(&pt, &steps);
            println!(
                "  DP {n:>5} points: corrected {:.3} g (fuel {:.3} g, SOC end {:.4}), value {:.3} g, {:.2} s; \
                 marginal {:.0} g/SOC = efficiency {:.3}; engine mean efficiency {:.3}",
                s.economy.corrected_fuel_g,
                s.fuel_g,
                s.soc_final,
                s.value_g,
                s.solve_time_s,
                s.marginal_fuel_g_per_soc,
                s.marginal_efficiency,
                r.engine_efficiency_mean
            );
        }
        let raw = dp::solve_steps(
            &pt,
            &steps,
            &DpOptions {
                terminal_soc_credit: false,
                ..DpOptions::default()
            },
        )
        .expect("dp");
        println!(
            "  DP raw-fuel objective (no terminal credit): fuel {:.3} g, SOC end {:.4}, corrected {:.3} g, marginal efficiency {:.3}",
            raw.fuel_g, raw.soc_final, raw.economy.corrected_fuel_g, raw.marginal_efficiency
        );
        let mut best = (f64::INFINITY, 0.0, 0.0);
        for k in 0..=16 {
            let s0 = 2.9 + 0.05 * k as f64;
            let p = AecmsParams {
                s0,
                kp: 0.0,
                ..AecmsParams::default()
            };
            let r = qss::run_aecms(&pt, &steps, 0.6, p);
            if r.economy.corrected_fuel_g < best.0 {
                best = (r.economy.corrected_fuel_g, s0, r.soc_final);
            }
        }
        println!(
            "  best constant-factor ECMS (electric candidate, s = 2.90..3.70): s = {:.2}, corrected {:.3} g, SOC end {:.4}",
            best.1, best.0, best.2
        );
    }
}
