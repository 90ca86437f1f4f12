//! Parameter assignments (`--set plant.NAME=VALUE`, `--set controller.NAME=VALUE`, a system file's
//! `*_parameters`): resolved once against the FMU's model description into typed values, then written after every
//! fmi2Reset (which restores the start values) and before initialisation.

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
