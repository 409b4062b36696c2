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
#[derive(Clone, Copy, Debug)]
pub struct Resampler {
    /// Grid spacing Δx, m.
    dx: f64,
    /// The previous time sample (both channels).
    prev: [f64; 2],
    /// Distance from the previous time sample to the next grid point, in units of Δx,
    /// in (0, 1].
    ahead: f64,
    /// The speed of the latest [`Resampler::push`] and what it gave: the grid steps
    /// run per sample and their inverse. A master holds the speed, or sends the same
    /// value, over many samples: the three divisions are then done once. Derived from
    /// the inputs, so not part of the state (`u64::MAX`, a NaN, matches no speed).
    speed: (u64, f64, f64),
}

/// The state is the previous sample and the distance ahead (the speed cache is derived).
impl PartialEq for Resampler {
    fn eq(&self, o: &Self) -> bool {
        (self.dx, self.prev, self.ahead) == (o.dx, o.prev, o.ahead)
    }
}

impl Resampler {
    pub fn new(dx: f64) -> Self {
        assert!(dx > 0.0 && dx.is_finite());
        Resampler { dx, prev: [0.0; 2], ahead: 1.0, speed: (u64::MAX, 0.0, 0.0) }
    }

    /// The grid spacing Δx, m.
    pub fn dx(&self) -> f64 {
        self.dx
    }

    /// Takes the time sample `y` at speed `v` (m/s), after the train ran v·h metres since
    /// the previous one (h = 1/`fs`), and calls `emit` with the channels at every
    /// distance grid point passed (none when v·h < the distance to the next one; several
    /// at high speed). The divisions are done only when `v` changed.
    #[inline]
    pub fn push(&mut self, y: [f64; 2], v: f64, fs: f64, emit: impl FnMut(f64, f64)) {
        if v.to_bits() != self.speed.0 {
            let du = v.max(0.0) / fs / self.dx;
            self.speed = (v.to_bits(), du, 1.0 / du);
        }
        let (_, du, inv) = self.speed;
        self.advance(y, du, inv, emit);
    }

    /// The grid points passed in a run of `du` grid steps (`inv` = 1/du).
    #[inline(always)]
    fn advance(&mut self, y: [f64; 2], du: f64, inv: f64, mut emit: impl FnMut(f64, f64)) {
        let mut r = self.ahead;
        if r <= du {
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
            r.push([y, -y], v, fs, |a, b| out.push((a, b)));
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

    /// A held speed's divisions, kept, give the bits of the divisions done anew at
    /// every sample: the speed held, changing every sample, zero and negative (standing
    /// still).
    #[test]
    fn the_kept_divisions_give_the_bits_of_new_ones() {
        let (dx, fs) = (0.0256, 2048.0);
        let (mut a, mut b) = (Resampler::new(dx), Resampler::new(dx));
        let (mut oa, mut ob) = (vec![], vec![]);
        for k in 0..20_000 {
            let v = match k / 5000 {
                0 => 33.3,
                1 => 20.0 + 1e-3 * k as f64,
                2 => [0.0, -1.0, 12.5][k % 3],
                _ => 97.0 / (1.0 + (k % 7) as f64),
            };
            let y = [(k as f64 * 0.01).sin(), (k as f64 * 0.013).cos()];
            a.speed.0 = u64::MAX;
            a.push(y, v, fs, |p, q| oa.push((p.to_bits(), q.to_bits())));
            b.push(y, v, fs, |p, q| ob.push((p.to_bits(), q.to_bits())));
            assert_eq!(a.state().map(f64::to_bits), b.state().map(f64::to_bits), "sample {k}");
        }
        assert_eq!(oa, ob);
        assert!(oa.len() > 5_000, "{} grid points", oa.len());
    }

    #[test]
    fn standing_still_emits_nothing_and_a_long_run_emits_several() {
        let mut r = Resampler::new(0.5);
        let mut n = 0;
        r.push([1.0, 1.0], 0.0, 1.0, |_, _| n += 1);
        assert_eq!(n, 0);
        r.push([2.0, 2.0], 1.6, 1.0, |_, _| n += 1);
        assert_eq!(n, 3);
        assert!((r.state()[2] - 0.8).abs() < 1e-12);
    }
}
