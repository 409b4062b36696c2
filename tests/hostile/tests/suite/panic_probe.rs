//! A panic inside the model is stopped at the C boundary in the cross-built binary.
//!
//! The linux64 binaries are linked by zig, which links its own unwinder (libunwind)
//! statically instead of the system's libgcc_s; Rust's `catch_unwind` in fmi2-slave
//! depends on that unwinder finding the frames of the panicking call. The panic probe
//! is built by `bogie pack --also panic-probe` with the toolchain of the shipped FMUs
//! (see `hostile::probe`).

#[test]
fn panic_in_do_step_is_caught_at_the_c_boundary() {
    let bin = hostile::probe::default_binary();
    match hostile::probe::check(&bin) {
        Ok(msg) => println!("panic probe {}: doStep returned fmi2Fatal, logged {msg:?}; process alive", bin.display()),
        Err(e) => panic!("panic probe {}: {e}", bin.display()),
    }
}
