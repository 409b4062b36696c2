//! The health of the two accelerometers: which channel is faulty, and how, so that a
//! failed sensor is named as such instead of as a failed damper.
//!
//! Per time sample, on the raw input of each channel (a few comparisons and adds):
//! non-finite samples, runs of identical values, the block's extremes and how many
//! separate plateaus (two or more equal samples) sit exactly at them, and the second
//! difference d = a[n] − 2a[n−1] + a[n−2] (its sum of squares and largest value). Per
//! hop block (the detector's `update_interval`), with the band-passed energy of each
//! channel in the block:
//!
//! | kind | the block shows |
//! |---|---|
//! | non-finite | a NaN or infinite sample |
//! | stuck | the same value for [`STUCK_S`] s or more (a frozen reading; a constant) |
//! | clipping | [`CLIP_PLATEAUS`] or more separate plateaus at exactly the block's maximum or minimum, in two blocks running (a signal clipped at a rail; held inputs of a slow master touch a peak once) |
//! | spikes | a second difference above [`SPIKE_RATIO`] times the rest of the block's, at a sample the signal came back from ([`SPIKE_RETURN`]: a step of the signal, a force that changed at once, is none), in this channel only (a track event, a rail joint, reaches both channels within a block of each other) |
//! | burst | more than [`BURST_SHARE`] of the block's samples with a squared second difference [`BURST_RATIO`] times the channel's own level, in this channel only |
//! | dead | the band-passed energy [`DEAD_RATIO`] below the other channel's, or below its own level, where no damper failure puts it |
//! | gain | over the last [`GAIN_BLOCKS`] blocks, rms2/rms1 moved by a factor beyond 1 ± [`GAIN_CHANGE`] from the window's while the correlation stayed the window's, its CCC and its shape (the detector checks it; a damper failure changes both, see `Detector`'s gain check); the channel whose own level moved |
//!
//! Limits are relative: to the same block, to the channel's own level (a slow average
//! of its healthy blocks), to the other channel, and, for the energy ratio, to the
//! reference's healthy ln(rms2/rms1) at the speed and the failure signatures' range
//! there. A channel stays faulty until [`CLEAR_BLOCKS`] blocks in a row show nothing.

/// The kinds of sensor fault, in the order of the bits of [`Health::kinds`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    NonFinite,
    Stuck,
    Clipping,
    Spikes,
    Burst,
    Dead,
    Gain,
}

impl Kind {
    pub const ALL: [Kind; 7] =
        [Kind::NonFinite, Kind::Stuck, Kind::Clipping, Kind::Spikes, Kind::Burst, Kind::Dead, Kind::Gain];

    pub fn bit(self) -> u8 {
        1 << self as u8
    }

    /// What the log says.
    pub fn describe(self) -> &'static str {
        match self {
            Kind::NonFinite => "non-finite samples (NaN or infinite)",
            Kind::Stuck => "stuck (the same value over and over)",
            Kind::Clipping => "clipping (flat at its extremes: saturated)",
            Kind::Spikes => "spikes (single samples far off the signal)",
            Kind::Burst => "a burst of noise",
            Kind::Dead => "dead or disconnected (noise floor only)",
            Kind::Gain => "a sudden gain change (its level alone moved)",
        }
    }
}

/// A reading frozen for this long (s), over at least [`STUCK_UPDATES`] new inputs (a
/// master with long steps holds the inputs over each), is stuck.
pub const STUCK_S: f64 = 0.25;
pub const STUCK_UPDATES: u32 = 8;
/// Separate plateaus at a block's extreme that make clipping.
pub const CLIP_PLATEAUS: u32 = 3;
/// A second difference this many times the RMS of the rest of its block is a spike.
pub const SPIKE_RATIO: f64 = 12.0;
/// A spike comes back: the block's largest second difference d has a neighbour of the
/// opposite sign and at least a quarter of |d| on either side (a single sample off the
/// signal: a half on each, [`Block::d2_max_return`] = d²/2). A step of the signal has one
/// such neighbour only: a damper that fails at once, in a simulation without sensor
/// noise, steps the acceleration by its force, which is no sensor fault.
pub const SPIKE_RETURN: f64 = 0.25;
/// A block in which more than [`BURST_SHARE`] of the samples have a second difference
/// this many times the channel's level (in energy) holds a burst (a few such samples are
/// spikes).
pub const BURST_RATIO: f64 = 100.0;
pub const BURST_SHARE: f64 = 0.1;
/// Band-passed energy ratio (in RMS) below which a channel is dead: beyond every
/// damper failure.
pub const DEAD_RATIO: f64 = 10.0;
/// A gain change this large (relative) is named as one: the channels' RMS ratio over
/// the last [`GAIN_BLOCKS`] blocks moved by at least this factor from the window's, while
/// the correlation of those blocks is the window's (a damper failure changes both).
pub const GAIN_CHANGE: f64 = 0.5;
/// Blocks of the short window the gain check reads.
pub const GAIN_BLOCKS: usize = 4;

/// A change of a channel's second-difference energy (ln) this large says which channel's
/// gain stepped; one within HF_STILL of its level has not stepped.
pub const HF_STEP: f64 = 0.4;
pub const HF_STILL: f64 = 0.2;
/// Blocks without any sign before a faulty channel counts as good again.
pub const CLEAR_BLOCKS: u32 = 8;
/// Blocks a step of one channel's second-difference energy alone (beyond HF_STEP, the
/// other within HF_STILL) holds the damper verdict for, from its second block: a gain
/// step on its way into the gain check's short window ([`Health::gain_suspected`]); the
/// check reads it after GAIN_BLOCKS, a block or two later it is named.
pub const SUSPECT_BLOCKS: u32 = GAIN_BLOCKS as u32 + 2;
/// Weight of a new block in a channel's level (an average over about 16 blocks).
const LEVEL_WEIGHT: f64 = 1.0 / 16.0;

