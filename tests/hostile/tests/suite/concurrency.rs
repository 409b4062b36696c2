//! 8 threads, each running its own instances of every FMU, give results bit-identical
//! to the same scenarios run one after the other in one thread: instances share no
//! mutable state.

use hostile::fmu::{self, Fmu, Inst, OK};
use hostile::md::Ty;
use hostile::rng::Rng;
use std::sync::Arc;

const STEPS: usize = 4096;

/// A deterministic scenario: inputs changed every 256 steps (values from `seed`),
/// tunable parameters moved half-way; the bits of every Real output after every step,
/// folded (FNV-1a), plus the final outputs.
struct Run {
    inst: Inst,
    rng: Rng,
    hash: u64,
    outs: Vec<u32>,
    buf: Vec<f64>,
    k: usize,
    h: f64,
}

impl Run {
    fn new(f: &Arc<Fmu>, seed: u64) -> Run {
        let inst = f.instantiate(&format!("thread{seed}"), false).expect("instantiate");
        assert_eq!(inst.init(), OK);
        let outs = f.md.real_outputs();
        Run {
            buf: vec![0.0; outs.len()],
            inst,
            rng: Rng::new(seed),
            hash: 0xcbf2_9ce4_8422_2325,
            outs,
            k: 0,
            h: f.md.step_size.unwrap_or(1e-3),
        }
    }

    fn step(&mut self) {
        let md = &self.inst.fmu.md;
        if self.k % 256 == 0 {
            for v in md.vars.iter().filter(|v| v.is_input() && v.ty == Ty::Real) {
                let s = v.start_f64().unwrap_or(0.0);
                let mut x = if s != 0.0 { s * (0.8 + 0.4 * self.rng.unit()) } else { (self.rng.unit() - 0.5) * 1e-3 };
                if let Some(m) = v.min {
                    x = x.max(m);
                }
                if let Some(m) = v.max {
                    x = x.min(m);
                }
                assert_eq!(self.inst.set_real(&[v.vr], &[x]), OK, "{}", v.name);
            }
        }
        if self.k == STEPS / 2 {
            for v in md.vars.iter().filter(|v| v.tunable() && v.ty == Ty::Real) {
                let x = match (v.min, v.max) {
                    (Some(a), Some(b)) => a + (b - a) * self.rng.unit(),
                    _ => v.start_f64().unwrap_or(0.0),
                };
                assert_eq!(self.inst.set_real(&[v.vr], &[x]), OK, "{}", v.name);
            }
        }
        let t = self.k as f64 * self.h;
        assert_eq!(self.inst.step(t, self.h), OK);
        assert_eq!(self.inst.get_real_into(&self.outs, &mut self.buf), OK);
        for x in &self.buf {
            for b in x.to_bits().to_le_bytes() {
                self.hash = (self.hash ^ b as u64).wrapping_mul(0x100_0000_01b3);
            }
        }
        self.k += 1;
    }
}

/// Two instances per FMU, stepped in turn (instances interleaved in one thread too).
fn scenario(fmus: &[Arc<Fmu>], seed: u64) -> Vec<u64> {
    let mut runs: Vec<Run> = fmus.iter().flat_map(|f| [Run::new(f, seed), Run::new(f, seed + 1000)]).collect();
    for _ in 0..STEPS {
        for r in runs.iter_mut() {
            r.step();
        }
    }
    runs.iter().map(|r| r.hash).collect()
}

#[test]
fn eight_threads_bit_identical_to_one() {
    let Some(fmus) = fmu::discover_or_skip("eight_threads_bit_identical_to_one") else { return };
    let t0 = std::time::Instant::now();
    let serial: Vec<Vec<u64>> = (0..8).map(|k| scenario(&fmus, k)).collect();
    let t1 = t0.elapsed();
    let handles: Vec<_> = (0..8u64)
        .map(|k| {
            let f = fmus.clone();
            std::thread::spawn(move || scenario(&f, k))
        })
        .collect();
    let parallel: Vec<Vec<u64>> = handles.into_iter().map(|h| h.join().expect("thread panicked")).collect();
    let t2 = t0.elapsed() - t1;
    eprintln!(
        "concurrency: 8 scenarios × {} FMU(s) × 2 instances × {STEPS} steps: serial {:.2} s, 8 threads {:.2} s; hashes {:x?}",
        fmus.len(),
        t1.as_secs_f64(),
        t2.as_secs_f64(),
        serial.iter().map(|v| v[0]).collect::<Vec<_>>()
    );
    assert_eq!(serial, parallel, "results differ between 8 threads and one thread");
    // Different seeds give different results (the hash is not vacuous).
    assert_ne!(serial[0], serial[1]);
}
