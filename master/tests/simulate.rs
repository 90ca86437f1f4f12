//! End-to-end `hevsim simulate` and `hevsim evaluate` on our FMUs, and the master's step loop through the library.

#[path = "../../fmi-import/tests/counting_alloc/mod.rs"]
mod counting_alloc;
mod support;

use hevsim::system::reference::{self, ReferenceFeed};
use hevsim::system::{ControllerSetup, LoadedSystem, SystemSpec, STEP};
use support::*;

#[global_allocator]
static GLOBAL: counting_alloc::Counting = counting_alloc::Counting;

#[test]
fn simulate_ecms_on_udds() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ecms");
    hevsim_ok(&[
        "simulate",
        "--cycle",
        "udds",
        "--strategy",
        "ecms",
        "--out",
        s(&out),
    ]);
    let sm = read_json(&out.join("summary.json"));
    assert_eq!(sm["completed"], true, "{sm}");
    assert_eq!(sm["steps"], 1369);
    assert_eq!(sm["strategy"], "ecms");
    assert_eq!(sm["run_kind"], "ecms");
    assert_eq!(sm["reference_feeding"], "input_derivatives");
    let f = |k: &str| {
        sm[k]
            .as_f64()
            .unwrap_or_else(|| panic!("{k} missing in {sm}"))
    };
    let cycle = hevsim_powertrain::DriveCycle::builtin("udds").unwrap();
    assert!(
        (f("distance_m") / cycle.distance() - 1.0).abs() < 0.01,
        "{sm}"
    );
    let mpg = f("distance_m") / 1609.344 / (f("fuel_g") / 2835.0);
    assert!(
        (f("mpg") - mpg).abs() < 1e-9 * mpg,
        "mpg = distance / fuel: {sm}"
    );
    assert_eq!(f("soc_initial"), 0.6);
    assert!(f("battery_energy_net_j").is_finite());
    assert!(f("max_speed_error_mps") < 2.0 * 0.44704, "{sm}");
    assert!(f("time_within_2mph") > 0.99, "{sm}");

    let (h, rows) = read_csv(&out.join("timeseries.csv"));
    assert_eq!(
        rows.len(),
        1370,
        "one row per communication point including t = 0"
    );
    assert_eq!(&h[..3], ["time", "speed_ref", "vehicle_speed"]);
    for name in [
        "torque_demand",
        "soc",
        "fuel_rate",
        "battery_power",
        "engine_torque",
        "engine_speed",
        "em_torque",
        "em_speed",
        "gear",
        "fuel_mass",
        "distance",
        "em_torque_cmd",
        "reward",
        "episode_return",
    ] {
        assert!(h.iter().any(|c| c == name), "{name} missing from {h:?}");
    }
    let time = column(&h, &rows, "time");
    assert_eq!(time[0], 0.0);
    assert!(time.windows(2).all(|w| w[1] - w[0] == 1.0));
    let fuel = column(&h, &rows, "fuel_mass");
    assert_eq!(*fuel.last().unwrap(), f("fuel_g"));
    // The last row carries the episode's final return (after the controller closed the last transition).
    assert_eq!(
        *column(&h, &rows, "episode_return").last().unwrap(),
        f("episode_return")
    );
    // The reference column is the cycle.
    let r = column(&h, &rows, "speed_ref");
    for (k, v) in r.iter().enumerate() {
        assert_eq!(*v, cycle.speed_at(k as f64));
    }
    // Fuel, SOC and distance are those of the plant library driven by the same commands (the timeseries writes
    // the shortest exact form of each number): the FMU, its parameters and the master's step order add nothing.
    // The library's absolute fuel is checked against the map in powertrain/tests/absolute_fuel.rs.
    let replay = replay_on_library(&cycle, &column(&h, &rows, "em_torque_cmd"));
    for (name, got, want) in [
        ("fuel_g", f("fuel_g"), replay.fuel_mass),
        ("soc_final", f("soc_final"), replay.soc),
        ("distance_m", f("distance_m"), replay.distance),
    ] {
        assert!(
            (got - want).abs() <= 1e-9 * want.abs(),
            "{name}: {got} through the FMUs, {want} from the library with the same commands"
        );
    }
}

