//! One simulated hour of BogieTrack at 2048 Hz through the packed binary: every output
//! finite, the motion bounded, and its statistics those of 20 s runs.
//!
//! Statistics: the hour is cut into 180 segments of 20 s (the paper's record length).
//! Each segment's RMS of a_b1 and a_b2 is one draw from the distribution of 20-s RMS
//! values; its spread σ_seg over the 180 segments is the run-to-run scatter a 20 s
//! run has anyway. So the tolerances are in units of σ_seg, not guessed:
//! - a 20 s run (the first segment, which must equal a separate fresh 20 s run bit
//!   for bit) and the segments at 30 min and at the end are within 4 σ_seg of the
//!   hour's RMS (a 4σ band: a false failure has probability < 1e-4 for a normal
//!   scatter);
//! - no drift: the mean segment RMS of the first and second half hours differ by less
//!   than 4 σ_seg √(2/90) (standard error of a difference of two means of 90);
//! - 20 s is a meaningful record: σ_seg / RMS < 10 %.
//!
//! Bounded: |a| ≤ 8 × the hour's RMS (a Gaussian process over 7.4 million correlated
//! samples peaks near 5σ) and |η| ≤ 2 η_adm (η_adm is the maximum over the first
//! 2000 m; the continued sum has the same spectrum, its peaks over 137 km stay well
//! below twice that).
//!
//! With CccDetector in the folder, its inputs a1, a2, V are fed from BogieTrack and
//! its output `fault` must stay false over the healthy hour.

use hostile::fmu::{self, Fmu, Inst, OK};
use std::sync::Arc;

const HZ: usize = 2048;
const SEG: usize = 20 * HZ;

struct Stats {
    sum2: [f64; 2],
    max_a: f64,
    max_eta: f64,
}

fn vr(f: &Fmu, name: &str) -> u32 {
    f.md.var(name).unwrap_or_else(|| panic!("{}: no variable {name}", f.name)).vr
}

/// Runs `segments` × 20 s; per segment the sums of squares of a_b1, a_b2.
fn run(bogie: &Arc<Fmu>, detector: Option<&Arc<Fmu>>, segments: usize) -> (Vec<Stats>, Option<(usize, usize)>) {
    let b = bogie.instantiate("hour", false).unwrap();
    assert_eq!(b.init(), OK);
    let outs =
        [vr(bogie, "a_b1"), vr(bogie, "a_b2"), vr(bogie, "eta1"), vr(bogie, "z_b"), vr(bogie, "Q1"), vr(bogie, "F_b2")];
    let v = b.get_real(&[vr(bogie, "V")]).1[0];
    let det: Option<(Inst, [u32; 2], u32, u32)> = detector.map(|d| {
        let i = d.instantiate("hour-detector", false).unwrap();
        assert_eq!(i.init(), OK);
        assert_eq!(i.set_real(&[vr(d, "V")], &[v]), OK);
        (i, [vr(d, "a1"), vr(d, "a2")], vr(d, "fault"), vr(d, "valid"))
    });
    let h = 1.0 / HZ as f64;
    let mut y = [0.0; 6];
    let mut stats = Vec::new();
    let (mut faults, mut valid) = (0usize, 0usize);
    for s in 0..segments {
        let mut st = Stats { sum2: [0.0; 2], max_a: 0.0, max_eta: 0.0 };
        for k in 0..SEG {
            let t = (s * SEG + k) as f64 * h;
            assert_eq!(b.step(t, h), OK, "step at t = {t}");
            assert_eq!(b.get_real_into(&outs, &mut y), OK);
            assert!(y.iter().all(|x| x.is_finite()), "non-finite output at t = {t}: {y:?}");
            st.sum2[0] += y[0] * y[0];
            st.sum2[1] += y[1] * y[1];
            st.max_a = st.max_a.max(y[0].abs()).max(y[1].abs());
            st.max_eta = st.max_eta.max(y[2].abs());
            if let Some((d, ins, fault, ok)) = &det {
                assert_eq!(d.set_real(ins, &y[..2]), OK);
                assert_eq!(d.step(t, h), OK, "detector step at t = {t}");
                let (_, fv) = d.get_boolean(&[*fault, *ok]);
                faults += (fv[0] != 0) as usize;
                valid += (fv[1] != 0) as usize;
            }
        }
        stats.push(st);
    }
    (stats, det.map(|_| (faults, valid)))
}

fn rms(st: &Stats, i: usize) -> f64 {
    (st.sum2[i] / SEG as f64).sqrt()
}

