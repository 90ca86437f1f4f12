//! Shipped cycles load with the figures of data/cycles/SOURCES.md; bad inputs give errors naming the problem.

mod common;
use common::*;
use hevsim_powertrain::units::{MPH_TO_MPS, M_PER_MILE};
use hevsim_powertrain::DriveCycle;

#[test]
fn shipped_cycles_match_sources_md() {
    // (name, samples, duration s, distance m, max speed m/s, stops)
    for (name, n, dur, dist, vmax, stops) in [
        (
            "udds",
            1370,
            1369.0,
            7.4504 * M_PER_MILE,
            56.70 * MPH_TO_MPS,
            17,
        ),
        (
            "hwfet",
            766,
            765.0,
            10.2567 * M_PER_MILE,
            59.90 * MPH_TO_MPS,
            1,
        ),
        ("wltc_class3b", 1801, 1800.0, 23266.3, 131.30 / 3.6, 8),
        ("wltc", 1801, 1800.0, 23266.3, 131.30 / 3.6, 8),
    ] {
        let c = DriveCycle::builtin(name).unwrap();
        assert_eq!(c.len(), n, "{name} samples");
        assert_eq!(c.duration(), dur, "{name} duration");
        assert!(
            (c.distance() - dist).abs() < 0.1,
            "{name} distance {} vs {dist}",
            c.distance()
        );
        assert!(
            (c.max_speed() - vmax).abs() < 0.01,
            "{name} max {}",
            c.max_speed()
        );
        let s = (1..c.len())
            .filter(|&i| c.speed_mps[i - 1] > 0.0 && c.speed_mps[i] == 0.0)
            .count();
        assert_eq!(s, stops, "{name} stops");
        // Same data as from the file.
        let file = if name == "wltc" {
            "wltc_class3b.csv".to_string()
        } else {
            format!("{name}.csv")
        };
        let f = DriveCycle::from_csv_path(&data_dir().join("cycles").join(file)).unwrap();
        assert_eq!(f.time_s, c.time_s);
        assert_eq!(f.speed_mps, c.speed_mps);
    }
    assert!(DriveCycle::builtin("nedc")
        .unwrap_err()
        .to_string()
        .contains("nedc"));
}

#[test]
fn interpolation_and_slope() {
    let c = DriveCycle::from_csv_str("t", "time_s,speed_mps\n0,0\n1,2\n3,2\n4,0\n").unwrap();
    assert_eq!(c.speed_at(0.5), 1.0);
    assert_eq!(c.speed_at(2.0), 2.0);
    assert_eq!(c.speed_at(3.25), 1.5);
    assert_eq!(c.speed_at(-1.0), 0.0);
    assert_eq!(c.speed_at(9.0), 0.0);
    assert_eq!(c.slope_at(0.0), 2.0);
    assert_eq!(c.slope_at(1.0), 0.0);
    assert_eq!(c.slope_at(3.0), -2.0);
    assert_eq!(c.slope_at(4.0), 0.0);
    assert_eq!(c.duration(), 4.0);
    let u = DriveCycle::builtin("udds").unwrap();
    for k in 0..u.len() - 1 {
        let t = u.time_s[k];
        assert_eq!(u.speed_at(t), u.speed_mps[k]);
        assert!((u.speed_at(t) + u.slope_at(t) - u.speed_mps[k + 1]).abs() < 1e-12);
    }
}

#[test]
fn bad_inputs_are_named() {
    for (text, expect) in [
        (
            "time_s,speed_mps\n0,0\n1,1\n1,2\n",
            vec!["bad.csv", "line 4", "time_s 1 does not increase"],
        ),
        (
            "time_s,speed_mps\n0,0\n1,NaN\n",
            vec![
                "bad.csv",
                "line 3",
                "speed_mps \"NaN\" is not a finite number",
            ],
        ),
        (
            "time_s,speed_mps\n0,0\n1,-0.5\n",
            vec!["bad.csv", "line 3", "negative speed_mps -0.5"],
        ),
        ("time_s,speed_mps\n", vec!["bad.csv", "no rows"]),
        ("time_s,speed_mps\n0,1\n", vec!["bad.csv", "only one row"]),
        (
            "t,v\n0,0\n1,1\n",
            vec!["bad.csv", "line 1", "bad header", "time_s,speed_mps"],
        ),
        (
            "time_s,speed_mps\n0,0\n1,1,3\n",
            vec!["bad.csv", "line 3", "3 fields"],
        ),
        (
            "time_s,speed_mps\n0,0\nx,1\n",
            vec!["bad.csv", "line 3", "time_s \"x\""],
        ),
    ] {
        let e = DriveCycle::from_csv_str("bad.csv", text)
            .unwrap_err()
            .to_string();
        for s in expect {
            assert!(e.contains(s), "{e:?} should contain {s:?}");
        }
    }
    let dir = std::env::temp_dir().join(format!("hevsim-cycle-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("broken.csv");
    std::fs::write(&p, "time_s,speed_mps\n0,0\n0,1\n").unwrap();
    let e = DriveCycle::from_csv_path(&p).unwrap_err().to_string();
    assert!(e.contains("broken.csv") && e.contains("line 3"), "{e}");
    let e = DriveCycle::from_csv_path(&dir.join("absent.csv"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("absent.csv") && e.contains("cannot read"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
