//! Reading `modelDescription.xml` (roxmltree) and turning it into Rust source.

use super::*;
use std::collections::{HashMap, HashSet};
use std::fmt::{self, Write};

#[derive(Debug)]
pub struct ParseError(pub String);

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for ParseError {}

fn err<T>(msg: impl Into<String>) -> Result<T, ParseError> {
    Err(ParseError(msg.into()))
}

/// One entry of `ModelStructure/Outputs` or `InitialUnknowns`.
#[derive(Debug, Clone, PartialEq)]
pub struct Unknown {
    /// 1-based index into ModelVariables.
    pub index: usize,
    /// `None`: attribute absent (depends on everything).
    pub dependencies: Option<Vec<usize>>,
}

/// `DefaultExperiment`: each attribute as given, `None` where it is absent.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DefaultExperiment {
    pub start_time: Option<f64>,
    pub stop_time: Option<f64>,
    pub tolerance: Option<f64>,
    /// Co-Simulation: the preferred communication step.
    pub step_size: Option<f64>,
}

/// One `TypeDefinitions/SimpleType`: the defaults its variables declare with
/// `declaredType`, and an Enumeration's items.
#[derive(Debug, Clone, PartialEq)]
pub struct SimpleType {
    pub name: String,
    pub description: String,
    pub kind: Kind,
    pub quantity: Option<String>,
    pub unit: Option<String>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// An Enumeration's items, in document order (empty for the other kinds).
    pub items: Vec<Item>,
}

/// A parsed FMI 2.0 model description: what this project's FMUs, its importer and its
/// master use of the standard's schema.
///
/// [`ModelDescription::parse`] reads what FMI 2.0 allows (numbers as `xs:double`, so
/// `INF` too; Enumerations; any declared type); [`ModelDescription::check`] adds the
/// rules this project's own model descriptions keep.
#[derive(Debug, Clone)]
pub struct ModelDescription {
    pub fmi_version: String,
    pub model_name: String,
    pub guid: String,
    pub description: String,
    /// `CoSimulation/@modelIdentifier`; `None` if the FMU has no Co-Simulation interface.
    pub cs_model_identifier: Option<String>,
    pub me_model_identifier: Option<String>,
    pub can_get_and_set_fmu_state: bool,
    pub can_serialize_fmu_state: bool,
    pub log_categories: Vec<String>,
    pub default_experiment: DefaultExperiment,
    /// The names of `UnitDefinitions/Unit`.
    pub units: Vec<String>,
    pub type_definitions: Vec<SimpleType>,
    pub variables: Vec<ScalarVariable>,
    pub outputs: Vec<Unknown>,
    /// `ModelStructure/Derivatives`: the state derivatives, in the order of the
    /// continuous-state vector of Model Exchange.
    pub derivatives: Vec<Unknown>,
    pub initial_unknowns: Vec<Unknown>,
    /// Per variable (in `variables`' order): the `derivative` attribute of its Real,
    /// the 1-based index of the state it is the derivative of.
    pub derivative_of: Vec<Option<usize>>,
    /// `ModelExchange/@providesDirectionalDerivative`.
    pub me_provides_directional_derivative: bool,
    /// Per variable: the `nominal` attribute of its Real.
    pub nominal_of: Vec<Option<f64>>,
}

fn parse_enum<T: Copy>(v: &str, attr: &str, table: &[(&str, T)]) -> Result<T, String> {
    table
        .iter()
        .find(|(n, _)| *n == v)
        .map(|(_, t)| *t)
        .ok_or_else(|| format!("{attr}=\"{v}\" is not an FMI 2.0 {attr}"))
}

/// An `xs:double` attribute (`INF`, `-INF` and `NaN` included: [`ModelDescription::check`]
/// is where this project's files must be finite).
fn parse_f64(s: &str, what: &str) -> Result<f64, ParseError> {
    s.trim().parse().map_err(|_| ParseError(format!("{what}: \"{s}\" is not a number")))
}

fn parse_indices(s: &str, what: &str) -> Result<Vec<usize>, ParseError> {
    s.split_whitespace()
        .map(|t| t.parse::<usize>().map_err(|_| ParseError(format!("{what}: \"{t}\" is not an index"))))
        .collect()
}

/// The root element `<fmiModelDescription>` of a model description.
fn root<'a, 'i>(doc: &'a roxmltree::Document<'i>) -> Result<roxmltree::Node<'a, 'i>, ParseError> {
    let root = doc.root_element();
    if root.tag_name().name() != "fmiModelDescription" {
        return err(format!(
            "modelDescription.xml has the root element <{}>, not <fmiModelDescription>",
            root.tag_name().name()
        ));
    }
    Ok(root)
}

pub(crate) fn document(xml: &str) -> Result<roxmltree::Document<'_>, ParseError> {
    roxmltree::Document::parse(xml)
        .map_err(|e| ParseError(format!("malformed modelDescription.xml: not well-formed XML: {e}")))
}

