//! FMI 3.0 Co-Simulation export from the same [`Model`](crate::Model) and variable table as the FMI 2.0 export: the
//! `fmi3*` entry points ([`entry`], bound to C symbols by [`crate::export_fmu3!`]) and the FMI 3.0
//! modelDescription.xml ([`xml`]). A model crate exports both standards from one binary: it calls
//! [`crate::export_fmu!`] and [`crate::export_fmu3!`] and implements [`Fmi3`].
//!
//! What FMI 3.0 needs beyond the FMI 2.0 table is declared in [`Fmi3Variables`]: the independent variable `time`
//! (required by FMI 3.0) and, for inputs that take a first derivative over the step (`fmi2SetRealInputDerivatives`
//! in FMI 2.0, which FMI 3.0 no longer has), an input variable `der(name)` whose `derivative` attribute names the
//! input. Setting it is the FMI 3.0 form of `fmi2SetRealInputDerivatives` with order 1.

pub mod entry;
pub mod xml;

/// The FMI 3.0 C types, shared with the importer.
pub use hevsim_fmi3_types as ffi;

pub use crate::export_fmu3;
use crate::variables::{ModelDescription, VarType};

/// A Float64 input that carries the first time derivative of another input over the coming step.
#[derive(Clone, Copy, Debug)]
pub struct InputDerivative {
    pub name: &'static str,
    pub vr: u32,
    /// Value reference of the Real input it is the derivative of.
    pub of: u32,
    pub unit: Option<&'static str>,
    pub description: &'static str,
}

/// The variables an FMI 3.0 description has that the FMI 2.0 table has not.
#[derive(Debug)]
pub struct Fmi3Variables {
    /// Value reference of the independent variable `time`.
    pub time_vr: u32,
    pub input_derivatives: &'static [InputDerivative],
}

/// A model exported as FMI 3.0 as well: names its [`Fmi3Variables`].
pub trait Fmi3: crate::Model {
    fn fmi3_variables() -> &'static Fmi3Variables;
}

impl Fmi3Variables {
    pub fn input_derivative(&self, vr: u32) -> Option<(usize, &InputDerivative)> {
        self.input_derivatives
            .iter()
            .enumerate()
            .find(|(_, d)| d.vr == vr)
    }

    /// Checks what FMI 3.0 demands beyond [`ModelDescription::validate`]: value references unique over all
    /// variables of every type (FMI 2.0 only asks this per type), and each input derivative naming a Real input.
    pub fn validate(&self, md: &ModelDescription) -> Result<(), String> {
        md.validate()?;
        let mut all: Vec<(u32, &str)> = md.variables.iter().map(|v| (v.vr, v.name)).collect();
        all.push((self.time_vr, "time"));
        all.extend(self.input_derivatives.iter().map(|d| (d.vr, d.name)));
        for (i, (vr, name)) in all.iter().enumerate() {
            if let Some((_, other)) = all[..i].iter().find(|(w, _)| w == vr) {
                return Err(format!(
                    "{other} and {name} share value reference {vr} (FMI 3.0 value references are unique over all types)"
                ));
            }
            if all[..i].iter().any(|(_, n)| n == name) {
                return Err(format!("variable name {name} appears twice"));
            }
        }
        for d in self.input_derivatives {
            match md.variable(d.of, VarType::Real) {
                Some(v) if v.causality == crate::Causality::Input => {}
                _ => {
                    return Err(format!(
                        "{}: value reference {} is not a Real input",
                        d.name, d.of
                    ))
                }
            }
            if let Some(u) = d.unit {
                if crate::units::lookup(u).is_none() {
                    return Err(format!("{}: unit {u} is not in the unit table", d.name));
                }
            }
        }
        if md.by_name("time").is_some() {
            return Err(
                "the table has a variable named time, FMI 3.0's independent variable".into(),
            );
        }
        Ok(())
    }
}
