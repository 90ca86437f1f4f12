//! The plant a learned file was learned on: the plant FMU's identity and the parameter assignments the master gave
//! it, so that an evaluation can run the plant the table learned (and say when it does not).
//!
//! The controller never interprets the record: the master writes it into the controller's String parameter
//! `plant_record` as JSON ([`PlantRecord::to_json`]), the controller parses it ([`PlantRecord::from_json`]) so that
//! a malformed record is refused at initialisation rather than written into a file, and every learned file stores
//! it as its `plant` field. An empty parameter (another importer, a plant the master does not know) means unknown:
//! the file then has no `plant` field, as files written before the record existed, which load as unknown.
//!
//! ```json
//! {"model_name": "HevPlant", "guid": "{...}", "file": "HevPlant.fmu",
//!  "parameters": {"arbitration": "follow"}, "controller_model": null}
//! ```

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// The plant a learned file was learned on.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PlantRecord {
    /// The plant FMU's `modelName`.
    #[serde(default)]
    pub model_name: String,
    /// The plant FMU's `guid`.
    #[serde(default)]
    pub guid: String,
    /// The plant FMU's file name (without its folder: a file moves between machines, its name stays).
    #[serde(default)]
    pub file: String,
    /// The plant parameters the master set, by the plant's own names, each value as the user wrote it (a later
    /// assignment of a name replaces an earlier one). Parameters left at their start values are not listed.
    #[serde(default)]
    pub parameters: BTreeMap<String, String>,
    /// How the controller models the plant when the master offers a choice (`None`: no choice was made; the
    /// controller models it with the constants it was given).
    #[serde(default)]
    pub controller_model: Option<String>,
}

impl PlantRecord {
    /// The record's JSON text (one line; the form the `plant_record` parameter carries).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Parses a record; empty text (or only whitespace) is `Ok(None)`, unknown. The error says what is wrong.
    pub fn from_json(text: &str) -> Result<Option<PlantRecord>, String> {
        if text.trim().is_empty() {
            return Ok(None);
        }
        serde_json::from_str(text).map(Some).map_err(|e| {
            format!("not a plant record (JSON object with model_name, guid, file, parameters): {e}")
        })
    }

    /// The fields of the identity (model name, GUID, file name) that differ between `self` and `other`, as
    /// (field, self's value, other's value).
    pub fn identity_differences(&self, other: &PlantRecord) -> Vec<(&'static str, String, String)> {
        [
            ("model_name", &self.model_name, &other.model_name),
            ("guid", &self.guid, &other.guid),
            ("file", &self.file, &other.file),
        ]
        .into_iter()
        .filter(|(_, a, b)| a != b)
        .map(|(f, a, b)| (f, a.clone(), b.clone()))
        .collect()
    }

    /// Why training may not continue a file learned on `self` with a controller given `ours` (`None`: it may). The
    /// model name, the GUID and the parameters must agree; the file name may differ (a copied or renamed FMU is the
    /// same plant). The message names the field and both values.
    pub fn continuation_conflict(&self, ours: &PlantRecord) -> Option<String> {
        let field = |f: &str, a: &str, b: &str| {
            Some(format!(
                "was learned on a plant with {f} = {a:?}, this run's plant has {b:?}; continuing its training \
                 would mix two plants (use another qtable_path, or learning = \"off\" to only use the table)"
            ))
        };
        if self.model_name != ours.model_name {
            return field("model_name", &self.model_name, &ours.model_name);
        }
        if self.guid != ours.guid {
            return field("guid", &self.guid, &ours.guid);
        }
        let names = self.parameters.keys().chain(ours.parameters.keys());
        for n in names {
            let (a, b) = (self.parameters.get(n), ours.parameters.get(n));
            if a != b {
                let show = |v: Option<&String>| v.map_or("(not set)".to_string(), |v| v.clone());
                return field(&format!("parameter {n}"), &show(a), &show(b));
            }
        }
        None
    }

    /// `name=value` of every parameter, comma-separated (for messages).
    pub fn parameters_text(&self) -> String {
        if self.parameters.is_empty() {
            return "none (the plant's start values)".to_string();
        }
        self.parameters
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_unknown() {
        let mut r = PlantRecord {
            model_name: "HevPlant".into(),
            guid: "{1234}".into(),
            file: "HevPlant.fmu".into(),
            ..PlantRecord::default()
        };
        r.parameters.insert("arbitration".into(), "follow".into());
        let text = r.to_json();
        assert_eq!(PlantRecord::from_json(&text).unwrap(), Some(r.clone()));
        assert_eq!(PlantRecord::from_json("  ").unwrap(), None);
        let e = PlantRecord::from_json("{\"model_name\": 3}").unwrap_err();
        assert!(e.contains("not a plant record"), "{e}");
        // a record from a newer build with more fields still reads
        let newer = text.replace("\"file\"", "\"extra\": 1, \"file\"");
        assert_eq!(PlantRecord::from_json(&newer).unwrap(), Some(r.clone()));
        let mut other = r.clone();
        other.guid = "{5678}".into();
        assert_eq!(
            r.identity_differences(&other),
            vec![("guid", "{1234}".to_string(), "{5678}".to_string())]
        );
        assert_eq!(r.parameters_text(), "arbitration=follow");
        assert!(r.continuation_conflict(&r).is_none());
        let mut renamed = r.clone();
        renamed.file = "Copy.fmu".into();
        assert!(r.continuation_conflict(&renamed).is_none());
        let mut hold = r.clone();
        hold.parameters.clear();
        let e = r.continuation_conflict(&hold).unwrap();
        assert!(
            e.contains("parameter arbitration") && e.contains("follow") && e.contains("(not set)"),
            "{e}"
        );
    }
}
