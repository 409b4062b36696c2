//! libm's `sincos`, four arguments at a time in AVX, with the same bits.
//!
//! The track's re-synchronisations take sin and cos of Ω_k x + φ_k for every component
//! (1500 per chunk beyond L, a third of a chunk's time with libm one at a time). This is
//! the same computation as `libm::sincos` (musl's: `__rem_pio2` then `__sin`/`__cos`),
//! operation for operation, in four lanes, for the arguments that take its "medium"
//! reduction, 9π/4 < a < 2²⁰·π/2, the track's beyond a few metres. Lanes that would take
//! another branch of libm (small, negative, huge or non-finite arguments, or the third
//! round of the reduction, next to a multiple of π/2) make the whole call return
//! `None`, and the caller takes libm lane by lane: the bits are libm's either way
//! (`tests` below, and the track's fill tests against libm's `sin` and `cos`).
//!
//! No fused multiply-add anywhere, like libm built for x86-64.

// The constants are written as libm writes them, digit for digit, so they can be compared.
// They serve the AVX kernel; other architectures take libm lane by lane.
#![allow(clippy::excessive_precision, clippy::approx_constant)]
#![cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

// libm's constants (rem_pio2.rs, k_sin.rs, k_cos.rs), bit for bit.
const TO_INT: f64 = 1.5 / 2.2204460492503131e-16;
const INV_PIO2: f64 = 6.36619772367581382433e-01;
const PIO2_1: f64 = 1.57079632673412561417e+00;
const PIO2_1T: f64 = 6.07710050650619224932e-11;
const PIO2_2: f64 = 6.07710050630396597660e-11;
const PIO2_2T: f64 = 2.02226624879595063154e-21;
/// The polynomial coefficients of libm's __sin (S1 … S6) and __cos (C1 … C6).
const S: [f64; 6] = [
    -1.66666666666666324348e-01,
    8.33333333332248946124e-03,
    -1.98412698298579493134e-04,
    2.75573137070700676789e-06,
    -2.50507602534068634195e-08,
    1.58969099521155010221e-10,
];
const C: [f64; 6] = [
    4.16666666666666019037e-02,
    -1.38888888888741095749e-03,
    2.48015872894767294178e-05,
    -2.75573143513906633035e-07,
    2.08757232129817482790e-09,
    -1.13596475577881948265e-11,
];

/// The medium range of libm's reduction: high word of |a| above 0x401c463b (9π/4) and
/// below 0x413921fb (2²⁰·π/2).
const MEDIUM_LO: f64 = f64::from_bits(0x401c_463c_0000_0000);
const MEDIUM_HI: f64 = f64::from_bits(0x4139_21fb_0000_0000);

