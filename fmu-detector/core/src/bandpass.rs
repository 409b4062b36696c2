//! The channel filters: a digital Butterworth band-pass designed like
//! scipy's `butter(order, [f_lo, f_hi], btype="band", output="sos", fs=fs)`
//! (analogue prototype, low-pass → band-pass transform, bilinear transform with
//! pre-warped edges), run as a cascade of biquad sections in transposed direct form II.
//!
//! Both channels use the same [`Design`], so the filter delays them equally and the
//! lag structure the CCC looks at is kept.

/// A small complex number (only what the design needs).
#[derive(Clone, Copy, Debug, PartialEq)]
struct C {
    re: f64,
    im: f64,
}

impl C {
    fn new(re: f64, im: f64) -> Self {
        C { re, im }
    }
    fn add(self, o: C) -> C {
        C::new(self.re + o.re, self.im + o.im)
    }
    fn sub(self, o: C) -> C {
        C::new(self.re - o.re, self.im - o.im)
    }
    fn mul(self, o: C) -> C {
        C::new(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)
    }
    fn scale(self, s: f64) -> C {
        C::new(self.re * s, self.im * s)
    }
    fn div(self, o: C) -> C {
        let d = o.re * o.re + o.im * o.im;
        C::new((self.re * o.re + self.im * o.im) / d, (self.im * o.re - self.re * o.im) / d)
    }
    fn sqrt(self) -> C {
        let r = (self.re * self.re + self.im * self.im).sqrt();
        let re = ((r + self.re) / 2.0).max(0.0).sqrt();
        let im = ((r - self.re) / 2.0).max(0.0).sqrt();
        C::new(re, if self.im < 0.0 { -im } else { im })
    }
}

/// One second-order section: b0 + b1 z⁻¹ + b2 z⁻² over 1 + a1 z⁻¹ + a2 z⁻².
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Section {
    pub b: [f64; 3],
    pub a: [f64; 2],
}

/// A band-pass design: `order` sections (the band-pass has order 2·`order`).
#[derive(Clone, Debug, PartialEq)]
pub struct Design {
    pub order: usize,
    pub f_lo: f64,
    pub f_hi: f64,
    pub fs: f64,
    pub sections: Vec<Section>,
}

/// Largest prototype order accepted (8 sections, a 16th-order band-pass).
pub const MAX_ORDER: usize = 8;

impl Design {
    /// The Butterworth band-pass of prototype order `order` with edges `f_lo` < `f_hi`
    /// (Hz, −3 dB) at sample rate `fs`.
    pub fn butterworth(order: usize, f_lo: f64, f_hi: f64, fs: f64) -> Result<Design, String> {
        if order == 0 || order > MAX_ORDER {
            return Err(format!("band-pass order {order} is outside 1..={MAX_ORDER}"));
        }
        if !(fs.is_finite() && fs > 0.0) {
            return Err(format!("sample rate {fs} Hz is not positive"));
        }
        if !(f_lo.is_finite() && f_hi.is_finite() && 0.0 < f_lo && f_lo < f_hi) {
            return Err(format!("band edges {f_lo}–{f_hi} Hz: need 0 < f_lo < f_hi"));
        }
        if f_hi >= 0.5 * fs {
            return Err(format!("upper band edge {f_hi:.3} Hz is not below the Nyquist frequency {:.3} Hz", 0.5 * fs));
        }
        let fs2 = 2.0 * fs;
        let wl = fs2 * libm::tan(std::f64::consts::PI * f_lo / fs);
        let wh = fs2 * libm::tan(std::f64::consts::PI * f_hi / fs);
        let bw = wh - wl;
        let w0sq = wl * wh;
        let n = order as i32;
        // Prototype poles −exp(iπm/(2N)), m = −N+1, −N+3, …, N−1; the band-pass has
        // two poles per prototype pole and N zeros at s = 0 (and N at infinity).
        let mut poles = Vec::with_capacity(2 * order);
        let mut m = -n + 1;
        while m < n {
            let ang = std::f64::consts::PI * m as f64 / (2.0 * n as f64);
            let p = C::new(-libm::cos(ang), -libm::sin(ang));
            let a = p.scale(bw / 2.0);
            let d = a.mul(a).sub(C::new(w0sq, 0.0)).sqrt();
            poles.push(a.add(d));
            poles.push(a.sub(d));
            m += 2;
        }
        // Bilinear transform.
        let mut gain = C::new(powi(bw, n) * powi(fs2, n), 0.0);
        let zp: Vec<C> = poles
            .iter()
            .map(|&p| {
                gain = gain.div(C::new(fs2, 0.0).sub(p));
                C::new(fs2, 0.0).add(p).div(C::new(fs2, 0.0).sub(p))
            })
            .collect();
        let k = gain.re;
        // Pair the poles: each with its conjugate; the real ones two by two.
        let mut complex: Vec<C> = zp.iter().copied().filter(|p| p.im > 1e-300_f64.max(1e-14 * p.re.abs())).collect();
        let mut real: Vec<f64> =
            zp.iter().filter(|p| p.im.abs() <= 1e-14 * p.re.abs().max(1e-300)).map(|p| p.re).collect();
        complex.sort_by(|a, b| a.re.partial_cmp(&b.re).unwrap_or(std::cmp::Ordering::Equal));
        real.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
        let mut sections = Vec::with_capacity(order);
        for p in complex {
            sections.push(Section { b: [1.0, 0.0, -1.0], a: [-2.0 * p.re, p.re * p.re + p.im * p.im] });
        }
        for pair in real.chunks(2) {
            let (p1, p2) = (pair[0], *pair.get(1).unwrap_or(&0.0));
            sections.push(Section { b: [1.0, 0.0, -1.0], a: [-(p1 + p2), p1 * p2] });
        }
        if sections.len() != order {
            return Err(format!("band-pass design produced {} sections for order {order}", sections.len()));
        }
        for b in sections[0].b.iter_mut() {
            *b *= k;
        }
        Ok(Design { order, f_lo, f_hi, fs, sections })
    }