/// What one block of one channel showed (the per-sample statistics).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Block {
    pub n: u32,
    pub nonfinite: u32,
    /// Longest run of identical values, fresh samples, and whether a run was stuck
    /// (long enough in fresh samples and in time).
    pub longest_equal: u32,
    pub stuck: bool,
    pub max: f64,
    pub min: f64,
    /// Plateaus at exactly max / min, and the length of the current run at each.
    pub plateaus_max: u32,
    pub plateaus_min: u32,
    pub run_max: u32,
    pub run_min: u32,
    /// Σd², largest d² of the second difference, and the samples whose d² is beyond
    /// BURST_RATIO times the channel's level.
    pub d2_sum: f64,
    pub d2_max: f64,
    pub loud: u32,
    /// Whether the signal came back at the largest d²: the smaller of −d·d_before and
    /// −d·d_after, its neighbours' second differences (a single sample off the signal
    /// gives d = −2s between two of s: d²/2; a step of the signal has one neighbour of
    /// −d and one of about 0: 0). The largest is taken one sample late, when both of its
    /// neighbours are known.
    pub d2_max_return: f64,
}

/// Counts sample `x`'s second difference (after `prev`, newest first) in block `b`: its
/// energy, and whether it is loud against the channel's level `d2_level` (known after
/// `levels` blocks); and the previous sample's (`dh`: the last two, newest first) as the
/// largest, with its return, now that its neighbours are known.
#[inline(always)]
fn second_difference(b: &mut Block, x: f64, prev: [f64; 2], dh: &mut [f64; 2], levels: u32, d2_level: f64) {
    let d = x - 2.0 * prev[0] + prev[1];
    let d2 = d * d;
    b.d2_sum += d2;
    let c = dh[0];
    if c * c > b.d2_max {
        b.d2_max = c * c;
        b.d2_max_return = (-c * dh[1]).min(-c * d).max(0.0);
    }
    *dh = [d, c];
    b.loud += (levels >= 4 && d2 > BURST_RATIO * d2_level) as u32;
}

/// One channel's state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Channel {
    /// The last two finite samples (for the second difference) and how many there are.
    pub prev: [f64; 2],
    pub have: u32,
    /// The second differences of the last two samples, newest first (0 where unknown).
    pub dh: [f64; 2],
    /// Current run of identical values: fresh samples (each a new input), and all
    /// samples (held ones too).
    pub equal: u32,
    pub equal_time: u32,
    pub block: Block,
    /// The previous block's statistics (spikes are judged one block late, against the
    /// other channel's blocks around them).
    pub last: Block,
    /// Clipping seen in the previous block.
    pub clipped_before: bool,
    /// Slow averages of the healthy blocks: second-difference energy per sample
    /// (`levels` blocks so far) and ln of the band-passed energy (`energy_levels`
    /// blocks so far, from the first settled one).
    pub d2_level: f64,
    pub ln_energy: f64,
    pub levels: u32,
    pub energy_levels: u32,
    /// ln band energy of the newest block and of the one before (the gain check).
    pub ln_energy_now: f64,
    pub ln_energy_prev: f64,
    /// ln band energy of the newest HISTORY blocks, a ring (`at` the next to write),
    /// and how many are in it: which channel a gain change took place in.
    pub history: [f64; HISTORY],
    pub at: u32,
    pub filled: u32,
    /// Signs of a fault in the newest block (bits of [`Kind`]), the kinds of the
    /// current fault, and blocks in a row without a sign.
    pub signs: u8,
    pub kinds: u8,
    pub clean: u32,
    /// Blocks in a row in which this channel's second-difference energy stood stepped
    /// from its level alone (the other's within HF_STILL of its own), and its band
    /// energy against the other's moved the same way ([`Health::gain_suspected`]).
    pub suspect: u32,
}

impl Channel {
    #[inline]
    fn push(&mut self, x: f64) {
        let b = &mut self.block;
        // The common sample: finite, a new value, strictly inside the block's range
        // (which holds a finite sample already), with two before it. What the general
        // path below does to such a sample, without its branches: the run of equal
        // values restarts (the longest stays, at least 1), neither extreme's run goes
        // on, and the second difference counts.
        if self.have >= 2 && b.n > b.nonfinite && x < b.max && x > b.min && x != self.prev[0] {
            b.n += 1;
            self.equal = 1;
            self.equal_time = 1;
            b.run_max = 0;
            b.run_min = 0;
            second_difference(b, x, self.prev, &mut self.dh, self.levels, self.d2_level);
            b.longest_equal = b.longest_equal.max(1);
            self.prev = [x, self.prev[0]];
            self.have = 2;
            return;
        }
        self.push_general(x);
    }