/// The FMI version a model description declares, read before anything else, so that a
/// reader of FMI 2.0 can name an FMU of another version as such (their schemas differ).
pub fn fmi_version(xml: &str) -> Result<String, ParseError> {
    let doc = document(xml)?;
    let root = root(&doc)?;
    root.attribute("fmiVersion")
        .map(str::to_owned)
        .ok_or_else(|| ParseError("modelDescription.xml has no fmiVersion attribute".into()))
}

impl ModelDescription {
    pub fn parse(xml: &str) -> Result<Self, ParseError> {
        let doc = document(xml)?;
        let root = root(&doc)?;
        let attr = |n: roxmltree::Node, a: &str| n.attribute(a).map(str::to_owned);
        let fmi_version = attr(root, "fmiVersion")
            .ok_or_else(|| ParseError("modelDescription.xml has no fmiVersion attribute".into()))?;
        let model_name = attr(root, "modelName").ok_or_else(|| ParseError("modelName missing".into()))?;
        let guid = attr(root, "guid").ok_or_else(|| ParseError("guid missing".into()))?;
        let description = attr(root, "description").unwrap_or_default();

        let child = |name: &str| root.children().find(|c| c.is_element() && c.tag_name().name() == name);
        let cs = child("CoSimulation");
        let me = child("ModelExchange");
        let flag =
            |n: Option<roxmltree::Node>, a: &str| n.and_then(|n| n.attribute(a)).map(|v| v == "true").unwrap_or(false);

        let log_categories = child("LogCategories")
            .map(|lc| {
                lc.children()
                    .filter(|c| c.has_tag_name("Category"))
                    .filter_map(|c| c.attribute("name").map(str::to_owned))
                    .collect()
            })
            .unwrap_or_default();

        let de = child("DefaultExperiment");
        let de_attr = |a: &str| -> Result<Option<f64>, ParseError> {
            de.and_then(|d| d.attribute(a)).map(|s| parse_f64(s, &format!("DefaultExperiment {a}"))).transpose()
        };
        let default_experiment = DefaultExperiment {
            start_time: de_attr("startTime")?,
            stop_time: de_attr("stopTime")?,
            tolerance: de_attr("tolerance")?,
            step_size: de_attr("stepSize")?,
        };

        let units = child("UnitDefinitions")
            .map(|u| {
                u.children()
                    .filter(|c| c.has_tag_name("Unit"))
                    .filter_map(|c| c.attribute("name").map(str::to_owned))
                    .collect()
            })
            .unwrap_or_default();

        let mut type_definitions = Vec::new();
        for st in child("TypeDefinitions").iter().flat_map(|t| t.children()).filter(|c| c.has_tag_name("SimpleType")) {
            type_definitions.push(parse_simple_type(st)?);
        }

        let mut variables = Vec::new();
        let mut derivative_of = Vec::new();
        let mut nominal_of = Vec::new();
        let mv =
            child("ModelVariables").ok_or_else(|| ParseError("modelDescription.xml has no ModelVariables".into()))?;
        for sv in mv.children().filter(|c| c.has_tag_name("ScalarVariable")) {
            let v = parse_variable(sv, &type_definitions)?;
            let der = sv.children().find(|c| c.is_element()).and_then(|t| t.attribute("derivative"));
            let der = der
                .map(|d| parse_indices(d, &format!("variable '{}': derivative", v.name)))
                .transpose()?
                .and_then(|d| d.first().copied());
            derivative_of.push(der);
            let nominal = sv.children().find(|c| c.is_element()).and_then(|t| t.attribute("nominal"));
            nominal_of.push(nominal.map(|x| parse_f64(x, &format!("variable '{}': nominal", v.name))).transpose()?);
            variables.push(v);
        }

        let mut outputs = Vec::new();
        let mut derivatives = Vec::new();
        let mut initial_unknowns = Vec::new();
        if let Some(ms) = child("ModelStructure") {
            for (list, tag) in [
                (&mut outputs, "Outputs"),
                (&mut derivatives, "Derivatives"),
                (&mut initial_unknowns, "InitialUnknowns"),
            ] {
                if let Some(node) = ms.children().find(|c| c.has_tag_name(tag)) {
                    for u in node.children().filter(|c| c.has_tag_name("Unknown")) {
                        let index =
                            u.attribute("index").ok_or_else(|| ParseError(format!("{tag}/Unknown without index")))?;
                        let index = parse_indices(index, tag)?.first().copied().unwrap_or(0);
                        let dependencies = u.attribute("dependencies").map(|d| parse_indices(d, tag)).transpose()?;
                        list.push(Unknown { index, dependencies });
                    }
                }
            }
        }

        Ok(ModelDescription {
            fmi_version,
            model_name,
            guid,
            description,
            cs_model_identifier: cs.and_then(|c| attr(c, "modelIdentifier")),
            me_model_identifier: me.and_then(|c| attr(c, "modelIdentifier")),
            can_get_and_set_fmu_state: flag(cs, "canGetAndSetFMUstate"),
            can_serialize_fmu_state: flag(cs, "canSerializeFMUstate"),
            log_categories,
            default_experiment,
            units,
            type_definitions,
            variables,
            outputs,
            derivatives,
            initial_unknowns,
            derivative_of,
            me_provides_directional_derivative: flag(me, "providesDirectionalDerivative"),
            nominal_of,
        })
    }

