//! Several instances of each FMU stepped concurrently from different threads give the same results, bit for bit,
//! as the same runs done one after the other: the instances share no mutable state (docs/platforms.md "FMI conventions":
//! several instances per process are independent).

use hevsim_conformance::*;
use hevsim_powertrain::cycle::DriveCycle;
use std::sync::{Arc, Barrier};

const SECONDS: usize = 300;

/// One closed-loop configuration: controller settings and a plant parameter that differs between runs, so that
/// state leaking from one instance into another would show.
#[derive(Clone, Copy, Debug)]
struct Config {
    strategy: &'static str,
    warm_start: &'static str,
    learning: &'static str,
    seed: i32,
    mass: f64,
    split: &'static str,
}

const CONFIGS: [Config; 4] = [
    Config {
        strategy: "ecms",
        warm_start: "cold",
        learning: "off",
        seed: 1,
        mass: 1636.0,
        split: "wheel",
    },
    Config {
        strategy: "ecms",
        warm_start: "cold",
        learning: "off",
        seed: 1,
        mass: 1850.0,
        split: "paper",
    },
    Config {
        strategy: "qlearning",
        warm_start: "heuristic",
        learning: "off",
        seed: 1,
        mass: 1636.0,
        split: "wheel",
    },
    Config {
        strategy: "qlearning",
        warm_start: "heuristic",
        learning: "off",
        seed: 2,
        mass: 1500.0,
        split: "paper",
    },
];

/// Exploring Q-learning runs (their own seeded generator per run): also deterministic per instance.
const TRAINING: [Config; 2] = [
    Config {
        strategy: "qlearning",
        warm_start: "cold",
        learning: "train",
        seed: 5,
        mass: 1636.0,
        split: "wheel",
    },
    Config {
        strategy: "qlearning",
        warm_start: "heuristic",
        learning: "train",
        seed: 6,
        mass: 1700.0,
        split: "wheel",
    },
];

fn instances(c: Config) -> (Instance, Instance) {
    let p = Instance::new(plant(), false);
    let k = Instance::new(controller(), false);
    assert_eq!(p.set_real(vr(Kind::Plant, "mass"), c.mass), fmi2OK);
    assert_eq!(p.set_string(vr(Kind::Plant, "split"), c.split), fmi2OK);
    // The controller's ECMS model describes the same powertrain.
    assert_eq!(k.set_string(vr(Kind::Controller, "split"), c.split), fmi2OK);
    for (name, v) in [
        ("strategy", c.strategy),
        ("warm_start", c.warm_start),
        ("learning", c.learning),
    ] {
        assert_eq!(
            k.set_string(vr(Kind::Controller, name), v),
            fmi2OK,
            "{name}"
        );
    }
    assert_eq!(k.set_integer(vr(Kind::Controller, "seed"), c.seed), fmi2OK);
    (p, k)
}

fn run(p: &Instance, k: &Instance) -> Vec<u64> {
    p.init();
    k.init();
    let cycle = DriveCycle::builtin("udds").unwrap();
    let trace = closed_loop(p, k, SECONDS, |t| (cycle.speed_at(t), cycle.slope_at(t)));
    assert_eq!(p.terminate(), fmi2OK);
    assert_eq!(k.terminate(), fmi2OK, "{:?}", k.messages());
    trace
}

fn run_config(c: Config) -> Vec<u64> {
    let (p, k) = instances(c);
    run(&p, &k)
}

#[test]
fn concurrent_runs_equal_sequential_runs() {
    let all: Vec<Config> = CONFIGS.iter().chain(TRAINING.iter()).copied().collect();
    let sequential: Vec<Vec<u64>> = all.iter().map(|&c| run_config(c)).collect();
    for (i, a) in sequential.iter().enumerate() {
        assert_eq!(a.len(), sequential[0].len());
        for (j, b) in sequential.iter().enumerate().skip(i + 1) {
            assert_ne!(
                a, b,
                "configs {i} and {j} give the same run: the comparison would prove nothing"
            );
        }
    }

    // Every configuration twice, all at once, each pair instantiated and run on its own thread; three rounds.
    for _round in 0..3 {
        concurrent_round(&all, &sequential);
    }
}

fn concurrent_round(all: &[Config], sequential: &[Vec<u64>]) {
    let barrier = Arc::new(Barrier::new(all.len() * 2));
    let handles: Vec<_> = all
        .iter()
        .chain(all.iter())
        .map(|&c| {
            let barrier = barrier.clone();
            std::thread::spawn(move || {
                barrier.wait();
                run_config(c)
            })
        })
        .collect();
    let concurrent: Vec<Vec<u64>> = handles
        .into_iter()
        .map(|h| h.join().expect("thread panicked"))
        .collect();
    for (i, got) in concurrent.iter().enumerate() {
        let k = i % all.len();
        assert!(
            got == &sequential[k],
            "config {:?}: the concurrent run differs from the sequential one",
            all[k]
        );
    }
}

