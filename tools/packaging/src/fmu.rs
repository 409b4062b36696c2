//! One FMU archive: the model description, each platform's binary (checked), the
//! documentation page, the resources.

use crate::platforms::{self, Edition, Platform};
use anyhow::{Context, Result};
use model_description::{fmi3_model_description, Causality, ModelDescription, Start, Variability};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The FMUs of this workspace: (crate, model description, the model's own
/// documentation, put in [`PAGE`]).
pub const FMUS: &[(&str, &str, &str)] = &[
    ("fmu-bogie", "modelDescription/BogieTrack.xml", "fmu-bogie/doc/model.html"),
    ("fmu-detector", "modelDescription/CccDetector.xml", "fmu-detector/doc/model.html"),
    ("fmu-carbody", "modelDescription/CarBody.xml", "fmu-carbody/doc/model.html"),
];

/// The frame of every FMU's `documentation/index.html`: head, title, description,
/// platforms and what each binary links against; the model's own page goes at
/// `{{MODEL}}`, then [`documentation`] fills the `{{…}}` fields.
const PAGE: &str = include_str!("fmu-page.html");

/// The files of `<crate>/resources/` (sorted), packed under the FMU's `resources/`.
pub fn resources_of(krate_dir: &Path) -> Result<Vec<(String, Vec<u8>)>> {
    let dir = krate_dir.join("resources");
    let mut out = Vec::new();
    if dir.is_dir() {
        let mut names: Vec<_> =
            std::fs::read_dir(&dir)?.filter_map(|e| e.ok()).map(|e| e.path()).filter(|p| p.is_file()).collect();
        names.sort();
        for p in names {
            let name = p.file_name().and_then(|n| n.to_str()).context("resource name")?.to_string();
            out.push((name, std::fs::read(&p).with_context(|| format!("reading {}", p.display()))?));
        }
    }
    Ok(out)
}

pub fn model_identifier(xml_path: &Path) -> Result<String> {
    let xml = std::fs::read_to_string(xml_path).with_context(|| format!("reading {}", xml_path.display()))?;
    let md = ModelDescription::parse(&xml).map_err(|e| anyhow::anyhow!("{}: {e}", xml_path.display()))?;
    md.cs_model_identifier.context("no CoSimulation modelIdentifier")
}

#[allow(clippy::too_many_arguments)]
pub fn pack_one(
    target: &Path,
    krate: &str,
    xml_path: &Path,
    doc_path: &Path,
    out: &Path,
    plats: &[Platform],
    resources: &[(String, Vec<u8>)],
    edition: Edition,
) -> Result<PathBuf> {
    let source = std::fs::read_to_string(xml_path).with_context(|| format!("reading {}", xml_path.display()))?;
    let md = ModelDescription::parse(&source).map_err(|e| anyhow::anyhow!("{}: {e}", xml_path.display()))?;
    md.check().map_err(|e| anyhow::anyhow!("{}: {e}", xml_path.display()))?;
    // The FMI 2.0 description is the source; FMI 3.0's is generated from it.
    let xml = match edition {
        Edition::Fmi2 => source,
        Edition::Fmi3 => fmi3_model_description(&source)
            .map_err(|e| anyhow::anyhow!("{}: FMI 3.0 edition: {e}", xml_path.display()))?,
    };
    let id = md.cs_model_identifier.clone().context("no CoSimulation modelIdentifier")?;
    // Every binary is checked (format, dependencies, glibc / macOS version, exports, no
    // platform libm) before anything is written.
    let mut binaries = Vec::new();
    let mut links = Vec::new();
    for &p in plats {
        let path = p.artifact(target, krate);
        let bin = std::fs::read(&path).with_context(|| {
            format!("reading {} (build it first: bogie pack --platforms {})", path.display(), p.name())
        })?;
        let link = platforms::check(p, &bin, &id).with_context(|| format!("{}", path.display()))?;
        binaries.push((p.archive_path_in(edition, &id), bin));
        links.push((p, link));
    }
    let model_page = std::fs::read_to_string(doc_path).with_context(|| format!("reading {}", doc_path.display()))?;
    let html = documentation(&model_page, &md, &links, edition);

    let fmu_path = out.join(format!("{id}.fmu"));
    let tmp = out.join(format!(".{id}.fmu.tmp"));
    {
        let file = std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        let mut zip = zip::ZipWriter::new(file);
        // Fixed timestamps: the same sources give the same archive.
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default())
            .unix_permissions(0o644);
        let mut entries = vec![("modelDescription.xml".to_string(), xml.as_bytes())];
        entries.extend(binaries.iter().map(|(name, bin)| (name.clone(), &bin[..])));
        entries.push(("documentation/index.html".to_string(), html.as_bytes()));
        let res: Vec<(String, &[u8])> = resources.iter().map(|(n, d)| (format!("resources/{n}"), &d[..])).collect();
        entries.extend(res);
        for (name, data) in entries {
            zip.start_file(name, opts)?;
            zip.write_all(data)?;
        }
        zip.finish()?;
    }
    std::fs::rename(&tmp, &fmu_path)?;
    Ok(fmu_path)
}

