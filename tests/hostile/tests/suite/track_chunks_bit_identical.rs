//! The preallocated chunk scratch of `TrackReader` (no allocation in the
//! step) gives the same bits as the original algorithm, which allocated its phasor
//! vectors for every chunk. The original chunk fill is re-implemented here from the
//! public fields of the track, operation for operation.

use bogie_core::track::{fade, Track, TrackReader, TrackSpec};
use std::sync::Arc;

const CHUNK: usize = 1024;
const RESYNC: usize = 256;

/// The original `Components::fill` + `Track::fill_chunk` (the allocating version).
fn reference_chunk(t: &Track, chunk: usize) -> Vec<[f64; 2]> {
    let c = &t.components;
    let n = c.omega.len();
    let dx = t.dx;
    let j0 = t.base_intervals() + chunk * CHUNK;
    let x_start = j0 as f64 * dx;
    let mut out = vec![[0.0; 2]; CHUNK + 1];
    let (mut re, mut im) = (vec![0.0; n], vec![0.0; n]);
    let (mut rot_re, mut rot_im) = (vec![0.0; n], vec![0.0; n]);
    let uw: Vec<f64> = (0..n).map(|k| c.u[k] * c.omega[k]).collect();
    for k in 0..n {
        rot_re[k] = libm::cos(c.omega[k] * dx);
        rot_im[k] = libm::sin(c.omega[k] * dx);
    }
    for (i, o) in out.iter_mut().enumerate() {
        if i % RESYNC == 0 {
            let x = x_start + i as f64 * dx;
            for k in 0..n {
                let arg = c.omega[k] * x + c.phase[k];
                re[k] = libm::cos(arg);
                im[k] = libm::sin(arg);
            }
        }
        let (mut v, mut d) = (0.0, 0.0);
        for k in 0..n {
            v += c.u[k] * re[k];
            d -= uw[k] * im[k];
            let r = re[k] * rot_re[k] - im[k] * rot_im[k];
            im[k] = re[k] * rot_im[k] + im[k] * rot_re[k];
            re[k] = r;
        }
        *o = [v, d];
    }
    for (i, g) in out.iter_mut().enumerate() {
        let (f, df) = fade((j0 + i) as f64 * dx, t.spec.fade_length);
        *g = [t.k_eta * f * g[0], t.k_eta * (f * g[1] + df * g[0])];
    }
    out
}

fn hermite(t: f64, dx: f64, g0: [f64; 2], g1: [f64; 2]) -> f64 {
    let t2 = t * t;
    let t3 = t2 * t;
    (2.0 * t3 - 3.0 * t2 + 1.0) * g0[0]
        + (t3 - 2.0 * t2 + t) * dx * g0[1]
        + (-2.0 * t3 + 3.0 * t2) * g1[0]
        + (t3 - t2) * dx * g1[1]
}

#[test]
fn chunks_beyond_the_track_are_bit_identical_to_the_original_algorithm() {
    for spec in [TrackSpec::paper(1), TrackSpec { length: 150.0, components: 37, ..TrackSpec::paper(-5) }] {
        let t = Arc::new(Track::new(spec).unwrap());
        let mut r = TrackReader::new(t.clone());
        let nb = t.base_intervals();
        let mut checked = 0;
        // Forward, both axles, then jumps back and far ahead (slot reuse).
        let chunks: Vec<usize> = (0..12).chain([3, 0, 500, 7, 7, 8]).collect();
        for c in chunks {
            let reference = reference_chunk(&t, c);
            for i in (0..CHUNK).step_by(37) {
                for frac in [0.0, 0.25, 0.731] {
                    let x = (nb + c * CHUNK + i) as f64 * t.dx + frac * t.dx;
                    let pos = x / t.dx;
                    let j = pos.floor() as usize;
                    let (k, tt) = (j - nb - c * CHUNK, pos - pos.floor());
                    if k >= CHUNK {
                        continue;
                    }
                    let want = hermite(tt, t.dx, reference[k], reference[k + 1]);
                    let got = r.eta(x);
                    assert_eq!(got.to_bits(), want.to_bits(), "chunk {c}, x = {x}: {got} vs {want}");
                    checked += 1;
                }
            }
        }
        assert!(checked > 1000);
    }
}
