//! `modelDescription.xml` of FMI 2.0, parsed with roxmltree.
//!
//! roxmltree refuses DTDs, and with them entity definitions; a document with `<!DOCTYPE` or `<!ENTITY` is
//! refused with a message saying so (no XXE, no billion laughs). Only what a Co-Simulation master needs is kept;
//! unknown elements and attributes (vendor annotations, ModelExchange) are ignored.
//!
//! Defaults follow the FMI 2.0 schema: causality `local`, variability `continuous` for Real and `discrete` for
//! the other types (the schema's `continuous` default is not valid for them), `initial` as given (see
//! [`ScalarVariable::effective_initial`] for the standard's defaults).

use std::collections::HashMap;
use std::fmt;

use roxmltree::{Document, Node, ParsingOptions};

/// A modelDescription.xml problem: what is wrong, and where (element, variable, line).
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescriptionError {
    pub message: String,
}

impl ModelDescriptionError {
    pub fn new(message: impl Into<String>) -> Self {
        ModelDescriptionError {
            message: message.into(),
        }
    }
}

impl fmt::Display for ModelDescriptionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for ModelDescriptionError {}

pub(crate) type Result<T> = std::result::Result<T, ModelDescriptionError>;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

impl Causality {
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
            Causality::Independent => "independent",
        }
    }
    pub(crate) fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "parameter" => Causality::Parameter,
            "calculatedParameter" => Causality::CalculatedParameter,
            "input" => Causality::Input,
            "output" => Causality::Output,
            "local" => Causality::Local,
            "independent" => Causality::Independent,
            _ => return None,
        })
    }
}

impl fmt::Display for Causality {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

impl Variability {
    pub fn as_str(self) -> &'static str {
        match self {
            Variability::Constant => "constant",
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
    pub(crate) fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "constant" => Variability::Constant,
            "fixed" => Variability::Fixed,
            "tunable" => Variability::Tunable,
            "discrete" => Variability::Discrete,
            "continuous" => Variability::Continuous,
            _ => return None,
        })
    }
}

impl fmt::Display for Variability {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

impl Initial {
    pub(crate) fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "exact" => Initial::Exact,
            "approx" => Initial::Approx,
            "calculated" => Initial::Calculated,
            _ => return None,
        })
    }
}

/// The type element of a ScalarVariable. Enumeration values are read and written as Integer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ScalarType {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

impl ScalarType {
    pub fn as_str(self) -> &'static str {
        match self {
            ScalarType::Real => "Real",
            ScalarType::Integer => "Integer",
            ScalarType::Boolean => "Boolean",
            ScalarType::String => "String",
            ScalarType::Enumeration => "Enumeration",
        }
    }
    pub(crate) fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "Real" => ScalarType::Real,
            "Integer" => ScalarType::Integer,
            "Boolean" => ScalarType::Boolean,
            "String" => ScalarType::String,
            "Enumeration" => ScalarType::Enumeration,
            _ => return None,
        })
    }
}

impl fmt::Display for ScalarType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum StartValue {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

/// `<CoSimulation>`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CoSimulation {
    pub model_identifier: String,
    pub needs_execution_tool: bool,
    pub can_handle_variable_communication_step_size: bool,
    pub can_interpolate_inputs: bool,
    pub max_output_derivative_order: u32,
    pub can_run_asynchronuously: bool,
    pub can_be_instantiated_only_once_per_process: bool,
    pub can_not_use_memory_management_functions: bool,
    pub can_get_and_set_fmu_state: bool,
    pub can_serialize_fmu_state: bool,
    pub provides_directional_derivative: bool,
}

/// SI base-unit exponents and the conversion `value_SI = factor * value + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseUnit {
    /// Exponents of kg, m, s, A, K, mol, cd, rad.
    pub exponents: [i32; 8],
    pub factor: f64,
    pub offset: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct DisplayUnit {
    pub name: String,
    pub factor: f64,
    pub offset: f64,
}

