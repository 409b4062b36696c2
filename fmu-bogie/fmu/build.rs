//! Generates `model_info.rs` (the `MODEL` static the plumbing reads) from
//! `modelDescription/BogieTrack.xml`, in this crate, where the plumbing is monomorphised.
use std::{env, fs, path::PathBuf};

fn main() {
    let xml_path = PathBuf::from(env::var("CARGO_MANIFEST_DIR").unwrap()).join("../../modelDescription/BogieTrack.xml");
    println!("cargo:rerun-if-changed={}", xml_path.display());
    let xml = fs::read_to_string(&xml_path).unwrap_or_else(|e| panic!("reading {}: {e}", xml_path.display()));
    let code = model_description::codegen_model_info(&xml).unwrap_or_else(|e| panic!("{}: {e}", xml_path.display()));
    fs::write(PathBuf::from(env::var("OUT_DIR").unwrap()).join("model_info.rs"), code).unwrap();
}
