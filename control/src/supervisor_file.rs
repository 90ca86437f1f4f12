//! The `supervisor`'s learned state in a file: versioned JSON, written atomically (the Q-table file's temporary
//! file + fsync + rename, [`crate::persist`]), checked on load.
//!
//! ```json
//! {"format": "hevsim-supervisor", "version": 1,
//!  "config": {...}, "law": {...}, "predictor": {...}, "warm_start": "ecms", "seed": 1,
//!  "iteration": 12, "updates": 3456,
//!  "plant": {"model_name": "HevPlant", "guid": "{...}", "file": "HevPlant.fmu", "parameters": {...}},
//!  "rows": [{"state": 0, "speed_mps": [null, 5.0], "demand_nm": [null, 20.0],
//!            "values": [...], "visits": [...]}, ...]}
//! ```
//!
//! `plant` is the plant the table was learned on ([`crate::plant_record`]); it is written only when known, and a
//! file without it loads with the plant unknown. `iteration` counts the runs the table has learned from; `rows` hold one value and one visit count per margin
//! of [`SupervisorConfig::margins_nm`], one row per state in order, labelled with the state's bins (`null` for an
//! open end). A file whose format, version, layout or numbers are wrong is an error naming the file and the field;
//! one learned with other settings than the caller's is refused by [`load_compatible`], never silently reset.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::aecms::AecmsParams;
use crate::error::ControlError;
use crate::learning::WarmStart;
use crate::pecms::PecmsParams;
use crate::persist::write_atomic;
use crate::plant_estimate::PlantEstimate;
use crate::plant_record::PlantRecord;
use crate::supervisor::{MarginTable, SupervisorConfig};

pub const FORMAT: &str = "hevsim-supervisor";
pub const VERSION: u64 = 1;

/// Everything the file holds.
#[derive(Debug, Clone, PartialEq)]
pub struct SupervisorState {
    pub config: SupervisorConfig,
    pub law: AecmsParams,
    /// Predictive adaptive ECMS's predictor (used where the plant holds the engine).
    pub predictor: PecmsParams,
    pub warm_start: WarmStart,
    pub seed: u64,
    /// Runs learned from.
    pub iteration: u64,
    /// Cell updates applied in all.
    pub updates: u64,
    pub table: MarginTable,
    /// The plant the table was learned on (`None`: unknown).
    pub plant: Option<PlantRecord>,
    /// What it learned of the plant (the neutral estimate in files written before it existed).
    pub estimate: PlantEstimate,
}

