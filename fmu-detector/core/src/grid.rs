//! The detector's own sample grid, independent of how a master slices time.
//!
//! Grid sample n is at t_n = t₀ + n/f_s, t₀ the time of the first communication step
//! and f_s the grid rate (parameter `grid_rate`, or 1/h of the first step when it is
//! 0). Over a communication step [t, t + h) the inputs are held at the values the
//! master set for the step's start (the FMU declares `canInterpolateInputs="false"`),
//! and every grid sample with t ≤ t_n < t + h is taken from them. So:
//!
//! - a step of exactly one grid period gives one sample (the same numbers, bit for bit,
//!   as [`Detector`](crate::Detector) fed sample by sample);
//! - a step of several periods gives several samples of the same held values;
//! - a step shorter than a period gives one sample or none: a sample completes over
//!   several steps, taking the values of the step it falls in;
//! - rounding in the master's clock (t += h, jitter, a clipped final step of 1e-13 s)
//!   moves nothing: the samples are counted, never recomputed from h, and a grid point
//!   within [`TOLERANCE`] of a grid period before the step's end belongs to the next
//!   step (whose held values are those at that very time);
//! - h = 0 takes no sample.
//!
//! Nothing ever restarts: the count of samples taken is the whole state.

/// A grid point closer than this fraction of a grid period to the end of a step is
/// left to the next step. Far above the rounding of any master's clock (1e-16 s
/// relative per addition; after an hour of t += h at 1 kHz, about 1e-9 s), far below
/// a period.
pub const TOLERANCE: f64 = 1e-3;

/// Most grid samples one `fmi2DoStep` may take (2¹⁴ s at 2048 Hz: over 2 hours),
/// which bounds the work of one call.
pub const MAX_SAMPLES_PER_STEP: u64 = 1 << 24;

/// 2⁶³, below which an f64 converts to and from i64 exactly as to and from u64.
const TWO_63: f64 = 9_223_372_036_854_775_808.0;

/// Highest grid rate the detector accepts, Hz.
pub const MAX_RATE: f64 = 65536.0;

/// The grid: its rate, origin and the number of samples taken.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// Samples per second, Hz.
    pub fs: f64,
    /// Time of grid sample 0, s.
    pub t0: f64,
    /// Grid samples taken so far (the next one is number `taken`).
    pub taken: u64,
}

impl Grid {
    /// A grid at `fs` Hz starting at `t0`; `Err` for a rate the detector cannot use.
    pub fn new(fs: f64, t0: f64) -> Result<Grid, String> {
        check_rate(fs)?;
        if !t0.is_finite() {
            return Err(format!("grid origin t = {t0} s is not finite"));
        }
        Ok(Grid { fs, t0, taken: 0 })
    }

    /// Time of grid sample `n`, s.
    #[inline]
    pub fn time(&self, n: u64) -> f64 {
        self.t0 + n as f64 / self.fs
    }

    /// How many grid samples fall in a step ending at `t_end` (those not yet taken with
    /// t_n < t_end − [`TOLERANCE`]/f_s); does not take them.
    #[inline]
    pub fn due(&self, t_end: f64) -> u64 {
        // The grid index of t_end, less the tolerance: every n below it is due.
        let x = (t_end - self.t0) * self.fs - TOLERANCE;
        // The commonest step, one grid period: sample `taken` is due and the next is
        // not (taken < x ≤ taken + 1, exact in f64 below 2⁵²), without the conversion
        // of x to an integer and back on the step's critical path.
        let next = self.taken as f64;
        if self.taken < 1 << 52 && x > next && x <= next + 1.0 {
            return 1;
        }
        // Below 2⁶³ the signed conversions (one instruction each on x86-64, where the
        // unsigned ones are a branchy sequence on every step) give the same numbers.
        if x < TWO_63 && self.taken < 1 << 62 {
            let taken = self.taken as i64;
            if !(x > taken as f64) {
                return 0;
            }
            let t = x as i64;
            return (t + ((t as f64) < x) as i64 - taken) as u64;
        }
        if !(x > self.taken as f64) {
            return 0;
        }
        // n is due when n < x, i.e. n <= ceil(x) - 1.
        if x >= u64::MAX as f64 {
            return u64::MAX;
        }
        ceil_positive(x).saturating_sub(self.taken)
    }

