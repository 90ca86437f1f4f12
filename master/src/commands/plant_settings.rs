//! The plant a learned file was learned on, for `hevsim evaluate` and `hevsim simulate --qtable`: a table is run on
//! the plant it learned unless the user says otherwise, and any difference is said.
//!
//! Every learned file records its plant ([`hevsim_control::PlantRecord`]: the plant FMU's model name, GUID and file
//! name, and the plant parameters the master set). By default the recorded parameters are applied to the plant
//! (`--set plant.NAME=VALUE` and the system file still win, name by name, with a warning naming both values), and
//! the terminal says so; `--ignore-file-plant` runs the plant with the given settings only. Either way, every
//! difference between the record and the plant that runs (its identity, a parameter) is a warning naming the field
//! and both values, and summary.json keeps both records ([`LearnedPlant`]). A file without a record (written before
//! records existed, or by another importer) runs with the given settings, with a note.

use std::path::Path;

use clap::Args;
use hevsim_control::PlantRecord;
use serde::Serialize;

use crate::fmi::StartValue;
use crate::system::{LoadedSystem, SystemSpec};

/// The flag of the commands that run a learned file.
#[derive(Debug, Clone, Default, Args)]
pub struct FilePlantArgs {
    /// Do not apply the plant settings the learned file records (by default its plant parameters are set on the
    /// plant, under any --set plant.NAME=VALUE given); differences are still warned about
    #[arg(long)]
    pub ignore_file_plant: bool,
}

/// What summary.json says about the plant the learned file was learned on.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct LearnedPlant {
    /// The file's record (`None`: the file records no plant).
    pub recorded: Option<PlantRecord>,
    /// The recorded parameters were applied (not with `--ignore-file-plant`).
    pub applied: bool,
    /// Every difference between the record and the plant that ran, one sentence each (also printed as warnings).
    pub differences: Vec<String>,
}

/// The plant record of a learned file of either format (its `plant` field; `None` when it has none). The file's
/// other contents are checked where it is used (the controller reads it).
pub fn recorded_plant(path: &Path) -> crate::Result<Option<PlantRecord>> {
    let bad = |why: String| crate::Error::new(format!("{}: {why}", path.display()));
    let text = std::fs::read_to_string(path)
        .map_err(|e| bad(format!("cannot read the learned file: {e}")))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| bad(format!("not valid JSON (truncated or corrupt?): {e}")))?;
    match v.get("plant") {
        None | Some(serde_json::Value::Null) => Ok(None),
        Some(p) => serde_json::from_value(p.clone())
            .map(Some)
            .map_err(|e| bad(format!("bad `plant` record: {e}"))),
    }
}

/// Whether two parameter values given as text are the same value (the same text, or the same number).
fn same_value(a: &str, b: &str) -> bool {
    let (a, b) = (a.trim(), b.trim());
    a == b
        || matches!((a.parse::<f64>(), b.parse::<f64>()), (Ok(x), Ok(y)) if x == y)
        || (a.eq_ignore_ascii_case("true") && b == "1")
        || (a == "1" && b.eq_ignore_ascii_case("true"))
        || (a.eq_ignore_ascii_case("false") && b == "0")
        || (a == "0" && b.eq_ignore_ascii_case("false"))
}

/// Before the system is loaded: add the recorded plant parameters to `spec` (in front of the user's, which win) and
/// say so on the terminal. Returns whether they were applied.
pub fn apply(
    recorded: Option<&PlantRecord>,
    spec: &mut SystemSpec,
    file: &Path,
    ignore: bool,
) -> bool {
    let Some(r) = recorded else {
        eprintln!(
            "hevsim: note: {} records no plant (a file from before plant records, or from another importer): the \
             plant runs with the given settings only",
            file.display()
        );
        return false;
    };
    let learned_on = format!(
        "learned on {} (model {}, GUID {})",
        if r.file.is_empty() {
            "an unnamed FMU"
        } else {
            &r.file
        },
        r.model_name,
        r.guid
    );
    if ignore {
        eprintln!(
            "hevsim: --ignore-file-plant: not applying the plant settings {} records ({}; {learned_on})",
            file.display(),
            r.parameters_text()
        );
        return false;
    }
    eprintln!(
        "hevsim: plant settings from {}: {} ({learned_on}); --ignore-file-plant runs without them",
        file.display(),
        r.parameters_text()
    );
    let mut merged: Vec<(String, String)> = r
        .parameters
        .iter()
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    merged.append(&mut spec.plant_params);
    spec.plant_params = merged;
    true
}

