//! The model variables of an imported FMU as FMI 2.0 defines them: base type,
//! causality, variability, `initial`, start value, declared type and, for an
//! Enumeration, its items; which of them a master may set at which stage (FMI 2.0
//! §2.2.7 and §4.2.4, the same rules as fmpy's `settable_in_instantiated` /
//! `settable_in_initialization_mode`); and reading a value for a variable from text
//! (`--set NAME=VALUE`), with a message that names the variable and the value.
//!
//! The schema is `model-description`'s (the one reader of `modelDescription.xml` in
//! this workspace, shared with the FMUs' build): a [`Var`] is its `ScalarVariable`
//! with the items of its Enumeration type looked up, the start value as a [`Value`],
//! and the rules of what a master may set when.

use crate::error::{fail, Error, ErrorKind, Result};
pub use model_description::{default_initial, Causality, Initial, Item, Kind, Value, Variability};
use model_description::{ModelDescription, ScalarVariable, Start};

/// Where a master is in the FMI 2.0 Co-Simulation call sequence when it sets a value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// After fmi2Instantiate, before fmi2EnterInitializationMode.
    Instantiated,
    /// Between fmi2EnterInitializationMode and fmi2ExitInitializationMode.
    Initialization,
    /// Between communication steps.
    Step,
}

/// One scalar variable of a model description.
#[derive(Clone, Debug)]
pub struct Var {
    pub name: String,
    pub vr: u32,
    pub kind: Kind,
    pub causality: Causality,
    pub variability: Variability,
    /// The effective `initial`: the attribute, or the standard's default.
    pub initial: Option<Initial>,
    pub start: Option<Value>,
    pub declared_type: Option<String>,
    /// An Enumeration's items, from its type definition.
    pub items: Vec<Item>,
    /// The `min` and `max` attributes of a Real, Integer or Enumeration.
    pub min: Option<f64>,
    pub max: Option<f64>,
}

fn initial_name(i: Option<Initial>) -> &'static str {
    i.map(Initial::name).unwrap_or("none")
}

impl Var {
    pub fn is_output(&self) -> bool {
        self.causality == Causality::Output
    }

    pub fn is_input(&self) -> bool {
        self.causality == Causality::Input
    }

    /// Whether FMI 2.0 lets a master set this variable at `stage`; if not, the reason
    /// (an [`ErrorKind::Settable`]).
    pub fn settable(&self, stage: Stage) -> Result<()> {
        let n = &self.name;
        let constant = self.variability == Variability::Constant;
        let ok = match stage {
            Stage::Instantiated => {
                self.is_input() || (!constant && matches!(self.initial, Some(Initial::Exact | Initial::Approx)))
            }
            Stage::Initialization => {
                self.is_input()
                    || (self.causality != Causality::Parameter && self.variability == Variability::Tunable)
                    || (!constant && self.initial == Some(Initial::Exact))
            }
            Stage::Step => {
                self.is_input() || (self.causality == Causality::Parameter && self.variability == Variability::Tunable)
            }
        };
        if ok {
            return Ok(());
        }
        let what = format!("{n} is a {} {}", self.variability.name(), self.causality.name());
        let why = match (self.causality, self.variability) {
            (Causality::Independent, _) => format!("{n} is the independent variable (the time): no master sets it"),
            (_, Variability::Constant) => format!("{what}: a constant is never set"),
            (Causality::CalculatedParameter, _) => format!("{what}: the FMU computes it from the parameters"),
            _ if self.initial == Some(Initial::Calculated) => format!(
                "{what} with initial=\"calculated\": the FMU computes it; FMI 2.0 lets a master set only inputs and \
                 variables with initial=\"exact\" or \"approx\""
            ),
            _ if stage == Stage::Step => format!(
                "{what} (initial=\"{}\"): FMI 2.0 lets a master set it only before the end of initialisation; \
                 during the run only inputs and tunable parameters can change",
                initial_name(self.initial)
            ),
            _ => format!(
                "{what} with initial=\"{}\": FMI 2.0 lets a master set it only before fmi2EnterInitializationMode",
                initial_name(self.initial)
            ),
        };
        Err(Error::new(ErrorKind::Settable(why)))
    }

