//! SSP 1.0 packages (System Structure and Parameterization): a `.ssp` archive holds
//! `SystemStructure.ssd` (the elements, their FMUs under `resources/`, start values as
//! parameter bindings, the connections) and the FMUs. This reads and writes the subset
//! a system of FMU components needs, and SSP parameter-value files (`.ssv`). Writing
//! and reading live together here so the two cannot drift apart.

use std::{fs::File, io::Read, io::Write, path::Path};

use crate::{
    error::{fail, Error, ErrorKind, Result, ResultExt},
    fmu::{check_archive, Value},
    master::Connection,
};

/// Text for an XML attribute or element.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

pub const SSD: &str = "SystemStructure.ssd";

/// One component of the system: instance name, FMU file inside the package, start values.
#[derive(Clone, Debug)]
pub struct Component {
    pub name: String,
    pub source: String,
    pub parameters: Vec<(String, Value)>,
}

#[derive(Clone, Debug)]
pub struct Ssd {
    pub name: String,
    pub components: Vec<Component>,
    pub connections: Vec<Connection>,
    pub start: f64,
    pub stop: f64,
    /// The communication step the system was made for, s (SSP 1.0 has no field for
    /// it: written as the annotations OSP libcosim and OMSimulator read).
    pub step: Option<f64>,
    /// The `generationTool` written into the SSD (and read back).
    pub generator: String,
}

/// The annotation type and namespace OSP libcosim reads its algorithm from.
pub const OSP: (&str, &str) = ("com.opensimulationplatform", "http://opensimulationplatform.com/SSP/OSPAnnotations");
/// The annotation type and namespace of OMSimulator.
pub const OMS: (&str, &str) =
    ("org.openmodelica", "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd");

/// A connector of a component: name, type element (Real/Integer/Boolean), kind.
pub type Connector = (String, &'static str, &'static str);

/// The connectors of a component in the SSD: every output of its FMU (so that an SSP
/// master can record them) and every connected input.
pub fn connectors_of(ssd: &Ssd, component: &str, fmu: &crate::fmu::Fmu) -> Vec<Connector> {
    use crate::fmu::Kind;
    let ty = |k: Kind| match k {
        Kind::Real => "Real",
        Kind::Boolean => "Boolean",
        _ => "Integer",
    };
    let mut out: Vec<Connector> =
        fmu.outputs().filter(|v| v.kind != Kind::String).map(|v| (v.name.clone(), ty(v.kind), "output")).collect();
    for c in ssd.connections.iter().filter(|c| c.to.0 == component) {
        if let Ok(v) = fmu.var(&c.to.1) {
            out.push((v.name.clone(), ty(v.kind), "input"));
        }
    }
    out
}

