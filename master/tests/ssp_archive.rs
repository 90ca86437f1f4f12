//! `hevsim export-ssp`: the archive read back by `--system FILE.ssp` runs the system it was written from (our
//! pair with parameters; the pythonfmu plant with its names, units and a user factor), and bad archives and
//! parameter sets are refused with the file and the name. fmpy's SSP master runs it in tests/python/test_ssp.py.

mod support;

use std::io::Read;

use support::*;

fn entry(ssp: &std::path::Path, name: &str) -> String {
    let mut z = zip::ZipArchive::new(std::fs::File::open(ssp).unwrap()).unwrap();
    let mut s = String::new();
    z.by_name(name).unwrap().read_to_string(&mut s).unwrap();
    s
}

#[test]
fn our_pair_round_trips_with_its_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = dir.path().join("HevSystem.ssp");
    let sets = [
        "--set",
        "plant.mass=1600",
        "--set",
        "plant.arbitration=follow",
        "--set",
        "controller.s_dis=2.5",
    ];
    let mut a = vec!["export-ssp", s(&ssp), "--cycle", "hwfet"];
    a.extend_from_slice(&sets);
    hevsim_ok(&a);
    let ssv = entry(&ssp, "resources/HevSystem.ssv");
    for p in [
        r#"<ssv:Parameter name="plant.mass"><ssv:Real value="1600"/>"#,
        r#"<ssv:Parameter name="plant.arbitration"><ssv:String value="follow"/>"#,
        r#"<ssv:Parameter name="controller.s_dis"><ssv:Real value="2.5"/>"#,
    ] {
        assert!(ssv.contains(p), "{p} in {ssv}");
    }
    let ssd = entry(&ssp, "SystemStructure.ssd");
    assert!(
        ssd.contains(r#"<ssd:DefaultExperiment startTime="0.0" stopTime="765.0"/>"#),
        "{ssd}"
    );
    let (x, y) = (dir.path().join("direct"), dir.path().join("back"));
    let mut d = vec!["simulate", "--cycle", "hwfet", "--out", s(&x)];
    d.extend_from_slice(&sets);
    hevsim_ok(&d);
    hevsim_ok(&[
        "simulate",
        "--cycle",
        "hwfet",
        "--system",
        s(&ssp),
        "--out",
        s(&y),
    ]);
    assert_eq!(
        std::fs::read(x.join("timeseries.csv")).unwrap(),
        std::fs::read(y.join("timeseries.csv")).unwrap()
    );
    let (sx, sy) = (
        read_json(&x.join("summary.json")),
        read_json(&y.join("summary.json")),
    );
    assert_eq!(sx["fuel_g"], sy["fuel_g"]);
    assert_eq!(sx["soc_final"], sy["soc_final"]);
}

