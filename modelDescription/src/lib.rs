//! The FMI 2.0 model description as data.
//!
//! The XML files beside this crate (`BogieTrack.xml`, `CccDetector.xml`) are the single
//! source of truth for every variable's name, value reference, type, causality,
//! variability, unit, start value and range. The FMU crates read them at build time
//! (feature `parse`, [`codegen`]) into `static` tables of the types below, so the binary
//! and the XML shipped next to it cannot drift apart.
//!
//! With feature `parse`, [`ModelDescription`] reads all of an FMI 2.0 model description
//! that the FMUs' build, the importer and the master use: the variables, type
//! definitions (Enumerations and their items), declared types, units, the default
//! experiment, the Co-Simulation interface; the generated interface exports the
//! default experiment as `DEFAULT_START`, `DEFAULT_STOP`, `DEFAULT_STEP` (and
//! `DEFAULT_TOLERANCE` where the XML gives one).
//!
//! No FMI API here (no C types, no instance life cycle): the model cores use this crate
//! for their generated interface, the plumbing and the importer for the schema.

use std::borrow::Cow;

#[cfg(feature = "parse")]
mod fmi3;
#[cfg(feature = "parse")]
mod parse;
mod store;
mod text;
#[cfg(feature = "parse")]
pub use fmi3::{fmi3_model_description, FMI3_TOOL};
#[cfg(feature = "parse")]
pub use parse::{
    codegen, codegen_model_info, fmi_version, generate_into_out_dir, DefaultExperiment, ModelDescription, ParseError,
    SimpleType,
};
pub use store::Store;
pub use text::parse_value;

pub type Str = Cow<'static, str>;

/// The C API type of a variable: which of fmi2Get/SetReal, Integer, Boolean, String
/// reads and writes it (an Enumeration is an Integer there).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
    String,
}

/// The type element of a variable in the XML (FMI 2.0 section 2.2.7): the four base
/// types and Enumeration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kind {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

impl Kind {
    /// The element name, as in the XML.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Real => "Real",
            Kind::Integer => "Integer",
            Kind::Boolean => "Boolean",
            Kind::String => "String",
            Kind::Enumeration => "Enumeration",
        }
    }

    /// The C API type of a variable of this kind.
    pub fn var_type(self) -> VarType {
        match self {
            Kind::Real => VarType::Real,
            Kind::Integer | Kind::Enumeration => VarType::Integer,
            Kind::Boolean => VarType::Boolean,
            Kind::String => VarType::String,
        }
    }
}

/// One `<Item>` of an Enumeration type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Item {
    pub name: String,
    pub value: i32,
    pub description: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

/// A start value as written in the XML.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(Str),
}

/// A value of a variable, at run time.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

impl Value {
    #[inline]
    pub fn ty(&self) -> VarType {
        match self {
            Value::Real(_) => VarType::Real,
            Value::Integer(_) => VarType::Integer,
            Value::Boolean(_) => VarType::Boolean,
            Value::String(_) => VarType::String,
        }
    }

    /// The number of a Real, Integer or Boolean (0/1); NaN for a String.
    pub fn as_f64(&self) -> f64 {
        match self {
            Value::Real(x) => *x,
            Value::Integer(i) => *i as f64,
            Value::Boolean(b) => *b as u8 as f64,
            Value::String(_) => f64::NAN,
        }
    }
}

impl Causality {
    /// The attribute value, as in the XML.
    pub fn name(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
            Causality::Independent => "independent",
        }
    }
}

impl Variability {
    /// The attribute value, as in the XML.
    pub fn name(self) -> &'static str {
        match self {
            Variability::Constant => "constant",
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

impl Initial {
    /// The attribute value, as in the XML.
    pub fn name(self) -> &'static str {
        match self {
            Initial::Exact => "exact",
            Initial::Approx => "approx",
            Initial::Calculated => "calculated",
        }
    }
}

/// One `<ScalarVariable>`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarVariable {
    pub name: Str,
    pub value_reference: u32,
    pub description: Str,
    pub ty: VarType,
    /// The type element is `<Enumeration>`: `ty` is then [`VarType::Integer`], and the
    /// values are the items of its declared type.
    pub enumeration: bool,
    /// `declaredType`: the name of its type in `TypeDefinitions`.
    pub declared_type: Option<Str>,
    pub causality: Causality,
    pub variability: Variability,
    /// The effective `initial` (the XML attribute or the standard's default for the
    /// causality/variability pair); `None` for inputs and the independent variable.
    pub initial: Option<Initial>,
    pub start: Option<Start>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub unit: Option<Str>,
}

impl ScalarVariable {
    pub fn start_real(&self) -> f64 {
        match self.start {
            Some(Start::Real(v)) => v,
            Some(Start::Integer(v)) => v as f64,
            _ => 0.0,
        }
    }

    /// The type element in the XML.
    pub fn kind(&self) -> Kind {
        match self.ty {
            VarType::Integer if self.enumeration => Kind::Enumeration,
            VarType::Real => Kind::Real,
            VarType::Integer => Kind::Integer,
            VarType::Boolean => Kind::Boolean,
            VarType::String => Kind::String,
        }
    }

    /// Human-readable causality, for messages.
    pub fn causality_name(&self) -> &'static str {
        self.causality.name()
    }
}