/// The SystemStructure.ssd text; `connectors[i]` belongs to `ssd.components[i]`.
pub fn ssd_xml(ssd: &Ssd, connectors: &[Vec<Connector>]) -> String {
    let mut x = String::new();
    x += "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
    x += "<ssd:SystemStructureDescription xmlns:ssc=\"http://ssp-standard.org/SSP1/SystemStructureCommon\" \
          xmlns:ssd=\"http://ssp-standard.org/SSP1/SystemStructureDescription\" \
          xmlns:ssv=\"http://ssp-standard.org/SSP1/SystemStructureParameterValues\" ";
    // The annotations' namespaces on the root: libcosim reads the annotation's
    // children with boost's property tree, where an xmlns attribute on osp:Algorithm
    // would be taken for an algorithm (\"Unknown algorithm: <xmlattr>\").
    if ssd.step.is_some() {
        x += &format!("xmlns:osp=\"{}\" xmlns:oms=\"{}\" ", OSP.1, OMS.1);
    }
    x += &format!("version=\"1.0\" name=\"{}\" generationTool=\"{}\">\n", esc(&ssd.name), esc(&ssd.generator));
    x += &format!("  <ssd:System name=\"{}\">\n    <ssd:Elements>\n", esc(&ssd.name));
    for (c, conns) in ssd.components.iter().zip(connectors) {
        x += &format!(
            "      <ssd:Component name=\"{}\" type=\"application/x-fmu-sharedlibrary\" source=\"{}\">\n        <ssd:Connectors>\n",
            esc(&c.name),
            esc(&c.source)
        );
        for (name, ty, kind) in conns {
            x += &format!(
                "          <ssd:Connector name=\"{}\" kind=\"{kind}\"><ssc:{ty}/></ssd:Connector>\n",
                esc(name)
            );
        }
        x += "        </ssd:Connectors>\n";
        if !c.parameters.is_empty() {
            x += "        <ssd:ParameterBindings>\n          <ssd:ParameterBinding>\n            <ssd:ParameterValues>\n";
            x += &format!(
                "              <ssv:ParameterSet version=\"1.0\" name=\"{}\">\n                <ssv:Parameters>\n",
                esc(&c.name)
            );
            for (n, v) in &c.parameters {
                let val = match v {
                    Value::Real(r) => format!("<ssv:Real value=\"{r:?}\"/>"),
                    Value::Integer(i) => format!("<ssv:Integer value=\"{i}\"/>"),
                    Value::Boolean(b) => format!("<ssv:Boolean value=\"{b}\"/>"),
                    Value::String(t) => format!("<ssv:String value=\"{}\"/>", esc(t)),
                };
                x += &format!("                  <ssv:Parameter name=\"{}\">{val}</ssv:Parameter>\n", esc(n));
            }
            x += "                </ssv:Parameters>\n              </ssv:ParameterSet>\n            </ssd:ParameterValues>\n          </ssd:ParameterBinding>\n        </ssd:ParameterBindings>\n";
        }
        x += "      </ssd:Component>\n";
    }
    x += "    </ssd:Elements>\n    <ssd:Connections>\n";
    for c in &ssd.connections {
        x += &format!(
            "      <ssd:Connection startElement=\"{}\" startConnector=\"{}\" endElement=\"{}\" endConnector=\"{}\"/>\n",
            esc(&c.from.0),
            esc(&c.from.1),
            esc(&c.to.0),
            esc(&c.to.1)
        );
    }
    x += "    </ssd:Connections>\n";
    if let Some(h) = ssd.step {
        // OMSimulator: its fixed-step master, on the system.
        x += &format!(
            "    <ssd:Annotations>\n      <ssc:Annotation type=\"{}\">\n        <oms:Annotations><oms:SimulationInformation><oms:FixedStepMaster description=\"oms-ma\" stepSize=\"{h:?}\"/></oms:SimulationInformation></oms:Annotations>\n      </ssc:Annotation>\n    </ssd:Annotations>\n",
            OMS.0
        );
    }
    x += "  </ssd:System>\n";
    match ssd.step {
        Some(h) => {
            // OSP libcosim: its fixed-step algorithm, on the default experiment.
            x += &format!("  <ssd:DefaultExperiment startTime=\"{:?}\" stopTime=\"{:?}\">\n", ssd.start, ssd.stop);
            x += &format!(
                "    <ssd:Annotations>\n      <ssc:Annotation type=\"{}\">\n        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize=\"{h:?}\"/></osp:Algorithm>\n      </ssc:Annotation>\n    </ssd:Annotations>\n  </ssd:DefaultExperiment>\n",
                OSP.0
            );
        }
        None => x += &format!("  <ssd:DefaultExperiment startTime=\"{:?}\" stopTime=\"{:?}\"/>\n", ssd.start, ssd.stop),
    }
    x += "</ssd:SystemStructureDescription>\n";
    x
}

