//! The Q-table file: the whole [`LearningState`] in human-readable JSON, written atomically, versioned, and checked
//! on load so that a corrupt or mismatched file is an error, never a silent reset.
//!
//! # Format (`hevsim-qtable`, version 1)
//!
//! ```json
//! {
//!   "format": "hevsim-qtable",
//!   "version": 1,
//!   "config": {
//!     "name": "paper",
//!     "speed_bins_mph": [0.0, 16.0, 32.0, 48.0, 64.0],
//!     "torque_bins_nm": [0.0, 100.0, 200.0, 300.0, 400.0],
//!     "actions_nm": [-100.0, -81.57894736842105, ..., 250.0],
//!     "soc_bins": [],
//!     "default_action": 9,
//!     "alpha": 0.1,
//!     "alpha_schedule": {"kind": "constant"},
//!     "gamma": 1.0,
//!     "epsilon": 0.1,
//!     "epsilon_min": 0.0,
//!     "epsilon_half_life": null,
//!     "experience_filter": "paper_greedy",
//!     "ecms_warm": "experience",
//!     "reward": {"s_dis": 3.0, "s_chg": 3.0, "eta_dis": 0.95, "eta_chg": 0.95,
//!                "q_lhv_j_per_kg": 42600000.0, "offset": 1.0, "dt_s": 1.0, "distance_credit_kg_per_m": 0.0},
//!     "heuristic": {"speed_below_mph": 20.0, "torque_demand_above_nm": 50.0,
//!                   "em_torque_at_least_nm": 200.0, "value": 1.0}
//!   },
//!   "warm_start": "cold",
//!   "seed": 1,
//!   "r_tot": 1369.12,
//!   "iteration": 12,
//!   "next_run": "exploration",
//!   "updates": 3,
//!   "plant": {"model_name": "HevPlant", "guid": "{...}", "file": "HevPlant.fmu", "parameters": {}, "controller_model": null},
//!   "q": [
//!     {"state": 0, "speed_mph": 0.0, "torque_nm": 0.0, "values": [0.0, ..., 0.0]},
//!     ...
//!   ]
//! }
//! ```
//!
//! - `config` is the learning configuration the table was learned with ([`QConfig`]; units in the key names).
//! - `warm_start` is `"cold"`, `"ecms"` or `"heuristic"`; `seed` the training seed (an unsigned 64-bit integer).
//! - `r_tot` is the experience-evaluation criterion (return of the last greedy run, 0 before the first);
//!   `iteration` the number of completed iterations; `next_run` `"exploration"` or `"greedy"`; `updates` the number
//!   of accepted experiences.
//! - `plant` is the plant the table was learned on ([`crate::plant_record`]), written only when the controller was
//!   given one: a file without it (older files, other importers) loads with the plant unknown.
//! - `q` has one row per state, in state order `state = (speed_bin * n_torque_bins + torque_bin) * n_soc_bins +
//!   soc_bin` (`speed_bin * n_torque_bins + torque_bin` without SOC bins), each labelled with its bin values (and
//!   `"soc"` only when the configuration has SOC bins), and one value per action in the order of
//!   `config.actions_nm`. Configurations that keep visit counts ([`QConfig::tracks_visits`]: visit-count alpha,
//!   ECMS model warm start) add `"visits": [n, ...]` to each row, one count per action (also written whenever a
//!   count is not 0).
//! - Fields added after the first release of version 1 are optional and default to the paper's behaviour:
//!   `soc_bins` (`[]`), `alpha_schedule` (`{"kind": "constant"}`, or `{"kind": "visit_count", "min": 0.02}`),
//!   `epsilon_min` (0), `epsilon_half_life` (`null`: constant epsilon), `experience_filter` (`"paper_greedy"` or
//!   `"none"`), `ecms_warm` (`"experience"` or `"model_all_actions"`), `reward.distance_credit_kg_per_m` (0), and
//!   the rows' `visits` (zeros). Older files therefore load as what they are, `paper` tables.
//! - Numbers are written in the shortest form that reads back to the same f64, so a save/load round trip is exact.
//!   Non-finite values cannot be written (saving refuses) and are rejected on load.
//!
//! Reading checks, in this order, and reports the file and the problem: readable JSON (else "not valid JSON",
//! e.g. truncated); `format` and `version`; the fields and their types; a valid `config`; one row per state with
//! the right labels and one finite value per action. [`load_compatible`] then compares the file with the
//! controller's settings: the state/action layout (`speed_bins_mph`, `torque_bins_nm`, `actions_nm`) must always
//! match (and `soc_bins`); when training continues, every learning setting (config name, default action, alpha and
//! its schedule, gamma, epsilon and its schedule, experience filter, ECMS warm start mode, reward constants and
//! distance credit, heuristic rule, warm start, seed) must match too, since mixing them would make one table out of
//! two experiments. The error names the field and both values.
//!
//! Writing is atomic: the text goes to a temporary file `.<name>.<pid>.tmp` in the same directory, which is
//! fsynced, renamed over the target, and the directory is fsynced. A crash at any point leaves either the old file
//! or the new one, never a mixture (a stale temporary file may remain; the next save overwrites it). [`save_with`]
//! without sync skips both fsyncs and swaps the two names instead of renaming (see `replace_unsynced`): still atomic,
//! not durable. `HEVSIM_TEST_ABORT_SAVE` (tests only, see `abort_point`) aborts a save between the two steps.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::config::{AlphaSchedule, EcmsWarm, ExperienceFilter, QConfig};
use crate::error::ControlError;
use crate::learning::{LearningState, NextRun, WarmStart};
use crate::plant_record::PlantRecord;
use crate::qtable::QTable;

/// Value of the `format` field.
pub const FORMAT: &str = "hevsim-qtable";
/// The version this build writes and reads.
pub const VERSION: u64 = 1;

fn num(x: f64) -> String {
    serde_json::to_string(&x).unwrap_or_else(|_| "null".to_string())
}

fn str_lit(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| "\"\"".to_string())
}

fn num_list(v: &[f64]) -> String {
    let mut out = Vec::new();
    write_num_list(&mut out, v);
    String::from_utf8(out).unwrap_or_default()
}

/// `x` as [`num`] writes it, appended without an intermediate String (the rows hold most of a file's numbers).
fn write_num(out: &mut Vec<u8>, x: f64) {
    if serde_json::to_writer(&mut *out, &x).is_err() {
        out.extend_from_slice(b"null");
    }
}

