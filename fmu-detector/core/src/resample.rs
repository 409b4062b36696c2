//! The band-passed channels resampled on travelled distance (order tracking): the
//! detector's window sums ([`crate::distance_sums`]) take distance samples, so that the
//! lag of the rear axle behind the front one is the wheelbase in metres at any speed,
//! also while the speed changes within a window.
//!
//! Between two time samples the train runs V·h (V the speed of the newer sample, held
//! over the sample period as BogieTrack and the master hold it); every distance grid
//! point x_j = j·Δx it passes takes both channels interpolated linearly in time at the
//! moment it is reached. The channels are band-passed to the track wavelengths
//! (f ≤ V/λ_min, far below the sample rate) before, so the interpolation error is
//! below (π·f/f_s)²/2 of their amplitude: 3e-5 at 12 Hz and 2048 Hz.

/// The resampler's state: the previous time sample and how far the next distance grid
/// point lies ahead of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Resampler {
    /// Grid spacing Δx, m.
    dx: f64,
    /// The previous time sample (both channels).
    prev: [f64; 2],
    /// Distance from the previous time sample to the next grid point, in units of Δx,
    /// in (0, 1].
    ahead: f64,
}

impl Resampler {
    pub fn new(dx: f64) -> Self {
        assert!(dx > 0.0 && dx.is_finite());
        Resampler { dx, prev: [0.0; 2], ahead: 1.0 }
    }

    /// The grid spacing Δx, m.
    pub fn dx(&self) -> f64 {
        self.dx
    }

    /// Takes the time sample `y` after the train ran `v·h` metres since the previous one,
    /// and calls `emit` with the channels at every distance grid point passed (none
    /// when v·h < the distance to the next one; several at high speed).
    #[inline]
    pub fn push(&mut self, y: [f64; 2], run: f64, mut emit: impl FnMut(f64, f64)) {
        let du = run / self.dx;
        let mut r = self.ahead;
        if r <= du {
            let inv = 1.0 / du;
            let [p0, p1] = self.prev;
            let (d0, d1) = (y[0] - p0, y[1] - p1);
            while r <= du {
                let f = r * inv;
                emit(p0 + f * d0, p1 + f * d1);
                r += 1.0;
            }
        }
        // du ≥ 0 (the speed is never negative) keeps `ahead` in (0, 1].
        self.ahead = r - du;
        self.prev = y;
    }

    /// The state (previous sample, distance ahead), for serialisation.
    pub fn state(&self) -> [f64; 3] {
        [self.prev[0], self.prev[1], self.ahead]
    }

    /// Restores [`Resampler::state`] (checked).
    pub fn set_state(&mut self, s: [f64; 3]) -> Result<(), String> {
        if !(s.iter().all(|x| x.is_finite()) && s[2] > 0.0 && s[2] <= 1.0) {
            return Err("resampler state out of range".into());
        }
        self.prev = [s[0], s[1]];
        self.ahead = s[2];
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sinusoid in distance, sampled in time while the speed changes, comes out on
    /// the distance grid with the interpolation error bound.
    #[test]
    fn a_wave_in_distance_comes_out_at_its_grid_points() {
        let (dx, fs) = (0.025, 2048.0);
        let lambda = 5.0;
        let mut r = Resampler::new(dx);
        let (mut x, mut v) = (0.0, 20.0);
        let mut out = vec![];
        for _ in 0..40_000 {
            let (h, a) = (1.0 / fs, 1.2);
            v += a * h;
            x += v * h;
            let y = (2.0 * std::f64::consts::PI * x / lambda).sin();
            r.push([y, -y], v * h, |a, b| out.push((a, b)));
        }
        // Grid point j is at x = j·Δx (the first time sample sits at x = V·h).
        let f = 2.0 * std::f64::consts::PI * 30.0 / lambda / fs;
        for (j, &(a, b)) in out.iter().enumerate().skip(2) {
            let want = (2.0 * std::f64::consts::PI * ((j + 1) as f64 * dx) / lambda).sin();
            assert!((a - want).abs() < f * f, "grid point {j}: {a} vs {want}");
            assert_eq!(a, -b);
        }
        let n = out.len() as f64;
        assert!((n * dx - x).abs() < dx, "{n} grid points over {x} m");
    }

    #[test]
    fn standing_still_emits_nothing_and_a_long_run_emits_several() {
        let mut r = Resampler::new(0.5);
        let mut n = 0;
        r.push([1.0, 1.0], 0.0, |_, _| n += 1);
        assert_eq!(n, 0);
        r.push([2.0, 2.0], 1.6, |_, _| n += 1);
        assert_eq!(n, 3);
        assert!((r.state()[2] - 0.8).abs() < 1e-12);
    }
}
