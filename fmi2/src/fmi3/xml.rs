//! Writes the FMI 3.0 modelDescription.xml (Co-Simulation) from the same [`ModelDescription`] as the FMI 2.0 one,
//! plus its [`Fmi3Variables`]. Types map Real -> Float64, Integer -> Int32, Boolean -> Boolean, String -> String.

use super::Fmi3Variables;
use crate::variables::{Causality, ModelDescription, Start, Var, VarType};
use crate::xml::{as_xml, esc, flag, real, used_units};
use std::fmt::Write;

fn type_name(ty: VarType) -> &'static str {
    match ty {
        VarType::Real => "Float64",
        VarType::Integer => "Int32",
        VarType::Boolean => "Boolean",
        VarType::String => "String",
    }
}

fn variable(o: &mut String, v: &Var) {
    let _ = write!(
        o,
        "    <{} name=\"{}\" valueReference=\"{}\" causality=\"{}\" variability=\"{}\"",
        type_name(v.ty),
        esc(v.name),
        v.vr,
        v.causality.xml_name(),
        v.variability.xml_name()
    );
    if !v.description.is_empty() {
        let _ = write!(o, " description=\"{}\"", esc(v.description));
    }
    if v.causality == Causality::Parameter {
        o.push_str(" initial=\"exact\"");
    }
    if let Some(u) = v.unit {
        let _ = write!(o, " unit=\"{}\"", esc(u));
    }
    if let Some(m) = v.min {
        let _ = write!(o, " min=\"{}\"", as_xml(v.ty, m));
    }
    if let Some(m) = v.max {
        let _ = write!(o, " max=\"{}\"", as_xml(v.ty, m));
    }
    match v.start {
        Start::None => {}
        Start::Real(x) => {
            let _ = write!(o, " start=\"{}\"", real(x));
        }
        Start::Integer(x) => {
            let _ = write!(o, " start=\"{x}\"");
        }
        Start::Boolean(x) => {
            let _ = write!(o, " start=\"{}\"", flag(x));
        }
        // FMI 3.0 gives a String's start value as a child element (a String may be an array).
        Start::String(x) => {
            let _ = writeln!(o, ">\n      <Start value=\"{}\"/>\n    </String>", esc(x));
            return;
        }
    }
    o.push_str("/>\n");
}

