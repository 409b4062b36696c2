//! Generates `variables.rs` from Probe.xml, as the real FMUs do from theirs.
use std::{env, fs, path::PathBuf};

fn main() {
    let xml_path = PathBuf::from(env::var("CARGO_MANIFEST_DIR").unwrap()).join("Probe.xml");
    println!("cargo:rerun-if-changed={}", xml_path.display());
    let xml = fs::read_to_string(&xml_path).unwrap();
    let code = model_description::codegen(&xml).unwrap_or_else(|e| panic!("{}: {e}", xml_path.display()));
    fs::write(PathBuf::from(env::var("OUT_DIR").unwrap()).join("variables.rs"), code).unwrap();
}
