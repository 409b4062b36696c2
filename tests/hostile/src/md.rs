//! A small, independent reader of `modelDescription.xml` (deliberately not the
//! project's own parser: the suite must not share its bugs). It keeps what a hostile
//! caller needs: every variable's value reference, type, causality, variability,
//! initial, start and range.

use std::collections::BTreeMap;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ty {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

#[derive(Debug, Clone)]
pub struct Var {
    pub name: String,
    pub vr: u32,
    pub ty: Ty,
    pub causality: String,
    pub variability: String,
    pub initial: String,
    pub start: Option<String>,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

impl Var {
    pub fn is_parameter(&self) -> bool {
        self.causality == "parameter"
    }
    pub fn is_input(&self) -> bool {
        self.causality == "input"
    }
    pub fn is_output(&self) -> bool {
        self.causality == "output"
    }
    pub fn tunable(&self) -> bool {
        self.is_parameter() && self.variability == "tunable"
    }
    /// Settable in state Instantiated (FMI 2.0 table 4.2.4, condition (1)).
    pub fn settable_before_init(&self) -> bool {
        self.variability != "constant" && (self.is_input() || matches!(self.initial.as_str(), "exact" | "approx"))
    }
    /// Settable between steps: inputs and tunable parameters.
    pub fn settable_after_init(&self) -> bool {
        self.is_input() || self.tunable()
    }
    pub fn start_f64(&self) -> Option<f64> {
        self.start.as_deref().and_then(|s| s.parse().ok())
    }
    pub fn start_i32(&self) -> Option<i32> {
        self.start.as_deref().and_then(|s| s.parse().ok())
    }
    pub fn start_bool(&self) -> Option<bool> {
        self.start.as_deref().map(|s| s == "true" || s == "1")
    }
}

#[derive(Debug, Clone)]
pub struct ModelDesc {
    pub model_name: String,
    pub guid: String,
    pub model_identifier: String,
    pub can_get_set_state: bool,
    pub can_serialize: bool,
    pub step_size: Option<f64>,
    pub log_categories: Vec<String>,
    pub vars: Vec<Var>,
    /// A `<ModelExchange>` element beside `<CoSimulation>`.
    pub model_exchange: bool,
    /// The value references of the continuous states (the Reals some `derivative`
    /// attribute names, by index), in the order of their derivatives.
    pub states: Vec<u32>,
}

/// FMI 2.0 default of `initial` (table of section 2.2.7).
fn default_initial(causality: &str, variability: &str) -> &'static str {
    match (causality, variability) {
        (_, "constant") => "exact",
        ("parameter", _) => "exact",
        ("calculatedParameter", _) => "calculated",
        ("output" | "local", _) => "calculated",
        _ => "",
    }
}

impl ModelDesc {
    pub fn parse(xml: &str) -> Result<Self, String> {
        let doc = roxmltree::Document::parse(xml).map_err(|e| e.to_string())?;
        let root = doc.root_element();
        let attr = |n: roxmltree::Node, a: &str| n.attribute(a).map(str::to_string);
        let cs = root
            .children()
            .find(|n| n.has_tag_name("CoSimulation"))
            .ok_or("no <CoSimulation>: not a Co-Simulation FMU")?;
        let flag = |a: &str| cs.attribute(a) == Some("true");
        let mut vars = Vec::new();
        let mut derivative_of = Vec::new();
        let mv = root.children().find(|n| n.has_tag_name("ModelVariables")).ok_or("no <ModelVariables>")?;
        for sv in mv.children().filter(|n| n.has_tag_name("ScalarVariable")) {
            let t = sv.children().find(|n| n.is_element()).ok_or("ScalarVariable without a type")?;
            let ty = match t.tag_name().name() {
                "Real" => Ty::Real,
                "Integer" => Ty::Integer,
                "Boolean" => Ty::Boolean,
                "String" => Ty::String,
                "Enumeration" => Ty::Enumeration,
                other => return Err(format!("unknown type {other}")),
            };
            derivative_of.push(t.attribute("derivative").and_then(|d| d.trim().parse::<usize>().ok()));
            let causality = attr(sv, "causality").unwrap_or_else(|| "local".into());
            let variability = attr(sv, "variability").unwrap_or_else(|| "continuous".into());
            let initial = attr(sv, "initial").unwrap_or_else(|| default_initial(&causality, &variability).into());
            vars.push(Var {
                name: attr(sv, "name").ok_or("variable without a name")?,
                vr: attr(sv, "valueReference")
                    .ok_or("variable without a valueReference")?
                    .parse()
                    .map_err(|e| format!("{e}"))?,
                ty,
                causality,
                variability,
                initial,
                start: attr(t, "start"),
                min: t.attribute("min").and_then(|s| s.parse().ok()),
                max: t.attribute("max").and_then(|s| s.parse().ok()),
            });
        }
        let log_categories = root
            .children()
            .find(|n| n.has_tag_name("LogCategories"))
            .map(|lc| lc.children().filter_map(|c| c.attribute("name").map(str::to_string)).collect())
            .unwrap_or_default();
        let step_size = root
            .children()
            .find(|n| n.has_tag_name("DefaultExperiment"))
            .and_then(|d| d.attribute("stepSize"))
            .and_then(|s| s.parse().ok());
        let states =
            derivative_of.iter().flatten().filter_map(|&i| vars.get(i.wrapping_sub(1)).map(|v| v.vr)).collect();
        Ok(ModelDesc {
            model_exchange: root.children().any(|n| n.has_tag_name("ModelExchange")),
            states,
            model_name: attr(root, "modelName").unwrap_or_default(),
            guid: attr(root, "guid").ok_or("no guid")?,
            model_identifier: attr(cs, "modelIdentifier").ok_or("no modelIdentifier")?,
            can_get_set_state: flag("canGetAndSetFMUstate"),
            can_serialize: flag("canSerializeFMUstate"),
            step_size,
            log_categories,
            vars,
        })
    }

    pub fn var(&self, name: &str) -> Option<&Var> {
        self.vars.iter().find(|v| v.name == name)
    }

    /// A value reference that no variable has.
    pub fn unknown_vr(&self) -> u32 {
        self.vars.iter().map(|v| v.vr).max().map_or(0, |m| m + 1)
    }

    pub fn of_type(&self, ty: Ty) -> Vec<&Var> {
        self.vars.iter().filter(|v| v.ty == ty).collect()
    }

    pub fn real_outputs(&self) -> Vec<u32> {
        self.vars.iter().filter(|v| v.ty == Ty::Real && v.is_output()).map(|v| v.vr).collect()
    }

    /// Value references by name.
    pub fn vr_map(&self) -> BTreeMap<String, u32> {
        self.vars.iter().map(|v| (v.name.clone(), v.vr)).collect()
    }
}
