//! `fmi2DoStep` allocates nothing in steady state (real-time targets).
//!
//! The packed `.so` has its own allocator, invisible from here; so this test links
//! `fmu_bogie` as an rlib into the test binary, whose counting `#[global_allocator]`
//! then sees every allocation the FMU makes. It calls the same `#[no_mangle]` C
//! functions the `.so` exports (the whole path: export wrapper, catch_unwind, state
//! machine, model), resolved by the linker from the rlib.
//!
//! What is allowed (and asserted):
//! - `fmi2DoStep` at a fixed step: no allocation after the first step — within the
//!   synthesised track and beyond `track.length` (the chunk scratch is preallocated);
//! - a new step size: the first step with it may allocate (its discretisation is
//!   computed and cached); alternating between cached step sizes allocates nothing;
//! - a failure-degree change (`fmi2SetReal` of a tunable parameter): the setter
//!   allocates (all-or-nothing copy of the values), and the first `fmi2DoStep` after
//!   it may allocate to rebuild the discretisation (at most a few blocks, counted and
//!   printed); every later step allocates nothing.
//!
//! `fmi2SetReal` of an input and `fmi2GetReal` are measured and printed, not asserted.

use hostile::fmu::{Callbacks, Comp};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ffi::{c_char, c_int, c_void};

// The rlib's exported functions (fmu_bogie is linked: see the `use` below).
use fmu_bogie as _;
extern "C" {
    fn fmi2Instantiate(
        name: *const c_char,
        ty: c_int,
        guid: *const c_char,
        res: *const c_char,
        f: *const Callbacks,
        vis: c_int,
        log: c_int,
    ) -> Comp;
    fn fmi2FreeInstance(c: Comp);
    fn fmi2SetupExperiment(c: Comp, td: c_int, tol: f64, start: f64, sd: c_int, stop: f64) -> c_int;
    fn fmi2EnterInitializationMode(c: Comp) -> c_int;
    fn fmi2ExitInitializationMode(c: Comp) -> c_int;
    fn fmi2DoStep(c: Comp, t: f64, h: f64, np: c_int) -> c_int;
    fn fmi2SetReal(c: Comp, vr: *const u32, n: usize, v: *const f64) -> c_int;
    fn fmi2GetReal(c: Comp, vr: *const u32, n: usize, v: *mut f64) -> c_int;
}

struct Counting;
thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}
// SAFETY: every method forwards its arguments unchanged to the system allocator (the
// counter beside it allocates nothing), so the GlobalAlloc contract is the system's.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        // SAFETY: the caller's GlobalAlloc contract, passed on.
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        // SAFETY: the caller's GlobalAlloc contract, passed on.
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        // SAFETY: the caller's GlobalAlloc contract, passed on (`p` is from this
        // allocator, which is the system's).
        unsafe { System.realloc(p, l, n) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: the caller's GlobalAlloc contract, passed on.
        unsafe { System.dealloc(p, l) }
    }
}
#[global_allocator]
static A: Counting = Counting;

fn allocs() -> u64 {
    ALLOCS.with(|c| c.get())
}

/// A logger that allocates nothing (counts messages only).
static MESSAGES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
unsafe extern "C" fn quiet(
    _: *mut c_void,
    _: *const c_char,
    _: c_int,
    _: *const c_char,
    _: *const c_char,
    _: *const c_char,
) {
    MESSAGES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
}

use bogie_core::variables::vr;
const H: f64 = 1.0 / 2048.0;

struct Fmu {
    c: Comp,
    t: f64,
}

impl Fmu {
    fn new(params: &[(u32, f64)]) -> Fmu {
        let cb = Callbacks {
            logger: Some(quiet),
            allocate: None,
            free: None,
            step_finished: None,
            env: std::ptr::null_mut(),
        };
        let guid = std::ffi::CString::new(bogie_core::variables::MODEL.guid).unwrap();
        // SAFETY: NUL-terminated name and GUID, no resource location, and callbacks the
        // FMU copies in fmi2Instantiate (its logger needs no environment); `c` is the live
        // instance of the calls that follow.
        unsafe {
            let c = fmi2Instantiate(c"alloc".as_ptr(), 1, guid.as_ptr(), std::ptr::null(), &cb, 0, 0);
            assert!(!c.is_null());
            let f = Fmu { c, t: 0.0 };
            assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), 0);
            for &(v, x) in params {
                f.set(v, x);
            }
            assert_eq!(fmi2EnterInitializationMode(c), 0);
            assert_eq!(fmi2ExitInitializationMode(c), 0);
            f
        }
    }
    fn set(&self, v: u32, x: f64) {
        // SAFETY: `self.c` is live (freed only in drop); one value reference, one value.
        assert_eq!(unsafe { fmi2SetReal(self.c, &v, 1, &x) }, 0);
    }
    fn step(&mut self, h: f64) {
        // SAFETY: `self.c` is live (freed only in drop).
        assert_eq!(unsafe { fmi2DoStep(self.c, self.t, h, 1) }, 0);
        self.t += h;
    }
    /// Allocations made by `n` steps of `h`.
    fn count_steps(&mut self, n: usize, h: f64) -> u64 {
        let a0 = allocs();
        for _ in 0..n {
            self.step(h);
        }
        allocs() - a0
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        // SAFETY: `self.c` came from fmi2Instantiate and is freed here once.
        unsafe { fmi2FreeInstance(self.c) }
    }
}

