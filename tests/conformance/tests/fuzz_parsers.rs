//! Property-based fuzzing of the text and archive parsers: the drive-cycle CSV parser
//! (`hevsim_powertrain::cycle::DriveCycle::from_csv_str`), the Q-table file parser (`hevsim_control::persist::from_json`)
//! and the master's modelDescription.xml parser and `.fmu` extraction (`hevsim::ParsedModelDescription::parse_bytes`,
//! `hevsim::fmi::archive`). Inputs: arbitrary text and bytes, and valid inputs mutated at random. Invariant: no
//! panic; bad input is an `Err`; whatever is accepted satisfies the parser's documented guarantees.
//!
//! Bounded by `PROPTEST_CASES` (default 256; the archive tests use a quarter of it).
//!
//! Unix only: the master is built for Unix only.
#![cfg(all(unix, target_arch = "x86_64"))]

use hevsim::fmi::archive::{safe_components, ExtractLimits, ExtractedFmu};
use hevsim::ParsedModelDescription;
use hevsim_conformance::{workspace_root, Kind};
use hevsim_control::learning::{LearningState, WarmStart};
use hevsim_control::{persist, QConfig};
use hevsim_powertrain::cycle::DriveCycle;
use proptest::prelude::*;
use std::io::Write;
use std::sync::OnceLock;

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(256)
}

/// Deterministic by default (a fixed seed, so CI runs the same cases every time); `PROPTEST_RNG_SEED=<n>` and
/// `PROPTEST_CASES=<n>` explore further.
fn config(divisor: u32) -> ProptestConfig {
    let mut c = ProptestConfig {
        cases: (cases() / divisor).max(1),
        failure_persistence: None,
        ..ProptestConfig::default()
    };
    if std::env::var_os("PROPTEST_RNG_SEED").is_none() {
        c.rng_seed = proptest::test_runner::RngSeed::Fixed(0x4845_5653_494d_5032);
    }
    c
}

/// A text edit at a random place.
#[derive(Clone, Debug)]
enum Edit {
    Insert(usize, String),
    Delete(usize, usize),
    Replace(usize, usize, String),
    Truncate(usize),
    DuplicateLine(usize),
    SwapLines(usize, usize),
}

fn edit(alphabet: &'static str) -> impl Strategy<Value = Edit> {
    let piece = move || {
        prop_oneof![
            3 => prop::string::string_regex(alphabet).unwrap(),
            1 => any::<String>(),
        ]
    };
    prop_oneof![
        3 => (any::<usize>(), piece()).prop_map(|(i, s)| Edit::Insert(i, s)),
        3 => (any::<usize>(), 1usize..20).prop_map(|(i, n)| Edit::Delete(i, n)),
        4 => (any::<usize>(), 1usize..10, piece()).prop_map(|(i, n, s)| Edit::Replace(i, n, s)),
        1 => any::<usize>().prop_map(Edit::Truncate),
        1 => any::<usize>().prop_map(Edit::DuplicateLine),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Edit::SwapLines(a, b)),
    ]
}

/// The char boundary at or before `i % (len + 1)`.
fn boundary(s: &str, i: usize) -> usize {
    let mut i = i % (s.len() + 1);
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// The char boundary at or before `min(i, len)`.
fn boundary_at(s: &str, i: usize) -> usize {
    let mut i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut s = text.to_string();
    for e in edits {
        match e {
            Edit::Insert(i, p) => {
                let i = boundary(&s, *i);
                s.insert_str(i, p);
            }
            Edit::Delete(i, n) | Edit::Replace(i, n, _) => {
                let a = boundary(&s, *i);
                let b = boundary_at(&s, a.saturating_add(*n)).max(a);
                let rep = if let Edit::Replace(_, _, p) = e {
                    p.as_str()
                } else {
                    ""
                };
                s.replace_range(a..b, rep);
            }
            Edit::Truncate(i) => {
                let i = boundary(&s, *i);
                s.truncate(i);
            }
            Edit::DuplicateLine(i) => {
                let mut lines: Vec<&str> = s.split('\n').collect();
                let k = i % lines.len();
                lines.insert(k, lines[k]);
                s = lines.join("\n");
            }
            Edit::SwapLines(a, b) => {
                let mut lines: Vec<String> = s.split('\n').map(str::to_string).collect();
                let n = lines.len();
                lines.swap(a % n, b % n);
                s = lines.join("\n");
            }
        }
    }
    s
}

// ----- drive cycles ---------------------------------------------------------------------------------------------

fn udds_text() -> &'static str {
    static T: OnceLock<String> = OnceLock::new();
    T.get_or_init(|| {
        std::fs::read_to_string(workspace_root().join("data/cycles/udds.csv")).unwrap()
    })
}

