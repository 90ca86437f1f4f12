//! The Table 2 protocol through the public `Controller` API on tiny synthetic environments (mock dynamics): step
//! semantics, iteration counting, greedy run after an accepted exploration, R_tot update, warm starts, learning off,
//! and resume-from-file equal to an uninterrupted run bit for bit.

use std::fs;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU32, Ordering};

use hevsim_control::{
    Candidate, ControlError, Controller, LearningMode, LearningState, NextRun, Observation,
    PowertrainModel, QConfig, QTable, RunKind, Settings, StrategyKind, Transition, WarmStart,
    MPH_TO_MPS,
};

fn scratch(name: &str) -> PathBuf {
    static N: AtomicU32 = AtomicU32::new(0);
    let d = std::env::temp_dir().join(format!(
        "hevsim-control-it-{}-{}-{name}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    ));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

/// A synthetic drive cycle with a toy plant. The cycle visits several states; the plant's fuel rate falls with the
/// EM torque up to the demand, and battery power rises with it, so different actions give different rewards.
struct ToyPlant {
    speeds_mps: Vec<f64>,
    demands_nm: Vec<f64>,
    soc: f64,
    fuel_gps: f64,
    pbat_w: f64,
}

impl ToyPlant {
    fn new(m: usize) -> Self {
        let speeds_mps = (0..=m)
            .map(|k| 30.0 * MPH_TO_MPS * (1.0 - ((k as f64) * 0.21).cos()))
            .collect();
        let demands_nm = (0..=m)
            .map(|k| 200.0 + 180.0 * ((k as f64) * 0.37).sin())
            .collect();
        ToyPlant {
            speeds_mps,
            demands_nm,
            soc: 0.6,
            fuel_gps: 0.0,
            pbat_w: 0.0,
        }
    }

    fn obs(&self, k: usize) -> Observation {
        Observation {
            vehicle_speed: self.speeds_mps[k],
            torque_demand: self.demands_nm[k],
            soc: self.soc,
            fuel_rate: self.fuel_gps,
            battery_power: self.pbat_w,
            gear: 0,
        }
    }

    /// Apply EM torque `em` over step k: means over the step.
    fn advance(&mut self, k: usize, em: f64) {
        let ice = (self.demands_nm[k] - em).max(0.0);
        self.fuel_gps = if ice > 0.0 { 0.4 + 0.012 * ice } else { 0.1 };
        self.pbat_w = em * (5.0 + 20.0 * self.speeds_mps[k]);
        self.soc -= self.pbat_w / 6.0e6;
    }
}

/// Run one episode of `m` steps; returns the actions and the summary.
fn run(ctrl: &mut Controller, m: usize) -> (RunKind, Vec<f64>, hevsim_control::EpisodeSummary) {
    let kind = ctrl.begin_episode().unwrap();
    let mut plant = ToyPlant::new(m);
    let mut actions = Vec::with_capacity(m);
    for k in 0..m {
        let em = ctrl.step(&plant.obs(k)).unwrap();
        actions.push(em);
        plant.advance(k, em);
    }
    let summary = ctrl.finish_episode(&plant.obs(m)).unwrap();
    (kind, actions, summary)
}

fn settings(ws: WarmStart, seed: u64, path: Option<PathBuf>) -> Settings {
    Settings {
        warm_start: ws,
        seed,
        qtable_path: path,
        ..Settings::default()
    }
}

fn assert_same_state(a: &LearningState, b: &LearningState) {
    assert_eq!(a.config, b.config);
    assert_eq!(
        (a.warm_start, a.seed, a.iteration, a.next_run, a.updates),
        (b.warm_start, b.seed, b.iteration, b.next_run, b.updates)
    );
    assert_eq!(a.r_tot.to_bits(), b.r_tot.to_bits());
    assert!(a
        .q
        .values()
        .iter()
        .zip(b.q.values())
        .all(|(x, y)| x.to_bits() == y.to_bits()));
}

#[test]
fn step_semantics_record_previous_action_with_this_steps_means() {
    let mut ctrl = Controller::new(Settings::default()).unwrap();
    assert!(matches!(
        ctrl.step(&Observation::default()),
        Err(ControlError::Usage(_))
    ));
    assert_eq!(ctrl.begin_episode().unwrap(), RunKind::Exploration);
    let o = |v_mph: f64, t: f64, fuel: f64, p: f64| Observation {
        vehicle_speed: v_mph * MPH_TO_MPS,
        torque_demand: t,
        soc: 0.6,
        fuel_rate: fuel,
        battery_power: p,
        gear: 0,
    };
    // first step: fuel/battery ignored, no reward yet
    ctrl.step(&o(0.0, 0.0, 99.0, 99.0)).unwrap();
    assert_eq!((ctrl.last_reward(), ctrl.episode_return()), (0.0, 0.0));
    assert!(ctrl.transitions().is_empty());
    let a0 = ctrl.transitions().len();
    assert_eq!(a0, 0);
    // second step: state (16 mph, 200 N.m) = 1*5+2 = 7; reward from 1.2 g/s, 10 kW = 0.99805871015567087
    ctrl.step(&o(16.0, 210.0, 1.2, 10_000.0)).unwrap();
    let t = ctrl.transitions()[0];
    assert_eq!((t.s, t.s_next), (0, 7));
    assert!((t.r - 0.998_058_710_155_670_8).abs() < 1e-15);
    assert_eq!(ctrl.last_reward(), t.r);
    // finish: final observation closes the last transition; reward 1.00033450704225352 (0 g/s, 5 kW charging)
    let sum = ctrl.finish_episode(&o(64.0, 400.0, 0.0, -5_000.0)).unwrap();
    assert_eq!((sum.steps, sum.transitions), (2, 2));
    let expect = 0.998_058_710_155_670_8 + 1.000_334_507_042_253_6;
    assert!((sum.episode_return - expect).abs() < 1e-14);
    assert!(sum.accepted, "return ~2 > R_tot = 0");
    assert_eq!(ctrl.next_run(), NextRun::Greedy);
    assert!(
        ctrl.step(&o(0.0, 0.0, 0.0, 0.0)).is_err(),
        "no step after finish"
    );
}

#[test]
fn hand_computed_protocol_on_a_one_state_environment() {
    // Every observation in state 0 with zero fuel and power: every reward is exactly 1. epsilon 0 so exploration
    // is greedy: the default action 9 everywhere.
    let mut s = Settings::default();
    s.config.epsilon = 0.0;
    let mut ctrl = Controller::new(s).unwrap();
    let zero = Observation::default();
    let one_run = |ctrl: &mut Controller| {
        let kind = ctrl.begin_episode().unwrap();
        for _ in 0..3 {
            assert_eq!(ctrl.step(&zero).unwrap(), QConfig::paper().actions_nm[9]);
        }
        (kind, ctrl.finish_episode(&zero).unwrap())
    };
    // Iteration 1, exploration: return 3 > R_tot = 0: accepted.
    // Q(0,9) = 0.1 (1 + 0 - 0) = 0.1; 0.1 + 0.1 (1 + 0.1 - 0.1) = 0.2; then 0.3.
    let (k, s1) = one_run(&mut ctrl);
    assert_eq!(k, RunKind::Exploration);
    assert_eq!(
        (s1.episode_return, s1.accepted, s1.iteration_completed),
        (3.0, true, false)
    );
    assert_eq!(
        (s1.iteration, s1.updates, s1.next_run),
        (0, 1, NextRun::Greedy)
    );
    assert!((ctrl.learning_state().q.get(0, 9) - 0.3).abs() < 1e-15);
    assert!(ctrl.last_update_accepted());
    // Iteration 1, greedy: R_tot = 3, iteration 1 complete.
    let (k, s2) = one_run(&mut ctrl);
    assert_eq!(k, RunKind::Greedy);
    assert_eq!(s2.run_iteration, 1);
    assert_eq!(
        (s2.r_tot, s2.iteration, s2.next_run, s2.accepted),
        (3.0, 1, NextRun::Exploration, false)
    );
    assert!(!ctrl.last_update_accepted());
    // Iteration 2: return 3 is not > 3: rejected, Q unchanged, iteration 2 complete, no greedy run.
    let (k, s3) = one_run(&mut ctrl);
    assert_eq!((k, s3.run_iteration), (RunKind::Exploration, 2));
    assert_eq!(
        (s3.accepted, s3.iteration, s3.updates, s3.next_run),
        (false, 2, 1, NextRun::Exploration)
    );
    assert!((ctrl.learning_state().q.get(0, 9) - 0.3).abs() < 1e-15);
    let (_, s4) = one_run(&mut ctrl);
    assert_eq!((s4.run_iteration, s4.iteration), (3, 3));
}

#[test]
fn protocol_invariants_on_the_toy_cycle() {
    let m = 120;
    let mut ctrl = Controller::new(settings(WarmStart::Cold, 11, None)).unwrap();
    let mut prev_iteration = 0;
    let mut accepted = 0;
    let mut greedy_runs = 0;
    let mut rejected = 0;
    let mut expect_greedy = false;
    for _ in 0..60 {
        let r_tot_before = ctrl.r_tot();
        let (kind, _actions, s) = run(&mut ctrl, m);
        assert_eq!(
            kind,
            if expect_greedy {
                RunKind::Greedy
            } else {
                RunKind::Exploration
            }
        );
        assert_eq!(s.run_iteration, prev_iteration + 1);
        assert_eq!(s.transitions, m as u64);
        match kind {
            RunKind::Exploration => {
                assert_eq!(s.accepted, s.episode_return > r_tot_before);
                if s.accepted {
                    accepted += 1;
                    assert_eq!((s.iteration, s.next_run), (prev_iteration, NextRun::Greedy));
                    expect_greedy = true;
                } else {
                    rejected += 1;
                    assert_eq!(
                        (s.iteration, s.next_run),
                        (prev_iteration + 1, NextRun::Exploration)
                    );
                    assert_eq!(s.r_tot, r_tot_before);
                }
            }
            RunKind::Greedy => {
                greedy_runs += 1;
                assert_eq!(
                    s.r_tot.to_bits(),
                    s.episode_return.to_bits(),
                    "R_tot = greedy return"
                );
                assert_eq!(
                    (s.iteration, s.next_run),
                    (prev_iteration + 1, NextRun::Exploration)
                );
                expect_greedy = false;
            }
            _ => unreachable!(),
        }
        assert_eq!(s.updates, accepted);
        prev_iteration = s.iteration;
    }
    eprintln!("toy cycle, 60 runs: {accepted} accepted, {rejected} rejected, {greedy_runs} greedy");
    assert!(accepted >= 2 && rejected >= 1, "both outcomes exercised");
    assert_eq!(greedy_runs, accepted);
}

#[test]
fn resume_from_file_equals_uninterrupted_bit_for_bit() {
    let m = 150;
    let runs = 40;
    let d = scratch("resume");
    let path = d.join("q.json");

    // Uninterrupted: one instance, state in memory.
    let mut a = Controller::new(settings(WarmStart::Cold, 2024, None)).unwrap();
    let mut a_actions = Vec::new();
    let mut a_states = Vec::new();
    for _ in 0..runs {
        let (_, act, _) = run(&mut a, m);
        a_actions.push(act);
        a_states.push(a.learning_state().clone());
    }
    assert!(a_states.last().unwrap().iteration >= 20);

    // One fresh controller per run (one process per simulation), through the file, with a crash in the middle of
    // run 17 (dropped without finish_episode) that must change nothing.
    for i in 0..runs {
        if i == 17 {
            let mut c =
                Controller::new(settings(WarmStart::Cold, 2024, Some(path.clone()))).unwrap();
            c.begin_episode().unwrap();
            let mut plant = ToyPlant::new(m);
            for k in 0..m / 2 {
                let em = c.step(&plant.obs(k)).unwrap();
                plant.advance(k, em);
            }
            drop(c);
        }
        let mut c = Controller::new(settings(WarmStart::Cold, 2024, Some(path.clone()))).unwrap();
        let (_, act, s) = run(&mut c, m);
        assert!(s.saved);
        assert_eq!(act, a_actions[i], "run {i}: same actions");
        let from_file = hevsim_control::persist::load(&path).unwrap();
        assert_same_state(&from_file, &a_states[i]);
    }
    // a different seed gives a different training
    let mut b = Controller::new(settings(WarmStart::Cold, 2025, None)).unwrap();
    let diff = (0..runs).any(|i| run(&mut b, m).1 != a_actions[i]);
    assert!(diff);
    let _ = fs::remove_dir_all(&d);
}

/// ECMS mock model: fuel 0.01 g/s per N.m of engine torque + 0.5 g/s running; battery 100 W per N.m; the engine
/// alone gives at most 150 N.m.
struct MockModel;

impl PowertrainModel for MockModel {
    fn select_gear(&self, speed_mps: f64, _current: u8, _torque_demand_nm: f64) -> u8 {
        if speed_mps < 8.0 {
            1
        } else {
            2
        }
    }
    fn evaluate(&self, _v: f64, _g: u8, demand: f64, em: f64, _soc: f64) -> Candidate {
        let want = demand - em;
        let ice = want.clamp(0.0, 150.0);
        Candidate {
            fuel_rate_gps: if ice > 0.0 { 0.5 + 0.01 * ice } else { 0.0 },
            battery_power_w: 100.0 * em,
            wheel_force_n: ice + em,
            wheel_force_demand_n: demand,
            demand_met: want <= 150.0,
            feasible: true,
        }
    }
}

#[test]
fn ecms_warm_start_drives_iteration_one_on_the_action_set() {
    let m = 100;
    let mut s = settings(WarmStart::Ecms, 1, None);
    assert!(
        Controller::new(settings(WarmStart::Ecms, 1, None)).is_err(),
        "needs a model"
    );
    s.model = Some(Box::new(MockModel));
    let mut ctrl = Controller::new(s).unwrap();
    let (kind, actions, sum) = run(&mut ctrl, m);
    assert_eq!(kind, RunKind::EcmsWarmStart);
    assert_eq!(sum.run_iteration, 1);
    let acts = &QConfig::paper().actions_nm;
    assert!(
        actions.iter().all(|a| acts.contains(a)),
        "ECMS acted on the 20 actions"
    );
    // Independent ECMS over the 20 actions on the same observations gives the same choices.
    let mut plant = ToyPlant::new(m);
    let mut e = hevsim_control::Ecms::new(acts.clone(), QConfig::paper().reward);
    e.reset(&MockModel);
    for (k, &a) in actions.iter().enumerate() {
        let o = plant.obs(k);
        assert_eq!(
            e.choose_torque(&MockModel, o.vehicle_speed, o.torque_demand, o.soc),
            a
        );
        plant.advance(k, a);
    }
    assert!(sum.accepted, "R_tot = 0 and the return is > 0");
    // Q was updated from zeros with that experience: exactly the hand-replayed update
    let mut q = QTable::new(25, 20, 0.0);
    let mut plant = ToyPlant::new(m);
    let space = hevsim_control::StateSpace::new(&QConfig::paper());
    let mut tr = Vec::new();
    for (k, &a) in actions.iter().enumerate() {
        let o = plant.obs(k);
        plant.advance(k, a);
        let o1 = plant.obs(k + 1);
        tr.push(Transition {
            s: space.state(o.vehicle_speed, o.torque_demand) as u32,
            a: acts.iter().position(|&x| x == a).unwrap() as u32,
            r: QConfig::paper()
                .reward
                .reward(o1.fuel_rate, o1.battery_power),
            s_next: space.state(o1.vehicle_speed, o1.torque_demand) as u32,
        });
    }
    q.update(&tr, 0.1, 1.0);
    assert_eq!(&ctrl.learning_state().q, &q);
    // then the greedy run, then epsilon-greedy explorations
    assert_eq!(run(&mut ctrl, m).0, RunKind::Greedy);
    assert_eq!(ctrl.begin_episode().unwrap(), RunKind::Exploration);
}

#[test]
fn heuristic_warm_start_iteration_one_is_greedy_on_the_heuristic_table() {
    let m = 120;
    let mut ctrl = Controller::new(settings(WarmStart::Heuristic, 3, None)).unwrap();
    let (kind, actions, _) = run(&mut ctrl, m);
    assert_eq!(kind, RunKind::Exploration);
    let plant = ToyPlant::new(m);
    let acts = QConfig::paper().actions_nm;
    for (k, &a) in actions.iter().enumerate() {
        let o = plant.obs(k);
        let low_speed = o.vehicle_speed < 24.0 * MPH_TO_MPS; // bins 0 and 16 mph
        let high_demand = o.torque_demand >= 50.0; // bins 100..400 N.m
        let expect = if low_speed && high_demand {
            acts[17]
        } else {
            acts[9]
        };
        assert_eq!(a, expect, "step {k}");
    }
}

#[test]
fn learning_off_uses_the_table_and_never_writes() {
    let m = 80;
    let d = scratch("off");
    let path = d.join("q.json");
    let off = |p: &PathBuf| Settings {
        learning: LearningMode::Off,
        qtable_path: Some(p.clone()),
        ..Settings::default()
    };
    // missing file: all-equal (cold) table, default action everywhere, nothing written
    let mut c = Controller::new(off(&path)).unwrap();
    let (kind, actions, s) = run(&mut c, m);
    assert_eq!(kind, RunKind::Evaluation);
    assert!(actions.iter().all(|&a| a == QConfig::paper().actions_nm[9]));
    assert!(!s.saved && !path.exists());
    // train a few runs, then evaluate: greedy on the file, file bytes unchanged
    for _ in 0..6 {
        let mut t = Controller::new(settings(WarmStart::Cold, 9, Some(path.clone()))).unwrap();
        run(&mut t, m);
    }
    let before = fs::read(&path).unwrap();
    let st = hevsim_control::persist::load(&path).unwrap();
    let mut c = Controller::new(off(&path)).unwrap();
    let (_, actions, _) = run(&mut c, m);
    let plant = ToyPlant::new(m);
    let space = hevsim_control::StateSpace::new(&st.config);
    for (k, &a) in actions.iter().enumerate() {
        let o = plant.obs(k);
        let s = space.state(o.vehicle_speed, o.torque_demand);
        assert_eq!(a, st.config.actions_nm[st.q.greedy(s, 9)]);
    }
    assert_eq!(fs::read(&path).unwrap(), before);
    // off mode accepts a table trained with other learning settings (only the layout must match)
    let mut s2 = off(&path);
    s2.config.alpha = 0.5;
    s2.seed = 77;
    assert!(Controller::new(s2).unwrap().begin_episode().is_ok());
    // ... but training on with other settings is refused, naming the field
    let mut s3 = settings(WarmStart::Cold, 9, Some(path.clone()));
    s3.config.alpha = 0.5;
    let e = Controller::new(s3)
        .unwrap()
        .begin_episode()
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("alpha") && e.contains("0.5") && e.contains("q.json"),
        "{e}"
    );
    // and another layout is refused even in off mode
    let mut s4 = off(&path);
    s4.config.torque_bins_nm = vec![0.0, 200.0, 400.0];
    let e = Controller::new(s4)
        .unwrap()
        .begin_episode()
        .unwrap_err()
        .to_string();
    assert!(e.contains("torque_bins_nm"), "{e}");
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn corrupt_file_is_an_error_not_a_reset() {
    let d = scratch("corrupt");
    let path = d.join("q.json");
    let text = "{\"format\": \"hevsim-qtable\", \"version\": 1, \"con";
    fs::write(&path, text).unwrap();
    let mut c = Controller::new(settings(WarmStart::Cold, 0, Some(path.clone()))).unwrap();
    let e = c.begin_episode().unwrap_err().to_string();
    assert!(e.contains("q.json") && e.contains("not valid JSON"), "{e}");
    assert_eq!(fs::read_to_string(&path).unwrap(), text, "left as it was");
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn unwritable_path_fails_at_begin_and_a_failed_save_rolls_back() {
    let d = scratch("unwritable");
    let p = d.join("missing-dir").join("q.json");
    let mut c = Controller::new(settings(WarmStart::Cold, 0, Some(p))).unwrap();
    let e = c.begin_episode().unwrap_err().to_string();
    assert!(e.contains("missing-dir") && e.contains("os error"), "{e}");

    let sub = d.join("sub");
    fs::create_dir(&sub).unwrap();
    let p = sub.join("q.json");
    let mut c = Controller::new(settings(WarmStart::Cold, 0, Some(p.clone()))).unwrap();
    c.begin_episode().unwrap();
    let mut plant = ToyPlant::new(10);
    for k in 0..10 {
        let em = c.step(&plant.obs(k)).unwrap();
        plant.advance(k, em);
    }
    fs::remove_dir_all(&sub).unwrap();
    let e = c.finish_episode(&plant.obs(10)).unwrap_err().to_string();
    assert!(e.contains("q.json") && e.contains("os error"), "{e}");
    assert_eq!(
        (c.iteration(), c.updates(), c.next_run()),
        (0, 0, NextRun::Exploration),
        "rolled back"
    );
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn invalid_settings_and_inputs_name_the_culprit() {
    let e = "qlearn".parse::<StrategyKind>().unwrap_err().to_string();
    assert!(e.contains("strategy") && e.contains("qlearn"), "{e}");
    let e = "warm".parse::<WarmStart>().unwrap_err().to_string();
    assert!(e.contains("warm_start") && e.contains("warm"), "{e}");
    let e = "on".parse::<LearningMode>().unwrap_err().to_string();
    assert!(e.contains("learning") && e.contains("on"), "{e}");
    let mut s = Settings::default();
    s.config.alpha = -0.1;
    let e = Controller::new(s).unwrap_err().to_string();
    assert!(e.contains("alpha") && e.contains("-0.1"), "{e}");
    let mut s = Settings::default();
    s.config.reward.s_chg = f64::NAN;
    assert!(Controller::new(s)
        .unwrap_err()
        .to_string()
        .contains("s_chg"));
    let s = Settings {
        strategy: StrategyKind::Ecms,
        ..Settings::default()
    };
    assert!(Controller::new(s)
        .unwrap_err()
        .to_string()
        .contains("model"));
    let s = Settings {
        ecms_grid_step_nm: 0.0,
        ..Settings::default()
    };
    assert!(Controller::new(s)
        .unwrap_err()
        .to_string()
        .contains("ecms_grid_step"));

    let mut c = Controller::new(Settings::default()).unwrap();
    c.begin_episode().unwrap();
    let bad = Observation {
        torque_demand: f64::NAN,
        ..Observation::default()
    };
    let e = c.step(&bad).unwrap_err().to_string();
    assert!(e.contains("torque_demand") && e.contains("NaN"), "{e}");
    let bad = Observation {
        battery_power: f64::INFINITY,
        ..Observation::default()
    };
    assert!(c
        .finish_episode(&bad)
        .unwrap_err()
        .to_string()
        .contains("battery_power"));
    // extreme but finite inputs are fine
    let huge = Observation {
        vehicle_speed: -1e300,
        torque_demand: 1e300,
        soc: -5.0,
        fuel_rate: 0.0,
        battery_power: 0.0,
        gear: 0,
    };
    assert!(c.step(&huge).is_ok());
}

#[test]
fn ecms_strategy_runs_on_the_fine_grid_without_learning() {
    let d = scratch("ecms");
    let path = d.join("q.json");
    let s = Settings {
        strategy: StrategyKind::Ecms,
        model: Some(Box::new(MockModel)),
        qtable_path: Some(path.clone()),
        ..Settings::default()
    };
    let mut c = Controller::new(s).unwrap();
    let (kind, actions, sum) = run(&mut c, 60);
    assert_eq!(kind, RunKind::Ecms);
    assert!(actions
        .iter()
        .all(|a| a.fract() == 0.0 && (-100.0..=250.0).contains(a)));
    // Mock: with the engine running, each N.m moved to the EM saves 1e-5 kg/s and costs 3/0.95*100/42.6e6 =
    // 7.41e-6 kg/s, and switching the engine off saves 0.5 g/s more: so where the demand is <= 250 N.m ECMS takes
    // it all electrically (T = ceil(demand)), above it the maximum 250 N.m.
    let plant = ToyPlant::new(60);
    for (k, &a) in actions.iter().enumerate() {
        let dmd = plant.obs(k).torque_demand;
        let expect = if dmd <= 250.0 {
            dmd.max(0.0).ceil()
        } else {
            250.0
        };
        assert_eq!(a, expect, "step {k}, demand {dmd}");
    }
    assert!(!sum.saved && !path.exists());
    assert!(sum.episode_return > 0.0);
    let _ = fs::remove_dir_all(&d);
}