/// (sin a, cos a) of four arguments, lane by lane the bits of `libm::sincos`, or `None`
/// if a lane is outside the medium range or needs the third round of the reduction.
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
pub unsafe fn sincos4(a: __m256d) -> Option<(__m256d, __m256d)> {
    let c = |v: f64| _mm256_set1_pd(v);
    let (add, sub, mul) = (|x, y| _mm256_add_pd(x, y), |x, y| _mm256_sub_pd(x, y), |x, y| _mm256_mul_pd(x, y));
    let lt = |x, y| _mm256_cmp_pd::<_CMP_LT_OQ>(x, y);
    let any = |m: __m256d| _mm256_movemask_pd(m) != 0;
    // a > 9π/4 (so positive) and a < 2²⁰·π/2, in every lane (NaN fails both).
    let inside = _mm256_and_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(a, c(MEDIUM_LO)), lt(a, c(MEDIUM_HI)));
    if _mm256_movemask_pd(inside) != 0b1111 {
        return None;
    }
    // rem_pio2's medium(): f_n = rint(a · 2/π), first round.
    let f_n = sub(add(mul(a, c(INV_PIO2)), c(TO_INT)), c(TO_INT));
    let mut r = sub(a, mul(f_n, c(PIO2_1)));
    let mut w = mul(f_n, c(PIO2_1T));
    let mut y0 = sub(r, w);
    // ex − ey > 16, i.e. |y0| < 2^(e(a) − 16) with e the exponent (y0 = 0 included):
    // the second round, in the lanes that need it.
    let exp_a = _mm256_and_pd(a, _mm256_castsi256_pd(_mm256_set1_epi64x(0x7ff0_0000_0000_0000)));
    let abs = |x| _mm256_andnot_pd(c(-0.0), x);
    let round2 = lt(abs(y0), mul(exp_a, c(1.0 / 65536.0)));
    if any(round2) {
        let t = r;
        let w2 = mul(f_n, c(PIO2_2));
        let r2 = sub(t, w2);
        let w2 = sub(mul(f_n, c(PIO2_2T)), sub(sub(t, r2), w2));
        let y2 = sub(r2, w2);
        // ex − ey > 49: the third round, left to libm.
        if any(_mm256_and_pd(round2, lt(abs(y2), mul(exp_a, c(1.0 / 562949953421312.0))))) {
            return None;
        }
        r = _mm256_blendv_pd(r, r2, round2);
        w = _mm256_blendv_pd(w, w2, round2);
        y0 = _mm256_blendv_pd(y0, y2, round2);
    }
    let y1 = sub(sub(r, y0), w);
    // k_sin(y0, y1, 1) and k_cos(y0, y1).
    let z = mul(y0, y0);
    let w = mul(z, z);
    let rs = add(add(c(S[1]), mul(z, add(c(S[2]), mul(z, c(S[3]))))), mul(mul(z, w), add(c(S[4]), mul(z, c(S[5])))));
    let v = mul(z, y0);
    let s = sub(y0, sub(sub(mul(z, sub(mul(c(0.5), y1), mul(v, rs))), y1), mul(v, c(S[0]))));
    let rc = add(
        mul(z, add(c(C[0]), mul(z, add(c(C[1]), mul(z, c(C[2])))))),
        mul(mul(w, w), add(c(C[3]), mul(z, add(c(C[4]), mul(z, c(C[5])))))),
    );
    let hz = mul(c(0.5), z);
    let wc = sub(c(1.0), hz);
    let co = add(wc, add(sub(sub(c(1.0), wc), hz), sub(mul(z, rc), mul(y0, y1))));
    // The quadrant n & 3 (f_n is a positive integer below 2²¹: exact in doubles):
    // (s, c), (c, −s), (−s, −c), (−c, s).
    let q = sub(f_n, mul(c(4.0), _mm256_floor_pd(mul(f_n, c(0.25)))));
    let odd = _mm256_cmp_pd::<_CMP_EQ_OQ>(sub(q, mul(c(2.0), _mm256_floor_pd(mul(q, c(0.5))))), c(1.0));
    let neg_sin = _mm256_and_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(q, c(2.0)), c(-0.0));
    let neg_cos = _mm256_and_pd(
        _mm256_or_pd(_mm256_cmp_pd::<_CMP_EQ_OQ>(q, c(1.0)), _mm256_cmp_pd::<_CMP_EQ_OQ>(q, c(2.0))),
        c(-0.0),
    );
    let sin = _mm256_xor_pd(_mm256_blendv_pd(s, co, odd), neg_sin);
    let cos = _mm256_xor_pd(_mm256_blendv_pd(co, s, odd), neg_cos);
    Some((sin, cos))
}

/// Where one re-synchronisation's phasors go: component k's cos and sin at
/// `re[k·stride + lane]`, `im[k·stride + lane]` (the lane-interleaved scratch of the
/// track's chunk kernel, one lane per segment).
pub struct LaneOut<'a> {
    pub re: &'a mut [f64],
    pub im: &'a mut [f64],
    pub stride: usize,
    pub lane: usize,
}

impl LaneOut<'_> {
    #[inline(always)]
    fn put(&mut self, k: usize, cos: f64, sin: f64) {
        self.re[k * self.stride + self.lane] = cos;
        self.im[k * self.stride + self.lane] = sin;
    }
}

/// The exact phasors of one re-synchronisation into `out`: cos, sin (Ω_k x + φ_k) for
/// every component k, libm's bits, four components at a time where [`sincos4`] takes
/// them.
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
pub unsafe fn phasors_avx(omega: &[f64], phase: &[f64], x: f64, out: &mut LaneOut) {
    let n = omega.len().min(phase.len());
    let mut k = 0;
    while k + 4 <= n {
        // The argument as libm's callers form it: Ω_k x + φ_k, a product then a sum.
        // SAFETY: loads of four f64 at k..k + 4 of `omega` and `phase`, in bounds
        // (k + 4 ≤ n, at most either's length); AVX (this function's feature).
        let a = unsafe {
            _mm256_add_pd(
                _mm256_mul_pd(_mm256_loadu_pd(omega.as_ptr().add(k)), _mm256_set1_pd(x)),
                _mm256_loadu_pd(phase.as_ptr().add(k)),
            )
        };
        // SAFETY: sincos4 needs AVX only, this function's feature.
        match unsafe { sincos4(a) } {
            Some((sn, cs)) => {
                let (mut s4, mut c4) = ([0.0; 4], [0.0; 4]);
                // SAFETY: stores of four f64 into arrays of four; AVX.
                unsafe {
                    _mm256_storeu_pd(s4.as_mut_ptr(), sn);
                    _mm256_storeu_pd(c4.as_mut_ptr(), cs);
                }
                for l in 0..4 {
                    out.put(k + l, c4[l], s4[l]);
                }
            }
            None => phasors(omega, phase, x, out, k..k + 4),
        }
        k += 4;
    }
    phasors(omega, phase, x, out, k..n);
}