impl SupervisorState {
    /// A fresh state for a start (the ECMS start's values come with its first run).
    pub fn new(
        config: SupervisorConfig,
        law: AecmsParams,
        predictor: PecmsParams,
        warm_start: WarmStart,
        seed: u64,
    ) -> Self {
        let table = MarginTable::initial(&config, warm_start);
        SupervisorState {
            config,
            law,
            predictor,
            warm_start,
            seed,
            iteration: 0,
            updates: 0,
            table,
            plant: None,
            estimate: PlantEstimate::default(),
        }
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Row {
    state: usize,
    speed_mps: [Option<f64>; 2],
    demand_nm: [Option<f64>; 2],
    values: Vec<f64>,
    visits: Vec<u64>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    format: String,
    version: u64,
    config: SupervisorConfig,
    law: AecmsParams,
    predictor: PecmsParams,
    warm_start: String,
    seed: u64,
    iteration: u64,
    updates: u64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    plant: Option<PlantRecord>,
    rows: Vec<Row>,
    #[serde(default)]
    estimate: PlantEstimate,
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// The state as the file's text.
pub fn to_json(st: &SupervisorState) -> Result<String, String> {
    if let Some(i) = st.table.values.iter().position(|v| !v.is_finite()) {
        return Err(format!(
            "value {i} is {}, not a finite number",
            st.table.values[i]
        ));
    }
    let na = st.table.n_actions;
    let rows = (0..st.table.n_states())
        .map(|s| {
            let ((vl, vh), (dl, dh)) = st.config.state_bounds(s);
            Row {
                state: s,
                speed_mps: [finite(vl), finite(vh)],
                demand_nm: [finite(dl), finite(dh)],
                values: st.table.values[s * na..(s + 1) * na].to_vec(),
                visits: st.table.visits[s * na..(s + 1) * na].to_vec(),
            }
        })
        .collect();
    let f = File {
        format: FORMAT.to_string(),
        version: VERSION,
        config: st.config.clone(),
        law: st.law.clone(),
        predictor: st.predictor.clone(),
        warm_start: st.warm_start.as_str().to_string(),
        seed: st.seed,
        iteration: st.iteration,
        updates: st.updates,
        plant: st.plant.clone(),
        rows,
        estimate: st.estimate.clone(),
    };
    serde_json::to_string_pretty(&f).map_err(|e| e.to_string())
}

/// Parse and check a file's text (the problem, without the file name).
pub fn from_json(text: &str) -> Result<SupervisorState, String> {
    let head: serde_json::Value =
        serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
    match head.get("format").and_then(|f| f.as_str()) {
        Some(FORMAT) => {}
        Some(other) => return Err(format!("format is {other:?}, expected {FORMAT:?}")),
        None => return Err(format!("no \"format\" field (expected {FORMAT:?})")),
    }
    match head.get("version").and_then(|v| v.as_u64()) {
        Some(VERSION) => {}
        Some(v) => {
            return Err(format!(
                "version {v} is not supported (this build reads version {VERSION})"
            ))
        }
        None => return Err("no \"version\" field".to_string()),
    }
    let f: File = serde_json::from_value(head).map_err(|e| e.to_string())?;
    f.config.validate().map_err(|e| format!("config: {e}"))?;
    f.law.validate().map_err(|e| format!("law: {e}"))?;
    f.predictor
        .validate()
        .map_err(|e| format!("predictor: {e}"))?;
    let warm_start = match f.warm_start.as_str() {
        "cold" => WarmStart::Cold,
        "ecms" => WarmStart::Ecms,
        "heuristic" => WarmStart::Heuristic,
        other => {
            return Err(format!(
                "warm_start is {other:?}, expected \"cold\", \"ecms\" or \"heuristic\""
            ))
        }
    };
    let (ns, na) = (f.config.n_states(), f.config.n_actions());
    if f.rows.len() != ns {
        return Err(format!(
            "rows: {} rows, the configuration has {ns} states",
            f.rows.len()
        ));
    }
    let mut table = MarginTable::zeros(ns, na);
    for (i, r) in f.rows.iter().enumerate() {
        if r.state != i {
            return Err(format!(
                "rows[{i}]: state {} out of order (expected {i})",
                r.state
            ));
        }
        let ((vl, vh), (dl, dh)) = f.config.state_bounds(i);
        if r.speed_mps != [finite(vl), finite(vh)] || r.demand_nm != [finite(dl), finite(dh)] {
            return Err(format!(
                "rows[{i}]: bins {:?} / {:?} are not the configuration's {:?} / {:?}",
                r.speed_mps,
                r.demand_nm,
                [finite(vl), finite(vh)],
                [finite(dl), finite(dh)]
            ));
        }
        if r.values.len() != na || r.visits.len() != na {
            return Err(format!(
                "rows[{i}]: {} values and {} visits, the configuration has {na} margins",
                r.values.len(),
                r.visits.len()
            ));
        }
        if let Some(j) = r.values.iter().position(|v| !v.is_finite()) {
            return Err(format!("rows[{i}].values[{j}] is not a finite number"));
        }
        table.values[i * na..(i + 1) * na].copy_from_slice(&r.values);
        table.visits[i * na..(i + 1) * na].copy_from_slice(&r.visits);
    }
    f.estimate
        .validate()
        .map_err(|e| format!("estimate: {e}"))?;
    Ok(SupervisorState {
        estimate: f.estimate,
        config: f.config,
        law: f.law,
        predictor: f.predictor,
        warm_start,
        seed: f.seed,
        iteration: f.iteration,
        updates: f.updates,
        table,
        plant: f.plant,
    })
}

/// Write the state to `path` atomically (fsynced with `sync`).
pub fn save(path: &Path, st: &SupervisorState, sync: bool) -> Result<(), ControlError> {
    let text =
        to_json(st).map_err(|p| ControlError::file(path, format!("refusing to write: {p}")))?;
    write_atomic(path, text.as_bytes(), None, sync)
}

/// Read and check a file.
pub fn load(path: &Path) -> Result<SupervisorState, ControlError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| ControlError::io(path, "read supervisor file", &e))?;
    from_json(&text).map_err(|p| ControlError::file(path, p))
}

/// [`load`], or `None` when the file does not exist; a file learned with other settings than the caller's
/// (configuration, law, predictor and, with `training = Some((start, seed))`, the start and the seed) is an error
/// naming the first field that differs, with both values. Without training (learning off) the start and the seed
/// are the file's history, not how it acts, so they need not match (as for Q-table files).
pub fn load_compatible(
    path: &Path,
    config: &SupervisorConfig,
    law: &AecmsParams,
    predictor: &PecmsParams,
    training: Option<(WarmStart, u64)>,
) -> Result<Option<SupervisorState>, ControlError> {
    if !path.exists() {
        return Ok(None);
    }
    let st = load(path)?;
    let differs = |field: &str, file: String, here: String| {
        ControlError::file(
            path,
            format!(
                "was learned with {field} = {file}, this run has {here}: use another file or the same settings"
            ),
        )
    };
    if st.config != *config {
        return Err(differs(
            "config",
            serde_json::to_string(&st.config).unwrap_or_default(),
            serde_json::to_string(config).unwrap_or_default(),
        ));
    }
    if st.law != *law {
        return Err(differs(
            "law",
            serde_json::to_string(&st.law).unwrap_or_default(),
            serde_json::to_string(law).unwrap_or_default(),
        ));
    }
    if st.predictor != *predictor {
        return Err(differs(
            "predictor",
            serde_json::to_string(&st.predictor).unwrap_or_default(),
            serde_json::to_string(predictor).unwrap_or_default(),
        ));
    }
    if let Some((warm_start, seed)) = training {
        if st.warm_start != warm_start {
            return Err(differs(
                "warm_start",
                st.warm_start.to_string(),
                warm_start.to_string(),
            ));
        }
        if st.seed != seed {
            return Err(differs("seed", st.seed.to_string(), seed.to_string()));
        }
    }
    Ok(Some(st))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!(
            "hevsim-supervisor-file-{name}-{}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn learned() -> SupervisorState {
        let mut st = SupervisorState::new(
            SupervisorConfig::default(),
            AecmsParams::default(),
            PecmsParams::default(),
            WarmStart::Ecms,
            7,
        );
        for (i, v) in st.table.values.iter_mut().enumerate() {
            *v = -0.3 - 1e-3 * i as f64 + 1.0 / 3.0 * 1e-7;
        }
        for (i, n) in st.table.visits.iter_mut().enumerate() {
            *n = (i * 3) as u64;
        }
        st.iteration = 42;
        st.updates = 9001;
        st
    }

    #[test]
    fn round_trip_is_exact() {
        let d = dir("rt");
        let p = d.join("s.json");
        let st = learned();
        save(&p, &st, true).unwrap();
        let back = load(&p).unwrap();
        assert_eq!(back, st);
        let c = load_compatible(
            &p,
            &st.config,
            &st.law,
            &st.predictor,
            Some((WarmStart::Ecms, 7)),
        )
        .unwrap()
        .unwrap();
        assert_eq!(c, st);
        assert!(load_compatible(
            &d.join("none.json"),
            &st.config,
            &st.law,
            &st.predictor,
            Some((WarmStart::Ecms, 7))
        )
        .unwrap()
        .is_none());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn the_plant_record_round_trips_and_its_absence_is_unknown() {
        let mut st = learned();
        let without = to_json(&st).unwrap();
        assert!(!without.contains("\"plant\""));
        assert_eq!(from_json(&without).unwrap().plant, None);
        let mut r = PlantRecord {
            model_name: "HevPlant".into(),
            file: "HevPlant.fmu".into(),
            ..PlantRecord::default()
        };
        r.parameters.insert("arbitration".into(), "follow".into());
        st.plant = Some(r);
        let with = to_json(&st).unwrap();
        assert_eq!(from_json(&with).unwrap(), st);
    }

    #[test]
    fn bad_files_name_the_field() {
        let st = learned();
        let good = to_json(&st).unwrap();
        let cases: Vec<(String, &str)> = vec![
            (good.replace(FORMAT, "hevsim-qtable"), "format"),
            (
                good.replace("\"version\": 1", "\"version\": 2"),
                "version 2",
            ),
            (
                good.replace("\"warm_start\": \"ecms\"", "\"warm_start\": \"warm\""),
                "warm_start",
            ),
            (
                good.replacen("\"state\": 1,", "\"state\": 5,", 1),
                "rows[1]",
            ),
            (
                good.replacen("\"epsilon0\": 0.2", "\"epsilon0\": 2.0", 1),
                "supervisor_epsilon0",
            ),
            (good[..good.len() / 2].to_string(), "not JSON"),
            (
                good.replacen("\"updates\"", "\"extra\": 1, \"updates\"", 1),
                "extra",
            ),
        ];
        for (text, want) in cases {
            let e = from_json(&text).unwrap_err();
            assert!(e.contains(want), "{want}: {e}");
        }
        let d = dir("bad");
        let p = d.join("s.json");
        std::fs::write(&p, "{").unwrap();
        let e = load(&p).unwrap_err().to_string();
        assert!(e.contains("s.json"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn other_settings_are_refused_with_both_values() {
        let d = dir("other");
        let p = d.join("s.json");
        let st = learned();
        save(&p, &st, false).unwrap();
        let e = load_compatible(
            &p,
            &st.config,
            &st.law,
            &st.predictor,
            Some((WarmStart::Cold, 7)),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("warm_start = ecms") && e.contains("cold"), "{e}");
        let e = load_compatible(
            &p,
            &st.config,
            &st.law,
            &st.predictor,
            Some((WarmStart::Ecms, 8)),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("seed = 7") && e.contains('8'), "{e}");
        // learning off: another start and seed are the file's history and load
        let off = load_compatible(&p, &st.config, &st.law, &st.predictor, None)
            .unwrap()
            .unwrap();
        assert_eq!(off, st);
        let mut c = st.config.clone();
        c.margins_nm.push(320.0);
        let e = load_compatible(&p, &c, &st.law, &st.predictor, Some((WarmStart::Ecms, 7)))
            .unwrap_err()
            .to_string();
        assert!(e.contains("config") && e.contains("320"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }
}
