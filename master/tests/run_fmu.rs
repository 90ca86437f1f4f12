//! `hevsim run-fmu`: one FMU alone with its inputs from a CSV file (the cross-check's procedure); bad inputs are
//! refused by file and name. `cargo xtask cross-check` and tests/python/test_cross_check.py use it against fmpy.

mod support;

use support::*;

#[test]
fn the_plant_alone_follows_its_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.csv");
    // 10 s at 5 m/s after a 10 s ramp: linear between rows.
    std::fs::write(
        &input,
        "time,speed_ref,em_torque_cmd\n0,0,0\n10,5,0\n60,5,0\n",
    )
    .unwrap();
    let out = dir.path().join("out.csv");
    hevsim_ok(&[
        "run-fmu",
        s(&plant_fmu()),
        "--in",
        s(&input),
        "--stop",
        "40",
        "--outputs",
        "vehicle_speed,distance,gear",
        "--out",
        s(&out),
    ]);
    let (h, rows) = read_csv(&out);
    assert_eq!(h, ["time", "vehicle_speed", "distance", "gear"]);
    assert_eq!(rows.len(), 41);
    assert_eq!(column(&h, &rows, "time")[40], 40.0);
    let v = column(&h, &rows, "vehicle_speed");
    assert!((v[40] - 5.0).abs() < 0.2, "{}", v[40]);
    assert!(column(&h, &rows, "distance")[40] > 100.0);
}

#[test]
fn bad_inputs_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.csv");
    let input = dir.path().join("in.csv");
    let plant = plant_fmu();
    let run = |csv: &str, extra: &[&str]| {
        std::fs::write(&input, csv).unwrap();
        let mut a = vec![
            "run-fmu",
            s(&plant),
            "--in",
            s(&input),
            "--stop",
            "5",
            "--out",
            s(&out),
        ];
        a.extend_from_slice(extra);
        hevsim_err(&a)
    };
    let e = run("time,speed_rf\n0,1\n", &[]);
    assert!(e.contains("\"speed_rf\"") && e.contains("in.csv"), "{e}");
    let e = run("time,speed_ref\n0,1\n1,x\n", &[]);
    assert!(e.contains("in.csv, line 3"), "{e}");
    let e = run("time,speed_ref\n2,1\n1,1\n", &[]);
    assert!(e.contains("time goes backwards"), "{e}");
    let e = run("time,speed_ref\n0,1\n", &["--outputs", "speed_ref"]);
    assert!(e.contains("\"speed_ref\"") && e.contains("output"), "{e}");
}