    /// Marks `n` more samples as taken.
    #[inline]
    pub fn take(&mut self, n: u64) {
        self.taken += n;
    }
}

/// Whether `fs` (Hz) can be the grid rate: finite, positive, at most [`MAX_RATE`].
pub fn check_rate(fs: f64) -> Result<(), String> {
    if !(fs.is_finite() && fs > 0.0) {
        return Err(format!("grid rate {fs} Hz must be a positive number"));
    }
    if fs > MAX_RATE {
        return Err(format!("grid rate {fs} Hz is above the highest the detector takes, {MAX_RATE} Hz"));
    }
    Ok(())
}

/// ⌈x⌉ for 0 < x < 2⁶⁴, exactly, without `f64::ceil` (a libm call on baseline x86-64,
/// once per communication step): the truncation t = ⌊x⌋, plus one if x is not whole.
/// t converts back exactly below 2⁵³; from 2⁵³ on x is whole, so t = x, which is an f64.
#[inline]
fn ceil_positive(x: f64) -> u64 {
    let t = x as u64;
    t + ((t as f64) < x) as u64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::XorShift;

    /// Steps of `hs` from t = 0 the way a master keeps time (t += h); returns the
    /// samples due in each step.
    fn counts(fs: f64, hs: &[f64]) -> Vec<u64> {
        let mut g = Grid::new(fs, 0.0).unwrap();
        let mut t = 0.0;
        hs.iter()
            .map(|&h| {
                let n = g.due(t + h);
                g.take(n);
                t += h;
                n
            })
            .collect()
    }

    #[test]
    fn one_sample_per_step_at_the_grid_rate() {
        let c = counts(2048.0, &[1.0 / 2048.0; 10000]);
        assert!(c.iter().all(|&n| n == 1), "{:?}", c.iter().position(|&n| n != 1));
    }

    #[test]
    fn a_master_clock_at_1e_3_gives_every_grid_sample_once() {
        // t += 1e-3 for 10 s, then the clipped final step (about 1e-13 s here).
        let mut hs = vec![1e-3; 10000];
        let t_sum: f64 = hs.iter().sum();
        hs.push(10.0 - t_sum);
        let c = counts(2048.0, &hs);
        // 10 s at 2048 Hz: samples 0 ..= 20479 lie below 10 s; a step of 1 ms is
        // 2.048 grid periods (2 or 3 samples); the final sliver takes none.
        assert_eq!(c.iter().sum::<u64>(), 20480);
        assert!(c[..10000].iter().all(|&n| n == 2 || n == 3));
        assert_eq!(c[10000], 0);
    }

    #[test]
    fn sub_sample_steps_take_the_sample_of_the_step_it_falls_in() {
        let c = counts(2048.0, &[1.0 / 8192.0; 8192]);
        // Every fourth step starts at a grid point and takes it.
        for (i, &n) in c.iter().enumerate() {
            assert_eq!(n, (i % 4 == 0) as u64, "step {i}");
        }
    }

    #[test]
    fn long_steps_take_several_samples_and_h_zero_none() {
        let c = counts(2048.0, &[5e-3, 0.0, 5e-3, 1e-15, 0.5]);
        assert_eq!(c[1], 0);
        assert_eq!(c[3], 0);
        // Samples 0 ..= 1044 lie below 0.51 s (1044/2048 = 0.50977 s).
        assert_eq!(c.iter().sum::<u64>(), 1045);
    }

    /// The integer ceiling is `f64::ceil` on every positive f64 below 2⁶⁴ tried: whole
    /// numbers and their neighbours one ulp away, around 2⁵² and 2⁵³, and random values
    /// over every exponent.
    #[test]
    fn ceil_positive_is_ceil() {
        let check = |x: f64| {
            if x > 0.0 && x < u64::MAX as f64 {
                assert_eq!(ceil_positive(x), x.ceil() as u64, "x = {x:e} ({:#x})", x.to_bits());
            }
        };
        for k in [1.0f64, 2.0, 3.0, 1000.0, 2048.0, 4503599627370496.0, 9007199254740992.0, 1.8e19] {
            for x in [k, f64::from_bits(k.to_bits() - 1), f64::from_bits(k.to_bits() + 1)] {
                check(x);
            }
        }
        for x in [f64::MIN_POSITIVE, 5e-324, 0.5, 0.999_999_999_999_999_9, 1e-13, 20_479.999_999_999_996] {
            check(x);
        }
        let mut r = XorShift::new(0x9e37_79b9_7f4a_7c15);
        for _ in 0..1_000_000 {
            // Sign bit clear, exponent below that of 2^64: every positive f64 under 2^64.
            check(f64::from_bits(r.bits() % 0x43f0_0000_0000_0000));
        }
    }

    /// The fast paths of `due` (one sample; signed conversions) count what the unsigned
    /// formula counts: random step ends and sample counts over every exponent, around
    /// 2⁵², 2⁶² and 2⁶³, the neighbours of whole grid indices, and the step ends one
    /// ulp either side of one sample's.
    #[test]
    fn due_is_the_unsigned_count() {
        let unsigned = |g: &Grid, t_end: f64| {
            let x = (t_end - g.t0) * g.fs - TOLERANCE;
            if !(x > g.taken as f64) {
                0
            } else if x >= u64::MAX as f64 {
                u64::MAX
            } else {
                ceil_positive(x).saturating_sub(g.taken)
            }
        };
        let mut r = XorShift::new(0x2545_f491_4f6c_dd1d);
        let mut next = || r.bits();
        for _ in 0..1_000_000 {
            let fs = [2048.0, 1000.0, 65536.0, 0.5][(next() % 4) as usize];
            let t_end = f64::from_bits(next() % 0x4400_0000_0000_0000) * if next() % 8 == 0 { -1.0 } else { 1.0 };
            let taken = match next() % 4 {
                0 => next() % 100_000,
                1 => next() >> (next() % 64),
                2 => [(1u64 << 62), (1u64 << 52)][(next() % 2) as usize] - 2 + next() % 4,
                _ => ((t_end * fs).abs().min(1.8e19) as u64).wrapping_add(next() % 3).wrapping_sub(1),
            };
            let g = Grid { fs, t0: [0.0, 1.5, -3.0][(next() % 3) as usize], taken };
            // The one-sample fast path's edges: x = taken and x = taken + 1, and the
            // neighbours of their step ends.
            let edge = |k: f64| g.t0 + (taken as f64 + k + TOLERANCE) / fs;
            let (e0, e1) = (edge(0.0), edge(1.0));
            let near =
                |t: f64| [t, f64::from_bits(t.to_bits().wrapping_add(1)), f64::from_bits(t.to_bits().wrapping_sub(1))];
            let ts = [t_end, f64::from_bits(t_end.to_bits() + 1), (taken as f64 + 1.0) / fs, 0.5 * (e0 + e1)];
            for t in ts.into_iter().chain(near(e0)).chain(near(e1)) {
                assert_eq!(g.due(t), unsigned(&g, t), "fs {fs}, t0 {}, taken {taken}, t_end {t:e}", g.t0);
            }
        }
    }

    #[test]
    fn rates_are_checked() {
        assert!(Grid::new(0.0, 0.0).is_err());
        assert!(Grid::new(f64::NAN, 0.0).is_err());
        assert!(Grid::new(1e13, 0.0).is_err());
        assert!(Grid::new(2048.0, f64::INFINITY).is_err());
    }
}
