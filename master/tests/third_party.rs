//! A plant FMU made by another tool (pythonfmu; its own names, km/h and kW, no input derivatives) swapped in for
//! HevPlant.fmu and run with HevController.fmu through a mapping; its mid-run failure; fmpy reading our CSV.

mod support;

use std::process::Command;

use support::*;

fn car_args<'a>(car: &'a str, out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec!["simulate", "--plant", car, "--out", out];
    a.extend_from_slice(CAR_MAP);
    a.extend_from_slice(extra);
    a
}

fn check_car_run(out: &std::path::Path) {
    let sm = read_json(&out.join("summary.json"));
    assert_eq!(sm["completed"], true, "{sm}");
    assert_eq!(
        sm["reference_feeding"], "end_of_step",
        "pythonfmu FMUs cannot interpolate inputs"
    );
    assert_eq!(sm["steps"], 1369);
    assert!(sm["time_within_2mph"].as_f64().unwrap() > 0.95, "{sm}");
    assert!(sm["fuel_g"].as_f64().unwrap() > 50.0, "{sm}");
    let (h, rows) = read_csv(&out.join("timeseries.csv"));
    assert_eq!(
        h,
        [
            "time",
            "speed_ref",
            "vehicle_speed",
            "torque_demand",
            "soc",
            "fuel_rate",
            "battery_power",
            "fuel_mass",
            "distance",
            "em_torque_cmd",
            "reward",
            "episode_return"
        ],
        "our names, only the connected variables"
    );
    // km/h came back as m/s: UDDS peaks at 25.35 m/s (91.2 km/h).
    let v = column(&h, &rows, "vehicle_speed");
    let vmax = v.iter().copied().fold(0.0, f64::max);
    assert!((vmax - 25.35).abs() < 1.0, "max vehicle_speed {vmax} m/s");
    // kW came back as W (the cold table commands 65.8 N.m: kilowatts at speed, not single digits).
    let p = column(&h, &rows, "battery_power");
    let pmax = p.iter().map(|x| x.abs()).fold(0.0, f64::max);
    assert!(
        pmax > 1000.0 && pmax < 200e3,
        "max |battery_power| {pmax} W"
    );
    let d = column(&h, &rows, "distance");
    assert_eq!(*d.last().unwrap(), sm["distance_m"].as_f64().unwrap());
}

#[test]
fn third_party_plant_through_map_flags() {
    let car = third_party_car();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("car");
    let o = hevsim_ok(&car_args(s(&car), s(&out), &[]));
    let err = stderr(&o);
    assert!(
        err.contains("does not interpolate inputs"),
        "the feeding is logged: {err}"
    );
    check_car_run(&out);
}

#[test]
fn third_party_plant_through_a_system_file() {
    let car = third_party_car();
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(&car, dir.path().join("car.fmu")).unwrap();
    let system = dir.path().join("system.json");
    std::fs::write(
        &system,
        r#"{
  "plant": "car.fmu",
  "connections": {
    "speed_ref": "v_ref_kmh",
    "em_torque_cmd": "motor_torque",
    "vehicle_speed": "speed_kmh",
    "torque_demand": "driver_torque",
    "soc": "state_of_charge",
    "fuel_rate": "fuel_gps",
    "battery_power": {"name": "pbatt_kw", "factor": 0.001},
    "fuel_mass": "fuel_total_g",
    "distance": "odometer_m"
  },
  "plant_parameters": {"mass_kg": 1500}
}"#,
    )
    .unwrap();
    let out = dir.path().join("out");
    hevsim_ok(&["simulate", "--system", s(&system), "--out", s(&out)]);
    check_car_run(&out);
    // A bad key in the system file is named.
    std::fs::write(&system, r#"{"plant": "car.fmu", "conections": {}}"#).unwrap();
    let e = hevsim_err(&["simulate", "--system", s(&system), "--out", s(&out)]);
    assert!(e.contains("system.json") && e.contains("conections"), "{e}");
}

#[test]
fn third_party_plant_without_mapping_is_refused_with_close_matches() {
    let car = third_party_car();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x");
    let e = hevsim_err(&["simulate", "--plant", s(&car), "--out", s(&out)]);
    assert!(
        e.contains("has no variable \"speed_ref\"") && e.contains("--map speed_ref="),
        "{e}"
    );
    let e = hevsim_err(&car_args(
        s(&car),
        s(&out),
        &["--map", "vehicle_speed=speed_kmhh"],
    ));
    assert!(
        e.contains("\"speed_kmhh\"") && e.contains("did you mean \"speed_kmh\""),
        "{e}"
    );
    assert!(e.contains("ThirdPartyCar"), "names the FMU: {e}");
    let e = hevsim_err(&car_args(
        s(&car),
        s(&out),
        &["--map", "vehicle_sped=speed_kmh"],
    ));
    assert!(e.contains("did you mean \"vehicle_speed\""), "{e}");
    // km/h against our N.m: the units' dimensions differ.
    let e = hevsim_err(&car_args(
        s(&car),
        s(&out),
        &["--map", "torque_demand=speed_kmh"],
    ));
    assert!(e.contains("different SI dimensions"), "{e}");
}

