//! A plant that differs from the nominal one: its DP bound is computed on its own maps and parameters, bad variants
//! are refused naming the value, a plant that is not ours has no bound unless a model is named, and what the
//! controller is told of the plant (`--controller-model`).

mod support;

use std::path::{Path, PathBuf};

use hevsim::fmi::{Fmu, InstanceOptions};
use hevsim::system::params::Value;
use hevsim::system::plant_model::ControllerModel;
use hevsim::system::{LoadedSystem, SystemSpec};
use support::*;

fn variant(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../data/maps-variants")
        .join(name)
}

fn shipped_maps() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/maps")
}

/// The DP bound of UDDS (model, corrected mpg) for the plant the extra arguments describe.
fn dp_bound(out: &Path, extra: &[&str]) -> f64 {
    let mut a = vec!["optimal", "--cycle", "udds", "--out", s(out)];
    a.extend_from_slice(extra);
    hevsim_ok(&a);
    let sm = read_json(&out.join("summary.json"));
    assert_eq!(sm["model"]["trace_followed"], true, "{sm}");
    assert_eq!(
        sm["model"]["nec_flag"], false,
        "the DP is charge-sustaining: {sm}"
    );
    sm["model"]["corrected_mpg"].as_f64().unwrap()
}

/// The charge-balanced UDDS economy of `strategy` on the plant the extra arguments describe; the run followed the
/// trace.
fn balanced(out: &Path, strategy: &str, extra: &[&str]) -> f64 {
    let mut a = vec![
        "simulate",
        "--cycle",
        "udds",
        "--strategy",
        strategy,
        "--charge-balanced",
        "--out",
        s(out),
    ];
    a.extend_from_slice(extra);
    hevsim_ok(&a);
    let sm = read_json(&out.join("summary.json"));
    let cb = &sm["charge_balanced"];
    for r in cb["runs"].as_array().unwrap() {
        assert_eq!(r["trace_followed"], true, "{strategy}: {sm}");
    }
    cb["mpg"].as_f64().unwrap()
}

#[test]
fn the_bound_of_a_plant_with_other_maps_is_its_own_and_no_causal_controller_beats_it() {
    let dir = tempfile::tempdir().unwrap();
    let maps = variant("other-engine");
    let set = format!("plant.maps_dir={}", maps.display());
    let shipped = dp_bound(&dir.path().join("dp_shipped"), &[]);
    let other = dp_bound(&dir.path().join("dp_other"), &["--set", &set]);
    assert!(
        (other - shipped).abs() > 0.5,
        "the other engine's bound {other} mpg should not be the shipped maps' {shipped} mpg"
    );
    // The same bound from the model named explicitly (the folder, the default vehicle's constants).
    let named = dp_bound(
        &dir.path().join("dp_named"),
        &["--set", &set, "--plant-model", s(&maps)],
    );
    assert_eq!(named, other);
    // Our plant FMU repacked with those maps in its resources: its own maps are its bound.
    let repacked = dir.path().join("HevPlant.fmu");
    rewrite_fmu(&plant_fmu(), &repacked, |name, bytes| {
        match name.strip_prefix("resources/") {
            Some(f) if maps.join(f).is_file() => Some(std::fs::read(maps.join(f)).unwrap()),
            _ => Some(bytes),
        }
    });
    let own = dp_bound(&dir.path().join("dp_repacked"), &["--plant", s(&repacked)]);
    assert_eq!(
        own, other,
        "the repacked plant's bound is that of its resources"
    );
    for strategy in ["ecms", "aecms", "pecms"] {
        for model in ["nominal", "plant"] {
            let mpg = balanced(
                &dir.path().join(format!("{strategy}_{model}")),
                strategy,
                &["--set", &set, "--controller-model", model],
            );
            assert!(
                mpg <= other,
                "{strategy} (--controller-model {model}): {mpg} mpg charge-balanced above the DP bound {other} mpg"
            );
        }
    }
}

