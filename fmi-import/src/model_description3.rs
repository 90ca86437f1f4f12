//! FMI 3.0 `modelDescription.xml` into the same [`ParsedModelDescription`] as FMI 2.0, where it fits:
//!
//! - `instantiationToken` is kept as `guid` (it plays the GUID's part: passed to instantiation);
//! - the scalar variables of the types this importer drives, `<Float64>` (as Real), `<Int32>` (Integer),
//!   `<Boolean>`, `<String>` and `<Enumeration>` (Integer), become [`ScalarVariable`]s; any other type (Float32,
//!   the other integer sizes, Binary, Clock) or an array (`<Dimension>`) is refused, naming the variable;
//! - `derivative="vr"` becomes the 1-based index of that variable (FMI 2.0's form). An input that is the
//!   derivative of another input (FMI 3.0's way of passing an input's slope, the part of
//!   `fmi2SetRealInputDerivatives`) sets `can_interpolate_inputs`;
//! - `<ModelStructure>`'s `<Output>`, `<ContinuousStateDerivative>` and `<InitialUnknown>`, given by value
//!   reference, become [`Unknown`]s by index;
//! - type definitions `<Float64Type>`, `<Int32Type>`, `<BooleanType>`, `<StringType>`, `<EnumerationType>` give
//!   their unit (and items) to the variables that declare them.

use std::collections::HashMap;

use roxmltree::Node;

use crate::model_description::{
    child, children, parse_bool, parse_f64, parse_units, Causality, CoSimulation, Ctx,
    DefaultExperiment, Initial, ModelStructure, ParsedModelDescription, Result, ScalarType,
    ScalarVariable, SimpleType, StartValue, Unknown, Variability,
};

/// The FMI 3.0 element of a scalar type this importer drives.
fn scalar_type(tag: &str) -> Option<ScalarType> {
    Some(match tag {
        "Float64" => ScalarType::Real,
        "Int32" => ScalarType::Integer,
        "Boolean" => ScalarType::Boolean,
        "String" => ScalarType::String,
        "Enumeration" => ScalarType::Enumeration,
        _ => return None,
    })
}

const OTHER_TYPES: [&str; 10] = [
    "Float32", "Int8", "UInt8", "Int16", "UInt16", "UInt32", "Int64", "UInt64", "Binary", "Clock",
];

