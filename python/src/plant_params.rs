//! Plant parameters by the names of the plant FMU's variable table, with the checks an FMU importer meets: the
//! variable must be a parameter of HevPlant, of the table's type, within its declared range, and the assembled
//! vehicle must pass [`PlantParams::validate`]. The messages are the FMU's (`mass: value 0 is outside [1, 1000000]`),
//! so a setting that fails in the environment fails the same way in `hevsim simulate --set plant.mass=0`.

use hevsim_fmi2::{Causality, Var, VarType};
use hevsim_model_description::plant::{self as table, DESCRIPTION};
use hevsim_model_description::powertrain_params as pt;
use hevsim_powertrain::params::PlantParams;

/// A value given for a parameter, as Python hands it over.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    Real(f64),
    Integer(i64),
    Text(String),
}

impl std::fmt::Display for ParamValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ParamValue::Real(x) => write!(f, "{x}"),
            ParamValue::Integer(i) => write!(f, "{i}"),
            ParamValue::Text(s) => write!(f, "{s:?}"),
        }
    }
}

/// The names of every parameter of the plant, in table order.
pub fn names() -> Vec<&'static str> {
    parameters().map(|v| v.name).collect()
}

fn parameters() -> impl Iterator<Item = &'static Var> {
    DESCRIPTION
        .variables
        .iter()
        .filter(|v| v.causality == Causality::Parameter)
}

/// Writes one parameter into `p`. Errors name the parameter and the value.
pub fn set(p: &mut PlantParams, name: &str, value: &ParamValue) -> Result<(), String> {
    let Some(var) = parameters().find(|v| v.name == name) else {
        return Err(format!(
            "unknown plant parameter {name:?} (= {value}); the parameters are: {}",
            names().join(", ")
        ));
    };
    match (var.ty, value) {
        (VarType::Real, ParamValue::Real(_) | ParamValue::Integer(_)) => {
            let x = match *value {
                ParamValue::Real(x) => x,
                ParamValue::Integer(i) => i as f64,
                ParamValue::Text(_) => unreachable!(),
            };
            var.check_real(x).map_err(|e| format!("{name}: {e}"))?;
            table::set_real_param(p, var.vr, x)
                .ok_or_else(|| format!("internal: parameter {name} has no binding"))
        }
        (VarType::Integer, ParamValue::Integer(i)) => {
            let i = *i;
            var.check_integer(i).map_err(|e| format!("{name}: {e}"))?;
            pt::set_integer(p, var.vr, i as i32)
                .ok_or_else(|| format!("internal: parameter {name} has no binding"))
        }
        (VarType::Integer, ParamValue::Real(x)) if x.fract() == 0.0 && x.is_finite() => {
            set(p, name, &ParamValue::Integer(*x as i64))
        }
        // The environment drives the shipped component maps: the plant FMU's own folder parameter has nothing to
        // point at here, so only its default (the shipped maps) is accepted.
        (VarType::String, ParamValue::Text(s)) if var.vr == table::vr::MAPS_DIR => {
            if s.is_empty() {
                Ok(())
            } else {
                Err(format!(
                    "{name} = {s:?}: the Python environment drives the shipped component maps; a plant with other \
                     maps runs as HevPlant.fmu with this parameter (or in `hevsim mismatch`)"
                ))
            }
        }
        (VarType::String, ParamValue::Text(s)) => pt::set_string(p, var.vr, s)
            .ok_or_else(|| format!("internal: parameter {name} has no binding"))?,
        (ty, v) => Err(format!(
            "{name}: value {v} is not of the parameter's type ({})",
            ty.xml_name()
        )),
    }
}

/// The default vehicle with `settings` applied in order, then validated as a whole.
pub fn build(settings: &[(String, ParamValue)]) -> Result<PlantParams, String> {
    let mut p = PlantParams::default();
    for (name, value) in settings {
        set(&mut p, name, value)?;
    }
    p.validate().map_err(|e| e.to_string())?;
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hevsim_powertrain::params::Arbitration;

    fn one(name: &str, v: ParamValue) -> Result<PlantParams, String> {
        build(&[(name.to_string(), v)])
    }

    #[test]
    fn every_table_parameter_is_settable_to_its_start_value() {
        for var in parameters() {
            let v = match var.start {
                hevsim_fmi2::Start::Real(x) => ParamValue::Real(x),
                hevsim_fmi2::Start::Integer(i) => ParamValue::Integer(i as i64),
                hevsim_fmi2::Start::String(s) => ParamValue::Text(s.to_string()),
                other => panic!("{}: start {other:?}", var.name),
            };
            assert_eq!(one(var.name, v), Ok(PlantParams::default()), "{}", var.name);
        }
        assert!(names().contains(&"mass") && names().contains(&"arbitration"));
    }

    #[test]
    fn another_maps_folder_is_refused_naming_it() {
        let e = one("maps_dir", ParamValue::Text("/elsewhere".into())).unwrap_err();
        assert!(e.contains("maps_dir") && e.contains("/elsewhere"), "{e}");
    }

    #[test]
    fn values_reach_the_vehicle() {
        let p = build(&[
            ("mass".into(), ParamValue::Integer(1500)),
            ("arbitration".into(), ParamValue::Text("follow".into())),
            ("gear_ratio_2".into(), ParamValue::Real(1.6)),
            ("cells_series".into(), ParamValue::Real(200.0)),
        ])
        .unwrap();
        assert_eq!(p.mass, 1500.0);
        assert_eq!(p.arbitration, Arbitration::Follow);
        assert_eq!(p.gear_ratios[1], 1.6);
        assert_eq!(p.cells_series, 200);
    }

    #[test]
    fn errors_name_the_parameter_and_the_value() {
        let e = one("mass", ParamValue::Real(0.0)).unwrap_err();
        assert_eq!(e, "mass: value 0 is outside [1, 1000000]");
        let e = one("mass", ParamValue::Real(f64::NAN)).unwrap_err();
        assert_eq!(e, "mass: value NaN is not finite");
        let e = one("masss", ParamValue::Real(1.0)).unwrap_err();
        assert!(
            e.starts_with("unknown plant parameter \"masss\" (= 1)"),
            "{e}"
        );
        let e = one("arbitration", ParamValue::Text("always".into())).unwrap_err();
        assert_eq!(
            e,
            "arbitration: \"always\" is not one of \"hold\", \"follow\""
        );
        let e = one("arbitration", ParamValue::Real(1.0)).unwrap_err();
        assert!(e.contains("arbitration") && e.contains("String"), "{e}");
        let e = one("cells_series", ParamValue::Real(2.5)).unwrap_err();
        assert!(e.contains("cells_series") && e.contains("2.5"), "{e}");
        // in range for the table, inconsistent as a vehicle
        let e = build(&[
            ("soc_min".into(), ParamValue::Real(0.8)),
            ("soc_max".into(), ParamValue::Real(0.5)),
        ])
        .unwrap_err();
        assert!(e.contains("soc"), "{e}");
        // outputs and inputs are not parameters
        assert!(one("speed_ref", ParamValue::Real(1.0)).is_err());
    }
}
