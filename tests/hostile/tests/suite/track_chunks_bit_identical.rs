//! The preallocated chunk scratch of `TrackReader` (no allocation in the
//! step) gives the same bits as the original algorithm, which allocated its phasor
//! vectors for every chunk: the reader's chunks, read forward, back and far ahead,
//! against `track::reference::fill` (the point-at-a-time synthesis) with the
//! chunk's fade and K_η applied here from the track's public fields.

use bogie_core::track::{fade, hermite, reference, Track, TrackReader, TrackSpec, CHUNK};
use std::sync::Arc;

/// The original `Track::fill_chunk` (the allocating version): the point-at-a-time
/// synthesis from the chunk's first grid point, then the fade and K_η.
fn reference_chunk(t: &Track, chunk: usize) -> Vec<[f64; 2]> {
    let j0 = t.base_intervals() + chunk * CHUNK;
    let mut out = vec![[0.0; 2]; CHUNK + 1];
    reference::fill(&t.components, t.dx, j0 as f64 * t.dx, &mut out);
    for (i, g) in out.iter_mut().enumerate() {
        let (f, df) = fade((j0 + i) as f64 * t.dx, t.spec.fade_length);
        *g = [t.k_eta * f * g[0], t.k_eta * (f * g[1] + df * g[0])];
    }
    out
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