    /// [`Channel::push`] for any sample.
    fn push_general(&mut self, x: f64) {
        let b = &mut self.block;
        b.n += 1;
        #[allow(clippy::eq_op)]
        if x - x != 0.0 {
            b.nonfinite += 1;
            self.equal = 0;
            self.have = 0;
            self.dh = [0.0; 2];
            return;
        }
        if self.have >= 1 && x == self.prev[0] {
            self.equal += 1;
            self.equal_time += 1;
        } else {
            self.equal = 1;
            self.equal_time = 1;
        }
        b.longest_equal = b.longest_equal.max(self.equal);
        if b.n == b.nonfinite + 1 {
            // The block's first finite sample.
            (b.max, b.min) = (x, x);
        }
        if x > b.max {
            (b.max, b.plateaus_max, b.run_max) = (x, 0, 1);
        } else if x == b.max {
            b.run_max = if self.have >= 1 && self.prev[0] == x { b.run_max + 1 } else { 1 };
            if b.run_max == 2 {
                b.plateaus_max += 1;
            }
        } else {
            b.run_max = 0;
        }
        if x < b.min {
            (b.min, b.plateaus_min, b.run_min) = (x, 0, 1);
        } else if x == b.min {
            b.run_min = if self.have >= 1 && self.prev[0] == x { b.run_min + 1 } else { 1 };
            if b.run_min == 2 {
                b.plateaus_min += 1;
            }
        } else {
            b.run_min = 0;
        }
        if self.have >= 2 {
            second_difference(b, x, self.prev, &mut self.dh, self.levels, self.d2_level);
        }
        self.prev = [x, self.prev[0]];
        self.have = (self.have + 1).min(2);
    }

    /// A sample that repeats the previous input (the master held it over a step
    /// longer than the grid period): it adds to the time of an identical run only.
    #[inline]
    fn hold(&mut self, stuck_samples: u32) {
        self.equal_time = self.equal_time.saturating_add(1);
        if self.equal >= STUCK_UPDATES && self.equal_time >= stuck_samples {
            self.block.stuck = true;
        }
    }

    /// The block's spike ratio: the largest d² against the mean of the others.
    fn spike_ratio(b: &Block) -> f64 {
        let n = b.n.saturating_sub(b.nonfinite + 3) as f64;
        if n < 8.0 {
            return 0.0;
        }
        let rest = (b.d2_sum - b.d2_max).max(0.0) / n;
        // A block without any other variation (a channel that froze) has no spikes.
        if rest > 0.0 {
            b.d2_max / rest
        } else {
            0.0
        }
    }
}

/// The limits of the band-passed energy ratio at the window's speed, from the
/// reference: ln(rms2/rms1) of a healthy bogie and the range the failure signatures
/// move it over.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RatioRange {
    /// ln(rms2/rms1) of a healthy bogie.
    pub healthy: f64,
    /// The smallest and largest shift of it over the failure signatures.
    pub shift_lo: f64,
    pub shift_hi: f64,
}

/// Both channels' health.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Health {
    pub ch: [Channel; 2],
    /// Samples a stuck run needs.
    pub stuck_samples: u32,
}

impl Health {
    pub fn new(fs: f64) -> Self {
        Health { ch: Default::default(), stuck_samples: ((STUCK_S * fs).round() as u32).max(8) }
    }

    /// Takes one time sample of each channel (raw, a new input).
    #[inline]
    pub fn push(&mut self, a1: f64, a2: f64) {
        let stuck = self.stuck_samples;
        let [c1, c2] = &mut self.ch;
        for (c, x) in [(c1, a1), (c2, a2)] {
            c.push(x);
            if c.equal >= STUCK_UPDATES && c.equal_time >= stuck {
                c.block.stuck = true;
            }
        }
    }

    /// A time sample of the inputs of the previous one, held by the master.
    #[inline]
    pub fn hold(&mut self) {
        let stuck = self.stuck_samples;
        self.ch[0].hold(stuck);
        self.ch[1].hold(stuck);
    }

