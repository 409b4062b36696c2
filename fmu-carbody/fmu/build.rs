//! Generates `model_info.rs` (the `MODEL` static the plumbing reads) from
//! `modelDescription/CarBody.xml`, in this crate, where the plumbing is monomorphised.
fn main() {
    model_description::generate_into_out_dir(
        "../../modelDescription/CarBody.xml",
        "model_info.rs",
        model_description::codegen_model_info,
    );
}