    /// Whether the variable can be given a start value before or at initialisation.
    pub fn settable_at_start(&self) -> Result<()> {
        self.settable(Stage::Instantiated).or_else(|_| self.settable(Stage::Initialization))
    }

    /// Reads a value for this variable from text: Real and Integer numbers,
    /// Booleans `true/false/1/0` in any case, an Enumeration's number or item name,
    /// any String. The error (an [`ErrorKind::Settable`]) names the variable and the value.
    pub fn parse(&self, text: &str) -> Result<Value> {
        model_description::parse_value(&self.name, self.kind, self.declared_type.as_deref(), &self.items, text)
            .map_err(|why| Error::new(ErrorKind::Settable(why)))
    }

    /// The importer's view of the variable `v` of `md`.
    pub fn from_schema(md: &ModelDescription, v: &ScalarVariable) -> Var {
        let kind = v.kind();
        let items = match md.declared_type(v) {
            Some(t) if kind == Kind::Enumeration => t.items.clone(),
            _ => vec![],
        };
        Var {
            name: v.name.to_string(),
            vr: v.value_reference,
            kind,
            causality: v.causality,
            variability: v.variability,
            initial: v.initial,
            start: v.start.as_ref().map(|s| match s {
                Start::Real(x) => Value::Real(*x),
                Start::Integer(i) => Value::Integer(*i),
                Start::Boolean(b) => Value::Boolean(*b),
                Start::String(t) => Value::String(t.to_string()),
            }),
            declared_type: v.declared_type.as_deref().map(str::to_string),
            items,
            min: v.min,
            max: v.max,
        }
    }
}

fn schema_error(e: model_description::ParseError) -> Error {
    Error::new(ErrorKind::ModelDescription(e.0))
}

/// The FMI version a model description declares, read before anything else so that
/// an FMU of another FMI version is named as such.
pub fn fmi_version(xml: &str) -> Result<String> {
    model_description::fmi_version(xml).map_err(schema_error)
}

/// The FMI 2.0 model description `xml`.
pub fn parse(xml: &str) -> Result<ModelDescription> {
    ModelDescription::parse(xml).map_err(schema_error)
}

/// The variables of a model description, in document order.
pub fn vars(md: &ModelDescription) -> Vec<Var> {
    md.variables.iter().map(|v| Var::from_schema(md, v)).collect()
}

/// The variables of the FMI 2.0 model description `xml`, in document order.
pub fn read(xml: &str) -> Result<Vec<Var>> {
    parse(xml).map(|md| vars(&md))
}

/// The FMI versions this master imports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Version {
    Fmi2,
    Fmi3,
}

/// The version of a model description, or its refusal naming what it is.
pub fn check_version(version: &str) -> Result<Version> {
    let what = match version.split('.').next() {
        Some("2") => return Ok(Version::Fmi2),
        Some("3") => return Ok(Version::Fmi3),
        Some("1") => "an FMI 1.0 FMU",
        _ => "an FMU of an unknown FMI version",
    };
    fail!(
        Version,
        "this is {what} (fmiVersion=\"{version}\"); this master imports FMI 2.0 and FMI 3.0 Co-Simulation FMUs only"
    )
}

/// What an FMI 3.0 model description says that this master uses: its Co-Simulation
/// interface and its scalar variables of the four types it reads and sets (Float64,
/// Int32, Boolean, String), as [`Var`]s with FMI 2.0's kinds (Real, Integer, …: the
/// same rules of what may be set when). Variables of the other types, and arrays, are
/// listed in `skipped` (by name and why) and not read.
#[derive(Clone, Debug)]
pub struct Fmi3Description {
    pub model_name: String,
    pub instantiation_token: String,
    pub cs_model_identifier: Option<String>,
    /// `ModelExchange/@modelIdentifier`, with the number of continuous states
    /// (`ModelStructure/ContinuousStateDerivative`) and event indicators
    /// (`ModelStructure/EventIndicator`).
    pub model_exchange: Option<crate::me::Interface>,
    pub default_experiment: model_description::DefaultExperiment,
    pub vars: Vec<Var>,
    pub skipped: Vec<String>,
}

