//! The model-description checks that guard the single source of truth.
#![cfg(feature = "parse")]

use model_description::{codegen, ModelDescription};

const BOGIE: &str = include_str!("../BogieTrack.xml");

#[test]
fn bogie_track_xml_passes_all_checks() {
    let md = ModelDescription::parse(BOGIE).unwrap();
    md.check().unwrap();
    assert_eq!(md.cs_model_identifier.as_deref(), Some("BogieTrack"));
    assert_eq!(md.me_model_identifier.as_deref(), Some("BogieTrack"));
    assert_eq!(md.variables.len(), 59);
    // Model Exchange: 13 states (q and x), each derivative's state in the order of q.
    let names = |ix: Vec<usize>| ix.into_iter().map(|i| md.variables[i - 1].name.to_string()).collect::<Vec<_>>();
    assert_eq!(
        names(md.states()),
        ["z_b", "theta_b", "z_w1", "z_w2", "z_r1", "z_r2", "v_b", "omega_b", "v_w1", "v_w2", "v_r1", "v_r2", "x"]
    );
    assert_eq!(names(md.derivatives.iter().map(|u| u.index).collect())[12], "der(x)");
    let code = codegen(BOGIE).unwrap();
    assert!(code.contains("pub const TRACK_SEED: u32 = 18;"));
    assert!(code.contains("pub const STATES: [u32; 13] = [27, 29, 31, 32, 33, 34, 28, 30, 42, 43, 44, 45, 41];"));
    // The start values the model code defaults to, typed, from the XML (m_b 2400 kg,
    // the seed 1, track.external false): no hand copy of them is left in the code.
    for line in
        ["pub const M_B: f64 = 2400.0;", "pub const TRACK_SEED: i32 = 1;", "pub const TRACK_EXTERNAL: bool = false;"]
    {
        assert!(code.contains(line), "codegen lacks {line}");
    }
    let edited = broken(r#"<Real unit="kg" start="2400""#, r#"<Real unit="kg" start="2500""#);
    assert!(codegen(&edited).unwrap().contains("pub const M_B: f64 = 2500.0;"));
}

fn broken(from: &str, to: &str) -> String {
    assert!(BOGIE.contains(from), "{from}");
    BOGIE.replacen(from, to, 1)
}

#[test]
fn inconsistent_descriptions_are_rejected() {
    let cases = [
        (
            "duplicate value reference",
            broken(r#"name="J_b" valueReference="1""#, r#"name="J_b" valueReference="0""#),
            "share value reference",
        ),
        ("duplicate name", broken(r#"name="J_b""#, r#"name="m_b""#), "not unique"),
        ("undefined unit", broken(r#"<Real unit="kg.m2""#, r#"<Real unit="kg.m3""#), "not in UnitDefinitions"),
        (
            "output missing from ModelStructure",
            broken(r#"<Unknown index="42" dependencies="42"/>"#, ""),
            "missing from ModelStructure",
        ),
        (
            "dependency on a non-input",
            broken(
                r#"<Unknown index="26" dependencies="23 28 29 30 31 32 33 43 44"/>"#,
                r#"<Unknown index="26" dependencies="1"/>"#,
            ),
            "not an input or a continuous state",
        ),
        (
            "derivative depending on a derivative",
            broken(r#"<Unknown index="47" dependencies="29"/>"#, r#"<Unknown index="47" dependencies="48"/>"#),
            "not an input or a continuous state",
        ),
        (
            "derivative without a derivative attribute",
            broken(r#"<Unknown index="47" dependencies="29"/>"#, r#"<Unknown index="26" dependencies="29"/>"#),
            "not a variable with a derivative attribute",
        ),
        (
            "two derivatives of one state",
            broken(r#"<Real unit="rad/s" derivative="30"/>"#, r#"<Real unit="rad/s" derivative="28"/>"#),
            "more than one derivative",
        ),
        (
            "start outside range",
            broken(
                r#"start="0" min="0" max="1"/></ScalarVariable>"#,
                r#"start="2" min="0" max="1"/></ScalarVariable>"#,
            ),
            "outside",
        ),
    ];
    for (what, xml, msg) in cases {
        let err = ModelDescription::parse(&xml).and_then(|m| m.check()).expect_err(what);
        assert!(err.0.contains(msg), "{what}: {err}");
    }
    assert!(ModelDescription::parse("<fmiModelDescription").is_err());
    // Code generation needs dense value references in document order.
    let gap = broken(r#"name="x" valueReference="41""#, r#"name="x" valueReference="77""#);
    assert!(codegen(&gap).unwrap_err().0.contains("dense"));
}

#[test]
fn the_default_experiment_is_exported_as_constants() {
    let md = ModelDescription::parse(BOGIE).unwrap();
    let de = md.default_experiment;
    assert_eq!(
        (de.start_time, de.stop_time, de.step_size, de.tolerance),
        (Some(0.0), Some(20.0), Some(1.0 / 2048.0), None)
    );
    let code = codegen(BOGIE).unwrap();
    for line in [
        "pub const DEFAULT_START: f64 = 0.0;",
        "pub const DEFAULT_STOP: f64 = 20.0;",
        "pub const DEFAULT_STEP: f64 = 0.00048828125;",
    ] {
        assert!(code.contains(line), "codegen lacks {line}");
    }
    // No tolerance in the XML, so no constant for it (not a made-up default).
    assert!(!code.contains("DEFAULT_TOLERANCE"));
    let edited = broken(r#"stepSize="0.00048828125""#, r#"stepSize="0.001" tolerance="1e-6""#);
    let code = codegen(&edited).unwrap();
    assert!(
        code.contains("pub const DEFAULT_STEP: f64 = 0.001;")
            && code.contains("pub const DEFAULT_TOLERANCE: f64 = 1e-6;")
    );
}

/// The parts of FMI 2.0 our own files do not use but an imported FMU may: type
/// definitions, Enumerations and their items, declared types, `INF`.
const TYPED: &str = r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g">
  <CoSimulation modelIdentifier="m"/>
  <TypeDefinitions>
    <SimpleType name="Level" description="how much"><Enumeration><Item name="Low" value="1"/><Item name="High" value="3" description="a lot"/></Enumeration></SimpleType>
    <SimpleType name="Speed"><Real quantity="Velocity" unit="m/s" min="0"/></SimpleType>
  </TypeDefinitions>
  <DefaultExperiment tolerance="1e-4"/>
  <ModelVariables>
    <ScalarVariable name="level" valueReference="0" causality="input" variability="discrete"><Enumeration declaredType="Level" start="High"/></ScalarVariable>
    <ScalarVariable name="v" valueReference="0" causality="parameter" variability="fixed"><Real declaredType="Speed" start="1" max="INF"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="1" causality="input"><Integer start="2"/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"#;

#[test]
fn type_definitions_enumerations_and_declared_types_are_read() {
    use model_description::{Kind, Start, VarType};
    let md = ModelDescription::parse(TYPED).unwrap();
    assert_eq!(md.default_experiment.tolerance, Some(1e-4));
    assert_eq!(md.default_experiment.step_size, None);
    let [level, speed] = &md.type_definitions[..] else { panic!("{:?}", md.type_definitions) };
    assert_eq!((level.kind, level.description.as_str()), (Kind::Enumeration, "how much"));
    let items: Vec<(&str, i32, &str)> =
        level.items.iter().map(|i| (i.name.as_str(), i.value, i.description.as_str())).collect();
    assert_eq!(items, [("Low", 1, ""), ("High", 3, "a lot")]);
    assert_eq!(
        (speed.kind, speed.quantity.as_deref(), speed.unit.as_deref(), speed.min),
        (Kind::Real, Some("Velocity"), Some("m/s"), Some(0.0))
    );
    let [l, v, n] = &md.variables[..] else { panic!() };
    // An Enumeration is an Integer at the C API; its start may name an item.
    assert_eq!((l.kind(), l.ty, l.start.clone()), (Kind::Enumeration, VarType::Integer, Some(Start::Integer(3))));
    assert_eq!(md.declared_type(l).map(|t| t.name.as_str()), Some("Level"));
    assert_eq!(
        (v.kind(), md.declared_type(v).map(|t| t.kind), v.max),
        (Kind::Real, Some(Kind::Real), Some(f64::INFINITY))
    );
    assert_eq!(n.kind(), Kind::Integer);
    // Our own files keep stricter rules: finite numbers, only Reals continuous, every
    // declared type defined and of the variable's kind.
    let problems = md.check().unwrap_err().0;
    for says in ["'v': max is not finite", "'n': only Real variables can be continuous"] {
        assert!(problems.contains(says), "{problems}");
    }
    let undefined = TYPED.replace(r#"declaredType="Speed""#, r#"declaredType="Sped""#);
    let problems = ModelDescription::parse(&undefined).unwrap().check().unwrap_err().0;
    assert!(problems.contains("'v': type Sped is not in TypeDefinitions"), "{problems}");
    let mismatch = TYPED.replace(r#"<Real declaredType="Speed""#, r#"<Real declaredType="Level""#);
    let problems = ModelDescription::parse(&mismatch).unwrap().check().unwrap_err().0;
    assert!(problems.contains("'v' is a Real but its declared type Level is an Enumeration"), "{problems}");
}

#[test]
fn malformed_values_are_refused_with_the_variable_named() {
    let cases = [
        (TYPED.replace(r#"start="High""#, r#"start="Medium""#), "the start value of level is an Enumeration of type Level; \"Medium\" is not one of its items (Low = 1, High = 3)"),
        (TYPED.replace(r#"<Integer start="2"/>"#, r#"<Integer start="2.5"/>"#), "the start value of n is an Integer; \"2.5\" is not an integer"),
        (TYPED.replace(r#"max="INF""#, r#"max="lots""#), "variable 'v': max: \"lots\" is not a number"),
        (TYPED.replace(r#"value="3""#, r#"value="three""#), "type Level: item High has no Integer value"),
        (TYPED.replace(r#"causality="input">"#, r#"causality="inward">"#), "variable 'n': causality=\"inward\" is not an FMI 2.0 causality"),
        (TYPED.replace("<Integer ", "<Quaternion "), "variable 'n' has the type <Quaternion>, not an FMI 2.0 type"),
        (TYPED.replace("fmiModelDescription", "fmiModelDescriptor"), "has the root element <fmiModelDescriptor>, not <fmiModelDescription>"),
    ];
    for (xml, says) in cases {
        let e = ModelDescription::parse(&xml).expect_err(says).0;
        assert!(e.contains(says), "{e}\nexpected: {says}");
    }
}