    /// The 1-based indices of the continuous states, in the order of
    /// `ModelStructure/Derivatives` (the state of each listed derivative; 0 where a
    /// listed variable is no derivative, which [`ModelDescription::check`] refuses).
    pub fn states(&self) -> Vec<usize> {
        self.derivatives
            .iter()
            .map(|u| self.derivative_of.get(u.index.wrapping_sub(1)).copied().flatten().unwrap_or(0))
            .collect()
    }

    /// The type definition a variable declares (`declaredType`), if it names one.
    pub fn declared_type(&self, v: &ScalarVariable) -> Option<&SimpleType> {
        let name = v.declared_type.as_deref()?;
        self.type_definitions.iter().find(|t| t.name == name)
    }

    /// Consistency checks beyond the XML schema: unique names and value references,
    /// defined units and types, finite numbers, only Reals continuous, start values in
    /// range, and a ModelStructure that lists exactly the outputs with dependencies on
    /// inputs only.
    pub fn check(&self) -> Result<(), ParseError> {
        let mut problems = Vec::new();
        if self.fmi_version != "2.0" {
            problems.push(format!("fmiVersion is \"{}\", expected \"2.0\"", self.fmi_version));
        }
        let de = &self.default_experiment;
        for (a, x) in [
            ("startTime", de.start_time),
            ("stopTime", de.stop_time),
            ("tolerance", de.tolerance),
            ("stepSize", de.step_size),
        ] {
            if x.is_some_and(|x| !x.is_finite()) {
                problems.push(format!("DefaultExperiment {a} is not finite"));
            }
        }
        let mut names = HashSet::new();
        let mut vrs = HashMap::new();
        for v in &self.variables {
            if v.ty != VarType::Real && v.variability == Variability::Continuous {
                problems.push(format!("variable '{}': only Real variables can be continuous", v.name));
            }
            let start = match v.start {
                Some(Start::Real(x)) => Some(x),
                _ => None,
            };
            for (a, x) in [("start", start), ("min", v.min), ("max", v.max)] {
                if x.is_some_and(|x| !x.is_finite()) {
                    problems.push(format!("variable '{}': {a} is not finite", v.name));
                }
            }
            if let Some(d) = &v.declared_type {
                match self.declared_type(v) {
                    None => problems.push(format!("variable '{}': type {d} is not in TypeDefinitions", v.name)),
                    Some(t) if t.kind != v.kind() => problems.push(format!(
                        "variable '{}' is {} but its declared type {d} is {}",
                        v.name,
                        a(v.kind()),
                        a(t.kind)
                    )),
                    Some(_) => {}
                }
            }
            if !names.insert(v.name.as_ref()) {
                problems.push(format!("variable name \"{}\" is not unique", v.name));
            }
            if let Some(other) = vrs.insert((v.value_reference, v.ty), v.name.as_ref()) {
                problems.push(format!(
                    "variables \"{other}\" and \"{}\" share value reference {} (aliases are not supported)",
                    v.name, v.value_reference
                ));
            }
            if let Some(u) = &v.unit {
                if !self.units.iter().any(|d| d == u) {
                    problems.push(format!("unit \"{u}\" of \"{}\" is not in UnitDefinitions", v.name));
                }
            }
            let needs_start =
                v.causality == Causality::Input || matches!(v.initial, Some(Initial::Exact | Initial::Approx));
            if needs_start && v.start.is_none() {
                problems.push(format!("\"{}\" needs a start value", v.name));
            }
            if v.initial == Some(Initial::Calculated) && v.start.is_some() {
                problems.push(format!("\"{}\" is calculated and must not have a start value", v.name));
            }
            if let Some(s) = &v.start {
                let x = match s {
                    Start::Real(x) => Some(*x),
                    Start::Integer(i) => Some(*i as f64),
                    _ => None,
                };
                if let Some(x) = x {
                    if v.min.is_some_and(|m| x < m) || v.max.is_some_and(|m| x > m) {
                        problems.push(format!("start value of \"{}\" is outside [min, max]", v.name));
                    }
                }
            }
        }
        let n = self.variables.len();
        let is = |i: usize, c: Causality| i >= 1 && i <= n && self.variables[i - 1].causality == c;
        let listed: HashSet<usize> = self.outputs.iter().map(|u| u.index).collect();
        for (i, v) in self.variables.iter().enumerate() {
            if v.causality == Causality::Output && !listed.contains(&(i + 1)) {
                problems.push(format!("output \"{}\" (index {}) missing from ModelStructure/Outputs", v.name, i + 1));
            }
        }
        let states: HashSet<usize> = self.states().into_iter().collect();
        let real = |i: usize| i >= 1 && i <= n && self.variables[i - 1].ty == VarType::Real;
        let of = |w: &Unknown| self.derivative_of.get(w.index.wrapping_sub(1)).copied().flatten();
        for (k, u) in self.derivatives.iter().enumerate() {
            let state = of(u);
            match state {
                None => problems.push(format!(
                    "ModelStructure/Derivatives entry {} (index {}) is not a variable with a derivative attribute",
                    k + 1,
                    u.index
                )),
                Some(s) if !real(s) || self.variables[s - 1].variability != Variability::Continuous => problems
                    .push(format!("the state (index {s}) of derivative index {} is not a continuous Real", u.index)),
                Some(_) => {}
            }
            if state.is_some_and(|s| self.derivatives.iter().filter(|w| of(w) == Some(s)).count() > 1) {
                problems.push(format!("the state of derivative index {} has more than one derivative", u.index));
            }
        }
        // Knowns (FMI 2.0, 2.2.8): the inputs and, with Model Exchange, the continuous states.
        let known = |d: usize| is(d, Causality::Input) || states.contains(&d);
        for u in &self.outputs {
            if !is(u.index, Causality::Output) {
                problems.push(format!("ModelStructure/Outputs index {} is not an output", u.index));
            }
            for d in u.dependencies.iter().flatten() {
                if !known(*d) {
                    problems.push(format!(
                        "output index {} depends on index {d}, which is not an input or a continuous state",
                        u.index
                    ));
                }
            }
        }
        for u in &self.derivatives {
            for d in u.dependencies.iter().flatten() {
                if !known(*d) {
                    problems.push(format!(
                        "derivative index {} depends on index {d}, which is not an input or a continuous state",
                        u.index
                    ));
                }
            }
        }
        for u in &self.initial_unknowns {
            let ok = u.index >= 1
                && u.index <= n
                && matches!(self.variables[u.index - 1].initial, Some(Initial::Approx | Initial::Calculated));
            if !ok {
                problems.push(format!("InitialUnknowns index {} is not a calculated/approx variable", u.index));
            }
        }
        if problems.is_empty() {
            Ok(())
        } else {
            err(problems.join("; "))
        }
    }
}