    /// The end of a hop block, with the band-passed energy of each channel in it (Σy²
    /// over its distance grid points; `None` when not known) and the reference's range
    /// of ln(rms2/rms1) at the speed. Returns the channels whose fault started or
    /// ended in this block (bits 0 and 1).
    ///
    /// The checks against levels (energies, bursts, spikes) wait until `settled` (a
    /// full window of usable samples: the filters' start and the track's fade-in are
    /// over), and the levels learn from settled blocks only.
    /// `gain`: the detector's short window says one channel's gain changed (see
    /// [`Kind::Gain`]); which one, the channel's second-difference energy says where it
    /// stepped (the sensor's noise and the vibration above the track's band move with its
    /// gain and hardly with the track), else its band energy across the block where
    /// ln(E2/E1) stepped (a change of the track's roughness moves both; a gain step one).
    pub fn close_block(
        &mut self,
        energy: Option<[f64; 2]>,
        range: Option<RatioRange>,
        settled: bool,
        gain: bool,
    ) -> (u8, u8) {
        let energy = energy.filter(|_| settled);
        // The second-difference steps of the block being closed (and the one before),
        // read once: the gain-step suspicion and the gain's channel below.
        let steps = self.hf_steps();
        let alone = steps.and_then(|h| Self::alone_in(h).map(|i| (i, h[i])));
        let mut signs = [0u8; 2];
        let ratio = energy.map(|e| 0.5 * (libm::log(e[1].max(1e-300)) - libm::log(e[0].max(1e-300))));
        for i in 0..2 {
            let c = &self.ch[i];
            let b = &c.block;
            let mut s = 0u8;
            if b.nonfinite > 0 {
                s |= Kind::NonFinite.bit();
            }
            if b.stuck {
                s |= Kind::Stuck.bit();
            }
            let plateaus = b.plateaus_max + b.plateaus_min;
            if plateaus >= CLIP_PLATEAUS && c.clipped_before {
                s |= Kind::Clipping.bit();
            }
            // Bursts of the previous block: many samples far above the channel's level,
            // the other channel quiet around it (a track event reaches the rear axle τ
            // later, perhaps in the next block).
            let share = |b: &Block| if b.n > 0 { b.loud as f64 / b.n as f64 } else { 0.0 };
            let o = &self.ch[1 - i];
            let other_burst = share(&o.last).max(share(&o.block));
            if settled && share(&c.last) > BURST_SHARE && other_burst < 0.25 * BURST_SHARE {
                s |= Kind::Burst.bit();
            }
            // Spikes of the previous block: a sample the signal came back from, the
            // other channel quiet around it.
            let came_back = c.last.d2_max_return >= SPIKE_RETURN * c.last.d2_max;
            let sr = if came_back { Channel::spike_ratio(&c.last) } else { 0.0 };
            let other = Channel::spike_ratio(&o.last).max(Channel::spike_ratio(&o.block));
            let quiet_before = o.levels > 0;
            if settled && sr > SPIKE_RATIO * SPIKE_RATIO && other < 0.25 * SPIKE_RATIO * SPIKE_RATIO && quiet_before {
                s |= Kind::Spikes.bit();
            }
            // The step into a frozen reading is no spike, and a burst holds its own.
            if s & (Kind::Stuck.bit() | Kind::Burst.bit()) != 0 {
                s &= !Kind::Spikes.bit();
            }
            signs[i] = s;
        }
        // Dead: the energy ratio far outside what a damper failure does, on the
        // channel that fell; or a channel far below its own level while the other is
        // not.
        if let Some(e) = energy {
            let dead_ln = libm::log(DEAD_RATIO);
            if let Some(r) = ratio {
                let (lo, hi) = range.map_or((-dead_ln, dead_ln), |g| {
                    (g.healthy + g.shift_lo - dead_ln, g.healthy + g.shift_hi + dead_ln)
                });
                if r > hi {
                    signs[0] |= Kind::Dead.bit();
                }
                if r < lo {
                    signs[1] |= Kind::Dead.bit();
                }
            }
            for i in 0..2 {
                let c = &mut self.ch[i];
                let ln_e = libm::log(e[i].max(1e-300));
                c.ln_energy_prev = if c.energy_levels > 0 { c.ln_energy_now } else { ln_e };
                c.ln_energy_now = ln_e;
                if c.energy_levels >= 8 && ln_e < c.ln_energy - 2.0 * dead_ln {
                    let o = &self.ch[1 - i];
                    let other_fell = o.energy_levels >= 8 && libm::log(e[1 - i].max(1e-300)) < o.ln_energy - dead_ln;
                    if !other_fell {
                        signs[i] |= Kind::Dead.bit();
                    }
                }
            }
        }
        // A gain step moves the channel's band energy as its noise: the newest block's
        // ln(E_own/E_other) against the levels' has moved the same way, by at least half as
        // much (the track's high frequencies fluctuate without it).
        let band = |i: usize, h: f64| {
            let moved = |c: &Channel| c.ln_energy_now - c.ln_energy;
            let d = moved(&self.ch[i]) - moved(&self.ch[1 - i]);
            energy.is_some() && self.ch.iter().all(|c| c.energy_levels >= 4) && d * h > 0.0 && d.abs() > 0.5 * h.abs()
        };
        let alone = alone.filter(|&(i, h)| band(i, h)).map(|(i, _)| i);
        for (i, c) in self.ch.iter_mut().enumerate() {
            c.suspect = if alone == Some(i) { c.suspect.saturating_add(1) } else { 0 };
        }
        if let Some(e) = energy {
            for (c, e) in self.ch.iter_mut().zip(e) {
                c.history[c.at as usize] = libm::log(e.max(1e-300));
                c.at = (c.at + 1) % HISTORY as u32;
                c.filled = (c.filled + 1).min(HISTORY as u32);
            }
        }
        if gain {
            // A channel already faulty by its gain keeps the sign; else the one whose
            // level stepped.
            let i = match (0..2).find(|&i| self.ch[i].kinds & Kind::Gain.bit() != 0) {
                Some(i) => i,
                None => {
                    let back = |c: &Channel, k: usize| c.history[(c.at as usize + HISTORY - 1 - k) % HISTORY];
                    let full = self.ch.iter().all(|c| c.filled as usize == HISTORY);
                    // Where the step is: the split of the newest blocks from the older
                    // ones across which ln(E2/E1) moved most (the track's own changes
                    // move both channels and leave the ratio).
                    let ratio = |k: usize| back(&self.ch[1], k) - back(&self.ch[0], k);
                    let mean = |f: &dyn Fn(usize) -> f64, r: std::ops::Range<usize>| {
                        let n = r.len() as f64;
                        r.map(f).sum::<f64>() / n
                    };
                    let split = (1..HISTORY)
                        .map(|s| {
                            let d = mean(&ratio, 0..s) - mean(&ratio, s..HISTORY);
                            (d.abs() * ((s * (HISTORY - s)) as f64).sqrt(), s)
                        })
                        .fold((-1.0, 2), |a, b| if b.0 > a.0 { b } else { a })
                        .1;
                    let step = |c: &Channel| {
                        let f = |k: usize| back(c, k);
                        if full {
                            mean(&f, 0..split) - mean(&f, split..HISTORY)
                        } else {
                            0.0
                        }
                    };
                    // The sensor's own high-frequency content (the second difference:
                    // its noise and the vibration above the track's band) steps with
                    // its gain and hardly moves with the track: where it stepped on a
                    // channel, that channel; else the band energies.
                    match steps {
                        Some([a, b]) if a.abs().max(b.abs()) > HF_STEP => (b.abs() > a.abs()) as usize,
                        _ => (step(&self.ch[1]).abs() > step(&self.ch[0]).abs()) as usize,
                    }
                }
            };
            signs[i] |= Kind::Gain.bit();
        }
        let mut started = 0;
        let mut ended = 0;
        for i in 0..2 {
            let c = &mut self.ch[i];
            let s = signs[i];
            c.signs = s;
            if s != 0 {
                if c.kinds == 0 {
                    started |= 1 << i;
                }
                c.kinds |= s;
                c.clean = 0;
            } else if c.kinds != 0 {
                c.clean += 1;
                if c.clean >= CLEAR_BLOCKS {
                    c.kinds = 0;
                    ended |= 1 << i;
                }
            }
            // The channel's levels learn from its healthy blocks only, each once it has
            // been judged: the second-difference level from the previous block (spikes
            // and bursts are judged a block late), the energy level from this one.
            if c.kinds == 0 && c.last.nonfinite == 0 && c.last.n > 0 && settled {
                let per = c.last.d2_sum / (c.last.n.max(1) as f64);
                if c.levels == 0 {
                    c.d2_level = per;
                } else {
                    c.d2_level += LEVEL_WEIGHT * (per - c.d2_level);
                }
                c.levels = c.levels.saturating_add(1);
            }
            if c.kinds == 0 && c.block.nonfinite == 0 && settled && energy.is_some() {
                if c.energy_levels == 0 {
                    c.ln_energy = c.ln_energy_now;
                } else {
                    c.ln_energy += LEVEL_WEIGHT * (c.ln_energy_now - c.ln_energy);
                }
                c.energy_levels = c.energy_levels.saturating_add(1);
            }
            c.clipped_before = c.block.plateaus_max + c.block.plateaus_min >= CLIP_PLATEAUS;
            c.last = c.block;
            c.block = Block::default();
        }
        (started, ended)
    }

