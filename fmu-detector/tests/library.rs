//! The detector library against independent computations: the CCC of SPEC §3 by brute
//! force (O(N·lags) per window, straight from the definition), the band-pass against
//! the analogue Butterworth magnitude, validity, state round trips, cost per sample.

use fmu_detector::bandpass::{BandPass, Design};
use fmu_detector::{Config, Detector};

/// A deterministic test signal: a2 = filtered noise, a1 = the same process 'lead'
/// samples earlier plus independent noise (so the peak is near the lead).
fn signals(n: usize, lead: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut s = seed;
    let mut rnd = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let m = n + lead;
    let mut base = vec![0.0; m];
    let (mut y1, mut y2) = (0.0, 0.0);
    for b in base.iter_mut() {
        // A resonant AR(2) process around a few Hz at 2048 Hz.
        let y = 1.97 * y1 - 0.9704 * y2 + rnd();
        y2 = y1;
        y1 = y;
        *b = y;
    }
    let a1: Vec<f64> = (0..n).map(|i| base[i + lead] + 0.3 * rnd() + 0.1).collect();
    let a2: Vec<f64> = (0..n).map(|i| 0.8 * base[i] + 0.2 * rnd() - 0.05).collect();
    (a1, a2)
}

/// Pearson coefficient of a1[m − k] and a2[m] for m in (end − n, end].
fn brute_ccc(a1: &[f64], a2: &[f64], end: usize, n: usize, k: usize) -> f64 {
    let x: Vec<f64> = (end + 1 - n..=end).map(|m| a1[m - k]).collect();
    let y: Vec<f64> = (end + 1 - n..=end).map(|m| a2[m]).collect();
    let mx = x.iter().sum::<f64>() / n as f64;
    let my = y.iter().sum::<f64>() / n as f64;
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(&y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    sxy / (sxx * syy).sqrt()
}

fn raw_config(window: f64) -> Config {
    Config { filter: false, window, update_interval: 0.25, ..Config::default() }
}

#[test]
fn ccc_equals_brute_force_definition() {
    let fs = 2048.0;
    let v = 137.0 / 3.6;
    let cfg = raw_config(2.0);
    let lag = cfg.wheelbase / v * fs; // 134.5 samples
    let (a1, a2) = signals(6 * 2048, lag.round() as usize + 3, 7);
    let mut d = Detector::with_reference(cfg, fs, None).unwrap();
    let (nw, kmax, _) = d.sizes();
    let mut checked = 0;
    for i in 0..a1.len() {
        if d.push(a1[i], a2[i], v) && d.out.valid {
            let k0 = lag.floor() as usize;
            let f = lag - k0 as f64;
            let want = (1.0 - f) * brute_ccc(&a1, &a2, i, nw, k0) + f * brute_ccc(&a1, &a2, i, nw, k0 + 1);
            let got = d.out.eval.ccc;
            assert!((got - want).abs() < 1e-9, "window ending at {i}: {got} vs {want}");
            assert!((d.out.eval.tau + lag / fs).abs() < 1e-15);
            // Peak: at least the best integer lag in the range, and near it.
            let (lo, hi) = fmu_detector::ccc::search_range(lag, kmax);
            let (kb, cb) = (lo..=hi).map(|k| (k, brute_ccc(&a1, &a2, i, nw, k))).fold((0, -2.0), |b, x| if x.1 > b.1 { x } else { b });
            assert!(d.out.eval.ccc_peak >= cb - 1e-9, "peak {} below the best integer lag {cb}", d.out.eval.ccc_peak);
            assert!(d.out.eval.ccc_peak <= cb + 1e-3);
            assert!((-d.out.eval.tau_peak * fs - kb as f64).abs() <= 0.5 + 1e-9);
            // RMS over the window.
            let rms2 = ((i + 1 - nw..=i).map(|m| a2[m] * a2[m]).sum::<f64>() / nw as f64).sqrt();
            assert!((d.out.eval.rms2 - rms2).abs() < 1e-9 * rms2);
            checked += 1;
        }
    }
    assert!(checked >= 10, "only {checked} windows checked");
}

#[test]
fn sums_do_not_drift_after_a_huge_transient() {
    // A burst of 1e6 m/s² leaves no residue in the sliding sums once it has left the
    // window: the shadow re-summation replaces the running sums.
    let fs = 512.0;
    let v = 30.0;
    let cfg = raw_config(1.0);
    let (mut a1, mut a2) = signals(40 * 512, 40, 11);
    for i in 1000..1100 {
        a1[i] *= 1e6;
        a2[i] *= 1e6;
    }
    let mut d = Detector::with_reference(cfg, fs, None).unwrap();
    let (nw, _, _) = d.sizes();
    let lag = cfg.wheelbase / v * fs;
    let mut worst: f64 = 0.0;
    for i in 0..a1.len() {
        if d.push(a1[i], a2[i], v) && d.out.valid && i > 1100 + 3 * nw {
            let k0 = lag.floor() as usize;
            let f = lag - k0 as f64;
            let want = (1.0 - f) * brute_ccc(&a1, &a2, i, nw, k0) + f * brute_ccc(&a1, &a2, i, nw, k0 + 1);
            worst = worst.max((d.out.eval.ccc - want).abs());
        }
    }
    assert!(worst < 1e-9, "CCC error {worst} after the transient");
}

/// |H|² of the analogue Butterworth band-pass at the pre-warped frequency: the digital
/// design must equal it exactly (bilinear transform).
fn analogue(order: usize, f_lo: f64, f_hi: f64, fs: f64, f: f64) -> f64 {
    let w = |f: f64| 2.0 * fs * (std::f64::consts::PI * f / fs).tan();
    let (wl, wh, om) = (w(f_lo), w(f_hi), w(f));
    let x = (om * om - wl * wh) / (om * (wh - wl));
    (1.0 / (1.0 + x.powi(2 * order as i32))).sqrt()
}

#[test]
fn bandpass_matches_the_analogue_butterworth() {
    for &(order, lo, hi, fs) in &[(2, 0.32, 12.68, 2048.0), (4, 0.27, 10.83, 2048.0), (3, 1.0, 40.0, 500.0), (1, 5.0, 6.0, 100.0), (8, 0.2, 8.0, 1024.0)] {
        let d = Design::butterworth(order, lo, hi, fs).unwrap();
        assert_eq!(d.sections.len(), order);
        for i in 1..400 {
            let f = (fs / 2.0) * i as f64 / 400.0 * 0.999;
            let (got, want) = (d.magnitude(f), analogue(order, lo, hi, fs, f));
            assert!((got - want).abs() < 1e-7 * want.max(1e-3), "order {order}, {lo}–{hi} Hz at {fs}: |H({f})| = {got}, want {want}");
        }
        assert!((d.magnitude(lo) - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-9);
        assert!((d.magnitude(hi) - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-9);
    }
}

#[test]
fn bandpass_time_response_matches_its_frequency_response() {
    // A sine at f through the cascade settles to amplitude |H(f)|.
    let fs = 2048.0;
    let d = Design::butterworth(4, 0.32, 12.68, fs).unwrap();
    for &f in &[0.5, 2.0, 6.0, 12.0, 20.0] {
        let mut bp = BandPass::new(&d);
        let n = (40.0 * fs) as usize;
        let mut peak: f64 = 0.0;
        for i in 0..n {
            let y = bp.filter((2.0 * std::f64::consts::PI * f * i as f64 / fs).sin());
            if i > n / 2 {
                peak = peak.max(y.abs());
            }
        }
        assert!((peak - d.magnitude(f)).abs() < 2e-3, "{f} Hz: amplitude {peak} vs |H| {}", d.magnitude(f));
    }
}

#[test]
fn bad_parameters_are_refused_with_a_message() {
    let mut c = Config::default();
    c.lambda_min = 120.0;
    let e = Detector::new(c, 2048.0).unwrap_err();
    assert!(e.contains("lambda_min"), "{e}");
    let mut c = Config::default();
    c.window = 0.2; // shorter than 1.5·2.5/15 = 0.25 s
    let e = Detector::new(c, 2048.0).unwrap_err();
    assert!(e.contains("window"), "{e}");
    assert!(Detector::new(Config::default(), 0.0).is_err());
}

#[test]
fn zero_or_low_speed_and_nan_give_invalid_windows_not_panics() {
    let fs = 1024.0;
    let cfg = Config { window: 2.0, update_interval: 0.5, ..Config::default() };
    let (a1, a2) = signals(12 * 1024, 50, 3);
    let mut d = Detector::with_reference(cfg, fs, None).unwrap();
    for i in 0..a1.len() {
        let v = if i < 4 * 1024 { 0.0 } else { 30.0 };
        let (x, y) = if i == 8 * 1024 { (f64::NAN, 1.0) } else { (a1[i], a2[i]) };
        if d.push(x, y, v) {
            let t = i as f64 / fs;
            if t < 4.0 + 2.0 || (8.0..8.0 + 2.0).contains(&t) {
                assert!(!d.out.valid, "t = {t}: valid without a full usable window");
            }
            if (7.0..8.0).contains(&t) || t > 10.5 {
                assert!(d.out.valid, "t = {t}: should be valid again");
                assert!(d.out.eval.ccc.is_finite());
            }
        }
    }
}

#[test]
fn save_and_load_continue_bit_for_bit() {
    let fs = 2048.0;
    let cfg = Config { window: 2.0, update_interval: 0.25, ..Config::default() };
    let (a1, a2) = signals(8 * 2048, 140, 5);
    let v = 38.0;
    let mut d = Detector::new(cfg, fs).unwrap();
    let half = a1.len() / 2;
    for i in 0..half {
        d.push(a1[i], a2[i], v + 1e-3 * i as f64);
    }
    let (mut f, mut u) = (Vec::new(), Vec::new());
    d.save(&mut f, &mut u);
    let mut e = Detector::new(cfg, fs).unwrap();
    e.load(&f, &u).unwrap();
    for i in half..a1.len() {
        let v = v + 1e-3 * i as f64;
        assert_eq!(d.push(a1[i], a2[i], v), e.push(a1[i], a2[i], v));
        assert_eq!(d.out.eval.ccc.to_bits(), e.out.eval.ccc.to_bits(), "sample {i}");
        assert_eq!(d.out, e.out);
    }
    assert!(d.out.valid && d.out.windows > 0);
}

#[test]
fn cost_per_sample_does_not_grow_with_the_window() {
    // Same lag range, windows of 2 s and 16 s: the per-sample work is O(lags).
    let fs = 2048.0;
    let (a1, a2) = signals(40 * 2048, 140, 9);
    let time = |window: f64| {
        let cfg = Config { window, ..Config::default() };
        let mut best = f64::INFINITY;
        for _ in 0..3 {
            let mut d = Detector::new(cfg, fs).unwrap();
            let t0 = std::time::Instant::now();
            for i in 0..a1.len() {
                d.push(a1[i], a2[i], 38.0);
            }
            best = best.min(t0.elapsed().as_secs_f64() / a1.len() as f64);
            assert!(d.out.windows > 0);
        }
        best
    };
    let (t2, t16) = (time(2.0), time(16.0));
    println!("detector cost per sample (filter on, lags 0..{}): window 2 s {:.0} ns, 16 s {:.0} ns",
        Detector::new(Config::default(), fs).unwrap().sizes().1, t2 * 1e9, t16 * 1e9);
    assert!(t16 < 3.0 * t2, "16 s window costs {t16:e} s/sample against {t2:e} for 2 s");
}

#[test]
fn builtin_reference_covers_the_speeds_for_both_filter_settings() {
    let r = fmu_detector::reference::Reference::builtin();
    for filtered in [true, false] {
        let (lo, hi) = r.speed_range(filtered).expect("reference rows");
        assert!(lo * 3.6 <= 80.0 + 1e-9 && hi * 3.6 >= 160.0 - 1e-9, "{filtered}: {lo}..{hi} m/s");
        for kmh in [80.0, 117.0, 137.0, 160.0] {
            let p = r.at(filtered, kmh / 3.6, 8.0).unwrap();
            // Σ is positive definite and the failure directions are not zero.
            assert!(fmu_detector::verdict::solve_spd(&p.cov, &[1.0; 4]).is_some());
            assert!(p.dir.iter().flatten().all(|d| d.iter().any(|x| x.abs() > 1e-6)));
            assert!(p.mean[0] > 0.8 && p.mean[0] < 1.0, "healthy CCC {} at {kmh} km/h", p.mean[0]);
        }
    }
}
