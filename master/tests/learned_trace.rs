//! Every learned configuration but `paper` (Table 2 taken literally, reported as it comes) follows the WLTC trace:
//! the `learning` Q-table and the `supervisor`, each trained through the FMUs on UDDS from the ECMS start and then
//! evaluated on WLTC with learning off, end with `drive_quality.trace_followed` (no excursion beyond 2 mph of 2 s
//! or more). WLTC's extra-high phase is the one a drained pack cannot drive without a downshift on demand.

mod support;

use support::*;

fn trained_then_wltc(strategy: &str, extra: &[&str], dir: &std::path::Path) -> serde_json::Value {
    let train = dir.join(format!("{strategy}-train"));
    let mut args = vec![
        "train",
        "--cycle",
        "udds",
        "--strategy",
        strategy,
        "--warm-start",
        "ecms",
        "--iterations",
        "20",
        "--seeds",
        "1",
        "--out",
        s(&train),
    ];
    args.extend_from_slice(extra);
    hevsim_ok(&args);
    let file = train.join("qtable_seed1.json");
    let eval = dir.join(format!("{strategy}-wltc"));
    hevsim_ok(&[
        "evaluate",
        "--qtable",
        s(&file),
        "--cycle",
        "wltc",
        "--out",
        s(&eval),
    ]);
    read_json(&eval.join("summary.json"))
}

#[test]
fn learned_configurations_follow_the_wltc_trace() {
    let dir = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for (strategy, extra) in [
        ("qlearning", &["--learning-config", "learning"][..]),
        ("supervisor", &[][..]),
    ] {
        let sm = trained_then_wltc(strategy, extra, dir.path());
        assert_eq!(sm["completed"], true, "{strategy}: {sm}");
        assert_eq!(sm["steps"], 1800, "{strategy}: the full WLTC is driven");
        let followed = sm["drive_quality"]["trace_followed"].as_bool();
        eprintln!(
            "{strategy}: WLTC soc_final {}, fuel {} g, trace_followed {followed:?}",
            sm["soc_final"], sm["fuel_g"]
        );
        if followed != Some(true) {
            failures.push(format!(
                "{strategy}: WLTC trace not followed: {}",
                sm["drive_quality"]
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
