//! Connections by variable name between our signals ([`super::signals`]) and our plant parameters
//! ([`PARAMETERS`]) and a plant FMU.
//!
//! Our own HevPlant wires itself: every signal and parameter is looked up under its own name. For another plant
//! the user maps our names to the plant's names, with a unit scale where the units differ (`theirs = factor *
//! ours`), in one syntax for signals and parameters:
//!
//! - on the command line, `--map ours=theirs` or `--map ours=theirs*factor` (`--map ours=` disconnects an optional
//!   signal, or says that the plant has no such parameter);
//! - in a system file (`--system FILE`, JSON, see [`SystemFile`]), under `connections`, which the flags override
//!   name by name.
//!
//! A parameter mapping is how the master writes one of our parameters into a plant that calls it otherwise:
//! `--map soc_init=soc0_pct*100` makes the charge balance's initial SOC 0.57 reach the plant as `soc0_pct = 57`,
//! and `--set plant.soc_init=0.55` set `soc0_pct = 55`. The plant's variable must be a Real parameter.
//!
//! Without an explicit factor the scale comes from the units: same unit name -> 1; both units defined (ours here,
//! theirs in the plant's `<UnitDefinitions>`) -> from their SI factors; a side that declares no unit -> 1, with a
//! note. A name that does not exist is an error listing the close matches.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::signals::{self, Direction, Signal, SIGNALS};
use crate::bail;
use crate::error::{io_error, Error, Result};
use crate::fmi::connections::{self, ScaleSource, UnitScale, UnitSpec};
use crate::fmi::{Causality, ParsedModelDescription, ScalarType};

/// What one of our names is connected to.
#[derive(Debug, Clone, PartialEq)]
pub enum Target {
    /// The plant variable `name`, with `theirs = factor * ours` when a factor is given.
    Variable { name: String, factor: Option<f64> },
    /// Not connected (optional signals only).
    Disconnected,
}

/// Our plant parameters: the ones the master itself writes (`soc_init`, the charge balance's initial SOC) or reads
/// (`soc_min`, `soc_max`, the SOC window the charge balance keeps its initial SOCs inside). All dimensionless.
pub const PARAMETERS: [&str; 3] = ["soc_init", "soc_min", "soc_max"];

/// Every name of ours: the signals, then the parameters.
fn our_names() -> impl Iterator<Item = &'static str> {
    SIGNALS.iter().map(|s| s.name).chain(PARAMETERS)
}

/// The user's mapping from our names to the plant's names. Later entries for a name replace earlier ones.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mapping {
    entries: BTreeMap<String, (Target, String)>,
}

impl Mapping {
    /// Add `ours -> target`; `origin` says where it came from (for messages). Our name must exist.
    pub fn insert(&mut self, ours: &str, target: Target, origin: &str) -> Result<()> {
        if signals::find(ours).is_none() && !PARAMETERS.contains(&ours) {
            let close = connections::close_matches(our_names(), ours, 5);
            let hint = if close.is_empty() {
                let all: Vec<&str> = our_names().collect();
                format!("our names are {}", all.join(", "))
            } else {
                format!("did you mean {}?", quoted(&close))
            };
            bail!("{origin}: {ours:?} is not one of our signal or parameter names; {hint}");
        }
        if let Target::Variable {
            factor: Some(f), ..
        } = &target
        {
            if !(f.is_finite() && *f != 0.0) {
                bail!("{origin}: the factor of {ours:?} must be a finite non-zero number, not {f}");
            }
        }
        self.entries
            .insert(ours.to_string(), (target, origin.to_string()));
        Ok(())
    }

