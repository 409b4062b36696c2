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
    let (a1, a2) = signals(12 * 1024, 50, 3);
    let mut d = Detector::new(cfg, fs, None).unwrap();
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
    refused(e, &other, "window sums");
    let plain = Detector::new(Config { learn_time: 0.0, ..cfg }, fs, None).unwrap().save();
    refused(e, &plain, "without a learning phase");
    let mut nan = st.clone();
    nan.out.eval.ccc = f64::NAN;
    refused(e, &nan, "the evaluation is not finite");
    let mut bin = st.clone();
    bin.learning.as_mut().unwrap().bins.speed_sum[3] = f64::INFINITY;
    refused(e, &bin, "a learning bin is not finite");
    let mut counts = st.clone();
    counts.n += 1;
    refused(e, &counts, "sample counters disagree");
    let mut band = st.clone();
    band.bandpass[1].pop();
    refused(e, &band, "band-pass of");
    let mut design = st.clone();
    design.v_design = 1e6; // no band-pass below Nyquist: refused before anything changed
    refused(e, &design, "not below the Nyquist frequency");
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

/// Outputs of the full-rate detector before the products were decimated,
/// recorded from that version: (sample index, [ccc, tau, ccc_peak, tau_peak, rms1,
/// rms2, asym]) for every valid window of `golden_run`.
const FULL_RATE_GOLDEN: &[(usize, [f64; 7])] = &[
    (
        9215,
        [
            0.9979775413193825,
            -0.06775085681015204,
            0.9981358688218658,
            -0.06830440211436213,
            52.974259488127466,
            42.01497378548368,
            0.013655594646255875,
        ],
    ),
    (
        10239,
        [
            0.9978235256057528,
            -0.06756774590304557,
            0.9980847126736668,
            -0.06829496839533618,
            53.81436947309946,
            41.8828992163965,
            0.017597131438722435,
        ],
    ),
    (
        11263,
        [
            0.9976043663049803,
            -0.06738562211933045,
            0.9979071836175867,
            -0.06824639286746596,
            55.04486214105467,
            42.77966675102625,
            0.026106193644808595,
        ],
    ),
    (
        12287,
        [
            0.9973034030400927,
            -0.06720447749831333,
            0.9977981766844806,
            -0.0682400240372018,
            57.46589572850609,
            45.85950344527533,
            0.027543993819741486,
        ],
    ),
    (
        13311,
        [
            0.997377252325135,
            -0.06702430416467034,
            0.9981065737800067,
            -0.06826211455968,
            60.98073422253682,
            48.91220331064995,
            0.03450573054502193,
        ],
    ),
    (
        14335,
        [
            0.9969980082832958,
            -0.06684509432730595,
            0.9979559308372677,
            -0.06825145770036083,
            60.27715487361386,
            47.38446485636423,
            0.03955160986766859,
        ],
    ),
    (
        15359,
        [
            0.9974407899100611,
            -0.06666684027822989,
            0.9985571407070413,
            -0.06826570398472034,
            61.328236043405475,
            48.94798899647181,
            0.04170201125148032,
        ],
    ),
    (
        16383,
        [
            0.9973552288613599,
            -0.06648953439145193,
            0.9987137940768497,
            -0.06828416085093071,
            63.70388562616507,
            51.09380058359509,
            0.04502330307320879,
        ],
    ),
    (
        17407,
        [
            0.9976787813583226,
            -0.06631316912189449,
            0.9992373378074665,
            -0.06823606642837125,
            63.43715494964436,
            50.10682397661354,
            0.049607892499489936,
        ],
    ),
    (
        18431,
        [
            0.9973099852764069,
            -0.06613773700432221,
            0.9992192173184213,
            -0.0682747137926695,
            63.972234015012845,
            51.325252732799704,
            0.05383280078660324,
        ],
    ),
    (
        19455,
        [
            0.9970934635923636,
            -0.06596323065228875,
            0.9992591750423508,
            -0.06828927458238698,
            63.10265987127285,
            51.274423879397894,
            0.05092769545345888,
        ],
    ),
    (
        20479,
        [
            0.996863766999057,
            -0.06578964275710002,
            0.9993641584951037,
            -0.06832112552139141,
            62.13307663431714,
            49.48556999334531,
            0.05758519784281668,
        ],
    ),
    (
        21503,
        [
            0.9965321492315347,
            -0.06561696608679381,
            0.9991774500718696,
            -0.06831658260667572,
            58.467172908741084,
            46.42796809223222,
            0.057030151959034714,
        ],
    ),
    (
        22527,
        [
            0.9957550144597708,
            -0.06544519348513551,
            0.9991313591402918,
            -0.06834239866596797,
            57.22298644666322,
            46.38545010232126,
            0.06829703916371277,
        ],
    ),
    (
        23551,
        [
            0.9952810551458873,
            -0.06527431787062936,
            0.9990741185732089,
            -0.06829672644639091,
            58.08472969731995,
            46.991396696908964,
            0.07223829188173503,
        ],
    ),
    (
        24575,
        [
            0.994299186129761,
            -0.06510433223554545,
            0.9989446219088277,
            -0.0683299609201053,
            55.170355696603124,
            43.493372698601064,
            0.08361312735589055,
        ],
    ),
    (
        25599,
        [
            0.9934275269662417,
            -0.06493522964496155,
            0.9986266420871213,
            -0.06832628350455137,
            53.039128178068964,
            43.56203186093891,
            0.08766903968113804,
        ],
    ),
    (
        26623,
        [
            0.9926142517932707,
            -0.0647670032358202,
            0.9984136241569193,
            -0.06829699130543121,
            51.352594372814465,
            42.050798538554204,
            0.09474244725962622,
        ],
    ),
    (
        27647,
        [
            0.9924188190763672,
            -0.06459964621600002,
            0.9985647713720088,
            -0.06829314410818152,
            53.75654756457246,
            42.82231882855485,
            0.09664768732543771,
        ],
    ),
    (
        28671,
        [
            0.9916657432953127,
            -0.06443315186340172,
            0.9985350760454123,
            -0.06829323891772567,
            50.98025598928457,
            41.04967026559119,
            0.10372412387063867,
        ],
    ),
    (
        29695,
        [
            0.9913209796200453,
            -0.06426751352504802,
            0.9981624962429596,
            -0.06833709868918193,
            54.69282271438851,
            44.10945869780631,
            0.09834033205772641,
        ],
    ),
    (
        30719,
        [
            0.9917579705262907,
            -0.06410272461619745,
            0.998314711194836,
            -0.06832352882167253,
            54.560862521636444,
            43.86406073955468,
            0.0906892861096873,
        ],
    ),
    (
        31743,
        [
            0.9888181906217131,
            -0.06393877861947185,
            0.9974497184960804,
            -0.06837165756464254,
            50.05156055428798,
            40.009857969964585,
            0.11264616568848007,
        ],
    ),
    (
        32767,
        [
            0.9891408621218856,
            -0.06377566908399704,
            0.9976965125312817,
            -0.06832505625289803,
            52.10484859559493,
            41.955418885536105,
            0.10788833944284426,
        ],
    ),
    (
        33791,
        [
            0.9890859974126769,
            -0.06361338962455676,
            0.9980334657273486,
            -0.06833547061829627,
            52.52156297615696,
            41.96319921504067,
            0.10827324010594253,
        ],
    ),
    (
        34815,
        [
            0.9892874206929858,
            -0.06345193392075944,
            0.9982918610726741,
            -0.0683714686270437,
            55.13300978929896,
            43.82790018328731,
            0.10458080231638078,
        ],
    ),
    (
        35839,
        [
            0.9874632589124634,
            -0.06329129571621765,
            0.9980356257028962,
            -0.06837441151878548,
            50.643626938400125,
            40.85876731287861,
            0.11754477626274928,
        ],
    ),
    (
        36863,
        [
            0.9861717275186643,
            -0.06313146881773994,
            0.9978929532010085,
            -0.0683864806700154,
            49.72767192751498,
            39.69471618752351,
            0.12498908857158386,
        ],
    ),
    (
        37887,
        [
            0.9843824277043738,
            -0.06297244709453494,
            0.9978951828304572,
            -0.06831389733413405,
            44.96696581825261,
            35.889995552718155,
            0.13973870168347113,
        ],
    ),
    (
        38911,
        [
            0.982811719114809,
            -0.06281422447742736,
            0.9979625253560125,
            -0.06832861226742395,
            44.48672145444806,
            35.56442472990148,
            0.15192395392360347,
        ],
    ),
    (
        39935,
        [
            0.9836455131151509,
            -0.06265679495808603,
            0.9987181021961189,
            -0.06837651662485861,
            46.51400646991672,
            37.135903952856644,
            0.14496549555163274,
        ],
    ),
    (
        40959,
        [
            0.9813817099153068,
            -0.06250015258826315,
            0.998807560095468,
            -0.06838445296828441,
            45.198581609222984,
            35.84877617489996,
            0.16354951833268105,
        ],
    ),
];