fn write_num_list(out: &mut Vec<u8>, v: &[f64]) {
    out.push(b'[');
    for (i, &x) in v.iter().enumerate() {
        if i > 0 {
            out.extend_from_slice(b", ");
        }
        write_num(out, x);
    }
    out.push(b']');
}

/// `x` in decimal, as `{x}` formats it, without the formatting machinery (a file holds hundreds of counts).
fn write_count(out: &mut Vec<u8>, mut x: u64) {
    let mut digits = [0u8; 20];
    let mut n = digits.len();
    loop {
        n -= 1;
        digits[n] = b'0' + (x % 10) as u8;
        x /= 10;
        if x == 0 {
            break;
        }
    }
    out.extend_from_slice(&digits[n..]);
}

fn write_count_list(out: &mut Vec<u8>, v: &[u64]) {
    out.push(b'[');
    for (i, &x) in v.iter().enumerate() {
        if i > 0 {
            out.extend_from_slice(b", ");
        }
        write_count(out, x);
    }
    out.push(b']');
}

fn alpha_schedule_json(a: &AlphaSchedule) -> String {
    match a {
        AlphaSchedule::Constant => "{\"kind\": \"constant\"}".to_string(),
        AlphaSchedule::VisitCount { min } => {
            format!("{{\"kind\": \"visit_count\", \"min\": {}}}", num(*min))
        }
    }
}

fn filter_str(f: ExperienceFilter) -> &'static str {
    match f {
        ExperienceFilter::PaperGreedy => "paper_greedy",
        ExperienceFilter::None => "none",
    }
}

fn ecms_warm_str(e: EcmsWarm) -> &'static str {
    match e {
        EcmsWarm::Experience => "experience",
        EcmsWarm::ModelAllActions => "model_all_actions",
    }
}

fn opt_num(x: Option<f64>) -> String {
    x.map_or("null".to_string(), num)
}

/// The file text of a learning state. Errors (the problem, without the path) if a value is not finite.
///
/// The layout is written here rather than by serde's pretty printer, which would put every number of a row on a
/// line of its own: one state per line is what keeps a table readable. Every number and string goes through
/// serde_json; the loader reads the file with serde (`FileV1`).
pub fn to_json(state: &LearningState) -> Result<String, String> {
    let c = &state.config;
    let r = &c.reward;
    let h = &c.heuristic;
    if !state.r_tot.is_finite() {
        return Err(format!("r_tot = {} is not finite", state.r_tot));
    }
    if let Some(i) = state.q.values().iter().position(|v| !v.is_finite()) {
        let n = state.q.n_actions().max(1);
        return Err(format!(
            "Q value of state {} action {} is {} (not finite)",
            i / n,
            i % n,
            state.q.values()[i]
        ));
    }
    if let AlphaSchedule::VisitCount { min } = c.alpha_schedule {
        if !min.is_finite() {
            return Err(format!("alpha_schedule.min = {min} is not finite"));
        }
    }
    for (field, x) in [
        ("epsilon_min", c.epsilon_min),
        ("epsilon_half_life", c.epsilon_half_life.unwrap_or(1.0)),
        ("distance_credit", r.distance_credit_kg_per_m),
    ] {
        if !x.is_finite() {
            return Err(format!("{field} = {x} is not finite"));
        }
    }
    if state.q.n_states() != c.n_states() || state.q.n_actions() != c.n_actions() {
        return Err(format!(
            "the Q table is {} x {} but the configuration has {} states x {} actions",
            state.q.n_states(),
            state.q.n_actions(),
            c.n_states(),
            c.n_actions()
        ));
    }
    let mut out: Vec<u8> = Vec::with_capacity(1024 + 32 * state.q.values().len());
    out.extend_from_slice(b"{\n");
    let _ = writeln!(out, "  \"format\": {},", str_lit(FORMAT));
    let _ = writeln!(out, "  \"version\": {VERSION},");
    out.extend_from_slice(b"  \"config\": {\n");
    let _ = writeln!(out, "    \"name\": {},", str_lit(&c.name));
    let _ = writeln!(
        out,
        "    \"speed_bins_mph\": {},",
        num_list(&c.speed_bins_mph)
    );
    let _ = writeln!(
        out,
        "    \"torque_bins_nm\": {},",
        num_list(&c.torque_bins_nm)
    );
    let _ = writeln!(out, "    \"actions_nm\": {},", num_list(&c.actions_nm));
    let _ = writeln!(out, "    \"soc_bins\": {},", num_list(&c.soc_bins));
    let _ = writeln!(out, "    \"default_action\": {},", c.default_action);
    let _ = writeln!(out, "    \"alpha\": {},", num(c.alpha));
    let _ = writeln!(
        out,
        "    \"alpha_schedule\": {},",
        alpha_schedule_json(&c.alpha_schedule)
    );
    let _ = writeln!(out, "    \"gamma\": {},", num(c.gamma));
    let _ = writeln!(out, "    \"epsilon\": {},", num(c.epsilon));
    let _ = writeln!(out, "    \"epsilon_min\": {},", num(c.epsilon_min));
    let _ = writeln!(
        out,
        "    \"epsilon_half_life\": {},",
        opt_num(c.epsilon_half_life)
    );
    let _ = writeln!(
        out,
        "    \"experience_filter\": {},",
        str_lit(filter_str(c.experience_filter))
    );
    let _ = writeln!(
        out,
        "    \"ecms_warm\": {},",
        str_lit(ecms_warm_str(c.ecms_warm))
    );
    let _ = writeln!(out,
        "    \"reward\": {{\"s_dis\": {}, \"s_chg\": {}, \"eta_dis\": {}, \"eta_chg\": {}, \"q_lhv_j_per_kg\": {}, \"offset\": {}, \"dt_s\": {}, \"distance_credit_kg_per_m\": {}}},",
        num(r.s_dis),
        num(r.s_chg),
        num(r.eta_dis),
        num(r.eta_chg),
        num(r.q_lhv_j_per_kg),
        num(r.offset),
        num(r.dt_s),
        num(r.distance_credit_kg_per_m)
    );
    let _ = writeln!(out,
        "    \"heuristic\": {{\"speed_below_mph\": {}, \"torque_demand_above_nm\": {}, \"em_torque_at_least_nm\": {}, \"value\": {}}}",
        num(h.speed_below_mph),
        num(h.torque_demand_above_nm),
        num(h.em_torque_at_least_nm),
        num(h.value)
    );
    out.extend_from_slice(b"  },\n");
    let _ = writeln!(
        out,
        "  \"warm_start\": {},",
        str_lit(state.warm_start.as_str())
    );
    let _ = writeln!(out, "  \"seed\": {},", state.seed);
    let _ = writeln!(out, "  \"r_tot\": {},", num(state.r_tot));
    let _ = writeln!(out, "  \"iteration\": {},", state.iteration);
    let _ = writeln!(out, "  \"next_run\": {},", str_lit(state.next_run.as_str()));
    let _ = writeln!(out, "  \"updates\": {},", state.updates);
    if let Some(p) = &state.plant {
        let _ = writeln!(out, "  \"plant\": {},", p.to_json());
    }
    out.extend_from_slice(b"  \"q\": [\n");
    let ns = state.q.n_states();
    let write_visits = c.tracks_visits() || state.q.visits().iter().any(|&n| n != 0);
    for s in 0..ns {
        let (v, t) = c.state_values(s);
        out.extend_from_slice(b"    {\"state\": ");
        write_count(&mut out, s as u64);
        out.extend_from_slice(b", \"speed_mph\": ");
        write_num(&mut out, v);
        out.extend_from_slice(b", \"torque_nm\": ");
        write_num(&mut out, t);
        if let Some(x) = c.state_soc(s) {
            out.extend_from_slice(b", \"soc\": ");
            write_num(&mut out, x);
        }
        out.extend_from_slice(b", \"values\": ");
        write_num_list(&mut out, state.q.row(s));
        if write_visits {
            out.extend_from_slice(b", \"visits\": ");
            write_count_list(&mut out, state.q.visits_row(s));
        }
        out.extend_from_slice(if s + 1 < ns { b"},\n" } else { b"}\n" });
    }
    out.extend_from_slice(b"  ]\n}\n");
    String::from_utf8(out).map_err(|e| format!("internal: not UTF-8: {e}"))
}