    /// How far each channel's second-difference energy per sample (ln) of the block
    /// being closed and the one before lies from its level: what a gain step moves and
    /// the track hardly does (`None` before the levels are known).
    pub fn hf_steps(&self) -> Option<[f64; 2]> {
        let hf = |c: &Channel| {
            let level = (c.levels >= 4 && c.d2_level > 0.0).then(|| libm::log(c.d2_level))?;
            Some(0.5 * (Self::ln_d2(&c.block)? + Self::ln_d2(&c.last)?) - level)
        };
        Some([hf(&self.ch[0])?, hf(&self.ch[1])?])
    }

    /// ln of a block's second-difference energy per sample (`None` for fewer than 8).
    fn ln_d2(b: &Block) -> Option<f64> {
        let n = b.n.saturating_sub(b.nonfinite + 2);
        (n >= 8 && b.d2_sum > 0.0).then(|| libm::log(b.d2_sum / n as f64))
    }

    /// Whether a move of ln(rms2/rms1) by `moved` is one channel's gain change as the
    /// second-difference energies tell it: one channel's stepped by what the move says
    /// (ln E = 2 ln rms: −2·moved on a1, +2·moved on a2, to 30 %), the other's stayed.
    pub fn hf_explains(&self, moved: f64) -> bool {
        let Some(h) = self.hf_steps() else { return false };
        let want = match Self::alone_in(h) {
            Some(0) => -0.5 * h[0],
            Some(_) => 0.5 * h[1],
            None => return false,
        };
        (moved - want).abs() < 0.3 * moved.abs()
    }

    /// The channel whose second-difference energy stepped from its level by more than
    /// HF_STEP while the other's stayed within HF_STILL of its own ([`Health::hf_steps`]).
    pub fn hf_alone(&self) -> Option<usize> {
        Self::alone_in(self.hf_steps()?)
    }

    /// [`Health::hf_alone`] of the steps `h`.
    fn alone_in([h1, h2]: [f64; 2]) -> Option<usize> {
        let (i, own, other) = if h1.abs() > h2.abs() { (0, h1, h2) } else { (1, h2, h1) };
        (own.abs() > HF_STEP && other.abs() < HF_STILL).then_some(i)
    }

    /// Whether a gain step is on its way into the gain check: a channel not faulty
    /// whose second-difference energy and band energy have stood stepped alone
    /// ([`Channel::suspect`]) in two blocks running, for at most [`SUSPECT_BLOCKS`]
    /// blocks. A damper failure moves the band's energies, hardly the sensor's noise; the
    /// windows meanwhile mix the gains before and after the step, and their rms2/rms1
    /// moves as a failure's does. (One block is not enough: without sensor noise, the
    /// track's own high frequencies make such a block now and then, never two.) A step
    /// the check never names holds again whenever the signs come back two blocks running:
    /// by design, as its windows mix the gains for a whole window length, longer than one
    /// hold.
    pub fn gain_suspected(&self) -> bool {
        self.ch.iter().any(|c| c.kinds == 0 && (2..=SUSPECT_BLOCKS + 1).contains(&c.suspect))
    }

    /// The faulty channels as the output `sensor_fault`: 0 none, 1 a1, 2 a2, 3 both.
    pub fn sensor_fault(&self) -> i32 {
        (self.ch[0].kinds != 0) as i32 | ((self.ch[1].kinds != 0) as i32) << 1
    }

    /// The kinds of channel `i`'s current fault.
    pub fn kinds(&self, i: usize) -> Vec<Kind> {
        Kind::ALL.iter().copied().filter(|k| self.ch[i].kinds & k.bit() != 0).collect()
    }

    /// How far channel `i`'s band-passed level has moved from its own healthy level
    /// (ln of energy; 0 without a level).
    pub fn level_change(&self, i: usize) -> f64 {
        let c = &self.ch[i];
        if c.levels >= 4 {
            c.ln_energy_now - c.ln_energy
        } else {
            0.0
        }
    }
}

