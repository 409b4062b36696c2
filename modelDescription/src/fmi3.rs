//! The FMI 3.0 edition of a model description, generated from the FMI 2.0 XML (the
//! one source of truth): the same names, value references, descriptions, units,
//! ranges and start values, in FMI 3.0's schema.
//!
//! What the translation does:
//! - `guid` becomes `instantiationToken` (the same string: one binary serves both
//!   editions, and checks either against it);
//! - `<ScalarVariable>` + `<Real>`/`<Integer>`/`<Boolean>`/`<String>` become
//!   `<Float64>`/`<Int32>`/`<Boolean>`/`<String>` (a String's start a `<Start>` child),
//!   with FMI 2.0's default variability written out (FMI 3.0's defaults differ);
//! - the independent variable FMI 3.0 requires, `time`, is added with the value
//!   reference after the last variable ([`time_value_reference`](crate::time_value_reference));
//! - `<ModelExchange>`, when the FMU has it, with the same capabilities
//!   (`completedIntegratorStepNotNeeded` becomes `needsCompletedIntegratorStep`);
//! - `<ModelStructure>` lists `<Output>`, `<ContinuousStateDerivative>` and
//!   `<InitialUnknown>` by value reference, and dependencies by value reference (FMI
//!   2.0 uses indices); a derivative's `derivative` attribute names its state by value
//!   reference too;
//! - `UnitDefinitions`, `LogCategories` and `DefaultExperiment` have the same schema in
//!   both versions and are copied as written.
//!
//! What FMI 3.0 says beyond FMI 2.0 is in the FMI 2.0 file too, in its
//! `<VendorAnnotations><Tool name="fmi3-edition"><Edition>` (FMI 2.0 readers skip it;
//! its schema allows one element in a Tool): `<CoSimulation
//! mightReturnEarlyFromDoStep="true"/>` for a model that returns early at its events,
//! and `<Arrays>` of Float64 outputs with a `<Dimension>`.

use super::parse::{document, ParseError};
use super::{time_value_reference, ModelDescription};
use std::fmt::Write;

/// The name of the `<Tool>` in `<VendorAnnotations>` that holds what the FMI 3.0
/// edition says beyond FMI 2.0.
pub const FMI3_TOOL: &str = "fmi3-edition";

/// A Float64 array of the FMI 3.0 edition, from [`FMI3_TOOL`]'s `<Arrays>` (not
/// `<ModelVariables>`: FMI 2.0's schema would validate that name inside the Tool).
#[derive(Debug, Clone, PartialEq)]
pub struct Array {
    pub name: String,
    pub value_reference: u32,
    pub len: usize,
    /// The element as written (copied into the FMI 3.0 description).
    pub text: String,
}

/// The FMI 3.0 edition's arrays declared in `xml` (FMI 2.0 has none): each a
/// `<Float64>` output with one `<Dimension start="N"/>`, on a value reference after
/// FMI 3.0's `time`.
pub fn arrays(xml: &str) -> Result<Vec<Array>, ParseError> {
    let doc = document(xml)?;
    arrays_of(xml, &doc, &ModelDescription::parse(xml)?)
}

/// The `<Edition>` element of [`FMI3_TOOL`] in the document's `<VendorAnnotations>`.
fn edition<'a, 'i>(doc: &'a roxmltree::Document<'i>) -> Option<roxmltree::Node<'a, 'i>> {
    doc.root_element()
        .children()
        .filter(|c| c.has_tag_name("VendorAnnotations"))
        .flat_map(|va| va.children())
        .find(|t| t.has_tag_name("Tool") && t.attribute("name") == Some(FMI3_TOOL))
        .and_then(|t| t.children().find(|c| c.has_tag_name("Edition")))
}