#[test]
fn plant_failing_mid_run_keeps_the_results_so_far() {
    let car = third_party_car();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fail");
    let e = hevsim_err(&car_args(s(&car), s(&out), &["--set", "plant.fail_at=5"]));
    assert!(
        e.contains("ThirdPartyCar") && e.contains("t = 5 s") && e.contains("fmi2DoStep"),
        "{e}"
    );
    assert!(
        e.contains("simulated failure at t = 5"),
        "quotes the FMU's own message: {e}"
    );
    let sm = read_json(&out.join("summary.json"));
    assert_eq!(sm["completed"], false);
    assert!(sm["error"].as_str().unwrap().contains("t = 5 s"), "{sm}");
    assert_eq!(sm["steps"], 5);
    let (h, rows) = read_csv(&out.join("timeseries.csv"));
    assert_eq!(
        column(&h, &rows, "time"),
        vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    );
}

#[test]
fn fmpy_reads_the_timeseries() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ecms");
    hevsim_ok(&[
        "simulate",
        "--strategy",
        "ecms",
        "--cycle",
        "hwfet",
        "--out",
        s(&out),
    ]);
    let csv = out.join("timeseries.csv");
    let o = Command::new(python())
        .args([
            "-c",
            "import sys; from fmpy.util import read_csv; r = read_csv(sys.argv[1]); \
             print(r.dtype.names[0], len(r), r['vehicle_speed'].max(), r['gear'].max())",
        ])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "fmpy: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let text = String::from_utf8_lossy(&o.stdout);
    let f: Vec<&str> = text.split_whitespace().collect();
    assert_eq!(f[0], "time");
    assert_eq!(f[1], "766", "HWFET: 765 steps + t = 0");
    assert!(f[2].parse::<f64>().unwrap() > 20.0);
    assert_eq!(f[3].parse::<f64>().unwrap(), 4.0);
}

/// Training resets the third-party plant between episodes with fmi2Reset: the greedy run of iteration 1 (cold
/// table) is the same episode as a plain simulation.
#[test]
fn third_party_plant_trains_with_resets_between_episodes() {
    let car = third_party_car();
    let dir = tempfile::tempdir().unwrap();
    let (t, sim) = (dir.path().join("t"), dir.path().join("sim"));
    let mut a = vec![
        "train",
        "--plant",
        s(&car),
        "--iterations",
        "2",
        "--seeds",
        "1",
        "--quiet",
        "--out",
        s(&t),
    ];
    a.extend_from_slice(CAR_MAP);
    hevsim_ok(&a);
    hevsim_ok(&car_args(s(&car), s(&sim), &[]));
    let (h, rows) = read_csv(&t.join("learning_curve.csv"));
    assert_eq!(rows.len(), 2);
    let fuel = read_json(&sim.join("summary.json"))["fuel_g"]
        .as_f64()
        .unwrap();
    assert_eq!(column(&h, &rows, "greedy_fuel_g")[0], fuel);
}

/// The same system described as an SSP SystemStructure.ssd runs exactly like the --map flags.
#[test]
fn third_party_plant_through_an_ssp_system_structure() {
    let car = third_party_car();
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(&car, dir.path().join("car.fmu")).unwrap();
    let ssd = dir.path().join("SystemStructure.ssd");
    std::fs::write(
        &ssd,
        format!(
            r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="hev"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
  <ssd:System name="hev">
    <ssd:Elements>
      <ssd:Component name="car" source="car.fmu"/>
      <ssd:Component name="supervisor" source="{}"/>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startConnector="speed_ref" endElement="car" endConnector="v_ref_kmh"/>
      <ssd:Connection startElement="supervisor" startConnector="em_torque_cmd" endElement="car" endConnector="motor_torque"/>
      <ssd:Connection startElement="car" startConnector="speed_kmh" endElement="supervisor" endConnector="vehicle_speed"/>
      <ssd:Connection startElement="car" startConnector="driver_torque" endElement="supervisor" endConnector="torque_demand"/>
      <ssd:Connection startElement="car" startConnector="state_of_charge" endElement="supervisor" endConnector="soc"/>
      <ssd:Connection startElement="car" startConnector="fuel_gps" endElement="supervisor" endConnector="fuel_rate"/>
      <ssd:Connection startElement="car" startConnector="pbatt_kw" endElement="supervisor" endConnector="battery_power">
        <ssc:LinearTransformation factor="1000"/>
      </ssd:Connection>
      <ssd:Connection startElement="car" startConnector="fuel_total_g" endConnector="fuel_mass"/>
      <ssd:Connection startElement="car" startConnector="odometer_m" endConnector="distance"/>
    </ssd:Connections>
  </ssd:System>
</ssd:SystemStructureDescription>
"#,
            controller_fmu().display()
        ),
    )
    .unwrap();
    let (a, b) = (dir.path().join("ssd"), dir.path().join("map"));
    hevsim_ok(&["simulate", "--system", s(&ssd), "--out", s(&a)]);
    hevsim_ok(&car_args(s(&car), s(&b), &[]));
    check_car_run(&a);
    assert_eq!(
        std::fs::read(a.join("timeseries.csv")).unwrap(),
        std::fs::read(b.join("timeseries.csv")).unwrap()
    );
}
