//! `--charge-balanced` on plants that are not ours: through a parameter mapping of the initial SOC (a pythonfmu
//! plant whose initial SOC is `soc0_pct`, in percent), and by back-to-back repeats in one continuous run for a plant
//! whose initial SOC cannot be set; the errors of a bad parameter mapping.

mod support;

use serde_json::Value;
use support::*;

fn num(v: &Value, k: &str) -> f64 {
    v[k].as_f64()
        .unwrap_or_else(|| panic!("{k} missing or not a number in {v}"))
}

fn mpg(distance_m: f64, fuel_g: f64) -> f64 {
    distance_m / 1609.344 / (fuel_g / 2835.0)
}

fn nec_fraction(r: &Value) -> f64 {
    num(&r["economy"], "nec_fraction")
}

fn not_checked(v: &Value) -> Vec<String> {
    v["not_checked"]
        .as_array()
        .unwrap_or_else(|| panic!("not_checked missing in {v}"))
        .iter()
        .map(|x| x.as_str().unwrap().to_string())
        .collect()
}

fn car_run(car: &std::path::Path, out: &std::path::Path, extra: &[&str]) -> (Value, String) {
    let mut a = vec![
        "simulate",
        "--plant",
        s(car),
        "--out",
        s(out),
        "--charge-balanced",
    ];
    a.extend_from_slice(CAR_MAP);
    a.extend_from_slice(extra);
    let o = hevsim_ok(&a);
    (
        read_json(&out.join("summary.json")),
        String::from_utf8_lossy(&o.stdout).into_owned(),
    )
}

#[test]
fn charge_balance_through_a_parameter_mapping() {
    let car = third_party_car_soc();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("soc");
    let (sm, line) = car_run(
        &car,
        &out,
        &["--strategy", "aecms", "--map", "soc_init=soc0_pct*100"],
    );
    let cb = &sm["charge_balanced"];
    let method = cb["method"].as_str().unwrap();
    assert!(
        method == "j1711_regression" || method == "repeat_until_sustaining",
        "the initial-SOC methods: {cb}"
    );
    assert!(line.contains(&format!("({method}")), "{line}");
    // The plan's SOCs reached the plant as percent: each run starts where its soc0_pct put it.
    let runs = cb["runs"].as_array().unwrap();
    for (r, soc) in runs.iter().zip([0.57, 0.6, 0.63]) {
        assert!((num(r, "soc_initial") - soc).abs() < 1e-12, "{r}");
    }
    assert_eq!(runs.len(), 3);
    let fuel = num(cb, "fuel_g");
    assert!(fuel > 0.0);
    assert!(
        (num(cb, "mpg") - mpg(num(cb, "distance_m"), fuel)).abs() < 1e-9 * num(cb, "mpg"),
        "{cb}"
    );
    if method == "repeat_until_sustaining" {
        let reps = cb["repeats"].as_array().unwrap();
        let k = cb["sustaining_repeat"].as_u64().unwrap() as usize;
        assert_eq!(k, reps.len());
        assert!(nec_fraction(&reps[k - 1]).abs() <= 0.01, "{cb}");
        assert_eq!(fuel, num(&reps[k - 1]["economy"], "fuel_g"));
    }
    // The figure names what it could not check, and does not claim the SOC was not settable.
    let nc = not_checked(cb);
    assert!(nc.iter().any(|n| n.starts_with("battery energy")), "{nc:?}");
    assert!(nc.iter().any(|n| n.starts_with("SOC window")), "{nc:?}");
    assert!(!nc.iter().any(|n| n.contains("not settable")), "{nc:?}");
    assert!(line.contains("not checked: battery energy"), "{line}");

    // `--set plant.soc_init` goes through the mapping too: the run starts at 0.55.
    let out2 = dir.path().join("set");
    let mut a = vec!["simulate", "--plant", s(&car), "--out", s(&out2)];
    a.extend_from_slice(CAR_MAP);
    a.extend_from_slice(&[
        "--map",
        "soc_init=soc0_pct*100",
        "--set",
        "plant.soc_init=0.55",
    ]);
    hevsim_ok(&a);
    let soc = num(&read_json(&out2.join("summary.json")), "soc_initial");
    assert!((soc - 0.55).abs() < 1e-12, "{soc}");
}

#[test]
fn a_system_file_maps_parameters_under_connections() {
    let car = third_party_car_soc();
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(&car, dir.path().join("car.fmu")).unwrap();
    let system = dir.path().join("system.json");
    std::fs::write(
        &system,
        r#"{
  "plant": "car.fmu",
  "connections": {
    "speed_ref": "v_ref_kmh", "em_torque_cmd": "motor_torque", "vehicle_speed": "speed_kmh",
    "torque_demand": "driver_torque", "soc": "state_of_charge", "fuel_rate": "fuel_gps",
    "battery_power": {"name": "pbatt_kw", "factor": 0.001},
    "soc_init": {"name": "soc0_pct", "factor": 100}
  },
  "plant_parameters": {"soc_init": 0.52}
}"#,
    )
    .unwrap();
    let out = dir.path().join("out");
    hevsim_ok(&["simulate", "--system", s(&system), "--out", s(&out)]);
    let sm = read_json(&out.join("summary.json"));
    assert!((num(&sm, "soc_initial") - 0.52).abs() < 1e-12, "{sm}");
    assert_eq!(
        sm["plant_record"]["parameters"]["soc_init"], "0.52",
        "as the user gave it"
    );
}