pub(crate) fn parse(cx: &Ctx, root: Node, fmi_version: String) -> Result<ParsedModelDescription> {
    let model_name = cx.req(root, "modelName")?.to_string();
    let guid = cx.req(root, "instantiationToken")?.to_string();
    let cs = child(root, "CoSimulation").ok_or_else(|| {
        cx.err(
            root,
            "no <CoSimulation> element: this is not an FMI 3.0 Co-Simulation FMU (Model Exchange or Scheduled \
             Execution only?)",
        )
    })?;
    let mut co_simulation = CoSimulation {
        model_identifier: cx.req(cs, "modelIdentifier")?.to_string(),
        needs_execution_tool: cx.bool_attr(cs, "needsExecutionTool")?,
        can_handle_variable_communication_step_size: cx
            .bool_attr(cs, "canHandleVariableCommunicationStepSize")?,
        can_interpolate_inputs: false,
        max_output_derivative_order: match cs.attribute("maxOutputDerivativeOrder") {
            None => 0,
            Some(v) => v.trim().parse().map_err(|_| {
                cx.err(
                    cs,
                    format!("maxOutputDerivativeOrder={v:?} is not an unsigned integer"),
                )
            })?,
        },
        can_run_asynchronuously: false,
        can_be_instantiated_only_once_per_process: cx
            .bool_attr(cs, "canBeInstantiatedOnlyOncePerProcess")?,
        can_not_use_memory_management_functions: false,
        can_get_and_set_fmu_state: cx.bool_attr(cs, "canGetAndSetFMUState")?,
        can_serialize_fmu_state: cx.bool_attr(cs, "canSerializeFMUState")?,
        provides_directional_derivative: cx.bool_attr(cs, "providesDirectionalDerivatives")?,
    };
    let mid = &co_simulation.model_identifier;
    if mid.is_empty()
        || !mid.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        || mid.starts_with(|c: char| c.is_ascii_digit())
    {
        return Err(cx.err(
            cs,
            format!("modelIdentifier {mid:?} is not a valid C identifier"),
        ));
    }
    let unit_definitions = parse_units(cx, root)?;

    let mut type_definitions = HashMap::new();
    if let Some(td) = child(root, "TypeDefinitions") {
        for t in td.children().filter(|c| c.is_element()) {
            let tag = t.tag_name().name();
            let Some(ty) = tag.strip_suffix("Type").and_then(scalar_type) else {
                continue; // a type of a kind no variable here may use (refused at the variable)
            };
            let name = cx.req(t, "name")?.to_string();
            let mut items = Vec::new();
            for it in children(t, "Item") {
                let iname = cx.req(it, "name")?.to_string();
                let v = cx.req(it, "value")?;
                let v = v
                    .trim()
                    .parse()
                    .map_err(|_| cx.err(it, format!("value={v:?} is not an integer")))?;
                items.push((iname, v));
            }
            type_definitions.insert(
                name.clone(),
                SimpleType {
                    name,
                    ty,
                    quantity: t.attribute("quantity").map(str::to_string),
                    unit: t.attribute("unit").map(str::to_string),
                    min: cx.f64_attr(t, "min")?,
                    max: cx.f64_attr(t, "max")?,
                    items,
                },
            );
        }
    }

    let log_categories = child(root, "LogCategories")
        .map(|lc| {
            children(lc, "Category")
                .filter_map(|c| c.attribute("name").map(str::to_string))
                .collect()
        })
        .unwrap_or_default();
    let default_experiment = match child(root, "DefaultExperiment") {
        None => None,
        Some(de) => Some(DefaultExperiment {
            start_time: cx.f64_attr(de, "startTime")?,
            stop_time: cx.f64_attr(de, "stopTime")?,
            tolerance: cx.f64_attr(de, "tolerance")?,
            step_size: cx.f64_attr(de, "stepSize")?,
        }),
    };

    let mv =
        child(root, "ModelVariables").ok_or_else(|| cx.err(root, "no <ModelVariables> element"))?;
    let mut model_variables = Vec::new();
    // The `derivative` value reference of each variable, resolved to an index once all are read.
    let mut derivative_vrs = Vec::new();
    let mut by_name = HashMap::new();
    for v in mv.children().filter(|c| c.is_element()) {
        let (var, der) = parse_variable(cx, v, &type_definitions)?;
        if by_name
            .insert(var.name.clone(), model_variables.len())
            .is_some()
        {
            return Err(cx.var_err(v, v, "a variable of this name is already defined"));
        }
        model_variables.push(var);
        derivative_vrs.push((v, der));
    }
    let mut index_of_vr = HashMap::new();
    for (i, v) in model_variables.iter().enumerate() {
        if index_of_vr.insert(v.value_reference, i + 1).is_some() {
            return Err(crate::model_description::ModelDescriptionError::new(format!(
                "variable \"{}\": valueReference {} is used by another variable (FMI 3.0 value references are \
                 unique)",
                v.name, v.value_reference
            )));
        }
    }
    for (i, (node, der)) in derivative_vrs.into_iter().enumerate() {
        if let Some(vr) = der {
            let Some(&j) = index_of_vr.get(&vr) else {
                return Err(cx.var_err(
                    node,
                    node,
                    format!("derivative=\"{vr}\" is not the value reference of a variable"),
                ));
            };
            model_variables[i].derivative = Some(j);
            if model_variables[i].causality == Causality::Input
                && model_variables[j - 1].causality == Causality::Input
            {
                co_simulation.can_interpolate_inputs = true;
            }
        }
    }

    let mut model_structure = ModelStructure::default();
    if let Some(ms) = child(root, "ModelStructure") {
        for u in ms.children().filter(|c| c.is_element()) {
            let list = match u.tag_name().name() {
                "Output" => &mut model_structure.outputs,
                "ContinuousStateDerivative" => &mut model_structure.derivatives,
                "InitialUnknown" => &mut model_structure.initial_unknowns,
                _ => continue,
            };
            let index_of = |s: &str| -> Result<usize> {
                s.trim()
                    .parse::<u32>()
                    .ok()
                    .and_then(|vr| index_of_vr.get(&vr).copied())
                    .ok_or_else(|| {
                        cx.err(u, format!("{s:?} is not the value reference of a variable"))
                    })
            };
            let index = index_of(cx.req(u, "valueReference")?)?;
            let dependencies = match u.attribute("dependencies") {
                None => None,
                Some(d) => Some(
                    d.split_whitespace()
                        .map(index_of)
                        .collect::<Result<Vec<_>>>()?,
                ),
            };
            let dependencies_kind = u
                .attribute("dependenciesKind")
                .map(|d| d.split_whitespace().map(str::to_string).collect::<Vec<_>>());
            list.push(Unknown {
                index,
                dependencies,
                dependencies_kind,
            });
        }
    }
    for u in &model_structure.outputs {
        let v = &model_variables[u.index - 1];
        if v.causality != Causality::Output {
            return Err(crate::model_description::ModelDescriptionError::new(
                format!(
                    "<ModelStructure><Output>: variable \"{}\" has causality {}, not output",
                    v.name, v.causality
                ),
            ));
        }
    }
    Ok(ParsedModelDescription {
        fmi_version,
        model_name,
        guid,
        description: root.attribute("description").map(str::to_string),
        generation_tool: root.attribute("generationTool").map(str::to_string),
        co_simulation,
        unit_definitions,
        type_definitions,
        log_categories,
        default_experiment,
        model_variables,
        model_structure,
        by_name,
    })
}