/// The plant library (default parameters) driven as the master drives the FMU: at each point `t` the reference
/// `v(t)` with its slope over the step and the controller's command recorded at `t`.
fn replay_on_library(
    cycle: &hevsim_powertrain::DriveCycle,
    commands: &[f64],
) -> hevsim_powertrain::PlantOutputs {
    let mut plant = hevsim_powertrain::Plant::new(
        hevsim_powertrain::PlantParams::default(),
        hevsim_powertrain::Maps::embedded_arc(),
    )
    .unwrap();
    assert!(commands.len() >= cycle.len() - 1, "one command per step");
    for (&t, &cmd) in cycle.time_s[..cycle.len() - 1].iter().zip(commands) {
        let slope = cycle.speed_at(t + 1.0) - cycle.speed_at(t);
        plant.step(t, 1.0, cycle.speed_at(t), slope, cmd).unwrap();
    }
    plant.outputs()
}

#[test]
fn simulate_qlearning_without_table_and_errors_on_flags() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("q");
    hevsim_ok(&["simulate", "--cycle", "hwfet", "--out", s(&out)]);
    let sm = read_json(&out.join("summary.json"));
    assert_eq!(sm["run_kind"], "evaluation");
    assert_eq!(sm["cycle"], "hwfet");
    assert_eq!(sm["qtable_iteration"], 0);
    let e = hevsim_err(&[
        "simulate",
        "--qtable",
        "/nonexistent/q.json",
        "--out",
        s(&out),
    ]);
    assert!(
        e.contains("/nonexistent/q.json") && e.contains("no such Q-table file"),
        "{e}"
    );
    let e = hevsim_err(&[
        "simulate",
        "--set",
        "controller.strategy=ecms",
        "--out",
        s(&out),
    ]);
    assert!(e.contains("--strategy"), "{e}");
    let e = hevsim_err(&["simulate", "--set", "plant.mas=1500", "--out", s(&out)]);
    assert!(e.contains("\"mas\"") && e.contains("\"mass\""), "{e}");
    let e = hevsim_err(&["simulate", "--set", "plant.mass=heavy", "--out", s(&out)]);
    assert!(e.contains("\"heavy\" is not a finite number"), "{e}");
}

#[test]
fn plant_parameters_reach_the_plant() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    hevsim_ok(&["simulate", "--cycle", "hwfet", "--out", s(&a)]);
    hevsim_ok(&[
        "simulate",
        "--cycle",
        "hwfet",
        "--set",
        "plant.soc_init=0.7",
        "--out",
        s(&b),
    ]);
    assert_eq!(read_json(&b.join("summary.json"))["soc_initial"], 0.7);
    assert_eq!(read_json(&a.join("summary.json"))["soc_initial"], 0.6);
}

#[test]
fn evaluate_a_trained_table_on_another_cycle() {
    let dir = tempfile::tempdir().unwrap();
    let train = dir.path().join("train");
    hevsim_ok(&[
        "train",
        "--iterations",
        "2",
        "--seeds",
        "1",
        "--out",
        s(&train),
        "--quiet",
    ]);
    let q = train.join("qtable_seed1.json");
    let before = std::fs::read(&q).unwrap();
    let out = dir.path().join("eval");
    hevsim_ok(&[
        "evaluate",
        "--qtable",
        s(&q),
        "--cycle",
        "wltc",
        "--out",
        s(&out),
    ]);
    let sm = read_json(&out.join("summary.json"));
    assert_eq!(sm["completed"], true);
    assert_eq!(sm["run_kind"], "evaluation");
    assert_eq!(sm["cycle"], "wltc");
    assert_eq!(sm["qtable_iteration"], 2);
    assert_eq!(sm["steps"], 1800);
    assert!(sm["time_within_2mph"].as_f64().unwrap() > 0.95, "{sm}");
    assert_eq!(
        std::fs::read(&q).unwrap(),
        before,
        "learning off: the table is not written"
    );
    let e = hevsim_err(&[
        "evaluate",
        "--qtable",
        s(&dir.path().join("none.json")),
        "--out",
        s(&out),
    ]);
    assert!(e.contains("none.json"), "{e}");
}