#[derive(Deserialize)]
struct FileV1 {
    config: QConfig,
    warm_start: String,
    seed: u64,
    r_tot: Option<f64>,
    iteration: u64,
    next_run: String,
    updates: u64,
    #[serde(default)]
    plant: Option<PlantRecord>,
    q: Vec<RowV1>,
}

#[derive(Deserialize)]
struct RowV1 {
    state: usize,
    speed_mph: f64,
    torque_nm: f64,
    #[serde(default)]
    soc: Option<f64>,
    values: Vec<Option<f64>>,
    #[serde(default)]
    visits: Option<Vec<u64>>,
}

/// Parse file text into a learning state; the error is the problem (without the path).
pub fn from_json(text: &str) -> Result<LearningState, String> {
    if text.trim().is_empty() {
        return Err("the file is empty".to_string());
    }
    let value: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| format!("not valid JSON (truncated or corrupt?): {e}"))?;
    let format = value.get("format").and_then(|f| f.as_str());
    if format != Some(FORMAT) {
        let found = value
            .get("format")
            .map_or("missing".to_string(), |f| f.to_string());
        return Err(format!(
            "not a hevsim Q-table: `format` is {found}, expected \"{FORMAT}\""
        ));
    }
    match value.get("version").and_then(|v| v.as_u64()) {
        Some(VERSION) => {}
        _ => {
            let found = value
                .get("version")
                .map_or("missing".to_string(), |v| v.to_string());
            return Err(format!(
                "`version` {found} is not supported (this build reads version {VERSION})"
            ));
        }
    }
    let file: FileV1 = serde_json::from_value(value).map_err(|e| format!("bad contents: {e}"))?;
    let config = file.config;
    config
        .validate()
        .map_err(|e| format!("bad `config`: {e}"))?;
    let warm_start: WarmStart = file
        .warm_start
        .parse()
        .map_err(|e| format!("bad contents: {e}"))?;
    let next_run: NextRun = file
        .next_run
        .parse()
        .map_err(|e| format!("bad contents: {e}"))?;
    let r_tot = match file.r_tot {
        Some(x) if x.is_finite() => x,
        _ => {
            return Err(
                "`r_tot` is missing or null (non-finite values are not allowed)".to_string(),
            )
        }
    };
    let (ns, na) = (config.n_states(), config.n_actions());
    if file.q.len() != ns {
        return Err(format!(
            "`q` has {} rows, the configuration has {ns} states ({} speed bins x {} torque bins)",
            file.q.len(),
            config.n_speed_bins(),
            config.n_torque_bins()
        ));
    }
    let mut values = Vec::with_capacity(ns * na);
    let mut visits = Vec::with_capacity(ns * na);
    for (s, row) in file.q.iter().enumerate() {
        let (v, t) = config.state_values(s);
        if row.state != s || row.speed_mph != v || row.torque_nm != t {
            return Err(format!(
                "`q` row {s} is labelled state {} ({} mph, {} N.m), expected state {s} ({v} mph, {t} N.m)",
                row.state, row.speed_mph, row.torque_nm
            ));
        }
        let soc = config.state_soc(s);
        if row.soc != soc {
            return Err(match (row.soc, soc) {
                (_, None) => {
                    format!("`q` row {s} has a `soc` label but the configuration has no `soc_bins`")
                }
                (None, Some(x)) => format!("`q` row {s} has no `soc` label, expected {x}"),
                (Some(y), Some(x)) => {
                    format!("`q` row {s} is labelled SOC {y}, expected SOC {x}")
                }
            });
        }
        match &row.visits {
            None => visits.extend(std::iter::repeat_n(0, na)),
            Some(n) if n.len() == na => visits.extend_from_slice(n),
            Some(n) => {
                return Err(format!(
                    "`q` row {s} has {} visit counts, the configuration has {na} actions",
                    n.len()
                ))
            }
        }
        if row.values.len() != na {
            return Err(format!(
                "`q` row {s} has {} values, the configuration has {na} actions",
                row.values.len()
            ));
        }
        for (a, x) in row.values.iter().enumerate() {
            match x {
                Some(x) if x.is_finite() => values.push(*x),
                _ => {
                    return Err(format!(
                        "`q` row {s} value {a} is null (non-finite values are not allowed)"
                    ))
                }
            }
        }
    }
    let q = QTable::from_values(ns, na, values)
        .and_then(|q| q.with_visits(visits))
        .ok_or_else(|| "internal: Q table size".to_string())?;
    Ok(LearningState {
        config,
        warm_start,
        seed: file.seed,
        q,
        r_tot,
        iteration: file.iteration,
        next_run,
        updates: file.updates,
        plant: file.plant,
    })
}

