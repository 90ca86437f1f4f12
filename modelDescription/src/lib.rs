//! The variables of each hevsim FMU, defined once. The FMU crates take their value references from here and
//! `cargo xtask fmus` writes modelDescription.xml from the same tables, so code and description cannot drift.
//!
//! Value-reference ranges: 0-49 inputs and outputs, 100-149 powertrain constants (shared by the plant and by the
//! controller's ECMS model, same names and references in both FMUs), 200-249 plant-only parameters, 300-349
//! controller-only parameters, 400-449 the variables only the FMI 3.0 descriptions have (`time`, input derivatives;
//! FMI 3.0 wants value references unique over all types, which the tables keep).

pub mod controller;
pub mod plant;
pub mod powertrain_params;

use hevsim_fmi2::Var;

/// Concatenates two variable lists at compile time (`N` must be the sum of their lengths).
pub const fn concat<const N: usize>(a: &[Var], b: &[Var]) -> [Var; N] {
    assert!(
        a.len() + b.len() == N,
        "concat: N must equal the total length"
    );
    let mut out = [Var::real(""); N];
    let mut i = 0;
    while i < a.len() {
        out[i] = a[i];
        i += 1;
    }
    let mut j = 0;
    while j < b.len() {
        out[i + j] = b[j];
        j += 1;
    }
    out
}