/// [`phasors_avx`] for the components `ks`, one at a time through `libm::sincos` (the
/// portable path, and the vectors [`sincos4`] declines).
pub fn phasors(omega: &[f64], phase: &[f64], x: f64, out: &mut LaneOut, ks: std::ops::Range<usize>) {
    for k in ks {
        let (sn, cs) = libm::sincos(omega[k] * x + phase[k]);
        out.put(k, cs, sn);
    }
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;
    use rand_chacha::rand_core::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::f64::consts::FRAC_PI_2;

    /// Each lane is libm's bits, or the call declines; over uniform arguments of the
    /// whole medium range and below it, and over arguments next to multiples of π/2
    /// (the second and third rounds of the reduction).
    #[test]
    fn sincos4_is_libm_bit_for_bit() {
        if !std::is_x86_feature_detected!("avx") {
            println!("no AVX: nothing to test");
            return;
        }
        let mut rng = ChaCha8Rng::from_seed([11; 32]);
        let mut unit = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        // Whether sincos4 took the four (and then gave libm's bits).
        let check = |a: [f64; 4]| -> bool {
            // SAFETY: AVX is available (checked above); loads and stores of four f64.
            let got = unsafe {
                sincos4(_mm256_loadu_pd(a.as_ptr())).map(|(s, c)| {
                    let (mut sv, mut cv) = ([0.0; 4], [0.0; 4]);
                    _mm256_storeu_pd(sv.as_mut_ptr(), s);
                    _mm256_storeu_pd(cv.as_mut_ptr(), c);
                    (sv, cv)
                })
            };
            match got {
                Some((s, c)) => {
                    for l in 0..4 {
                        let (ls, lc) = libm::sincos(a[l]);
                        assert_eq!(
                            (s[l].to_bits(), c[l].to_bits()),
                            (ls.to_bits(), lc.to_bits()),
                            "argument {:e}",
                            a[l]
                        );
                    }
                    true
                }
                None => false,
            }
        };
        // Log-uniform over the medium range: taken but for the rare third round.
        let medium =
            (0..400_000).filter(|_| check([0; 4].map(|_| MEDIUM_LO * (MEDIUM_HI / MEDIUM_LO).powf(unit())))).count();
        // Next to n·π/2, 2^-17 to 2^-45 relative: the second round of the reduction.
        let round2 = (0..400_000)
            .filter(|_| {
                check([0; 4].map(|_| {
                    let n = (6.0 + 600_000.0 * unit()).floor();
                    n * FRAC_PI_2 * (1.0 + (unit() - 0.5) * 2f64.powf(-16.0 - 29.0 * unit()))
                }))
            })
            .count();
        // Closer still, and below the medium range: the other branches, declined or right.
        for _ in 0..200_000 {
            check([0; 4].map(|_| {
                let n = (1.0 + 600_000.0 * unit()).floor();
                n * FRAC_PI_2 * (1.0 + (unit() - 0.5) * 2f64.powf(-45.0 - 8.0 * unit()))
            }));
            check([0; 4].map(|_| 2f64.powf(-3.0 + 6.0 * unit())));
        }
        // The edges of the medium range, NaN, infinity, negatives: declined, not wrong.
        for a in [MEDIUM_LO, MEDIUM_HI, f64::from_bits(MEDIUM_HI.to_bits() - 1), 7.0, -100.0, f64::NAN, f64::INFINITY] {
            check([100.0, 200.0, 300.0, a]);
        }
        println!("sincos4 took {medium} of 400000 over the medium range, {round2} of 400000 next to n·π/2");
        assert!(medium >= 399_000 && round2 >= 360_000, "{medium} {round2}");
    }
}