#[test]
fn a_third_party_plant_round_trips_with_its_mapping() {
    let car = third_party_car();
    let dir = tempfile::tempdir().unwrap();
    let ssp = dir.path().join("car.ssp");
    let mut a = vec!["export-ssp", s(&ssp), "--plant", s(&car)];
    a.extend_from_slice(CAR_MAP);
    hevsim_ok(&a);
    let ssd = entry(&ssp, "SystemStructure.ssd");
    // The user's factor (pbatt_kw = 0.001 * battery_power) is written as SSP's end = factor * start; the km/h
    // scale is left to the unit definitions.
    assert!(
        ssd.contains(r#"startElement="plant" startConnector="pbatt_kw" endElement="controller" endConnector="battery_power"><ssc:LinearTransformation factor="1000.0"/>"#),
        "{ssd}"
    );
    assert!(
        ssd.contains(r#"<ssd:Connection startConnector="speed_ref" endElement="plant" endConnector="v_ref_kmh"/>"#),
        "{ssd}"
    );
    let (x, y) = (dir.path().join("flags"), dir.path().join("back"));
    let mut d = vec!["simulate", "--plant", s(&car), "--out", s(&x)];
    d.extend_from_slice(CAR_MAP);
    hevsim_ok(&d);
    hevsim_ok(&["simulate", "--system", s(&ssp), "--out", s(&y)]);
    assert_eq!(
        std::fs::read(x.join("timeseries.csv")).unwrap(),
        std::fs::read(y.join("timeseries.csv")).unwrap()
    );
}

/// Rewrite one entry of an archive.
fn with_entry(src: &std::path::Path, dst: &std::path::Path, name: &str, text: Option<&str>) {
    rewrite_fmu(src, dst, |n, data| {
        if n == name {
            text.map(|t| t.as_bytes().to_vec())
        } else {
            Some(data)
        }
    });
}

#[test]
fn bad_archives_and_parameter_sets_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = dir.path().join("HevSystem.ssp");
    hevsim_ok(&["export-ssp", s(&ssp), "--set", "plant.mass=1600"]);
    let out = dir.path().join("out");

    let bad = dir.path().join("no_ssd.ssp");
    with_entry(&ssp, &bad, "SystemStructure.ssd", None);
    let e = hevsim_err(&["simulate", "--system", s(&bad), "--out", s(&out)]);
    assert!(
        e.contains("no_ssd.ssp") && e.contains("no SystemStructure.ssd"),
        "{e}"
    );

    let ssv = entry(&ssp, "resources/HevSystem.ssv");
    let bad = dir.path().join("wrong_component.ssp");
    with_entry(
        &ssp,
        &bad,
        "resources/HevSystem.ssv",
        Some(&ssv.replace("plant.mass", "car.mass")),
    );
    let e = hevsim_err(&["simulate", "--system", s(&bad), "--out", s(&out)]);
    assert!(
        e.contains("\"car.mass\"") && e.contains("names neither the plant"),
        "{e}"
    );

    let bad = dir.path().join("wrong_name.ssp");
    with_entry(
        &ssp,
        &bad,
        "resources/HevSystem.ssv",
        Some(&ssv.replace("plant.mass", "plant.mas")),
    );
    let e = hevsim_err(&["simulate", "--system", s(&bad), "--out", s(&out)]);
    assert!(e.contains("\"mas\"") && e.contains("\"mass\""), "{e}");

    let bad = dir.path().join("bad_value.ssp");
    with_entry(
        &ssp,
        &bad,
        "resources/HevSystem.ssv",
        Some(&ssv.replace("1600", "heavy")),
    );
    let e = hevsim_err(&["simulate", "--system", s(&bad), "--out", s(&out)]);
    assert!(e.contains("mass") && e.contains("heavy"), "{e}");

    let e = hevsim_err(&[
        "export-ssp",
        s(&dir.path().join("same.ssp")),
        "--controller",
        s(&plant_fmu()),
    ]);
    assert!(e.contains("different file names"), "{e}");
}

#[test]
fn jacobi_order_delays_the_command_by_one_step() {
    let dir = tempfile::tempdir().unwrap();
    let (gs, j) = (dir.path().join("gs"), dir.path().join("j"));
    hevsim_ok(&["simulate", "--strategy", "ecms", "--out", s(&gs)]);
    let o = hevsim_ok(&[
        "simulate",
        "--strategy",
        "ecms",
        "--order",
        "jacobi",
        "--out",
        s(&j),
    ]);
    assert!(stderr(&o).contains("jacobi order"), "{}", stderr(&o));
    let sj = read_json(&j.join("summary.json"));
    assert_eq!(sj["order"], "jacobi");
    assert_eq!(sj["reference_feeding"], "end_of_step");
    assert_eq!(read_json(&gs.join("summary.json"))["order"], "gauss-seidel");
    let (h, rows) = read_csv(&j.join("timeseries.csv"));
    let (hg, rg) = read_csv(&gs.join("timeseries.csv"));
    assert_ne!(
        column(&h, &rows, "fuel_mass").last(),
        column(&hg, &rg, "fuel_mass").last()
    );
}
