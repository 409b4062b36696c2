//! Packing FMUs: build the cdylib for every platform, check what each links against,
//! write the archive (the platforms and their builds: [`crate::platforms`]).

use anyhow::{Context, Result};
use model_description::{Causality, ModelDescription, Start, Variability};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The FMUs of this workspace: (crate, model description, the model's own
/// documentation, put in [`PAGE`]).
pub const FMUS: &[(&str, &str, &str)] = &[
    ("fmu-bogie", "modelDescription/BogieTrack.xml", "fmu-bogie/doc/model.html"),
    ("fmu-detector", "modelDescription/CccDetector.xml", "fmu-detector/doc/model.html"),
];

/// The frame of every FMU's `documentation/index.html`: head, title, description,
/// platforms and what each binary links against; the model's own page goes at
/// `{{MODEL}}`, then [`documentation`] fills the `{{…}}` fields.
const PAGE: &str = include_str!("fmu-page.html");

use crate::platforms::{self, Platform};

#[derive(clap::Args)]
pub struct PackArgs {
    /// Output folder (default: <target>/fmu).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Use already built binaries instead of building them.
    #[arg(long)]
    no_build: bool,
    /// Ship this reference file in CccDetector.fmu instead of the default one (as
    /// resources/reference.toml, or reference-filter-off.toml if it was made for
    /// filter = false).
    #[arg(long)]
    reference: Option<PathBuf>,
    /// The platforms each .fmu carries, comma-separated (default: all of them).
    #[arg(long, default_value = "linux64,win64,darwin64")]
    platforms: String,
    /// Further crates to build with the same cross toolchains (not packed; tests use it).
    #[arg(long, hide = true)]
    also: Vec<String>,
    /// Programs to build for win64 as well (tests run them under Wine).
    #[arg(long, hide = true)]
    win64_bins: Vec<String>,
}

/// The files of `<crate>/resources/` (sorted), packed under the FMU's `resources/`.
fn resources_of(krate_dir: &Path) -> Result<Vec<(String, Vec<u8>)>> {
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

/// Reads and checks a reference file for shipping: its resource name (by its filter
/// setting) and bytes.
fn shipped_reference(path: &Path) -> Result<(String, Vec<u8>)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let r = detector_core::reference::Reference::parse(&text, &path.display().to_string())
        .map_err(|e| anyhow::anyhow!(e))?;
    let name = if r.file.made_for.filter {
        detector_core::reference::SHIPPED
    } else {
        detector_core::reference::SHIPPED_FILTER_OFF
    };
    Ok((name.to_string(), text.into_bytes()))
}

/// Writes `out`: the packed CccDetector.fmu (of `bogie pack`) with `reference` as its
/// shipped reference (what a supplier ships for a customer's vehicle).
pub fn detector_with_reference(reference: &Path, out: &Path) -> Result<()> {
    let src = target_dir().join("fmu").join("CccDetector.fmu");
    let (name, bytes) = shipped_reference(reference)?;
    let entry = format!("resources/{name}");
    let mut zin = zip::ZipArchive::new(
        std::fs::File::open(&src).with_context(|| format!("reading {} (run `bogie pack` first)", src.display()))?,
    )?;
    let tmp = out.with_extension("fmu.tmp");
    {
        let mut zout =
            zip::ZipWriter::new(std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?);
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default())
            .unix_permissions(0o644);
        for i in 0..zin.len() {
            let mut f = zin.by_index(i)?;
            let n = f.name()?.to_string();
            if n == entry {
                continue;
            }
            let mut data = Vec::new();
            std::io::Read::read_to_end(&mut f, &mut data)?;
            zout.start_file(n, opts)?;
            zout.write_all(&data)?;
        }
        zout.start_file(entry, opts)?;
        zout.write_all(&bytes)?;
        zout.finish()?;
    }
    std::fs::rename(&tmp, out)?;
    Ok(())
}

pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).ancestors().nth(2).unwrap().to_path_buf()
}

pub fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR").map(PathBuf::from).unwrap_or_else(|| workspace_root().join("target"))
}

/// The folder of the packed FMUs: `given`, else `<target>/fmu`.
pub fn fmu_dir(given: Option<&Path>) -> Result<PathBuf> {
    Ok(given.map(Path::to_path_buf).unwrap_or_else(|| target_dir().join("fmu")))
}