    /// The Butterworth low-pass of order `order` (even: `order`/2 sections) with its
    /// −3 dB edge at `f_c` Hz at sample rate `fs` (scipy's `butter(order, f_c, fs=fs,
    /// output="sos")`: analogue prototype, bilinear transform with a pre-warped edge).
    pub fn butterworth_lowpass(order: usize, f_c: f64, fs: f64) -> Result<Design, String> {
        if order == 0 || order % 2 != 0 || order > 2 * MAX_ORDER {
            return Err(format!("low-pass order {order} is not even in 2..={}", 2 * MAX_ORDER));
        }
        if !(fs.is_finite() && fs > 0.0 && f_c.is_finite() && f_c > 0.0 && f_c < 0.5 * fs) {
            return Err(format!("low-pass edge {f_c} Hz must lie in (0, {}) Hz", 0.5 * fs));
        }
        let fs2 = 2.0 * fs;
        let wc = fs2 * libm::tan(std::f64::consts::PI * f_c / fs);
        let n = order as i32;
        let mut sections = Vec::with_capacity(order / 2);
        let mut gain = 1.0;
        // The prototype poles of the upper half plane, m = 1, 3, …, N − 1 (conjugate pairs).
        let mut m = 1;
        while m < n {
            let ang = std::f64::consts::PI * (m as f64) / (2.0 * n as f64);
            let p = C::new(-libm::sin(ang), libm::cos(ang)).scale(wc);
            let z = C::new(fs2, 0.0).add(p).div(C::new(fs2, 0.0).sub(p));
            // |fs2 − p|² for the pair; the zeros at z = −1 (two per section).
            let d = C::new(fs2, 0.0).sub(p);
            gain *= wc * wc / (d.re * d.re + d.im * d.im);
            sections.push(Section { b: [1.0, 2.0, 1.0], a: [-2.0 * z.re, z.re * z.re + z.im * z.im] });
            m += 2;
        }
        for b in sections[0].b.iter_mut() {
            *b *= gain;
        }
        Ok(Design { order, f_lo: 0.0, f_hi: f_c, fs, sections })
    }

    /// |H(e^{i 2π f / fs})| of the cascade.
    pub fn magnitude(&self, f: f64) -> f64 {
        let w = 2.0 * std::f64::consts::PI * f / self.fs;
        let z1 = C::new(libm::cos(w), -libm::sin(w)); // z⁻¹
        let z2 = z1.mul(z1);
        let mut h = C::new(1.0, 0.0);
        for s in &self.sections {
            let num = C::new(s.b[0], 0.0).add(z1.scale(s.b[1])).add(z2.scale(s.b[2]));
            let den = C::new(1.0, 0.0).add(z1.scale(s.a[0])).add(z2.scale(s.a[1]));
            h = h.mul(num.div(den));
        }
        (h.re * h.re + h.im * h.im).sqrt()
    }
}