/// `<Unit>` of `<UnitDefinitions>`.
#[derive(Debug, Clone, PartialEq)]
pub struct Unit {
    pub name: String,
    /// `None` when the unit has no `<BaseUnit>` (its relation to SI is unknown).
    pub base: Option<BaseUnit>,
    pub display_units: Vec<DisplayUnit>,
}

/// `<SimpleType>` of `<TypeDefinitions>`.
#[derive(Debug, Clone, PartialEq)]
pub struct SimpleType {
    pub name: String,
    pub ty: ScalarType,
    pub quantity: Option<String>,
    pub unit: Option<String>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// Enumeration items (name, value).
    pub items: Vec<(String, i32)>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ScalarVariable {
    pub name: String,
    pub value_reference: u32,
    pub description: Option<String>,
    pub causality: Causality,
    pub variability: Variability,
    /// As written in the file.
    pub initial: Option<Initial>,
    pub ty: ScalarType,
    pub declared_type: Option<String>,
    /// The variable's unit, or its declared type's.
    pub unit: Option<String>,
    pub display_unit: Option<String>,
    pub start: Option<StartValue>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub nominal: Option<f64>,
    /// `Real/@derivative`: 1-based index of the state this is the derivative of.
    pub derivative: Option<usize>,
}

impl ScalarVariable {
    /// `initial` with the FMI 2.0 defaults (table in section 2.2.7) where the file gives none; `None` where
    /// `initial` is not allowed (inputs, independent).
    pub fn effective_initial(&self) -> Option<Initial> {
        if self.initial.is_some() {
            return self.initial;
        }
        use Causality as C;
        use Variability as V;
        match (self.causality, self.variability) {
            (C::Input, _) | (C::Independent, _) => None,
            (_, V::Constant) => Some(Initial::Exact),
            (C::Parameter, _) => Some(Initial::Exact),
            (C::CalculatedParameter, _) | (C::Output, _) | (C::Local, _) => {
                Some(Initial::Calculated)
            }
        }
    }
}

/// One `<Unknown>` of `<ModelStructure>`; indices are 1-based into `model_variables`.
#[derive(Debug, Clone, PartialEq)]
pub struct Unknown {
    pub index: usize,
    /// `None`: dependencies not given (depends on everything); `Some(vec![])`: depends on nothing.
    pub dependencies: Option<Vec<usize>>,
    pub dependencies_kind: Option<Vec<String>>,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModelStructure {
    pub outputs: Vec<Unknown>,
    pub derivatives: Vec<Unknown>,
    pub initial_unknowns: Vec<Unknown>,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DefaultExperiment {
    pub start_time: Option<f64>,
    pub stop_time: Option<f64>,
    pub tolerance: Option<f64>,
    pub step_size: Option<f64>,
}

/// The parsed `modelDescription.xml`.
#[derive(Debug, Clone, PartialEq)]
pub struct ParsedModelDescription {
    pub fmi_version: String,
    pub model_name: String,
    pub guid: String,
    pub description: Option<String>,
    pub generation_tool: Option<String>,
    pub co_simulation: CoSimulation,
    /// Unit name -> definition.
    pub unit_definitions: HashMap<String, Unit>,
    /// SimpleType name -> definition.
    pub type_definitions: HashMap<String, SimpleType>,
    pub log_categories: Vec<String>,
    pub default_experiment: Option<DefaultExperiment>,
    /// In file order (index i here is ModelStructure index i + 1).
    pub model_variables: Vec<ScalarVariable>,
    pub model_structure: ModelStructure,
    pub(crate) by_name: HashMap<String, usize>,
}

fn pos(doc: &Document, node: Node) -> String {
    let p = doc.text_pos_at(node.range().start);
    format!("line {}", p.row)
}

fn describe(doc: &Document, node: Node) -> String {
    let tag = node.tag_name().name();
    match node.attribute("name") {
        Some(n) => format!("<{tag} name=\"{n}\"> ({})", pos(doc, node)),
        None => format!("<{tag}> ({})", pos(doc, node)),
    }
}

pub(crate) struct Ctx<'a, 'input> {
    pub(crate) doc: &'a Document<'input>,
}

impl<'a, 'input> Ctx<'a, 'input> {
    pub(crate) fn err(&self, node: Node, what: impl fmt::Display) -> ModelDescriptionError {
        ModelDescriptionError::new(format!("{}: {what}", describe(self.doc, node)))
    }
    pub(crate) fn var_err(
        &self,
        var: Node,
        node: Node,
        what: impl fmt::Display,
    ) -> ModelDescriptionError {
        let name = var.attribute("name").unwrap_or("?");
        if var == node {
            ModelDescriptionError::new(format!(
                "ScalarVariable \"{name}\" ({}): {what}",
                pos(self.doc, var)
            ))
        } else {
            ModelDescriptionError::new(format!(
                "ScalarVariable \"{name}\" ({}), element <{}>: {what}",
                pos(self.doc, node),
                node.tag_name().name()
            ))
        }
    }
    pub(crate) fn req(&self, node: Node<'a, 'input>, attr: &str) -> Result<&'a str> {
        node.attribute(attr)
            .ok_or_else(|| self.err(node, format!("missing required attribute {attr}")))
    }
    pub(crate) fn bool_attr(&self, node: Node, attr: &str) -> Result<bool> {
        match node.attribute(attr) {
            None => Ok(false),
            Some(v) => parse_bool(v)
                .ok_or_else(|| self.err(node, format!("attribute {attr}={v:?} is not a boolean"))),
        }
    }
    pub(crate) fn f64_attr(&self, node: Node, attr: &str) -> Result<Option<f64>> {
        match node.attribute(attr) {
            None => Ok(None),
            Some(v) => parse_f64(v)
                .map(Some)
                .ok_or_else(|| self.err(node, format!("attribute {attr}={v:?} is not a number"))),
        }
    }
}

pub(crate) fn parse_bool(v: &str) -> Option<bool> {
    match v.trim() {
        "true" | "1" => Some(true),
        "false" | "0" => Some(false),
        _ => None,
    }
}

pub(crate) fn parse_f64(v: &str) -> Option<f64> {
    let t = v.trim();
    match t {
        "INF" => Some(f64::INFINITY),
        "-INF" => Some(f64::NEG_INFINITY),
        "NaN" => Some(f64::NAN),
        _ => t.parse().ok(),
    }
}

pub(crate) fn children<'a, 'input>(
    node: Node<'a, 'input>,
    tag: &'static str,
) -> impl Iterator<Item = Node<'a, 'input>> {
    node.children()
        .filter(move |c| c.is_element() && c.tag_name().name() == tag)
}

pub(crate) fn child<'a, 'input>(
    node: Node<'a, 'input>,
    tag: &'static str,
) -> Option<Node<'a, 'input>> {
    children(node, tag).next()
}

impl ParsedModelDescription {
    /// An FMI 3.0 description.
    pub fn is_fmi3(&self) -> bool {
        self.fmi_version.starts_with("3.")
    }