pub fn run(args: &PackArgs) -> Result<()> {
    let root = workspace_root();
    let out = args.out.clone().unwrap_or_else(|| target_dir().join("fmu"));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let t0 = Instant::now();
    let plats = platforms::parse_list(&args.platforms)?;
    if !args.no_build {
        platforms::preflight(&plats)?;
        let mut crates: Vec<(String, String)> = Vec::new();
        for (krate, xml, _) in FMUS {
            crates.push((krate.to_string(), model_identifier(&root.join(xml))?));
        }
        crates.extend(args.also.iter().map(|k| (k.clone(), k.clone())));
        let crates: Vec<(&str, &str)> = crates.iter().map(|(k, i)| (k.as_str(), i.as_str())).collect();
        for &p in &plats {
            let secs = platforms::build(p, &crates, "--lib")?;
            println!("built {} ({}) in {secs:.1} s", p.name(), p.cargo_target());
        }
        if !args.win64_bins.is_empty() {
            let bins: Vec<(&str, &str)> = args.win64_bins.iter().map(|b| (b.as_str(), b.as_str())).collect();
            let secs = platforms::build(Platform::Win64, &bins, "--bins")?;
            println!("built {} for win64 in {secs:.1} s", args.win64_bins.join(", "));
        }
    }
    let t_build = t0.elapsed();
    for (krate, xml, doc) in FMUS {
        let t1 = Instant::now();
        let mut resources = resources_of(&root.join(krate))?;
        if let (Some(r), "fmu-detector") = (&args.reference, *krate) {
            let (name, bytes) = shipped_reference(r)?;
            resources.retain(|(n, _)| *n != name);
            resources.push((name, bytes));
        }
        let path = pack_one(krate, &root.join(xml), &root.join(doc), &out, &plats, &resources)?;
        let size = std::fs::metadata(&path)?.len();
        println!(
            "packed {} ({:.1} KiB, {}) in {:.2} s (+ build {:.1} s)",
            path.display(),
            size as f64 / 1024.0,
            plats.iter().map(|p| p.name()).collect::<Vec<_>>().join(", "),
            t1.elapsed().as_secs_f64(),
            t_build.as_secs_f64()
        );
    }
    // The monitoring system as an SSP 1.0 package: both FMUs, their connections and
    // start values, for any SSP-capable master.
    let ssp_path = out.join("BogieMonitoring.ssp");
    let system = monitoring::ssd::monitoring_system(bogie_core::variables::start::V);
    let missing: Vec<_> = system
        .components
        .iter()
        .map(|c| out.join(Path::new(&c.source).file_name().unwrap()))
        .filter(|p| !p.exists())
        .collect();
    if missing.is_empty() {
        cosim::ssp::write(&ssp_path, &system, &out)?;
        println!("packed {} (SystemStructure.ssd + both FMUs)", ssp_path.display());
    } else {
        println!("not packing {}: {} missing", ssp_path.display(), missing[0].display());
    }
    Ok(())
}

fn model_identifier(xml_path: &Path) -> Result<String> {
    let xml = std::fs::read_to_string(xml_path).with_context(|| format!("reading {}", xml_path.display()))?;
    let md = ModelDescription::parse(&xml).map_err(|e| anyhow::anyhow!("{}: {e}", xml_path.display()))?;
    md.cs_model_identifier.context("no CoSimulation modelIdentifier")
}

fn pack_one(
    krate: &str,
    xml_path: &Path,
    doc_path: &Path,
    out: &Path,
    plats: &[Platform],
    resources: &[(String, Vec<u8>)],
) -> Result<PathBuf> {
    let xml = std::fs::read_to_string(xml_path).with_context(|| format!("reading {}", xml_path.display()))?;
    let md = ModelDescription::parse(&xml).map_err(|e| anyhow::anyhow!("{}: {e}", xml_path.display()))?;
    md.check().map_err(|e| anyhow::anyhow!("{}: {e}", xml_path.display()))?;
    let id = md.cs_model_identifier.clone().context("no CoSimulation modelIdentifier")?;
    // Every binary is checked (format, dependencies, glibc / macOS version, exports, no
    // platform libm) before anything is written.
    let mut binaries = Vec::new();
    let mut links = Vec::new();
    for &p in plats {
        let path = p.artifact(krate);
        let bin = std::fs::read(&path).with_context(|| {
            format!("reading {} (build it first: bogie pack --platforms {})", path.display(), p.name())
        })?;
        let link = platforms::check(p, &bin, &id).with_context(|| format!("{}", path.display()))?;
        binaries.push((p.archive_path(&id), bin));
        links.push((p, link));
    }
    let model_page = std::fs::read_to_string(doc_path).with_context(|| format!("reading {}", doc_path.display()))?;
    let html = documentation(&model_page, &md, &links);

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
fn documentation(model_page: &str, md: &ModelDescription, links: &[(Platform, platforms::Linkage)]) -> String {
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
        .replace("{{PLATFORMS}}", &esc(&links.iter().map(|(p, _)| p.name()).collect::<Vec<_>>().join(", ")))
        .replace(
            "{{LINKAGE}}",
            &links
                .iter()
                .map(|(p, l)| {
                    format!(
                        "<li><code>{}</code>: {}{}</li>",
                        p.name(),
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
            let html = documentation(&model_page, &md, &[]);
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