/// Writes `out` (.ssp): the SSD and the FMUs found in `fmu_dir`, each once.
pub fn write(out: &Path, ssd: &Ssd, fmu_dir: &Path) -> Result<()> {
    let mut zip = zip::ZipWriter::new(File::create(out).with_ctx(|| format!("creating {}", out.display()))?);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .last_modified_time(zip::DateTime::from_date_and_time(2026, 1, 1, 0, 0, 0).unwrap());
    let mut files = Vec::new();
    let mut connectors = Vec::new();
    for c in &ssd.components {
        let Some(file) = Path::new(&c.source).file_name().map(|f| fmu_dir.join(f)) else {
            fail!(ModelDescription, "bad source {}", c.source);
        };
        let fmu = crate::fmu::Fmu::open(&file)?;
        connectors.push(connectors_of(ssd, &c.name, &fmu));
        // Elements of the same FMU share its one copy in the package.
        if !files.iter().any(|(s, _)| *s == c.source) {
            files.push((c.source.clone(), std::fs::read(&file).with_ctx(|| format!("reading {}", file.display()))?));
        }
    }
    zip.start_file(SSD, opts)?;
    zip.write_all(ssd_xml(ssd, &connectors).as_bytes())?;
    for (source, bytes) in files {
        zip.start_file(source, opts)?;
        zip.write_all(&bytes)?;
    }
    zip.finish()?;
    Ok(())
}

fn value_of(p: roxmltree::Node) -> Result<Value> {
    // The first element child is the typed value (<ssv:Real value="…"/> …).
    if let Some(c) = p.children().find(|c| c.is_element()) {
        let Some(v) = c.attribute("value") else { fail!(ModelDescription, "parameter without value") };
        return Ok(match c.tag_name().name() {
            "Real" => Value::Real(v.parse().map_err(|e| bad(format!("bad Real '{v}'"), e))?),
            "Integer" => Value::Integer(v.parse().map_err(|e| bad(format!("bad Integer '{v}'"), e))?),
            "Boolean" => Value::Boolean(match v {
                "true" | "1" => true,
                "false" | "0" => false,
                _ => fail!(ModelDescription, "bad Boolean '{v}'"),
            }),
            "String" => Value::String(v.to_string()),
            t => fail!(ModelDescription, "parameter type {t} is not supported"),
        });
    }
    fail!(ModelDescription, "parameter without a value element")
}

/// A number that does not parse: the message, caused by the parser's.
fn bad(what: String, e: impl std::fmt::Display) -> Error {
    Error::new(ErrorKind::ModelDescription(e.to_string())).context(what)
}

/// Parses an SSP parameter-value file (`.ssv`, SSP 1.0 `ssv:ParameterSet`): every
/// `<ssv:Parameter name="…">` with its Real, Integer or Boolean value, in order.
pub fn parse_ssv(text: &str) -> Result<Vec<(String, Value)>> {
    let doc = roxmltree::Document::parse(text).map_err(|e| xml_error(e, "not XML"))?;
    let root = doc.root_element();
    if root.tag_name().name() != "ParameterSet" {
        fail!(
            ModelDescription,
            "not an SSP parameter-value file: the root element is <{}>, expected <ssv:ParameterSet>",
            root.tag_name().name()
        );
    }
    let mut out = Vec::new();
    for p in root.descendants().filter(|p| p.is_element() && p.tag_name().name() == "Parameter") {
        let line = doc.text_pos_at(p.range().start).row;
        let Some(name) = p.attribute("name") else {
            fail!(ModelDescription, "line {line}: <ssv:Parameter> without a name")
        };
        out.push((name.to_string(), value_of(p).with_ctx(|| format!("line {line}: parameter {name}"))?));
    }
    if out.is_empty() {
        fail!(ModelDescription, "no <ssv:Parameter> in the file");
    }
    Ok(out)
}

