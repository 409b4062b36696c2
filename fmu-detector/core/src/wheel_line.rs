//! Where the wheel's out-of-roundness line is, so that the notch sits on it.
//!
//! A wheel that is not quite round shakes the bogie once per turn: a line at 1/(πD)
//! cycles per metre of track. The detector's band-pass on travelled distance has a
//! notch there ([`crate::detector::NOTCH_Q`]). But the distance is the integral of the
//! speed *input*: with that input (1 + ε) times the true speed, the line lies at
//! 1/(πD·(1 + ε)) cycles per metre of the detector's distance, and a 5 % error leaves
//! it 14 dB above the notch's floor. On a vehicle whose track response is weak next to
//! the line (the regional DMU at 80 km/h), that leak alone moves the correlation
//! features as far as a failed damper does.
//!
//! So the detector looks for the line in the band-passed channels before the notch
//! (zoom analysis): each channel is demodulated at the nominal line 1/(πD) and summed
//! over blocks of [`BLOCK_TURNS`] nominal wheel turns; the last [`BLOCKS`] block sums
//! give the power at the line positions ε = j·[`SEARCH_STEP`] within ±[`SEARCH`],
//! channels added. A line is taken as the wheel's when it is
//! - [`PEAK_OVER_MEDIAN`] times the median power of the band (a line, not the track's
//!   broadband response), and
//! - [`PEAK_OVER_OTHERS`] times every other position more than [`APART`] away (one line:
//!   a jointed track's comb of harmonics 1/L_rail apart is left alone), and
//! - steady: its phase holds over the span ([`STEADY`]; a lightly damped resonance of a
//!   bogie with failed dampers, excited by the track, makes a narrow peak too, but its
//!   phase wanders).
//!
//! Its position (refined between the search points) is rounded to the notch steps of
//! [`NOTCH_STEP`]. The notch moves there when two analyses in a row put the line on a
//! step other than the notch's,
//! - within the speed tolerance (a speed error the detector is told to expect; farther
//!   out, narrow peaks of a bogie with failed dampers were seen), and
//! - where the notch leaves it at [`LEAK`] or more of the rest of the channels
//!   ([`WheelLine::leak`]: a weak line beside a strong track response moves nothing).
//!
//! The detector's windows are then not valid while the data that passed the old notch
//! would carry its leak into them at LEAK or more ([`WheelLine::holds`]); the verdict and
//! the alarm stay as they were. Without a line (round wheels) or with the line where the
//! notch is, the notch never moves, and every output is what it was without this search.

use crate::bandpass::{notch, notch_gain, Section};
use crate::detector::NOTCH_Q;
use std::f64::consts::PI;

/// A line found: its relative position ε (at f₀/(1 + ε)), its mean square and the
/// mean square of the rest of the band-passed channels (both channels added, (m/s²)²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Line {
    pub eps: f64,
    pub line: f64,
    pub rest: f64,
}

/// Block length, nominal wheel turns (πD).
pub const BLOCK_TURNS: f64 = 4.0;
/// Blocks the analysis reads (24 × 4 turns of a 0.84 m wheel: 253 m of track).
pub const BLOCKS: usize = 24;
/// Blocks before the first analysis, and blocks between two analyses (each 63 m for a
/// 0.84 m wheel; one block while a move waits for its confirmation): a strong line (the
/// one that matters) stands out of a short span already.
pub const MIN_BLOCKS: usize = 6;
pub const ANALYSE_EVERY: u64 = 6;
/// Half-width of the search (relative line position) and its step.
pub const SEARCH: f64 = 0.1;
pub const SEARCH_STEP: f64 = 0.01;
/// The notch's positions: f₀/(1 + k·NOTCH_STEP), |k| ≤ MAX_STEPS.
pub const NOTCH_STEP: f64 = 0.0125;
pub const MAX_STEPS: i32 = 8;
/// The line's power over the band's median, and over any other position more than
/// APART away.
pub const PEAK_OVER_MEDIAN: f64 = 8.0;
pub const PEAK_OVER_OTHERS: f64 = 2.5;
pub const APART: f64 = 0.02;
/// The least steadiness of a wheel's line ([`WheelLine::find`]).
pub const STEADY: f64 = 0.8;
/// The notch moves only for a line it leaves at this share of the rest's mean square or
/// more ([`WheelLine::leak`]; 0.4 %, the line's amplitude at −24 dB of the rest's rms;
/// the rest over the span, or over its newest third where that is less).
/// Measured on independent signals (healthy, 80–125 km/h, speed error ±5 %, lines
/// 0.2–0.6 m/s²): the code before this search raised its damper alarms at a leak of
/// 0.6 % and more, and windows scored 6 or more from 0.15 % (2 of 19 runs below 0.4 %,
/// 5 of 13 above).
pub const LEAK: f64 = 0.004;