/// A Float64 array of the FMI 3.0 edition (FMI 2.0 has no arrays): declared in the
/// XML's `<VendorAnnotations><Tool name="fmi3-edition"><Arrays>`.
#[derive(Debug, Clone, PartialEq)]
pub struct ArrayVariable {
    pub name: Str,
    pub value_reference: u32,
    /// Its one dimension's fixed size.
    pub len: usize,
}

/// What an FMU binary knows about itself: generated from the XML at build time.
#[derive(Debug)]
pub struct ModelInfo {
    pub model_name: &'static str,
    pub model_identifier: &'static str,
    pub guid: &'static str,
    pub log_categories: &'static [&'static str],
    pub variables: &'static [ScalarVariable],
    /// The FMI 3.0 edition's array outputs.
    pub arrays: &'static [ArrayVariable],
}

impl ModelInfo {
    /// Position of a variable in `variables` by value reference.
    #[inline]
    pub fn index_of(&self, vr: u32) -> Option<usize> {
        // Value references are dense and ordered in our XML files (checked by the
        // parser), so this is an index, with a fallback scan for safety.
        match self.variables.get(vr as usize) {
            Some(v) if v.value_reference == vr => Some(vr as usize),
            _ => self.variables.iter().position(|v| v.value_reference == vr),
        }
    }

    pub fn by_name(&self, name: &str) -> Option<&ScalarVariable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// The FMI 3.0 array with value reference `vr`.
    pub fn array(&self, vr: u32) -> Option<&ArrayVariable> {
        self.arrays.iter().find(|a| a.value_reference == vr)
    }
}

/// The standard's default for `initial` (FMI 2.0, section 2.2.7, table of
/// causality × variability).
pub fn default_initial(c: Causality, v: Variability) -> Option<Initial> {
    use Causality as C;
    use Variability as V;
    match (c, v) {
        (C::Parameter, _) => Some(Initial::Exact),
        (C::CalculatedParameter, _) => Some(Initial::Calculated),
        (C::Input, _) | (C::Independent, _) => None,
        (C::Output, V::Constant) | (C::Local, V::Constant) => Some(Initial::Exact),
        (C::Output, _) | (C::Local, _) => Some(Initial::Calculated),
    }
}

/// The value reference of FMI 3.0's independent variable `time` in the FMI 3.0 edition
/// of a model whose FMI 2.0 variables are `variables`: the one after the last.
pub fn time_value_reference(variables: &[ScalarVariable]) -> u32 {
    variables.iter().map(|v| v.value_reference + 1).max().unwrap_or(0)
}

/// The FMI 3.0 function that does what the FMI 2.0 function `fmi2` does, for messages
/// of both the export (an FMI 3.0 instance's) and the import side (`fmi2SetupExperiment`
/// and `fmi2EnterInitializationMode` are one call there, `fmi3EnterInitializationMode`);
/// a name without an FMI 3.0 counterpart as it is.
pub fn fmi3_function(fmi2: &str) -> &str {
    match fmi2 {
        "fmi2SetupExperiment" | "fmi2EnterInitializationMode" => "fmi3EnterInitializationMode",
        "fmi2ExitInitializationMode" => "fmi3ExitInitializationMode",
        "fmi2Terminate" => "fmi3Terminate",
        "fmi2Reset" => "fmi3Reset",
        "fmi2DoStep" => "fmi3DoStep",
        "fmi2GetFMUstate" => "fmi3GetFMUState",
        "fmi2SetFMUstate" => "fmi3SetFMUState",
        "fmi2FreeFMUstate" => "fmi3FreeFMUState",
        "fmi2SerializedFMUstateSize" => "fmi3SerializedFMUStateSize",
        "fmi2SerializeFMUstate" => "fmi3SerializeFMUState",
        "fmi2DeSerializeFMUstate" => "fmi3DeserializeFMUState",
        "fmi2SetDebugLogging" => "fmi3SetDebugLogging",
        "fmi2SetReal" => "fmi3SetFloat64",
        "fmi2GetReal" => "fmi3GetFloat64",
        "fmi2SetInteger" => "fmi3SetInt32",
        "fmi2GetInteger" => "fmi3GetInt32",
        "fmi2SetBoolean" => "fmi3SetBoolean",
        "fmi2GetBoolean" => "fmi3GetBoolean",
        "fmi2SetString" => "fmi3SetString",
        "fmi2GetString" => "fmi3GetString",
        // Model Exchange.
        "fmi2SetTime" => "fmi3SetTime",
        "fmi2SetContinuousStates" => "fmi3SetContinuousStates",
        "fmi2GetContinuousStates" => "fmi3GetContinuousStates",
        "fmi2GetDerivatives" => "fmi3GetContinuousStateDerivatives",
        "fmi2GetNominalsOfContinuousStates" => "fmi3GetNominalsOfContinuousStates",
        "fmi2GetEventIndicators" => "fmi3GetEventIndicators",
        "fmi2EnterEventMode" => "fmi3EnterEventMode",
        "fmi2NewDiscreteStates" => "fmi3UpdateDiscreteStates",
        "fmi2EnterContinuousTimeMode" => "fmi3EnterContinuousTimeMode",
        "fmi2CompletedIntegratorStep" => "fmi3CompletedIntegratorStep",
        "fmi2GetDirectionalDerivative" => "fmi3GetDirectionalDerivative",
        other => other,
    }
}