/// What an accepted cycle guarantees (cycle.rs: strictly increasing times, finite speeds >= 0, two samples).
fn check_cycle(c: &DriveCycle, probes: &[f64]) -> Result<(), TestCaseError> {
    prop_assert!(c.len() >= 2);
    prop_assert_eq!(c.time_s.len(), c.speed_mps.len());
    for w in c.time_s.windows(2) {
        prop_assert!(w[1] > w[0], "times not increasing: {:?}", w);
    }
    for (&t, &v) in c.time_s.iter().zip(&c.speed_mps) {
        prop_assert!(
            t.is_finite() && v.is_finite() && v >= 0.0,
            "t {} v {}",
            t,
            v
        );
    }
    for &t in probes {
        let v = c.speed_at(t);
        prop_assert!(v.is_finite() && v >= 0.0, "speed_at({}) = {}", t, v);
        // The slope may be huge for samples 1e-300 s apart, but it is a number.
        prop_assert!(!c.slope_at(t).is_nan(), "slope_at({}) is NaN", t);
    }
    prop_assert!(!c.distance().is_nan());
    Ok(())
}

const CSV_ALPHABET: &str = "[0-9eE.,+\\-\n\r \t\"a-z_\u{feff}]{0,12}";

proptest! {
    #![proptest_config(config(1))]

    #[test]
    fn cycle_csv_arbitrary_text(text in any::<String>(), csvish in prop::string::string_regex("(time_s,speed_mps\n)?[0-9eE.,+\\-\n\r \t\"na]{0,300}").unwrap(), probes in prop::collection::vec(any::<f64>(), 3)) {
        for t in [&text, &csvish] {
            if let Ok(c) = DriveCycle::from_csv_str("fuzz", t) {
                check_cycle(&c, &probes)?;
            }
        }
    }

    #[test]
    fn cycle_csv_mutated_udds(edits in prop::collection::vec(edit(CSV_ALPHABET), 1..6), probes in prop::collection::vec(-10.0..2000.0f64, 3)) {
        let text = apply(udds_text(), &edits);
        match DriveCycle::from_csv_str("udds-mutated", &text) {
            Ok(c) => check_cycle(&c, &probes)?,
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(msg.contains("udds-mutated"), "the error names the source: {}", msg);
            }
        }
    }
}

// ----- Q-table files --------------------------------------------------------------------------------------------

/// The two tables the mutations start from: the paper's (no SOC bins, no visit counts) and one with SOC bins whose
/// configuration keeps visit counts (`learning` with three SOC bins, some values and counts set), so that the
/// `soc` labels and the `visits` lists are mutated too.
fn qtable_jsons() -> &'static [String; 2] {
    static T: OnceLock<[String; 2]> = OnceLock::new();
    T.get_or_init(|| {
        let mut paper = LearningState::new(QConfig::paper(), WarmStart::Heuristic, 7);
        paper.r_tot = -12.5;
        paper.iteration = 3;
        let config = QConfig {
            soc_bins: vec![0.4, 0.5, 0.6],
            ..QConfig::learning()
        };
        let mut soc = LearningState::new(config, WarmStart::Ecms, 11);
        soc.r_tot = 3.25;
        soc.iteration = 5;
        soc.updates = 40;
        let (ns, na) = (soc.q.n_states(), soc.q.n_actions());
        for k in 0..40 {
            let (s, a) = ((k * 7) % ns, (k * 5) % na);
            soc.q.set(s, a, 0.01 * k as f64 - 0.1);
            soc.q.set_visit_count(s, a, k as u64 + 1);
        }
        [
            persist::to_json(&paper).unwrap(),
            persist::to_json(&soc).unwrap(),
        ]
    })
}