const N_SEARCH: usize = (2.0 * SEARCH / SEARCH_STEP + 0.5) as usize + 1;

/// The line search of both channels.
#[derive(Clone, Debug, PartialEq)]
pub struct WheelLine {
    /// Wheel diameter and grid spacing, m (what it was made with).
    d: f64,
    dx: f64,
    /// Nominal line 1/(πD), cycles per metre, and the distance between two demodulated
    /// samples, m.
    f0: f64,
    step: f64,
    /// Grid samples per demodulated sample, and grid samples until the next one.
    every: u64,
    countdown: u64,
    /// The farthest line position the notch follows (relative).
    reach: f64,
    /// The block turn at each search position (derived from the above).
    turns: [[f64; 2]; N_SEARCH],
    /// Demodulated samples per block.
    per_block: u64,
    /// e^{−j2π f₀·step}: the demodulator's turn per sample.
    turn: [f64; 2],
    /// The demodulator e^{−j2π f₀ x} at the next sample.
    phasor: [f64; 2],
    /// The open block's sums (re, im per channel, then Σz² per channel) and its
    /// samples.
    open: [f64; 6],
    in_open: u64,
    /// The closed blocks' sums, a ring (`at`: the oldest once full), and how many.
    ring: [[f64; 6]; BLOCKS],
    at: usize,
    filled: usize,
    /// The notch's step, and the step the last analysis found the line on when that
    /// differed (a move needs two in a row).
    pub notch: i32,
    pending: Option<i32>,
    /// Blocks closed since the last analysis.
    since: u64,
    /// Detector hops since the notch last moved (`NEVER`: it has not), and the leak
    /// ([`WheelLine::leak`]) the notch had left before that move.
    moved: u64,
    moved_leak: f64,
}

/// `moved` of a notch that never moved.
pub const NEVER: u64 = u64::MAX / 2;

impl WheelLine {
    /// The search for a wheel of diameter `d` (m), on channels sampled every `dx`
    /// metres (the band-passed distance grid), taking every `every`-th sample (the line
    /// must lie well below 1/(2·every·dx)). The notch follows a line found up to
    /// `reach` (relative) off the nominal, at most ±MAX_STEPS steps.
    pub fn new(d: f64, dx: f64, every: u64, reach: f64) -> Self {
        let every = every.max(1);
        let step = every as f64 * dx;
        let f0 = 1.0 / (PI * d);
        let per_block = ((BLOCK_TURNS * PI * d / step).round() as u64).max(1);
        let w = -2.0 * PI * f0 * step;
        let mut line = WheelLine {
            d,
            dx,
            f0,
            step,
            every,
            reach,
            countdown: every,
            per_block,
            turn: [libm::cos(w), libm::sin(w)],
            phasor: [1.0, 0.0],
            open: [0.0; 6],
            in_open: 0,
            ring: [[0.0; 6]; BLOCKS],
            at: 0,
            filled: 0,
            notch: 0,
            pending: None,
            since: 0,
            moved: NEVER,
            moved_leak: 0.0,
            turns: [[1.0, 0.0]; N_SEARCH],
        };
        line.turns = std::array::from_fn(|j| line.block_turn(-SEARCH + j as f64 * SEARCH_STEP));
        line
    }

