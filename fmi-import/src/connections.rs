//! Name resolution and unit scaling for connecting FMUs by variable name.
//!
//! A third-party FMU uses its own names and units: the system maps our names to its names, and a value crosses
//! the connection as `theirs = factor * ours + offset` ([`UnitScale`]), computed from both FMUs'
//! `<UnitDefinitions>` when both units are defined there, else given by the user.

use std::fmt;

use crate::model_description::{
    Causality, ParsedModelDescription, ScalarType, ScalarVariable, Unit,
};

/// Why a connection cannot be made.
#[derive(Debug, Clone, PartialEq)]
pub enum ConnectionError {
    /// No variable of that name. `close_matches` are the most similar names (up to 5); `candidates` some
    /// variables of the wanted causality when nothing is close.
    UnknownVariable {
        fmu: String,
        name: String,
        close_matches: Vec<String>,
        candidates: Vec<String>,
    },
    WrongCausality {
        fmu: String,
        name: String,
        found: Causality,
        expected: Vec<Causality>,
    },
    WrongType {
        fmu: String,
        name: String,
        found: ScalarType,
        expected: ScalarType,
    },
    /// The units cannot be converted automatically.
    Units {
        ours: String,
        theirs: String,
        reason: String,
    },
}

impl fmt::Display for ConnectionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConnectionError::UnknownVariable {
                fmu,
                name,
                close_matches,
                candidates,
            } => {
                write!(f, "{fmu} has no variable named {name:?}")?;
                if !close_matches.is_empty() {
                    write!(f, "; did you mean {}?", quoted(close_matches, " or "))?;
                } else if !candidates.is_empty() {
                    write!(f, "; it has {}", quoted(candidates, ", "))?;
                }
                Ok(())
            }
            ConnectionError::WrongCausality {
                fmu,
                name,
                found,
                expected,
            } => {
                let exp: Vec<&str> = expected.iter().map(|c| c.as_str()).collect();
                write!(
                    f,
                    "{fmu} variable {name:?} has causality {found}, expected {}",
                    exp.join(" or ")
                )
            }
            ConnectionError::WrongType {
                fmu,
                name,
                found,
                expected,
            } => write!(f, "{fmu} variable {name:?} is {found}, expected {expected}"),
            ConnectionError::Units {
                ours,
                theirs,
                reason,
            } => write!(
                f,
                "cannot convert unit {ours:?} to {theirs:?}: {reason}; give an explicit scale factor"
            ),
        }
    }
}

impl std::error::Error for ConnectionError {}

fn quoted(names: &[String], sep: &str) -> String {
    names
        .iter()
        .map(|n| format!("{n:?}"))
        .collect::<Vec<_>>()
        .join(sep)
}

fn fmu_name(md: &ParsedModelDescription) -> String {
    md.co_simulation.model_identifier.clone()
}

/// The variable `name` of `md`, whose causality must be one of `causalities` (any if empty).
pub fn find_variable<'a>(
    md: &'a ParsedModelDescription,
    name: &str,
    causalities: &[Causality],
) -> Result<&'a ScalarVariable, ConnectionError> {
    let Some(v) = md.variable(name) else {
        let close_matches =
            close_matches(md.model_variables.iter().map(|v| v.name.as_str()), name, 5);
        let candidates = if close_matches.is_empty() {
            md.model_variables
                .iter()
                .filter(|v| causalities.is_empty() || causalities.contains(&v.causality))
                .take(10)
                .map(|v| v.name.clone())
                .collect()
        } else {
            Vec::new()
        };
        return Err(ConnectionError::UnknownVariable {
            fmu: fmu_name(md),
            name: name.to_string(),
            close_matches,
            candidates,
        });
    };
    if !causalities.is_empty() && !causalities.contains(&v.causality) {
        return Err(ConnectionError::WrongCausality {
            fmu: fmu_name(md),
            name: name.to_string(),
            found: v.causality,
            expected: causalities.to_vec(),
        });
    }
    Ok(v)
}

/// [`find_variable`] plus a type check (Enumeration is accepted where Integer is asked).
pub fn find_typed<'a>(
    md: &'a ParsedModelDescription,
    name: &str,
    causalities: &[Causality],
    ty: ScalarType,
) -> Result<&'a ScalarVariable, ConnectionError> {
    let v = find_variable(md, name, causalities)?;
    let ok = v.ty == ty || (ty == ScalarType::Integer && v.ty == ScalarType::Enumeration);
    if !ok {
        return Err(ConnectionError::WrongType {
            fmu: fmu_name(md),
            name: name.to_string(),
            found: v.ty,
            expected: ty,
        });
    }
    Ok(v)
}

