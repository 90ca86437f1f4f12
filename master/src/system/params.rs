//! Parameter assignments (`--set plant.NAME=VALUE`, `--set controller.NAME=VALUE`, a system file's
//! `*_parameters`): resolved once against the FMU's model description into typed values, then written after every
//! fmi2Reset (which restores the start values) and before initialisation.

use super::mapping::ParameterLink;
use crate::bail;
use crate::error::{Error, Result};
use crate::fmi::connections;
use crate::fmi::{Causality, FmiError, FmuInstance, ParsedModelDescription, ScalarType};

/// A typed value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

/// One parameter to set: its value reference and typed value.
#[derive(Debug, Clone, PartialEq)]
pub struct Assignment {
    pub name: String,
    pub vr: u32,
    pub value: Value,
}

/// Resolve `name = text` against `md` (a parameter, or an input that is not connected); `fmu` names the FMU file.
pub fn resolve(
    md: &ParsedModelDescription,
    name: &str,
    text: &str,
    fmu: &str,
) -> Result<Assignment> {
    let v = connections::find_variable(md, name, &[Causality::Parameter, Causality::Input])
        .map_err(|e| Error::from(e).context(format!("{fmu}: setting {name}={text}")))?;
    let bad = |what: &str| {
        Error::new(format!(
            "{fmu}: setting {name}={text}: {text:?} is not {what} ({name} is {})",
            v.ty
        ))
    };
    let t = text.trim();
    let value = match v.ty {
        ScalarType::Real => match t.parse::<f64>() {
            Ok(x) if x.is_finite() => Value::Real(x),
            _ => return Err(bad("a finite number")),
        },
        ScalarType::Integer | ScalarType::Enumeration => {
            Value::Integer(t.parse().map_err(|_| bad("an integer"))?)
        }
        ScalarType::Boolean => Value::Boolean(match t {
            "true" | "1" => true,
            "false" | "0" => false,
            _ => return Err(bad("true or false")),
        }),
        ScalarType::String => Value::String(text.to_string()),
    };
    Ok(Assignment {
        name: name.to_string(),
        vr: v.value_reference,
        value,
    })
}

/// Resolve a plant assignment `name = text` (`--set plant.NAME=VALUE`, a system file's `plant_parameters`): by the
/// plant's own names, except one of our parameters that the user mapped to another name, which is written through
/// its mapping ([`mapped`]).
pub fn resolve_plant(
    md: &ParsedModelDescription,
    links: &[ParameterLink],
    name: &str,
    text: &str,
    fmu: &str,
) -> Result<Assignment> {
    match links
        .iter()
        .find(|l| l.ours == name && l.mapped && l.theirs != name)
    {
        Some(link) => {
            let x: f64 = text.trim().parse().map_err(|_| {
                Error::new(format!(
                    "{fmu}: setting {name}={text}: {:?} is not a number (our {name} is mapped to the Real \
                     parameter {:?})",
                    text.trim(),
                    link.theirs
                ))
            })?;
            mapped(link, x, fmu)
        }
        None => resolve(md, name, text, fmu),
    }
}

/// The assignment that gives our parameter the value `ours` through its link: the plant's parameter set to
/// `factor * ours + offset`. Errors name both variables and values: a value that is not finite, or outside the
/// plant variable's declared range.
pub fn mapped(link: &ParameterLink, ours: f64, fmu: &str) -> Result<Assignment> {
    let theirs = link.scale.apply(ours);
    let what = || {
        format!(
            "{fmu}: our {} = {ours} is {} = {theirs} in the plant's terms",
            link.ours, link.theirs
        )
    };
    if !theirs.is_finite() {
        bail!("{}, not a finite number", what());
    }
    let (lo, hi) = link.range;
    if lo.is_some_and(|lo| theirs < lo) || hi.is_some_and(|hi| theirs > hi) {
        let show = |b: Option<f64>| b.map_or("none".to_string(), |b| b.to_string());
        bail!(
            "{}, outside its declared range [{}, {}] (is the --map factor right?)",
            what(),
            show(lo),
            show(hi)
        );
    }
    Ok(Assignment {
        name: link.theirs.clone(),
        vr: link.vr,
        value: Value::Real(theirs),
    })
}

/// The record of the plant a system runs (for the controller's learned files and the summary): the plant FMU's
/// model name, GUID and file name, and the plant assignments as the user gave them (a later one of a name wins).
pub fn plant_record(
    md: &ParsedModelDescription,
    fmu: &std::path::Path,
    assignments: &[(String, String)],
) -> hevsim_control::PlantRecord {
    hevsim_control::PlantRecord {
        model_name: md.model_name.clone(),
        guid: md.guid.clone(),
        file: fmu
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default(),
        parameters: assignments.iter().cloned().collect(),
        controller_model: None,
    }
}

/// The controller's parameter that carries the plant record into its learned files.
pub const PLANT_RECORD_PARAMETER: &str = "plant_record";

/// The controller assignment that hands it `record` (JSON), when the controller has the parameter
/// [`PLANT_RECORD_PARAMETER`] and the user did not set it (`controller`: the user's controller assignments).
pub fn record_assignment(
    md: &ParsedModelDescription,
    record: &hevsim_control::PlantRecord,
    controller: &[(String, String)],
) -> Option<Assignment> {
    if controller.iter().any(|(n, _)| n == PLANT_RECORD_PARAMETER) {
        return None;
    }
    let v = connections::find_typed(
        md,
        PLANT_RECORD_PARAMETER,
        &[Causality::Parameter],
        ScalarType::String,
    )
    .ok()?;
    Some(Assignment {
        name: PLANT_RECORD_PARAMETER.to_string(),
        vr: v.value_reference,
        value: Value::String(record.to_json()),
    })
}

/// Parse `NAME=VALUE`.
pub fn split_assignment(s: &str, origin: &str) -> Result<(String, String)> {
    match s.split_once('=') {
        Some((n, v)) if !n.trim().is_empty() => Ok((n.trim().to_string(), v.to_string())),
        _ => bail!("{origin} {s:?}: expected NAME=VALUE"),
    }
}

/// Write every assignment (in the Instantiated state).
pub fn apply(inst: &mut FmuInstance, assignments: &[Assignment]) -> Result<(), FmiError> {
    for a in assignments {
        match &a.value {
            Value::Real(x) => inst.set_real(&[a.vr], &[*x])?,
            Value::Integer(x) => inst.set_integer(&[a.vr], &[*x])?,
            Value::Boolean(x) => inst.set_boolean(&[a.vr], &[*x])?,
            Value::String(x) => inst.set_string(&[a.vr], &[x.as_str()])?,
        }
    }
    Ok(())
}