    /// The same search with nothing seen yet (the notch nominal).
    pub fn cleared(&self) -> Self {
        WheelLine::new(self.d, self.dx, self.every, self.reach)
    }

    /// The notch frequency of step `k`, cycles per metre.
    pub fn notch_frequency(&self, k: i32) -> f64 {
        self.f0 / (1.0 + k as f64 * NOTCH_STEP)
    }

    /// The notch section at the current step, for the band-pass on the grid.
    pub fn notch_section(&self) -> Section {
        notch(self.notch_frequency(self.notch), NOTCH_Q, 1.0 / self.dx)
    }

    /// One grid sample passed: whether the search takes this one ([`WheelLine::take`]).
    #[inline(always)]
    pub fn tick(&mut self) -> bool {
        self.countdown -= 1;
        if self.countdown != 0 {
            return false;
        }
        self.countdown = self.every;
        true
    }

    /// The grid sample [`WheelLine::tick`] chose, both channels (band-passed, before
    /// the notch).
    #[inline(never)]
    pub fn take(&mut self, z1: f64, z2: f64) {
        let [c, s] = self.phasor;
        self.open[0] += z1 * c;
        self.open[1] += z1 * s;
        self.open[2] += z2 * c;
        self.open[3] += z2 * s;
        self.open[4] += z1 * z1;
        self.open[5] += z2 * z2;
        let [tc, ts] = self.turn;
        self.phasor = [c * tc - s * ts, c * ts + s * tc];
        self.in_open += 1;
        if self.in_open < self.per_block {
            return;
        }
        // The phasor's length drifts by rounding only: set it back to 1 once a block.
        let [c, s] = self.phasor;
        let r = (c * c + s * s).sqrt();
        self.phasor = [c / r, s / r];
        self.ring[self.at] = std::mem::take(&mut self.open);
        self.at = (self.at + 1) % BLOCKS;
        self.filled = (self.filled + 1).min(BLOCKS);
        self.in_open = 0;
        self.since += 1;
    }

    /// Whether an analysis is due: enough blocks, and ANALYSE_EVERY of them since the
    /// last one (one while a move waits for its confirmation).
    pub fn due(&self) -> bool {
        self.filled >= MIN_BLOCKS && self.since >= if self.pending.is_some() { 1 } else { ANALYSE_EVERY }
    }

    /// The block sums held, oldest first.
    fn in_order(&self) -> ([[f64; 6]; BLOCKS], usize) {
        let n = self.filled;
        let oldest = (self.at + BLOCKS - n) % BLOCKS;
        let mut b = [[0.0; 6]; BLOCKS];
        for (i, o) in b[..n].iter_mut().enumerate() {
            *o = self.ring[(oldest + i) % BLOCKS];
        }
        (b, n)
    }

    /// e^{−j2π (f − f₀)·block length}: how the block sums of a line at relative
    /// position `eps` turn from one block to the next.
    fn block_turn(&self, eps: f64) -> [f64; 2] {
        let w = -2.0 * PI * (self.f0 / (1.0 + eps) - self.f0) * self.per_block as f64 * self.step;
        [libm::cos(w), libm::sin(w)]
    }

    /// The power of the blocks `b` (oldest first) at the line position whose block turn
    /// is `turn`, channels added.
    fn power(b: &[[f64; 6]], turn: [f64; 2]) -> f64 {
        Self::sums(b, turn).iter().map(|x| x * x).sum()
    }

    /// X = Σ c_b e^{−jω b} of each channel (re, im), up to a common phase.
    fn sums(b: &[[f64; 6]], [wc, ws]: [f64; 2]) -> [f64; 4] {
        // Horner, newest block first.
        let mut acc = [0.0; 4];
        for c in b.iter().rev() {
            for ch in 0..2 {
                let (re, im) = (acc[2 * ch], acc[2 * ch + 1]);
                acc[2 * ch] = re * wc - im * ws + c[2 * ch];
                acc[2 * ch + 1] = re * ws + im * wc + c[2 * ch + 1];
            }
        }
        acc
    }

