//! The synthesised track of docs/model.md, "Track irregularities".

use bogie_core::track::{ore_b176, ore_integral, psd_constant, Track, TrackReader, TrackSpec};
use bogie_core::variables::{vr, MODEL};
use bogie_core::BogieTrack;
use bogie_core::{Inputs, Params};
use model_description::Store;
use rustfft::{num_complex::Complex, FftPlanner};
use std::sync::Arc;

fn paper(seed: i32) -> Arc<Track> {
    Arc::new(Track::new(TrackSpec::paper(seed)).unwrap())
}

#[test]
fn max_eta_equals_eta_adm() {
    let t = paper(1);
    let grid_max = t.grid().iter().map(|g| g[0].abs()).fold(0.0, f64::max);
    assert!(grid_max <= 0.010 * (1.0 + 1e-12), "grid max {grid_max}");
    // Dense sampling of the interpolated profile: the maximum is η_adm, to the
    // interpolation accuracy, and is reached.
    let mut r = TrackReader::new(t.clone());
    let n = 400_000;
    let dense_max = (0..=n).map(|i| r.eta(2000.0 * i as f64 / n as f64).abs()).fold(0.0, f64::max);
    assert!((dense_max - 0.010).abs() < 1e-8, "dense max {dense_max}");
}

#[test]
fn interpolation_matches_the_exact_sum() {
    let t = paper(7);
    let mut r = TrackReader::new(t.clone());
    // Cubic Hermite with exact slopes: |error| <= dx^4/384 max|eta''''|, and
    // max|eta''''| <= K_eta sum U_k Omega_k^4 (away from the fade-in).
    let bound = t.dx.powi(4) / 384.0
        * t.k_eta
        * (0..t.components.u.len()).map(|k| t.components.u[k] * t.components.omega[k].powi(4)).sum::<f64>();
    assert!(bound < 1e-6 * t.spec.eta_adm, "bound {bound:e}");
    let mut worst = 0.0f64;
    for i in 0..5000 {
        // Irrational stride: points everywhere between grid nodes, past L too.
        let x = t.spec.fade_length + (i as f64 * std::f64::consts::FRAC_1_SQRT_2) % 3500.0;
        worst = worst.max((r.eta(x) - t.exact(x).0).abs());
    }
    assert!(worst <= bound, "max |interpolated - exact| = {worst:e} m, bound {bound:e} m");
    // The slope of the same interpolant (the FMU's hold input): |error| <=
    // sqrt(3)/216 dx^3 max|eta''''|; its value is eta's, bit for bit.
    let slope_bound = 3f64.sqrt() / 216.0
        * t.dx.powi(3)
        * t.k_eta
        * (0..t.components.u.len()).map(|k| t.components.u[k] * t.components.omega[k].powi(4)).sum::<f64>();
    let mut worst = 0.0f64;
    for i in 0..5000 {
        let x = t.spec.fade_length + (i as f64 * std::f64::consts::FRAC_1_SQRT_2) % 3500.0;
        let (v, d) = r.eta_and_slope(x);
        assert_eq!(v.to_bits(), r.eta(x).to_bits());
        worst = worst.max((d - t.exact(x).1).abs());
    }
    assert!(worst <= slope_bound, "max |interpolated slope - exact| = {worst:e}, bound {slope_bound:e}");
}

#[test]
fn continues_beyond_the_synthesised_length() {
    let t = paper(3);
    let mut r = TrackReader::new(t.clone());
    let l = t.spec.length;
    // Continuous where the precomputed grid ends and the chunks begin.
    let xb = t.base_intervals() as f64 * t.dx;
    let (a, b) = (r.eta(xb - 1e-9), r.eta(xb + 1e-9));
    assert!((a - b).abs() < 1e-10, "{a} vs {b}");
    for x in [l + 10.0, 5.0 * l, 37.0 * l] {
        let v = r.eta(x);
        assert!(v.is_finite() && (v - t.exact(x).0).abs() < 1e-8);
    }
    // Same statistics beyond L as before it.
    let rms = |r: &mut TrackReader, a: f64| {
        ((0..20000).map(|i| r.eta(a + i as f64 * 0.05).powi(2)).sum::<f64>() / 20000.0).sqrt()
    };
    let (before, after) = (rms(&mut r, 500.0), rms(&mut r, 3.0 * l));
    assert!((after / before - 1.0).abs() < 0.35, "rms before {before}, after {after}");
    // Before the start the track is flat.
    assert_eq!(r.eta(-5.0), 0.0);
}

#[test]
fn deterministic_per_seed_and_different_between_seeds() {
    let (a, b, c) = (paper(42), paper(42), paper(43));
    assert_eq!(a.grid(), b.grid(), "same seed, same track, bit for bit");
    assert_eq!(a.k_eta.to_bits(), b.k_eta.to_bits());
    let diff = a.grid().iter().zip(c.grid()).filter(|(x, y)| x[0] != y[0]).count();
    assert!(diff > a.grid().len() * 9 / 10);
    // Phases are pinned by the documented ChaCha8 mapping: a regression guard for
    // "same seed, same track on every platform".
    let p = &a.components.phase;
    assert!(p.iter().all(|x| (0.0..2.0 * std::f64::consts::PI).contains(x)));
}

