//! The `supervisor` configuration driving the plant directly (no FMI): what each start does in its first run, that
//! learning settles, that a learned table survives its file.

use std::sync::Arc;

use hevsim_control::engine_search::EngineTorqueSearch;
use hevsim_control::learning::WarmStart;
use hevsim_control::supervisor::{
    run_of, MarginTable, Supervisor, SupervisorConfig, SupervisorRun,
};
use hevsim_control::supervisor_file::{self, SupervisorState};
use hevsim_control::{AecmsParams, PecmsParams, PowertrainModel, RewardParams, SplitMix64};
use hevsim_powertrain::cycle::DriveCycle;
use hevsim_powertrain::params::{Arbitration, PlantParams};
use hevsim_powertrain::plant::Plant;
use hevsim_powertrain::powertrain::Powertrain;
use hevsim_powertrain::Maps;

/// Three urban hills: a hard launch to 7.5 m/s in 5 s, on to 12 m/s in 15 s, 20 s cruise, 15 s braking, 5 s stop.
fn short_cycle() -> DriveCycle {
    let mut text = String::from("time_s,speed_mps\n");
    let mut t = 0;
    for _ in 0..3 {
        for k in 0..60 {
            let v = match k {
                0..=4 => 1.5 * k as f64,
                5..=19 => 7.5 + 0.3 * (k - 5) as f64,
                20..=39 => 12.0,
                40..=54 => 12.0 - 0.8 * (k - 39) as f64,
                _ => 0.0,
            };
            text.push_str(&format!("{t},{v}\n"));
            t += 1;
        }
    }
    text.push_str(&format!("{t},0\n"));
    DriveCycle::from_csv_str("short", &text).unwrap()
}

struct Bench {
    params: PlantParams,
    maps: Arc<Maps>,
    cycle: DriveCycle,
}

/// One run's commands and totals.
struct Run {
    commands: Vec<f64>,
    fuel_g: f64,
    soc_final: f64,
    /// The observations each command was chosen from: (speed, demand, soc).
    observed: Vec<(f64, f64, f64)>,
}

impl Bench {
    fn new(arbitration: Arbitration) -> Bench {
        Bench {
            params: PlantParams {
                arbitration,
                ..PlantParams::default()
            },
            maps: Maps::embedded_arc(),
            cycle: short_cycle(),
        }
    }

    fn model(&self) -> Powertrain {
        Powertrain::new(self.params.clone(), self.maps.clone())
    }

    fn reward(&self) -> RewardParams {
        RewardParams {
            q_lhv_j_per_kg: self.params.fuel_lhv,
            ..RewardParams::default()
        }
    }

    /// The master's order: observe, command, step; the final observation closes the last decision.
    fn run(&self, sup: &mut Supervisor, run: SupervisorRun, rng: SplitMix64) -> Run {
        let model = self.model();
        let mut plant = Plant::new(self.params.clone(), self.maps.clone()).unwrap();
        let t0 = self.cycle.start_time();
        let steps = self.cycle.duration().round() as usize;
        plant.update_outputs(self.cycle.speed_at(t0), 0.0);
        sup.begin(&model, run, rng);
        let mut out = Run {
            commands: Vec::new(),
            fuel_g: 0.0,
            soc_final: 0.0,
            observed: Vec::new(),
        };
        for k in 0..steps {
            let t = t0 + k as f64;
            let o = plant.outputs();
            let cmd = sup.step(
                &model,
                o.vehicle_speed,
                o.torque_demand,
                o.soc,
                o.fuel_rate,
                o.battery_power,
                0,
            );
            out.commands.push(cmd);
            out.observed.push((o.vehicle_speed, o.torque_demand, o.soc));
            let (v0, v1) = (self.cycle.speed_at(t), self.cycle.speed_at(t + 1.0));
            plant.step(t, 1.0, v0, v1 - v0, cmd).unwrap();
        }
        let o = plant.outputs();
        sup.finish(
            &model,
            o.fuel_rate,
            o.battery_power,
            o.vehicle_speed,
            o.torque_demand,
        );
        out.fuel_g = o.fuel_mass;
        out.soc_final = o.soc;
        out
    }

    fn supervisor(&self, config: &SupervisorConfig, start: WarmStart) -> Supervisor {
        Supervisor::new(
            config.clone(),
            AecmsParams::default(),
            PecmsParams::default(),
            self.reward(),
            MarginTable::initial(config, start),
        )
        .unwrap()
    }
}

