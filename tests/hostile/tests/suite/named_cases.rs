//! The named hostile cases for every FMU of the FMU folder; prints the table (status
//! and logged message of each) and writes it to `<target>/hostile/named-cases.md`.

use hostile::{cases, fmu};

#[test]
fn named_hostile_cases() {
    let Some(fmus) = fmu::discover_or_skip("named_hostile_cases") else { return };
    let mut all = Vec::new();
    for f in &fmus {
        all.extend(cases::run_all(f, &fmus, &cases::Options { reduced: false }));
    }
    let table = cases::table(&all);
    eprintln!("{table}");
    let out = fmu::fmu_dir().join("../hostile");
    if std::fs::create_dir_all(&out).is_ok() {
        let _ = std::fs::write(out.join("named-cases.md"), &table);
    }
    let failed: Vec<String> = all
        .iter()
        .filter(|c| !c.pass)
        .map(|c| format!("{} / {}: {} — {}", c.fmu, c.name, c.status, c.message))
        .collect();
    eprintln!("{} named cases over {} FMU(s), {} failed", all.len(), fmus.len(), failed.len());
    assert!(failed.is_empty(), "failed cases:\n{}", failed.join("\n"));
}