#[test]
fn bad_variant_parameters_are_refused_naming_the_value() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let run = |set: &str| {
        hevsim_err(&[
            "simulate",
            "--cycle",
            "udds",
            "--strategy",
            "aecms",
            "--set",
            set,
            "--out",
            s(&out),
        ])
    };
    let e = run("plant.battery_resistance_scale=-1");
    assert!(
        e.contains("battery_resistance_scale") && e.contains("-1"),
        "{e}"
    );
    let e = run("plant.maps_dir=/nonexistent");
    assert!(e.contains("maps_dir") && e.contains("/nonexistent"), "{e}");

    // A malformed map file: the error names the file, its line and column.
    let bad = dir.path().join("bad-maps");
    std::fs::create_dir(&bad).unwrap();
    for f in std::fs::read_dir(variant("other-em")).unwrap() {
        let f = f.unwrap().path();
        std::fs::copy(&f, bad.join(f.file_name().unwrap())).unwrap();
    }
    let file = bad.join("em_efficiency_map.csv");
    let text = std::fs::read_to_string(&file).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    let loss = header.iter().position(|h| *h == "p_loss_w").unwrap();
    let mut cells: Vec<String> = lines[6].split(',').map(str::to_string).collect();
    cells[loss] = "lots".into();
    lines[6] = cells.join(",");
    std::fs::write(&file, lines.join("\n") + "\n").unwrap();
    let e = run(&format!("plant.maps_dir={}", bad.display()));
    assert!(
        e.contains("em_efficiency_map.csv") && e.contains("line 7") && e.contains("p_loss_w"),
        "{e}"
    );

    // The plant FMU itself refuses the folder with fmi2Error and a logged message naming the file and line.
    let fmu = Fmu::load(plant_fmu()).unwrap();
    let vr = fmu
        .description()
        .variable("maps_dir")
        .unwrap()
        .value_reference;
    let mut plant = fmu
        .instantiate_with(
            "plant",
            &InstanceOptions {
                logging_on: true,
                ..InstanceOptions::default()
            },
        )
        .unwrap();
    let e = plant
        .set_string(&[vr], &[&bad.display().to_string()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("em_efficiency_map.csv") && e.contains("line 7"),
        "{e}"
    );
    let e = plant
        .set_string(&[vr], &["/nonexistent"])
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent"), "{e}");
    // A good folder is accepted.
    plant
        .set_string(&[vr], &[&variant("other-em").display().to_string()])
        .unwrap();
    let r = fmu
        .description()
        .variable("battery_resistance_scale")
        .unwrap()
        .value_reference;
    assert!(plant.set_real(&[r], &[-1.0]).is_err());
    plant.set_real(&[r], &[1.5]).unwrap();
}

#[test]
fn a_third_party_plant_has_no_bound_unless_a_model_is_named() {
    let car = third_party_car();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("dp");
    let mut a = vec![
        "optimal",
        "--cycle",
        "udds",
        "--plant",
        s(&car),
        "--out",
        s(&out),
    ];
    a.extend_from_slice(CAR_MAP);
    let e = hevsim_err(&a);
    assert!(
        e.contains("no quasi-static model") && e.contains("--plant-model"),
        "{e}"
    );
    // A TOML model: our default vehicle with a heavier body, on the shipped maps.
    let model = dir.path().join("car_model.toml");
    std::fs::write(
        &model,
        format!(
            "maps = {:?}\n[params]\nmass = 1500.0\n",
            shipped_maps().display().to_string()
        ),
    )
    .unwrap();
    let mut ok = a.clone();
    ok.extend_from_slice(&["--plant-model", s(&model)]);
    hevsim_ok(&ok);
    let sm = read_json(&out.join("summary.json"));
    assert!(sm["model"]["corrected_mpg"].as_f64().unwrap() > 0.0, "{sm}");
    // A model file with a name that is not a plant parameter is refused, naming it.
    std::fs::write(&model, "maps = \"x\"\n[params]\nmas = 1500.0\n").unwrap();
    let e = hevsim_err(&ok);
    assert!(e.contains("params.mas") && e.contains("mass"), "{e}");
}