/// The supervisor's base computed here from its definition: adaptive ECMS through the same search (ki = 0 in the
/// defaults, so the factor is the proportional law of the SOC); where the plant holds the engine, at predictive
/// adaptive ECMS's predicted demand (demand horizon 0.25 s, speed horizon 0), keeping the engine torque chosen
/// there at the observed demand.
fn base_commands(bench: &Bench, observed: &[(f64, f64, f64)]) -> Vec<f64> {
    let model = bench.model();
    let law = AecmsParams::default();
    assert_eq!(law.ki, 0.0);
    let pecms = PecmsParams::default();
    assert_eq!((pecms.speed_horizon_s, pecms.demand_horizon_s), (0.0, 0.25));
    let hold = bench.params.arbitration == Arbitration::Hold;
    let mut search =
        EngineTorqueSearch::new(-100.0, 250.0, SupervisorConfig::default().search_iterations)
            .unwrap();
    search.reset(&model);
    let mut prev: Option<f64> = None;
    observed
        .iter()
        .map(|&(v, d, soc)| {
            let s = law.factor(soc, 0.0);
            let p = RewardParams {
                s_dis: s,
                s_chg: s,
                ..bench.reward()
            };
            let d_prev = prev.replace(d);
            let predicted = match d_prev {
                Some(d0) if hold && d > 0.0 && d != d0 => {
                    Some((d + (d - d0) * 0.25).clamp(0.0, d.max(400.0)))
                }
                _ => None,
            };
            let Some(dp) = predicted else {
                return search.choose(&model, v, d, soc, &p).torque_nm;
            };
            let t = search.choose(&model, v, dp, soc, &p).torque_nm;
            let g = search.gear();
            let engine = model.engine_need(g, dp, t);
            if engine > 0.0 {
                model.em_for_engine_torque(g, d, engine)
            } else {
                PowertrainModel::electric_torque(&model, v, g, d).unwrap()
            }
        })
        .collect()
}

#[test]
fn the_ecms_start_acts_on_the_models_prices_in_its_first_run_and_keeps_them() {
    for arbitration in [Arbitration::Hold, Arbitration::Follow] {
        let bench = Bench::new(arbitration);
        let config = SupervisorConfig::default();
        let mut sup = bench.supervisor(&config, WarmStart::Ecms);
        let run = run_of(&config, WarmStart::Ecms, 1);
        assert_eq!(run, SupervisorRun::EcmsWarm);
        let first = bench.run(&mut sup, run, SplitMix64::for_run(1, 1));
        let base = base_commands(&bench, &first.observed);
        // Iteration 1 commands the base's choice, plus, on its electric steps, the margin the model prices lowest
        // over the step: under hold every margin prices the same (the EM follows the driver), so none is added.
        let mut raised = 0;
        for (k, (&c, &b)) in first.commands.iter().zip(&base).enumerate() {
            let m = c - b;
            assert!(
                config.margins_nm.iter().any(|&x| (x - m).abs() < 1e-9),
                "{arbitration:?}, step {k}: command {c} is the base's {b} plus {m}, not a margin"
            );
            raised += (m > 0.0) as usize;
        }
        match arbitration {
            Arbitration::Hold => assert_eq!(raised, 0, "under hold iteration 1 is its base"),
            Arbitration::Follow => assert!(
                raised > 0,
                "under follow the model prices no margin above 0"
            ),
        }
        let priced = sup.learn();
        assert!(priced > 0, "{arbitration:?}: the model priced no cell");
        let t = sup.table();
        for (i, (&q, &n)) in t.values.iter().zip(&t.visits).enumerate() {
            if n > 0 {
                assert_eq!(n, config.warm_visits, "cell {i}");
                assert!(
                    q < 0.0,
                    "cell {i}: a priced cost is a negative reward, got {q}"
                );
            }
        }
        // Each priced state has every margin priced.
        for s in 0..t.n_states() {
            let row = &t.visits[s * t.n_actions..(s + 1) * t.n_actions];
            assert!(row.iter().all(|&n| n == row[0]), "state {s}: {row:?}");
        }
        if arbitration == Arbitration::Hold {
            // Under hold the engine stays off over the step whatever the margin: every margin costs the same.
            for s in 0..t.n_states() {
                let row = &t.values[s * t.n_actions..(s + 1) * t.n_actions];
                assert!(row.iter().all(|&q| q == row[0]), "state {s}: {row:?}");
            }
        }
    }
}

#[test]
fn a_cold_table_acts_as_its_base_and_the_heuristic_start_greedily_on_its_cells() {
    let bench = Bench::new(Arbitration::Follow);
    let config = SupervisorConfig::default();
    let mut cold = bench.supervisor(&config, WarmStart::Cold);
    let r = bench.run(&mut cold, SupervisorRun::Greedy, SplitMix64::new(0));
    assert_eq!(r.commands, base_commands(&bench, &r.observed));

    let mut heur = bench.supervisor(&config, WarmStart::Heuristic);
    let run = run_of(&config, WarmStart::Heuristic, 1);
    assert_eq!(run, SupervisorRun::Explore { epsilon: 0.0 });
    let h = bench.run(&mut heur, run, SplitMix64::for_run(1, 1));
    let base = base_commands(&bench, &h.observed);
    let top = *config.margins_nm.last().unwrap();
    let model = bench.model();
    let mut boosted = 0;
    let mut gear = PowertrainModel::initial_gear(&model);
    for (k, &(v, d, _)) in h.observed.iter().enumerate() {
        gear = PowertrainModel::select_gear(&model, v, gear, d);
        let electric =
            d > 0.0 && PowertrainModel::electric_torque(&model, v, gear, d) == Some(base[k]);
        let ((_, vh), (dl, _)) = config.state_bounds(config.state_of(v, d));
        if electric && vh <= 20.0 * 0.44704 && dl >= 50.0 {
            assert_eq!(h.commands[k], base[k] + top, "step {k}");
            boosted += 1;
        } else {
            assert_eq!(h.commands[k], base[k], "step {k}");
        }
    }
    assert!(
        boosted > 0,
        "the cycle has no step in the heuristic's cells"
    );
}