impl Block {
    fn numbers(&self) -> [f64; BLOCK_F] {
        [self.max, self.min, self.d2_sum, self.d2_max, self.d2_max_return]
    }
    fn counters(&self) -> [u64; 9] {
        [
            self.n as u64,
            self.nonfinite as u64,
            self.longest_equal as u64,
            self.plateaus_max as u64,
            self.plateaus_min as u64,
            self.run_max as u64,
            self.run_min as u64,
            self.stuck as u64,
            self.loud as u64,
        ]
    }
    /// The block of [`Block::numbers`] and [`Block::counters`]; numbers of a state saved
    /// before the spike's return was kept (one fewer) count its largest second difference
    /// as a spike's, as that release did.
    fn from(f: &[f64], u: &[u64]) -> Block {
        let c = |i: usize| u[i].min(u32::MAX as u64) as u32;
        Block {
            max: f[0],
            min: f[1],
            d2_sum: f[2],
            d2_max: f[3],
            d2_max_return: f.get(4).copied().unwrap_or(f[3]),
            n: c(0),
            nonfinite: c(1),
            longest_equal: c(2),
            plateaus_max: c(3),
            plateaus_min: c(4),
            run_max: c(5),
            run_min: c(6),
            stuck: u[7] != 0,
            loud: c(8),
        }
    }
}

/// Blocks of band energy each channel keeps for the gain check's attribution.
pub const HISTORY: usize = 8;

/// Numbers of a block in [`Health::save`].
const BLOCK_F: usize = 5;
/// Numbers and counters per channel in [`Health::save`].
const CH_F: usize = 8 + 2 * BLOCK_F + HISTORY;
/// Numbers per channel of a state saved before the spike's return was kept.
const CH_F_BEFORE_RETURN: usize = 6 + 2 * (BLOCK_F - 1) + HISTORY;
const CH_U: usize = 30;

impl Health {
    /// Everything, for FMU-state serialisation: numbers, then counters.
    pub fn save(&self) -> (Vec<f64>, Vec<u64>) {
        let (mut f, mut u) = (Vec::with_capacity(2 * CH_F), Vec::with_capacity(2 * CH_U));
        for c in &self.ch {
            f.extend_from_slice(&c.prev);
            f.extend_from_slice(&c.block.numbers());
            f.extend_from_slice(&c.last.numbers());
            f.extend_from_slice(&[c.d2_level, c.ln_energy, c.ln_energy_now, c.ln_energy_prev]);
            f.extend_from_slice(&c.history);
            f.extend_from_slice(&c.dh);
            u.extend_from_slice(&[c.have as u64, c.equal as u64, c.equal_time as u64]);
            u.extend_from_slice(&c.block.counters());
            u.extend_from_slice(&c.last.counters());
            u.extend_from_slice(&[
                c.clipped_before as u64,
                c.levels as u64,
                c.energy_levels as u64,
                c.signs as u64,
                c.kinds as u64,
                c.clean as u64,
                c.at as u64,
                c.filled as u64,
                c.suspect as u64,
            ]);
        }
        (f, u)
    }

