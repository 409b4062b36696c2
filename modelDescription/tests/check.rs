//! The model-description checks that guard the single source of truth.
#![cfg(feature = "parse")]

use model_description::{codegen, ModelDescription};

const BOGIE: &str = include_str!("../BogieTrack.xml");

#[test]
fn bogie_track_xml_passes_all_checks() {
    let md = ModelDescription::parse(BOGIE).unwrap();
    md.check().unwrap();
    assert_eq!(md.cs_model_identifier.as_deref(), Some("BogieTrack"));
    assert_eq!(md.variables.len(), 42);
    let code = codegen(BOGIE).unwrap();
    assert!(code.contains("pub const TRACK_SEED: u32 = 18;"));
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
            broken(r#"<Unknown index="42" dependencies=""/>"#, ""),
            "missing from ModelStructure",
        ),
        (
            "dependency on a non-input",
            broken(r#"<Unknown index="26" dependencies="23"/>"#, r#"<Unknown index="26" dependencies="1"/>"#),
            "not an input",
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