/// "a Real", "an Integer", for messages.
fn a(kind: Kind) -> String {
    let article = if matches!(kind, Kind::Integer | Kind::Enumeration) { "an" } else { "a" };
    format!("{article} {}", kind.name())
}

/// The element of a `SimpleType` or `ScalarVariable` naming its type.
fn kind_of(node: roxmltree::Node) -> Result<Kind, String> {
    Ok(match node.tag_name().name() {
        "Real" => Kind::Real,
        "Integer" => Kind::Integer,
        "Boolean" => Kind::Boolean,
        "String" => Kind::String,
        "Enumeration" => Kind::Enumeration,
        t => return Err(format!("has the type <{t}>, not an FMI 2.0 type")),
    })
}

fn parse_simple_type(st: roxmltree::Node) -> Result<SimpleType, ParseError> {
    let name = st.attribute("name").ok_or_else(|| ParseError("a SimpleType has no name".into()))?;
    let ty =
        st.children().find(|c| c.is_element()).ok_or_else(|| ParseError(format!("type {name} has no type element")))?;
    let kind = kind_of(ty).map_err(|why| ParseError(format!("type {name} {why}")))?;
    let text = |a: &str| ty.attribute(a).map(str::to_owned);
    let bound = |a: &str| ty.attribute(a).map(|s| parse_f64(s, &format!("type {name}: {a}"))).transpose();
    let mut items = Vec::new();
    if kind == Kind::Enumeration {
        for it in ty.children().filter(|c| c.has_tag_name("Item")) {
            let item = it.attribute("name").unwrap_or_default().to_string();
            let value = it
                .attribute("value")
                .and_then(|v| v.trim().parse().ok())
                .ok_or_else(|| ParseError(format!("type {name}: item {item} has no Integer value")))?;
            items.push(Item { name: item, value, description: it.attribute("description").unwrap_or("").to_owned() });
        }
    }
    Ok(SimpleType {
        name: name.to_owned(),
        description: st.attribute("description").unwrap_or("").to_owned(),
        kind,
        quantity: text("quantity"),
        unit: text("unit"),
        min: bound("min")?,
        max: bound("max")?,
        items,
    })
}