#[test]
fn back_to_back_repeats_when_the_initial_soc_cannot_be_set() {
    let car = third_party_car();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b2b");
    // The cold table's constant assist drains the pack: several repeats walk it down to the plant's floor.
    let (sm, line) = car_run(&car, &out, &[]);
    let cb = &sm["charge_balanced"];
    assert_eq!(cb["method"], "back_to_back", "{cb}");
    assert!(line.contains("back_to_back, repeat"), "{line}");
    assert!(cb["runs"].as_array().unwrap().is_empty() && cb["regression"].is_null());
    let reps = cb["repeats"].as_array().unwrap();
    let k = cb["sustaining_repeat"]
        .as_u64()
        .expect("a sustaining repeat") as usize;
    assert_eq!(k, reps.len());
    assert!(k >= 2, "the first repeat drains the pack: {cb}");
    // One continuous run: each repeat starts exactly where the previous one ended, and the first is the run itself.
    for w in reps.windows(2) {
        assert_eq!(num(&w[1], "soc_initial"), num(&w[0], "soc_final"), "{cb}");
    }
    assert_eq!(num(&reps[0], "soc_initial"), num(&sm, "soc_initial"));
    assert_eq!(num(&reps[0]["economy"], "fuel_g"), num(&sm, "fuel_g"));
    // Each repeat's totals are its own (the plant's odometer and fuel counter run on from repeat to repeat).
    for r in reps {
        let d = num(&r["economy"], "distance_m");
        assert!((d - num(&sm, "distance_m")).abs() < 0.01 * d, "{r}");
    }
    // The scored repeat is the first charge-sustaining one (|NEC| <= 1 % of its fuel energy, J1711).
    assert!(nec_fraction(&reps[k - 1]).abs() <= 0.01, "{cb}");
    assert!(reps[..k - 1].iter().all(|r| nec_fraction(r).abs() > 0.01));
    let last = &reps[k - 1]["economy"];
    assert_eq!(num(cb, "fuel_g"), num(last, "fuel_g"));
    assert_eq!(num(cb, "distance_m"), num(last, "distance_m"));
    assert!(
        (num(cb, "mpg") - mpg(num(cb, "distance_m"), num(cb, "fuel_g"))).abs()
            < 1e-9 * num(cb, "mpg")
    );
    assert_eq!(cb["trace_followed"], reps[k - 1]["trace_followed"]);
    let nc = not_checked(cb);
    assert!(
        nc.iter()
            .any(|n| n.starts_with("initial SOC not settable") && n.contains("soc_init")),
        "{nc:?}"
    );
    assert!(
        line.contains("not checked:") && line.contains("initial SOC not settable"),
        "{line}"
    );
}

#[test]
fn back_to_back_on_our_plant_when_told_it_has_no_initial_soc() {
    // `--map soc_init=` says the plant has no such parameter: our plant then gets the back-to-back method, whose
    // first repeat is the run itself bit for bit.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ours");
    let o = hevsim_ok(&[
        "simulate",
        "--strategy",
        "aecms",
        "--cycle",
        "hwfet",
        "--map",
        "soc_init=",
        "--charge-balanced",
        "--out",
        s(&out),
    ]);
    let sm = read_json(&out.join("summary.json"));
    let cb = &sm["charge_balanced"];
    assert_eq!(cb["method"], "back_to_back", "{cb}");
    let reps = cb["repeats"].as_array().unwrap();
    assert_eq!(num(&reps[0]["economy"], "fuel_g"), num(&sm, "fuel_g"));
    assert_eq!(num(&reps[0], "soc_final"), num(&sm, "soc_final"));
    let k = cb["sustaining_repeat"].as_u64().unwrap() as usize;
    assert!(nec_fraction(&reps[k - 1]).abs() <= 0.01, "{cb}");
    assert!(
        not_checked(&sm).is_empty(),
        "our plant's own figures check everything"
    );
    let line = String::from_utf8_lossy(&o.stdout);
    assert!(
        line.contains("initial SOC not settable (--map soc_init="),
        "{line}"
    );
}

#[test]
fn bad_parameter_mappings_name_the_variable_and_value() {
    let car = third_party_car_soc();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x");
    let run = |m: &str| {
        let mut a = vec!["simulate", "--plant", s(&car), "--out", s(&out)];
        a.extend_from_slice(CAR_MAP);
        a.extend_from_slice(&["--map", m]);
        hevsim_err(&a)
    };
    let e = run("soc_init=soc0_pctt*100");
    assert!(
        e.contains("\"soc0_pctt\"")
            && e.contains("did you mean \"soc0_pct\"")
            && e.contains("soc_init"),
        "{e}"
    );
    let e = run("soc_init=speed_kmh");
    assert!(
        e.contains("\"speed_kmh\"") && e.contains("causality output") && e.contains("parameter"),
        "{e}"
    );
    let e = run("soc_innit=soc0_pct");
    assert!(
        e.contains("signal or parameter names") && e.contains("did you mean \"soc_init\""),
        "{e}"
    );
    // On our plant: an Integer parameter, and a factor that puts the value outside the declared range.
    let e = hevsim_err(&[
        "simulate",
        "--map",
        "soc_init=cells_series",
        "--out",
        s(&out),
    ]);
    assert!(
        e.contains("\"cells_series\"") && e.contains("Integer") && e.contains("Real"),
        "{e}"
    );
    let e = hevsim_err(&[
        "simulate",
        "--cycle",
        "hwfet",
        "--map",
        "soc_init=soc_init*100",
        "--charge-balanced",
        "--out",
        s(&out),
    ]);
    assert!(
        e.contains("our soc_init = 0.57 is soc_init = 56.99")
            && e.contains("declared range [0, 1]"),
        "{e}"
    );
}