#[test]
fn learning_settles_on_a_short_cycle() {
    let bench = Bench::new(Arbitration::Follow);
    let config = SupervisorConfig {
        epsilon_last_iteration: 60,
        epsilon_half_life: 15.0,
        ..SupervisorConfig::default()
    };
    let iterations = 120;
    let mut sup = bench.supervisor(&config, WarmStart::Cold);
    let mut greedy_fuel = Vec::new();
    let mut tables = Vec::new();
    for i in 1..=iterations {
        let run = run_of(&config, WarmStart::Cold, i);
        let r = bench.run(&mut sup, run, SplitMix64::for_run(3, i));
        let recorded = sup.experience().len() as u64;
        assert_eq!(sup.learn(), recorded);
        let g = bench.run(&mut sup, SupervisorRun::Greedy, SplitMix64::new(0));
        assert!(r.soc_final > 0.3 && g.soc_final > 0.3);
        greedy_fuel.push(g.fuel_g);
        tables.push(sup.table().clone());
    }
    // After exploration ends, the greedy economy moves by less than 0.5 % from one iteration to the next.
    for w in greedy_fuel[70..].windows(2) {
        assert!(
            ((w[1] - w[0]) / w[0]).abs() <= 0.005,
            "greedy fuel {} -> {} g",
            w[0],
            w[1]
        );
    }
    // Values are the mean reward of their visits (alpha = 1/n): never above 0, visits only grow.
    for w in tables.windows(2) {
        assert!(w[0].visits.iter().zip(&w[1].visits).all(|(a, b)| b >= a));
    }
    assert!(last_values_nonpositive(&tables[iterations as usize - 1]));
}

fn last_values_nonpositive(t: &MarginTable) -> bool {
    t.values
        .iter()
        .zip(&t.visits)
        .all(|(&q, &n)| n == 0 || q <= 0.0)
}

#[test]
fn a_learned_table_acts_the_same_after_its_file() {
    let bench = Bench::new(Arbitration::Follow);
    let config = SupervisorConfig::default();
    let mut sup = bench.supervisor(&config, WarmStart::Ecms);
    for i in 1..=5 {
        bench.run(
            &mut sup,
            run_of(&config, WarmStart::Ecms, i),
            SplitMix64::for_run(9, i),
        );
        sup.learn();
    }
    let before = bench.run(&mut sup, SupervisorRun::Greedy, SplitMix64::new(0));
    let dir = std::env::temp_dir().join(format!("hevsim-supervisor-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("supervisor.json");
    let mut st = SupervisorState::new(
        config.clone(),
        AecmsParams::default(),
        PecmsParams::default(),
        WarmStart::Ecms,
        9,
    );
    st.table = sup.table().clone();
    st.iteration = 5;
    supervisor_file::save(&path, &st, true).unwrap();
    let back = supervisor_file::load_compatible(
        &path,
        &config,
        &AecmsParams::default(),
        &PecmsParams::default(),
        Some((WarmStart::Ecms, 9)),
    )
    .unwrap()
    .unwrap();
    assert_eq!(back, st);
    let mut again = bench.supervisor(&config, WarmStart::Cold);
    again.set_table(back.table).unwrap();
    let after = bench.run(&mut again, SupervisorRun::Greedy, SplitMix64::new(0));
    assert_eq!(before.commands, after.commands);
    assert_eq!(before.fuel_g, after.fuel_g);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_table_of_another_layout_is_refused_naming_it() {
    let bench = Bench::new(Arbitration::Hold);
    let config = SupervisorConfig::default();
    let e = Supervisor::new(
        config.clone(),
        AecmsParams::default(),
        PecmsParams::default(),
        bench.reward(),
        MarginTable::zeros(config.n_states(), config.n_actions() + 1),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("supervisor table") && e.contains("7"), "{e}");
    let law = AecmsParams {
        s0: 10.0,
        ..AecmsParams::default()
    };
    let e = Supervisor::new(
        config.clone(),
        law,
        PecmsParams::default(),
        bench.reward(),
        MarginTable::initial(&config, WarmStart::Cold),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("aecms_s0") && e.contains("10"), "{e}");
    let predictor = PecmsParams {
        demand_horizon_s: -1.0,
        ..PecmsParams::default()
    };
    let e = Supervisor::new(
        config.clone(),
        AecmsParams::default(),
        predictor,
        bench.reward(),
        MarginTable::initial(&config, WarmStart::Cold),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("pecms_demand_horizon") && e.contains("-1"),
        "{e}"
    );
}