/// Parses SystemStructure.ssd (the subset this project writes: one system of FMU
/// components, inline parameter values, component-to-component connections).
pub fn parse_ssd(text: &str) -> Result<Ssd> {
    let doc = roxmltree::Document::parse(text).map_err(|e| xml_error(e, "SystemStructure.ssd is not XML"))?;
    let root = doc.root_element();
    if root.tag_name().name() != "SystemStructureDescription" {
        fail!(ModelDescription, "not an SSD: root element is {}", root.tag_name().name());
    }
    let sys = root
        .children()
        .find(|n| n.has_tag_name("System") || n.tag_name().name() == "System")
        .ok_or_else(|| Error::new(ErrorKind::ModelDescription("SSD has no System".into())))?;
    fn child<'a, 'i>(n: roxmltree::Node<'a, 'i>, name: &str) -> Option<roxmltree::Node<'a, 'i>> {
        n.children().find(|c| c.tag_name().name() == name)
    }
    let mut components = Vec::new();
    if let Some(els) = child(sys, "Elements") {
        for c in els.children().filter(|c| c.tag_name().name() == "Component") {
            let Some(name) = c.attribute("name").map(str::to_string) else {
                fail!(ModelDescription, "component without name")
            };
            let Some(source) = c.attribute("source").map(str::to_string) else {
                fail!(ModelDescription, "component {name} without source")
            };
            let mut parameters = Vec::new();
            for p in c.descendants().filter(|p| p.tag_name().name() == "Parameter") {
                let Some(pn) = p.attribute("name") else { fail!(ModelDescription, "parameter without name in {name}") };
                parameters.push((pn.to_string(), value_of(p).with_ctx(|| format!("{name}.{pn}"))?));
            }
            components.push(Component { name, source, parameters });
        }
    }
    let mut connections = Vec::new();
    if let Some(cs) = child(sys, "Connections") {
        for c in cs.children().filter(|c| c.tag_name().name() == "Connection") {
            let a = |k: &str| {
                c.attribute(k)
                    .map(str::to_string)
                    .ok_or_else(|| Error::new(ErrorKind::ModelDescription(format!("connection without {k}"))))
            };
            connections.push(Connection {
                from: (a("startElement")?, a("startConnector")?),
                to: (a("endElement")?, a("endConnector")?),
            });
        }
    }
    let de = root.children().find(|n| n.tag_name().name() == "DefaultExperiment");
    let time = |k: &str, d: f64| de.and_then(|d| d.attribute(k)).and_then(|v| v.parse().ok()).unwrap_or(d);
    // The step of either annotation (libcosim's, then OMSimulator's).
    let step = root
        .descendants()
        .find(|n| n.tag_name().name() == "FixedStepAlgorithm")
        .and_then(|n| n.attribute("baseStepSize"))
        .or_else(|| {
            root.descendants().find(|n| n.tag_name().name() == "FixedStepMaster").and_then(|n| n.attribute("stepSize"))
        })
        .and_then(|v| v.trim().parse::<f64>().ok())
        .filter(|h| h.is_finite() && *h > 0.0);
    Ok(Ssd {
        name: sys.attribute("name").unwrap_or("system").to_string(),
        components,
        connections,
        start: time("startTime", 0.0),
        stop: time("stopTime", 20.0),
        step,
        generator: root.attribute("generationTool").unwrap_or_default().to_string(),
    })
}

fn xml_error(e: roxmltree::Error, what: &str) -> Error {
    Error::new(ErrorKind::ModelDescription(e.to_string())).context(what)
}

/// An unpacked .ssp: its SSD and the folder with its resources (removed on drop).
pub struct Package {
    pub ssd: Ssd,
    pub dir: tempfile::TempDir,
}