    /// Parse the bytes of a modelDescription.xml (UTF-8, optional BOM).
    pub fn parse_bytes(bytes: &[u8]) -> Result<ParsedModelDescription> {
        let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
        if bytes.starts_with(b"\xFF\xFE") || bytes.starts_with(b"\xFE\xFF") {
            return Err(ModelDescriptionError::new(
                "the file is UTF-16; only UTF-8 is supported",
            ));
        }
        let text = std::str::from_utf8(bytes)
            .map_err(|e| ModelDescriptionError::new(format!("the file is not valid UTF-8: {e}")))?;
        Self::parse(text)
    }

    /// Parse the text of a modelDescription.xml.
    pub fn parse(text: &str) -> Result<ParsedModelDescription> {
        if text.contains("<!DOCTYPE") || text.contains("<!ENTITY") {
            return Err(ModelDescriptionError::new(
                "the document contains a DOCTYPE or ENTITY declaration; DTDs and entity definitions are \
                 refused (an FMI 2.0 modelDescription.xml needs none)",
            ));
        }
        let opts = ParsingOptions {
            allow_dtd: false,
            ..ParsingOptions::default()
        };
        let doc = Document::parse_with_options(text, opts).map_err(|e| match e {
            roxmltree::Error::DtdDetected => ModelDescriptionError::new(
                "the document contains a DTD; DTDs and entity definitions are refused",
            ),
            roxmltree::Error::UnknownEntityReference(name, p) => {
                ModelDescriptionError::new(format!(
                    "line {}: reference to the undefined entity &{name}; (entities are refused)",
                    p.row
                ))
            }
            e => ModelDescriptionError::new(format!("malformed XML: {e}")),
        })?;
        let cx = Ctx { doc: &doc };
        let root = doc.root_element();
        if root.tag_name().name() != "fmiModelDescription" {
            return Err(cx.err(root, "the root element is not <fmiModelDescription>"));
        }
        let fmi_version = cx.req(root, "fmiVersion")?.to_string();
        if fmi_version.starts_with("3.0") {
            return crate::model_description3::parse(&cx, root, fmi_version);
        }
        if !fmi_version.starts_with("2.0") {
            return Err(cx.err(
                root,
                format!("fmiVersion=\"{fmi_version}\" is not supported: this master imports FMI 2.0 and 3.0"),
            ));
        }
        let model_name = cx.req(root, "modelName")?.to_string();
        let guid = cx.req(root, "guid")?.to_string();

        let cs = child(root, "CoSimulation").ok_or_else(|| {
            cx.err(
                root,
                "no <CoSimulation> element: this is not an FMI 2.0 Co-Simulation FMU (Model Exchange only?)",
            )
        })?;
        let co_simulation = CoSimulation {
            model_identifier: cx.req(cs, "modelIdentifier")?.to_string(),
            needs_execution_tool: cx.bool_attr(cs, "needsExecutionTool")?,
            can_handle_variable_communication_step_size: cx
                .bool_attr(cs, "canHandleVariableCommunicationStepSize")?,
            can_interpolate_inputs: cx.bool_attr(cs, "canInterpolateInputs")?,
            max_output_derivative_order: match cs.attribute("maxOutputDerivativeOrder") {
                None => 0,
                Some(v) => v.trim().parse().map_err(|_| {
                    cx.err(
                        cs,
                        format!("maxOutputDerivativeOrder={v:?} is not an unsigned integer"),
                    )
                })?,
            },
            can_run_asynchronuously: cx.bool_attr(cs, "canRunAsynchronuously")?,
            can_be_instantiated_only_once_per_process: cx
                .bool_attr(cs, "canBeInstantiatedOnlyOncePerProcess")?,
            can_not_use_memory_management_functions: cx
                .bool_attr(cs, "canNotUseMemoryManagementFunctions")?,
            can_get_and_set_fmu_state: cx.bool_attr(cs, "canGetAndSetFMUstate")?,
            can_serialize_fmu_state: cx.bool_attr(cs, "canSerializeFMUstate")?,
            provides_directional_derivative: cx.bool_attr(cs, "providesDirectionalDerivative")?,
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

        let unit_definitions = parse_units(&cx, root)?;

        let mut type_definitions = HashMap::new();
        if let Some(td) = child(root, "TypeDefinitions") {
            for st in children(td, "SimpleType") {
                let name = cx.req(st, "name")?.to_string();
                let tnode = st
                    .children()
                    .find(|c| c.is_element())
                    .ok_or_else(|| cx.err(st, "no type element (Real, Integer, ...)"))?;
                let ty = ScalarType::parse(tnode.tag_name().name()).ok_or_else(|| {
                    cx.err(
                        st,
                        format!("unknown type element <{}>", tnode.tag_name().name()),
                    )
                })?;
                let mut items = Vec::new();
                for it in children(tnode, "Item") {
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
                        quantity: tnode.attribute("quantity").map(str::to_string),
                        unit: tnode.attribute("unit").map(str::to_string),
                        min: cx.f64_attr(tnode, "min")?,
                        max: cx.f64_attr(tnode, "max")?,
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

        let mv = child(root, "ModelVariables")
            .ok_or_else(|| cx.err(root, "no <ModelVariables> element"))?;
        let mut model_variables = Vec::new();
        let mut by_name = HashMap::new();
        for sv in children(mv, "ScalarVariable") {
            let var = parse_variable(&cx, sv, &type_definitions)?;
            if by_name
                .insert(var.name.clone(), model_variables.len())
                .is_some()
            {
                return Err(cx.var_err(sv, sv, "a variable of this name is already defined"));
            }
            model_variables.push(var);
        }
        let n = model_variables.len();

        let ms = child(root, "ModelStructure")
            .ok_or_else(|| cx.err(root, "no <ModelStructure> element"))?;
        let unknowns = |tag: &'static str| -> Result<Vec<Unknown>> {
            let mut out = Vec::new();
            if let Some(list) = child(ms, tag) {
                for u in children(list, "Unknown") {
                    let index = parse_index(&cx, u, cx.req(u, "index")?, n)?;
                    let dependencies = match u.attribute("dependencies") {
                        None => None,
                        Some(d) => Some(
                            d.split_whitespace()
                                .map(|i| parse_index(&cx, u, i, n))
                                .collect::<Result<Vec<_>>>()?,
                        ),
                    };
                    let dependencies_kind = u
                        .attribute("dependenciesKind")
                        .map(|d| d.split_whitespace().map(str::to_string).collect::<Vec<_>>());
                    if let (Some(d), Some(k)) = (&dependencies, &dependencies_kind) {
                        if d.len() != k.len() {
                            return Err(cx.err(
                                u,
                                "dependencies and dependenciesKind have different lengths",
                            ));
                        }
                    }
                    out.push(Unknown {
                        index,
                        dependencies,
                        dependencies_kind,
                    });
                }
            }
            Ok(out)
        };
        let model_structure = ModelStructure {
            outputs: unknowns("Outputs")?,
            derivatives: unknowns("Derivatives")?,
            initial_unknowns: unknowns("InitialUnknowns")?,
        };
        for u in &model_structure.outputs {
            let v = &model_variables[u.index - 1];
            if v.causality != Causality::Output {
                return Err(ModelDescriptionError::new(format!(
                    "<ModelStructure><Outputs>: index {} is variable \"{}\" whose causality is {}, not output",
                    u.index, v.name, v.causality
                )));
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

    /// The variable called `name`.
    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.by_name.get(name).map(|&i| &self.model_variables[i])
    }

    /// The variable at a 1-based ModelStructure index.
    pub fn variable_by_index(&self, index: usize) -> Option<&ScalarVariable> {
        index
            .checked_sub(1)
            .and_then(|i| self.model_variables.get(i))
    }

    /// Variables of one causality, in file order.
    pub fn variables_with(&self, causality: Causality) -> impl Iterator<Item = &ScalarVariable> {
        self.model_variables
            .iter()
            .filter(move |v| v.causality == causality)
    }

    /// The definition of a unit name, if `<UnitDefinitions>` has it.
    pub fn unit(&self, name: &str) -> Option<&Unit> {
        self.unit_definitions.get(name)
    }

    /// Human-readable summary (for `hevsim inspect`).
    pub fn summary(&self) -> String {
        use std::fmt::Write;
        let cs = &self.co_simulation;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} (modelIdentifier {}, FMI {}, guid {})",
            self.model_name, cs.model_identifier, self.fmi_version, self.guid
        );
        if let Some(tool) = &self.generation_tool {
            let _ = writeln!(s, "generated by {tool}");
        }
        let _ = writeln!(
            s,
            "co-simulation: variable step {}, interpolates inputs {}, output derivatives {}, FMU state {}, serialize {}",
            cs.can_handle_variable_communication_step_size,
            cs.can_interpolate_inputs,
            cs.max_output_derivative_order,
            cs.can_get_and_set_fmu_state,
            cs.can_serialize_fmu_state
        );
        for v in &self.model_variables {
            let start = match &v.start {
                None => String::new(),
                Some(StartValue::Real(x)) => format!(" start={x}"),
                Some(StartValue::Integer(x)) => format!(" start={x}"),
                Some(StartValue::Boolean(x)) => format!(" start={x}"),
                Some(StartValue::String(x)) => format!(" start={x:?}"),
            };
            let unit = v
                .unit
                .as_deref()
                .map(|u| format!(" [{u}]"))
                .unwrap_or_default();
            let _ = writeln!(
                s,
                "  {:<24} vr={:<5} {:<20} {:<10} {}{unit}{start}",
                v.name,
                v.value_reference,
                v.causality.as_str(),
                v.variability.as_str(),
                v.ty
            );
        }
        s
    }
}

/// `<UnitDefinitions>` (the same in FMI 2.0 and 3.0).
pub(crate) fn parse_units(cx: &Ctx, root: Node) -> Result<HashMap<String, Unit>> {
    let mut unit_definitions = HashMap::new();
    if let Some(ud) = child(root, "UnitDefinitions") {
        for u in children(ud, "Unit") {
            let name = cx.req(u, "name")?.to_string();
            let base = match child(u, "BaseUnit") {
                None => None,
                Some(b) => {
                    let mut exponents = [0i32; 8];
                    for (i, a) in ["kg", "m", "s", "A", "K", "mol", "cd", "rad"]
                        .iter()
                        .enumerate()
                    {
                        if let Some(v) = b.attribute(*a) {
                            exponents[i] = v.trim().parse().map_err(|_| {
                                cx.err(b, format!("attribute {a}={v:?} is not an integer"))
                            })?;
                        }
                    }
                    Some(BaseUnit {
                        exponents,
                        factor: cx.f64_attr(b, "factor")?.unwrap_or(1.0),
                        offset: cx.f64_attr(b, "offset")?.unwrap_or(0.0),
                    })
                }
            };
            let mut display_units = Vec::new();
            for d in children(u, "DisplayUnit") {
                display_units.push(DisplayUnit {
                    name: cx.req(d, "name")?.to_string(),
                    factor: cx.f64_attr(d, "factor")?.unwrap_or(1.0),
                    offset: cx.f64_attr(d, "offset")?.unwrap_or(0.0),
                });
            }
            if unit_definitions
                .insert(
                    name.clone(),
                    Unit {
                        name: name.clone(),
                        base,
                        display_units,
                    },
                )
                .is_some()
            {
                return Err(cx.err(u, "unit defined twice"));
            }
        }
    }
    Ok(unit_definitions)
}

fn parse_index(cx: &Ctx, node: Node, s: &str, n: usize) -> Result<usize> {
    match s.trim().parse::<usize>() {
        Ok(i) if (1..=n).contains(&i) => Ok(i),
        _ => Err(cx.err(
            node,
            format!("index {s:?} is not a ScalarVariable index (1..={n})"),
        )),
    }
}

fn parse_variable(
    cx: &Ctx,
    sv: Node,
    types: &HashMap<String, SimpleType>,
) -> Result<ScalarVariable> {
    let name = sv
        .attribute("name")
        .ok_or_else(|| cx.err(sv, "ScalarVariable without the required attribute name"))?
        .to_string();
    let vr = sv
        .attribute("valueReference")
        .ok_or_else(|| cx.var_err(sv, sv, "missing required attribute valueReference"))?;
    let value_reference = vr.trim().parse::<u32>().map_err(|_| {
        cx.var_err(
            sv,
            sv,
            format!("valueReference={vr:?} is not an unsigned 32-bit integer"),
        )
    })?;
    let causality = match sv.attribute("causality") {
        None => Causality::Local,
        Some(c) => Causality::parse(c)
            .ok_or_else(|| cx.var_err(sv, sv, format!("unknown causality {c:?}")))?,
    };
    let tnode = sv
        .children()
        .find(|c| c.is_element() && ScalarType::parse(c.tag_name().name()).is_some())
        .ok_or_else(|| {
            cx.var_err(
                sv,
                sv,
                "no type element (Real, Integer, Boolean, String or Enumeration)",
            )
        })?;
    let ty = ScalarType::parse(tnode.tag_name().name()).unwrap_or(ScalarType::Real);
    let variability = match sv.attribute("variability") {
        None if ty == ScalarType::Real => Variability::Continuous,
        None => Variability::Discrete,
        Some(v) => Variability::parse(v)
            .ok_or_else(|| cx.var_err(sv, sv, format!("unknown variability {v:?}")))?,
    };
    if variability == Variability::Continuous && ty != ScalarType::Real {
        return Err(cx.var_err(
            sv,
            sv,
            format!("variability continuous is only allowed for Real, not {ty}"),
        ));
    }
    let initial = match sv.attribute("initial") {
        None => None,
        Some(i) => Some(
            Initial::parse(i)
                .ok_or_else(|| cx.var_err(sv, sv, format!("unknown initial {i:?}")))?,
        ),
    };
    let declared_type = tnode.attribute("declaredType").map(str::to_string);
    let decl = match &declared_type {
        None => None,
        Some(d) => Some(types.get(d).ok_or_else(|| {
            cx.var_err(
                sv,
                tnode,
                format!("declaredType {d:?} is not in <TypeDefinitions>"),
            )
        })?),
    };
    if ty == ScalarType::Enumeration && decl.is_none() {
        return Err(cx.var_err(sv, tnode, "Enumeration without the required declaredType"));
    }
    let unit = tnode
        .attribute("unit")
        .map(str::to_string)
        .or_else(|| decl.and_then(|d| d.unit.clone()));
    let num = |attr: &str| -> Result<Option<f64>> {
        match tnode.attribute(attr) {
            None => Ok(None),
            Some(v) => parse_f64(v)
                .map(Some)
                .ok_or_else(|| cx.var_err(sv, tnode, format!("{attr}={v:?} is not a number"))),
        }
    };
    let start =
        match tnode.attribute("start") {
            None => None,
            Some(s) => Some(match ty {
                ScalarType::Real => StartValue::Real(parse_f64(s).ok_or_else(|| {
                    cx.var_err(sv, tnode, format!("start={s:?} is not a number"))
                })?),
                ScalarType::Integer | ScalarType::Enumeration => {
                    StartValue::Integer(s.trim().parse().map_err(|_| {
                        cx.var_err(sv, tnode, format!("start={s:?} is not a 32-bit integer"))
                    })?)
                }
                ScalarType::Boolean => StartValue::Boolean(parse_bool(s).ok_or_else(|| {
                    cx.var_err(sv, tnode, format!("start={s:?} is not a boolean"))
                })?),
                ScalarType::String => StartValue::String(s.to_string()),
            }),
        };
    let derivative = match tnode.attribute("derivative") {
        None => None,
        Some(d) => Some(
            d.trim()
                .parse()
                .map_err(|_| cx.var_err(sv, tnode, format!("derivative={d:?} is not an index")))?,
        ),
    };
    Ok(ScalarVariable {
        name,
        value_reference,
        description: sv.attribute("description").map(str::to_string),
        causality,
        variability,
        initial,
        ty,
        declared_type,
        unit,
        display_unit: tnode.attribute("displayUnit").map(str::to_string),
        start,
        min: num("min")?,
        max: num("max")?,
        nominal: num("nominal")?,
        derivative,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const MD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Gain" guid="{abc}" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="Gain" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true"/>
  <UnitDefinitions>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="km/h"><BaseUnit m="1" s="-1" factor="0.2777777777777778"/></Unit>
    <Unit name="degC"><BaseUnit K="1" offset="273.15"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Speed"><Real unit="km/h"/></SimpleType>
    <SimpleType name="Mode"><Enumeration><Item name="a" value="1"/><Item name="b" value="2"/></Enumeration></SimpleType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="1"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input"><Real unit="m/s" start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output"><Real declaredType="Speed"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="0" causality="output"><Integer/></ScalarVariable>
    <ScalarVariable name="m" valueReference="1" causality="parameter" variability="fixed"><Enumeration declaredType="Mode" start="2"/></ScalarVariable>
    <ScalarVariable name="b" valueReference="0" causality="parameter" variability="tunable"><Boolean start="true"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies="1"/><Unknown index="3" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="2"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>"#;

    #[test]
    fn parses() {
        let md = ParsedModelDescription::parse(MD).unwrap();
        assert_eq!(md.co_simulation.model_identifier, "Gain");
        assert!(md.co_simulation.can_get_and_set_fmu_state);
        assert!(!md.co_simulation.can_interpolate_inputs);
        let y = md.variable("y").unwrap();
        assert_eq!(y.unit.as_deref(), Some("km/h"));
        assert_eq!(y.effective_initial(), Some(Initial::Calculated));
        assert_eq!(md.variable("n").unwrap().variability, Variability::Discrete);
        assert_eq!(
            md.variable("m").unwrap().start,
            Some(StartValue::Integer(2))
        );
        assert_eq!(
            md.variable("b").unwrap().start,
            Some(StartValue::Boolean(true))
        );
        assert_eq!(md.model_structure.outputs[0].dependencies, Some(vec![1]));
        assert_eq!(md.model_structure.outputs[1].dependencies, Some(vec![]));
        assert_eq!(md.model_structure.initial_unknowns[0].dependencies, None);
        let kmh = md.unit("km/h").unwrap().base.unwrap();
        assert!((kmh.factor - 1.0 / 3.6).abs() < 1e-12);
        assert_eq!(md.unit("degC").unwrap().base.unwrap().offset, 273.15);
        assert_eq!(md.default_experiment.unwrap().step_size, Some(1.0));
    }

    #[test]
    fn errors_name_the_place() {
        let e = ParsedModelDescription::parse(
            &MD.replace(r#"name="y" valueReference="1""#, r#"name="y""#),
        )
        .unwrap_err();
        assert!(
            e.message.contains("\"y\"") && e.message.contains("valueReference"),
            "{e}"
        );
        let e = ParsedModelDescription::parse(
            &MD.replace(r#"fmiVersion="2.0""#, r#"fmiVersion="1.0""#),
        )
        .unwrap_err();
        assert!(e.message.contains("imports FMI 2.0 and 3.0"), "{e}");
        let e = ParsedModelDescription::parse(&MD.replace(r#"modelIdentifier="Gain" "#, ""))
            .unwrap_err();
        assert!(
            e.message.contains("modelIdentifier") && e.message.contains("CoSimulation"),
            "{e}"
        );
        let e = ParsedModelDescription::parse(&MD.replace("CoSimulation", "ModelExchange"))
            .unwrap_err();
        assert!(e.message.contains("Co-Simulation"), "{e}");
        let e = ParsedModelDescription::parse(
            &MD.replace(r#"index="2" dependencies"#, r#"index="1" dependencies"#),
        )
        .unwrap_err();
        assert!(e.message.contains("not output"), "{e}");
        let e =
            ParsedModelDescription::parse(&MD.replace(r#"name="n""#, r#"name="u""#)).unwrap_err();
        assert!(e.message.contains("already defined"), "{e}");
    }
}
