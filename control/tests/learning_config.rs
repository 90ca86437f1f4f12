//! The `learning` configuration through the public API: its exact values, SOC bins, the protocol without
//! experience filter (every exploration run updates Q, no greedy runs), visit counts in the Q-table file, its
//! heuristic and ECMS warm starts, and file compatibility with the `paper` configuration. Values are hand-computed.

use std::fs;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU32, Ordering};

use hevsim_control::persist;
use hevsim_control::{
    AlphaSchedule, Candidate, Controller, EcmsWarm, ExperienceFilter, LearningState, NextRun,
    Observation, PowertrainModel, QConfig, QTable, RunKind, Settings, StateSpace, WarmStart,
    MPH_TO_MPS,
};

fn scratch(name: &str) -> PathBuf {
    static N: AtomicU32 = AtomicU32::new(0);
    let d = std::env::temp_dir().join(format!(
        "hevsim-control-lc-{}-{}-{name}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    ));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-15 * b.abs().max(1.0)
}

fn obs(v_mps: f64, torque: f64, fuel: f64, pbat: f64) -> Observation {
    Observation {
        vehicle_speed: v_mps,
        torque_demand: torque,
        soc: 0.6,
        fuel_rate: fuel,
        battery_power: pbat,
        gear: 0,
    }
}

/// One episode over the given observations: a step at every one but the last, which finishes the episode.
fn run_obs(
    ctrl: &mut Controller,
    o: &[Observation],
) -> (RunKind, Vec<f64>, hevsim_control::EpisodeSummary) {
    let kind = ctrl.begin_episode().unwrap();
    let actions = o[..o.len() - 1]
        .iter()
        .map(|x| ctrl.step(x).unwrap())
        .collect();
    let s = ctrl.finish_episode(&o[o.len() - 1]).unwrap();
    (kind, actions, s)
}

/// The toy cycle of the protocol tests: several states, fuel falls and battery power rises with the EM torque.
struct ToyPlant {
    speeds_mps: Vec<f64>,
    demands_nm: Vec<f64>,
    soc: f64,
    fuel_gps: f64,
    pbat_w: f64,
}

impl ToyPlant {
    fn new(m: usize) -> Self {
        ToyPlant {
            speeds_mps: (0..=m)
                .map(|k| 30.0 * MPH_TO_MPS * (1.0 - ((k as f64) * 0.21).cos()))
                .collect(),
            demands_nm: (0..=m)
                .map(|k| 200.0 + 180.0 * ((k as f64) * 0.37).sin())
                .collect(),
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

    fn advance(&mut self, k: usize, em: f64) {
        let ice = (self.demands_nm[k] - em).max(0.0);
        self.fuel_gps = if ice > 0.0 { 0.4 + 0.012 * ice } else { 0.1 };
        self.pbat_w = em * (5.0 + 20.0 * self.speeds_mps[k]);
        self.soc -= self.pbat_w / 6.0e6;
    }
}

fn run_toy(ctrl: &mut Controller, m: usize) -> (RunKind, Vec<f64>, hevsim_control::EpisodeSummary) {
    let kind = ctrl.begin_episode().unwrap();
    let mut plant = ToyPlant::new(m);
    let mut actions = Vec::with_capacity(m);
    for k in 0..m {
        let em = ctrl.step(&plant.obs(k)).unwrap();
        actions.push(em);
        plant.advance(k, em);
    }
    let s = ctrl.finish_episode(&plant.obs(m)).unwrap();
    (kind, actions, s)
}

fn learning(ws: WarmStart, seed: u64, path: Option<PathBuf>) -> Settings {
    Settings {
        warm_start: ws,
        seed,
        qtable_path: path,
        config: QConfig::learning(),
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
    assert_eq!(a.q.visits(), b.q.visits());
    assert!(a
        .q
        .values()
        .iter()
        .zip(b.q.values())
        .all(|(x, y)| x.to_bits() == y.to_bits()));
}

#[test]
fn the_learning_preset_values() {
    assert_eq!(QConfig::PRESETS, &["paper", "learning"]);
    let c = QConfig::named("learning").unwrap();
    assert_eq!(c, QConfig::learning());
    c.validate().unwrap();
    assert_eq!(c.name, "learning");
    assert_eq!(c.speed_bins_mph, [0.0, 16.0, 32.0, 48.0, 64.0]);
    assert_eq!(c.torque_bins_nm, [0.0, 100.0, 200.0, 300.0, 400.0]);
    assert!(c.soc_bins.is_empty());
    assert_eq!(c.n_states(), 25);
    assert_eq!(c.n_actions(), 36);
    let expected: Vec<f64> = (-10..=25).map(|k| k as f64 * 10.0).collect();
    assert_eq!(c.actions_nm, expected, "-100, -90, ..., 250 N.m exactly");
    assert_eq!(
        (c.default_action, c.actions_nm[c.default_action]),
        (10, 0.0)
    );
    assert_eq!(c.gamma, 0.9);
    assert_eq!(c.alpha_schedule, AlphaSchedule::VisitCount { min: 0.02 });
    assert_eq!(c.alpha, 0.02);
    assert_eq!(
        (c.epsilon, c.epsilon_min, c.epsilon_half_life),
        (0.2, 0.02, Some(100.0))
    );
    assert_eq!(c.experience_filter, ExperienceFilter::None);
    assert_eq!(c.ecms_warm, EcmsWarm::ModelAllActions);
    assert_eq!(
        (c.reward.offset, c.reward.distance_credit_kg_per_m),
        (0.020, 3e-5)
    );
    assert_eq!(
        (
            c.reward.s_dis,
            c.reward.s_chg,
            c.reward.eta_dis,
            c.reward.eta_chg
        ),
        (3.0, 3.0, 0.95, 0.95)
    );
    assert_eq!(c.heuristic.value, 0.2);
    assert_eq!(
        (
            c.heuristic.speed_below_mph,
            c.heuristic.torque_demand_above_nm,
            c.heuristic.em_torque_at_least_nm
        ),
        (20.0, 50.0, 200.0)
    );
    assert!(c.tracks_visits());
    // the paper is unchanged, its new fields at their neutral defaults
    let p = QConfig::paper();
    assert_eq!(p.alpha_schedule, AlphaSchedule::Constant);
    assert_eq!(p.experience_filter, ExperienceFilter::PaperGreedy);
    assert_eq!(p.ecms_warm, EcmsWarm::Experience);
    assert_eq!(
        (p.epsilon_half_life, p.reward.distance_credit_kg_per_m),
        (None, 0.0)
    );
    assert!(p.soc_bins.is_empty() && !p.tracks_visits());
    let e = QConfig::named("fast").unwrap_err().to_string();
    assert!(e.contains("paper, learning"), "{e}");
}

#[test]
fn new_settings_are_validated_by_name() {
    let msg = |c: QConfig| c.validate().unwrap_err().to_string();
    let mut c = QConfig::learning();
    c.alpha_schedule = AlphaSchedule::VisitCount { min: 1.5 };
    assert!(msg(c).contains("alpha_schedule.min"));
    let mut c = QConfig::learning();
    c.epsilon_half_life = Some(0.0);
    assert!(msg(c).contains("epsilon_half_life"));
    let mut c = QConfig::learning();
    c.epsilon_min = -0.1;
    assert!(msg(c).contains("epsilon_min"));
    // gamma = 1 is refused only where it matters: training with the ECMS model warm start
    let mut s = learning(WarmStart::Ecms, 0, None);
    s.config.gamma = 1.0;
    s.model = Some(Box::new(MockModel));
    let e = Controller::new(s).unwrap_err().to_string();
    assert!(
        e.contains("gamma") && e.contains("model_all_actions"),
        "{e}"
    );
    let mut s = learning(WarmStart::Cold, 0, None);
    s.config.gamma = 1.0;
    assert!(Controller::new(s).is_ok());
    let mut c = QConfig::learning();
    c.reward.distance_credit_kg_per_m = f64::NAN;
    assert!(msg(c).contains("distance_credit"));
    let mut c = QConfig::learning();
    c.soc_bins = vec![0.6, 0.5];
    assert!(msg(c).contains("soc_bins"));
}

#[test]
fn soc_bins_state_indexing_at_edges() {
    let mut c = QConfig::paper();
    c.soc_bins = vec![0.4, 0.6, 0.8];
    c.validate().unwrap();
    assert_eq!((c.n_soc_bins(), c.n_states()), (3, 75));
    let sp = StateSpace::new(&c);
    // SOC edges 0.5 and 0.7; midpoints go up, below/above the range take the end bins, NaN bin 0
    for (soc, bin) in [
        (0.0, 0),
        (0.4, 0),
        (0.5 - 1e-12, 0),
        (0.5, 1),
        (0.6, 1),
        (0.7 - 1e-12, 1),
        (0.7, 2),
        (0.95, 2),
        (-1.0, 0),
        (f64::NAN, 0),
    ] {
        assert_eq!(sp.soc_bin(soc), bin, "soc {soc}");
    }
    // state = (speed_bin * 5 + torque_bin) * 3 + soc_bin
    assert_eq!(sp.state_of(0.0, 0.0, 0.0), 0);
    assert_eq!(sp.state_of(0.0, 0.0, 0.5), 1);
    assert_eq!(sp.state_of(0.0, 0.0, 0.7), 2);
    assert_eq!(
        sp.state_of(0.0, 50.0, 0.0),
        3,
        "torque midpoint 50 N.m -> bin 1"
    );
    assert_eq!(sp.state_of(8.0 * MPH_TO_MPS, 150.0, 0.7), (5 + 2) * 3 + 2);
    assert_eq!(sp.state_of(100.0, 1000.0, 1.0), 74, "the last state");
    assert_eq!(c.state_index_soc(1, 2, 2), 23);
    assert_eq!(c.state_index(1, 2), 21, "SOC bin 0");
    assert_eq!(c.state_values(23), (16.0, 200.0));
    assert_eq!(c.state_soc(23), Some(0.8));
    assert_eq!(c.state_soc(74), Some(0.8));
    assert_eq!(c.state_values(74), (64.0, 400.0));
    assert_eq!(QConfig::paper().state_soc(7), None);
    // without SOC bins, state_of is the paper's state whatever the SOC
    let p = StateSpace::new(&QConfig::paper());
    assert_eq!(p.state_of(8.0 * MPH_TO_MPS, 150.0, 0.93), 7);
    assert_eq!(p.state(8.0 * MPH_TO_MPS, 150.0), 7);

    // through the controller: the recorded states carry the SOC bin; the file labels rows with their SOC
    let d = scratch("soc");
    let path = d.join("q.json");
    let mut s = learning(WarmStart::Cold, 4, Some(path.clone()));
    s.config.soc_bins = vec![0.4, 0.6, 0.8];
    let mut ctrl = Controller::new(s).unwrap();
    ctrl.begin_episode().unwrap();
    let mut o = obs(0.0, 0.0, 0.0, 0.0);
    o.soc = 0.45;
    ctrl.step(&o).unwrap();
    o.soc = 0.75;
    o.torque_demand = 120.0;
    ctrl.step(&o).unwrap();
    let t = ctrl.transitions()[0];
    assert_eq!(
        (t.s, t.s_next),
        (0, 3 + 2),
        "(0 mph, 0 N.m, 0.4) -> (0 mph, 100 N.m, 0.8)"
    );
    ctrl.finish_episode(&o).unwrap();
    let text = fs::read_to_string(&path).unwrap();
    assert!(
        text.contains(
            "{\"state\": 5, \"speed_mph\": 0.0, \"torque_nm\": 100.0, \"soc\": 0.8, \"values\": ["
        ),
        "{}",
        &text[..text.len().min(3000)]
    );
    let back = persist::load(&path).unwrap();
    assert_same_state(&back, ctrl.learning_state());
    // a wrong SOC label is refused
    let bad = text.replacen("\"soc\": 0.8,", "\"soc\": 0.7,", 1);
    let e = persist::from_json(&bad).unwrap_err();
    assert!(e.contains("SOC 0.7") && e.contains("0.8"), "{e}");
    // and a table with other SOC bins has another layout
    let mut other = QConfig::learning();
    other.soc_bins = vec![0.5, 0.7];
    let e = persist::load_compatible(&path, &other, WarmStart::Cold, 4, false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("soc_bins") && e.contains("layout"), "{e}");
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn distance_credit_reward_uses_the_speed_at_the_end_of_the_step() {
    let mut ctrl = Controller::new(learning(WarmStart::Cold, 0, None)).unwrap();
    ctrl.begin_episode().unwrap();
    ctrl.step(&obs(0.0, 0.0, 9.0, 9.0)).unwrap();
    // the step ends at 3 m/s with 0.5 g/s and 2 kW discharge:
    // 0.020 - (0.0005 + 3 / 0.95 * 2000 / 42.6e6) + 3e-5 * 3 = 0.020 - 0.0005 - 1.4825796886582e-4 + 0.00009
    //   = 0.019441742031134173
    ctrl.step(&obs(3.0, 0.0, 0.5, 2000.0)).unwrap();
    assert!(
        close(ctrl.last_reward(), 0.019_441_742_031_134_173),
        "{}",
        ctrl.last_reward()
    );
    // ends at 20 m/s, engine off, 1 kW charging: 0.020 + 3 * 0.95 * 1000 / 42.6e6 + 3e-5 * 20 = 0.020666901408450704
    let s = ctrl.finish_episode(&obs(20.0, 0.0, 0.0, -1000.0)).unwrap();
    assert!(close(ctrl.last_reward(), 0.020_666_901_408_450_704));
    assert!(close(
        s.episode_return,
        0.019_441_742_031_134_173 + 0.020_666_901_408_450_704
    ));
}

#[test]
fn filter_none_protocol_counts_iterations_without_greedy_runs() {
    let m = 120;
    let mut ctrl = Controller::new(learning(WarmStart::Cold, 5, None)).unwrap();
    let mut prev_q = ctrl.learning_state().q.clone();
    for i in 1..=30u64 {
        let (kind, _, s) = run_toy(&mut ctrl, m);
        assert_eq!(kind, RunKind::Exploration, "run {i}: never a greedy run");
        assert_eq!(s.run_iteration, i);
        assert!(s.accepted && s.iteration_completed);
        assert_eq!(
            (s.iteration, s.updates, s.next_run),
            (i, i, NextRun::Exploration)
        );
        assert_eq!(
            s.r_tot.to_bits(),
            s.episode_return.to_bits(),
            "R_tot = this run's return"
        );
        let st = ctrl.learning_state();
        assert_ne!(st.q, prev_q, "run {i} changed Q");
        // every transition counted once: sum of visits = transitions so far
        assert_eq!(st.q.visits().iter().sum::<u64>(), i * m as u64);
        prev_q = st.q.clone();
    }
    assert!(ctrl.status().last_update_accepted);
}

#[test]
fn filter_none_resume_from_file_with_visits_equals_uninterrupted() {
    let m = 100;
    let runs = 12;
    let d = scratch("resume");
    let path = d.join("q.json");
    let mut a = Controller::new(learning(WarmStart::Cold, 77, None)).unwrap();
    let mut states = Vec::new();
    let mut actions = Vec::new();
    for _ in 0..runs {
        let (_, act, _) = run_toy(&mut a, m);
        actions.push(act);
        states.push(a.learning_state().clone());
    }
    for i in 0..runs {
        let mut c = Controller::new(learning(WarmStart::Cold, 77, Some(path.clone()))).unwrap();
        let (kind, act, s) = run_toy(&mut c, m);
        assert_eq!(kind, RunKind::Exploration);
        assert!(s.saved);
        assert_eq!(act, actions[i], "run {i}: same actions");
        let back = persist::load(&path).unwrap();
        assert_same_state(&back, &states[i]);
    }
    // the file has the new settings and a `visits` row per state; saving the loaded state gives the same bytes
    let text = fs::read_to_string(&path).unwrap();
    for field in [
        "\"name\": \"learning\"",
        "\"alpha_schedule\": {\"kind\": \"visit_count\", \"min\": 0.02}",
        "\"epsilon_half_life\": 100.0",
        "\"experience_filter\": \"none\"",
        "\"ecms_warm\": \"model_all_actions\"",
        "\"distance_credit_kg_per_m\": 0.00003",
        "\"next_run\": \"exploration\"",
    ] {
        assert!(text.contains(field), "{field}");
    }
    assert_eq!(text.matches("\"visits\": [").count(), 25);
    let st = persist::load(&path).unwrap();
    assert_eq!(st.q.visits().iter().sum::<u64>(), (runs * m) as u64);
    assert_eq!(persist::to_json(&st).unwrap(), text);
    // a wrong number of visit counts is refused
    let bad = text.replacen("\"visits\": [", "\"visits\": [1, ", 1);
    let e = persist::from_json(&bad).unwrap_err();
    assert!(e.contains("row 0 has 37 visit counts"), "{e}");
    // continuing with another schedule is refused, naming the field
    let mut other = QConfig::learning();
    other.alpha_schedule = AlphaSchedule::Constant;
    let e = persist::load_compatible(&path, &other, WarmStart::Cold, 77, true)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("alpha_schedule") && e.contains("visit_count"),
        "{e}"
    );
    let mut other = QConfig::learning();
    other.experience_filter = ExperienceFilter::PaperGreedy;
    let e = persist::load_compatible(&path, &other, WarmStart::Cold, 77, true)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("experience_filter") && e.contains("\"none\""),
        "{e}"
    );
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn heuristic_warm_start_of_the_learning_preset() {
    let mut ctrl = Controller::new(learning(WarmStart::Heuristic, 1, None)).unwrap();
    let q0 = &ctrl.learning_state().q;
    assert_eq!(q0, &QTable::heuristic(&QConfig::learning()));
    // 48 cells at 0.2 = offset / (1 - gamma): speed bins 0, 16 mph x torque bins 100..400 N.m x 200..250 N.m
    assert_eq!(q0.values().iter().filter(|&&v| v == 0.2).count(), 48);
    assert_eq!(q0.values().iter().filter(|&&v| v != 0.0).count(), 48);
    assert!(q0.visits().iter().all(|&n| n == 0));
    assert_eq!(&q0.row(6)[30..], &[0.2; 6]);
    // iteration 1 acts greedily on it: (16 mph, 100 N.m) -> 200 N.m; (0 mph, 0 N.m) -> the default 0 N.m
    let o = [
        obs(10.0, 120.0, 0.0, 0.0),  // 22.4 mph, 120 N.m: state 6
        obs(3.0, 0.0, 0.5, 2000.0),  // 6.7 mph, 0 N.m: state 0
        obs(0.0, 0.0, 0.0, -1000.0), // state 0
    ];
    let (kind, actions, s) = run_obs(&mut ctrl, &o);
    assert_eq!(kind, RunKind::Exploration);
    assert_eq!(actions, [200.0, 0.0]);
    assert!(s.accepted && s.iteration_completed && s.iteration == 1);
    let q = &ctrl.learning_state().q;
    // first visit of (6, 30): alpha = 1, the heuristic value is replaced by r1 + 0.9 * max Q(0,.) = r1 + 0
    // r1 = 0.020 - 0.0005 - 3/0.95 * 2000/42.6e6 + 3e-5 * 3 = 0.019441742031134173
    assert!(
        close(q.get(6, 30), 0.019_441_742_031_134_173),
        "{}",
        q.get(6, 30)
    );
    // (0, 10): r2 = 0.020 + 3 * 0.95 * 1000 / 42.6e6 = 0.020066901408450705, next state 0 still all 0
    assert!(close(q.get(0, 10), 0.020_066_901_408_450_705));
    assert_eq!((q.visit_count(6, 30), q.visit_count(0, 10)), (1, 1));
    // the other heuristic cells are untouched: 0.2, never visited
    assert_eq!(&q.row(6)[31..], &[0.2; 5]);
    assert_eq!(q.visits().iter().sum::<u64>(), 2);
    // iteration 2 explores with epsilon_at(2)
    assert_eq!(run_obs(&mut ctrl, &o).0, RunKind::Exploration);
    assert_eq!(ctrl.iteration(), 2);
}

/// ECMS mock model: fuel 0.01 g/s per N.m of engine torque + 0.5 g/s running; battery 100 W per N.m; the engine
/// alone gives at most 150 N.m; always feasible.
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
fn ecms_warm_start_of_the_learning_preset_uses_model_values_of_all_actions() {
    let mut s = learning(WarmStart::Ecms, 1, None);
    s.model = Some(Box::new(MockModel));
    let mut ctrl = Controller::new(s).unwrap();
    let o = [
        obs(0.0, 0.0, 0.0, 0.0),    // state 0
        obs(0.0, 0.0, 0.3, 500.0),  // state 0 again
        obs(10.0, 120.0, 0.0, 0.0), // 22.4 mph, 120 N.m: state 6
        obs(10.0, 120.0, 0.0, 0.0), // final observation: no step, no model targets
    ];
    let (kind, actions, sum) = run_obs(&mut ctrl, &o);
    assert_eq!(kind, RunKind::EcmsWarmStart);
    // ECMS on the 36 actions: at 0 N.m demand, 0 N.m (no fuel, no battery); at 120 N.m, 120 N.m (engine off)
    assert_eq!(actions, [0.0, 0.0, 120.0]);
    assert!(sum.accepted && sum.iteration_completed);
    assert_eq!(
        (sum.iteration, sum.updates, sum.next_run),
        (1, 1, NextRun::Exploration)
    );
    let q = &ctrl.learning_state().q;
    let target = |fuel_gps: f64, pbat: f64, v: f64| {
        QConfig::learning().reward.reward_at(fuel_gps, pbat, v) / (1.0 - 0.9)
    };
    // State 0 (demand 0): every action meets the demand, all 36 considered, twice (two steps): running mean of
    // two equal targets, n = 2. By hand: 0 N.m: 0.020 / 0.1 = 0.2; +10 N.m: (0.020 - 3/0.95 * 1000/42.6e6) / 0.1
    // = 0.19925871015567; -10 N.m: engine 10 N.m at 0.6 g/s, 1 kW charging: (0.020 - 0.0006 + 6.690140845e-5)
    // / 0.1 = 0.19466901408451.
    assert!((q.get(0, 10) - 0.2).abs() < 1e-15);
    assert!((q.get(0, 11) - 0.199_258_710_155_670_93).abs() < 1e-15);
    assert!((q.get(0, 9) - 0.194_669_014_084_507_1).abs() < 1e-15);
    for a in 0..36 {
        let em = -100.0 + 10.0 * a as f64;
        let ice = (-em).clamp(0.0, 150.0);
        let fuel = if ice > 0.0 { 0.5 + 0.01 * ice } else { 0.0 };
        assert!(
            (q.get(0, a) - target(fuel, 100.0 * em, 0.0)).abs() < 1e-15,
            "action {a}"
        );
        assert_eq!(q.visit_count(0, a), 2);
    }
    // State 6 (demand 120 N.m at 10 m/s): the engine gives at most 150 N.m, so EM >= -30 N.m meets the demand:
    // actions 7..=35 considered once, 0..=6 not at all (Q 0, n 0). 0 N.m: engine 120 N.m at 1.7 g/s:
    // (0.020 - 0.0017 + 3e-5 * 10) / 0.1 = 0.186.
    assert!((q.get(6, 10) - 0.186).abs() < 1e-15, "{}", q.get(6, 10));
    for a in 0..36 {
        let em = -100.0 + 10.0 * a as f64;
        if a < 7 {
            assert_eq!((q.get(6, a), q.visit_count(6, a)), (0.0, 0), "action {a}");
        } else {
            let ice = (120.0 - em).clamp(0.0, 150.0);
            let fuel = if ice > 0.0 { 0.5 + 0.01 * ice } else { 0.0 };
            assert!(
                (q.get(6, a) - target(fuel, 100.0 * em, 10.0)).abs() < 1e-15,
                "action {a}"
            );
            assert_eq!(q.visit_count(6, a), 1);
        }
    }
    // no TD update: no other cell moved, and the total visit count is 2 * 36 + 29
    assert_eq!(q.visits().iter().sum::<u64>(), 2 * 36 + 29);
    for s in (0..25).filter(|&s| s != 0 && s != 6) {
        assert!(q.row(s).iter().all(|&v| v == 0.0), "state {s}");
    }
    // then ordinary epsilon-greedy explorations with TD updates, never a greedy run
    let (kind, _, s2) = run_obs(&mut ctrl, &o);
    assert_eq!(
        (kind, s2.iteration, s2.updates),
        (RunKind::Exploration, 2, 2)
    );
    assert_eq!(
        ctrl.learning_state().q.visits().iter().sum::<u64>(),
        2 * 36 + 29 + 3,
        "one visit per transition"
    );
}

#[test]
fn ecms_experience_warm_start_stays_the_papers_for_the_paper() {
    // The paper's ECMS warm start is unchanged: its experience is a TD update (no visit counts).
    let mut s = Settings {
        warm_start: WarmStart::Ecms,
        model: Some(Box::new(MockModel)),
        ..Settings::default()
    };
    s.seed = 1;
    let mut ctrl = Controller::new(s).unwrap();
    let o = [obs(0.0, 0.0, 0.0, 0.0), obs(0.0, 0.0, 0.0, 0.0)];
    let (kind, _, sum) = run_obs(&mut ctrl, &o);
    assert_eq!(kind, RunKind::EcmsWarmStart);
    assert!(sum.accepted && !sum.iteration_completed && sum.next_run == NextRun::Greedy);
    assert!(ctrl.learning_state().q.visits().iter().all(|&n| n == 0));
}

/// The text a build from before the new fields wrote for this state: no soc_bins, alpha_schedule, epsilon_min,
/// epsilon_half_life, experience_filter, ecms_warm, distance credit or visits.
fn old_format(text: &str) -> String {
    let mut out: String = text
        .lines()
        .filter(|l| {
            ![
                "\"soc_bins\"",
                "\"alpha_schedule\"",
                "\"epsilon_min\"",
                "\"epsilon_half_life\"",
                "\"experience_filter\"",
                "\"ecms_warm\"",
            ]
            .iter()
            .any(|f| l.trim_start().starts_with(f))
        })
        .collect::<Vec<_>>()
        .join("\n");
    out.push('\n');
    out.replace(", \"distance_credit_kg_per_m\": 0.0", "")
}

#[test]
fn old_paper_files_without_the_new_fields_still_load() {
    let d = scratch("old");
    let path = d.join("q.json");
    let mut st = LearningState::new(QConfig::paper(), WarmStart::Heuristic, 42);
    st.q.set(3, 4, 0.123_456_789);
    st.r_tot = 1368.5;
    st.iteration = 7;
    st.updates = 2;
    st.next_run = NextRun::Greedy;
    let old = old_format(&persist::to_json(&st).unwrap());
    for f in [
        "soc_bins",
        "alpha_schedule",
        "epsilon_min",
        "half_life",
        "experience_filter",
        "ecms_warm",
        "distance_credit",
        "visits",
    ] {
        assert!(!old.contains(f), "{f}");
    }
    assert!(old.contains("\"reward\": {\"s_dis\": 3.0, \"s_chg\": 3.0, \"eta_dis\": 0.95, \"eta_chg\": 0.95, \"q_lhv_j_per_kg\": 42600000.0, \"offset\": 1.0, \"dt_s\": 1.0},"));
    fs::write(&path, &old).unwrap();
    let back = persist::load(&path).unwrap();
    assert_same_state(&back, &st);
    assert_eq!(back.config, QConfig::paper());
    // training can go on with the paper settings, and the next save writes the new fields
    let ok =
        persist::load_compatible(&path, &QConfig::paper(), WarmStart::Heuristic, 42, true).unwrap();
    assert!(ok.is_some());
    let mut c = Controller::new(Settings {
        warm_start: WarmStart::Heuristic,
        seed: 42,
        qtable_path: Some(path.clone()),
        ..Settings::default()
    })
    .unwrap();
    assert_eq!(c.begin_episode().unwrap(), RunKind::Greedy);
    assert_eq!(c.iteration(), 7);
    c.abort_episode();
    // a paper file from this build differs from the old one only by the new fields (no visits for the paper)
    let new = persist::to_json(&st).unwrap();
    assert_eq!(old_format(&new), old);
    assert!(new.contains("\"experience_filter\": \"paper_greedy\"") && !new.contains("visits"));
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn a_learning_table_is_refused_by_the_paper_settings() {
    let d = scratch("cross");
    let path = d.join("q.json");
    let mut c = Controller::new(learning(WarmStart::Cold, 3, Some(path.clone()))).unwrap();
    run_toy(&mut c, 20);
    for train in [true, false] {
        let e = persist::load_compatible(&path, &QConfig::paper(), WarmStart::Cold, 3, train)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("q.json") && e.contains("`actions_nm`") && e.contains("layout"),
            "{e}"
        );
    }
    // through the controller too, in both learning modes
    for learning_mode in [
        hevsim_control::LearningMode::Train,
        hevsim_control::LearningMode::Off,
    ] {
        let mut p = Controller::new(Settings {
            learning: learning_mode,
            seed: 3,
            qtable_path: Some(path.clone()),
            ..Settings::default()
        })
        .unwrap();
        let e = p.begin_episode().unwrap_err().to_string();
        assert!(e.contains("actions_nm"), "{e}");
    }
    // and the other way round
    let pp = d.join("paper.json");
    let mut p = Controller::new(Settings {
        qtable_path: Some(pp.clone()),
        ..Settings::default()
    })
    .unwrap();
    run_toy(&mut p, 20);
    let e = persist::load_compatible(&pp, &QConfig::learning(), WarmStart::Cold, 0, false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("actions_nm"), "{e}");
    // a learning table used by learning settings with another name and the same layout: off mode accepts it
    let mut renamed = QConfig::learning();
    renamed.name = "mine".into();
    assert!(
        persist::load_compatible(&path, &renamed, WarmStart::Cold, 3, false)
            .unwrap()
            .is_some()
    );
    let e = persist::load_compatible(&path, &renamed, WarmStart::Cold, 3, true)
        .unwrap_err()
        .to_string();
    assert!(e.contains("`config`") && e.contains("learning"), "{e}");
    let _ = fs::remove_dir_all(&d);
}