    /// Where the line is, if one line stands out of the band.
    pub fn find(&self) -> Option<Line> {
        if self.filled < MIN_BLOCKS {
            return None;
        }
        let eps = |j: usize| -SEARCH + j as f64 * SEARCH_STEP;
        let (b, n) = self.in_order();
        let p: [f64; N_SEARCH] = std::array::from_fn(|j| Self::power(&b[..n], self.turns[j]));
        let top = (0..N_SEARCH).fold(0, |b, j| if p[j] > p[b] { j } else { b });
        let mut sorted = p;
        sorted.sort_by(f64::total_cmp);
        let median = sorted[N_SEARCH / 2];
        let apart = (APART / SEARCH_STEP).round() as usize;
        let others = (0..N_SEARCH).filter(|j| j.abs_diff(top) > apart).map(|j| p[j]).fold(0.0, f64::max);
        if !(p[top] > PEAK_OVER_MEDIAN * median && p[top] > PEAK_OVER_OTHERS * others) {
            return None;
        }
        // The peak between the search points: the vertex of the parabola through the
        // top three (on ln P, exact for a Gaussian-like main lobe).
        let mut at = eps(top);
        if top > 0 && top + 1 < N_SEARCH {
            let (a, b, c) = (libm::log(p[top - 1]), libm::log(p[top]), libm::log(p[top + 1]));
            let den = a - 2.0 * b + c;
            if den < 0.0 {
                at += 0.5 * (a - c) / den * SEARCH_STEP;
            }
        }
        // And on a fine grid around that (a tenth of the search step): the line's
        // amplitude is read at its top.
        let fine = (-5..=5).map(|i| {
            let e = at + i as f64 * 0.1 * SEARCH_STEP;
            let turn = self.block_turn(e);
            (e, turn, Self::sums(&b[..n], turn))
        });
        let power = |x: &[f64; 4]| x.iter().map(|v| v * v).sum::<f64>();
        let mut best = (at, [1.0, 0.0], [0.0; 4], f64::NEG_INFINITY);
        for (e, turn, x) in fine {
            if power(&x) > best.3 {
                best = (e, turn, x, power(&x));
            }
        }
        let (at, turn, x, _) = best;
        // A wheel's line keeps its phase over the whole span; a lightly damped
        // resonance excited by the track (a narrow band, not a line) does not.
        if Self::steadiness(&b[..n], turn) < STEADY {
            return None;
        }
        // Its mean square: amplitude A = 2|X|/N over the N samples held, A²/2 per
        // channel; and the channels' whole mean square.
        // (The block sums of a line off f₀ are smaller by the Dirichlet kernel of its
        // turn within a block: that is divided out.)
        let samples = (n as u64 * self.per_block) as f64;
        let u = PI * (self.f0 / (1.0 + at) - self.f0) * self.step;
        let p = self.per_block as f64;
        let kernel = if u.abs() < 1e-12 { 1.0 } else { libm::sin(u * p) / (p * libm::sin(u)) };
        let line = 2.0 * power(&x) / (samples * samples * kernel * kernel);
        // The rest: over the whole span, or over its newest third where that is less (a
        // falling speed brings the track's response down beside the line, and the
        // windows to come see the newest of it).
        let mean_square =
            |b: &[[f64; 6]]| b.iter().map(|c| c[4] + c[5]).sum::<f64>() / (b.len() as u64 * self.per_block) as f64;
        let whole = mean_square(&b[..n]).min(mean_square(&b[n - n / 3..n]));
        // The line is measured over the whole span: where it fell in the newest third
        // with the rest, it may exceed that third's mean square. The rest is then taken
        // as a thousandth of it, so that the leak stays finite (and a saved state too).
        let rest = (whole - line).max(1e-3 * whole).max(f64::MIN_POSITIVE);
        Some(Line { eps: at, line, rest })
    }