/// The text last written to or read from each file by this process, with the state it parses to.
///
/// Parsing is a pure function of the text, and a saved state reads back bit for bit ([`to_json`] writes the shortest
/// exact form), so a file whose bytes equal the remembered ones is not parsed again. Training reads back, at the
/// start of every run, the file it wrote at the end of the previous one: this skips almost all of that cost. The
/// comparison is on the whole content, so a file changed by anyone else is parsed as usual.
struct Memo {
    entries: Vec<(PathBuf, Vec<u8>, LearningState)>,
}

/// More files than one process trains at once; beyond this the oldest entry is dropped.
const MEMO_FILES: usize = 64;

static MEMO: std::sync::Mutex<Memo> = std::sync::Mutex::new(Memo {
    entries: Vec::new(),
});

impl Memo {
    fn with<R>(f: impl FnOnce(&mut Memo) -> R) -> R {
        f(&mut MEMO.lock().unwrap_or_else(|p| p.into_inner()))
    }

    fn get(&self, path: &Path, bytes: &[u8]) -> Option<LearningState> {
        self.entries
            .iter()
            .find(|(p, b, _)| p == path && b == bytes)
            .map(|(_, _, st)| st.clone())
    }

    fn put(&mut self, path: &Path, bytes: Vec<u8>, state: LearningState) {
        self.entries.retain(|(p, _, _)| p != path);
        if self.entries.len() >= MEMO_FILES {
            self.entries.remove(0);
        }
        self.entries.push((path.to_path_buf(), bytes, state));
    }

    fn forget(&mut self, path: &Path) {
        self.entries.retain(|(p, _, _)| p != path);
    }
}

/// Read a Q-table file. Every problem is an error naming the file.
pub fn load(path: &Path) -> Result<LearningState, ControlError> {
    let bytes = fs::read(path).map_err(|e| ControlError::io(path, "read Q-table file", &e))?;
    if let Some(st) = Memo::with(|m| m.get(path, &bytes)) {
        return Ok(st);
    }
    let text = std::str::from_utf8(&bytes)
        .map_err(|e| ControlError::file(path, format!("not UTF-8 text: {e}")))?;
    let st = from_json(text).map_err(|p| ControlError::file(path, p))?;
    Memo::with(|m| m.put(path, bytes, st.clone()));
    Ok(st)
}

/// Read the Q-table file at `path` for a controller with `config`, `warm_start` and `seed`: `Ok(None)` if there is
/// no file; an error if it is unusable or learned with another state/action layout; with `continue_training`, also
/// an error if any learning setting differs (the message names the field and both values).
pub fn load_compatible(
    path: &Path,
    config: &QConfig,
    warm_start: WarmStart,
    seed: u64,
    continue_training: bool,
) -> Result<Option<LearningState>, ControlError> {
    match fs::metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(ControlError::io(path, "read Q-table file", &e)),
        Ok(m) if m.is_dir() => return Err(ControlError::file(path, "is a directory, not a file")),
        Ok(_) => {}
    }
    let st = load(path)?;
    let fc = &st.config;
    let mismatch = |field: &str, file: String, ours: String, why: &str| {
        ControlError::file(
            path,
            format!("was learned with `{field}` = {file}, this controller has {ours}; {why}"),
        )
    };
    const LAYOUT: &str = "the table has another state/action layout";
    if fc.speed_bins_mph != config.speed_bins_mph {
        return Err(mismatch(
            "speed_bins_mph",
            format!("{:?}", fc.speed_bins_mph),
            format!("{:?}", config.speed_bins_mph),
            LAYOUT,
        ));
    }
    if fc.torque_bins_nm != config.torque_bins_nm {
        return Err(mismatch(
            "torque_bins_nm",
            format!("{:?}", fc.torque_bins_nm),
            format!("{:?}", config.torque_bins_nm),
            LAYOUT,
        ));
    }
    if fc.actions_nm != config.actions_nm {
        return Err(mismatch(
            "actions_nm",
            format!("{:?}", fc.actions_nm),
            format!("{:?}", config.actions_nm),
            LAYOUT,
        ));
    }
    if fc.soc_bins != config.soc_bins {
        return Err(mismatch(
            "soc_bins",
            format!("{:?}", fc.soc_bins),
            format!("{:?}", config.soc_bins),
            LAYOUT,
        ));
    }
    if continue_training {
        const MIX: &str = "continuing its training with other settings would mix two experiments \
                           (use another qtable_path, or learning = \"off\" to only use the table)";
        let (r0, r1) = (&fc.reward, &config.reward);
        let (h0, h1) = (&fc.heuristic, &config.heuristic);
        let reals = [
            ("alpha", fc.alpha, config.alpha),
            ("gamma", fc.gamma, config.gamma),
            ("epsilon", fc.epsilon, config.epsilon),
            ("s_dis", r0.s_dis, r1.s_dis),
            ("s_chg", r0.s_chg, r1.s_chg),
            ("eta_dis", r0.eta_dis, r1.eta_dis),
            ("eta_chg", r0.eta_chg, r1.eta_chg),
            ("q_lhv", r0.q_lhv_j_per_kg, r1.q_lhv_j_per_kg),
            ("reward_offset", r0.offset, r1.offset),
            ("dt", r0.dt_s, r1.dt_s),
            (
                "distance_credit",
                r0.distance_credit_kg_per_m,
                r1.distance_credit_kg_per_m,
            ),
            ("epsilon_min", fc.epsilon_min, config.epsilon_min),
            (
                "heuristic.speed_below_mph",
                h0.speed_below_mph,
                h1.speed_below_mph,
            ),
            (
                "heuristic.torque_demand_above_nm",
                h0.torque_demand_above_nm,
                h1.torque_demand_above_nm,
            ),
            (
                "heuristic.em_torque_at_least_nm",
                h0.em_torque_at_least_nm,
                h1.em_torque_at_least_nm,
            ),
            ("heuristic.value", h0.value, h1.value),
        ];
        for (field, a, b) in reals {
            if a != b {
                return Err(mismatch(field, num(a), num(b), MIX));
            }
        }
        let texts = [
            (
                "epsilon_half_life",
                opt_num(fc.epsilon_half_life),
                opt_num(config.epsilon_half_life),
            ),
            (
                "alpha_schedule",
                alpha_schedule_json(&fc.alpha_schedule),
                alpha_schedule_json(&config.alpha_schedule),
            ),
            (
                "experience_filter",
                str_lit(filter_str(fc.experience_filter)),
                str_lit(filter_str(config.experience_filter)),
            ),
            (
                "ecms_warm",
                str_lit(ecms_warm_str(fc.ecms_warm)),
                str_lit(ecms_warm_str(config.ecms_warm)),
            ),
        ];
        for (field, a, b) in texts {
            if a != b {
                return Err(mismatch(field, a, b, MIX));
            }
        }
        if fc.name != config.name {
            return Err(mismatch(
                "config",
                str_lit(&fc.name),
                str_lit(&config.name),
                MIX,
            ));
        }
        if fc.default_action != config.default_action {
            return Err(mismatch(
                "default_action",
                fc.default_action.to_string(),
                config.default_action.to_string(),
                MIX,
            ));
        }
        if st.warm_start != warm_start {
            return Err(mismatch(
                "warm_start",
                str_lit(st.warm_start.as_str()),
                str_lit(warm_start.as_str()),
                MIX,
            ));
        }
        if st.seed != seed {
            return Err(mismatch("seed", st.seed.to_string(), seed.to_string(), MIX));
        }
    }
    Ok(Some(st))
}