/// Filter on, window 4 s, speed ramp 36 → 40 m/s (band-pass redesigns), 20 s.
fn golden_run(sum_rate: f64) -> Vec<(usize, detector_core::ccc::Evaluation)> {
    let fs = 2048.0;
    let (a1, a2) = signals(20 * 2048, 140, 21);
    let cfg = Config { window: 4.0, update_interval: 0.5, sum_rate, ..Config::default() };
    let mut d = Detector::new(cfg, fs, None).unwrap();
    let mut out = Vec::new();
    for i in 0..a1.len() {
        let v = 36.0 + 4.0 * i as f64 / a1.len() as f64;
        if d.push(a1[i], a2[i], v) && d.out.valid {
            out.push((i, d.out.eval));
        }
    }
    out
}

fn eval_fields(e: &detector_core::ccc::Evaluation) -> [f64; 7] {
    [e.ccc, e.tau, e.ccc_peak, e.tau_peak, e.rms1, e.rms2, e.asym]
}

#[test]
fn sum_rate_zero_reproduces_the_full_rate_numbers() {
    let got = golden_run(0.0);
    assert_eq!(got.len(), FULL_RATE_GOLDEN.len());
    for ((i, e), (gi, g)) in got.iter().zip(FULL_RATE_GOLDEN) {
        assert_eq!(i, gi);
        let f = eval_fields(e);
        for j in 0..7 {
            // Same operations in the same order: bit for bit.
            assert_eq!(f[j].to_bits(), g[j].to_bits(), "window ending at {i}, field {j}: {} vs {}", f[j], g[j]);
        }
    }
}