/// One variable element, and the value reference its `derivative` names.
fn parse_variable(
    cx: &Ctx,
    v: Node,
    types: &HashMap<String, SimpleType>,
) -> Result<(ScalarVariable, Option<u32>)> {
    let tag = v.tag_name().name();
    let name = v
        .attribute("name")
        .ok_or_else(|| cx.err(v, format!("<{tag}> without the required attribute name")))?
        .to_string();
    let Some(ty) = scalar_type(tag) else {
        let why = if OTHER_TYPES.contains(&tag) {
            format!("FMI 3.0 type {tag} is not supported (this importer drives Float64, Int32, Boolean, String and Enumeration)")
        } else {
            format!("unknown variable element <{tag}>")
        };
        return Err(cx.var_err(v, v, why));
    };
    if child(v, "Dimension").is_some() {
        return Err(cx.var_err(
            v,
            v,
            "array variables (<Dimension>) are not supported: this importer drives scalars",
        ));
    }
    let vr = v
        .attribute("valueReference")
        .ok_or_else(|| cx.var_err(v, v, "missing required attribute valueReference"))?;
    let value_reference = vr.trim().parse::<u32>().map_err(|_| {
        cx.var_err(
            v,
            v,
            format!("valueReference={vr:?} is not an unsigned 32-bit integer"),
        )
    })?;
    let causality = match v.attribute("causality") {
        None => Causality::Local,
        // A structural parameter is a parameter to an importer that does not change array sizes.
        Some("structuralParameter") => Causality::Parameter,
        Some(c) => Causality::parse(c)
            .ok_or_else(|| cx.var_err(v, v, format!("unknown causality {c:?}")))?,
    };
    let variability = match v.attribute("variability") {
        None if ty == ScalarType::Real => Variability::Continuous,
        None => Variability::Discrete,
        Some(x) => Variability::parse(x)
            .ok_or_else(|| cx.var_err(v, v, format!("unknown variability {x:?}")))?,
    };
    if variability == Variability::Continuous && ty != ScalarType::Real {
        return Err(cx.var_err(
            v,
            v,
            format!("variability continuous is only allowed for Float64, not {tag}"),
        ));
    }
    let initial = match v.attribute("initial") {
        None => None,
        Some(i) => Some(
            Initial::parse(i).ok_or_else(|| cx.var_err(v, v, format!("unknown initial {i:?}")))?,
        ),
    };
    let declared_type = v.attribute("declaredType").map(str::to_string);
    let decl = match &declared_type {
        None => None,
        Some(d) => Some(types.get(d).ok_or_else(|| {
            cx.var_err(
                v,
                v,
                format!("declaredType {d:?} is not in <TypeDefinitions>"),
            )
        })?),
    };
    if ty == ScalarType::Enumeration && decl.is_none() {
        return Err(cx.var_err(v, v, "Enumeration without the required declaredType"));
    }
    let unit = v
        .attribute("unit")
        .map(str::to_string)
        .or_else(|| decl.and_then(|d| d.unit.clone()));
    let num = |attr: &str| -> Result<Option<f64>> {
        match v.attribute(attr) {
            None => Ok(None),
            Some(x) => parse_f64(x)
                .map(Some)
                .ok_or_else(|| cx.var_err(v, v, format!("{attr}={x:?} is not a number"))),
        }
    };
    // FMI 3.0: a String's start is a <Start value=".."/> child; the others' is an attribute (a list for arrays).
    let start_text = if ty == ScalarType::String {
        child(v, "Start").and_then(|s| s.attribute("value"))
    } else {
        v.attribute("start")
    };
    let start = match start_text {
        None => None,
        Some(s) => Some(match ty {
            ScalarType::Real => StartValue::Real(
                parse_f64(s)
                    .ok_or_else(|| cx.var_err(v, v, format!("start={s:?} is not a number")))?,
            ),
            ScalarType::Integer | ScalarType::Enumeration => {
                StartValue::Integer(s.trim().parse().map_err(|_| {
                    cx.var_err(v, v, format!("start={s:?} is not a 32-bit integer"))
                })?)
            }
            ScalarType::Boolean => StartValue::Boolean(
                parse_bool(s)
                    .ok_or_else(|| cx.var_err(v, v, format!("start={s:?} is not a boolean")))?,
            ),
            ScalarType::String => StartValue::String(s.to_string()),
        }),
    };
    let derivative =
        match v.attribute("derivative") {
            None => None,
            Some(d) => Some(d.trim().parse::<u32>().map_err(|_| {
                cx.var_err(v, v, format!("derivative={d:?} is not a value reference"))
            })?),
        };
    Ok((
        ScalarVariable {
            name,
            value_reference,
            description: v.attribute("description").map(str::to_string),
            causality,
            variability,
            initial,
            ty,
            declared_type,
            unit,
            display_unit: v.attribute("displayUnit").map(str::to_string),
            start,
            min: num("min")?,
            max: num("max")?,
            nominal: num("nominal")?,
            derivative: None,
        },
        derivative,
    ))
}