fn parse_variable(sv: roxmltree::Node, types: &[SimpleType]) -> Result<ScalarVariable, ParseError> {
    let name = sv.attribute("name").ok_or_else(|| ParseError("a ScalarVariable has no name".into()))?;
    let what = |a: &str| format!("variable '{name}': {a}");
    let vr: u32 = sv
        .attribute("valueReference")
        .ok_or_else(|| ParseError(format!("variable '{name}' has no valueReference")))?
        .trim()
        .parse()
        .map_err(|_| ParseError(what("valueReference is not an unsigned integer")))?;
    let causality = parse_enum(
        sv.attribute("causality").unwrap_or("local"),
        "causality",
        &[
            ("parameter", Causality::Parameter),
            ("calculatedParameter", Causality::CalculatedParameter),
            ("input", Causality::Input),
            ("output", Causality::Output),
            ("local", Causality::Local),
            ("independent", Causality::Independent),
        ],
    )
    .map_err(|why| ParseError(what(&why)))?;
    let variability = parse_enum(
        sv.attribute("variability").unwrap_or("continuous"),
        "variability",
        &[
            ("constant", Variability::Constant),
            ("fixed", Variability::Fixed),
            ("tunable", Variability::Tunable),
            ("discrete", Variability::Discrete),
            ("continuous", Variability::Continuous),
        ],
    )
    .map_err(|why| ParseError(what(&why)))?;
    let initial = match sv.attribute("initial") {
        Some(i) => Some(
            parse_enum(
                i,
                "initial",
                &[("exact", Initial::Exact), ("approx", Initial::Approx), ("calculated", Initial::Calculated)],
            )
            .map_err(|why| ParseError(what(&why)))?,
        ),
        None => default_initial(causality, variability),
    };
    let ty_node = sv
        .children()
        .find(|c| c.is_element())
        .ok_or_else(|| ParseError(format!("variable '{name}' has no type element")))?;
    let kind = kind_of(ty_node).map_err(|why| ParseError(format!("variable '{name}' {why}")))?;
    let declared_type = ty_node.attribute("declaredType");
    let items = match (kind, declared_type) {
        (Kind::Enumeration, Some(d)) => types.iter().find(|t| t.name == d).map(|t| &t.items[..]).unwrap_or_default(),
        _ => &[],
    };
    let start = match ty_node.attribute("start") {
        None => None,
        Some(s) => Some(match parse_value(name, kind, declared_type, items, s) {
            Ok(Value::Real(x)) => Start::Real(x),
            Ok(Value::Integer(i)) => Start::Integer(i),
            Ok(Value::Boolean(b)) => Start::Boolean(b),
            Ok(Value::String(t)) => Start::String(Cow::Owned(t)),
            Err(why) => return err(format!("the start value of {why}")),
        }),
    };
    let bound = |a: &str| ty_node.attribute(a).map(|s| parse_f64(s, &what(a))).transpose();
    Ok(ScalarVariable {
        name: Cow::Owned(name.to_owned()),
        value_reference: vr,
        description: Cow::Owned(sv.attribute("description").unwrap_or("").to_owned()),
        ty: kind.var_type(),
        enumeration: kind == Kind::Enumeration,
        declared_type: declared_type.map(|d| Cow::Owned(d.to_owned())),
        causality,
        variability,
        initial,
        start,
        min: bound("min")?,
        max: bound("max")?,
        unit: ty_node.attribute("unit").map(|u| Cow::Owned(u.to_owned())),
    })
}

/// The Rust identifier for a variable's value-reference constant: `track.seed` → `TRACK_SEED`.
pub fn const_name(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() { c.to_ascii_uppercase() } else { '_' }).collect()
}

/// Rust source with `pub static MODEL: ModelInfo` and `pub mod vr { … }` for an FMU
/// crate's build script. The model description must pass [`ModelDescription::check`],
/// and value references must be 0, 1, 2, … in document order (so a value reference is
/// its variable's index at run time).
pub fn codegen(xml: &str) -> Result<String, ParseError> {
    let md = ModelDescription::parse(xml)?;
    md.check()?;
    for (i, v) in md.variables.iter().enumerate() {
        if v.value_reference as usize != i {
            return err(format!(
                "variable \"{}\" has value reference {}, expected {i} (value references are dense, in document order)",
                v.name, v.value_reference
            ));
        }
    }
    let mi = md.cs_model_identifier.clone().ok_or_else(|| ParseError("no CoSimulation element".into()))?;
    let arrays = crate::fmi3::arrays(xml)?;
    let mut s = model_info(&md, &mi, &arrays);
    if !arrays.is_empty() {
        let _ = writeln!(s, "/// The FMI 3.0 edition's arrays: value reference and length of each.");
        let _ = writeln!(s, "#[allow(dead_code)]");
        let _ = writeln!(s, "pub mod array {{");
        for a in &arrays {
            let _ = writeln!(s, "    pub const {}: u32 = {};", const_name(&a.name), a.value_reference);
            let _ = writeln!(s, "    pub const {}_LEN: usize = {};", const_name(&a.name), a.len);
        }
        let _ = writeln!(s, "}}");
    }
    let _ = writeln!(s, "/// Value references, one constant per variable (`track.seed` → `TRACK_SEED`).");
    let _ = writeln!(s, "#[allow(dead_code)]");
    let _ = writeln!(s, "pub mod vr {{");
    for v in &md.variables {
        let _ = writeln!(s, "    /// `{}`: {}", v.name, v.description);
        let _ = writeln!(s, "    pub const {}: u32 = {};", const_name(&v.name), v.value_reference);
    }
    let _ = writeln!(s, "}}");
    let _ = writeln!(s, "/// Start values from the model description, one typed constant per variable that has one");
    let _ = writeln!(s, "/// (the defaults of the model code: the XML is their one source).");
    let _ = writeln!(s, "#[allow(dead_code)]");
    let _ = writeln!(s, "pub mod start {{");
    for v in &md.variables {
        let (ty, value) = match &v.start {
            None => continue,
            Some(Start::Real(x)) => ("f64", format!("{x:?}")),
            Some(Start::Integer(i)) => ("i32", i.to_string()),
            Some(Start::Boolean(b)) => ("bool", b.to_string()),
            Some(Start::String(t)) => ("&str", format!("{t:?}")),
        };
        let _ = writeln!(s, "    /// `{}`", v.name);
        let _ = writeln!(s, "    pub const {}: {ty} = {value};", const_name(&v.name));
    }
    let _ = writeln!(s, "}}");
    default_experiment(&mut s, &md.default_experiment);
    continuous_states(&mut s, &md);
    interface(&mut s, &md);
    Ok(s)
}