/// The band-passed channels exactly as the detector filters them at constant speed `v`.
fn filtered(d: &Detector, a1: &[f64], a2: &[f64], v: f64) -> (Vec<f64>, Vec<f64>) {
    let design = d.design_for(v).unwrap();
    let (mut f1, mut f2) = (BandPass::new(&design), BandPass::new(&design));
    (a1.iter().map(|&x| f1.filter(x)).collect(), a2.iter().map(|&x| f2.filter(x)).collect())
}

/// Pearson coefficient of a1[g − k] and a2[g] over the decimated window of the
/// detector at the newest sample `end`: the `m` newest grid points g ≤ end, grid
/// points every `dec` samples at sample numbers c = g + 1 with (c + ⌊dec/2⌋) mod dec = 0.
fn brute_grid_ccc(a1: &[f64], a2: &[f64], end: usize, dec: usize, m: usize, k: usize) -> f64 {
    let mut g = end;
    while (g + 1 + dec / 2) % dec != 0 {
        g -= 1;
    }
    let idx: Vec<usize> = (0..m).map(|j| g - j * dec).collect();
    let x: Vec<f64> = idx.iter().map(|&g| a1[g - k]).collect();
    let y: Vec<f64> = idx.iter().map(|&g| a2[g]).collect();
    pearson(&x, &y)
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

#[test]
fn decimated_ccc_is_the_pearson_coefficient_of_the_grid_points() {
    // Filter on, sum_rate 128 Hz at 2048 Hz: products every 16 samples. The detector's
    // outputs must be those of the definition on the grid (a plain double loop).
    let fs = 2048.0;
    let v = 137.0 / 3.6;
    for (window, hop) in [(2.0, 0.25), (2.0, 0.2), (1.9, 0.37)] {
        let cfg = Config { window, update_interval: hop, wheel_diameter: 0.0, ..Config::default() };
        let lag = cfg.wheelbase / v * fs;
        let (a1, a2) = broadband(5 * 2048, (0.8 * lag) as usize, 31);
        let mut d = Detector::new(cfg, fs, None).unwrap();
        let (dec, m) = d.decimation();
        assert_eq!(dec, 16);
        // Hop 512 samples = 32 grid points divides M = 256: blocks of 32 grid points;
        // the other hops are not multiples of D: running sums.
        assert_eq!(d.block(), if hop == 0.25 { Some(32) } else { None }, "window {window} s, hop {hop} s");
        assert_eq!(m, ((window * fs).round() as usize + 8) / 16);
        let (f1, f2) = filtered(&d, &a1, &a2, v);
        let (_, kmax, _) = d.sizes();
        let mut checked = 0;
        for i in 0..a1.len() {
            if d.push(a1[i], a2[i], v) && d.out.valid {
                let e = d.out.eval;
                let k0 = lag.floor() as usize;
                let f = lag - k0 as f64;
                let want = (1.0 - f) * brute_grid_ccc(&f1, &f2, i, dec, m, k0)
                    + f * brute_grid_ccc(&f1, &f2, i, dec, m, k0 + 1);
                assert!(
                    (e.ccc - want).abs() < 1e-9,
                    "window {window} s, hop {hop} s, ending at {i}: {} vs {want}",
                    e.ccc
                );
                let (lo, hi) = detector_core::ccc::search_range(lag, kmax);
                let (kb, cb) = (lo..=hi)
                    .map(|k| (k, brute_grid_ccc(&f1, &f2, i, dec, m, k)))
                    .fold((0, -2.0), |b, x| if x.1 > b.1 { x } else { b });
                assert!(
                    e.ccc_peak >= cb - 1e-9 && e.ccc_peak <= cb + 1e-3,
                    "peak {} vs best integer lag {cb}",
                    e.ccc_peak
                );
                assert!((-e.tau_peak * fs - kb as f64).abs() <= 0.5 + 1e-9);
                checked += 1;
            }
        }
        assert!(checked >= 8, "only {checked} windows checked");
    }
}

#[test]
fn decimated_ccc_agrees_with_the_full_rate_ccc() {
    // The same filtered signals, CCC over every sample of the window (a plain double loop)
    // against the detector with products every 16 samples. The difference is the
    // leakage of the product's band (≤ 2 V/λ_min = 37 Hz at 200 km/h) into the
    // decimated sum: ≤ 1.2e-4 over 30 runs of these signals at 80–200 km/h (the
    // tolerance is 3e-4). Grid points off the cell centres by 8 samples (a wrong phase)
    // give 1e-3, a missing term or a lag off by one sample more: outside it.
    // |C| ≤ 1 always (Cauchy–Schwarz on the grid).
    let fs = 2048.0;
    let mut worst = [0.0f64; 3];
    for (kmh, seed) in [(137.0, 41), (80.0, 42), (160.0, 43), (117.0, 44), (200.0, 45)] {
        let v = kmh / 3.6;
        let cfg = Config { window: 4.0, update_interval: 0.25, ..Config::default() };
        let lag = cfg.wheelbase / v * fs;
        let (a1, a2) = broadband(10 * 2048, (0.8 * lag) as usize, seed);
        let mut dec = Detector::new(cfg, fs, None).unwrap();
        let mut full = Detector::new(Config { sum_rate: 0.0, ..cfg }, fs, None).unwrap();
        assert_eq!(dec.decimation().0, 16);
        assert_eq!(full.decimation(), (1, dec.sizes().0));
        let (f1, f2) = filtered(&dec, &a1, &a2, v);
        let (nw, kmax, _) = dec.sizes();
        let mut checked = 0;
        for i in 0..a1.len() {
            let (e1, e2) = (dec.push(a1[i], a2[i], v), full.push(a1[i], a2[i], v));
            assert_eq!(e1, e2);
            // The decimated window needs a few samples less history (its oldest grid
            // point is ⌊D/2⌋ samples into the full window): valid up to D samples earlier.
            assert!(dec.out.valid || !full.out.valid);
            if !(e1 && full.out.valid) {
                continue;
            }
            let (d, f) = (dec.out.eval, full.out.eval);
            assert!(d.ccc.abs() <= 1.0 && d.ccc_peak.abs() <= 1.0);
            // The full-rate detector is the definition (1e-9) ...
            let k0 = lag.floor() as usize;
            let fr = lag - k0 as f64;
            let want = (1.0 - fr) * brute_ccc(&f1, &f2, i, nw, k0) + fr * brute_ccc(&f1, &f2, i, nw, k0 + 1);
            assert!((f.ccc - want).abs() < 1e-9);
            let (lo, hi) = detector_core::ccc::search_range(lag, kmax);
            let cb = (lo..=hi).map(|k| brute_ccc(&f1, &f2, i, nw, k)).fold(-2.0, f64::max);
            assert!(f.ccc_peak >= cb - 1e-9 && f.ccc_peak <= cb + 1e-3);
            // ... and the decimated one is close to it.
            let dev = [(d.ccc - want).abs(), (d.ccc_peak - f.ccc_peak).abs(), (d.tau_peak - f.tau_peak).abs() * fs];
            for j in 0..3 {
                worst[j] = worst[j].max(dev[j]);
            }
            assert!(
                dev[0] < 3e-4 && dev[1] < 1e-4,
                "{kmh} km/h, window ending at {i}: ccc {} vs {want}, peak {} vs {}",
                d.ccc,
                d.ccc_peak,
                f.ccc_peak
            );
            assert!(dev[2] < 0.1, "{kmh} km/h, window ending at {i}: tau_peak differs by {} samples", dev[2]);
            assert!((d.asym - f.asym).abs() < 6e-4);
            assert!((d.rms1 / f.rms1 - 1.0).abs() < 1e-2 && (d.rms2 / f.rms2 - 1.0).abs() < 1e-2);
            checked += 1;
        }
        assert!(checked >= 20);
    }
    println!(
        "decimated (D = 16) against full rate: max |dccc| = {:.2e}, |dccc_peak| = {:.2e}, |dtau_peak| = {:.3} samples",
        worst[0], worst[1], worst[2]
    );
}

#[test]
fn sum_rate_is_checked_and_aliasing_is_flagged() {
    for bad in [-1.0, f64::NAN, f64::INFINITY, 5.0, 10.0] {
        let c = Config { sum_rate: bad, ..Config::default() };
        let e = Detector::new(c, 2048.0, None).unwrap_err();
        assert!(e.contains("sum_rate"), "{bad}: {e}");
    }
    // Ignored with the filter off; 0 = every sample; above fs = every sample.
    for (filter, rate, want) in
        [(false, 128.0, 1), (false, 5.0, 1), (true, 0.0, 1), (true, 4096.0, 1), (true, 128.0, 16), (true, 100.0, 20)]
    {
        let c = Config { filter, sum_rate: rate, ..Config::default() };
        assert_eq!(Detector::new(c, 2048.0, None).unwrap().decimation().0, want, "filter {filter}, sum_rate {rate}");
    }
    // Products every 102 samples (20.08 Hz): alias-free only below V = 30.1 m/s.
    let c = Config { sum_rate: 20.0, window: 2.0, ..Config::default() };
    let (a1, a2) = signals(2048, 50, 3);
    for (v, flagged) in [(25.0, false), (38.0, true)] {
        let mut d = Detector::new(c, 2048.0, None).unwrap();
        assert!((d.alias_speed() - 2048.0 / 102.0 * 1.5).abs() < 1e-9);
        for i in 0..a1.len() {
            d.push(a1[i], a2[i], v);
        }
        assert_eq!(d.aliasing, flagged, "V = {v}");
    }
    assert!(Detector::new(Config::default(), 2048.0, None).unwrap().alias_speed() > 150.0);
}

#[test]
fn block_sums_stay_exact_over_long_runs_and_after_a_huge_transient() {
    // Block form (window 3 s = 384 grid points, hop 0.5 s = 64: blocks of 64, 6 per
    // window), 40 s with a 1e6 burst at 5 s: every window at least one window after
    // the burst equals the plain double loop on the grid (nothing carries over from
    // one window to the next), through many turns of the block ring.
    let fs = 2048.0;
    let v = 137.0 / 3.6;
    let cfg = Config { window: 3.0, update_interval: 0.5, wheel_diameter: 0.0, ..Config::default() };
    let lag = cfg.wheelbase / v * fs;
    let (mut a1, mut a2) = broadband(40 * 2048, (0.8 * lag) as usize, 51);
    for i in 5 * 2048..5 * 2048 + 200 {
        a1[i] *= 1e6;
        a2[i] *= 1e6;
    }
    let mut d = Detector::new(cfg, fs, None).unwrap();
    assert_eq!(d.block(), Some(64));
    let (dec, m) = d.decimation();
    let (f1, f2) = filtered(&d, &a1, &a2, v);
    let mut checked = 0;
    for i in 0..a1.len() {
        if d.push(a1[i], a2[i], v) && d.out.valid && i > 5 * 2048 + 200 + 3 * 2048 + 600 {
            let k0 = lag.floor() as usize;
            let f = lag - k0 as f64;
            let want =
                (1.0 - f) * brute_grid_ccc(&f1, &f2, i, dec, m, k0) + f * brute_grid_ccc(&f1, &f2, i, dec, m, k0 + 1);
            assert!((d.out.eval.ccc - want).abs() < 1e-9, "window ending at {i}: {} vs {want}", d.out.eval.ccc);
            let rms2 = (brute_grid_sq(&f2, i, dec, m) / m as f64).sqrt();
            assert!((d.out.eval.rms2 - rms2).abs() < 1e-9 * rms2);
            checked += 1;
        }
    }
    assert!(checked >= 50, "only {checked} windows checked");
}

/// Σ a[g]² over the `m` newest grid points g ≤ end (as in `brute_grid_ccc`).
fn brute_grid_sq(a: &[f64], end: usize, dec: usize, m: usize) -> f64 {
    let mut g = end;
    while (g + 1 + dec / 2) % dec != 0 {
        g -= 1;
    }
    (0..m).map(|j| a[g - j * dec] * a[g - j * dec]).sum()
}