/// Write the learning state to `path` atomically and durably (see the module documentation).
pub fn save(path: &Path, state: &LearningState) -> Result<(), ControlError> {
    save_with(path, state, true)
}

/// [`save`]; with `sync = false` the file is still replaced atomically (a crash of the process leaves the old file
/// or the new one) but not fsynced, so a power loss may lose it: for a caller that makes its own checkpoints
/// durable, as `hevsim train` does at every commit.
pub fn save_with(path: &Path, state: &LearningState, sync: bool) -> Result<(), ControlError> {
    let text =
        to_json(state).map_err(|p| ControlError::file(path, format!("refusing to write: {p}")))?;
    match write_atomic(path, text.as_bytes(), None, sync) {
        Ok(()) => {
            Memo::with(|m| m.put(path, text.into_bytes(), state.clone()));
            Ok(())
        }
        Err(e) => {
            Memo::with(|m| m.forget(path));
            Err(e)
        }
    }
}

/// The directory a file path lives in ("." for a bare file name).
fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// The temporary file used while writing `path`.
pub(crate) fn temp_path(path: &Path) -> Result<PathBuf, ControlError> {
    let name = path
        .file_name()
        .ok_or_else(|| ControlError::file(path, "is not a file path (no file name)"))?;
    let mut tmp = std::ffi::OsString::from(".");
    tmp.push(name);
    tmp.push(format!(".{}.tmp", std::process::id()));
    Ok(parent_dir(path).join(tmp))
}

/// Check, without writing anything, that `path` could be saved: its directory exists and is a directory, and the
/// path is not a directory. Lets a training run fail at its start rather than after a whole drive cycle.
pub fn check_writable(path: &Path) -> Result<(), ControlError> {
    temp_path(path)?;
    let dir = parent_dir(path);
    match fs::metadata(&dir) {
        Err(e) => {
            return Err(ControlError::io(
                path,
                "write Q-table file (its directory)",
                &e,
            ))
        }
        Ok(m) if !m.is_dir() => {
            return Err(ControlError::Io {
                path: path.to_path_buf(),
                operation: "write Q-table file",
                error: format!("`{}` is not a directory", dir.display()),
            })
        }
        Ok(_) => {}
    }
    if let Ok(m) = fs::metadata(path) {
        if m.is_dir() {
            return Err(ControlError::file(path, "is a directory, not a file"));
        }
    }
    Ok(())
}

/// Put `tmp` in place of `path`, atomically, for a file that is not fsynced. A rename over an existing file makes
/// ext4 (`auto_da_alloc`) start writing the new file out at once, a disk write per save that an unsynced save is
/// meant not to wait for (training saves after every run); swapping the two names (`RENAME_EXCHANGE`: `path` is
/// the old file or the new one at every instant) and removing the old one does not. Falls back to a rename where
/// the swap is not available (no old file yet, another file system or system, Windows).
fn replace_unsynced(tmp: &Path, path: &Path) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::ffi::OsStrExt;
        if let (Ok(a), Ok(b)) = (
            std::ffi::CString::new(tmp.as_os_str().as_bytes()),
            std::ffi::CString::new(path.as_os_str().as_bytes()),
        ) {
            // SAFETY: two valid NUL-terminated paths relative to the working directory; no memory is shared.
            let rc = unsafe {
                libc::renameat2(
                    libc::AT_FDCWD,
                    a.as_ptr(),
                    libc::AT_FDCWD,
                    b.as_ptr(),
                    libc::RENAME_EXCHANGE,
                )
            };
            if rc == 0 {
                // `tmp` now names the old file. The new one is in place whatever happens next: a crash (or a
                // failure) before the old one is removed leaves a stale temporary file, as a crash while writing
                // would, which the next save replaces.
                let _ = fs::remove_file(tmp);
                return Ok(());
            }
        }
    }
    fs::rename(tmp, path)
}

