//! BogieTrack in process (the same model code as the FMU), with the nuisances of a
//! record in service ([`crate::nuisance`]): the speed profile it runs, rail joints,
//! sensor noise and wheel lines, sensor gains and faults, and the speed the detector is
//! told. What the study, calibration and `bogie record` simulate.

use crate::nuisance::{
    add_noise_and_lines, apply_faults, apply_gains, joint_dip, record_key, told_speed, SpeedProfile, Wheel,
};
use crate::run_spec::RunSpec;
use crate::setup::Setup;
use anyhow::{anyhow, Result};
use bogie_core::{BogieTrack, Inputs};

/// A simulated record as the detector sees it: the two channels (m/s²) and the speed
/// it is told (m/s), per sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Signals {
    pub a1: Vec<f64>,
    pub a2: Vec<f64>,
    pub v: Vec<f64>,
}

/// Simulates the bogie of `setup` (BogieTrack alone, or its element in an SSP system) as
/// `spec` describes it and returns what the detector sees, sampled at `spec.fs` (the wheel lines at the detector's
/// `wheel_diameter`).
pub fn simulate(setup: &Setup, spec: &RunSpec) -> Result<Signals> {
    let n = (spec.duration * spec.fs).round() as usize;
    let h = 1.0 / spec.fs;
    let profile = SpeedProfile::new(spec.speed_kmh, spec.accel);
    // The speed of each step and the distance run at each sample (constant: none).
    let steps = (!profile.is_constant()).then(|| profile.steps(n, h));
    let speed = |i: usize| steps.as_ref().map_or(profile.v0, |(v, _)| v[i]);
    let (mut a1, mut a2) = match &setup.system {
        Some(sys) => {
            if spec.accel != 0.0 || spec.joints || spec.ramp > 0.0 {
                anyhow::bail!(
                    "{}: records with a speed profile, rail joints or a wearing damper are made with BogieTrack alone, not in an SSP system (bogie simulate --ssp takes a wearing damper)",
                    sys.ssp.display()
                );
            }
            let (speed_kmh, d1, d2, onset, seed) = (spec.speed_kmh, spec.d1, spec.d2, spec.onset, spec.seed);
            let run = crate::system_run::SystemRecord { speed_kmh, d1, d2, onset, seed };
            crate::system_run::bogie_of_system(sys, &run, n, h)?
        }
        None => run_bogie(setup, spec, n, h, &speed, false)?,
    };
    if spec.joints && setup.system.is_none() {
        // The model is linear: the response to track + joints is the response to the
        // track (the run of before, its cubic Hermite hold included) plus that to the
        // joints alone (external inputs, held over each step).
        let (j1, j2) = run_bogie(setup, spec, n, h, &speed, true)?;
        a1.iter_mut().zip(j1).for_each(|(a, j)| *a += j);
        a2.iter_mut().zip(j2).for_each(|(a, j)| *a += j);
    }
    let key = record_key(spec.speed_kmh, spec.seed, spec.d1, spec.d2);
    if spec.nuisance {
        let diameter = setup.detector_config()?.wheel_diameter;
        let wheel = match &steps {
            None => Wheel::Constant { v: profile.v0, diameter },
            Some((_, x)) => Wheel::Distance { x, diameter },
        };
        add_noise_and_lines(&mut a1, &mut a2, key, spec.noise, h, wheel);
    }
    apply_gains(&mut a1, &mut a2, spec.gain);
    apply_faults(&mut a1, &mut a2, &spec.faults, spec.fs, key);
    let v = (0..n).map(|i| told_speed(profile.at(i as f64 * h), spec.speed_error)).collect();
    Ok(Signals { a1, a2, v })
}