    /// Parse and add one `--map` flag: `ours=theirs`, `ours=theirs*factor` or `ours=`.
    pub fn add_flag(&mut self, flag: &str) -> Result<()> {
        let origin = format!("--map {flag}");
        let Some((ours, rest)) = flag.split_once('=') else {
            bail!("{origin}: expected ours=theirs or ours=theirs*factor");
        };
        let (ours, rest) = (ours.trim(), rest.trim());
        let target = if rest.is_empty() {
            Target::Disconnected
        } else if let Some((name, factor)) = rest.rsplit_once('*') {
            let factor: f64 = factor.trim().parse().map_err(|_| {
                Error::new(format!(
                    "{origin}: the factor {:?} is not a number",
                    factor.trim()
                ))
            })?;
            Target::Variable {
                name: name.trim().to_string(),
                factor: Some(factor),
            }
        } else {
            Target::Variable {
                name: rest.to_string(),
                factor: None,
            }
        };
        self.insert(ours, target, &origin)
    }

    pub fn get(&self, ours: &str) -> Option<&(Target, String)> {
        self.entries.get(ours)
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

fn quoted(names: &[String]) -> String {
    names
        .iter()
        .map(|n| format!("{n:?}"))
        .collect::<Vec<_>>()
        .join(" or ")
}

/// A connection target in a system file: `"theirs"` or `{"name": "theirs", "factor": 3.6}`.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum FileTarget {
    Name(String),
    Scaled {
        name: String,
        #[serde(default)]
        factor: Option<f64>,
    },
}

/// A system file (`--system FILE`, JSON). Paths are relative to the file's folder; every key is optional.
///
/// ```json
/// {
///   "plant": "ThirdPartyCar.fmu",
///   "controller": "HevController.fmu",
///   "connections": {
///     "speed_ref": "v_ref_kmh",
///     "vehicle_speed": {"name": "speed_kmh", "factor": 3.6},
///     "battery_power": {"name": "pbatt_kw", "factor": 0.001},
///     "engine_speed": null
///   },
///   "plant_parameters": {"mass": 1500},
///   "controller_parameters": {"s_dis": 2.5}
/// }
/// ```
///
/// `connections` maps our signal and parameter names ([`PARAMETERS`]) to the plant's (`null` disconnects an
/// optional signal, or says the plant has no such parameter; `factor`: theirs = factor * ours), e.g.
/// `"soc_init": {"name": "soc0_pct", "factor": 100}`; the parameters are set on the instances before initialisation
/// (numbers, booleans or strings).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemFile {
    #[serde(default)]
    pub plant: Option<PathBuf>,
    #[serde(default)]
    pub controller: Option<PathBuf>,
    #[serde(default)]
    pub connections: BTreeMap<String, Option<FileTarget>>,
    #[serde(default)]
    pub plant_parameters: BTreeMap<String, serde_json::Value>,
    #[serde(default)]
    pub controller_parameters: BTreeMap<String, serde_json::Value>,
    /// `--plant-model` (relative to the file's folder).
    #[serde(default)]
    pub plant_model: Option<PathBuf>,
    /// `--controller-model`.
    #[serde(default)]
    pub controller_model: Option<crate::system::plant_model::ControllerModel>,
}

impl SystemFile {
    /// Read a system file; relative FMU paths are resolved against its folder.
    pub fn read(path: &Path) -> Result<SystemFile> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| io_error(path, "cannot read the system file", e))?;
        let mut f: SystemFile = serde_json::from_str(&text).map_err(|e| {
            Error::new(format!(
                "{}: not a valid hevsim system file: {e}",
                path.display()
            ))
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        for p in [&mut f.plant, &mut f.controller, &mut f.plant_model]
            .into_iter()
            .flatten()
        {
            if p.is_relative() {
                *p = base.join(&*p);
            }
        }
        Ok(f)
    }

    /// Add the file's connections to `mapping` (flags given later override them).
    pub fn add_to(&self, mapping: &mut Mapping, path: &Path) -> Result<()> {
        for (ours, t) in &self.connections {
            let origin = format!("{}: connections.{ours}", path.display());
            let target = match t {
                None => Target::Disconnected,
                Some(FileTarget::Name(n)) => Target::Variable {
                    name: n.clone(),
                    factor: None,
                },
                Some(FileTarget::Scaled { name, factor }) => Target::Variable {
                    name: name.clone(),
                    factor: *factor,
                },
            };
            mapping.insert(ours, target, &origin)?;
        }
        Ok(())
    }

    /// The parameters as `(name, value text)` pairs.
    pub fn parameters(values: &BTreeMap<String, serde_json::Value>) -> Vec<(String, String)> {
        values
            .iter()
            .map(|(k, v)| {
                let text = match v {
                    serde_json::Value::String(s) => s.clone(),
                    other => other.to_string(),
                };
                (k.clone(), text)
            })
            .collect()
    }
}

