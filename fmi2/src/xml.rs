//! Writes modelDescription.xml (FMI 2.0, Co-Simulation) from a [`ModelDescription`].

use crate::variables::{Causality, ModelDescription, Start, Var};
use std::fmt::Write;

pub(crate) fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c => o.push(c),
        }
    }
    o
}

/// Shortest text that reads back as the same f64.
pub(crate) fn real(v: f64) -> String {
    let s = format!("{v:?}");
    s.strip_suffix(".0").map(str::to_owned).unwrap_or(s)
}

pub(crate) fn flag(b: bool) -> &'static str {
    if b {
        "true"
    } else {
        "false"
    }
}

pub(crate) fn used_units(md: &ModelDescription) -> Vec<&'static crate::units::UnitDef> {
    let mut out: Vec<&'static crate::units::UnitDef> = Vec::new();
    for v in md.variables {
        if let Some(u) = v.unit.and_then(crate::units::lookup) {
            if !out.iter().any(|x| x.0 == u.0) {
                out.push(u);
            }
        }
    }
    out
}

fn scalar_variable(o: &mut String, v: &Var) {
    let _ = write!(
        o,
        "    <ScalarVariable name=\"{}\" valueReference=\"{}\" causality=\"{}\" variability=\"{}\"",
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
    o.push_str(">\n      <");
    o.push_str(v.ty.xml_name());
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
        Start::String(x) => {
            let _ = write!(o, " start=\"{}\"", esc(x));
        }
    }
    o.push_str("/>\n    </ScalarVariable>\n");
}

pub(crate) fn as_xml(ty: crate::variables::VarType, m: f64) -> String {
    if ty == crate::variables::VarType::Integer {
        format!("{}", m as i64)
    } else {
        real(m)
    }
}

/// The complete modelDescription.xml text. Outputs have no direct feedthrough in Co-Simulation (they are the values
/// at the communication point, computed by fmi2DoStep), so their `dependencies` lists are empty; initial unknowns omit
/// `dependencies`, which the standard reads as "may depend on every known".
pub fn model_description_xml(md: &ModelDescription, guid: &str) -> String {
    let mut o = String::with_capacity(16 * 1024);
    o.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        o,
        "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"{}\" guid=\"{}\" description=\"{}\" author=\"{}\" \
         version=\"{}\" license=\"{}\" generationTool=\"hevsim\" variableNamingConvention=\"flat\" \
         numberOfEventIndicators=\"0\">",
        esc(md.model_name),
        esc(guid),
        esc(md.description),
        esc(md.author),
        esc(md.version),
        esc(md.license)
    );
    let c = &md.capabilities;
    let _ = writeln!(
        o,
        "  <CoSimulation modelIdentifier=\"{}\" needsExecutionTool=\"false\" \
         canHandleVariableCommunicationStepSize=\"{}\" canInterpolateInputs=\"{}\" maxOutputDerivativeOrder=\"{}\" \
         canRunAsynchronuously=\"false\" canBeInstantiatedOnlyOncePerProcess=\"false\" \
         canNotUseMemoryManagementFunctions=\"true\" canGetAndSetFMUstate=\"{}\" canSerializeFMUstate=\"{}\" \
         providesDirectionalDerivative=\"false\"/>",
        esc(md.model_identifier),
        flag(c.can_handle_variable_communication_step_size),
        flag(c.can_interpolate_inputs),
        c.max_output_derivative_order,
        flag(c.can_get_and_set_fmu_state),
        flag(c.can_serialize_fmu_state)
    );
    let units = used_units(md);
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
            let _ = writeln!(
                o,
                "    <Category name=\"{}\" description=\"{}\"/>",
                esc(n),
                esc(d)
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
    for (i, v) in md.variables.iter().enumerate() {
        let _ = writeln!(o, "    <!-- index {} -->", i + 1);
        scalar_variable(&mut o, v);
    }
    o.push_str("  </ModelVariables>\n  <ModelStructure>\n");
    let outputs: Vec<usize> = md
        .variables
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, _)| i + 1)
        .collect();
    if !outputs.is_empty() {
        o.push_str("    <Outputs>\n");
        for i in &outputs {
            let _ = writeln!(o, "      <Unknown index=\"{i}\" dependencies=\"\"/>");
        }
        o.push_str("    </Outputs>\n    <InitialUnknowns>\n");
        for i in &outputs {
            let _ = writeln!(o, "      <Unknown index=\"{i}\"/>");
        }
        o.push_str("    </InitialUnknowns>\n");
    }
    o.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    o
}
