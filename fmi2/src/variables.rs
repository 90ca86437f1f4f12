//! The variable table of an FMU: one `const` array per model from which both the value references used in code and
//! modelDescription.xml are produced (see [`crate::variables!`]), so the two cannot drift apart.

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
    String,
}

impl VarType {
    pub fn xml_name(self) -> &'static str {
        match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
            VarType::String => "String",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
}

impl Causality {
    pub fn xml_name(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

impl Variability {
    pub fn xml_name(self) -> &'static str {
        match self {
            Variability::Constant => "constant",
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Start {
    None,
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(&'static str),
}

/// One scalar variable. Built with the `const fn` constructors below, e.g.
/// `Var::real("speed_ref").input().unit("m/s").start_real(0.0).desc("...")`.
#[derive(Clone, Copy, Debug)]
pub struct Var {
    pub name: &'static str,
    pub vr: u32,
    pub ty: VarType,
    pub causality: Causality,
    pub variability: Variability,
    pub start: Start,
    pub unit: Option<&'static str>,
    pub description: &'static str,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

impl Var {
    /// Whether `v` is a value this Real variable accepts: finite and within its declared `min`/`max`. The error is
    /// the message an importer sees (`value 0 is outside [1, 1000000]`), without the variable's name.
    #[inline]
    pub fn check_real(&self, v: f64) -> Result<(), String> {
        if v.is_finite() && self.min.is_none_or(|lo| v >= lo) && self.max.is_none_or(|hi| v <= hi) {
            return Ok(());
        }
        self.real_refused(v)
    }

    #[cold]
    fn real_refused(&self, v: f64) -> Result<(), String> {
        if !v.is_finite() {
            return Err(format!("value {v} is not finite"));
        }
        Err(format!("value {v} is outside {}", self.range_text()))
    }

    /// Whether `v` is within this Integer variable's declared `min`/`max`; the error as [`Var::check_real`]'s.
    pub fn check_integer(&self, v: i64) -> Result<(), String> {
        let x = v as f64;
        if self.min.is_some_and(|lo| x < lo)
            || self.max.is_some_and(|hi| x > hi)
            || i32::try_from(v).is_err()
        {
            return Err(format!("value {v} is outside {}", self.range_text()));
        }
        Ok(())
    }

    /// `[min, max]`, infinite where not declared.
    fn range_text(&self) -> String {
        format!(
            "[{}, {}]",
            self.min.unwrap_or(f64::NEG_INFINITY),
            self.max.unwrap_or(f64::INFINITY)
        )
    }

    const fn new(name: &'static str, ty: VarType, variability: Variability) -> Var {
        Var {
            name,
            vr: u32::MAX,
            ty,
            causality: Causality::Local,
            variability,
            start: Start::None,
            unit: None,
            description: "",
            min: None,
            max: None,
        }
    }
    pub const fn real(name: &'static str) -> Var {
        Var::new(name, VarType::Real, Variability::Continuous)
    }
    pub const fn integer(name: &'static str) -> Var {
        Var::new(name, VarType::Integer, Variability::Discrete)
    }
    pub const fn boolean(name: &'static str) -> Var {
        Var::new(name, VarType::Boolean, Variability::Discrete)
    }
    pub const fn string(name: &'static str) -> Var {
        Var::new(name, VarType::String, Variability::Discrete)
    }
    pub const fn with_vr(mut self, vr: u32) -> Var {
        self.vr = vr;
        self
    }
    /// An input; its start value is the value used until the importer sets one.
    pub const fn input(mut self) -> Var {
        self.causality = Causality::Input;
        self
    }
    /// An output computed by the FMU (initial = calculated: no start value).
    pub const fn output(mut self) -> Var {
        self.causality = Causality::Output;
        self
    }
    /// A parameter fixed after initialisation.
    pub const fn parameter(mut self) -> Var {
        self.causality = Causality::Parameter;
        self.variability = Variability::Fixed;
        self
    }
    /// A parameter that may also be changed between communication steps.
    pub const fn tunable(mut self) -> Var {
        self.causality = Causality::Parameter;
        self.variability = Variability::Tunable;
        self
    }
    pub const fn start_real(mut self, v: f64) -> Var {
        self.start = Start::Real(v);
        self
    }
    pub const fn start_integer(mut self, v: i32) -> Var {
        self.start = Start::Integer(v);
        self
    }
    pub const fn start_boolean(mut self, v: bool) -> Var {
        self.start = Start::Boolean(v);
        self
    }
    pub const fn start_string(mut self, v: &'static str) -> Var {
        self.start = Start::String(v);
        self
    }
    pub const fn unit(mut self, u: &'static str) -> Var {
        self.unit = Some(u);
        self
    }
    pub const fn desc(mut self, d: &'static str) -> Var {
        self.description = d;
        self
    }
    pub const fn min(mut self, v: f64) -> Var {
        self.min = Some(v);
        self
    }
    pub const fn max(mut self, v: f64) -> Var {
        self.max = Some(v);
        self
    }
    pub const fn range(self, lo: f64, hi: f64) -> Var {
        self.min(lo).max(hi)
    }

    /// Whether the importer may set this variable in the given phase (FMI 2.0 section 4.2.4 / 2.2.7).
    #[inline]
    pub fn settable_in(&self, phase: SetPhase) -> bool {
        match (self.causality, self.variability, phase) {
            (Causality::Output | Causality::CalculatedParameter, _, _) => false,
            (_, Variability::Constant, _) => false,
            (Causality::Input, _, _) => true,
            (Causality::Parameter, _, SetPhase::Instantiated | SetPhase::Initialization) => true,
            (Causality::Parameter, Variability::Tunable, SetPhase::Stepping) => true,
            _ => false,
        }
    }
}

/// The phases in which fmi2Set* may be called.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SetPhase {
    Instantiated,
    Initialization,
    Stepping,
}

/// The capability flags of the `<CoSimulation>` element.
#[derive(Clone, Copy, Debug)]
pub struct Capabilities {
    pub can_handle_variable_communication_step_size: bool,
    pub can_interpolate_inputs: bool,
    pub max_output_derivative_order: u32,
    pub can_get_and_set_fmu_state: bool,
    pub can_serialize_fmu_state: bool,
}

/// Everything modelDescription.xml says about one FMU.
#[derive(Debug)]
pub struct ModelDescription {
    pub model_name: &'static str,
    pub model_identifier: &'static str,
    pub description: &'static str,
    pub version: &'static str,
    pub author: &'static str,
    pub license: &'static str,
    pub capabilities: Capabilities,
    /// (name, description) of the log categories the FMU understands.
    pub log_categories: &'static [(&'static str, &'static str)],
    /// (start time, stop time, step size) of the DefaultExperiment, if any.
    pub default_experiment: Option<(f64, f64, f64)>,
    pub variables: &'static [Var],
    /// Built on first use: (value reference, type) -> variable in O(1), for the hot get/set path.
    pub index: VarIndex,
}

/// Position of each (value reference, type) in the table; `VarIndex::new()` in a `static` description.
#[derive(Debug)]
pub struct VarIndex(std::sync::OnceLock<Vec<[u16; 4]>>);

impl VarIndex {
    pub const fn new() -> VarIndex {
        VarIndex(std::sync::OnceLock::new())
    }
}

impl Default for VarIndex {
    fn default() -> Self {
        VarIndex::new()
    }
}

fn type_slot(ty: VarType) -> usize {
    match ty {
        VarType::Real => 0,
        VarType::Integer => 1,
        VarType::Boolean => 2,
        VarType::String => 3,
    }
}

impl ModelDescription {
    /// The variable of `(vr, ty)`: every get and set looks each value reference up here, so it stays inlinable.
    #[inline]
    pub fn variable(&self, vr: u32, ty: VarType) -> Option<&'static Var> {
        let table = self.index.0.get_or_init(|| {
            let n = self
                .variables
                .iter()
                .map(|v| v.vr as usize + 1)
                .max()
                .unwrap_or(0);
            let mut t = vec![[0u16; 4]; n];
            for (i, v) in self.variables.iter().enumerate() {
                t[v.vr as usize][type_slot(v.ty)] = i as u16 + 1;
            }
            t
        });
        let i = *table.get(vr as usize)?.get(type_slot(ty))?;
        (i > 0).then(|| &self.variables[i as usize - 1])
    }
    pub fn by_name(&self, name: &str) -> Option<&'static Var> {
        self.variables.iter().find(|v| v.name == name)
    }
    /// The GUID: a hash of the generated modelDescription.xml (without the GUID itself), so any change to the
    /// table gives a new GUID and a stale binary cannot be paired with a new description.
    pub fn guid(&self) -> String {
        hash_token(&crate::xml::model_description_xml(self, "{GUID}"))
    }
    pub fn xml(&self) -> String {
        crate::xml::model_description_xml(self, &self.guid())
    }

    /// Checks the table for what the FMI 2.0 standard forbids: duplicate names or value references of one type,
    /// start values where initial = calculated, missing start values, unknown units, min > max.
    pub fn validate(&self) -> Result<(), String> {
        for (i, v) in self.variables.iter().enumerate() {
            if v.vr == u32::MAX {
                return Err(format!("variable {}: no value reference", v.name));
            }
            for w in &self.variables[..i] {
                if w.name == v.name {
                    return Err(format!("variable name {} appears twice", v.name));
                }
                if w.vr == v.vr && w.ty == v.ty {
                    return Err(format!(
                        "{} and {} share value reference {}",
                        w.name, v.name, v.vr
                    ));
                }
            }
            let has_start = !matches!(v.start, Start::None);
            let needs_start = matches!(v.causality, Causality::Parameter | Causality::Input);
            if needs_start != has_start {
                return Err(format!(
                    "variable {}: a {} {} a start value",
                    v.name,
                    v.causality.xml_name(),
                    if needs_start {
                        "needs"
                    } else {
                        "must not have"
                    }
                ));
            }
            let start_ty_ok = matches!(
                (v.start, v.ty),
                (Start::None, _)
                    | (Start::Real(_), VarType::Real)
                    | (Start::Integer(_), VarType::Integer)
                    | (Start::Boolean(_), VarType::Boolean)
                    | (Start::String(_), VarType::String)
            );
            if !start_ty_ok {
                return Err(format!(
                    "variable {}: start value of the wrong type",
                    v.name
                ));
            }
            if v.ty != VarType::Real && v.variability == Variability::Continuous {
                return Err(format!(
                    "variable {}: only Real variables can be continuous",
                    v.name
                ));
            }
            if let Some(u) = v.unit {
                if crate::units::lookup(u).is_none() {
                    return Err(format!(
                        "variable {}: unit {u} is not in the unit table",
                        v.name
                    ));
                }
            }
            if let (Some(lo), Some(hi)) = (v.min, v.max) {
                if lo > hi {
                    return Err(format!("variable {}: min {lo} > max {hi}", v.name));
                }
            }
            if let (Start::Real(s), true) = (v.start, v.ty == VarType::Real) {
                if v.min.is_some_and(|lo| s < lo) || v.max.is_some_and(|hi| s > hi) {
                    return Err(format!("variable {}: start {s} outside [min, max]", v.name));
                }
            }
        }
        Ok(())
    }
}

/// A GUID-shaped hash of a description's text.
pub(crate) fn hash_token(xml: &str) -> String {
    let (a, b) = (
        fnv1a64(xml.as_bytes(), 0xcbf2_9ce4_8422_2325),
        fnv1a64(xml.as_bytes(), 0x8422_2325_cbf2_9ce4),
    );
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        (a >> 32) as u32,
        (a >> 16) as u16,
        a as u16,
        (b >> 48) as u16,
        b & 0xffff_ffff_ffff
    )
}

fn fnv1a64(bytes: &[u8], seed: u64) -> u64 {
    let mut h = seed;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Declares a variable table and a module of value-reference constants from one list, e.g.
/// ```
/// use hevsim_fmi2::{variables, Var};
/// variables! {
///     pub mod vr;
///     pub static VARIABLES = {
///         SPEED_REF = 0 => Var::real("speed_ref").input().unit("m/s").start_real(0.0),
///         SPEED = 1 => Var::real("vehicle_speed").output().unit("m/s"),
///     }
/// }
/// assert_eq!(vr::SPEED, 1);
/// assert_eq!(VARIABLES[1].name, "vehicle_speed");
/// ```
#[macro_export]
macro_rules! variables {
    (
        $vis:vis mod $vrmod:ident;
        $svis:vis static $table:ident = { $( $konst:ident = $vr:literal => $def:expr ),* $(,)? }
    ) => {
        /// Value references, generated from the variable table next to them.
        $vis mod $vrmod { $( pub const $konst: u32 = $vr; )* }
        $svis static $table: &[$crate::Var] = &[ $( $crate::Var::with_vr($def, $vr) ),* ];
    };
}
