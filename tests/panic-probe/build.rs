//! Generates `variables.rs` from Probe.xml, as the real FMUs do from theirs.
fn main() {
    model_description::generate_into_out_dir("Probe.xml", "variables.rs", model_description::codegen);
}