/// `DEFAULT_START`, `DEFAULT_STOP`, `DEFAULT_TOLERANCE` and `DEFAULT_STEP`: one `f64`
/// constant per attribute the `DefaultExperiment` element has (none for an absent one).
fn default_experiment(s: &mut String, de: &DefaultExperiment) {
    let attrs = [
        ("DEFAULT_START", "startTime", "the start time [s]", de.start_time),
        ("DEFAULT_STOP", "stopTime", "the stop time [s]", de.stop_time),
        ("DEFAULT_TOLERANCE", "tolerance", "the relative tolerance", de.tolerance),
        ("DEFAULT_STEP", "stepSize", "the communication step [s]", de.step_size),
    ];
    for (name, attr, what, x) in attrs {
        if let Some(x) = x {
            let _ =
                writeln!(s, "/// `DefaultExperiment/@{attr}`: {what} of the model description's default experiment.");
            let _ = writeln!(s, "#[allow(dead_code)]");
            let _ = writeln!(s, "pub const {name}: f64 = {x:?};");
        }
    }
}

/// `pub mod continuous { STATES, DERIVATIVES }`: the value references of the continuous
/// states of Model Exchange and of their derivatives, in the order of
/// `ModelStructure/Derivatives` (nothing for a model description without them).
fn continuous_states(s: &mut String, md: &ModelDescription) {
    if md.derivatives.is_empty() {
        return;
    }
    let vr = |i: usize| md.variables[i - 1].value_reference.to_string();
    let states: Vec<String> = md.states().into_iter().map(vr).collect();
    let ders: Vec<String> = md.derivatives.iter().map(|u| vr(u.index)).collect();
    let n = states.len();
    let nominals: Vec<String> =
        md.states().into_iter().map(|i| format!("{:?}", md.nominal_of[i - 1].unwrap_or(1.0))).collect();
    let _ =
        writeln!(s, "/// Model Exchange: the continuous states and their derivatives (`der(...)`), value references");
    let _ = writeln!(s, "/// in the order of `ModelStructure/Derivatives`, the order of the state vector.");
    let _ = writeln!(s, "#[allow(dead_code)]");
    let _ = writeln!(s, "pub mod continuous {{");
    let _ = writeln!(s, "    pub const STATES: [u32; {n}] = [{}];", states.join(", "));
    let _ = writeln!(s, "    pub const DERIVATIVES: [u32; {n}] = [{}];", ders.join(", "));
    let _ = writeln!(s, "    /// The states' `nominal` attributes (1 where there is none).");
    let _ = writeln!(s, "    pub const NOMINALS: [f64; {n}] = [{}];", nominals.join(", "));
    let _ = writeln!(
        s,
        "    /// `ModelExchange/@providesDirectionalDerivative`.\n    pub const PROVIDES_DIRECTIONAL_DERIVATIVE: bool = {};",
        md.me_provides_directional_derivative
    );
    let _ = writeln!(s, "}}");
}

/// The body of a build script: reads the model description at `xml` (relative to the
/// crate's manifest folder), tells cargo to rerun when it changes, and writes
/// `generate(xml)` to `$OUT_DIR/{out_file}`. Panics (failing the build) naming the file
/// and the problem.
pub fn generate_into_out_dir(xml: &str, out_file: &str, generate: fn(&str) -> Result<String, ParseError>) {
    let dir = std::path::PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("CARGO_MANIFEST_DIR"));
    let xml_path = dir.join(xml);
    println!("cargo:rerun-if-changed={}", xml_path.display());
    let text = std::fs::read_to_string(&xml_path).unwrap_or_else(|e| panic!("reading {}: {e}", xml_path.display()));
    let code = generate(&text).unwrap_or_else(|e| panic!("{}: {e}", xml_path.display()));
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR")).join(out_file);
    std::fs::write(&out, code).unwrap_or_else(|e| panic!("writing {}: {e}", out.display()));
}