/// What a loaded table promises about the text it was read from (control/src/persist.rs, module doc), checked on
/// the text itself (read here as plain JSON) against the loaded state:
/// - the layout: `q` has one row per state, row `s` labelled `state` = s with the bin values of
///   `state = (speed_bin * n_torque_bins + torque_bin) * n_soc_bins + soc_bin` (labels compare as numbers, so
///   `-0.0` labels the bin `0.0`: a label names its bin, it is not stored), a `soc` label exactly when
///   `config.soc_bins` is not empty, and one finite value per action of `config.actions_nm`, which the loaded
///   table holds in that order, bit for bit;
/// - the visit counts: those of the row when it has `visits` (one per action), else zeros;
/// - the counters (`iteration`, `updates`, `seed`), `r_tot` (finite), `warm_start` and `next_run` as written;
/// - the configuration's state and action axes as written, and the configuration valid.
fn qtable_oracle(text: &str, state: &LearningState) -> Result<(), String> {
    use serde_json::Value;
    let v: Value =
        serde_json::from_str(text).map_err(|e| format!("accepted text is not JSON: {e}"))?;
    let c = &state.config;
    c.validate()
        .map_err(|e| format!("accepted config is invalid: {e}"))?;
    let nums = |x: &Value, name: &str| -> Result<Vec<f64>, String> {
        x.as_array()
            .ok_or(format!("`{name}` is not an array: {x}"))?
            .iter()
            .map(|y| y.as_f64().ok_or(format!("`{name}` holds {y}")))
            .collect()
    };
    let vc = &v["config"];
    let same = |a: &[f64], b: &[f64]| {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
    };
    let speed_bins = nums(&vc["speed_bins_mph"], "speed_bins_mph")?;
    let torque_bins = nums(&vc["torque_bins_nm"], "torque_bins_nm")?;
    let actions = nums(&vc["actions_nm"], "actions_nm")?;
    let soc_bins = match vc.get("soc_bins") {
        None => Vec::new(),
        Some(x) => nums(x, "soc_bins")?,
    };
    for (name, text_axis, loaded) in [
        ("speed_bins_mph", &speed_bins, &c.speed_bins_mph),
        ("torque_bins_nm", &torque_bins, &c.torque_bins_nm),
        ("actions_nm", &actions, &c.actions_nm),
        ("soc_bins", &soc_bins, &c.soc_bins),
    ] {
        if !same(text_axis, loaded) {
            return Err(format!(
                "config.{name}: the text has {text_axis:?}, loaded {loaded:?}"
            ));
        }
    }
    if vc["default_action"].as_u64() != Some(c.default_action as u64)
        || c.default_action >= actions.len()
    {
        return Err(format!(
            "default_action: the text has {}, loaded {} of {} actions",
            vc["default_action"],
            c.default_action,
            actions.len()
        ));
    }
    let (nt, nsoc, na) = (torque_bins.len(), soc_bins.len().max(1), actions.len());
    let ns = speed_bins.len() * nt * nsoc;
    let rows = v["q"].as_array().ok_or("`q` is not an array")?;
    if rows.len() != ns || state.q.n_states() != ns || state.q.n_actions() != na {
        return Err(format!(
            "{} rows in the text, loaded {} x {}, expected {ns} states x {na} actions",
            rows.len(),
            state.q.n_states(),
            state.q.n_actions()
        ));
    }
    for (s, row) in rows.iter().enumerate() {
        let (soc_bin, st) = (s % nsoc, s / nsoc);
        let (speed, torque) = (speed_bins[st / nt], torque_bins[st % nt]);
        let label = |k: &str| row.get(k).and_then(Value::as_f64);
        if row["state"].as_u64() != Some(s as u64)
            || label("speed_mph") != Some(speed)
            || label("torque_nm") != Some(torque)
        {
            return Err(format!(
                "row {s} is labelled {row}, expected {speed} mph, {torque} N.m"
            ));
        }
        let soc = row.get("soc").filter(|x| !x.is_null());
        match (soc, soc_bins.get(soc_bin)) {
            (None, None) if soc_bins.is_empty() => {}
            (Some(x), Some(&b)) if x.as_f64() == Some(b) => {}
            _ => return Err(format!("row {s}: soc label {soc:?}, SOC bins {soc_bins:?}")),
        }
        let values = nums(&row["values"], "values")?;
        if values.len() != na
            || values.iter().any(|x| !x.is_finite())
            || !same(&values, state.q.row(s))
        {
            return Err(format!(
                "row {s}: values {values:?} in the text, loaded {:?}",
                state.q.row(s)
            ));
        }
        let visits: Vec<u64> = match row.get("visits").filter(|x| !x.is_null()) {
            None => vec![0; na],
            Some(x) => x
                .as_array()
                .ok_or(format!("row {s}: visits {x}"))?
                .iter()
                .map(|n| n.as_u64().ok_or(format!("row {s}: visit count {n}")))
                .collect::<Result<_, _>>()?,
        };
        if visits != state.q.visits_row(s) {
            return Err(format!(
                "row {s}: visits {visits:?} in the text, loaded {:?}",
                state.q.visits_row(s)
            ));
        }
    }
    let r_tot = v["r_tot"].as_f64();
    if r_tot.map(f64::to_bits) != Some(state.r_tot.to_bits()) || !state.r_tot.is_finite() {
        return Err(format!(
            "r_tot: the text has {}, loaded {}",
            v["r_tot"], state.r_tot
        ));
    }
    for (name, loaded) in [
        ("iteration", state.iteration),
        ("updates", state.updates),
        ("seed", state.seed),
    ] {
        if v[name].as_u64() != Some(loaded) {
            return Err(format!("{name}: the text has {}, loaded {loaded}", v[name]));
        }
    }
    for (name, loaded) in [
        ("warm_start", state.warm_start.as_str()),
        ("next_run", state.next_run.as_str()),
    ] {
        if v[name].as_str() != Some(loaded) {
            return Err(format!("{name}: the text has {}, loaded {loaded}", v[name]));
        }
    }
    Ok(())
}