pub fn open(path: &Path) -> Result<Package> {
    (|| -> Result<Package> {
        check_archive(File::open(path)?, SSD)?;
        let dir = tempfile::Builder::new().prefix("cosim-ssp").tempdir()?;
        let mut zip = zip::ZipArchive::new(File::open(path)?)?;
        let mut text = String::new();
        zip.by_name(SSD)
            .map_err(|_| Error::new(ErrorKind::Archive(format!("no {SSD} in the package"))))?
            .read_to_string(&mut text)?;
        zip.extract(dir.path())?;
        let ssd = parse_ssd(&text)?;
        for c in &ssd.components {
            let p = Path::new(&c.source);
            if p.is_absolute() || p.components().any(|c| matches!(c, std::path::Component::ParentDir)) {
                fail!(Archive, "component {} has a source outside the package: {}", c.name, c.source);
            }
        }
        Ok(Package { ssd, dir })
    })()
    .with_ctx(|| format!("cannot open SSP {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two components, a start value of each type, one connection.
    fn system(gain: f64) -> Ssd {
        Ssd {
            name: "Loop".into(),
            components: vec![
                Component {
                    name: "plant".into(),
                    source: "resources/Plant.fmu".into(),
                    parameters: vec![
                        ("k".into(), Value::Real(gain)),
                        ("n".into(), Value::Integer(3)),
                        ("on".into(), Value::Boolean(true)),
                        ("label".into(), Value::String("a <b>".into())),
                    ],
                },
                Component {
                    name: "sensor".into(),
                    source: "resources/Sensor.fmu".into(),
                    parameters: vec![("k".into(), Value::Real(gain))],
                },
            ],
            connections: vec![Connection { from: ("plant".into(), "y".into()), to: ("sensor".into(), "u".into()) }],
            start: 0.0,
            stop: 20.0,
            step: Some(1.0 / 2048.0),
            generator: "cosim tests".into(),
        }
    }

    #[test]
    fn ssd_round_trip() {
        let ssd = system(30.0);
        let conns: Vec<Vec<Connector>> = vec![
            vec![("y".into(), "Real", "output")],
            vec![("u".into(), "Real", "input"), ("alarm".into(), "Boolean", "output")],
        ];
        let back = parse_ssd(&ssd_xml(&ssd, &conns)).unwrap();
        assert_eq!(back.name, "Loop");
        assert_eq!(back.generator, "cosim tests");
        assert_eq!(back.components.len(), 2);
        assert_eq!(back.components[0].source, "resources/Plant.fmu");
        assert_eq!(back.components[0].parameters, ssd.components[0].parameters);
        assert_eq!(back.components[1].parameters, vec![("k".to_string(), Value::Real(30.0))]);
        assert_eq!(back.step, Some(1.0 / 2048.0), "the step annotation reads back");
        let xml = ssd_xml(&ssd, &conns);
        assert!(xml.contains("<osp:FixedStepAlgorithm baseStepSize=\"0.00048828125\"/>"));
        assert!(xml.contains("<oms:FixedStepMaster description=\"oms-ma\" stepSize=\"0.00048828125\"/>"));
        let pairs: Vec<_> = back.connections.iter().map(|c| (c.from.clone(), c.to.clone())).collect();
        assert_eq!(pairs, ssd.connections.iter().map(|c| (c.from.clone(), c.to.clone())).collect::<Vec<_>>());
        assert_eq!((back.start, back.stop), (0.0, 20.0));
    }

    #[test]
    fn ssv_files_are_read_with_their_lines() {
        let ok = r#"<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="v">
  <ssv:Parameters>
    <ssv:Parameter name="plant.m"><ssv:Real value="3200"/></ssv:Parameter>
    <ssv:Parameter name="plant.seed"><ssv:Integer value="4"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>"#;
        assert_eq!(
            parse_ssv(ok).unwrap(),
            vec![("plant.m".to_string(), Value::Real(3200.0)), ("plant.seed".to_string(), Value::Integer(4))]
        );
        let e = parse_ssv(&ok.replace("3200", "heavy")).unwrap_err().report();
        assert!(e.contains("line 3") && e.contains("plant.m") && e.contains("bad Real 'heavy'"), "{e}");
        assert!(matches!(parse_ssv("<a/>").unwrap_err().kind(), ErrorKind::ModelDescription(_)));
    }

    #[test]
    fn bad_ssd_is_refused() {
        assert!(parse_ssd("<a/>").is_err());
        assert!(parse_ssd("not xml").is_err());
        let x =
            ssd_xml(&system(1.0), &[vec![], vec![]]).replace("<ssv:Real value=\"1.0\"/>", "<ssv:Real value=\"fast\"/>");
        let e = parse_ssd(&x).unwrap_err();
        assert!(e.report().starts_with("plant.k: bad Real 'fast'"), "{}", e.report());
    }
}
