//! `cargo bench -p hevsim-powertrain`: cost of one plant sub-step and of one UDDS episode (1369 steps of 1 s, 10
//! sub-steps each, driver PI + the baseline rule-based split), median of several runs. No criterion: plain timing.

use hevsim_powertrain::{baseline, DriveCycle, Maps, Plant, PlantParams};
use std::hint::black_box;
use std::time::Instant;

fn episode(plant: &mut Plant, c: &DriveCycle) -> f64 {
    plant.reset();
    for k in 0..c.len() - 1 {
        let t = c.time_s[k];
        let out = plant.outputs();
        let cmd = baseline::rule_based_em_torque(plant.powertrain(), &out);
        plant
            .step(t, 1.0, c.speed_mps[k], c.slope_at(t), cmd)
            .unwrap();
    }
    plant.outputs().fuel_mass
}

/// CPU time of this thread \[s\] (`CLOCK_THREAD_CPUTIME_ID`).
fn thread_cpu_time() -> Option<f64> {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    (rc == 0).then_some(ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let maps = Maps::embedded_arc();
    let cycle = DriveCycle::builtin("udds").unwrap();
    let params = PlantParams::default();
    let substeps_per_episode = (cycle.len() - 1) as f64 * (1.0 / params.substep).round();
    let mut plant = Plant::new(params, maps).unwrap();

    // Warm-up.
    for _ in 0..20 {
        black_box(episode(&mut plant, &cycle));
    }
    let runs = 101;
    let mut times = Vec::with_capacity(runs);
    let mut cpu = Vec::with_capacity(runs);
    for _ in 0..runs {
        let c0 = thread_cpu_time();
        let t0 = Instant::now();
        black_box(episode(&mut plant, &cycle));
        times.push(t0.elapsed().as_secs_f64());
        if let (Some(c0), Some(c1)) = (c0, thread_cpu_time()) {
            cpu.push(c1 - c0);
        }
    }
    let ep = median(times.clone());
    let best = times.iter().copied().fold(f64::INFINITY, f64::min);
    let ep_cpu = if cpu.is_empty() { ep } else { median(cpu) };

    // Sub-step cost in isolation: 1 s steps of 10 sub-steps at a steady cruise command, from a mid-cycle state.
    let mut times_sub = Vec::with_capacity(runs);
    for _ in 0..runs {
        plant.reset();
        let t0 = Instant::now();
        for k in 0..1000 {
            let r = 10.0 + 5.0 * ((k % 40) as f64 / 40.0);
            plant
                .step(k as f64, 1.0, black_box(r), 0.1, black_box(20.0))
                .unwrap();
        }
        times_sub.push(t0.elapsed().as_secs_f64() / (1000.0 * 10.0));
    }
    let sub = median(times_sub);

    println!(
        "plant sub-step (incl. its share of step overhead): {:.1} ns (median of {runs})",
        sub * 1e9
    );
    println!(
        "UDDS episode ({} steps x 10 sub-steps = {:.0} sub-steps): median {:.3} ms CPU ({:.3} ms wall, best {:.3} ms), \
         {:.1} ns per sub-step",
        cycle.len() - 1,
        substeps_per_episode,
        ep_cpu * 1e3,
        ep * 1e3,
        best * 1e3,
        ep_cpu / substeps_per_episode * 1e9
    );
    println!(
        "budget: 2 ms CPU per UDDS episode -> {}",
        if ep_cpu <= 2e-3 { "OK" } else { "OVER" }
    );
}