    /// Restores what [`Health::save`] gave (checked: sizes, finite numbers, flags). A
    /// state saved before the gain-step suspicion (one counter less per channel) loads
    /// with nothing suspected; one saved before the spike's return was kept (one number
    /// less per block) judges its open blocks' largest second differences as that
    /// release did.
    pub fn load(&mut self, f: &[f64], u: &[u64]) -> Result<(), String> {
        let cu = u.len() / 2;
        let cf = f.len() / 2;
        // Numbers per block: BLOCK_F, or one fewer in the older layout.
        let older = cf == CH_F_BEFORE_RETURN;
        let nb = BLOCK_F - older as usize;
        if !(cf == CH_F || older) || f.len() % 2 != 0 || u.len() % 2 != 0 || !(CH_U - 1..=CH_U).contains(&cu) {
            return Err(format!(
                "sensor health: {} + {} values, expected {} + {} (or {} + {} of an older state)",
                f.len(),
                u.len(),
                2 * CH_F,
                2 * CH_U,
                2 * CH_F_BEFORE_RETURN,
                2 * (CH_U - 1)
            ));
        }
        // The extremes of an empty block are unset: only the levels must be finite.
        if f.iter().any(|x| x.is_nan()) {
            return Err("sensor health: a number is NaN".into());
        }
        let mut ch = [Channel::default(); 2];
        for (i, c) in ch.iter_mut().enumerate() {
            let (f, u) = (&f[i * cf..(i + 1) * cf], &u[i * cu..(i + 1) * cu]);
            // The channel's numbers after its two blocks.
            let r = &f[2 + 2 * nb..];
            let small = |x: u64| x.min(u32::MAX as u64) as u32;
            if u[21] > 1
                || u[24] > 0x7f
                || u[25] > 0x7f
                || u[0] > 2
                || u[10] > 1
                || u[19] > 1
                || u[27] >= HISTORY as u64
                || u[28] > HISTORY as u64
            {
                return Err("sensor health: a flag is out of range".into());
            }
            *c = Channel {
                prev: [f[0], f[1]],
                have: small(u[0]),
                equal: small(u[1]),
                equal_time: small(u[2]),
                block: Block::from(&f[2..2 + nb], &u[3..12]),
                last: Block::from(&f[2 + nb..2 + 2 * nb], &u[12..21]),
                clipped_before: u[21] != 0,
                levels: small(u[22]),
                energy_levels: small(u[23]),
                signs: u[24] as u8,
                kinds: u[25] as u8,
                clean: small(u[26]),
                d2_level: r[0],
                ln_energy: r[1],
                ln_energy_now: r[2],
                ln_energy_prev: r[3],
                history: r[4..4 + HISTORY].try_into().map_err(|_| "sensor health: history")?,
                dh: if older { [0.0; 2] } else { [r[4 + HISTORY], r[5 + HISTORY]] },
                at: u[27] as u32,
                filled: u[28] as u32,
                suspect: u.get(CH_U - 1).copied().map_or(0, small),
            };
        }
        self.ch = ch;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::XorShift;

    /// Both channels' health with the sample count the test signals run on.
    struct Bench {
        h: Health,
        n: usize,
    }

    impl Bench {
        fn new() -> Self {
            Bench { h: Health::new(2048.0), n: 0 }
        }
        /// Pushes `blocks` blocks of 1024 samples of `x(n)`; the closes' events. The
        /// blocks' energies (Σx² of the finite samples) stand for the band's.
        fn run(&mut self, x: impl Fn(usize) -> [f64; 2], blocks: usize) -> Vec<(u8, u8)> {
            let mut out = vec![];
            for _ in 0..blocks {
                let mut e = [0.0; 2];
                for _ in 0..1024 {
                    let [a1, a2] = x(self.n);
                    self.h.push(a1, a2);
                    for (e, a) in e.iter_mut().zip([a1, a2]) {
                        *e += if a.is_finite() { a * a } else { 0.0 };
                    }
                    self.n += 1;
                }
                out.push(self.h.close_block(Some(e), None, true, false));
            }
            out
        }
    }

    fn noise(n: usize, seed: u64) -> f64 {
        let mut z = (n as u64 ^ seed).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        ((z >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    }

    fn sig(n: usize) -> [f64; 2] {
        [(n as f64 * 0.01).sin() + 0.05 * noise(n, 1), (n as f64 * 0.013).cos() + 0.05 * noise(n, 2)]
    }

    #[test]
    fn a_frozen_channel_is_stuck_and_recovers() {
        let mut b = Bench::new();
        b.run(sig, 4);
        assert_eq!(b.h.sensor_fault(), 0);
        let ev = b.run(|n| [0.3, sig(n)[1]], 2);
        assert_eq!(ev[0].0, 1, "a1 stuck from the first block");
        assert_eq!(b.h.sensor_fault(), 1);
        assert_eq!(b.h.kinds(0), vec![Kind::Stuck]);
        // Back to life: the step out of the frozen value is the only spike.
        let ev = b.run(sig, 2 + CLEAR_BLOCKS as usize);
        assert_eq!(b.h.kinds(1), vec![], "a2 was never faulty");
        assert!(ev.iter().any(|e| e.1 == 1), "a1 recovered: {ev:?}");
        assert_eq!(b.h.sensor_fault(), 0);
    }

    #[test]
    fn clipping_spikes_and_non_finite_samples_name_their_channel() {
        let mut b = Bench::new();
        b.run(sig, 4);
        b.run(|n| [sig(n)[0], sig(n)[1].clamp(-0.6, 0.6)], 3);
        assert_eq!(b.h.sensor_fault(), 2);
        assert!(b.h.kinds(1).contains(&Kind::Clipping));
        let mut b = Bench::new();
        b.run(sig, 4);
        b.run(|n| [if n % 700 == 0 { 40.0 } else { sig(n)[0] }, sig(n)[1]], 3);
        assert_eq!(b.h.sensor_fault(), 1);
        assert!(b.h.kinds(0).contains(&Kind::Spikes));
        let mut b = Bench::new();
        b.run(sig, 4);
        b.run(|n| [sig(n)[0], if n % 333 == 0 { f64::NAN } else { sig(n)[1] }], 1);
        assert_eq!(b.h.kinds(1), vec![Kind::NonFinite]);
        // A track event in both channels (a1 first, a2 later in the same block) is no spike.
        let mut b = Bench::new();
        b.run(sig, 4);
        let joint = |n: usize, at: usize| if n % 1024 == at { 40.0 } else { 0.0 };
        b.run(|n| [sig(n)[0] + joint(n, 100), sig(n)[1] + joint(n, 300)], 3);
        assert_eq!(b.h.sensor_fault(), 0);
    }

    /// A step of the signal (a damper's force that changed at once, which a simulation
    /// without sensor noise shows as it is) is no spike, on a clean signal and in noise;
    /// a single sample off the same signal is one, the signal's own step beside it or not.
    #[test]
    fn a_step_of_the_signal_is_no_spike_a_sample_off_it_is() {
        // At the step (sample 4396) a2 falls by 0.0073 a sample.
        let clean = |n: usize| [(n as f64 * 0.01).sin(), (n as f64 * 0.013).cos()];
        for (name, signal) in [("clean", &clean as &dyn Fn(usize) -> [f64; 2]), ("in noise", &sig)] {
            for (what, step, spike) in [
                ("a step", 0.5, 0.0),
                // The size of the signal's change over a sample: the first differences
                // into and out of it have opposite signs, as a spike's.
                ("a step against the slope", 0.01, 0.0),
                ("a spike", 0.0, 0.5),
                ("a step and a spike", 0.5, 0.5),
            ] {
                let mut b = Bench::new();
                b.run(signal, 4);
                let at = b.n + 300;
                b.run(
                    |n| {
                        let [a1, a2] = signal(n);
                        let off = if n >= at { step } else { 0.0 } + if n == at + 2000 { spike } else { 0.0 };
                        [a1, a2 + off]
                    },
                    6,
                );
                let want = if spike > 0.0 { vec![Kind::Spikes] } else { vec![] };
                assert_eq!(b.h.kinds(1), want, "{what} on a2, {name}");
                assert_eq!(b.h.kinds(0), vec![], "{what} on a2, {name}: a1");
            }
        }
    }

    /// The common-sample path of `push` leaves the state the general one does, sample
    /// for sample: noise with repeats, plateaus at the extremes (clipping), held runs,
    /// non-finite samples and block ends.
    #[test]
    fn the_fast_path_is_the_general_one() {
        let mut rng = XorShift::new(0x853c_49e6_748f_ea9b);
        let (mut a, mut b) = (Channel::default(), Channel::default());
        let mut x = 0.0;
        let mut fast = 0;
        for k in 0..400_000 {
            x = match rng.bits() % 16 {
                0 => x,
                1 => 1.5,
                2 => -1.5,
                3 if k % 1000 < 20 => f64::NAN,
                _ => (rng.uniform() * 3.0 - 1.5).clamp(-1.5, 1.5),
            };
            let was = a;
            a.push(x);
            b.push_general(x);
            fast += (was.have >= 2
                && was.block.n > was.block.nonfinite
                && x < was.block.max
                && x > was.block.min
                && x != was.prev[0]) as u32;
            assert!(
                a == b || (a.prev[0].is_nan() && format!("{a:?}") == format!("{b:?}")),
                "sample {k}: {a:?} vs {b:?}"
            );
            if k % 2048 == 2047 {
                a.block = Block::default();
                b.block = Block::default();
            }
            if k % 500 == 0 {
                a.levels += 1;
                a.d2_level = 0.01;
                b.levels = a.levels;
                b.d2_level = a.d2_level;
            }
        }
        assert!(fast > 200_000, "{fast} samples took the common path");
    }

    /// A channel's gain step moves its sensor noise (its second difference) alone: held
    /// from the block after the step's, for SUSPECT_BLOCKS at most; the same step on both
    /// channels (the track's roughness) and one below HF_STEP are not held. (The
    /// signal: a slow vibration in noise of about its size, as an accelerometer reads.)
    #[test]
    fn a_gain_step_of_one_channel_is_suspected_at_once_and_for_a_while() {
        let sig =
            |n: usize| [0.3 * (n as f64 * 0.01).sin() + noise(n, 1), 0.3 * (n as f64 * 0.013).cos() + noise(n, 2)];
        let held = |g: [f64; 2]| {
            let mut b = Bench::new();
            b.run(sig, 8);
            assert!(!b.h.gain_suspected(), "steady: nothing held");
            let mut held = vec![];
            for _ in 0..12 {
                b.run(|n| [g[0] * sig(n)[0], g[1] * sig(n)[1]], 1);
                held.push(b.h.gain_suspected());
            }
            held
        };
        let blocks = SUSPECT_BLOCKS as usize;
        for g in [[1.0, 2.0], [0.5, 1.0]] {
            let h = held(g);
            assert!(
                !h[0] && h[1..=blocks].iter().all(|&x| x),
                "gains {g:?}: held from the block after the step's: {h:?}"
            );
            assert!(!h[blocks + 1..].iter().any(|&x| x), "gains {g:?}: held no longer than {blocks} blocks: {h:?}");
        }
        assert_eq!(held([2.0, 2.0]), vec![false; 12], "both channels stepped: the track");
        // a2's second difference stepped as by a gain of 2, its band energy did not (the
        // track's high frequencies): not held.
        let mut b = Bench::new();
        b.run(sig, 8);
        let mut e = [0.0; 2];
        for _ in 0..1024 {
            let [a1, a2] = sig(b.n);
            b.h.push(a1, 2.0 * a2);
            e = [e[0] + a1 * a1, e[1] + a2 * a2];
            b.n += 1;
        }
        assert_eq!(b.h.hf_alone(), Some(1));
        b.h.close_block(Some(e), None, true, false);
        assert_eq!(b.h.ch[1].suspect, 0, "the band energy stayed: no gain step");
        assert_eq!(held([1.0, 1.15]), vec![false; 12], "a step of 15 %: ln E moves 0.28 < HF_STEP");
    }

    #[test]
    fn the_state_round_trips() {
        let mut b = Bench::new();
        b.run(|n| [noise(n, 5), noise(n, 6)], 3);
        let (f, u) = b.h.save();
        let mut g = Health::new(2048.0);
        g.load(&f, &u).unwrap();
        assert_eq!(g, b.h);
        assert!(g.load(&f[1..], &u).is_err());
        assert!(g.load(&f, &u[1..]).is_err());
        // A state of the layout before the gain-step suspicion: one counter less per
        // channel, nothing suspected.
        b.run(|n| [noise(n, 5), noise(n, 6)], 5);
        b.run(|n| [noise(n, 5), 2.0 * noise(n, 6)], 1);
        assert_eq!(b.h.ch[1].suspect, 1, "a2's noise stepped alone");
        let (f, u) = b.h.save();
        let old: Vec<u64> = u.chunks(CH_U).flat_map(|c| c[..CH_U - 1].to_vec()).collect();
        g.load(&f, &old).unwrap();
        b.h.ch[1].suspect = 0;
        assert_eq!(g, b.h);
        // And before the spike's return was kept (a number less per block, and no
        // second differences of the last samples): the blocks' largest second
        // differences count as spikes' (the return as large as d²).
        let (f, u) = b.h.save();
        let drop: Vec<usize> = (0..2)
            .flat_map(|c| [c * CH_F + 2 + 4, c * CH_F + 2 + BLOCK_F + 4, (c + 1) * CH_F - 2, (c + 1) * CH_F - 1])
            .collect();
        let older: Vec<f64> = f.iter().enumerate().filter(|(i, _)| !drop.contains(i)).map(|(_, x)| *x).collect();
        g.load(&older, &u).unwrap();
        for c in &mut b.h.ch {
            c.dh = [0.0; 2];
            c.block.d2_max_return = c.block.d2_max;
            c.last.d2_max_return = c.last.d2_max;
        }
        assert_eq!(g, b.h);
        assert!(g.load(&older[1..], &u).is_err());
    }
}