/// Reads the FMI 3.0 model description `xml` ([`Fmi3Description`]).
pub fn parse_fmi3(xml: &str) -> Result<Fmi3Description> {
    let doc = roxmltree::Document::parse(xml)
        .map_err(|e| Error::new(ErrorKind::ModelDescription(format!("not well-formed XML: {e}"))))?;
    let root = doc.root_element();
    let child = |name: &str| root.children().find(|c| c.has_tag_name(name));
    let attr = |n: roxmltree::Node, a: &str| n.attribute(a).map(str::to_string);
    let Some(token) = attr(root, "instantiationToken") else {
        fail!(ModelDescription, "the FMI 3.0 model description has no instantiationToken");
    };
    let num = |n: Option<roxmltree::Node>, a: &str| -> Result<Option<f64>> {
        match n.and_then(|n| n.attribute(a)) {
            None => Ok(None),
            Some(t) => t
                .trim()
                .parse::<f64>()
                .map(Some)
                .map_err(|_| Error::new(ErrorKind::ModelDescription(format!("{a}=\"{t}\" is not a number")))),
        }
    };
    let de = child("DefaultExperiment");
    let default_experiment = model_description::DefaultExperiment {
        start_time: num(de, "startTime")?,
        stop_time: num(de, "stopTime")?,
        tolerance: num(de, "tolerance")?,
        step_size: num(de, "stepSize")?,
    };
    let mut vars = Vec::new();
    let mut skipped = Vec::new();
    let mv =
        child("ModelVariables").ok_or_else(|| Error::new(ErrorKind::ModelDescription("no ModelVariables".into())))?;
    for v in mv.children().filter(|c| c.is_element()) {
        let name = attr(v, "name").unwrap_or_default();
        let kind = match v.tag_name().name() {
            "Float64" => Kind::Real,
            "Int32" => Kind::Integer,
            "Boolean" => Kind::Boolean,
            "String" => Kind::String,
            other => {
                skipped.push(format!("{name} ({other})"));
                continue;
            }
        };
        if v.children().any(|c| c.has_tag_name("Dimension")) {
            skipped.push(format!("{name} (an array)"));
            continue;
        }
        let Some(vr) = v.attribute("valueReference").and_then(|t| t.trim().parse::<u32>().ok()) else {
            fail!(ModelDescription, "variable '{name}' has no valid valueReference");
        };
        let causality = match v.attribute("causality").unwrap_or("local") {
            "parameter" | "structuralParameter" => Causality::Parameter,
            "calculatedParameter" => Causality::CalculatedParameter,
            "input" => Causality::Input,
            "output" => Causality::Output,
            "local" => Causality::Local,
            "independent" => Causality::Independent,
            c => fail!(ModelDescription, "variable '{name}': causality=\"{c}\" is not FMI 3.0's"),
        };
        let variability =
            match v.attribute("variability").unwrap_or(if kind == Kind::Real { "continuous" } else { "discrete" }) {
                "constant" => Variability::Constant,
                "fixed" => Variability::Fixed,
                "tunable" => Variability::Tunable,
                "discrete" => Variability::Discrete,
                "continuous" => Variability::Continuous,
                x => fail!(ModelDescription, "variable '{name}': variability=\"{x}\" is not FMI 3.0's"),
            };
        let initial = match v.attribute("initial") {
            None => default_initial(causality, variability),
            Some("exact") => Some(Initial::Exact),
            Some("approx") => Some(Initial::Approx),
            Some("calculated") => Some(Initial::Calculated),
            Some(x) => fail!(ModelDescription, "variable '{name}': initial=\"{x}\" is not FMI 3.0's"),
        };
        let start_text = match kind {
            Kind::String => v.children().find(|c| c.has_tag_name("Start")).and_then(|s| s.attribute("value")),
            _ => v.attribute("start"),
        };
        let start = match start_text {
            None => None,
            Some(t) => Some(
                model_description::parse_value(&name, kind, None, &[], t)
                    .map_err(|why| Error::new(ErrorKind::ModelDescription(format!("start value: {why}"))))?,
            ),
        };
        let some = Some(v);
        vars.push(Var {
            name,
            vr,
            kind,
            causality,
            variability,
            initial,
            start,
            declared_type: attr(v, "declaredType"),
            items: vec![],
            min: num(some, "min")?,
            max: num(some, "max")?,
        });
    }
    let structure =
        |tag: &str| child("ModelStructure").map_or(0, |n| n.children().filter(|c| c.has_tag_name(tag)).count());
    let model_exchange =
        child("ModelExchange").and_then(|c| attr(c, "modelIdentifier")).map(|id| crate::me::Interface {
            model_identifier: id,
            states: structure("ContinuousStateDerivative"),
            event_indicators: structure("EventIndicator"),
        });
    Ok(Fmi3Description {
        model_name: attr(root, "modelName").unwrap_or_default(),
        instantiation_token: token,
        cs_model_identifier: child("CoSimulation").and_then(|c| attr(c, "modelIdentifier")),
        model_exchange,
        default_experiment,
        vars,
        skipped,
    })
}

