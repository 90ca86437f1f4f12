//! `hevsim bench` peers, equality part only: on the first 200 s of UDDS, the plain fmpy loop
//! (bench/peers.py) burns the same fuel and ends at the same SOC as our master to 1e-6, and libcosim (libcosimpy)
//! matches the fmpy loop written in libcosim's order (one-step command delay, held reference), which our master in
//! that order (`--order jacobi`) matches too, for greedy Q-learning and ECMS; and the FASTSim 3 peer drives our UDDS
//! trace. Needs the project's Python with fmpy, libcosimpy and fastsim (tests/python/requirements.txt): missing, the
//! test fails.

mod support;

use std::io::Write;

use hevsim::bench;
use hevsim::commands::{load_system, SystemArgs};
use hevsim::system::reference::{self, ReferenceFeed};
use hevsim::system::{ControllerSetup, Order, STEP};

const TOL: f64 = 1e-6;

#[test]
fn fmpy_and_libcosim_do_the_same_work_as_our_master() {
    let ws = bench::workspace().expect("bench/peers.py not found");
    let py = bench::python(Some(&ws));
    let ok = std::process::Command::new(&py)
        .args(["-c", "import fmpy, libcosimpy"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    assert!(
        ok,
        "{} lacks fmpy or libcosimpy: install tests/python/requirements.txt or set HEVSIM_PYTHON",
        py.display()
    );

    // The first 200 s of UDDS.
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("udds200.csv");
    let udds = std::fs::read_to_string(ws.join("data/cycles/udds.csv")).unwrap();
    let mut f = std::fs::File::create(&csv).unwrap();
    for line in udds.lines().take(1 + 201) {
        writeln!(f, "{line}").unwrap();
    }
    drop(f);

    let sys = load_system(&SystemArgs {
        plant: Some(support::plant_fmu()),
        controller: Some(support::controller_fmu()),
        ..SystemArgs::default()
    })
    .unwrap();
    let cycle = reference::load_cycle(csv.to_str().unwrap()).unwrap();
    let feed = ReferenceFeed::new(&cycle, STEP).unwrap();
    assert_eq!(feed.steps, 200);
    let mut system = sys.instantiate("-test").unwrap();
    let mut jacobi = sys.instantiate("-test-jacobi").unwrap();
    jacobi.set_order(Order::Jacobi);

    for strategy in ["qlearning", "ecms"] {
        let setup = ControllerSetup {
            strategy: strategy.into(),
            warm_start: "cold".into(),
            learning: "off".into(),
            seed: 1,
            qtable_path: String::new(),
        };
        let ours = system
            .run_episode(&feed, &setup, None)
            .map_err(|f| f.error)
            .unwrap()
            .metrics;
        let j = bench::run_peers(
            &py,
            &ws,
            &sys,
            strategy,
            1,
            Some(&csv),
            "fmpy,fmpy_delayed,libcosim",
        )
        .unwrap();
        assert_eq!(
            j["errors"].as_object().map_or(0, |e| e.len()),
            0,
            "{strategy}: peers failed: {}",
            j["errors"]
        );
        let m = |name: &str, k: &str| j["masters"][name][k].as_f64().unwrap();
        for name in ["fmpy", "fmpy_delayed", "libcosim"] {
            assert_eq!(j["masters"][name]["steps"].as_u64(), Some(200), "{name}");
        }
        assert!(
            ours.fuel_g > 0.0,
            "{strategy}: no fuel burnt: a vacuous check"
        );
        assert!(
            (m("fmpy", "fuel_g") - ours.fuel_g).abs() <= TOL
                && (m("fmpy", "soc_final") - ours.soc_final).abs() <= TOL,
            "{strategy}: fmpy {} g, SOC {}; hevsim {} g, SOC {}",
            m("fmpy", "fuel_g"),
            m("fmpy", "soc_final"),
            ours.fuel_g,
            ours.soc_final
        );
        let ours_j = jacobi
            .run_episode(&feed, &setup, None)
            .map_err(|f| f.error)
            .unwrap()
            .metrics;
        for (k, x) in [
            ("fuel_g", ours_j.fuel_g),
            ("soc_final", ours_j.soc_final),
            ("distance_m", ours_j.distance_m),
        ] {
            assert_eq!(
                m("fmpy_delayed", k),
                x,
                "{strategy} {k}: fmpy in libcosim's order, hevsim --order jacobi"
            );
        }
        for k in ["fuel_g", "soc_final", "distance_m"] {
            assert!(
                (m("libcosim", k) - m("fmpy_delayed", k)).abs() <= TOL,
                "{strategy} {k}: libcosim {}, fmpy in libcosim's order {}",
                m("libcosim", k),
                m("fmpy_delayed", k)
            );
        }
    }
}

/// The FASTSim 3 peer of `hevsim bench` (bench/peers.py's `fastsim`) drives our UDDS trace with its stock HEV and
/// meets it; its distance is the trace's to 0.5 % (ours, following it with the PI driver, is checked elsewhere).
#[test]
fn the_fastsim_peer_drives_our_trace() {
    let ws = bench::workspace().expect("bench/peers.py not found");
    let py = bench::python(Some(&ws));
    let sys = load_system(&SystemArgs {
        plant: Some(support::plant_fmu()),
        controller: Some(support::controller_fmu()),
        ..SystemArgs::default()
    })
    .unwrap();
    let j = bench::run_peers(&py, &ws, &sys, "ecms", 1, None, "fastsim").unwrap();
    assert_eq!(
        j["errors"].as_object().map_or(0, |e| e.len()),
        0,
        "fastsim peer failed (tests/python/requirements.txt has fastsim): {}",
        j["errors"]
    );
    let m = &j["masters"]["fastsim"];
    assert_eq!(m["steps"].as_u64(), Some(1369));
    assert_eq!(m["cycle_met"].as_bool(), Some(true));
    let d = m["distance_m"].as_f64().unwrap();
    assert!((d - 11_990.0).abs() < 60.0, "distance {d} m");
    assert!(m["loop_median_s"].as_f64().unwrap() > 0.0);
}