/// A JSON value to put in place of another.
fn json_value() -> impl Strategy<Value = serde_json::Value> {
    use serde_json::{json, Value};
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<i64>().prop_map(|x| json!(x)),
        any::<u64>().prop_map(|x| json!(x)),
        prop::sample::select(vec![
            0.0, -1.0, 0.5, 1.0, 1.5, 1e308, -1e308, 5e-324, 19.0, 20.0, 25.0, 1e9
        ])
        .prop_map(|x| json!(x)),
        prop::sample::select(vec![
            "",
            "paper",
            "cold",
            "ecms",
            "heuristic",
            "greedy",
            "explore",
            "hevsim-qtable",
            "x"
        ])
        .prop_map(|s| json!(s)),
    ];
    leaf.prop_recursive(2, 8, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(Value::Array),
            prop::collection::vec(("[a-z_]{1,8}", inner), 0..3)
                .prop_map(|kv| Value::Object(kv.into_iter().collect())),
        ]
    })
}

#[derive(Clone, Debug)]
enum JsonEdit {
    /// Replace the node reached by these child choices.
    Replace(Vec<usize>, serde_json::Value),
    Remove(Vec<usize>),
}

fn json_edit() -> impl Strategy<Value = JsonEdit> {
    let path = prop::collection::vec(any::<usize>(), 1..6);
    prop_oneof![
        3 => (path.clone(), json_value()).prop_map(|(p, v)| JsonEdit::Replace(p, v)),
        1 => path.prop_map(JsonEdit::Remove),
    ]
}