fn controller_setting(sys: &LoadedSystem, name: &str) -> Option<Value> {
    sys.controller_assignments()
        .iter()
        .rev()
        .find(|a| a.name == name)
        .map(|a| a.value.clone())
}

#[test]
fn the_controller_keeps_the_nominal_model_unless_told_otherwise() {
    let other_em = variant("other-em").display().to_string();
    let spec = |model: ControllerModel, controller: &[(&str, &str)]| SystemSpec {
        plant: plant_fmu(),
        controller: controller_fmu(),
        plant_params: [
            ("em_mech_efficiency", "0.9"),
            ("arbitration", "follow"),
            ("mass", "1936"),
            ("maps_dir", other_em.as_str()),
        ]
        .iter()
        .map(|(n, v)| (n.to_string(), v.to_string()))
        .collect(),
        controller_params: controller
            .iter()
            .map(|(n, v)| (n.to_string(), v.to_string()))
            .collect(),
        controller_model: model,
        ..SystemSpec::default()
    };
    // Nominal: only the modelling modes reach the controller.
    let sys = LoadedSystem::load(&spec(ControllerModel::Nominal, &[])).unwrap();
    assert_eq!(
        controller_setting(&sys, "arbitration"),
        Some(Value::String("follow".into()))
    );
    for n in ["em_mech_efficiency", "maps_dir", "cell_capacity", "mass"] {
        assert_eq!(controller_setting(&sys, n), None, "{n}");
    }
    // Plant: every powertrain constant and the plant's maps folder; `mass` is the plant's own (not shared).
    let sys = LoadedSystem::load(&spec(ControllerModel::Plant, &[])).unwrap();
    assert_eq!(
        controller_setting(&sys, "em_mech_efficiency"),
        Some(Value::Real(0.9))
    );
    assert_eq!(
        controller_setting(&sys, "cell_capacity"),
        Some(Value::Real(6.5))
    );
    assert_eq!(
        controller_setting(&sys, "maps_dir"),
        Some(Value::String(other_em.clone()))
    );
    assert_eq!(controller_setting(&sys, "mass"), None);
    // The controller's own setting wins.
    let sys = LoadedSystem::load(&spec(
        ControllerModel::Plant,
        &[("em_mech_efficiency", "0.95")],
    ))
    .unwrap();
    assert_eq!(
        controller_setting(&sys, "em_mech_efficiency"),
        Some(Value::Real(0.95))
    );

    // The FMU run: a plant of lower EM efficiency, with the controller told (plant) or not (nominal); the system
    // file's controller_model does what the flag does.
    let dir = tempfile::tempdir().unwrap();
    let fuel = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut a = vec![
            "simulate",
            "--cycle",
            "udds",
            "--strategy",
            "ecms",
            "--out",
            s(&out),
        ];
        a.extend_from_slice(extra);
        hevsim_ok(&a);
        read_json(&out.join("summary.json"))["fuel_g"]
            .as_f64()
            .unwrap()
    };
    let set = ["--set", "plant.em_mech_efficiency=0.9"];
    let nominal = fuel("nominal", &set);
    let plant = fuel(
        "plant",
        &[&set[..], &["--controller-model", "plant"]].concat(),
    );
    assert_ne!(nominal, plant);
    let file = dir.path().join("system.json");
    std::fs::write(
        &file,
        r#"{"controller_model": "plant", "plant_parameters": {"em_mech_efficiency": 0.9}}"#,
    )
    .unwrap();
    assert_eq!(fuel("file", &["--system", s(&file)]), plant);
    assert_eq!(
        fuel(
            "flag_wins",
            &["--system", s(&file), "--controller-model", "nominal"]
        ),
        nominal
    );
}