/// Up to `max` names close to `name`: case-insensitive edit distance within about a third of the length, or one
/// name containing the other; closest first.
pub fn close_matches<'a>(
    names: impl Iterator<Item = &'a str>,
    name: &str,
    max: usize,
) -> Vec<String> {
    let want = name.to_lowercase();
    let limit = (want.chars().count() / 3).max(2);
    let mut scored: Vec<(usize, usize, String)> = names
        .filter_map(|n| {
            let low = n.to_lowercase();
            let d = levenshtein(&want, &low);
            let contains = !want.is_empty() && (low.contains(&want) || want.contains(&low));
            if d <= limit {
                Some((0, d, n.to_string()))
            } else if contains {
                Some((1, d, n.to_string()))
            } else {
                None
            }
        })
        .collect();
    scored.sort();
    scored.into_iter().take(max).map(|s| s.2).collect()
}

/// Levenshtein distance over chars.
pub fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for (i, ca) in a.chars().enumerate() {
        cur[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// A unit as seen by one side of a connection: its name and, if the FMU's `<UnitDefinitions>` has it, its
/// definition.
#[derive(Debug, Clone, Copy, Default)]
pub struct UnitSpec<'a> {
    pub name: Option<&'a str>,
    pub definition: Option<&'a Unit>,
}

impl<'a> UnitSpec<'a> {
    /// The unit of a variable of `md`.
    pub fn of(md: &'a ParsedModelDescription, var: &'a ScalarVariable) -> UnitSpec<'a> {
        let name = var.unit.as_deref();
        UnitSpec {
            name,
            definition: name.and_then(|n| md.unit(n)),
        }
    }
}

/// How a scale was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScaleSource {
    /// Same unit name on both sides.
    SameUnit,
    /// From both FMUs' `<UnitDefinitions>`.
    UnitDefinitions,
    /// Given by the user.
    User,
    /// One side declares no unit at all: identity assumed (worth a warning).
    Unitless,
}

/// `theirs = factor * ours + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnitScale {
    pub factor: f64,
    pub offset: f64,
    pub source: ScaleSource,
}

impl UnitScale {
    pub const IDENTITY: UnitScale = UnitScale {
        factor: 1.0,
        offset: 0.0,
        source: ScaleSource::SameUnit,
    };

    /// Our value in their unit.
    #[inline]
    pub fn apply(&self, ours: f64) -> f64 {
        self.factor * ours + self.offset
    }

    /// Their value in our unit.
    #[inline]
    pub fn invert(&self, theirs: f64) -> f64 {
        (theirs - self.offset) / self.factor
    }

    /// The scale of the opposite direction.
    pub fn inverse(&self) -> UnitScale {
        UnitScale {
            factor: 1.0 / self.factor,
            offset: -self.offset / self.factor,
            source: self.source,
        }
    }

    pub fn is_identity(&self) -> bool {
        self.factor == 1.0 && self.offset == 0.0
    }
}

/// The scale from our unit to theirs. An explicit `user_factor` wins (offset 0). Otherwise: same name -> 1;
/// both defined with the same SI dimensions -> from the factors and offsets; one side without a unit ->
/// identity ([`ScaleSource::Unitless`]); anything else is an error asking for an explicit factor.
pub fn scale_to(
    ours: UnitSpec,
    theirs: UnitSpec,
    user_factor: Option<f64>,
) -> Result<UnitScale, ConnectionError> {
    let err = |reason: &str| ConnectionError::Units {
        ours: ours.name.unwrap_or("").to_string(),
        theirs: theirs.name.unwrap_or("").to_string(),
        reason: reason.to_string(),
    };
    if let Some(f) = user_factor {
        if !f.is_finite() || f == 0.0 {
            return Err(err("the given factor must be finite and non-zero"));
        }
        return Ok(UnitScale {
            factor: f,
            offset: 0.0,
            source: ScaleSource::User,
        });
    }
    let (Some(on), Some(tn)) = (ours.name, theirs.name) else {
        return Ok(UnitScale {
            source: ScaleSource::Unitless,
            ..UnitScale::IDENTITY
        });
    };
    if on == tn {
        return Ok(UnitScale::IDENTITY);
    }
    let od = ours.definition.and_then(|u| u.base);
    let td = theirs.definition.and_then(|u| u.base);
    match (od, td) {
        (Some(o), Some(t)) => {
            if o.exponents != t.exponents {
                return Err(err("the units have different SI dimensions"));
            }
            // SI = f_o * ours + o_o ; theirs = (SI - o_t) / f_t
            Ok(UnitScale {
                factor: o.factor / t.factor,
                offset: (o.offset - t.offset) / t.factor,
                source: ScaleSource::UnitDefinitions,
            })
        }
        (None, _) => Err(err(&format!(
            "{on:?} has no <BaseUnit> definition in its FMU's UnitDefinitions"
        ))),
        (_, None) => Err(err(&format!(
            "{tn:?} has no <BaseUnit> definition in its FMU's UnitDefinitions"
        ))),
    }
}