/// [`arrays`] of `xml`, already parsed as `doc` and `md`.
fn arrays_of(xml: &str, doc: &roxmltree::Document, md: &ModelDescription) -> Result<Vec<Array>, ParseError> {
    let Some(mv) = edition(doc).and_then(|e| e.children().find(|c| c.has_tag_name("Arrays"))) else {
        return Ok(Vec::new());
    };
    let time_vr = time_value_reference(&md.variables);
    let mut out: Vec<Array> = Vec::new();
    for v in mv.children().filter(|c| c.is_element()) {
        let name = v.attribute("name").unwrap_or_default().to_string();
        let bad = |why: &str| Err(ParseError(format!("{FMI3_TOOL}: array \"{name}\": {why}")));
        if v.tag_name().name() != "Float64" || v.attribute("causality") != Some("output") {
            return bad("only Float64 outputs are supported");
        }
        let dims: Vec<_> = v.children().filter(|c| c.has_tag_name("Dimension")).collect();
        let len = match dims.as_slice() {
            [d] => d.attribute("start").and_then(|n| n.parse::<usize>().ok()).filter(|&n| n > 0),
            _ => None,
        };
        let Some(len) = len else { return bad("needs exactly one <Dimension start=\"N\"/>, N > 0") };
        let Some(vr) = v.attribute("valueReference").and_then(|n| n.parse::<u32>().ok()) else {
            return bad("no valueReference");
        };
        if vr <= time_vr || out.iter().any(|a| a.value_reference == vr || a.name == name) {
            return bad(&format!("value reference {vr}: must be after time's ({time_vr}) and unique"));
        }
        if md.variables.iter().any(|s| s.name == name) {
            return bad("the name of an FMI 2.0 variable");
        }
        out.push(Array { name, value_reference: vr, len, text: xml[v.range()].to_string() });
    }
    Ok(out)
}

/// The `<CoSimulation>` attributes the FMI 3.0 edition may take from [`FMI3_TOOL`].
const FMI3_CS_ATTRIBUTES: &[&str] = &["mightReturnEarlyFromDoStep"];

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// `name="value"` for each attribute of `node` in `names` that it has.
fn copy_attrs(out: &mut String, node: roxmltree::Node, names: &[&str]) {
    for &a in names {
        if let Some(v) = node.attribute(a) {
            let _ = write!(out, " {a}=\"{}\"", esc(v));
        }
    }
}

/// The opening of an interface element `<{tag}` with its model identifier and the
/// capabilities both interfaces have (FMI 3.0's name, FMI 2.0's), then `extra`; each
/// `"false"` unless the FMI 2.0 element `node` says otherwise. The caller closes it.
fn interface(s: &mut String, tag: &str, id: Option<&str>, node: roxmltree::Node, extra: &[(&str, &str)]) {
    let _ = write!(s, "\n  <{tag}\n    modelIdentifier=\"{}\"", esc(id.unwrap_or_default()));
    let common = [
        ("needsExecutionTool", "needsExecutionTool"),
        ("canBeInstantiatedOnlyOncePerProcess", "canBeInstantiatedOnlyOncePerProcess"),
        ("canGetAndSetFMUState", "canGetAndSetFMUstate"),
        ("canSerializeFMUState", "canSerializeFMUstate"),
        ("providesDirectionalDerivatives", "providesDirectionalDerivative"),
    ];
    for (a3, a2) in common.iter().chain(extra) {
        let _ = write!(s, "\n    {a3}=\"{}\"", node.attribute(*a2).unwrap_or("false"));
    }
}