#[test]
fn evaluate_takes_the_settings_from_the_table() {
    let dir = tempfile::tempdir().unwrap();
    let train = dir.path().join("train");
    hevsim_ok(&[
        "train",
        "--iterations",
        "1",
        "--seeds",
        "1",
        "--first-seed",
        "4",
        "--warm-start",
        "heuristic",
        "--learning-config",
        "learning",
        "--out",
        s(&train),
        "--quiet",
    ]);
    let q = train.join("qtable_seed4.json");
    let out = dir.path().join("eval");
    // no flag: the table's own configuration (36 actions), warm start and seed
    hevsim_ok(&["evaluate", "--qtable", s(&q), "--out", s(&out)]);
    let sm = read_json(&out.join("summary.json"));
    assert_eq!(sm["completed"], true, "{sm}");
    assert_eq!(sm["run_kind"], "evaluation");
    assert_eq!(sm["warm_start"], "heuristic");
    assert_eq!(sm["qtable_iteration"], 1);
    // agreeing settings are fine, and give the same run
    let agree = dir.path().join("agree");
    hevsim_ok(&[
        "evaluate",
        "--qtable",
        s(&q),
        "--set",
        "controller.learning_config=learning",
        "--set",
        "controller.gamma=0.90",
        "--out",
        s(&agree),
    ]);
    let sa = read_json(&agree.join("summary.json"));
    assert_eq!(sa["fuel_g"], sm["fuel_g"]);
    assert_eq!(sa["episode_return"], sm["episode_return"]);
    // a conflicting one is an error naming both values
    for (set, ours, theirs) in [
        (
            "controller.learning_config=paper",
            "learning_config=paper",
            "learning_config = learning",
        ),
        ("controller.gamma=1", "gamma=1", "gamma = 0.9"),
    ] {
        let e = hevsim_err(&[
            "evaluate",
            "--qtable",
            s(&q),
            "--set",
            set,
            "--out",
            s(&dir.path().join("bad")),
        ]);
        assert!(
            e.contains(ours) && e.contains(theirs) && e.contains("qtable_seed4.json"),
            "{e}"
        );
    }
}

#[test]
fn adaptive_and_predictive_ecms_run_through_the_fmu() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut args = vec!["simulate", "--cycle", "udds", "--out", s(&out)];
        args.extend_from_slice(extra);
        hevsim_ok(&args);
        read_json(&out.join("summary.json"))
    };
    let aecms = run("aecms", &["--strategy", "aecms"]);
    let pecms = run("pecms", &["--strategy", "pecms"]);
    let again = run("pecms2", &["--strategy", "pecms"]);
    for (sm, kind) in [(&aecms, "aecms"), (&pecms, "pecms")] {
        assert_eq!(sm["completed"], true, "{sm}");
        assert_eq!(sm["strategy"], kind);
        assert_eq!(sm["run_kind"], kind, "{sm}");
        assert!(sm["time_within_2mph"].as_f64().unwrap() > 0.99, "{sm}");
        let soc = sm["soc_final"].as_f64().unwrap();
        assert!((soc - 0.6).abs() < 0.05, "charge sustained: {sm}");
    }
    assert_eq!(again["fuel_g"], pecms["fuel_g"], "deterministic");
    assert_eq!(again["soc_final"], pecms["soc_final"]);
    assert_ne!(
        pecms["fuel_g"], aecms["fuel_g"],
        "the prediction changes the run"
    );
    // with both horizons 0 the prediction is the observation: adaptive ECMS exactly
    let zero = run(
        "pecms0",
        &[
            "--strategy",
            "pecms",
            "--set",
            "controller.pecms_speed_horizon=0",
            "--set",
            "controller.pecms_demand_horizon=0",
        ],
    );
    assert_eq!(zero["fuel_g"], aecms["fuel_g"]);
    assert_eq!(zero["soc_final"], aecms["soc_final"]);
    // a parameter out of its declared range is refused, naming it
    let e = hevsim_err(&[
        "simulate",
        "--strategy",
        "pecms",
        "--set",
        "controller.pecms_speed_horizon=-1",
        "--out",
        s(&dir.path().join("bad")),
    ]);
    assert!(e.contains("pecms_speed_horizon"), "{e}");
}