/// A notch (RBJ biquad) at `f0` Hz with quality `q` (−3 dB width f0/q), unit gain
/// far from f0.
pub fn notch(f0: f64, q: f64, fs: f64) -> Section {
    let w0 = 2.0 * std::f64::consts::PI * f0 / fs;
    let alpha = libm::sin(w0) / (2.0 * q);
    let c = libm::cos(w0);
    let a0 = 1.0 + alpha;
    Section { b: [1.0 / a0, -2.0 * c / a0, 1.0 / a0], a: [-2.0 * c / a0, (1.0 - alpha) / a0] }
}

/// |H| of [`notch`]`(f0, q, fs)` at `f` Hz: with z·H = (2 cos ω − 2 cos ω₀)/(2 cos ω − 2 cos
/// ω₀ + 2jα sin ω), |H|² = (cos ω − cos ω₀)² / ((cos ω − cos ω₀)² + α² sin² ω).
pub fn notch_gain(f0: f64, q: f64, fs: f64, f: f64) -> f64 {
    let (w0, w) = (2.0 * std::f64::consts::PI * f0 / fs, 2.0 * std::f64::consts::PI * f / fs);
    let alpha = libm::sin(w0) / (2.0 * q);
    let d = libm::cos(w) - libm::cos(w0);
    let s = alpha * libm::sin(w);
    if d == 0.0 {
        return 0.0;
    }
    (d * d / (d * d + s * s)).sqrt()
}

impl Design {
    /// Appends a notch at `f0` Hz (if below 0.45 fs) to the cascade.
    pub fn with_notch(mut self, f0: f64, q: f64) -> Design {
        if f0.is_finite() && f0 > 0.0 && f0 < 0.45 * self.fs && self.sections.len() < MAX_SECTIONS {
            self.sections.push(notch(f0, q, self.fs));
        }
        self
    }
}

/// Sections a [`BandPass`] holds: the band-pass and one notch.
pub const MAX_SECTIONS: usize = MAX_ORDER + 1;

/// The band-pass of one channel: the sections of a [`Design`] and their states.
#[derive(Clone, Debug, PartialEq)]
pub struct BandPass {
    sections: [Section; MAX_SECTIONS],
    state: [[f64; 2]; MAX_SECTIONS],
    n: usize,
}

impl BandPass {
    pub fn new(d: &Design) -> Self {
        let mut f = BandPass {
            sections: [Section { b: [0.0; 3], a: [0.0; 2] }; MAX_SECTIONS],
            state: [[0.0; 2]; MAX_SECTIONS],
            n: 0,
        };
        f.set_design(d);
        f
    }

    /// New coefficients (speed changed), keeping the section states.
    pub fn set_design(&mut self, d: &Design) {
        self.n = d.sections.len();
        self.sections[..self.n].copy_from_slice(&d.sections);
    }

    pub fn reset(&mut self) {
        self.state = [[0.0; 2]; MAX_SECTIONS];
    }

    #[inline]
    pub fn filter(&mut self, x: f64) -> f64 {
        let mut y = x;
        for (s, st) in self.sections[..self.n].iter().zip(self.state.iter_mut()) {
            let out = s.b[0] * y + st[0];
            st[0] = s.b[1] * y - s.a[0] * out + st[1];
            st[1] = s.b[2] * y - s.a[1] * out;
            y = out;
        }
        y
    }

    /// The section states, for saving (2 values per section).
    pub fn states(&self) -> &[[f64; 2]] {
        &self.state[..self.n]
    }

    /// Number of sections in use.
    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    pub fn set_states(&mut self, s: &[[f64; 2]]) {
        let n = s.len().min(self.n);
        self.state[..n].copy_from_slice(&s[..n]);
    }
}

/// The band-pass of both channels: one design, a state per channel, the two channels
/// filtered together (the compiler packs them into one SSE2 register: every section
/// is 5 packed multiplications and 4 additions for both). The operations and their
/// order are those of [`BandPass::filter`], so each channel's output is bit-identical to
/// a [`BandPass`] of its own.
#[derive(Clone, Debug, PartialEq)]
pub struct StereoBandPass {
    /// Coefficients per section: [b0, b1, b2, a1, a2], each for both channels.
    coef: [[Pair; 5]; MAX_SECTIONS],
    /// States per section: [s0, s1], each for both channels.
    state: [[Pair; 2]; MAX_SECTIONS],
    n: usize,
}