/// Walks `path` (each step picks a child modulo the number of children) and edits the node it ends on.
fn edit_json(v: &mut serde_json::Value, path: &[usize], edit: &JsonEdit) {
    use serde_json::Value;
    let (first, rest) = match path.split_first() {
        Some(x) => x,
        None => return,
    };
    let n = match v {
        Value::Array(a) => a.len(),
        Value::Object(o) => o.len(),
        _ => 0,
    };
    if n == 0 {
        if let JsonEdit::Replace(_, new) = edit {
            *v = new.clone();
        }
        return;
    }
    let k = first % n;
    let child_is_last = rest.is_empty();
    match v {
        Value::Array(a) => {
            if child_is_last {
                match edit {
                    JsonEdit::Replace(_, new) => a[k] = new.clone(),
                    JsonEdit::Remove(_) => {
                        a.remove(k);
                    }
                }
            } else {
                edit_json(&mut a[k], rest, edit);
            }
        }
        Value::Object(o) => {
            let key = o.keys().nth(k).unwrap().clone();
            if child_is_last {
                match edit {
                    JsonEdit::Replace(_, new) => {
                        o.insert(key, new.clone());
                    }
                    JsonEdit::Remove(_) => {
                        o.remove(&key);
                    }
                }
            } else {
                edit_json(o.get_mut(&key).unwrap(), rest, edit);
            }
        }
        _ => {}
    }
}

fn check_qtable(text: &str) -> Result<(), TestCaseError> {
    if let Ok(state) = persist::from_json(text) {
        if let Err(e) = qtable_oracle(text, &state) {
            return Err(TestCaseError::fail(format!(
                "a Q table that loads breaks the loader's promises: {e}\n{text}"
            )));
        }
        // Accepted: it can be written back, and what is written reads back to the same file.
        let again = persist::to_json(&state);
        prop_assert!(
            again.is_ok(),
            "an accepted Q table cannot be written: {:?}",
            again
        );
        let again = again.unwrap();
        let reread = persist::from_json(&again);
        prop_assert!(
            reread.is_ok(),
            "written Q table does not read back: {:?}",
            reread.err()
        );
        prop_assert_eq!(persist::to_json(&reread.unwrap()).unwrap(), again);
    }
    Ok(())
}

/// Byte ranges of the number literals of a JSON text (runs of `-+.eE0-9` that start with a digit or `-`, outside
/// strings: the texts mutated here have no digits inside their strings but in the `name` of no preset).
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() || (b[i] == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit)) {
            let start = i;
            while i < b.len() && matches!(b[i], b'0'..=b'9' | b'-' | b'+' | b'.' | b'e' | b'E') {
                i += 1;
            }
            spans.push((start, i));
        } else {
            i += 1;
        }
    }
    spans
}

/// Number literals to put in place of others: most keep the text valid JSON, so that many mutated tables load and
/// meet the oracle (values, counts, labels and axes changed).
fn number_literal() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec![
            "0",
            "-0",
            "1",
            "2",
            "3",
            "7",
            "9",
            "10",
            "19",
            "20",
            "36",
            "-1",
            "0.5",
            "-0.25",
            "1e300",
            "-1e300",
            "1e-320",
            "5e-324",
            "1e400",
            "18446744073709551615",
            "18446744073709551616",
            "16.0",
            "64",
            "400.0",
            "0.4",
            "0.6",
            "-100",
            "250",
            "1.0000000000000002",
        ])
        .prop_map(str::to_string),
        any::<f64>().prop_map(|x| format!("{x:?}")),
        any::<u32>().prop_map(|x| x.to_string()),
    ]
}