/// The error of loading a system with the recorded parameters applied says so (the recorded plant may not be the
/// one given).
pub fn load_context(e: crate::Error, applied: bool, file: &Path) -> crate::Error {
    if applied {
        e.context(format!(
            "with the plant settings {} records (--ignore-file-plant runs without them)",
            file.display()
        ))
    } else {
        e
    }
}

/// After the system is loaded: every difference between the file's record and the plant that runs, printed as a
/// warning naming the field and both values.
pub fn compare(
    recorded: Option<&PlantRecord>,
    sys: &LoadedSystem,
    file: &Path,
    applied: bool,
) -> LearnedPlant {
    let mut differences = Vec::new();
    if let Some(r) = recorded {
        let run = &sys.plant_record;
        for (field, learned, here) in r.identity_differences(run) {
            differences.push(format!(
                "{} was learned on a plant FMU with {field} = {learned:?}; this run's plant FMU has {field} = \
                 {here:?}",
                file.display()
            ));
        }
        let md = sys.plant.description();
        let start = |name: &str| {
            md.variable(name).and_then(|v| v.start.as_ref()).map_or(
                "its start value".to_string(),
                |s| {
                    let v = match s {
                        StartValue::Real(x) => format!("{x}"),
                        StartValue::Integer(i) => i.to_string(),
                        StartValue::Boolean(b) => b.to_string(),
                        StartValue::String(t) => t.clone(),
                    };
                    format!("its start value {v}")
                },
            )
        };
        let names: std::collections::BTreeSet<&String> =
            r.parameters.keys().chain(run.parameters.keys()).collect();
        for n in names {
            let (learned, here) = (r.parameters.get(n), run.parameters.get(n));
            let differs = match (learned, here) {
                (Some(a), Some(b)) => !same_value(a, b),
                _ => true,
            };
            if !differs {
                continue;
            }
            let learned = learned.map_or_else(|| format!("not set ({})", start(n)), |v| v.clone());
            let here = here.map_or_else(|| format!("not set ({})", start(n)), |v| v.clone());
            let cause = if applied {
                " (--set or the system file overrides the file)"
            } else {
                " (--ignore-file-plant)"
            };
            differences.push(format!(
                "{} was learned with plant.{n} = {learned}; this run has plant.{n} = {here}{cause}",
                file.display()
            ));
        }
    }
    for d in &differences {
        eprintln!("hevsim: warning: {d}");
    }
    LearnedPlant {
        recorded: recorded.cloned(),
        applied,
        differences,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_agree_by_number_and_boolean() {
        assert!(same_value("follow", " follow"));
        assert!(same_value("1500", "1500.0"));
        assert!(same_value("true", "1"));
        assert!(!same_value("follow", "hold"));
        assert!(!same_value("1", "2"));
    }

    #[test]
    fn recorded_parameters_go_in_front_of_the_users() {
        let mut r = PlantRecord::default();
        r.parameters.insert("arbitration".into(), "follow".into());
        let mut spec = SystemSpec {
            plant_params: vec![("mass".into(), "1500".into())],
            ..SystemSpec::default()
        };
        assert!(apply(Some(&r), &mut spec, Path::new("q.json"), false));
        assert_eq!(
            spec.plant_params,
            vec![
                ("arbitration".to_string(), "follow".to_string()),
                ("mass".to_string(), "1500".to_string())
            ]
        );
        let mut spec = SystemSpec::default();
        assert!(!apply(Some(&r), &mut spec, Path::new("q.json"), true));
        assert!(spec.plant_params.is_empty());
        assert!(!apply(None, &mut spec, Path::new("q.json"), false));
    }
}