/// BogieTrack over `n` steps of `h` s at the speeds `speed(step)`, the failure degrees
/// of `spec` from its onset: the bogie-frame accelerations at each sample. `joints`:
/// on the rail joints alone (external track inputs) instead of the synthesised track.
fn run_bogie(
    setup: &Setup,
    spec: &RunSpec,
    n: usize,
    h: f64,
    speed: &dyn Fn(usize) -> f64,
    joints: bool,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let mut p = setup.bogie_params();
    let mut inp = Inputs { V: speed(0), ..setup.bogie_inputs() };
    let failed_from_start = spec.onset <= 0.0 && spec.ramp <= 0.0;
    (p.damper1_failure, p.damper2_failure) = if failed_from_start { (spec.d1, spec.d2) } else { (0.0, 0.0) };
    p.track_seed = spec.seed;
    p.track_external = joints;
    // The distance run (as the model counts it), for the joints under each axle.
    let (x0, a_b, mut x) = (p.track_x0, p.a_b, 0.0);
    let dips = |x: f64, inp: &mut Inputs| {
        inp.eta1_ext = joint_dip(x0 + x + 2.0 * a_b);
        inp.eta2_ext = joint_dip(x0 + x);
    };
    if joints {
        dips(x, &mut inp);
    }
    let mut m = BogieTrack::new(&p, &inp).map_err(|e| anyhow!("BogieTrack: {e}"))?;
    let onset_step = if failed_from_start { usize::MAX } else { (spec.onset * spec.fs).round() as usize };
    // A wearing damper: its degree changed every RAMP_STEP s (as the master does) until
    // the ramp's end.
    let every = ((crate::system_run::RAMP_STEP * spec.fs).round() as usize).max(1);
    let ramp_end = onset_step.saturating_add((spec.ramp * spec.fs).round() as usize);
    let (mut a1, mut a2) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for i in 0..n {
        let change = if spec.ramp > 0.0 {
            i >= onset_step && i <= ramp_end.saturating_add(every) && (i - onset_step) % every == 0
        } else {
            i == onset_step
        };
        if change {
            (p.damper1_failure, p.damper2_failure) = spec.degrees_at(i as f64 / spec.fs);
            m.tune(&p).map_err(|e| anyhow!("BogieTrack: {e}"))?;
        }
        inp.V = speed(i);
        if joints {
            dips(x, &mut inp);
        }
        let a = m.measured(&inp);
        a1.push(a.a_b1);
        a2.push(a.a_b2);
        m.step(&inp, h).map_err(|e| anyhow!("BogieTrack step: {e}"))?;
        x += inp.V * h;
    }
    Ok((a1, a2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nuisance::SensorFault;

    /// FNV-1a over the bits of a signal.
    fn fingerprint(x: &[f64]) -> u64 {
        x.iter()
            .flat_map(|v| v.to_bits().to_le_bytes())
            .fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
    }

    /// The default nuisances give the records of before bit for bit: the fingerprints
    /// of `bogie record` before the nuisance axes existed (a failure from the start,
    /// one from an onset, a clean record).
    #[test]
    fn the_defaults_reproduce_the_records_of_before() {
        let setup = Setup::default();
        let cases = [
            (
                RunSpec { speed_kmh: 137.0, seed: 3, d1: 0.5, duration: 2.0, ..RunSpec::default() },
                [0x47ce_e4f6_ae9f_fc07, 0xcc37_3d3c_989c_003f, 0x3746_b4ce_1d37_e325],
            ),
            (
                RunSpec { speed_kmh: 100.0, seed: 2, d2: 0.7, onset: 1.0, duration: 2.0, ..RunSpec::default() },
                [0x7012_bb91_9ec0_ed4b, 0xab24_3b96_261f_455d, 0x1c7e_ba27_1587_e325],
            ),
            (
                RunSpec { speed_kmh: 120.0, seed: 201, duration: 3.0, nuisance: false, ..RunSpec::default() },
                [0x92c7_9d87_0f1a_3bd7, 0xf523_c16b_b4be_4df6, 0x1ccf_8c0d_b6af_b325],
            ),
        ];
        for (spec, want) in cases {
            let s = simulate(&setup, &spec).unwrap();
            assert_eq!([fingerprint(&s.a1), fingerprint(&s.a2), fingerprint(&s.v)], want, "{spec:?}");
        }
    }

    /// A gain scales its channel (noise and lines included), a speed error changes only
    /// the speed the detector is told, a fault only its channel from its start.
    #[test]
    fn gains_speed_errors_and_faults_act_where_they_should() {
        let setup = Setup::default();
        let base = RunSpec { speed_kmh: 110.0, duration: 3.0, ..RunSpec::default() };
        let s0 = simulate(&setup, &base).unwrap();
        let g = simulate(&setup, &RunSpec { gain: [1.0, 0.9], ..base.clone() }).unwrap();
        assert_eq!(g.a1, s0.a1);
        assert!(g.a2.iter().zip(&s0.a2).all(|(x, y)| *x == 0.9 * y));
        let e = simulate(&setup, &RunSpec { speed_error: -0.05, ..base.clone() }).unwrap();
        assert_eq!((&e.a1, &e.a2), (&s0.a1, &s0.a2));
        assert!(e.v.iter().all(|v| (v - 0.95 * 110.0 / 3.6).abs() < 1e-12));
        let f = RunSpec { faults: vec![SensorFault::parse("stuck:1@1..2").unwrap()], ..base.clone() };
        let f = simulate(&setup, &f).unwrap();
        assert_eq!(f.a2, s0.a2);
        assert_eq!((&f.a1[..2048], &f.a1[4096..]), (&s0.a1[..2048], &s0.a1[4096..]));
        assert!(f.a1[2048..4096].iter().all(|x| *x == s0.a1[2047]));
    }

    /// At 25 m/s the joints are one second apart: what they add to the clean record is
    /// periodic in 1 s on both channels once the start has died away.
    #[test]
    fn jointed_track_adds_the_response_to_a_dip_every_25_m() {
        let setup = Setup::default();
        let spec = RunSpec { speed_kmh: 90.0, duration: 6.0, nuisance: false, ..RunSpec::default() };
        let plain = simulate(&setup, &spec).unwrap();
        let jointed = simulate(&setup, &RunSpec { joints: true, ..spec }).unwrap();
        let d1: Vec<f64> = jointed.a1.iter().zip(&plain.a1).map(|(a, b)| a - b).collect();
        let d2: Vec<f64> = jointed.a2.iter().zip(&plain.a2).map(|(a, b)| a - b).collect();
        let peak = d1.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(peak > 0.5, "the joints add {peak} m/s² at most");
        let period = 2048;
        let off = (4 * period..5 * period).map(|i| (d1[i] - d1[i + period]).abs()).fold(0.0, f64::max);
        assert!(off < 1e-3 * peak, "not periodic in 25 m: {off} of {peak}");
        assert_eq!(jointed.v, plain.v);
        let off2 = (4 * period..5 * period).map(|i| (d2[i] - d2[i + period]).abs()).fold(0.0, f64::max);
        let peak2 = d2.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(peak2 > 0.5 && off2 < 1e-3 * peak2, "a2: {off2} of {peak2}");
    }
}