    /// The share of what the band-passed channels carry that the line leaves behind the
    /// notch at step `k`: |H|² of that notch at the line times the line's mean square,
    /// over the rest's.
    pub fn leak(&self, l: &Line, k: i32) -> f64 {
        let g = notch_gain(self.notch_frequency(k), NOTCH_Q, 1.0 / self.dx, self.f0 / (1.0 + l.eps));
        g * g * l.line / l.rest
    }

    /// How steady the line at `eps` is over the blocks held: |X₁ + X₂ + X₃|² over
    /// (|X₁| + |X₂| + |X₃|)² of the three thirds' sums in one phase frame, channels
    /// added (1: one phase throughout; about 1/3 for a narrow band of noise).
    fn steadiness(b: &[[f64; 6]], [wc, ws]: [f64; 2]) -> f64 {
        let n = b.len();
        let mut thirds = [[0.0; 4]; 3];
        let mut rot = [1.0, 0.0];
        for (i, b) in b.iter().enumerate() {
            let t = &mut thirds[(3 * i / n).min(2)];
            for ch in 0..2 {
                let (re, im) = (b[2 * ch], b[2 * ch + 1]);
                t[2 * ch] += re * rot[0] - im * rot[1];
                t[2 * ch + 1] += re * rot[1] + im * rot[0];
            }
            rot = [rot[0] * wc - rot[1] * ws, rot[0] * ws + rot[1] * wc];
        }
        let (mut whole, mut parts) = (0.0, 0.0);
        for ch in 0..2 {
            let (mut re, mut im, mut sum) = (0.0, 0.0, 0.0);
            for t in &thirds {
                re += t[2 * ch];
                im += t[2 * ch + 1];
                sum += libm::hypot(t[2 * ch], t[2 * ch + 1]);
            }
            whole += re * re + im * im;
            parts += sum * sum;
        }
        if parts > 0.0 {
            whole / parts
        } else {
            0.0
        }
    }

    /// After a closed block: the notch's new step when the line has moved off it (two
    /// analyses in a row agreeing), else `None`.
    pub fn analyse(&mut self) -> Option<i32> {
        self.since = 0;
        // A line within the reach that the notch where it is leaves standing out.
        let line = self.find().filter(|l| l.eps.abs() <= self.reach);
        let Some((Line { eps, .. }, leak)) = line.map(|l| (l, self.leak(&l, self.notch))).filter(|(_, k)| *k >= LEAK)
        else {
            self.pending = None;
            return None;
        };
        let k = ((eps / NOTCH_STEP).round() as i32).clamp(-MAX_STEPS, MAX_STEPS);
        if k == self.notch {
            self.pending = None;
            return None;
        }
        if self.pending == Some(k) {
            self.notch = k;
            self.pending = None;
            self.moved = 0;
            self.moved_leak = leak;
            return Some(k);
        }
        self.pending = Some(k);
        None
    }

    /// One detector hop passed.
    pub fn hop(&mut self) {
        self.moved = self.moved.saturating_add(1).min(NEVER);
    }

    /// Whether a window of `nb` hops still holds enough data that passed the notch
    /// before its last move to carry that leak at LEAK or more: a share φ of the window
    /// brings φ times the leak, so the window is read again once φ < LEAK / leak (and
    /// two hops more, for the filters to settle).
    pub fn holds(&self, nb: usize) -> bool {
        if self.moved >= NEVER || self.moved_leak <= LEAK {
            return false;
        }
        let share = 1.0 - LEAK / self.moved_leak;
        (self.moved as f64) < (nb as f64 * share).ceil() + 2.0
    }

    /// The dynamic state, for saving: numbers and counters.
    pub fn save(&self) -> (Vec<f64>, Vec<u64>) {
        let mut x = Vec::with_capacity(9 + 6 * BLOCKS);
        x.push(self.moved_leak);
        x.extend_from_slice(&self.phasor);
        x.extend_from_slice(&self.open);
        for b in &self.ring {
            x.extend_from_slice(b);
        }
        let pending = self.pending.map_or(0, |k| (k + MAX_STEPS + 1) as u64);
        let counters = vec![
            self.countdown,
            self.in_open,
            self.at as u64,
            self.filled as u64,
            (self.notch + MAX_STEPS) as u64,
            pending,
            self.since,
            self.moved,
        ];
        (x, counters)
    }