/// The step loop allocates nothing: a whole episode allocates the same on a 20 s cycle as on UDDS.
#[test]
fn episode_allocations_do_not_grow_with_steps() {
    let sys = LoadedSystem::load(&SystemSpec {
        plant: plant_fmu(),
        controller: controller_fmu(),
        ..SystemSpec::default()
    })
    .unwrap();
    let mut system = sys.instantiate("").unwrap();
    let setup = ControllerSetup {
        strategy: "qlearning".into(),
        warm_start: "cold".into(),
        learning: "off".into(),
        seed: 1,
        qtable_path: String::new(),
    };
    let short =
        hevsim_powertrain::DriveCycle::from_csv_str("short", "time_s,speed_mps\n0,0\n10,5\n20,0\n")
            .unwrap();
    let feeds = [
        ReferenceFeed::new(&short, STEP).unwrap(),
        ReferenceFeed::new(&reference::load_cycle("udds").unwrap(), STEP).unwrap(),
    ];
    let mut counts = Vec::new();
    for feed in &feeds {
        system.run_episode(feed, &setup, None).unwrap(); // warm-up
        let (ep, n) =
            counting_alloc::allocations_of(|| system.run_episode(feed, &setup, None).unwrap());
        assert_eq!(ep.steps, feed.steps);
        counts.push(n);
    }
    assert_eq!(
        counts[0], counts[1],
        "allocations per episode: 20 steps {} vs 1369 steps {}",
        counts[0], counts[1]
    );
}

/// A car too weak to follow the cycle (the driver's full pedal asks a tenth of the usual torque) is flagged in
/// summary.json and on the terminal line; the same run with the usual car is not.
#[test]
fn a_run_forced_off_the_trace_is_flagged() {
    let dir = tempfile::tempdir().unwrap();
    let (weak, normal) = (dir.path().join("weak"), dir.path().join("normal"));
    let run = |out: &std::path::Path, extra: &[&str]| {
        let mut a = vec![
            "simulate",
            "--cycle",
            "udds",
            "--strategy",
            "ecms",
            "--out",
            s(out),
        ];
        a.extend_from_slice(extra);
        String::from_utf8_lossy(&hevsim_ok(&a).stdout).to_string()
    };
    let line = run(&weak, &["--set", "plant.torque_ref=40"]);
    let sm = read_json(&weak.join("summary.json"));
    let q = &sm["drive_quality"];
    assert_eq!(q["trace_followed"], false, "{q}");
    assert!(q["long_excursions"].as_u64().unwrap() >= 1, "{q}");
    assert!(q["longest_excursion_s"].as_f64().unwrap() >= 2.0, "{q}");
    // Falling behind drives less distance than the cycle.
    assert!(q["distance_rating_pct"].as_f64().unwrap() < 0.0, "{q}");
    assert!(line.contains("TRACE NOT FOLLOWED ("), "{line}");

    let line = run(&normal, &[]);
    let q = &read_json(&normal.join("summary.json"))["drive_quality"];
    assert_eq!(q["trace_followed"], true, "{q}");
    assert_eq!(q["excursions"], 0, "{q}");
    assert!(q["rmsse_kmh"].as_f64().unwrap() < 2.0, "{q}");
    assert_eq!(q["samples"], 1370, "{q}");
    assert!(line.trim_end().ends_with("trace followed"), "{line}");
}

/// A powertrain constant set on our plant is set on our controller too (its ECMS models the plant that runs),
/// unless the controller's own is set.
#[test]
fn the_controller_models_the_plant_as_it_is_set() {
    let dir = tempfile::tempdir().unwrap();
    let fuel = |name: &str, sets: &[&str]| -> f64 {
        let out = dir.path().join(name);
        let mut a = vec![
            "simulate",
            "--cycle",
            "udds",
            "--strategy",
            "pecms",
            "--out",
            s(&out),
        ];
        for x in sets {
            a.extend_from_slice(&["--set", x]);
        }
        hevsim_ok(&a);
        read_json(&out.join("summary.json"))["fuel_g"]
            .as_f64()
            .unwrap()
    };
    let plant_only = fuel("plant", &["plant.arbitration=follow"]);
    let both = fuel(
        "both",
        &["plant.arbitration=follow", "controller.arbitration=follow"],
    );
    let mismatched = fuel(
        "mismatched",
        &["plant.arbitration=follow", "controller.arbitration=hold"],
    );
    assert_eq!(plant_only, both);
    assert_ne!(plant_only, mismatched, "the controller's own setting wins");
}