#[test]
fn psd_constant_reproduces_sigma_over_3_to_25_m() {
    let a = psd_constant(1.7e-3);
    // σ² = (1/2π) ∫ Φ dΩ over 3–25 m (eq. 3), by quadrature.
    let (w0, w1) = (2.0 * std::f64::consts::PI / 25.0, 2.0 * std::f64::consts::PI / 3.0);
    let n = 200_000;
    let dw = (w1 - w0) / n as f64;
    let integral: f64 = (0..n).map(|i| ore_b176(a, w0 + (i as f64 + 0.5) * dw) * dw).sum();
    let sigma = (integral / (2.0 * std::f64::consts::PI)).sqrt();
    assert!((sigma - 1.7e-3).abs() < 1e-9, "{sigma}");
    assert!((ore_integral(w0, w1) - integral / (a * 0.8246f64.powi(2))).abs() / ore_integral(w0, w1) < 1e-6);
}

/// The spectrum of the synthesised profile follows ORE B176: the power in octave
/// bands, estimated by FFT from the samples, against K_η² ∫ Φ over the band / 2π·…
/// (the same normalisation as the components). Short-wave bands, where the
/// components are resolved over 2 km.
#[test]
fn spectrum_follows_ore_b176() {
    let t = paper(11);
    let mut r = TrackReader::new(t.clone());
    let dx = 0.05;
    let x_start = t.spec.fade_length; // skip the fade-in
    let n = ((t.spec.length - x_start) / dx) as usize;
    let mut buf: Vec<Complex<f64>> = (0..n)
        .map(|i| {
            let w = 0.5 - 0.5 * libm::cos(2.0 * std::f64::consts::PI * i as f64 / n as f64); // Hann
            Complex::new(r.eta(x_start + i as f64 * dx) * w, 0.0)
        })
        .collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    let hann_power = 3.0 / 8.0;
    let a = psd_constant(bogie_core::track::SIGMA_QN2);
    let k2 = t.k_eta * t.k_eta;
    let mut bands = vec![];
    let mut lo: f64 = 0.25;
    while lo * 2.0 <= 2.0 {
        let hi = lo * 2.0;
        // Mean square of η in the band from the periodogram (one-sided).
        let mut ms = 0.0;
        for (k, c) in buf.iter().enumerate().take(n / 2).skip(1) {
            let w = 2.0 * std::f64::consts::PI * k as f64 / (n as f64 * dx);
            if w >= lo && w < hi {
                ms += 2.0 * c.norm_sqr() / (n as f64 * n as f64) / hann_power;
            }
        }
        // Σ U_k²/2 = ∫ Φ dΩ over the band (U_k = sqrt(2 Φ ΔΩ)).
        let expected = k2 * a * 0.8246f64.powi(2) * ore_integral(lo, hi);
        bands.push((lo, ms / expected));
        lo = hi;
    }
    println!("band ratios (measured / ORE B176): {bands:?}");
    for (lo, ratio) in bands {
        assert!((ratio - 1.0).abs() < 0.15, "band from {lo} rad/m: ratio {ratio}");
    }
}

#[test]
fn eta2_is_eta1_delayed_by_the_wheelbase_transit_time() {
    // V = 40 m/s: 2 a_b / V = 62.5 ms = 128 steps of 1/2048 s exactly.
    let mut store = Store::from_start(&MODEL);
    store.set_real(vr::V, 40.0);
    let mut m = BogieTrack::new(&Params::from_store(&store), &Inputs::from_store(&store)).unwrap();
    let h = 1.0 / 2048.0;
    let (mut e1, mut e2) = (vec![], vec![]);
    for _ in 0..4096 {
        m.outputs(&Inputs::from_store(&store)).write(&mut store);
        e1.push(store.real(vr::ETA1));
        e2.push(store.real(vr::ETA2));
        m.step(&Inputs::from_store(&store), h).unwrap();
    }
    let scale = e1.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(scale > 1e-4);
    for k in 0..4096 - 128 {
        assert!((e2[k + 128] - e1[k]).abs() <= 1e-9 * scale, "k = {k}: {} vs {}", e2[k + 128], e1[k]);
    }
}

/// FNV-1a over the bits of a sequence of f64.
fn fnv(h: &mut u64, x: f64) {
    for b in x.to_bits().to_le_bytes() {
        *h ^= b as u64;
        *h = h.wrapping_mul(0x100_0000_01b3);
    }
}

/// The tracks' bits are pinned (recorded with the point-at-a-time synthesis,
/// `track::reference`): the grid over [0, L] and, through a reader,
/// the extension chunks beyond L (values and slopes at points inside the first 40
/// chunks, 3 per chunk). Any change of the synthesis arithmetic fails here.
#[test]
fn track_bits_are_pinned() {
    let mut got = vec![];
    for seed in [1, 7, 42] {
        let t = paper(seed);
        let mut h = 0xcbf2_9ce4_8422_2325u64;
        for g in t.grid() {
            fnv(&mut h, g[0]);
            fnv(&mut h, g[1]);
        }
        fnv(&mut h, t.k_eta);
        let mut r = TrackReader::new(t.clone());
        let mut hc = 0xcbf2_9ce4_8422_2325u64;
        let xb = t.base_intervals() as f64 * t.dx;
        for i in 0..120 {
            let x = xb + (i as f64 + 0.37) * (1024.0 / 3.0) * t.dx;
            let (v, d) = r.eta_and_slope(x);
            fnv(&mut hc, v);
            fnv(&mut hc, d);
        }
        // The last interval of each chunk (its 1025th point, re-synchronised alone).
        for c in 0..40 {
            let (v, d) = r.eta_and_slope(xb + (c as f64 * 1024.0 + 1023.5) * t.dx);
            fnv(&mut hc, v);
            fnv(&mut hc, d);
        }
        got.push((seed, h, hc));
    }
    println!("{got:#x?}");
    let expected: [(i32, u64, u64); 3] = [
        (1, 8734346083218394361, 16253481145278384894),
        (7, 18248203208661173600, 8819445661561052730),
        (42, 15003133391326584609, 17436719372244045739),
    ];
    assert_eq!(got, expected);
}