/// The complete FMI 3.0 modelDescription.xml text with the given instantiation token. As in FMI 2.0, outputs have
/// no direct feedthrough (empty `dependencies`) and initial unknowns omit `dependencies`.
pub fn model_description_xml(md: &ModelDescription, x: &Fmi3Variables, token: &str) -> String {
    let mut o = String::with_capacity(16 * 1024);
    o.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        o,
        "<fmiModelDescription fmiVersion=\"3.0\" modelName=\"{}\" instantiationToken=\"{}\" description=\"{}\" \
         author=\"{}\" version=\"{}\" license=\"{}\" generationTool=\"hevsim\" variableNamingConvention=\"flat\">",
        esc(md.model_name),
        esc(token),
        esc(md.description),
        esc(md.author),
        esc(md.version),
        esc(md.license)
    );
    let c = &md.capabilities;
    let _ = writeln!(
        o,
        "  <CoSimulation modelIdentifier=\"{}\" needsExecutionTool=\"false\" \
         canBeInstantiatedOnlyOncePerProcess=\"false\" canGetAndSetFMUState=\"{}\" canSerializeFMUState=\"{}\" \
         providesDirectionalDerivatives=\"false\" providesAdjointDerivatives=\"false\" \
         providesPerElementDependencies=\"false\" canHandleVariableCommunicationStepSize=\"{}\" \
         maxOutputDerivativeOrder=\"{}\" providesIntermediateUpdate=\"false\" mightReturnEarlyFromDoStep=\"false\" \
         canReturnEarlyAfterIntermediateUpdate=\"false\" hasEventMode=\"false\" \
         providesEvaluateDiscreteStates=\"false\"/>",
        esc(md.model_identifier),
        flag(c.can_get_and_set_fmu_state),
        flag(c.can_serialize_fmu_state),
        flag(c.can_handle_variable_communication_step_size),
        c.max_output_derivative_order,
    );
    let mut units = used_units(md);
    // `time` is in seconds.
    for u in x
        .input_derivatives
        .iter()
        .filter_map(|d| d.unit)
        .chain(["s"])
        .filter_map(crate::units::lookup)
    {
        if !units.iter().any(|w| w.0 == u.0) {
            units.push(u);
        }
    }
    if !units.is_empty() {
        o.push_str("  <UnitDefinitions>\n");
        const BASE: [&str; 8] = ["kg", "m", "s", "A", "K", "mol", "cd", "rad"];
        for (name, exps, factor, offset) in units {
            let _ = write!(o, "    <Unit name=\"{}\">\n      <BaseUnit", esc(name));
            for (b, e) in BASE.iter().zip(exps.iter()) {
                if *e != 0 {
                    let _ = write!(o, " {b}=\"{e}\"");
                }
            }
            if *factor != 1.0 {
                let _ = write!(o, " factor=\"{}\"", real(*factor));
            }
            if *offset != 0.0 {
                let _ = write!(o, " offset=\"{}\"", real(*offset));
            }
            o.push_str("/>\n    </Unit>\n");
        }
        o.push_str("  </UnitDefinitions>\n");
    }
    if !md.log_categories.is_empty() {
        o.push_str("  <LogCategories>\n");
        for (n, d) in md.log_categories {
            let d = d.replace("fmi2", "fmi3");
            let _ = writeln!(
                o,
                "    <Category name=\"{}\" description=\"{}\"/>",
                esc(n),
                esc(&d)
            );
        }
        o.push_str("  </LogCategories>\n");
    }
    if let Some((start, stop, step)) = md.default_experiment {
        let _ = writeln!(
            o,
            "  <DefaultExperiment startTime=\"{}\" stopTime=\"{}\" stepSize=\"{}\"/>",
            real(start),
            real(stop),
            real(step)
        );
    }
    o.push_str("  <ModelVariables>\n");
    let _ = writeln!(
        o,
        "    <Float64 name=\"time\" valueReference=\"{}\" causality=\"independent\" variability=\"continuous\" \
         unit=\"s\" description=\"Simulation time\"/>",
        x.time_vr
    );
    for v in md.variables {
        variable(&mut o, v);
        for d in x.input_derivatives.iter().filter(|d| d.of == v.vr) {
            let _ = write!(
                o,
                "    <Float64 name=\"{}\" valueReference=\"{}\" causality=\"input\" variability=\"continuous\"",
                esc(d.name),
                d.vr
            );
            if !d.description.is_empty() {
                let _ = write!(o, " description=\"{}\"", esc(d.description));
            }
            if let Some(u) = d.unit {
                let _ = write!(o, " unit=\"{}\"", esc(u));
            }
            let _ = writeln!(o, " start=\"0\" derivative=\"{}\"/>", d.of);
        }
    }
    o.push_str("  </ModelVariables>\n  <ModelStructure>\n");
    let outputs: Vec<u32> = md
        .variables
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .map(|v| v.vr)
        .collect();
    for vr in &outputs {
        let _ = writeln!(o, "    <Output valueReference=\"{vr}\" dependencies=\"\"/>");
    }
    for vr in &outputs {
        let _ = writeln!(o, "    <InitialUnknown valueReference=\"{vr}\"/>");
    }
    o.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    o
}

/// The instantiation token: a hash of the FMI 3.0 description without the token, as the FMI 2.0 GUID is of the
/// FMI 2.0 one, so a stale binary and a new description are told apart.
pub fn instantiation_token(md: &ModelDescription, x: &Fmi3Variables) -> String {
    crate::variables::hash_token(&model_description_xml(md, x, "{TOKEN}"))
}

/// The FMI 3.0 modelDescription.xml with its instantiation token.
pub fn xml(md: &ModelDescription, x: &Fmi3Variables) -> String {
    model_description_xml(md, x, &instantiation_token(md, x))
}