/// Escapes text for XML/HTML content and attribute values.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The FMU's documentation page: the model's own page in the [`PAGE`] frame, its
/// `{{…}}` fields filled from the model description (the variable tables are
/// generated, never written by hand).
fn documentation(
    model_page: &str,
    md: &ModelDescription,
    links: &[(Platform, platforms::Linkage)],
    edition: Edition,
) -> String {
    let plat_name = |p: Platform| match edition {
        Edition::Fmi2 => p.name(),
        Edition::Fmi3 => p.fmi3_name(),
    };
    let template = PAGE.replace("{{MODEL}}", model_page);
    let table = |filter: &dyn Fn(&model_description::ScalarVariable) -> bool| {
        let mut t = String::from("<table>\n<tr><th>name</th><th>unit</th><th>start</th><th>range</th><th>variability</th><th>description</th></tr>\n");
        for v in md.variables.iter().filter(|v| filter(v)) {
            let start = match &v.start {
                Some(Start::Real(x)) => format!("{x}"),
                Some(Start::Integer(i)) => format!("{i}"),
                Some(Start::Boolean(b)) => format!("{b}"),
                Some(Start::String(s)) => esc(s),
                None => String::new(),
            };
            let range = match (v.min, v.max) {
                (None, None) => String::new(),
                (a, b) => format!(
                    "[{}, {}]",
                    a.map_or("−∞".into(), |x| x.to_string()),
                    b.map_or("∞".into(), |x| x.to_string())
                ),
            };
            let var = match v.variability {
                Variability::Tunable => "tunable",
                Variability::Fixed => "fixed",
                Variability::Constant => "constant",
                Variability::Discrete => "discrete",
                Variability::Continuous => "continuous",
            };
            t += &format!(
                "<tr><td><code>{}</code></td><td>{}</td><td>{start}</td><td>{range}</td><td>{var}</td><td>{}</td></tr>\n",
                esc(&v.name),
                esc(v.unit.as_deref().unwrap_or("")),
                esc(&v.description)
            );
        }
        t + "</table>"
    };
    template
        .replace("{{MODEL_NAME}}", &esc(&md.model_name))
        .replace("{{DESCRIPTION}}", &esc(&md.description))
        .replace("{{GUID}}", &esc(&md.guid))
        .replace("{{PLATFORMS}}", &esc(&links.iter().map(|&(p, _)| plat_name(p)).collect::<Vec<_>>().join(", ")))
        .replace(
            "{{LINKAGE}}",
            &links
                .iter()
                .map(|(p, l)| {
                    format!(
                        "<li><code>{}</code>: {}{}</li>",
                        plat_name(*p),
                        esc(&l.needed.join(", ")),
                        if l.min_version.is_empty() {
                            String::new()
                        } else {
                            format!(" (needs {})", esc(&l.min_version))
                        }
                    )
                })
                .collect::<String>(),
        )
        .replace("{{PARAMETERS}}", &table(&|v| v.causality == Causality::Parameter))
        .replace("{{INPUTS}}", &table(&|v| v.causality == Causality::Input))
        .replace("{{OUTPUTS}}", &table(&|v| v.causality == Causality::Output))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each FMU's page, framed and filled: every field replaced, the GUID and every
    /// parameter, input and output named (the tables come from the model description).
    #[test]
    fn every_documentation_field_is_filled() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        for &(_, xml, doc) in FMUS {
            let md = ModelDescription::parse(&std::fs::read_to_string(root.join(xml)).unwrap()).unwrap();
            let model_page = std::fs::read_to_string(root.join(doc)).unwrap();
            let html = documentation(&model_page, &md, &[], Edition::Fmi2);
            assert!(!html.contains("{{"), "{doc}: a field is left: {}", &html[html.find("{{").unwrap()..][..40]);
            assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"), "{doc}");
            assert!(html.contains(&md.guid), "{doc}: no GUID");
            for v in md
                .variables
                .iter()
                .filter(|v| matches!(v.causality, Causality::Parameter | Causality::Input | Causality::Output))
            {
                assert!(html.contains(&format!("<code>{}</code>", esc(&v.name))), "{doc}: {} not listed", v.name);
            }
        }
    }
}
