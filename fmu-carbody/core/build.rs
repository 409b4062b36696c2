//! Generates `variables.rs` (value references, start values, ranges, GUID, and the
//! Params/Inputs/Outputs structs) from `modelDescription/CarBody.xml`, the single
//! source of truth for the interface.
fn main() {
    model_description::generate_into_out_dir(
        "../../modelDescription/CarBody.xml",
        "variables.rs",
        model_description::codegen,
    );
}
