//! DP solve time on UDDS with the full problem: the full action set (every 1 N.m the powertrain can use at each
//! step, plus the exact electric torque) and 1001 SOC points (0.0006 apart over 0.3..0.9), then the default 2001.
//! Target: <= 5 s. `cargo bench -p hevsim-optimal --bench dp`; environment: DP_SOC_POINTS (comma list, default
//! "1001,2001"), DP_THREADS (0 = all cores), DP_CYCLE (udds), DP_RUNS (3, best and median reported).

use hevsim_optimal::{dp, CycleSteps, DpOptions, StepKind};
use hevsim_powertrain::{DriveCycle, Maps, PlantParams, Powertrain};

fn env(name: &str, default: &str) -> String {
    std::env::var(name).unwrap_or_else(|_| default.to_string())
}

fn main() {
    let cycle_name = env("DP_CYCLE", "udds");
    let points: Vec<usize> = env("DP_SOC_POINTS", "1001,2001")
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let threads: usize = env("DP_THREADS", "0").parse().unwrap_or(0);
    let runs: usize = env("DP_RUNS", "3").parse().unwrap_or(3).max(1);
    let pt = Powertrain::new(PlantParams::default(), Maps::embedded_arc());
    let cycle = DriveCycle::builtin(&cycle_name).expect("built-in cycle");
    let steps = CycleSteps::new(&pt, &cycle);
    let traction = steps
        .steps
        .iter()
        .filter(|st| st.kind == StepKind::Traction)
        .count()
        .max(1);
    for &n in &points {
        let opts = DpOptions {
            soc_points: n,
            threads,
            ..DpOptions::default()
        };
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..runs {
            let s = dp::solve_steps(&pt, &steps, &opts).expect("DP");
            times.push((
                s.solve_time_s,
                s.precompute_time_s,
                s.backward_time_s - s.precompute_time_s,
                s.forward_time_s,
            ));
            last = Some(s);
        }
        let s = last.expect("one run");
        times.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (best, pre, bw, fw) = times[0];
        let median = times[times.len() / 2].0;
        println!(
            "dp {cycle_name}: {} steps ({traction} with a decision), {} SOC points, full action set (1 N.m grid + exact electric), {} threads",
            steps.len(),
            s.soc_points,
            s.threads
        );
        println!(
            "  {:.3e} evaluations (node x candidate), {:.0} candidates per decision step on average",
            s.evaluations as f64,
            s.evaluations as f64 / s.soc_points as f64 / traction as f64
        );
        println!(
            "  solve time: best {best:.3} s (precompute {pre:.3} s, backward {bw:.3} s, forward {fw:.3} s), median {median:.3} s of {runs}; target <= 5 s: {}",
            if best <= 5.0 { "met" } else { "NOT met" }
        );
        println!(
            "  result: fuel {:.2} g, SOC {:.4} -> {:.4}, {}",
            s.fuel_g,
            s.soc_init,
            s.soc_final,
            s.economy.summary_line()
        );
    }
}
