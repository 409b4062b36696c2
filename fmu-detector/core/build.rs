//! Generates `variables.rs` (value references, start values, ranges, GUID) from
//! `modelDescription/CccDetector.xml`, the single source of truth for the interface.
use std::{env, fs, path::PathBuf};

fn main() {
    let dir = PathBuf::from(env::var("CARGO_MANIFEST_DIR").unwrap());
    let xml_path = dir.join("../../modelDescription/CccDetector.xml");
    println!("cargo:rerun-if-changed={}", xml_path.display());
    let xml = fs::read_to_string(&xml_path).unwrap_or_else(|e| panic!("reading {}: {e}", xml_path.display()));
    let code = model_description::codegen(&xml).unwrap_or_else(|e| panic!("{}: {e}", xml_path.display()));
    fs::write(PathBuf::from(env::var("OUT_DIR").unwrap()).join("variables.rs"), code).unwrap();
}