/// One resolved connection between our signal and a plant variable.
#[derive(Debug, Clone)]
pub struct Connection {
    /// Index into [`SIGNALS`].
    pub signal: usize,
    /// The plant's variable name.
    pub theirs: String,
    pub vr: u32,
    /// Type of the plant's variable.
    pub ty: ScalarType,
    /// `theirs = factor * ours + offset`.
    pub scale: UnitScale,
}

/// One of our parameters resolved to a Real parameter of the plant.
#[derive(Debug, Clone)]
pub struct ParameterLink {
    /// Our name (one of [`PARAMETERS`]).
    pub ours: &'static str,
    /// The plant's variable name.
    pub theirs: String,
    pub vr: u32,
    /// `theirs = factor * ours + offset`.
    pub scale: UnitScale,
    /// The plant variable's start value, in our units (`None`: it declares none).
    pub start: Option<f64>,
    /// The plant variable's declared `min` and `max`, in its units.
    pub range: (Option<f64>, Option<f64>),
    /// Mapped by the user (`false`: the plant has a Real parameter of our name).
    pub mapped: bool,
}

/// One of our parameters the plant does not have: (our name, why).
pub type MissingParameter = (&'static str, String);

/// Every connection to the plant, plus notes worth telling the user (unit assumptions).
#[derive(Debug, Clone)]
pub struct PlantWiring {
    pub connections: Vec<Connection>,
    /// Our parameters the plant has (by our name or by a mapping).
    pub parameters: Vec<ParameterLink>,
    /// Why each of our parameters the plant does not have is missing (our name, reason), for the figures that
    /// need it.
    pub missing_parameters: Vec<MissingParameter>,
    pub notes: Vec<String>,
}

impl PlantWiring {
    /// The connection of our signal `signal`, if connected.
    pub fn get(&self, signal: usize) -> Option<&Connection> {
        self.connections.iter().find(|c| c.signal == signal)
    }

    /// The link of our parameter `ours`, if the plant has it.
    pub fn parameter(&self, ours: &str) -> Option<&ParameterLink> {
        self.parameters.iter().find(|p| p.ours == ours)
    }

    /// Why the plant does not have our parameter `ours` (`None`: it has it).
    pub fn missing_parameter(&self, ours: &str) -> Option<&str> {
        self.missing_parameters
            .iter()
            .find(|(n, _)| *n == ours)
            .map(|(_, why)| why.as_str())
    }
}

/// Resolve our parameters against the plant: a mapping must name a Real parameter (else an error naming the
/// variable); without one, a Real parameter of our name is used, and anything else leaves the parameter missing
/// with the reason.
fn resolve_parameters(
    md: &ParsedModelDescription,
    mapping: &Mapping,
    fmu: &Path,
    notes: &mut Vec<String>,
) -> Result<(Vec<ParameterLink>, Vec<MissingParameter>)> {
    let plant = fmu.display();
    let (mut links, mut missing) = (Vec::new(), Vec::new());
    for ours in PARAMETERS {
        let (name, factor, origin) = match mapping.get(ours) {
            Some((Target::Disconnected, origin)) => {
                missing.push((ours, format!("{origin}: the plant has no {ours} parameter")));
                continue;
            }
            Some((Target::Variable { name, factor }, origin)) => {
                (name.as_str(), *factor, Some(origin.as_str()))
            }
            None => (ours, None, None),
        };
        let found = connections::find_typed(md, name, &[Causality::Parameter], ScalarType::Real);
        let v = match (found, origin) {
            (Ok(v), _) => v,
            (Err(e), Some(origin)) => {
                return Err(Error::new(format!(
                    "{origin}: plant FMU {plant}: our parameter {ours} needs a Real parameter: {e}"
                )))
            }
            (Err(e), None) => {
                let why = match md.variable(ours) {
                    None => format!(
                        "plant FMU {plant} has no parameter {ours:?} and none is mapped (--map {ours}=THEIR_NAME)"
                    ),
                    Some(_) => format!("plant FMU {plant}: {e}"),
                };
                missing.push((ours, why));
                continue;
            }
        };
        let theirs = UnitSpec::of(md, v);
        let scale = connections::scale_to(
            UnitSpec {
                name: None,
                definition: None,
            },
            theirs,
            factor,
        )
        .map_err(|e| Error::new(format!("plant FMU {plant}: our {ours} to {name:?}: {e}")))?;
        if scale.source == ScaleSource::Unitless && theirs.name.is_some() {
            notes.push(format!(
                "{ours} [no unit] <-> plant parameter {name:?} [{}]: connected 1:1 (give a factor with --map \
                 {ours}={name}*FACTOR if the units differ)",
                theirs.name.unwrap_or("no unit")
            ));
        }
        let start = match &v.start {
            Some(crate::fmi::StartValue::Real(x)) => Some(scale.invert(*x)),
            _ => None,
        };
        links.push(ParameterLink {
            ours,
            theirs: name.to_string(),
            vr: v.value_reference,
            scale,
            start,
            range: (v.min, v.max),
            mapped: origin.is_some(),
        });
    }
    Ok((links, missing))
}

fn causalities(s: &Signal) -> &'static [Causality] {
    match s.direction {
        Direction::PlantInput => &[Causality::Input],
        Direction::PlantOutput => &[Causality::Output, Causality::Local],
    }
}