#[cfg(test)]
mod fmi3_tests {
    use super::*;

    const MD3: &str = r#"<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="{t}">
      <CoSimulation modelIdentifier="m"/>
      <DefaultExperiment stopTime="3" stepSize="0.01"/>
      <ModelVariables>
        <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
        <Float64 name="h" valueReference="1" causality="output" variability="continuous" initial="exact" start="1"/>
        <Int32 name="k" valueReference="3" causality="parameter" variability="fixed" start="3"/>
        <Boolean name="b" valueReference="8" causality="input" start="false"/>
        <String name="s" valueReference="7" causality="parameter" variability="fixed"><Start value="a b"/></String>
        <Int64 name="i64" valueReference="9" causality="output"/>
        <Float64 name="curve" valueReference="10" causality="output"><Dimension start="3"/></Float64>
      </ModelVariables></fmiModelDescription>"#;

    /// The FMI 3.0 reader gives FMI 2.0's kinds and rules: an Int32 is an Integer, a
    /// Boolean input discrete; other types and arrays are listed as skipped.
    #[test]
    fn fmi3_variables_read_as_their_fmi2_kinds_and_skip_what_this_master_cannot_read() {
        let md = parse_fmi3(MD3).unwrap();
        assert_eq!((md.instantiation_token.as_str(), md.cs_model_identifier.as_deref()), ("{t}", Some("m")));
        assert_eq!(md.default_experiment.step_size, Some(0.01));
        let names: Vec<&str> = md.vars.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(names, ["time", "h", "k", "b", "s"]);
        assert_eq!(md.skipped, ["i64 (Int64)", "curve (an array)"]);
        let v = |n: &str| md.vars.iter().find(|v| v.name == n).unwrap();
        assert_eq!((v("k").kind, v("k").start.clone()), (Kind::Integer, Some(Value::Integer(3))));
        assert_eq!((v("b").variability, v("b").start.clone()), (Variability::Discrete, Some(Value::Boolean(false))));
        assert_eq!(v("s").start, Some(Value::String("a b".into())));
        assert!(v("h").settable(Stage::Initialization).is_ok() && v("h").settable(Stage::Step).is_err());
        assert!(v("time").settable(Stage::Instantiated).is_err());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MD: &str = r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g">
      <TypeDefinitions><SimpleType name="Mode"><Enumeration><Item name="Off" value="1"/><Item name="On" value="2"/></Enumeration></SimpleType></TypeDefinitions>
      <ModelVariables>
        <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous"><Real/></ScalarVariable>
        <ScalarVariable name="h" valueReference="1" causality="output" variability="continuous" initial="exact"><Real start="1"/></ScalarVariable>
        <ScalarVariable name="v" valueReference="2" causality="output" variability="continuous"><Real/></ScalarVariable>
        <ScalarVariable name="k" valueReference="3" causality="parameter" variability="fixed"><Integer start="3"/></ScalarVariable>
        <ScalarVariable name="g" valueReference="4" causality="parameter" variability="tunable"><Real start="9.81"/></ScalarVariable>
        <ScalarVariable name="c" valueReference="5" causality="local" variability="constant"><Real start="2"/></ScalarVariable>
        <ScalarVariable name="mode" valueReference="6" causality="input" variability="discrete"><Enumeration declaredType="Mode" start="1"/></ScalarVariable>
        <ScalarVariable name="s" valueReference="7" causality="parameter" variability="fixed"><String start="a b"/></ScalarVariable>
        <ScalarVariable name="b" valueReference="8" causality="input" variability="discrete"><Boolean start="false"/></ScalarVariable>
        <ScalarVariable name="a" valueReference="9" causality="local" variability="continuous" initial="approx"><Real start="0"/></ScalarVariable>
        <ScalarVariable name="p" valueReference="10" causality="calculatedParameter" variability="fixed"><Real/></ScalarVariable>
      </ModelVariables></fmiModelDescription>"#;

    fn var<'a>(vars: &'a [Var], n: &str) -> &'a Var {
        vars.iter().find(|v| v.name == n).unwrap()
    }

    #[test]
    fn settable_follows_the_fmi2_table() {
        let vars = read(MD).unwrap();
        let at = |n: &str, s: Stage| var(&vars, n).settable(s).is_ok();
        // An initial="exact" state (BouncingBall's h): before and in initialisation, not during the run.
        assert!(at("h", Stage::Instantiated) && at("h", Stage::Initialization) && !at("h", Stage::Step));
        // initial="approx": before initialisation only.
        assert!(at("a", Stage::Instantiated) && !at("a", Stage::Initialization));
        // Fixed parameter: until the run; tunable: also during it; inputs always.
        assert!(at("k", Stage::Instantiated) && !at("k", Stage::Step));
        assert!(at("g", Stage::Step) && at("mode", Stage::Step) && at("b", Stage::Instantiated));
        for n in ["time", "v", "c", "p"] {
            for s in [Stage::Instantiated, Stage::Initialization, Stage::Step] {
                assert!(!at(n, s), "{n} must not be settable at {s:?}");
            }
        }
        let err = var(&vars, "v").settable(Stage::Instantiated).unwrap_err();
        assert!(matches!(err.kind(), ErrorKind::Settable(_)), "{err:?}");
        let why = err.to_string();
        assert!(why.contains("initial=\"calculated\""), "{why}");
        let why = var(&vars, "k").settable(Stage::Step).unwrap_err().to_string();
        assert!(why.contains("k is a fixed parameter") && why.contains("during the run"), "{why}");
        assert!(var(&vars, "c").settable(Stage::Instantiated).unwrap_err().to_string().contains("constant"));
    }

    #[test]
    fn values_are_read_by_type_with_named_errors() {
        let vars = read(MD).unwrap();
        assert!(matches!(var(&vars, "k").parse("x").unwrap_err().kind(), ErrorKind::Settable(_)));
        let p = |n: &str, t: &str| var(&vars, n).parse(t).map_err(|e| e.to_string());
        assert_eq!(p("k", "2"), Ok(Value::Integer(2)));
        assert_eq!(p("k", "2.5").unwrap_err(), "k is an Integer; \"2.5\" is not an integer");
        assert!(p("k", "3000000000").unwrap_err().contains("outside the Integer range"));
        assert_eq!(p("g", "abc").unwrap_err(), "g is a Real; \"abc\" is not a number");
        for (t, b) in [("True", true), ("FALSE", false), ("1", true), ("0", false)] {
            assert_eq!(p("b", t), Ok(Value::Boolean(b)));
        }
        assert!(p("b", "yes").unwrap_err().contains("b is a Boolean; \"yes\""));
        assert_eq!(p("mode", "On"), Ok(Value::Integer(2)));
        assert_eq!(p("mode", "1"), Ok(Value::Integer(1)));
        let e = p("mode", "3").unwrap_err();
        assert!(e.contains("Enumeration of type Mode") && e.contains("Off = 1, On = 2"), "{e}");
        assert_eq!(p("s", " x "), Ok(Value::String(" x ".into())));
        assert_eq!(var(&vars, "s").start, Some(Value::String("a b".into())));
        assert_eq!(var(&vars, "mode").start, Some(Value::Integer(1)));
    }

    #[test]
    fn other_fmi_versions_are_named() {
        assert_eq!(check_version("2.0").unwrap(), Version::Fmi2);
        assert_eq!(check_version("3.0").unwrap(), Version::Fmi3);
        let e = check_version("1.0").unwrap_err().to_string();
        assert!(e.contains("FMI 1.0 FMU") && e.contains("FMI 2.0 and FMI 3.0 Co-Simulation"), "{e}");
        let v = fmi_version(r#"<fmiModelDescription fmiVersion="3.0" instantiationToken="x"/>"#).unwrap();
        assert_eq!(v, "3.0");
    }
}