/// Write `bytes` to `path` through a temporary file + fsync + rename + directory fsync (without the fsyncs when
/// `sync` is false). `crash_after = Some(n)` (tests only) stops after writing n bytes of the temporary file, as a
/// crash would, and returns an error.
///
/// The replacement is the atomic one each platform offers. On Linux: `rename(2)` over the existing file after the
/// fsync, the standard atomic replace (or the swap of `replace_unsynced` when not syncing). On Windows,
/// `std::fs::rename` already is the platform's replace: it renames the open temporary file with
/// `SetFileInformationByHandle(FileRenameInfoEx)` and `FILE_RENAME_FLAG_REPLACE_IF_EXISTS |
/// FILE_RENAME_FLAG_POSIX_SEMANTICS`, falling back to `MoveFileExW(MOVEFILE_REPLACE_EXISTING)` where the file
/// system lacks that call; both replace the target in one step. `MOVEFILE_WRITE_THROUGH` would add nothing: it
/// only waits for a move done as copy and delete between volumes, and the temporary file is in the target's
/// directory. A Windows directory cannot be opened and flushed as a file, so the directory fsync is Unix only
/// (NTFS journals the rename).
pub(crate) fn write_atomic(
    path: &Path,
    bytes: &[u8],
    crash_after: Option<usize>,
    sync: bool,
) -> Result<(), ControlError> {
    const OP: &str = "write Q-table file";
    let tmp = temp_path(path)?;
    let mut f = fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .open(&tmp)
        .map_err(|e| ControlError::io(path, OP, &e))?;
    if let Some(n) = crash_after {
        let n = n.min(bytes.len());
        f.write_all(&bytes[..n])
            .map_err(|e| ControlError::io(path, OP, &e))?;
        let _ = f.sync_all();
        return Err(ControlError::Usage(format!(
            "simulated crash after writing {n} bytes of {}",
            tmp.display()
        )));
    }
    let written = f
        .write_all(bytes)
        .and_then(|_| if sync { f.sync_all() } else { Ok(()) });
    drop(f);
    if written.is_ok() {
        abort_point::temp_written(path)?;
    }
    let replaced = written.and_then(|_| {
        if sync {
            fs::rename(&tmp, path)
        } else {
            replace_unsynced(&tmp, path)
        }
    });
    if let Err(e) = replaced {
        let _ = fs::remove_file(&tmp);
        return Err(ControlError::io(path, OP, &e));
    }
    #[cfg(unix)]
    if sync {
        if let Ok(d) = fs::File::open(parent_dir(path)) {
            d.sync_all()
                .map_err(|e| ControlError::io(path, "sync the directory of Q-table file", &e))?;
        }
    }
    Ok(())
}

/// A test-only fault point in the atomic save.
///
/// `HEVSIM_TEST_ABORT_SAVE=N` makes the process abort (`std::process::abort`: as abrupt as a SIGKILL) at the N-th
/// save of the process (counted from 1 over every file and instance), after the temporary file is written (and
/// fsynced when syncing) and before it replaces the file. A kill from outside cannot be aimed at that instant, so the
/// crash tests of `hevsim train` use this variable to check that the previous file is then intact. It is read on the
/// save path only, once per process; it is for tests only, a user has no reason to set it.
mod abort_point {
    use std::path::Path;
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::OnceLock;

    use crate::error::ControlError;

    /// The environment variable.
    pub const VAR: &str = "HEVSIM_TEST_ABORT_SAVE";

    fn parse(value: &str) -> Result<u64, String> {
        value
            .parse::<u64>()
            .ok()
            .filter(|&n| n >= 1)
            .ok_or_else(|| format!("{VAR}={value:?} is not an integer >= 1"))
    }

    /// The save's temporary file for `path` is written: abort if this is the save the variable names. An unreadable
    /// variable fails the save (a test that sets it wrongly must not pass for lack of a crash).
    pub fn temp_written(path: &Path) -> Result<(), ControlError> {
        static SETTING: OnceLock<Result<Option<u64>, String>> = OnceLock::new();
        static SAVES: AtomicU64 = AtomicU64::new(0);
        let setting = SETTING.get_or_init(|| match std::env::var(VAR) {
            Ok(v) => parse(&v).map(Some),
            Err(std::env::VarError::NotPresent) => Ok(None),
            Err(std::env::VarError::NotUnicode(v)) => Err(format!("{VAR}={v:?} is not UTF-8")),
        });
        match setting {
            Err(e) => Err(ControlError::Usage(e.clone())),
            Ok(Some(n)) => {
                if SAVES.fetch_add(1, Ordering::SeqCst) + 1 == *n {
                    eprintln!(
                        "{VAR}: aborting at save {n}, before replacing {}",
                        path.display()
                    );
                    std::process::abort();
                }
                Ok(())
            }
            Ok(None) => Ok(()),
        }
    }

