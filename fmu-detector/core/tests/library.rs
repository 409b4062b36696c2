//! The detector library against independent computations: the CCC (docs/detector.md, "The CCC at the wheelbase lag")
//! by brute force (O(N·lags) per window, straight from the definition), the band-pass against
//! the analogue Butterworth magnitude, validity, state round trips, cost per sample.

use detector_core::bandpass::{BandPass, Design};
use detector_core::{Config, Detector};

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
    pearson(&x, &y)
}

/// The Pearson coefficient of two equally long series, two-pass (means first).
fn pearson(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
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
    let mut d = Detector::new(cfg, fs, None).unwrap();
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
            let (lo, hi) = detector_core::ccc::search_range(lag, kmax);
            let (kb, cb) =
                (lo..=hi)
                    .map(|k| (k, brute_ccc(&a1, &a2, i, nw, k)))
                    .fold((0, -2.0), |b, x| if x.1 > b.1 { x } else { b });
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
    let mut d = Detector::new(cfg, fs, None).unwrap();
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
    for &(order, lo, hi, fs) in &[
        (2, 0.32, 12.68, 2048.0),
        (4, 0.27, 10.83, 2048.0),
        (3, 1.0, 40.0, 500.0),
        (1, 5.0, 6.0, 100.0),
        (8, 0.2, 8.0, 1024.0),
    ] {
        let d = Design::butterworth(order, lo, hi, fs).unwrap();
        assert_eq!(d.sections.len(), order);
        for i in 1..400 {
            let f = (fs / 2.0) * i as f64 / 400.0 * 0.999;
            let (got, want) = (d.magnitude(f), analogue(order, lo, hi, fs, f));
            assert!(
                (got - want).abs() < 1e-7 * want.max(1e-3),
                "order {order}, {lo}–{hi} Hz at {fs}: |H({f})| = {got}, want {want}"
            );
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
    let c = Config { lambda_min: 120.0, ..Config::default() };
    let e = Detector::new(c, 2048.0, None).unwrap_err();
    assert!(e.contains("lambda_min"), "{e}");
    let c = Config { window: 0.2, ..Config::default() }; // shorter than 1.5·2.5/15 = 0.25 s
    let e = Detector::new(c, 2048.0, None).unwrap_err();
    assert!(e.contains("window"), "{e}");
    assert!(Detector::new(Config::default(), 0.0, None).is_err());
}

#[test]
fn zero_or_low_speed_and_nan_give_invalid_windows_not_panics() {
    let fs = 1024.0;
    let cfg = Config { window: 2.0, update_interval: 0.5, ..Config::default() };
    let (a1, a2) = signals(16 * 1024, 50, 3);
    let mut d = Detector::new(cfg, fs, None).unwrap();
    // A window needs its span, the lags before it and a hop: this long of usable samples.
    let need = d.needed() as f64 / fs;
    assert!(need > 2.0 && need < 3.0, "{need} s");
    // A non-finite sample is a sensor fault of its channel: it clears after
    // CLEAR_BLOCKS clean hops, and the verdict returns once the window is past it.
    let clear = detector_core::health::CLEAR_BLOCKS as f64 * cfg.update_interval;
    let back = 8.0 + clear + cfg.window + 3.0 * cfg.update_interval;
    for i in 0..a1.len() {
        let v = if i < 4 * 1024 { 0.0 } else { 30.0 };
        let x = if i == 8 * 1024 { f64::NAN } else { a1[i] };
        if d.push(x, a2[i], v) {
            let t = i as f64 / fs;
            if t < 4.0 + 2.0 || (8.0..back - 2.0 * cfg.update_interval).contains(&t) {
                assert!(!d.out.valid, "t = {t}: valid without a full usable window");
            }
            if (8.0..8.0 + clear).contains(&t) {
                assert_eq!(d.out.sensor_fault, 1, "t = {t}: a1 gave a NaN");
            }
            if (4.0 + need..8.0).contains(&t) || t > back {
                assert_eq!(d.out.sensor_fault, 0, "t = {t}");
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
    let mut d = Detector::new(cfg, fs, None).unwrap();
    let half = a1.len() / 2;
    for i in 0..half {
        d.push(a1[i], a2[i], v + 1e-3 * i as f64);
    }
    let st = d.save();
    let mut e = Detector::new(cfg, fs, None).unwrap();
    e.load(&st).unwrap();
    assert_eq!(e.save(), st, "a loaded state saves as it was");
    for i in half..a1.len() {
        let v = v + 1e-3 * i as f64;
        assert_eq!(d.push(a1[i], a2[i], v), e.push(a1[i], a2[i], v));
        assert_eq!(d.out.eval.ccc.to_bits(), e.out.eval.ccc.to_bits(), "sample {i}");
        assert_eq!(d.out, e.out);
    }
    assert!(d.out.valid && d.out.windows > 0);
}

/// States saved halfway through the learning phase and after it (with the learned
/// reference) continue bit for bit; a state of another shape, with a non-finite number
/// or counters that disagree is refused and leaves the detector exactly as it was.
#[test]
fn learning_states_continue_and_a_foreign_state_is_refused() {
    let fs = 1024.0;
    // 140 s of learning at one speed: more than the 128 s a speed bin needs.
    let cfg = Config { window: 1.0, update_interval: 0.25, learn_time: 140.0, ..Config::default() };
    let (a1, a2) = signals(160 * 1024, 70, 9);
    let v = 137.0 / 3.6;
    let mut d = Detector::new(cfg, fs, None).unwrap();
    let (mid, after) = (60 * 1024, 150 * 1024);
    let mut saved = Vec::new();
    for i in 0..after {
        if i == mid {
            saved.push((i, d.save()));
        }
        d.push(a1[i], a2[i], v);
    }
    saved.push((after, d.save()));
    let (l0, l1) = (saved[0].1.learning.as_ref().unwrap(), saved[1].1.learning.as_ref().unwrap());
    assert!(!l0.done && l0.bins.bins.iter().any(|m| m.n > 0), "halfway: windows in the bins");
    assert!(l1.done && d.reference().is_some(), "after: a learned reference");
    let mut copies: Vec<(usize, Detector)> = saved
        .iter()
        .map(|(i, st)| {
            let mut e = Detector::new(cfg, fs, None).unwrap();
            e.load(st).unwrap();
            assert_eq!(&e.save(), st, "a loaded state saves as it was");
            (*i, e)
        })
        .collect();
    let mut full = Detector::new(cfg, fs, None).unwrap();
    for i in 0..a1.len() {
        full.push(a1[i], a2[i], v);
        for (from, e) in copies.iter_mut().filter(|(from, _)| *from <= i) {
            e.push(a1[i], a2[i], v);
            assert_eq!(full.out, e.out, "sample {i}, restored at {from}");
        }
    }
    for (from, e) in &copies {
        assert!(e.learning().is_some_and(|l| l.done), "restored at {from}");
        let toml = |d: &Detector| d.reference().map(|r| r.to_toml());
        assert!(toml(e).is_some() && toml(e) == toml(&full), "the learned reference, restored at {from}");
    }

    let e = &mut copies[1].1;
    let untouched = e.clone();
    let st = &saved[1].1;
    let refused = |e: &mut Detector, st: &detector_core::SavedState, says: &str| {
        let err = e.load(st).unwrap_err();
        assert!(err.contains(says), "{err}");
        assert!(*e == untouched, "a refused state ({says}) changed the detector");
    };
    let other = Detector::new(Config { window: 2.0, ..cfg }, fs, None).unwrap().save();
    refused(e, &other, "hop blocks");
    let plain = Detector::new(Config { learn_time: 0.0, ..cfg }, fs, None).unwrap().save();
    refused(e, &plain, "without a learning phase");
    let mut nan = st.clone();
    nan.out.eval.ccc = f64::NAN;
    refused(e, &nan, "the evaluation is not finite");
    let mut bin = st.clone();
    bin.learning.as_mut().unwrap().bins.speed_sum[3] = f64::INFINITY;
    refused(e, &bin, "a learning bin is not finite");
    let mut counts = st.clone();
    counts.n += 256; // a hop more than the window's blocks
    refused(e, &counts, "sample counters disagree");
    let mut band = st.clone();
    band.bandpass[1].pop();
    refused(e, &band, "band-pass of");
    let mut resampler = st.clone();
    resampler.resampler[2] = 1.5; // the next grid point more than Δx ahead
    refused(e, &resampler, "resampler state out of range");
}

/// The shipped references (resources/ of CccDetector.fmu): valid, made for the
/// default parameters of their filter setting, covering the study's speeds, with a
/// healthy CCC like the paper's and failure signatures on the whole grid.
#[test]
fn shipped_references_fit_the_defaults_and_cover_the_speeds() {
    use detector_core::reference::Reference;
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../resources");
    for (file, filter) in
        [(detector_core::reference::SHIPPED, true), (detector_core::reference::SHIPPED_FILTER_OFF, false)]
    {
        let path = dir.join(file);
        let r = Reference::parse(&std::fs::read_to_string(&path).unwrap(), file).unwrap();
        let cfg = Config { filter, ..Config::default() };
        r.check_fits(&cfg).unwrap();
        let (lo, hi) = r.speed_range();
        assert!(lo * 3.6 <= 60.0 && hi * 3.6 >= 190.0, "{file}: {lo}..{hi} m/s");
        for kmh in [80.0, 117.0, 137.0, 160.0] {
            let p = r.at(kmh / 3.6).unwrap();
            assert!(!p.rule && p.n == 11, "{file}: the signature grid of 10 degrees");
            assert!(p.mean[0] > 0.85 && p.mean[0] < 1.0, "healthy CCC {} at {kmh} km/h", p.mean[0]);
            for i in 0..p.n {
                for j in 0..p.n {
                    if (i, j) != (0, 0) {
                        assert!(p.grid[i][j].iter().any(|x| x.abs() > 1e-6), "{file}: zero signature at {i},{j}");
                    }
                }
            }
        }
        assert!(r.at(30.0 / 3.6).is_none() && r.at(250.0 / 3.6).is_none());
    }
}

/// The detector's pipeline with the filter on, written again from its definition:
/// the fixed anti-alias low-pass in time, the channels resampled on distance (linear
/// interpolation at the grid points x_j = j·Δx the train passes), the band-pass by
/// wavelength with the wheel-order notch on distance. Returns the distance samples
/// and the time sample each was made at.
fn distance_pipeline(cfg: &Config, fs: f64, a1: &[f64], a2: &[f64], v: &[f64]) -> (Vec<[f64; 2]>, Vec<usize>) {
    use detector_core::detector::{ANTI_ALIAS_EDGE, ANTI_ALIAS_ORDER, GRID_PER_WHEELBASE, NOTCH_Q};
    let dx = cfg.wheelbase / GRID_PER_WHEELBASE;
    let lp = Design::butterworth_lowpass(ANTI_ALIAS_ORDER, ANTI_ALIAS_EDGE * cfg.v_max / cfg.lambda_min, fs).unwrap();
    let bp = Design::butterworth(cfg.filter_order, 1.0 / cfg.lambda_max, 1.0 / cfg.lambda_min, 1.0 / dx)
        .unwrap()
        .with_notch(1.0 / (std::f64::consts::PI * cfg.wheel_diameter), NOTCH_Q);
    let mut l = [BandPass::new(&lp), BandPass::new(&lp)];
    let mut b = [BandPass::new(&bp), BandPass::new(&bp)];
    let (mut out, mut at) = (Vec::new(), Vec::new());
    let (mut x, mut prev) = (0.0f64, [0.0; 2]);
    let mut next = dx;
    for n in 0..a1.len() {
        let y = [l[0].filter(a1[n]), l[1].filter(a2[n])];
        let x1 = x + v[n] / fs;
        while next <= x1 + 1e-12 * next {
            let f = (next - x) / (x1 - x);
            let z = [prev[0] + f * (y[0] - prev[0]), prev[1] + f * (y[1] - prev[1])];
            out.push([b[0].filter(z[0]), b[1].filter(z[1])]);
            at.push(n);
            next += dx;
        }
        x = x1;
        prev = y;
    }
    (out, at)
}

/// Pearson coefficient of y1[g − k] and y2[g] over the grid points g (every `d`-th
/// distance sample, 1-based numbers j with (j + ⌊d/2⌋) mod d = 0) made at time
/// samples in (end − span, end].
fn brute_distance_ccc(y: &[[f64; 2]], at: &[usize], end: usize, span: usize, d: usize, k: usize) -> f64 {
    let grid: Vec<usize> =
        (0..y.len()).filter(|&j| (j + 1 + d / 2) % d == 0 && at[j] <= end && at[j] + span > end).collect();
    let x: Vec<f64> = grid.iter().map(|&g| y[g - k][0]).collect();
    let z: Vec<f64> = grid.iter().map(|&g| y[g][1]).collect();
    pearson(&x, &z)
}

#[test]
fn the_distance_ccc_is_the_pearson_coefficient_of_the_grid_points() {
    // Filter on: the detector's CCC at τ (the wheelbase: 100 grid samples, no
    // interpolation) is the definition on the grid points of its window, at a steady
    // speed and while the train accelerates at 1.2 m/s², and stays so after a burst of
    // 1e6 has left the window (window sums are never carried over).
    let fs = 2048.0;
    for (v0, accel) in [(137.0 / 3.6, 0.0), (25.0, 1.2)] {
        let cfg = Config { window: 2.0, update_interval: 0.25, ..Config::default() };
        let (mut a1, mut a2) = broadband(14 * 2048, 140, 61);
        for i in 5 * 2048..5 * 2048 + 100 {
            a1[i] *= 1e6;
            a2[i] *= 1e6;
        }
        let v: Vec<f64> = (0..a1.len()).map(|i| v0 + accel * i as f64 / fs).collect();
        let (y, at) = distance_pipeline(&cfg, fs, &a1, &a2, &v);
        let mut d = Detector::new(cfg, fs, None).unwrap();
        let (dx, dec, nb, _) = d.distance_grid().unwrap();
        assert_eq!(dx, cfg.wheelbase / 100.0);
        let (_, _, every) = d.sizes();
        let lag = 100;
        let mut checked = 0;
        for i in 0..a1.len() {
            if d.push(a1[i], a2[i], v[i]) && d.out.valid && i > 10 * 2048 {
                let want = brute_distance_ccc(&y, &at, i, nb * every as usize, dec, lag);
                assert!(
                    (d.out.eval.ccc - want).abs() < 1e-9,
                    "V0 {v0}, a {accel}, at {i}: {} vs {want}",
                    d.out.eval.ccc
                );
                checked += 1;
            }
        }
        assert!(checked >= 8, "only {checked} windows checked");
    }
}

#[test]
fn at_a_steady_speed_the_distance_ccc_is_the_time_ccc() {
    // The same signals band-passed in time (the band at V/λ, the notch at V/(πD): what
    // the filter by wavelength is at a steady speed) and correlated over the window's
    // time samples at τ = wheelbase/V: the distance grid gives the same CCC to 3e-3.
    let fs = 2048.0;
    let mut worst = 0.0f64;
    for (kmh, seed) in [(80.0, 71), (137.0, 72), (200.0, 73)] {
        let v = kmh / 3.6;
        let cfg = Config { window: 4.0, update_interval: 0.25, ..Config::default() };
        let lag = cfg.wheelbase / v * fs;
        let (a1, a2) = broadband(12 * 2048, (0.8 * lag) as usize, seed);
        let design = Design::butterworth(cfg.filter_order, v / cfg.lambda_max, v / cfg.lambda_min, fs)
            .unwrap()
            .with_notch(v / (std::f64::consts::PI * cfg.wheel_diameter), detector_core::detector::NOTCH_Q);
        let (mut f1, mut f2) = (BandPass::new(&design), BandPass::new(&design));
        let (f1, f2): (Vec<f64>, Vec<f64>) =
            (a1.iter().map(|&x| f1.filter(x)).collect(), a2.iter().map(|&x| f2.filter(x)).collect());
        let mut d = Detector::new(cfg, fs, None).unwrap();
        let nw = (cfg.window * fs) as usize;
        for i in 0..a1.len() {
            if d.push(a1[i], a2[i], v) && d.out.valid && i > 8 * 2048 {
                let k0 = lag.floor() as usize;
                let fr = lag - k0 as f64;
                let want = (1.0 - fr) * brute_ccc(&f1, &f2, i, nw, k0) + fr * brute_ccc(&f1, &f2, i, nw, k0 + 1);
                worst = worst.max((d.out.eval.ccc - want).abs());
                assert!((d.out.eval.tau + cfg.wheelbase / v).abs() < 1e-9 * cfg.wheelbase / v);
            }
        }
    }
    println!("distance against time CCC at a steady speed: max |dccc| = {worst:.2e}");
    assert!(worst < 3e-3, "{worst}");
}

#[test]
fn while_the_speed_changes_the_peak_stays_at_the_wheelbase() {
    // One irregularity in distance under both axles (a2 meets it the wheelbase later),
    // the train accelerating from 60 to 150 km/h at 1.2 m/s²: every window's peak lies
    // at the wheelbase (within a grid sample), and its CCC is what a steady speed gives.
    let fs = 2048.0;
    let cfg = Config { window: 4.0, update_interval: 0.5, wheel_diameter: 0.0, ..Config::default() };
    let n = 21 * 2048;
    let (v0, accel) = (60.0 / 3.6, 1.2);
    let v: Vec<f64> = (0..n).map(|i| v0 + accel * i as f64 / fs).collect();
    // η(x): a sum of waves of 3–120 m, sampled where each axle is.
    let waves: Vec<(f64, f64, f64)> = (0..60)
        .map(|k| {
            (
                2.0 * std::f64::consts::PI / (3.0 + 117.0 * (k as f64 / 59.0).powi(2)),
                1.0 + k as f64 % 3.0,
                k as f64 * 0.7,
            )
        })
        .collect();
    let eta = |x: f64| waves.iter().map(|(w, a, p)| a * (w * x + p).cos()).sum::<f64>();
    let (mut a1, mut a2) = (vec![0.0; n], vec![0.0; n]);
    let mut x = 0.0;
    for i in 0..n {
        a1[i] = eta(x + cfg.wheelbase);
        a2[i] = eta(x);
        x += v[i] / fs;
    }
    let mut d = Detector::new(cfg, fs, None).unwrap();
    let mut checked = 0;
    for i in 0..n {
        if d.push(a1[i], a2[i], v[i]) && d.out.valid {
            let o = &d.out;
            assert!(o.speed_change > 0.1, "the speed changes by {} in the window", o.speed_change);
            assert!(
                ((o.eval.tau_peak / o.eval.tau) - 1.0).abs() < 0.01,
                "peak at {} of τ",
                o.eval.tau_peak / o.eval.tau
            );
            assert!(o.eval.ccc > 0.98, "ccc {}", o.eval.ccc);
            checked += 1;
        }
    }
    assert!(checked >= 20);
}

#[test]
fn sum_rate_is_checked_and_sets_the_products_spacing() {
    for bad in [-1.0, f64::NAN, f64::INFINITY, 5.0, 10.0] {
        let c = Config { sum_rate: bad, ..Config::default() };
        let e = Detector::new(c, 2048.0, None).unwrap_err();
        assert!(e.contains("sum_rate"), "{bad}: {e}");
    }
    // Products every λ_min/8 of track (15 grid samples of 2.5 cm), or at every grid
    // sample with sum_rate = 0; the time sums of the filter off take every sample.
    for (rate, d) in [(128.0, 15), (0.0, 1)] {
        let c = Config { sum_rate: rate, ..Config::default() };
        assert_eq!(Detector::new(c, 2048.0, None).unwrap().distance_grid().unwrap().1, d);
    }
    assert!(Detector::new(Config { filter: false, ..Config::default() }, 2048.0, None)
        .unwrap()
        .distance_grid()
        .is_none());
}

/// Broadband test signals with out-of-band content: the AR(2) process of `signals`
/// (a 3 Hz resonance plus white noise up to Nyquist) with a1 leading by `lead`
/// samples, a 60 Hz line and a 13.7 Hz line (near the notch) of different phases.
fn broadband(n: usize, lead: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let (mut a1, mut a2) = signals(n, lead, seed);
    let w = |f: f64, i: usize| 2.0 * std::f64::consts::PI * f * i as f64 / 2048.0;
    for i in 0..n {
        a1[i] += 20.0 * w(60.0, i).sin() + 5.0 * w(13.7, i).cos();
        a2[i] += 20.0 * w(60.0, i).cos() + 5.0 * w(13.7, i).sin();
    }
    (a1, a2)
}

/// Under a speed change a healthy bogie's a2/a1 energy ratio R moves from block to block,
/// and the window's correlation (normalised by its whole energies) is smaller than its
/// blocks' own: by `Shrink::kappa`, which the healthy mean of such a window takes. Checked
/// on 16 blocks of correlated noise, each with correlation 0.9, a1's level and R changing
/// (rms ratio 0.8 → 1.35, as on the light high-speed vehicle from 80 to 140 km/h), against
/// the Pearson coefficient of the whole window.
#[test]
fn a_windows_correlation_shrinks_by_kappa_where_the_energy_ratio_moves() {
    use detector_core::detector::Shrink;
    let mut s = 0x9E37_79B9_7F4A_7C15u64;
    let mut gauss = || {
        let mut u = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (a, b) = (u(), u());
        (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    };
    let c = 0.9;
    let (mut x1, mut x2) = (vec![], vec![]);
    let mut shrink = Shrink::default();
    for b in 0..16 {
        let rms_ratio = 0.8 + 0.55 * b as f64 / 15.0;
        let level = 1.0 + 0.3 * (b as f64 * 0.7).sin();
        let mut q1 = 0.0;
        for _ in 0..20_000 {
            let (u, w) = (gauss(), gauss());
            let a1 = level * u;
            x1.push(a1);
            x2.push(rms_ratio * level * (c * u + (1.0 - c * c).sqrt() * w));
            q1 += a1 * a1;
        }
        shrink.add(q1, rms_ratio * rms_ratio);
    }
    let window = pearson(&x1, &x2);
    let kappa = shrink.kappa();
    assert!(kappa < 0.995 && kappa > 0.98, "κ = {kappa}");
    assert!((window - kappa * c).abs() < 1.5e-3, "window {window} against κ·c {}", kappa * c);
    assert!((window - c).abs() > 5e-3, "the blocks' own {c} is off: window {window}");
    let mut one = Shrink::default();
    (0..4).for_each(|b| one.add(1.0 + b as f64, 1.7));
    assert!((one.kappa() - 1.0).abs() < 1e-15, "one ratio: no shrink");
}