/// A value per channel, 16-byte aligned (an SSE2 memory operand as it is).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(16))]
struct Pair([f64; 2]);

const ZERO: Pair = Pair([0.0; 2]);

impl StereoBandPass {
    pub fn new(d: &Design) -> Self {
        let mut f = StereoBandPass { coef: [[ZERO; 5]; MAX_SECTIONS], state: [[ZERO; 2]; MAX_SECTIONS], n: 0 };
        f.set_design(d);
        f
    }

    /// New coefficients (speed changed), keeping the section states.
    pub fn set_design(&mut self, d: &Design) {
        self.n = d.sections.len().min(MAX_SECTIONS);
        for (c, s) in self.coef.iter_mut().zip(&d.sections) {
            let k = [s.b[0], s.b[1], s.b[2], s.a[0], s.a[1]];
            for (ci, ki) in c.iter_mut().zip(k) {
                *ci = Pair([ki, ki]);
            }
        }
    }

    pub fn reset(&mut self) {
        self.state = [[ZERO; 2]; MAX_SECTIONS];
    }

    /// Filters one sample of each channel.
    #[inline]
    pub fn filter(&mut self, x: [f64; 2]) -> [f64; 2] {
        // The usual cascades (4 sections, with or without the notch) unrolled; the
        // same operations in the same order whatever the path.
        match self.n {
            4 => self.cascade::<4>(x),
            5 => self.cascade::<5>(x),
            n => self.cascade_n(x, n),
        }
    }

    /// [`StereoBandPass::filter`], and also the input of the last section (that of the
    /// notch, in a design that ends with one): the same operations in the same order.
    #[inline]
    pub fn filter_tap(&mut self, x: [f64; 2]) -> ([f64; 2], [f64; 2]) {
        let n = self.n;
        if n == 0 {
            return (x, x);
        }
        let pre = match n {
            5 => self.sections(x, 0, 4),
            n => self.sections(x, 0, n - 1),
        };
        (pre, self.sections(pre, n - 1, n))
    }

    /// New coefficients of section `i` (the notch moved), keeping its state.
    pub fn set_section(&mut self, i: usize, s: &Section) {
        if i < self.n {
            let k = [s.b[0], s.b[1], s.b[2], s.a[0], s.a[1]];
            for (ci, ki) in self.coef[i].iter_mut().zip(k) {
                *ci = Pair([ki, ki]);
            }
        }
    }

    #[inline(always)]
    fn cascade<const N: usize>(&mut self, x: [f64; 2]) -> [f64; 2] {
        self.cascade_n(x, N)
    }

    #[inline(always)]
    fn cascade_n(&mut self, x: [f64; 2], n: usize) -> [f64; 2] {
        self.sections(x, 0, n)
    }

    /// Sections `lo..hi` of the cascade.
    #[inline(always)]
    fn sections(&mut self, x: [f64; 2], lo: usize, hi: usize) -> [f64; 2] {
        let mut y = x;
        for (c, st) in self.coef[lo..hi].iter().zip(self.state[lo..hi].iter_mut()) {
            let [b0, b1, b2, a1, a2] = c.map(|p| p.0);
            let [t0, t1] = st.map(|p| p.0);
            let mut out = [0.0; 2];
            let mut s0 = [0.0; 2];
            let mut s1 = [0.0; 2];
            for ch in 0..2 {
                out[ch] = b0[ch] * y[ch] + t0[ch];
                s0[ch] = b1[ch] * y[ch] - a1[ch] * out[ch] + t1[ch];
                s1[ch] = b2[ch] * y[ch] - a2[ch] * out[ch];
            }
            *st = [Pair(s0), Pair(s1)];
            y = out;
        }
        y
    }

    /// Number of sections in use.
    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Section `i`'s state [s0, s1] of channel `ch` (0 or 1), for saving.
    pub fn state(&self, ch: usize, i: usize) -> [f64; 2] {
        let s = &self.state[i];
        [s[0].0[ch], s[1].0[ch]]
    }

    /// Sets the states of channel `ch` (2 values per section; extra ones are ignored).
    pub fn set_states(&mut self, ch: usize, s: &[[f64; 2]]) {
        for (st, v) in self.state[..self.n].iter_mut().zip(s) {
            st[0].0[ch] = v[0];
            st[1].0[ch] = v[1];
        }
    }
}