#[test]
fn plants_and_controllers_on_separate_threads_in_lockstep() {
    // Each instance on its own thread, exchanging values through channels (as a parallel master would), all
    // stepping at the same time: 4 plants and 4 controllers, 8 threads.
    use std::sync::mpsc::{channel, Receiver, Sender};
    let cycle = Arc::new(DriveCycle::builtin("udds").unwrap());
    let sequential: Vec<Vec<u64>> = CONFIGS.iter().map(|&c| run_config(c)).collect();

    let p_in: Vec<u32> = COUPLED.iter().map(|n| vr(Kind::Plant, n)).collect();
    let c_in: Vec<u32> = COUPLED.iter().map(|n| vr(Kind::Controller, n)).collect();
    let p_out = vrs_of_causality(
        Kind::Plant,
        hevsim_fmi2::Causality::Output,
        hevsim_fmi2::VarType::Real,
    );
    let c_out = vrs_of_causality(
        Kind::Controller,
        hevsim_fmi2::Causality::Output,
        hevsim_fmi2::VarType::Real,
    );
    let mut handles = Vec::new();
    for &c in &CONFIGS {
        // Created here, moved to the threads that step them.
        let (p, k) = instances(c);
        let (to_ctrl, ctrl_rx): (Sender<Vec<f64>>, Receiver<Vec<f64>>) = channel();
        let (to_plant, plant_rx): (Sender<f64>, Receiver<f64>) = channel();
        let (p_in, c_in, p_out, c_out) = (p_in.clone(), c_in.clone(), p_out.clone(), c_out.clone());
        let cyc = cycle.clone();
        let plant_thread = std::thread::spawn(move || {
            p.init();
            let (sr, em) = (
                vr(Kind::Plant, "speed_ref"),
                vr(Kind::Plant, "em_torque_cmd"),
            );
            let mut outs = Vec::new();
            for s in 0..SECONDS {
                let t = s as f64;
                to_ctrl.send(p.reals(&p_in)).unwrap();
                let cmd = plant_rx.recv().unwrap();
                assert_eq!(p.set_reals(&[sr, em], &[cyc.speed_at(t), cmd]), fmi2OK);
                let (o, d) = (1, cyc.slope_at(t));
                assert_eq!(
                    unsafe { (p.api().set_real_input_derivatives)(p.c, &sr, 1, &o, &d) },
                    fmi2OK
                );
                assert_eq!(p.step(t, 1.0), fmi2OK);
                outs.push(p.reals(&p_out));
                outs.push(vec![f64::from_bits(
                    p.get_integer(vr(Kind::Plant, "gear")).1 as u64,
                )]);
            }
            to_ctrl.send(p.reals(&p_in)).unwrap();
            assert_eq!(p.terminate(), fmi2OK);
            outs
        });
        let ctrl_thread = std::thread::spawn(move || {
            k.init();
            let em = vr(Kind::Controller, "em_torque_cmd");
            let mut outs = Vec::new();
            for s in 0..SECONDS {
                let obs = ctrl_rx.recv().unwrap();
                assert_eq!(k.set_reals(&c_in, &obs), fmi2OK);
                assert_eq!(k.step(s as f64, 1.0), fmi2OK);
                to_plant.send(k.reals(&[em])[0]).unwrap();
                // The controller's outputs after this step are final once the plant has stepped; read them at the
                // next communication point, as the sequential trace does after the plant step.
                outs.push(k.reals(&c_out));
            }
            let obs = ctrl_rx.recv().unwrap();
            assert_eq!(k.set_reals(&c_in, &obs), fmi2OK);
            assert_eq!(k.terminate(), fmi2OK);
            outs
        });
        handles.push((plant_thread, ctrl_thread));
    }
    for (i, (pt, ct)) in handles.into_iter().enumerate() {
        let (po, co) = (pt.join().unwrap(), ct.join().unwrap());
        let mut trace = Vec::new();
        for s in 0..SECONDS {
            trace.extend(po[2 * s].iter().map(|x| x.to_bits()));
            trace.extend(co[s].iter().map(|x| x.to_bits()));
            trace.push(po[2 * s + 1][0].to_bits());
        }
        assert!(
            trace == sequential[i],
            "config {:?}: lock-step threads differ from the sequential run",
            CONFIGS[i]
        );
    }
}
