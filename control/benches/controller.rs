//! Timing of the Q-learning controller: `Controller::step` (per call: median and 99th percentile) and the
//! end-of-episode experience evaluation + Q update over a UDDS-length episode (1370 transitions), excluding the file
//! write (timed separately for information). Plain `harness = false` bench: `cargo bench -p hevsim-control`.

use std::hint::black_box;
use std::time::{Duration, Instant};

use hevsim_control::{
    Controller, Episode, LearningState, Observation, QConfig, Settings, Transition, WarmStart,
    MPH_TO_MPS,
};

const M: usize = 1370;

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

fn ns(d: Duration) -> f64 {
    d.as_secs_f64() * 1e9
}

/// A synthetic UDDS-length drive: speed 0..60 mph, torque demand -100..400 N.m, with step means of fuel and power.
fn observations() -> Vec<Observation> {
    (0..=M)
        .map(|k| {
            let x = k as f64;
            Observation {
                vehicle_speed: 30.0 * MPH_TO_MPS * (1.0 - (x * 0.013).cos()),
                torque_demand: 150.0 + 250.0 * (x * 0.29).sin(),
                soc: 0.6,
                fuel_rate: 0.3 + 0.5 * (x * 0.07).sin().abs(),
                battery_power: 8_000.0 * (x * 0.11).sin(),
                gear: 0,
            }
        })
        .collect()
}

fn main() {
    let obs = observations();

    // Timer overhead (an empty Instant pair).
    let mut overhead: Vec<Duration> = (0..100_000)
        .map(|_| {
            let t = Instant::now();
            black_box(());
            t.elapsed()
        })
        .collect();
    overhead.sort();

    // step(): epsilon-greedy exploration runs, no file.
    let mut ctrl = Controller::new(Settings {
        warm_start: WarmStart::Cold,
        seed: 1,
        ..Settings::default()
    })
    .expect("settings");
    let episodes = 60;
    let mut per_step = Vec::with_capacity(episodes * M);
    let mut batch = Vec::with_capacity(episodes);
    for _ in 0..episodes {
        ctrl.begin_episode().expect("begin");
        let t_ep = Instant::now();
        for o in &obs[..M] {
            let t = Instant::now();
            black_box(ctrl.step(black_box(o)).expect("step"));
            per_step.push(t.elapsed());
        }
        batch.push(t_ep.elapsed());
        ctrl.finish_episode(&obs[M]).expect("finish");
    }
    per_step.sort();
    batch.sort();
    // Untimed-per-call batches (no Instant inside the loop): mean cost per step.
    let mut batch_pure = Vec::with_capacity(episodes);
    for _ in 0..episodes {
        ctrl.begin_episode().expect("begin");
        let t_ep = Instant::now();
        for o in &obs[..M] {
            black_box(ctrl.step(black_box(o)).expect("step"));
        }
        batch_pure.push(t_ep.elapsed());
        ctrl.finish_episode(&obs[M]).expect("finish");
    }
    batch_pure.sort();

    // End-of-episode experience evaluation + Q update over 1370 transitions (accepted: R_tot below the return).
    let config = QConfig::paper();
    let space = hevsim_control::StateSpace::new(&config);
    let mut ep = Episode::with_capacity(M);
    for k in 0..M {
        let (o, o1) = (&obs[k], &obs[k + 1]);
        ep.push(Transition {
            s: space.state(o.vehicle_speed, o.torque_demand) as u32,
            a: ((k * 7) % 20) as u32,
            r: config.reward.reward(o1.fuel_rate, o1.battery_power),
            s_next: space.state(o1.vehicle_speed, o1.torque_demand) as u32,
        });
    }
    let mut base = LearningState::new(config, WarmStart::Cold, 1);
    base.q = hevsim_control::QTable::heuristic(&base.config);
    let mut update_times = Vec::with_capacity(2000);
    for _ in 0..2000 {
        let mut st = base.clone();
        let plan = st.plan();
        let t = Instant::now();
        let ev = st.finish_run(&plan, black_box(&ep)).expect("finish_run");
        update_times.push(t.elapsed());
        assert!(ev.accepted);
        black_box(&st);
    }
    update_times.sort();

    // For information: the atomic file write (fsync included) of the paper-size table.
    let dir = std::env::temp_dir().join(format!("hevsim-control-bench-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join("q.json");
    let mut write_times = Vec::new();
    for _ in 0..20 {
        let t = Instant::now();
        hevsim_control::persist::save(&path, &base).expect("save");
        write_times.push(t.elapsed());
    }
    write_times.sort();
    let _ = std::fs::remove_dir_all(&dir);

    println!("hevsim-control controller bench ({} steps per episode)", M);
    println!(
        "  timer overhead (empty Instant pair): median {:.0} ns",
        ns(percentile(&overhead, 0.5))
    );
    println!(
        "  step() per call, Q-learning exploration (epsilon 0.1), {} calls: median {:.0} ns, p99 {:.0} ns, max {:.0} ns (timer included)",
        per_step.len(),
        ns(percentile(&per_step, 0.5)),
        ns(percentile(&per_step, 0.99)),
        ns(*per_step.last().expect("samples"))
    );
    println!(
        "  step() mean over whole episodes without per-call timer: median {:.1} ns/step",
        ns(percentile(&batch_pure, 0.5)) / M as f64
    );
    println!(
        "  end-of-episode experience evaluation + Q update, {} transitions: median {:.2} us, p99 {:.2} us",
        M,
        ns(percentile(&update_times, 0.5)) / 1e3,
        ns(percentile(&update_times, 0.99)) / 1e3
    );
    println!(
        "  Q-table file write (atomic, fsync), for information: median {:.2} ms",
        ns(percentile(&write_times, 0.5)) / 1e6
    );
    let p99 = ns(percentile(&per_step, 0.99));
    println!(
        "  the paper's controller on vehicle hardware: 0.447 s per step; ours (p99 doStep): {:.0} ns, {:.1e} times faster",
        p99,
        0.447e9 / p99
    );
}