/// Rust source with `pub static MODEL: ModelInfo` (and its variables table) only: for an
/// FMU adapter crate, so that the plumbing monomorphised there reads a static of its own
/// crate (the optimiser folds its constant parts; across crates it cannot).
pub fn codegen_model_info(xml: &str) -> Result<String, ParseError> {
    let md = ModelDescription::parse(xml)?;
    md.check()?;
    let mi = md.cs_model_identifier.clone().ok_or_else(|| ParseError("no CoSimulation element".into()))?;
    Ok(model_info(&md, &mi, &crate::fmi3::arrays(xml)?))
}

fn model_info(md: &ModelDescription, mi: &str, fmi3_arrays: &[crate::fmi3::Array]) -> String {
    let lit = |s: &str| format!("{s:?}");
    let cow = |s: &str| format!("::std::borrow::Cow::Borrowed({s:?})");
    let opt_f = |v: Option<f64>| match v {
        Some(x) => format!("Some({x:?}_f64)"),
        None => "None".into(),
    };
    let mut s = String::new();
    let _ = writeln!(s, "// Generated by model-description from the model description XML. Do not edit.");
    let _ = writeln!(s, "use ::model_description::*;");
    let _ = writeln!(s, "pub static MODEL: ModelInfo = ModelInfo {{");
    let _ = writeln!(s, "    model_name: {},", lit(&md.model_name));
    let _ = writeln!(s, "    model_identifier: {},", lit(mi));
    let _ = writeln!(s, "    guid: {},", lit(&md.guid));
    let cats: Vec<String> = md.log_categories.iter().map(|c| lit(c)).collect();
    let _ = writeln!(s, "    log_categories: &[{}],", cats.join(", "));
    let _ = writeln!(s, "    variables: &VARIABLES,");
    let arrays: Vec<String> = fmi3_arrays
        .iter()
        .map(|a| {
            format!(
                "ArrayVariable {{ name: {}, value_reference: {}, len: {} }}",
                cow(&a.name),
                a.value_reference,
                a.len
            )
        })
        .collect();
    let _ = writeln!(s, "    arrays: &[{}],", arrays.join(", "));
    let _ = writeln!(s, "}};");
    let _ = writeln!(s, "static VARIABLES: [ScalarVariable; {}] = [", md.variables.len());
    for v in &md.variables {
        let start = match &v.start {
            None => "None".to_string(),
            Some(Start::Real(x)) => format!("Some(Start::Real({x:?}_f64))"),
            Some(Start::Integer(i)) => format!("Some(Start::Integer({i}))"),
            Some(Start::Boolean(b)) => format!("Some(Start::Boolean({b}))"),
            Some(Start::String(t)) => format!("Some(Start::String({}))", cow(t)),
        };
        let _ = writeln!(
            s,
            "    ScalarVariable {{ name: {}, value_reference: {}, description: {}, ty: VarType::{:?}, enumeration: {}, declared_type: {}, causality: Causality::{:?}, variability: Variability::{:?}, initial: {}, start: {}, min: {}, max: {}, unit: {} }},",
            cow(&v.name),
            v.value_reference,
            cow(&v.description),
            v.ty,
            v.enumeration,
            match &v.declared_type {
                Some(d) => format!("Some({})", cow(d)),
                None => "None".into(),
            },
            v.causality,
            v.variability,
            match v.initial {
                Some(i) => format!("Some(Initial::{i:?})"),
                None => "None".into(),
            },
            start,
            opt_f(v.min),
            opt_f(v.max),
            match &v.unit {
                Some(u) => format!("Some({})", cow(u)),
                None => "None".into(),
            },
        );
    }
    let _ = writeln!(s, "];");
    s
}

/// The field name of a variable in the generated structs: its name with every character
/// that cannot be in a Rust identifier as `_` (`track.seed` → `track_seed`, `J_b` stays:
/// the code reads like the paper's symbols).
pub fn field_name(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '_' }).collect()
}