proptest! {
    #![proptest_config(config(1))]

    #[test]
    fn qtable_mutated_numbers(which in 0usize..2, changes in prop::collection::vec((any::<usize>(), number_literal()), 1..4)) {
        let mut text = qtable_jsons()[which].clone();
        for (k, literal) in changes {
            let spans = number_spans(&text);
            let (a, b) = spans[k % spans.len()];
            text.replace_range(a..b, &literal);
        }
        check_qtable(&text)?;
    }

    #[test]
    fn qtable_arbitrary_text(text in any::<String>(), jsonish in prop::string::string_regex("[\\[\\]{}\":,0-9.eE+\\-a-z \n]{0,200}").unwrap()) {
        check_qtable(&text)?;
        check_qtable(&jsonish)?;
    }

    #[test]
    fn qtable_mutated_text(which in 0usize..2, edits in prop::collection::vec(edit("[\\[\\]{}\":,0-9.eE+\\-a-z \n]{0,8}"), 1..5)) {
        check_qtable(&apply(&qtable_jsons()[which], &edits))?;
    }

    #[test]
    fn qtable_mutated_structure(which in 0usize..2, edits in prop::collection::vec(json_edit(), 1..4)) {
        let mut v: serde_json::Value = serde_json::from_str(&qtable_jsons()[which]).unwrap();
        for e in &edits {
            let path = match e { JsonEdit::Replace(p, _) | JsonEdit::Remove(p) => p.clone() };
            edit_json(&mut v, &path, e);
        }
        check_qtable(&serde_json::to_string_pretty(&v).unwrap())?;
    }
}

#[test]
fn the_unmutated_inputs_parse() {
    DriveCycle::from_csv_str("udds", udds_text()).unwrap();
    for text in qtable_jsons() {
        let state = persist::from_json(text).unwrap();
        qtable_oracle(text, &state).unwrap();
    }
    for k in [Kind::Plant, Kind::Controller] {
        ParsedModelDescription::parse(&k.description().xml()).unwrap();
    }
    ExtractedFmu::extract(&write_temp(&small_fmu()).1, &ExtractLimits::default()).unwrap();
}

#[test]
fn the_qtable_oracle_catches_a_table_that_differs_from_its_text() {
    for text in qtable_jsons() {
        let good = persist::from_json(text).unwrap();
        let mut value = good.clone();
        value.q.set(3, 2, value.q.get(3, 2) + 1.0);
        let mut visits = good.clone();
        visits.q.set_visit_count(4, 1, 99);
        let mut counter = good.clone();
        counter.iteration += 1;
        let mut axis = good.clone();
        axis.config.actions_nm.reverse();
        let mut soc = good.clone();
        soc.config.soc_bins = if good.config.soc_bins.is_empty() {
            vec![0.5]
        } else {
            Vec::new()
        };
        for (what, bad) in [
            ("a value", value),
            ("a visit count", visits),
            ("the iteration", counter),
            ("the action order", axis),
            ("the SOC bins", soc),
        ] {
            assert!(
                qtable_oracle(text, &bad).is_err(),
                "{what} changed after loading went unnoticed"
            );
        }
    }
}

// ----- modelDescription.xml (master) ----------------------------------------------------------------------------

fn xmls() -> &'static [String; 2] {
    static X: OnceLock<[String; 2]> = OnceLock::new();
    X.get_or_init(|| {
        [
            Kind::Plant.description().xml(),
            Kind::Controller.description().xml(),
        ]
    })
}

const XML_ALPHABET: &str = "[<>/=\"' a-zA-Z0-9.\\-:_&;#\n]{0,10}";

fn check_md(bytes: &[u8]) -> Result<(), TestCaseError> {
    if let Ok(md) = ParsedModelDescription::parse_bytes(bytes) {
        let _ = md.summary();
        for v in &md.model_variables {
            prop_assert!(
                md.variable(&v.name).is_some(),
                "variable {} not found by name",
                v.name
            );
        }
    }
    Ok(())
}

/// Attribute values the parser must check (numbers, enumerations, references).
fn attribute_value() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec![
            "",
            "-1",
            "0",
            "1",
            "4294967295",
            "4294967296",
            "99999999999999999999",
            "1e309",
            "nan",
            "inf",
            "-inf",
            "abc",
            "true",
            "false",
            "input",
            "output",
            "parameter",
            "local",
            "continuous",
            "fixed",
            "exact",
            "calculated",
            "2.0",
            "3.0",
            "1.0",
            "{guid}",
            "&amp;",
            "&lt;",
            "&#0;",
            "&#x110000;",
        ])
        .prop_map(str::to_string),
        "[0-9 .\\-]{0,12}",
    ]
}