#[test]
fn one_hour_at_2048_hz_is_finite_bounded_and_stationary() {
    // Fails without BogieTrack.fmu and CccDetector.fmu; with the opt-out it skips
    // without BogieTrack and leaves out the detector part (no false alarm over 1 h
    // healthy) without CccDetector.
    let Some(fmus) = fmu::discover_or_skip("one_hour_at_2048_hz") else { return };
    let Some(bogie) = fmus.iter().find(|f| f.name == "BogieTrack") else { return };
    let detector = fmus.iter().find(|f| f.name == "CccDetector");
    let segments: usize = std::env::var("HOSTILE_LONG_SEGMENTS").ok().and_then(|s| s.parse().ok()).unwrap_or(180);
    let t0 = std::time::Instant::now();
    let (hour, det) = run(bogie, detector, segments);
    let elapsed = t0.elapsed();
    let (fresh, _) = run(bogie, None, 1);
    assert_eq!(
        fresh[0].sum2.map(f64::to_bits),
        hour[0].sum2.map(f64::to_bits),
        "a fresh 20 s run differs from the hour's first 20 s"
    );

    let eta_adm = {
        let i = bogie.instantiate("p", false).unwrap();
        i.init();
        i.get_real(&[vr(bogie, "track.eta_adm")]).1[0]
    };
    let n = hour.len();
    for (i, name) in [(0, "a_b1"), (1, "a_b2")] {
        let total = (hour.iter().map(|s| s.sum2[i]).sum::<f64>() / (n * SEG) as f64).sqrt();
        let seg: Vec<f64> = hour.iter().map(|s| rms(s, i)).collect();
        let mean = seg.iter().sum::<f64>() / n as f64;
        let sd = (seg.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
        let half = n / 2;
        let m1 = seg[..half].iter().sum::<f64>() / half as f64;
        let m2 = seg[half..].iter().sum::<f64>() / (n - half) as f64;
        let (lo, hi) = seg.iter().fold((f64::MAX, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
        eprintln!(
            "long run {name}: 1 h RMS {total:.4} m/s²; 20-s segments: mean {mean:.4}, σ_seg {sd:.4} ({:.1} %), range {lo:.4}–{hi:.4}; first 20 s {:.4}, at 30 min {:.4}, last {:.4}; half-hour means {m1:.4} / {m2:.4}",
            100.0 * sd / mean,
            seg[0],
            seg[half],
            seg[n - 1]
        );
        assert!(sd / mean < 0.10, "{name}: 20 s segments scatter by {:.1} %", 100.0 * sd / mean);
        for (label, x) in
            [("first 20 s (= a fresh 20 s run)", seg[0]), ("20 s at 30 min", seg[half]), ("last 20 s", seg[n - 1])]
        {
            assert!(
                (x - total).abs() <= 4.0 * sd,
                "{name}: {label} RMS {x:.4} vs 1 h {total:.4} (4 σ_seg = {:.4})",
                4.0 * sd
            );
        }
        assert!(
            (m1 - m2).abs() <= 4.0 * sd * (2.0 / half as f64).sqrt(),
            "{name}: drift between half hours {m1:.4} → {m2:.4}"
        );
    }
    let total = (hour.iter().map(|s| s.sum2[0] + s.sum2[1]).sum::<f64>() / (2 * n * SEG) as f64).sqrt();
    let max_a = hour.iter().map(|s| s.max_a).fold(0.0, f64::max);
    let max_eta = hour.iter().map(|s| s.max_eta).fold(0.0, f64::max);
    eprintln!(
        "long run: {} steps in {:.1} s ({:.2} µs per step incl. fmi2GetReal); max |a| {max_a:.3} m/s² = {:.2} × RMS; max |η1| {:.2} mm (η_adm {:.1} mm)",
        n * SEG,
        elapsed.as_secs_f64(),
        elapsed.as_secs_f64() * 1e6 / (n * SEG) as f64,
        max_a / total,
        max_eta * 1e3,
        eta_adm * 1e3
    );
    assert!(max_a <= 8.0 * total, "max |a| = {max_a} > 8 × RMS {total}");
    assert!(max_eta <= 2.0 * eta_adm, "max |η| = {max_eta} > 2 η_adm");
    if let Some((faults, valid)) = det {
        eprintln!(
            "long run: CccDetector over the healthy hour: fault true in {faults} of {} samples; valid in {valid}",
            n * SEG
        );
        assert!(valid > 0, "the detector never had a valid window");
        assert_eq!(faults, 0, "false alarm on a healthy bogie");
    }
}