#[test]
fn do_step_allocates_nothing_within_the_track() {
    let mut f = Fmu::new(&[]);
    let first = f.count_steps(1, H);
    let steady = f.count_steps(20 * 2048, H);
    eprintln!("no-alloc: first step {first} allocations, next 20 s at 2048 Hz: {steady}");
    assert_eq!(steady, 0);
}

#[test]
fn do_step_allocates_nothing_beyond_track_length() {
    // A 200 m track at 150 m/s: after 1.3 s the bogie runs on the continued sum,
    // computed in chunks of 1024 grid points (96 m): ~90 chunks in 60 s.
    let mut f = Fmu::new(&[(vr::TRACK_LENGTH, 200.0), (vr::V, 150.0)]);
    f.count_steps(1, H);
    let steady = f.count_steps(60 * 2048, H);
    let mut x = 0.0;
    // SAFETY: `f.c` is live; one value reference, `x` valid for one write.
    unsafe { fmi2GetReal(f.c, &vr::X, 1, &mut x) };
    eprintln!(
        "no-alloc: 60 s at 150 m/s over a 200 m track (x = {x:.0} m, beyond L from x = 200 m): {steady} allocations"
    );
    assert!(x > 8000.0);
    assert_eq!(steady, 0);
}

#[test]
fn cached_step_sizes_allocate_nothing() {
    let mut f = Fmu::new(&[]);
    let first = f.count_steps(1, H) + f.count_steps(1, 2.0 * H) + f.count_steps(1, 1e-3);
    let mut steady = 0;
    for _ in 0..2000 {
        steady += f.count_steps(1, H) + f.count_steps(1, 2.0 * H) + f.count_steps(1, 1e-3);
    }
    eprintln!("no-alloc: three step sizes, first use {first} allocations, 2000 rounds after: {steady}");
    assert_eq!(steady, 0);
}

#[test]
fn failure_degree_tuning_allocates_only_once_per_change() {
    let mut f = Fmu::new(&[]);
    f.count_steps(10, H);
    let (mut set_allocs, mut first_step, mut later) = (0, 0, 0);
    let mut worst_first = 0;
    for k in 1..=50 {
        let a0 = allocs();
        f.set(vr::DAMPER1_FAILURE, (k % 10) as f64 / 10.0);
        f.set(vr::DAMPER2_FAILURE, (k % 7) as f64 / 7.0);
        set_allocs += allocs() - a0;
        let a = f.count_steps(1, H);
        worst_first = worst_first.max(a);
        first_step += a;
        later += f.count_steps(2047, H);
    }
    eprintln!(
        "no-alloc: 50 failure-degree changes: the two fmi2SetReal calls {set_allocs} allocations in all; first fmi2DoStep after each {first_step} in all (at most {worst_first}); the 2047 steps after each: {later}"
    );
    assert_eq!(later, 0, "steps after a tuning change allocated");
    assert!(worst_first <= 8, "the first step after a tuning change allocated {worst_first} blocks");
}

#[test]
fn setting_inputs_and_reading_outputs_measured() {
    let mut f = Fmu::new(&[]);
    f.count_steps(2, H);
    let outs: Vec<u32> = (vr::A_B1..=vr::X).collect();
    let mut buf = vec![0.0; outs.len()];
    let (mut set, mut get, mut step) = (0, 0, 0);
    for k in 0..2048 {
        let a0 = allocs();
        f.set(vr::V, 30.0 + (k % 100) as f64 * 0.1);
        let a1 = allocs();
        step += f.count_steps(1, H);
        let a2 = allocs();
        // SAFETY: `f.c` is live; `buf` has room for the `outs.len()` values.
        unsafe { fmi2GetReal(f.c, outs.as_ptr(), outs.len(), buf.as_mut_ptr()) };
        get += allocs() - a2;
        set += a1 - a0;
    }
    eprintln!("no-alloc: 2048 rounds of fmi2SetReal(V) / fmi2DoStep / fmi2GetReal(17 outputs): {set} / {step} / {get} allocations");
    assert_eq!(step, 0);
}