proptest! {
    #![proptest_config(config(1))]

    #[test]
    fn model_description_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..400), text in any::<String>()) {
        check_md(&bytes)?;
        check_md(text.as_bytes())?;
        let mut with_root = b"<?xml version=\"1.0\"?><fmiModelDescription fmiVersion=\"2.0\" ".to_vec();
        with_root.extend_from_slice(&bytes);
        check_md(&with_root)?;
    }

    #[test]
    fn model_description_mutated_text(which in 0usize..2, edits in prop::collection::vec(edit(XML_ALPHABET), 1..5)) {
        check_md(apply(&xmls()[which], &edits).as_bytes())?;
    }

    #[test]
    fn model_description_mutated_attributes(which in 0usize..2, changes in prop::collection::vec((any::<usize>(), attribute_value()), 1..5)) {
        // Replace the values of randomly chosen attributes.
        let mut s = xmls()[which].clone();
        for (k, value) in changes {
            let quotes: Vec<usize> = s.match_indices("=\"").map(|(i, _)| i + 2).collect();
            let start = quotes[k % quotes.len()];
            let end = start + s[start..].find('"').unwrap();
            s.replace_range(start..end, &value.replace('"', "&quot;"));
        }
        check_md(s.as_bytes())?;
    }

    #[test]
    fn model_description_mutated_bytes(which in 0usize..2, flips in prop::collection::vec((any::<usize>(), any::<u8>()), 1..8)) {
        let mut b = xmls()[which].clone().into_bytes();
        for (i, x) in flips {
            let n = b.len();
            b[i % n] ^= x;
        }
        check_md(&b)?;
    }
}

// ----- .fmu archives (master) -----------------------------------------------------------------------------------

/// A small, valid FMU-shaped archive.
fn small_fmu() -> Vec<u8> {
    zip_of(&[
        ("modelDescription.xml", xmls()[0].as_bytes()),
        (
            "binaries/linux64/HevPlant.so",
            &[0x7f, b'E', b'L', b'F', 2, 1, 1, 0],
        ),
        ("resources/map.csv", b"a,b\n1,2\n3,4\n"),
        ("documentation/index.html", b"<html></html>"),
    ])
}

fn zip_of(entries: &[(&str, &[u8])]) -> Vec<u8> {
    let mut w = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    for (name, bytes) in entries {
        if w.start_file(*name, opts).is_ok() {
            w.write_all(bytes).unwrap();
        }
    }
    w.finish().unwrap().into_inner()
}

fn write_temp(bytes: &[u8]) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("fuzz.fmu");
    std::fs::write(&p, bytes).unwrap();
    (dir, p)
}

/// Extracts, and if accepted checks that everything extracted is a regular file or folder inside the root.
fn check_extract(bytes: &[u8]) -> Result<Option<Vec<String>>, TestCaseError> {
    let (_dir, path) = write_temp(bytes);
    let limits = ExtractLimits {
        max_total_size: 1 << 24,
        ..ExtractLimits::default()
    };
    match ExtractedFmu::extract(&path, &limits) {
        Err(e) => {
            prop_assert!(!e.to_string().is_empty());
            Ok(None)
        }
        Ok(x) => {
            let root = x.root().canonicalize().unwrap();
            let files: Vec<String> = x.files().map(str::to_string).collect();
            for f in &files {
                let p = root.join(f);
                let meta = std::fs::symlink_metadata(&p);
                prop_assert!(
                    meta.as_ref().is_ok_and(|m| m.is_file()),
                    "{}: not a regular file: {:?}",
                    f,
                    meta
                );
                prop_assert!(
                    p.canonicalize().unwrap().starts_with(&root),
                    "{} escapes the folder",
                    f
                );
            }
            let mut stack = vec![root.clone()];
            while let Some(d) = stack.pop() {
                for e in std::fs::read_dir(&d).unwrap() {
                    let e = e.unwrap();
                    let ty = e.file_type().unwrap();
                    prop_assert!(!ty.is_symlink(), "symlink {:?} extracted", e.path());
                    if ty.is_dir() {
                        stack.push(e.path());
                    }
                }
            }
            Ok(Some(files))
        }
    }
}

