//! Timing of `strategy = supervisor`: `Controller::step` per call (median, 99th percentile) in exploration runs and
//! in the ECMS start's first run, and the end of a run (the table update, no file), on the observations of a UDDS
//! episode of the shipped plant in both arbitration modes. Plain `harness = false` bench:
//! `cargo bench -p hevsim-control --bench supervisor`.

use std::hint::black_box;
use std::time::{Duration, Instant};

use hevsim_control::{Controller, LearningMode, Observation, Settings, StrategyKind, WarmStart};
use hevsim_powertrain::cycle::DriveCycle;
use hevsim_powertrain::params::{Arbitration, PlantParams};
use hevsim_powertrain::plant::Plant;
use hevsim_powertrain::powertrain::Powertrain;
use hevsim_powertrain::Maps;

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn ns(d: Duration) -> f64 {
    d.as_secs_f64() * 1e9
}

fn controller(params: &PlantParams, warm_start: WarmStart) -> Controller {
    let mut s = Settings {
        strategy: StrategyKind::Supervisor,
        warm_start,
        learning: LearningMode::Train,
        seed: 1,
        model: Some(Box::new(Powertrain::new(
            params.clone(),
            Maps::embedded_arc(),
        ))),
        ..Settings::default()
    };
    s.config.reward.q_lhv_j_per_kg = params.fuel_lhv;
    Controller::new(s).expect("settings")
}

fn obs(p: &Plant) -> Observation {
    let o = p.outputs();
    Observation {
        vehicle_speed: o.vehicle_speed,
        torque_demand: o.torque_demand,
        soc: o.soc,
        fuel_rate: o.fuel_rate,
        battery_power: o.battery_power,
        gear: 0,
    }
}

/// The observations of one UDDS episode driven by the supervisor itself (iteration 1 of a cold start).
fn udds_observations(params: &PlantParams) -> Vec<Observation> {
    let cycle = DriveCycle::builtin("udds").expect("udds");
    let mut plant = Plant::new(params.clone(), Maps::embedded_arc()).expect("plant");
    let mut c = controller(params, WarmStart::Cold);
    c.begin_episode().expect("begin");
    let steps = cycle.duration().floor() as usize;
    let mut out = Vec::with_capacity(steps + 1);
    plant.update_outputs(cycle.speed_at(0.0), 0.0);
    for k in 0..steps {
        let t = k as f64;
        let o = obs(&plant);
        out.push(o);
        let cmd = c.step(&o).expect("step");
        let (v0, v1) = (cycle.speed_at(t), cycle.speed_at(t + 1.0));
        plant.step(t, 1.0, v0, v1 - v0, cmd).expect("plant step");
    }
    out.push(obs(&plant));
    out
}

fn main() {
    for arbitration in [Arbitration::Hold, Arbitration::Follow] {
        let params = PlantParams {
            arbitration,
            ..PlantParams::default()
        };
        let observations = udds_observations(&params);
        let (steps, last) = (
            &observations[..observations.len() - 1],
            observations[observations.len() - 1],
        );
        // Exploration runs (iterations 2..=31 of a cold start, epsilon about 0.2), no file.
        let mut c = controller(&params, WarmStart::Cold);
        let mut per_step = Vec::with_capacity(30 * steps.len());
        let mut finish = Vec::with_capacity(30);
        for _ in 0..31 {
            c.begin_episode().expect("begin");
            for o in steps {
                let t = Instant::now();
                black_box(c.step(black_box(o)).expect("step"));
                per_step.push(t.elapsed());
            }
            let t = Instant::now();
            black_box(c.finish_episode(&last).expect("finish"));
            finish.push(t.elapsed());
        }
        per_step.sort();
        finish.sort();
        // The ECMS start's first run (every margin priced on the model at each decision step).
        let mut warm_steps = Vec::with_capacity(10 * steps.len());
        for _ in 0..10 {
            let mut w = controller(&params, WarmStart::Ecms);
            w.begin_episode().expect("begin");
            for o in steps {
                let t = Instant::now();
                black_box(w.step(black_box(o)).expect("step"));
                warm_steps.push(t.elapsed());
            }
            w.finish_episode(&last).expect("finish");
        }
        warm_steps.sort();
        // For comparison, on the same observations: adaptive ECMS on its 1 N.m grid.
        let mut a = Settings {
            strategy: StrategyKind::Aecms,
            learning: LearningMode::Off,
            model: Some(Box::new(Powertrain::new(
                params.clone(),
                Maps::embedded_arc(),
            ))),
            ..Settings::default()
        };
        a.config.reward.q_lhv_j_per_kg = params.fuel_lhv;
        let mut a = Controller::new(a).expect("settings");
        let mut grid_steps = Vec::with_capacity(steps.len());
        a.begin_episode().expect("begin");
        for o in steps {
            let t = Instant::now();
            black_box(a.step(black_box(o)).expect("step"));
            grid_steps.push(t.elapsed());
        }
        grid_steps.sort();
        println!(
            "supervisor, arbitration {}, UDDS observations ({} steps)",
            arbitration.as_str(),
            steps.len()
        );
        println!(
            "  step() per call, exploration, {} calls: median {:.0} ns, p99 {:.0} ns, max {:.0} ns (timer included)",
            per_step.len(),
            ns(percentile(&per_step, 0.5)),
            ns(percentile(&per_step, 0.99)),
            ns(*per_step.last().expect("samples"))
        );
        println!(
            "  step() per call, the ECMS start's first run: median {:.0} ns, p99 {:.0} ns",
            ns(percentile(&warm_steps, 0.5)),
            ns(percentile(&warm_steps, 0.99))
        );
        println!(
            "  for comparison, adaptive ECMS on its 1 N.m grid, same observations: median {:.0} ns, p99 {:.0} ns",
            ns(percentile(&grid_steps, 0.5)),
            ns(percentile(&grid_steps, 0.99))
        );
        println!(
            "  end of an exploration run (table update, no file): median {:.2} us, max {:.2} us",
            ns(percentile(&finish, 0.5)) / 1e3,
            ns(*finish.last().expect("samples")) / 1e3
        );
    }
}
