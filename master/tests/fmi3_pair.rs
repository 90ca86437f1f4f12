//! The master runs FMI 3.0 FMUs as it runs FMI 2.0 ones: the FMI 3.0 pair, and each mixed pair, give the FMI 2.0
//! pair's run bit for bit (our FMUs are one binary for both standards; the FMI 3.0 plant takes the reference's
//! slope through its `der(speed_ref)` input); mapping errors, SSP archives and resets work the same.

mod support;

use std::path::PathBuf;

use support::*;

fn fmi3(name: &str) -> PathBuf {
    let p = fmu_dir().join("fmi3").join(name);
    assert!(
        p.is_file(),
        "{} is missing: build the FMUs with `cargo xtask fmus`",
        p.display()
    );
    p
}

#[test]
fn fmi3_and_mixed_pairs_give_the_fmi2_run_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let pairs = [
        ("fmi2", plant_fmu(), controller_fmu()),
        ("fmi3", fmi3("HevPlant.fmu"), fmi3("HevController.fmu")),
        ("plant3", fmi3("HevPlant.fmu"), controller_fmu()),
        ("controller3", plant_fmu(), fmi3("HevController.fmu")),
    ];
    for strategy in ["ecms", "qlearning"] {
        let mut runs = Vec::new();
        for (tag, plant, controller) in &pairs {
            let out = dir.path().join(format!("{strategy}_{tag}"));
            hevsim_ok(&[
                "simulate",
                "--strategy",
                strategy,
                "--charge-balanced",
                "--plant",
                s(plant),
                "--controller",
                s(controller),
                "--out",
                s(&out),
            ]);
            let sm = read_json(&out.join("summary.json"));
            assert_eq!(sm["reference_feeding"], "input_derivatives", "{tag}");
            runs.push((
                *tag,
                std::fs::read(out.join("timeseries.csv")).unwrap(),
                sm["fuel_g"].clone(),
                sm["soc_final"].clone(),
                sm["charge_balanced"].clone(),
            ));
        }
        let (_, ts, fuel, soc, cb) = &runs[0];
        assert!(fuel.as_f64().unwrap() > 50.0);
        for (tag, t, f, so, c) in &runs[1..] {
            assert_eq!(f, fuel, "{strategy} {tag}: fuel");
            assert_eq!(so, soc, "{strategy} {tag}: SOC");
            assert_eq!(
                c, cb,
                "{strategy} {tag}: charge-balanced economy (runs after resets)"
            );
            assert!(t == ts, "{strategy} {tag}: timeseries differ");
        }
    }
}

#[test]
fn fmi3_pair_in_an_ssp_archive_and_mapping_errors() {
    let dir = tempfile::tempdir().unwrap();
    let (plant, controller) = (fmi3("HevPlant.fmu"), fmi3("HevController.fmu"));
    let ssp = dir.path().join("HevSystem3.ssp");
    hevsim_ok(&[
        "export-ssp",
        s(&ssp),
        "--plant",
        s(&plant),
        "--controller",
        s(&controller),
        "--set",
        "plant.mass=1600",
    ]);
    let (a, b) = (dir.path().join("back"), dir.path().join("flags"));
    hevsim_ok(&["simulate", "--system", s(&ssp), "--out", s(&a)]);
    hevsim_ok(&["simulate", "--set", "plant.mass=1600", "--out", s(&b)]);
    assert_eq!(
        read_json(&a.join("summary.json"))["fuel_g"],
        read_json(&b.join("summary.json"))["fuel_g"],
        "the FMI 3.0 pair from its SSP archive runs as the FMI 2.0 pair"
    );
    let e = hevsim_err(&[
        "simulate",
        "--plant",
        s(&plant),
        "--map",
        "speed_ref=speed_rf",
        "--out",
        s(&dir.path().join("x")),
    ]);
    assert!(
        e.contains("speed_rf") && e.contains("speed_ref") && e.contains("fmi3"),
        "{e}"
    );
    let e = hevsim_err(&[
        "simulate",
        "--plant",
        s(&plant),
        "--set",
        "plant.mas=1",
        "--out",
        s(&dir.path().join("y")),
    ]);
    assert!(e.contains("\"mass\""), "{e}");
}

/// An FMI 3.0 plant of our own build whose variables have other names (its modelDescription.xml rewritten: the
/// binary reads value references, not names) runs through `--map` and gives the run of our names bit for bit.
#[test]
fn an_fmi3_plant_with_other_names_runs_through_the_mapping() {
    let dir = tempfile::tempdir().unwrap();
    let renamed = dir.path().join("RenamedPlant.fmu");
    let names = [
        ("vehicle_speed", "v_car"),
        ("soc", "state_of_charge"),
        ("fuel_rate", "fuel_gps"),
        ("em_torque_cmd", "motor_torque_request"),
    ];
    rewrite_fmu(&fmi3("HevPlant.fmu"), &renamed, |name, data| {
        if name != "modelDescription.xml" {
            return Some(data);
        }
        let mut xml = String::from_utf8(data).unwrap();
        for (ours, theirs) in names {
            let (a, b) = (format!("name=\"{ours}\""), format!("name=\"{theirs}\""));
            assert_eq!(
                xml.matches(&a).count(),
                1,
                "{ours} in the FMI 3.0 description"
            );
            xml = xml.replace(&a, &b);
        }
        Some(xml.into_bytes())
    });
    let run = |plant: &std::path::Path, maps: &[String], tag: &str| {
        let out = dir.path().join(tag);
        let mut args = vec![
            "simulate".to_string(),
            "--strategy".into(),
            "ecms".into(),
            "--plant".into(),
            plant.display().to_string(),
            "--out".into(),
            out.display().to_string(),
        ];
        for m in maps {
            args.push("--map".into());
            args.push(m.clone());
        }
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        hevsim_ok(&refs);
        read_json(&out.join("summary.json"))
    };
    let ours = run(&fmi3("HevPlant.fmu"), &[], "ours");
    let maps: Vec<String> = names.iter().map(|(o, t)| format!("{o}={t}")).collect();
    let theirs = run(&renamed, &maps, "theirs");
    assert!(ours["fuel_g"].as_f64().unwrap() > 50.0);
    assert_eq!(theirs["fuel_g"], ours["fuel_g"]);
    assert_eq!(theirs["soc_final"], ours["soc_final"]);
    assert_eq!(theirs["distance_m"], ours["distance_m"]);
    // Without the mapping the renamed plant is refused, naming a signal it lacks.
    let e = hevsim_err(&[
        "simulate",
        "--plant",
        s(&renamed),
        "--out",
        s(&dir.path().join("x")),
    ]);
    assert!(
        e.contains("has no variable")
            && e.contains("--map")
            && names
                .iter()
                .any(|(ours, _)| e.contains(&format!("\"{ours}\""))),
        "{e}"
    );
}
