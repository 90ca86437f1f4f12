//! `hevsim optimal` and `hevsim inspect` do what the README's command table says: the DP bound of a cycle and its
//! decisions replayed through the plant FMU (a reference); an FMU's model description, one line per variable.

mod support;

use support::*;

#[test]
fn optimal_gives_the_bound_and_its_replay_through_the_plant() {
    let dir = tempfile::tempdir().unwrap();
    let cycle = dir.path().join("short.csv");
    let mut csv = String::from("time_s,speed_mps\n");
    for t in 0..=40 {
        let v = match t {
            0..10 => t as f64,
            10..30 => 10.0,
            _ => (10.0 - (t - 30) as f64).max(0.0),
        };
        csv.push_str(&format!("{t},{v}\n"));
    }
    std::fs::write(&cycle, csv).unwrap();
    let out = dir.path().join("dp");
    let o = hevsim_ok(&["optimal", "--cycle", s(&cycle), "--out", s(&out)]);
    let line = String::from_utf8_lossy(&o.stdout);
    assert!(
        line.contains("DP bound on ")
            && line.contains("short.csv")
            && line.contains("mpg corrected")
            && line.contains("replayed through the plant FMU (a reference)"),
        "{line}"
    );
    let sm = read_json(&out.join("summary.json"));
    for part in ["model", "replay"] {
        let m = &sm[part];
        assert!(m["corrected_mpg"].as_f64().unwrap() > 0.0, "{part}: {m}");
        assert_eq!(m["trace_followed"], true, "{part}: {m}");
    }
    // The bound is charge-sustaining by construction: |SOC_N − SOC_0| ≤ 0.005 (the terminal constraint).
    let model = &sm["model"];
    let dsoc = model["soc_final"].as_f64().unwrap() - model["soc_initial"].as_f64().unwrap();
    assert!(dsoc.abs() <= 0.005, "{model}");
    // The bound is computed on the trace driven exactly: its distance is the trace's, 300 m.
    assert!(
        (model["distance_m"].as_f64().unwrap() - 300.0).abs() < 1e-6,
        "{model}"
    );
    // The DP's decisions, one row per step.
    let (h, rows) = read_csv(&out.join("dp_controls.csv"));
    assert_eq!(h, ["time_s", "em_torque_nm", "soc", "gear", "fuel_g_cum"]);
    assert!(rows.len() >= 40, "{} rows", rows.len());
}

#[test]
fn inspect_prints_the_model_description() {
    let o = hevsim_ok(&["inspect", s(&plant_fmu())]);
    let text = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert!(
        lines[0].starts_with("HevPlant (modelIdentifier HevPlant, FMI 2.0, guid {"),
        "{text}"
    );
    assert!(text.contains("interpolates inputs true"), "{text}");
    // Every signal of the README's table, with its causality and unit.
    for (name, causality, unit) in [
        ("speed_ref", "input", Some("[m/s]")),
        ("em_torque_cmd", "input", Some("[N.m]")),
        ("vehicle_speed", "output", Some("[m/s]")),
        ("torque_demand", "output", Some("[N.m]")),
        ("soc", "output", None),
        ("fuel_rate", "output", Some("[g/s]")),
        ("battery_power", "output", Some("[W]")),
        ("engine_torque", "output", Some("[N.m]")),
        ("engine_speed", "output", Some("[rad/s]")),
        ("em_torque", "output", Some("[N.m]")),
        ("em_speed", "output", Some("[rad/s]")),
        ("gear", "output", None),
        ("fuel_mass", "output", Some("[g]")),
        ("distance", "output", Some("[m]")),
    ] {
        let line = lines
            .iter()
            .find(|l| l.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("no line for {name}: {text}"));
        assert!(line.contains(causality), "{line}");
        if let Some(u) = unit {
            assert!(line.contains(u), "{line}");
        }
    }
    let mass = lines
        .iter()
        .find(|l| l.trim_start().starts_with("mass "))
        .unwrap();
    assert!(
        mass.contains("parameter") && mass.contains("[kg]") && mass.contains("start=1636"),
        "{mass}"
    );

    let o = hevsim_ok(&["inspect", s(&controller_fmu())]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.starts_with("HevController (modelIdentifier HevController"),
        "{text}"
    );
    assert!(text.contains("variable step false"), "{text}");
    for input in [
        "vehicle_speed",
        "torque_demand",
        "soc",
        "fuel_rate",
        "battery_power",
    ] {
        assert!(
            text.lines()
                .any(|l| l.split_whitespace().next() == Some(input) && l.contains("input")),
            "{input}: {text}"
        );
    }
}