proptest! {
    #![proptest_config(config(4))]

    #[test]
    fn archive_arbitrary_and_mutated_bytes(
        random in prop::collection::vec(any::<u8>(), 0..600),
        flips in prop::collection::vec((any::<usize>(), any::<u8>()), 1..6),
        cut in any::<usize>(),
    ) {
        check_extract(&random)?;
        let good = small_fmu();
        let mut b = good.clone();
        for (i, x) in flips {
            let n = b.len();
            b[i % n] ^= x | 1;
        }
        check_extract(&b)?;
        check_extract(&good[..cut % good.len()])?;
    }

    #[test]
    fn archive_entry_names(names in prop::collection::vec(prop_oneof![
        3 => prop::string::string_regex("[a-z./\\\\:]{1,12}").unwrap(),
        1 => prop::sample::select(vec!["../x", "/etc/x", "C:/x", "a/../../x", "./a", "a//b", "a/./b", "a\\b", "modelDescription.xml", "a/", ".", ".."]).prop_map(str::to_string),
        1 => any::<String>(),
    ], 1..5)) {
        let entries: Vec<(&str, &[u8])> = names.iter().map(|n| (n.as_str(), &b"x"[..])).collect();
        let bytes = zip_of(&entries);
        if let Some(files) = check_extract(&bytes)? {
            for f in &files {
                // What makes a name unsafe on this platform (the drive-letter rule is the subject of
                // `an_entry_with_a_drive_letter_after_dot_slash_is_refused`).
                prop_assert!(
                    !f.starts_with('/') && !f.contains('\\') && !f.contains('\0') && !f.split('/').any(|p| p == ".." || p.is_empty() || p == "."),
                    "extracted an unsafe name {:?}", f
                );
            }
        }
    }

    #[test]
    fn entry_name_check(name in any::<String>(), pathish in prop::string::string_regex("[a./\\\\:C]{0,10}").unwrap()) {
        for n in [&name, &pathish] {
            if let Ok(parts) = safe_components(n) {
                for p in parts {
                    prop_assert!(!p.is_empty() && p != "." && p != "..", "{:?} -> part {:?}", n, p);
                    prop_assert!(!p.contains('/') && !p.contains('\\') && !p.contains('\0'), "{:?} -> part {:?}", n, p);
                }
                prop_assert!(!n.starts_with('/'), "{:?} accepted", n);
            }
        }
    }
}

#[test]
fn an_entry_with_a_drive_letter_after_dot_slash_is_refused() {
    // BUG (master/src/fmi/archive.rs, safe_components): the drive-letter rule looks at the first two bytes of the raw
    // name, before "./" and "//" are normalised away, so "./C:x" is accepted and extracted as "C:x", a name that
    // safe_components itself refuses ("the name starts with a drive letter"). Harmless on Linux; inconsistent with
    // the documented rule (and unsafe on a platform where "C:" means a drive). Found by archive_entry_names.
    assert!(safe_components("C:x").is_err());
    for name in ["./C:x", ".//C:/x", "././c:"] {
        assert!(
            safe_components(name).is_err(),
            "{name:?} accepted by safe_components"
        );
        let bytes = zip_of(&[("modelDescription.xml", xmls()[0].as_bytes()), (name, b"x")]);
        let (_dir, path) = write_temp(&bytes);
        let r = ExtractedFmu::extract(&path, &ExtractLimits::default());
        assert!(
            r.is_err(),
            "archive entry {name:?} extracted as {:?}",
            r.unwrap().files().collect::<Vec<_>>()
        );
    }
}