    #[cfg(test)]
    #[test]
    fn parses_a_count() {
        assert_eq!(parse("3"), Ok(3));
        assert!(parse("0").unwrap_err().contains("\"0\""));
        assert!(parse("x").unwrap_err().contains(VAR));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qtable::Transition;
    use std::sync::atomic::{AtomicU32, Ordering};

    fn scratch(name: &str) -> PathBuf {
        static N: AtomicU32 = AtomicU32::new(0);
        let d = std::env::temp_dir().join(format!(
            "hevsim-control-{}-{}-{name}",
            std::process::id(),
            N.fetch_add(1, Ordering::SeqCst)
        ));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    /// A state with awkward values (many digits, tiny, huge, negative) after some learning.
    fn learned() -> LearningState {
        let mut st = LearningState::new(QConfig::paper(), WarmStart::Heuristic, u64::MAX - 3);
        let ep: Vec<Transition> = (0..500)
            .map(|j| Transition {
                s: (j * 7 % 25) as u32,
                a: (j * 3 % 20) as u32,
                r: 1.0 - (j as f64).sqrt() * 1e-4,
                s_next: ((j + 1) * 7 % 25) as u32,
            })
            .collect();
        st.q.update(&ep, 0.1, 1.0);
        st.q.set(24, 0, -1.0 / 3.0);
        st.q.set(24, 1, 1e-300);
        st.q.set(24, 2, 1.7e308);
        st.q.set(24, 3, -0.0);
        st.r_tot = 1369.123456789012;
        st.iteration = 4999;
        st.next_run = NextRun::Greedy;
        st.updates = 123;
        st
    }

    fn assert_bit_equal(a: &LearningState, b: &LearningState) {
        assert_eq!(a.config, b.config);
        assert_eq!(a.plant, b.plant);
        assert_eq!(
            (a.warm_start, a.seed, a.iteration, a.next_run, a.updates),
            (b.warm_start, b.seed, b.iteration, b.next_run, b.updates)
        );
        assert_eq!(a.r_tot.to_bits(), b.r_tot.to_bits());
        let (x, y) = (a.q.values(), b.q.values());
        assert_eq!(x.len(), y.len());
        for (p, q) in x.iter().zip(y) {
            assert_eq!(p.to_bits(), q.to_bits(), "{p} vs {q}");
        }
    }

    #[test]
    fn round_trip_is_exact() {
        let d = scratch("roundtrip");
        let p = d.join("q.json");
        let st = learned();
        save(&p, &st).unwrap();
        let back = load(&p).unwrap();
        assert_bit_equal(&st, &back);
        // and saving again gives the same bytes
        let text1 = fs::read_to_string(&p).unwrap();
        save(&p, &back).unwrap();
        assert_eq!(text1, fs::read_to_string(&p).unwrap());
        assert!(text1.starts_with("{\n  \"format\": \"hevsim-qtable\",\n  \"version\": 1,"));
        assert!(text1
            .contains("{\"state\": 7, \"speed_mph\": 16.0, \"torque_nm\": 200.0, \"values\": ["));
        // no temporary file left behind
        assert_eq!(fs::read_dir(&d).unwrap().count(), 1);
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn the_plant_record_round_trips_and_its_absence_is_unknown() {
        let mut st = learned();
        let without = to_json(&st).unwrap();
        assert!(!without.contains("\"plant\""), "no record, no field");
        assert_eq!(from_json(&without).unwrap().plant, None);
        let mut r = PlantRecord {
            model_name: "HevPlant".into(),
            guid: "{g}".into(),
            file: "HevPlant.fmu".into(),
            controller_model: Some("nominal".into()),
            ..PlantRecord::default()
        };
        r.parameters
            .insert("arbitration".into(), "follow \"quoted\"".into());
        st.plant = Some(r.clone());
        let with = to_json(&st).unwrap();
        let back = from_json(&with).unwrap();
        assert_eq!(back.plant, Some(r));
        assert_bit_equal(&st, &back);
        assert_eq!(to_json(&back).unwrap(), with);
        // the table's lines are those of the file without the record
        let rows = |t: &str| t.lines().filter(|l| l.contains("\"state\"")).count();
        assert_eq!(rows(&with), rows(&without));
    }

    /// What `load` returns from memory after a `save` is what parsing the file gives, for every preset; a file
    /// changed behind the memo's back is parsed.
    #[test]
    fn remembered_state_equals_the_parsed_file() {
        let d = scratch("memo");
        let p = d.join("q.json");
        let mut soc = QConfig::learning();
        soc.soc_bins = vec![0.4, 0.5, 0.6, 0.7];
        for config in [QConfig::paper(), QConfig::learning(), soc] {
            let mut st = learned();
            let mut fresh = LearningState::new(config, WarmStart::Ecms, 7);
            for (i, x) in
                st.q.values()
                    .iter()
                    .enumerate()
                    .take(fresh.q.values().len())
            {
                let n = fresh.q.n_actions();
                fresh.q.set(i / n, i % n, *x);
            }
            fresh.r_tot = st.r_tot;
            st = fresh;
            save(&p, &st).unwrap();
            let remembered = load(&p).unwrap();
            let parsed = from_json(&fs::read_to_string(&p).unwrap()).unwrap();
            assert_eq!(remembered, parsed);
            assert_bit_equal(&remembered, &parsed);
            assert_eq!(remembered.q.visits(), parsed.q.visits());
        }
        // Another writer: same length, other content.
        let text = fs::read_to_string(&p).unwrap();
        let changed = text.replacen("\"seed\": 7,", "\"seed\": 8,", 1);
        assert_ne!(text, changed);
        fs::write(&p, changed).unwrap();
        assert_eq!(load(&p).unwrap().seed, 8);
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn counts_are_written_as_display_writes_them() {
        for x in [0, 1, 9, 10, 99, 100, 12345, u64::MAX / 7, u64::MAX] {
            let mut out = Vec::new();
            write_count(&mut out, x);
            assert_eq!(String::from_utf8(out).unwrap(), x.to_string());
        }
    }

    /// Without sync the file is the same and is still replaced through a temporary file, which does not remain.
    #[test]
    fn unsynced_save_writes_the_same_file_atomically() {
        let d = scratch("nosync");
        let (a, b) = (d.join("a.json"), d.join("b.json"));
        let mut st = learned();
        save_with(&b, &st, false).unwrap();
        // Over an existing file (the swap of names on Linux), twice.
        for i in [1, 2] {
            st.iteration = i;
            save(&a, &st).unwrap();
            save_with(&b, &st, false).unwrap();
            assert_eq!(fs::read(&a).unwrap(), fs::read(&b).unwrap());
            assert_eq!(load(&b).unwrap().iteration, i);
            assert_eq!(fs::read_dir(&d).unwrap().count(), 2);
        }
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn crash_during_save_keeps_the_previous_file() {
        let d = scratch("crash");
        let p = d.join("q.json");
        let old = LearningState::new(QConfig::paper(), WarmStart::Cold, 5);
        save(&p, &old).unwrap();
        let new = learned();
        let text = to_json(&new).unwrap();
        for cut in [0, 1, 100, text.len() / 2, text.len() - 1, text.len()] {
            let e = write_atomic(&p, text.as_bytes(), Some(cut), true).unwrap_err();
            assert!(e.to_string().contains("simulated crash"));
            // the partial temporary file exists, the target is untouched and still loads
            assert!(temp_path(&p).unwrap().exists());
            assert_bit_equal(&load(&p).unwrap(), &old);
        }
        // the next save succeeds over the stale temporary file
        save(&p, &new).unwrap();
        assert_bit_equal(&load(&p).unwrap(), &new);
        assert!(!temp_path(&p).unwrap().exists());
        let _ = fs::remove_dir_all(&d);
    }

    fn problem_of(text: &str) -> String {
        let d = scratch("bad");
        let p = d.join("bad-q.json");
        fs::write(&p, text).unwrap();
        let e = load(&p).unwrap_err().to_string();
        assert!(e.contains("bad-q.json"), "names the file: {e}");
        let _ = fs::remove_dir_all(&d);
        e
    }

    #[test]
    fn corrupt_truncated_and_wrong_files_are_rejected() {
        let good = to_json(&learned()).unwrap();
        let e = problem_of("");
        assert!(e.contains("empty"), "{e}");
        let e = problem_of("this is not json");
        assert!(e.contains("not valid JSON"), "{e}");
        let e = problem_of(&good[..good.len() / 2]);
        assert!(
            e.contains("not valid JSON") && e.contains("truncated"),
            "{e}"
        );
        let e = problem_of(&good[..good.len() - 3]);
        assert!(e.contains("not valid JSON"), "{e}");
        let e = problem_of(&good.replace("\"hevsim-qtable\"", "\"something-else\""));
        assert!(e.contains("format") && e.contains("something-else"), "{e}");
        let e = problem_of(&good.replace("\"version\": 1,", "\"version\": 2,"));
        assert!(e.contains("version") && e.contains('2'), "{e}");
        let e = problem_of(&good.replace("\"version\": 1,", ""));
        assert!(e.contains("version") && e.contains("missing"), "{e}");
        // one value too many in the first row
        let e = problem_of(&good.replacen("\"values\": [", "\"values\": [0.5, ", 1));
        assert!(e.contains("row 0 has 21 values"), "{e}");
        let mut st = learned();
        st.q = QTable::new(25, 20, 0.0);
        let nulled = to_json(&st).unwrap().replacen("[0.0, 0.0", "[null, 0.0", 1);
        let e = problem_of(&nulled);
        assert!(e.contains("row 0 value 0 is null"), "{e}");
        // wrong array sizes: a row missing a value, a missing row
        let short = to_json(&st).unwrap().replacen("[0.0, 0.0", "[0.0", 1);
        let e = problem_of(&short);
        assert!(
            e.contains("row 0 has 19 values") && e.contains("20 actions"),
            "{e}"
        );
        let text = to_json(&st).unwrap();
        let last_row = text.rfind(",\n    {\"state\": 24").unwrap();
        let mut missing = text[..last_row].to_string();
        missing.push_str("\n  ]\n}\n");
        let e = problem_of(&missing);
        assert!(e.contains("24 rows") && e.contains("25 states"), "{e}");
        // an infinite number written by another tool
        let e = problem_of(&text.replacen("[0.0, 0.0", "[1e999, 0.0", 1));
        assert!(
            e.contains("not valid JSON") || e.contains("bad contents"),
            "{e}"
        );
        // r_tot null
        let e = problem_of(&good.replacen("\"r_tot\": 1369.123456789012", "\"r_tot\": null", 1));
        assert!(e.contains("r_tot"), "{e}");
        // a missing field
        let e = problem_of(&good.replacen("  \"updates\": 123,\n", "", 1));
        assert!(e.contains("updates"), "{e}");
        // an invalid config
        let e = problem_of(&good.replacen("\"alpha\": 0.1", "\"alpha\": 7.0", 1));
        assert!(e.contains("alpha") && e.contains('7'), "{e}");
        // unknown warm start
        let e = problem_of(&good.replacen(
            "\"warm_start\": \"heuristic\"",
            "\"warm_start\": \"hot\"",
            1,
        ));
        assert!(e.contains("warm_start") && e.contains("hot"), "{e}");
    }

    #[test]
    fn mismatched_layout_or_settings_are_rejected() {
        let d = scratch("mismatch");
        let p = d.join("q.json");
        let st = learned();
        save(&p, &st).unwrap();
        let c = QConfig::paper();
        let ws = WarmStart::Heuristic;
        let seed = u64::MAX - 3;
        assert!(load_compatible(&p, &c, ws, seed, true).unwrap().is_some());

        let mut other = c.clone();
        other.speed_bins_mph = vec![0.0, 10.0, 20.0, 30.0, 40.0];
        let e = load_compatible(&p, &other, ws, seed, false)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("q.json")
                && e.contains("speed_bins_mph")
                && e.contains("[0.0, 16.0, 32.0, 48.0, 64.0]")
                && e.contains("[0.0, 10.0, 20.0, 30.0, 40.0]"),
            "{e}"
        );
        let mut other = c.clone();
        other.torque_bins_nm = vec![0.0, 200.0, 400.0];
        let e = load_compatible(&p, &other, ws, seed, false)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("torque_bins_nm") && e.contains("[0.0, 200.0, 400.0]"),
            "{e}"
        );
        let mut other = c.clone();
        other.actions_nm = crate::config::evenly_spaced(-100.0, 250.0, 21);
        let e = load_compatible(&p, &other, ws, seed, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("actions_nm") && e.contains("layout"), "{e}");

        // learning settings: only when training continues
        let mut other = c.clone();
        other.alpha = 0.2;
        assert!(load_compatible(&p, &other, ws, seed, false)
            .unwrap()
            .is_some());
        let e = load_compatible(&p, &other, ws, seed, true)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`alpha` = 0.1") && e.contains("0.2"), "{e}");
        let e = load_compatible(&p, &c, WarmStart::Cold, seed, true)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("warm_start") && e.contains("\"heuristic\"") && e.contains("\"cold\""),
            "{e}"
        );
        let e = load_compatible(&p, &c, ws, 7, true)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("seed") && e.contains('7') && e.contains(&(u64::MAX - 3).to_string()),
            "{e}"
        );
        let mut other = c.clone();
        other.reward.s_dis = 2.5;
        let e = load_compatible(&p, &other, ws, seed, true)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s_dis") && e.contains("3.0") && e.contains("2.5"),
            "{e}"
        );

        // missing file: None; a directory: error
        assert!(load_compatible(&d.join("none.json"), &c, ws, seed, true)
            .unwrap()
            .is_none());
        let e = load_compatible(&d, &c, ws, seed, true)
            .unwrap_err()
            .to_string();
        assert!(e.contains("directory"), "{e}");
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn unwritable_paths_error_with_path_and_os_error() {
        let d = scratch("unwritable");
        let st = learned();
        // parent is a regular file
        let f = d.join("plain-file");
        fs::write(&f, "x").unwrap();
        let p = f.join("q.json");
        let e = save(&p, &st).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, ControlError::Io { .. }), "{msg}");
        assert!(
            msg.contains(&p.display().to_string()) && msg.contains("os error"),
            "{msg}"
        );
        assert!(check_writable(&p).is_err());
        // missing directory
        let p = d.join("no-such-dir").join("q.json");
        let msg = save(&p, &st).unwrap_err().to_string();
        // ENOENT on Unix, ERROR_PATH_NOT_FOUND on Windows.
        let not_found = if cfg!(windows) {
            "os error 3"
        } else {
            "os error 2"
        };
        assert!(
            msg.contains("no-such-dir") && msg.contains(not_found),
            "{msg}"
        );
        let msg = check_writable(&p).unwrap_err().to_string();
        assert!(msg.contains("no-such-dir"), "{msg}");
        // the target is a directory
        let p = d.join("adir");
        fs::create_dir(&p).unwrap();
        assert!(save(&p, &st).is_err());
        assert!(check_writable(&p).is_err());
        // refuses non-finite values
        let mut bad = st.clone();
        bad.q.set(3, 4, f64::INFINITY);
        let msg = save(&d.join("q.json"), &bad).unwrap_err().to_string();
        assert!(
            msg.contains("state 3 action 4") && msg.contains("inf"),
            "{msg}"
        );
        assert!(check_writable(&d.join("q.json")).is_ok());
        let _ = fs::remove_dir_all(&d);
    }
}