/// The band edges for wavelengths `lambda_min`…`lambda_max` at speed `v`: f = V/Λ.
pub fn band(v: f64, lambda_min: f64, lambda_max: f64) -> (f64, f64) {
    (v / lambda_max, v / lambda_min)
}

/// x^n by repeated squaring, the same products in the same order as `f64::powi` gives on
/// Linux (compiler-builtins' `__powidf2`). `f64::powi` itself becomes a call to the C
/// library's `pow` on Windows targets (LLVM lowers it so for msvcrt), whose correctly
/// rounded x^n differs from the squarings in the last bits.
fn powi(mut x: f64, n: i32) -> f64 {
    let mut k = n.unsigned_abs();
    let mut r = 1.0;
    loop {
        if k & 1 != 0 {
            r *= x;
        }
        k >>= 1;
        if k == 0 {
            break;
        }
        x *= x;
    }
    if n < 0 {
        1.0 / r
    } else {
        r
    }
}

#[cfg(test)]
mod lowpass_tests {
    use super::*;

    /// The analogue Butterworth magnitude 1/√(1 + (f/f_c)^2N) at the pre-warped
    /// frequency, which the bilinear transform maps exactly.
    #[test]
    fn the_low_pass_has_the_butterworth_magnitude() {
        let (fs, fc) = (2048.0, 47.0);
        let d = Design::butterworth_lowpass(4, fc, fs).unwrap();
        let warp = |f: f64| libm::tan(std::f64::consts::PI * f / fs);
        for f in [0.5, 5.0, 20.0, 47.0, 100.0, 300.0, 900.0] {
            let want = 1.0 / (1.0 + (warp(f) / warp(fc)).powi(8)).sqrt();
            let got = d.magnitude(f);
            assert!((got - want).abs() < 1e-9 * want.max(1e-6), "{f} Hz: {got} vs {want}");
        }
        assert!((d.magnitude(0.0) - 1.0).abs() < 1e-12);
        assert!(Design::butterworth_lowpass(3, fc, fs).is_err());
        assert!(Design::butterworth_lowpass(4, 1100.0, fs).is_err());
    }
}

#[cfg(test)]
mod tap_tests {
    use super::*;

    #[test]
    fn the_notch_gain_is_the_sections_magnitude() {
        let fs = 40.0;
        for f in [0.1, 0.3, 0.36, 0.379, 0.4, 1.0, 5.0] {
            let d = Design { order: 0, f_lo: 0.0, f_hi: 0.0, fs, sections: vec![notch(0.379, 2.0, fs)] };
            let (got, want) = (notch_gain(0.379, 2.0, fs, f), d.magnitude(f));
            assert!((got - want).abs() < 1e-12, "{f}: {got} vs {want}");
        }
        // 5 % off the notch of Q = 2: about -14 dB.
        let g = notch_gain(0.379, 2.0, fs, 0.379 / 1.05);
        assert!((20.0 * g.log10() + 14.0).abs() < 0.5, "{g}");
    }

    /// The tapped cascade gives the plain cascade's bits, and its tap is the output of
    /// the sections before the notch alone; a moved notch keeps the sections' states.
    #[test]
    fn the_tap_is_the_band_pass_before_the_notch_bit_for_bit() {
        let band = Design::butterworth(4, 1.0 / 80.0, 0.5, 40.0).unwrap();
        let with = band.clone().with_notch(0.379, 2.0);
        let (mut plain, mut tapped, mut alone) =
            (StereoBandPass::new(&with), StereoBandPass::new(&with), StereoBandPass::new(&band));
        let mut r = crate::test_rng::XorShift::new(3);
        for i in 0..20_000 {
            let x = [r.uniform() - 0.5, r.uniform() - 0.5];
            if i == 10_000 {
                let moved = notch(0.36, 2.0, 40.0);
                plain.set_section(4, &moved);
                tapped.set_section(4, &moved);
            }
            let (pre, out) = tapped.filter_tap(x);
            let want = plain.filter(x);
            assert_eq!(out.map(f64::to_bits), want.map(f64::to_bits), "sample {i}");
            assert_eq!(pre.map(f64::to_bits), alone.filter(x).map(f64::to_bits), "sample {i}");
        }
    }
}