    /// Restores what [`WheelLine::save`] gave, or refuses it (changing nothing).
    pub fn load(&mut self, x: &[f64], counters: &[u64]) -> Result<(), String> {
        if x.len() != 9 + 6 * BLOCKS {
            return Err(format!("wheel-line state of {} numbers, expected {}", x.len(), 9 + 6 * BLOCKS));
        }
        let &[countdown, in_open, at, filled, notch, pending, since, moved] = counters else {
            return Err(format!("wheel-line state of {} counters, expected 8", counters.len()));
        };
        let span = 2 * MAX_STEPS as u64;
        if !(1..=self.every).contains(&countdown)
            || in_open >= self.per_block
            || at >= BLOCKS as u64
            || filled > BLOCKS as u64
            || notch > span
            || pending > span + 1
            || moved > NEVER
        {
            return Err("wheel-line counters out of range".into());
        }
        if x.iter().any(|v| !v.is_finite()) {
            return Err("a wheel-line sum is not finite".into());
        }
        if x[0] < 0.0 {
            return Err("a negative wheel-line leak".into());
        }
        self.moved_leak = x[0];
        self.phasor = [x[1], x[2]];
        self.open.copy_from_slice(&x[3..9]);
        for (b, v) in self.ring.iter_mut().zip(x[9..].chunks_exact(6)) {
            b.copy_from_slice(v);
        }
        self.countdown = countdown;
        self.in_open = in_open;
        self.since = since;
        self.moved = moved;
        self.at = at as usize;
        self.filled = filled as usize;
        self.notch = notch as i32 - MAX_STEPS;
        self.pending = (pending > 0).then(|| pending as i32 - MAX_STEPS - 1);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::XorShift;

    /// Gaussian noise by Box–Muller.
    fn gauss(r: &mut XorShift) -> f64 {
        let (u, v) = (r.uniform().max(1e-300), r.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * PI * v).cos()
    }

    /// A search fed `metres` of a line of amplitude `amp` at f₀/(1 + eps) on both
    /// channels (own phases), plus white noise of σ `sd`, and `extra` lines (position,
    /// amplitude).
    fn fed(eps: f64, amp: f64, sd: f64, extra: &[(f64, f64)], metres: f64) -> WheelLine {
        fed_by(eps, amp, &|_| sd, extra, metres)
    }

    /// [`fed`] with the noise's σ at distance x (m) `sd(x)`.
    fn fed_by(eps: f64, amp: f64, sd: &dyn Fn(f64) -> f64, extra: &[(f64, f64)], metres: f64) -> WheelLine {
        let (d, step) = (0.84, 0.05);
        let mut w = WheelLine::new(d, step, 4, 0.1);
        let mut r = XorShift::new(7);
        let f0 = 1.0 / (PI * d);
        for i in 0..(metres / step).round() as usize {
            let x = i as f64 * step;
            let mut z = [0.0; 2];
            for (ch, zc) in z.iter_mut().enumerate() {
                *zc = amp * (2.0 * PI * f0 / (1.0 + eps) * x + 1.3 * ch as f64).sin() + sd(x) * gauss(&mut r);
                for &(e, a) in extra {
                    *zc += a * (2.0 * PI * f0 / (1.0 + e) * x + 0.4).sin();
                }
            }
            if w.tick() {
                w.take(z[0], z[1]);
            }
        }
        w
    }

    #[test]
    fn a_line_off_the_nominal_is_found_where_it_is() {
        for eps in [-0.08, -0.05, -0.031, 0.0, 0.012, 0.05, 0.077] {
            let w = fed(eps, 0.3, 0.3, &[], 300.0);
            let got = w.find().unwrap_or_else(|| panic!("line at {eps} not found"));
            assert!((got.eps - eps).abs() < 0.004, "line at {eps}: found at {}", got.eps);
            // Two channels of A²/2 = 0.045 (m/s²)², and of σ² = 0.09 of noise (the
            // noise in the line's bin moves its estimate by about 10 %).
            assert!((got.line / 0.09 - 1.0).abs() < 0.25, "line at {eps}: mean square {}", got.line);
            assert!((got.rest / 0.18 - 1.0).abs() < 0.1, "rest mean square {}", got.rest);
        }
    }

    #[test]
    fn noise_alone_or_a_comb_of_lines_is_no_line() {
        for seed_len in [200.0, 300.0, 500.0] {
            assert_eq!(fed(0.0, 0.0, 0.3, &[], seed_len).find(), None, "noise over {seed_len} m");
        }
        // A jointed track's harmonics 1/25 m apart near the line: two of like strength.
        let comb = fed(0.053, 0.2, 0.1, &[(-0.053, 0.15)], 300.0);
        assert_eq!(comb.find(), None);
        // Too little track yet.
        let short = fed(0.05, 0.3, 0.1, &[], 50.0);
        assert_eq!(short.find(), None);
        assert!(!short.due());
    }

    #[test]
    fn the_notch_moves_after_two_analyses_and_only_off_its_step() {
        let mut w = fed(0.05, 0.3, 0.2, &[], 300.0);
        assert!(w.due());
        assert_eq!(w.analyse(), None, "one analysis is not enough");
        assert!(!w.due(), "the next analysis after the next block");
        assert_eq!(w.analyse(), Some(4), "5 % is step 4");
        assert_eq!(w.notch, 4);
        assert_eq!(w.analyse(), None, "on its step: no move");
        let mut nominal = fed(0.004, 0.3, 0.2, &[], 300.0);
        assert_eq!((nominal.analyse(), nominal.analyse()), (None, None));
        assert!((w.notch_frequency(4) - 1.0 / (PI * 0.84 * 1.05)).abs() < 1e-12);
    }

    #[test]
    fn a_weak_line_the_notch_leaves_below_the_rest_does_not_move_it() {
        // 0.08 m/s² in 0.3 m/s² of noise, 5 % off: found, but behind the notch where it
        // is it leaves 0.04 × 0.0064 / 0.18 = 0.14 % of the rest (< LEAK).
        let mut weak = fed(0.05, 0.08, 0.3, &[], 300.0);
        let l = weak.find().expect("the line is found");
        assert!(weak.leak(&l, 0) < LEAK && weak.leak(&l, 0) > 0.0, "{}", weak.leak(&l, 0));
        assert_eq!((weak.analyse(), weak.analyse()), (None, None));
        let strong = fed(0.05, 0.3, 0.2, &[], 300.0);
        let l = strong.find().unwrap();
        assert!(strong.leak(&l, 0) > 10.0 * LEAK, "{}", strong.leak(&l, 0));
        assert!(strong.leak(&l, 4) < 0.01 * LEAK, "on its step the notch takes it out");
    }

    /// A train braking: the track's response falls beside the line. The weak line of the
    /// test above, with the noise down from 0.3 to 0.12 m/s² over the newest third of the
    /// span (253 m): over the whole span the rest's mean square is 0.13 and the leak
    /// 0.19 %; over the newest third 0.029 and 0.9 %, what the windows to come carry. The
    /// notch follows it.
    #[test]
    fn the_leak_is_read_against_the_newest_third_when_the_rest_falls() {
        let span = BLOCKS as f64 * BLOCK_TURNS * PI * 0.84;
        let mut w = fed_by(0.05, 0.08, &|x| if x < span * 2.0 / 3.0 { 0.3 } else { 0.12 }, &[], span + 1.0);
        let l = w.find().expect("the line is found");
        assert!((l.rest / (2.0 * 0.12 * 0.12) - 1.0).abs() < 0.25, "rest mean square {}", l.rest);
        assert!(w.leak(&l, 0) > 2.0 * LEAK, "{}", w.leak(&l, 0));
        assert_eq!((w.analyse(), w.analyse()), (None, Some(4)));
        // A line alone, falling with the rest in the newest third (the line measured over
        // the span is more than that third holds): the leak stays finite, and the state
        // saves and loads.
        let mut w = fed_by(0.05, 0.0, &|_| 0.0, &[], 1.0);
        let mut r = XorShift::new(3);
        let f0 = 1.0 / (PI * 0.84);
        for i in 0..((span + 1.0) / 0.05).round() as usize {
            let x = i as f64 * 0.05;
            let a = if x < span * 2.0 / 3.0 { 2.0 } else { 0.2 };
            let z = a * (2.0 * PI * f0 / 1.05 * x).sin() + 1e-6 * gauss(&mut r);
            if w.tick() {
                w.take(z, z);
            }
        }
        let l = w.find().expect("the line is found");
        assert!(l.line > 2.0 * (2.0 * 0.2 * 0.2) && l.rest > 0.0, "{l:?}");
        // (The rest at a thousandth of the newest third's mean square: a leak of at most
        // 1000·|H|²·line/whole; clamped at the smallest float instead, it was 3·10³⁰⁶.)
        assert!(w.leak(&l, 0) < 1e6, "{}", w.leak(&l, 0));
        assert_eq!((w.analyse(), w.analyse()), (None, Some(4)));
        let (x, c) = w.save();
        assert!(x.iter().all(|v| v.is_finite()));
        let mut back = WheelLine::new(0.84, 0.05, 4, 0.1);
        back.load(&x, &c).unwrap();
        // The other way round (the train accelerating) the whole span is the less.
        let w = fed_by(0.05, 0.08, &|x| if x < span * 2.0 / 3.0 { 0.12 } else { 0.3 }, &[], span + 1.0);
        let l = w.find().expect("the line is found");
        assert!(
            (l.rest / (2.0 * (0.12f64.powi(2) * 2.0 + 0.09) / 3.0) - 1.0).abs() < 0.25,
            "rest mean square {}",
            l.rest
        );
    }

    #[test]
    fn after_a_move_the_window_waits_for_the_leaky_share_to_fall_below_the_limit() {
        let mut w = fed(0.05, 0.3, 0.2, &[], 300.0);
        let leak = w.leak(&w.find().unwrap(), 0);
        assert!(!w.holds(16), "no move yet");
        assert_eq!((w.analyse(), w.analyse()), (None, Some(4)));
        // The share φ may stay while φ·leak < LEAK.
        let wait = (16.0 * (1.0 - LEAK / leak)).ceil() as u64 + 2;
        for h in 0..wait {
            assert!(w.holds(16), "hop {h} of {wait}");
            w.hop();
        }
        assert!(!w.holds(16));
        assert!(wait > 10 && wait <= 18, "{wait}");
    }

    #[test]
    fn the_notch_follows_a_line_only_within_its_reach() {
        let mut w = fed(0.075, 0.3, 0.2, &[], 300.0);
        w.reach = 0.05 + NOTCH_STEP / 2.0;
        assert!(w.find().is_some(), "the line is there");
        assert_eq!((w.analyse(), w.analyse()), (None, None), "but beyond the speed tolerance");
        w.reach = 0.1;
        assert_eq!((w.analyse(), w.analyse()), (None, Some(6)));
    }

    #[test]
    fn the_state_round_trips_and_bad_states_are_refused() {
        let mut w = fed(0.05, 0.3, 0.2, &[], 250.0);
        w.analyse();
        let (x, c) = w.save();
        let mut v = WheelLine::new(0.84, 0.05, 4, 0.1);
        v.load(&x, &c).unwrap();
        assert_eq!(v, w);
        let before = v.clone();
        assert!(v.load(&x[1..], &c).is_err());
        let mut bad = c.clone();
        bad[3] = 99;
        assert!(v.load(&x, &bad).is_err());
        let mut nan = x.clone();
        nan[9] = f64::NAN;
        assert!(v.load(&nan, &c).is_err());
        assert_eq!(v, before, "a refused state changes nothing");
    }
}