/// [`scale_to`] for a variable of ours and a variable of theirs.
pub fn scale_between(
    our_md: &ParsedModelDescription,
    our_var: &ScalarVariable,
    their_md: &ParsedModelDescription,
    their_var: &ScalarVariable,
    user_factor: Option<f64>,
) -> Result<UnitScale, ConnectionError> {
    scale_to(
        UnitSpec::of(our_md, our_var),
        UnitSpec::of(their_md, their_var),
        user_factor,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model_description::BaseUnit;

    fn unit(name: &str, exps: [i32; 8], factor: f64, offset: f64) -> Unit {
        Unit {
            name: name.into(),
            base: Some(BaseUnit {
                exponents: exps,
                factor,
                offset,
            }),
            display_units: vec![],
        }
    }

    #[test]
    fn distance() {
        assert_eq!(levenshtein("kitten", "sitting"), 3);
        assert_eq!(levenshtein("", "abc"), 3);
        assert_eq!(levenshtein("speed_ref", "speed_ref"), 0);
    }

    #[test]
    fn matches() {
        let names = [
            "vehicle_speed",
            "speed_ref",
            "soc",
            "fuel_rate",
            "engine_speed",
        ];
        let m = close_matches(names.iter().copied(), "vehicle_sped", 5);
        assert_eq!(m[0], "vehicle_speed");
        let m = close_matches(names.iter().copied(), "speed", 5);
        assert!(m.contains(&"speed_ref".to_string()) && m.contains(&"engine_speed".to_string()));
        assert!(close_matches(names.iter().copied(), "xyzzy", 5).is_empty());
    }

    #[test]
    fn scales() {
        let ms = unit("m/s", [0, 1, -1, 0, 0, 0, 0, 0], 1.0, 0.0);
        let kmh = unit("km/h", [0, 1, -1, 0, 0, 0, 0, 0], 1.0 / 3.6, 0.0);
        let w = unit("W", [1, 2, -3, 0, 0, 0, 0, 0], 1.0, 0.0);
        let kw = unit("kW", [1, 2, -3, 0, 0, 0, 0, 0], 1000.0, 0.0);
        let k = unit("K", [0, 0, 0, 0, 1, 0, 0, 0], 1.0, 0.0);
        let c = unit("degC", [0, 0, 0, 0, 1, 0, 0, 0], 1.0, 273.15);
        fn spec(u: &Unit) -> UnitSpec<'_> {
            UnitSpec {
                name: Some(u.name.as_str()),
                definition: Some(u),
            }
        }
        let s = scale_to(spec(&ms), spec(&kmh), None).unwrap();
        assert!((s.apply(10.0) - 36.0).abs() < 1e-12);
        assert!((s.invert(36.0) - 10.0).abs() < 1e-12);
        let s = scale_to(spec(&w), spec(&kw), None).unwrap();
        assert!((s.apply(1500.0) - 1.5).abs() < 1e-12);
        let s = scale_to(spec(&c), spec(&k), None).unwrap();
        assert!((s.apply(20.0) - 293.15).abs() < 1e-9);
        assert!((s.inverse().apply(293.15) - 20.0).abs() < 1e-9);
        assert!(matches!(
            scale_to(spec(&ms), spec(&w), None),
            Err(ConnectionError::Units { .. })
        ));
        let undefined = UnitSpec {
            name: Some("mph"),
            definition: None,
        };
        let e = scale_to(spec(&ms), undefined, None).unwrap_err();
        assert!(e.to_string().contains("explicit scale factor"), "{e}");
        let s = scale_to(spec(&ms), undefined, Some(2.236936)).unwrap();
        assert_eq!(s.source, ScaleSource::User);
        let s = scale_to(spec(&ms), UnitSpec::default(), None).unwrap();
        assert_eq!(s.source, ScaleSource::Unitless);
    }
}