/// Resolve every signal against the plant's model description. `fmu` names the plant file in messages.
pub fn resolve(md: &ParsedModelDescription, mapping: &Mapping, fmu: &Path) -> Result<PlantWiring> {
    let mut connections = Vec::new();
    let mut notes = Vec::new();
    let plant = fmu.display();
    for (i, s) in SIGNALS.iter().enumerate() {
        let (name, factor, origin) = match mapping.get(s.name) {
            Some((Target::Disconnected, origin)) => {
                if s.required {
                    bail!(
                        "{origin}: {} is required by the system and cannot be disconnected",
                        s.name
                    );
                }
                continue;
            }
            Some((Target::Variable { name, factor }, origin)) => {
                (name.as_str(), *factor, Some(origin))
            }
            None => {
                if md.variable(s.name).is_none() {
                    if s.required {
                        let close = connections::close_matches(
                            md.model_variables
                                .iter()
                                .filter(|v| causalities(s).contains(&v.causality))
                                .map(|v| v.name.as_str()),
                            s.name,
                            5,
                        );
                        let hint = if close.is_empty() {
                            String::new()
                        } else {
                            format!(" (close matches: {})", quoted(&close))
                        };
                        bail!(
                            "plant FMU {plant} has no variable {:?} (our name){hint}; connect it with --map {}=THEIR_NAME \
                             or in a system file",
                            s.name,
                            s.name
                        );
                    }
                    continue;
                }
                (s.name, None, None)
            }
        };
        let ctx = |e: Error| match origin {
            Some(o) => e.context(format!("{o}: plant FMU {plant}")),
            None => e.context(format!("plant FMU {plant}")),
        };
        let v = connections::find_variable(md, name, causalities(s)).map_err(|e| ctx(e.into()))?;
        let type_ok = if s.integer {
            matches!(
                v.ty,
                ScalarType::Integer | ScalarType::Enumeration | ScalarType::Real
            )
        } else {
            v.ty == ScalarType::Real
        };
        if !type_ok {
            return Err(ctx(Error::new(format!(
                "variable {name:?} (for our {}) is {}, expected Real",
                s.name, v.ty
            ))));
        }
        let our_def = s.unit.and_then(signals::unit_definition);
        let ours = UnitSpec {
            name: s.unit,
            definition: our_def.as_ref(),
        };
        let theirs = UnitSpec::of(md, v);
        let scale = if s.integer {
            UnitScale::IDENTITY
        } else {
            connections::scale_to(ours, theirs, factor).map_err(|e| {
                ctx(Error::new(format!(
                    "connecting our {} to {name:?}: {e}",
                    s.name
                )))
            })?
        };
        if scale.source == ScaleSource::Unitless
            && (ours.name.is_some() || theirs.name.is_some())
            && !s.integer
        {
            notes.push(format!(
                "{} [{}] <-> plant {name:?} [{}]: one side declares no unit, connected 1:1 (give a factor with \
                 --map {}={name}*FACTOR if the units differ)",
                s.name,
                ours.name.unwrap_or("no unit"),
                theirs.name.unwrap_or("no unit"),
                s.name
            ));
        }
        connections.push(Connection {
            signal: i,
            theirs: name.to_string(),
            vr: v.value_reference,
            ty: v.ty,
            scale,
        });
    }
    // Two of our inputs on one plant input would silently overwrite each other.
    let inputs: Vec<&Connection> = connections
        .iter()
        .filter(|c| SIGNALS[c.signal].direction == Direction::PlantInput)
        .collect();
    for (a, ca) in inputs.iter().enumerate() {
        for cb in &inputs[a + 1..] {
            if ca.vr == cb.vr {
                bail!(
                    "plant FMU {plant}: {} and {} are both connected to the input {:?}",
                    SIGNALS[ca.signal].name,
                    SIGNALS[cb.signal].name,
                    ca.theirs
                );
            }
        }
    }
    let (parameters, missing_parameters) = resolve_parameters(md, mapping, fmu, &mut notes)?;
    Ok(PlantWiring {
        connections,
        parameters,
        missing_parameters,
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags() {
        let mut m = Mapping::default();
        m.add_flag("speed_ref=v_ref_kmh*3.6").unwrap();
        m.add_flag("vehicle_speed = speed").unwrap();
        m.add_flag("engine_speed=").unwrap();
        assert_eq!(
            m.get("speed_ref").unwrap().0,
            Target::Variable {
                name: "v_ref_kmh".into(),
                factor: Some(3.6)
            }
        );
        assert_eq!(
            m.get("vehicle_speed").unwrap().0,
            Target::Variable {
                name: "speed".into(),
                factor: None
            }
        );
        assert_eq!(m.get("engine_speed").unwrap().0, Target::Disconnected);
        let e = m.add_flag("vehicle_sped=x").unwrap_err().to_string();
        assert!(e.contains("did you mean \"vehicle_speed\""), "{e}");
        let e = m.add_flag("soc=x*abc").unwrap_err().to_string();
        assert!(e.contains("\"abc\" is not a number"), "{e}");
        assert!(m.add_flag("soc=x*0").is_err());
        assert!(m.add_flag("soc").is_err());
        // parameters map in the same syntax
        m.add_flag("soc_init=soc0_pct*100").unwrap();
        assert_eq!(
            m.get("soc_init").unwrap().0,
            Target::Variable {
                name: "soc0_pct".into(),
                factor: Some(100.0)
            }
        );
        m.add_flag("soc_max=").unwrap();
        let e = m.add_flag("soc_int=x").unwrap_err().to_string();
        assert!(
            e.contains("signal or parameter names") && e.contains("did you mean \"soc_init\""),
            "{e}"
        );
    }
}