/// `Params` (causality parameter), `Inputs` and `Outputs`: one field per variable, with
/// `Params::DEFAULT` and `Inputs::DEFAULT` built from the start values, `from_store` and
/// `write` between them and a [`crate::Store`].
fn interface(s: &mut String, md: &ModelDescription) {
    let groups = [
        ("Params", Causality::Parameter, "The parameters (causality `parameter`), at their start values in `DEFAULT`."),
        ("Inputs", Causality::Input, "The inputs, at their start values in `DEFAULT`."),
        ("Outputs", Causality::Output, "The outputs."),
    ];
    for (name, causality, doc) in groups {
        let vars: Vec<&ScalarVariable> = md.variables.iter().filter(|v| v.causality == causality).collect();
        let rust_ty = |v: &ScalarVariable| match v.ty {
            VarType::Real => "f64",
            VarType::Integer => "i32",
            VarType::Boolean => "bool",
            VarType::String => "::std::borrow::Cow<'static, str>",
        };
        let _ = writeln!(s, "/// {doc}");
        let _ = writeln!(s, "#[allow(non_snake_case, dead_code)]");
        let _ = writeln!(s, "#[derive(Debug, Clone, PartialEq)]");
        let _ = writeln!(s, "pub struct {name} {{");
        for v in &vars {
            let unit = v.unit.as_deref().map(|u| format!(" [{u}]")).unwrap_or_default();
            let _ = writeln!(s, "    /// `{}`: {}{unit}", v.name, v.description);
            let _ = writeln!(s, "    pub {}: {},", field_name(&v.name), rust_ty(v));
        }
        let _ = writeln!(s, "}}");
        // (A model without parameters, say, gets empty structs: nothing to read or match.)
        let _ = writeln!(s, "#[allow(dead_code, unused_variables, unreachable_code, clippy::match_single_binding)]");
        let _ = writeln!(s, "impl {name} {{");
        if causality != Causality::Output {
            let _ = writeln!(s, "    /// Every field at its start value in the model description.");
            let _ = writeln!(s, "    pub const DEFAULT: {name} = {name} {{");
            for v in &vars {
                let value = match (&v.start, v.ty) {
                    (Some(Start::Real(x)), _) => format!("{x:?}"),
                    (Some(Start::Integer(i)), _) => i.to_string(),
                    (Some(Start::Boolean(b)), _) => b.to_string(),
                    (Some(Start::String(t)), _) => format!("::std::borrow::Cow::Borrowed({t:?})"),
                    (None, VarType::Real) => "0.0".into(),
                    (None, VarType::Integer) => "0".into(),
                    (None, VarType::Boolean) => "false".into(),
                    (None, VarType::String) => "::std::borrow::Cow::Borrowed(\"\")".into(),
                };
                let _ = writeln!(s, "        {}: {value},", field_name(&v.name));
            }
            let _ = writeln!(s, "    }};");
        }
        let get = |v: &ScalarVariable| match v.ty {
            VarType::Real => format!("store.real(vr::{})", const_name(&v.name)),
            VarType::Integer => format!("store.integer(vr::{})", const_name(&v.name)),
            VarType::Boolean => format!("store.boolean(vr::{})", const_name(&v.name)),
            VarType::String => {
                format!("::std::borrow::Cow::Owned(store.string(vr::{}).to_string())", const_name(&v.name))
            }
        };
        let _ = writeln!(s, "    /// The values in `store`.");
        let _ = writeln!(s, "    #[inline]");
        let _ = writeln!(s, "    pub fn from_store(store: &Store) -> {name} {{");
        let _ = writeln!(s, "        {name} {{");
        for v in &vars {
            let _ = writeln!(s, "            {}: {},", field_name(&v.name), get(v));
        }
        let _ = writeln!(s, "        }}");
        let _ = writeln!(s, "    }}");
        let _ = writeln!(s, "    /// Writes every field into `store`.");
        let _ = writeln!(s, "    #[inline]");
        let _ = writeln!(s, "    pub fn write(&self, store: &mut Store) {{");
        for v in &vars {
            let (c, f) = (const_name(&v.name), field_name(&v.name));
            let _ = match v.ty {
                VarType::Real => writeln!(s, "        store.set_real(vr::{c}, self.{f});"),
                VarType::Integer => writeln!(s, "        store.set_integer(vr::{c}, self.{f});"),
                VarType::Boolean => writeln!(s, "        store.set_boolean(vr::{c}, self.{f});"),
                VarType::String => writeln!(s, "        store.set_string(vr::{c}, &self.{f});"),
            };
        }
        let _ = writeln!(s, "    }}");
        if causality != Causality::Output {
            let _ = writeln!(
                s,
                "    /// Sets the field of value reference `vr` from a number (an Integer truncated, a Boolean"
            );
            let _ = writeln!(s, "    /// true unless 0); false if `vr` is none of this struct's numeric fields.");
            let _ = writeln!(s, "    pub fn set_number(&mut self, vr: u32, x: f64) -> bool {{");
            let _ = writeln!(s, "        match vr {{");
            for v in &vars {
                let (c, f) = (const_name(&v.name), field_name(&v.name));
                let _ = match v.ty {
                    VarType::Real => writeln!(s, "            vr::{c} => self.{f} = x,"),
                    VarType::Integer => writeln!(s, "            vr::{c} => self.{f} = x as i32,"),
                    VarType::Boolean => writeln!(s, "            vr::{c} => self.{f} = x != 0.0,"),
                    VarType::String => continue,
                };
            }
            let _ = writeln!(s, "            _ => return false,");
            let _ = writeln!(s, "        }}");
            let _ = writeln!(s, "        true");
            let _ = writeln!(s, "    }}");
        }
        let _ = writeln!(s, "}}");
        if causality != Causality::Output {
            let _ = writeln!(s, "impl Default for {name} {{");
            let _ = writeln!(s, "    fn default() -> {name} {{");
            let _ = writeln!(s, "        {name}::DEFAULT");
            let _ = writeln!(s, "    }}");
            let _ = writeln!(s, "}}");
        }
    }
}