/// The FMI 3.0 model description of the FMI 2.0 one in `xml`.
pub fn fmi3_model_description(xml: &str) -> Result<String, ParseError> {
    let md = ModelDescription::parse(xml)?;
    md.check()?;
    let doc = document(xml)?;
    let root = doc.root_element();
    let child = |name: &str| root.children().find(|c| c.is_element() && c.tag_name().name() == name);
    if child("TypeDefinitions").is_some() {
        return Err(ParseError("the FMI 3.0 edition does not translate TypeDefinitions yet".into()));
    }
    let cs = child("CoSimulation").ok_or_else(|| ParseError("no CoSimulation element".into()))?;
    let cs3 = edition(&doc).and_then(|e| e.children().find(|c| c.has_tag_name("CoSimulation")));
    if let Some(cs3) = cs3 {
        if let Some(a) = cs3.attributes().find(|a| !FMI3_CS_ATTRIBUTES.contains(&a.name())) {
            return Err(ParseError(format!(
                "{FMI3_TOOL}: <CoSimulation {}>: not an attribute the FMI 3.0 edition takes",
                a.name()
            )));
        }
    }
    let flag3 = |a: &str| match cs3.and_then(|c| c.attribute(a)) {
        Some(v @ ("true" | "false")) => Ok(v),
        None => Ok("false"),
        Some(v) => Err(ParseError(format!("{FMI3_TOOL}: {a}=\"{v}\" is not a boolean"))),
    };

    let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    s += "<!-- Generated by `bogie pack` from the FMI 2.0 model description (its one source of\n     truth): the FMI 3.0 edition of the same FMU. -->\n";
    s += "<fmiModelDescription\n  fmiVersion=\"3.0\"";
    let _ = write!(s, "\n  modelName=\"{}\"", esc(&md.model_name));
    let _ = write!(s, "\n  instantiationToken=\"{}\"", esc(&md.guid));
    for a in ["description", "author", "version", "copyright", "license"] {
        if let Some(v) = root.attribute(a) {
            let _ = write!(s, "\n  {a}=\"{}\"", esc(v));
        }
    }
    s += "\n  generationTool=\"bogie pack (FMI 3.0 edition of the FMI 2.0 model description)\"";
    if let Some(v) = root.attribute("variableNamingConvention") {
        let _ = write!(s, "\n  variableNamingConvention=\"{}\"", esc(v));
    }
    s += ">\n";
    if let Some(me) = child("ModelExchange") {
        // Model Exchange: the same capabilities; FMI 3.0 asks for the completed
        // integrator step where FMI 2.0 said it is not needed.
        interface(&mut s, "ModelExchange", md.me_model_identifier.as_deref(), me, &[]);
        let needs_step = me.attribute("completedIntegratorStepNotNeeded") != Some("true");
        let _ = write!(s, "\n    needsCompletedIntegratorStep=\"{needs_step}\"");
        s += "\n    providesEvaluateDiscreteStates=\"false\"/>\n";
    }
    let cs_only = [("canHandleVariableCommunicationStepSize", "canHandleVariableCommunicationStepSize")];
    interface(&mut s, "CoSimulation", md.cs_model_identifier.as_deref(), cs, &cs_only);
    if let Some(v) = cs.attribute("maxOutputDerivativeOrder") {
        let _ = write!(s, "\n    maxOutputDerivativeOrder=\"{v}\"");
    }
    s += "\n    providesIntermediateUpdate=\"false\"";
    let _ = write!(s, "\n    mightReturnEarlyFromDoStep=\"{}\"", flag3("mightReturnEarlyFromDoStep")?);
    s += "\n    canReturnEarlyAfterIntermediateUpdate=\"false\"";
    s += "\n    hasEventMode=\"false\"/>\n";

    for name in ["UnitDefinitions", "LogCategories", "DefaultExperiment"] {
        if let Some(n) = child(name) {
            let _ = write!(s, "\n  {}\n", &xml[n.range()]);
        }
    }

    let time_vr = time_value_reference(&md.variables);
    s += "\n  <ModelVariables>\n";
    // In seconds, said by its unit where the description defines "s".
    let unit = if md.units.iter().any(|u| u == "s") { " unit=\"s\"" } else { "" };
    let _ = writeln!(
        s,
        "    <Float64 name=\"time\" valueReference=\"{time_vr}\" causality=\"independent\" variability=\"continuous\" description=\"Simulation time\"{unit}/>"
    );
    let mv = child("ModelVariables").ok_or_else(|| ParseError("no ModelVariables".into()))?;
    for sv in mv.children().filter(|c| c.has_tag_name("ScalarVariable")) {
        let ty = sv
            .children()
            .find(|c| c.is_element())
            .ok_or_else(|| ParseError("a ScalarVariable without a type element".into()))?;
        let (elem, type_attrs): (&str, &[&str]) = match ty.tag_name().name() {
            "Real" => (
                "Float64",
                &[
                    "declaredType",
                    "quantity",
                    "unit",
                    "displayUnit",
                    "relativeQuantity",
                    "min",
                    "max",
                    "nominal",
                    "unbounded",
                    "start",
                ],
            ),
            "Integer" => ("Int32", &["declaredType", "quantity", "min", "max", "start"]),
            "Boolean" => ("Boolean", &["declaredType", "start"]),
            "String" => ("String", &["declaredType"]),
            other => return Err(ParseError(format!("the FMI 3.0 edition does not translate <{other}> variables"))),
        };
        let _ = write!(s, "    <{elem}");
        copy_attrs(&mut s, sv, &["name", "valueReference", "description", "causality"]);
        let variability =
            sv.attribute("variability").unwrap_or(if elem == "Float64" { "continuous" } else { "discrete" });
        let _ = write!(s, " variability=\"{variability}\"");
        copy_attrs(&mut s, sv, &["initial"]);
        copy_attrs(&mut s, ty, type_attrs);
        if let Some(d) = ty.attribute("derivative") {
            // A state derivative: FMI 3.0 names its state by value reference.
            let index = d.trim().parse::<usize>().map_err(|_| ParseError(format!("derivative=\"{d}\"")))?;
            let state = md.variables.get(index.wrapping_sub(1)).map(|v| v.value_reference);
            let state = state.ok_or_else(|| ParseError(format!("derivative=\"{d}\" is not a variable")))?;
            let _ = write!(s, " derivative=\"{state}\"");
        }
        match (elem, ty.attribute("start")) {
            ("String", Some(start)) => {
                let _ = writeln!(s, ">\n      <Start value=\"{}\"/>\n    </String>", esc(start));
            }
            _ => s += "/>\n",
        }
    }
    let arrays = arrays_of(xml, &doc, &md)?;
    for a in &arrays {
        let _ = writeln!(s, "    {}", a.text);
    }
    s += "  </ModelVariables>\n\n  <ModelStructure>\n";
    let vr_of = |index: usize| -> Result<u32, ParseError> {
        md.variables
            .get(index.wrapping_sub(1))
            .map(|v| v.value_reference)
            .ok_or_else(|| ParseError(format!("ModelStructure: index {index} is not a variable")))
    };
    for (tag, list) in [
        ("Output", &md.outputs),
        ("ContinuousStateDerivative", &md.derivatives),
        ("InitialUnknown", &md.initial_unknowns),
    ] {
        for u in list.iter() {
            let _ = write!(s, "    <{tag} valueReference=\"{}\"", vr_of(u.index)?);
            if let Some(deps) = &u.dependencies {
                let deps: Vec<String> =
                    deps.iter().map(|&d| vr_of(d).map(|v| v.to_string())).collect::<Result<_, _>>()?;
                let _ = write!(s, " dependencies=\"{}\"", deps.join(" "));
            }
            s += "/>\n";
        }
        // The arrays are outputs computed from the model's state (no direct feedthrough),
        // after the scalars in ModelVariables, so after them here too.
        if tag != "ContinuousStateDerivative" {
            for a in &arrays {
                let deps = if tag == "Output" { " dependencies=\"\"" } else { "" };
                let _ = writeln!(s, "    <{tag} valueReference=\"{}\"{deps}/>", a.value_reference);
            }
        }
    }
    s += "  </ModelStructure>\n</fmiModelDescription>\n";
    Ok(s)
}
