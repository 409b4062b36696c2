//! Physics facts of docs/model.md, "Facts a correct model shows", and an independent integration of the equations.

use bogie_core::discrete::modulus;
use bogie_core::dynamics::{Bogie, Input};
use bogie_core::variables::{vr, MODEL};
use bogie_core::BogieTrack;
use bogie_core::{Inputs, Params};
use model_description::Store;
use nalgebra::Complex;

/// e^{iθ} with libm (the platform's sin/cos differ by an ulp between C libraries).
fn cis(theta: f64) -> Complex<f64> {
    Complex::new(libm::cos(theta), libm::sin(theta))
}

fn eigen(b: &Bogie) -> Vec<Complex<f64>> {
    let (a, _) = b.state_space();
    let mut ev: Vec<Complex<f64>> = a.complex_eigenvalues().iter().copied().filter(|l| l.im >= 0.0).collect();
    ev.sort_by(|x, y| modulus(*x).total_cmp(&modulus(*y)));
    ev
}

#[test]
fn eigenfrequencies_match_spec() {
    let ev = eigen(&Bogie::NOMINAL);
    assert_eq!(ev.len(), 6, "six oscillatory modes: {ev:?}");
    let f: Vec<f64> = ev.iter().map(|l| modulus(*l) / (2.0 * std::f64::consts::PI)).collect();
    let zeta: Vec<f64> = ev.iter().map(|l| -l.re / modulus(*l)).collect();
    println!("f = {f:?} Hz, zeta = {zeta:?}");
    let expected = [(5.08, 0.23), (6.52, 0.30), (46.8, 0.14), (46.8, 0.14), (711.0, 0.07), (711.0, 0.07)];
    for (k, (fe, ze)) in expected.iter().enumerate() {
        assert!((f[k] - fe).abs() / fe < 0.01, "mode {k}: {} Hz, expected {fe} Hz", f[k]);
        assert!((zeta[k] - ze).abs() < 0.015, "mode {k}: zeta {}, expected {ze}", zeta[k]);
    }
    let max = ev.iter().map(|l| modulus(*l)).fold(0.0, f64::max);
    assert!((max - 4.47e3).abs() / 4.47e3 < 0.01, "largest |eigenvalue| {max}");
}

#[test]
fn failed_damper_lowers_damping_of_bounce_and_pitch() {
    let healthy = eigen(&Bogie::NOMINAL);
    let failed = eigen(&Bogie { d1: 0.9, ..Bogie::NOMINAL });
    for k in 0..2 {
        let z = |l: &Complex<f64>| -l.re / modulus(*l);
        assert!(z(&failed[k]) < z(&healthy[k]) - 0.05, "mode {k}");
    }
}

#[test]
fn static_equilibrium_matches_spec_and_hand_formula() {
    let b = Bogie::NOMINAL;
    let fs = 167e3;
    let q = b.equilibrium(&Input::new(0.0, 0.0, fs));
    // Springs in series carry F_s/4 per wheel.
    let z_r = fs / (4.0 * b.k_r);
    let z_w = z_r + fs / (4.0 * b.k_h);
    let z_b = z_w + fs / (4.0 * b.k_b);
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * y.abs().max(1e-12);
    assert!(close(q[0], z_b) && close(q[2], z_w) && close(q[3], z_w) && close(q[4], z_r) && close(q[5], z_r), "{q:?}");
    assert!(q[1].abs() < 1e-15);
    assert!((q[0] - 68.4e-3).abs() < 0.05e-3, "z_b = {}", q[0]);
    assert!((q[2] - 0.624e-3).abs() < 0.0005e-3, "z_w = {}", q[2]);
    assert!((q[4] - 0.596e-3).abs() < 0.0005e-3, "z_r = {}", q[4]);
    assert!(q.rows(6, 6).iter().all(|v| *v == 0.0));
    // Equilibrium: no acceleration.
    let (a, bb) = b.state_space();
    let qd = a * q + bb * Input::new(0.0, 0.0, fs);
    assert!(qd.amax() < 1e-9, "{qd:?}");
}

fn store_with(set: &[(u32, f64)]) -> Store {
    let mut s = Store::from_start(&MODEL);
    for &(v, x) in set {
        s.set_real(v, x);
    }
    s
}

fn run(store: &Store, h: f64, steps: usize, mut each: impl FnMut(usize, &Store)) {
    let mut m = BogieTrack::new(&Params::from_store(store), &Inputs::from_store(store)).expect("valid parameters");
    let mut st = store.clone();
    m.outputs(&Inputs::from_store(&st)).write(&mut st);
    each(0, &st);
    for k in 0..steps {
        m.step(&Inputs::from_store(&st), h).unwrap();
        m.outputs(&Inputs::from_store(&st)).write(&mut st);
        each(k + 1, &st);
    }
}

#[test]
fn no_track_input_means_no_motion() {
    // Flat track (eta_adm = 0): nothing moves, bit for bit.
    let store = store_with(&[(vr::TRACK_ETA_ADM, 0.0)]);
    let mut first = None;
    run(&store, 1e-3, 2000, |_, st| {
        assert_eq!(st.real(vr::A_B1), 0.0);
        assert_eq!(st.real(vr::A_B2), 0.0);
        let z = st.real(vr::Z_B);
        assert!((z - *first.get_or_insert(z)).abs() < 1e-15);
    });
}

#[test]
fn zero_accelerations_until_the_track_starts() {
    // Axle 1 is 7.5 m before the start of the track: flat until t = 7.5 m / V.
    let v = 137.0 / 3.6;
    let store = store_with(&[(vr::TRACK_X0, -10.0)]);
    let h = 1.0 / 2048.0;
    let t_start = 7.5 / v;
    let mut moved_after = false;
    run(&store, h, 2048, |k, st| {
        let t = k as f64 * h;
        if t <= t_start {
            assert_eq!(st.real(vr::A_B1), 0.0, "t = {t}");
            assert_eq!(st.real(vr::A_B2), 0.0, "t = {t}");
        } else if st.real(vr::A_B1).abs() > 1e-6 {
            moved_after = true;
        }
    });
    assert!(moved_after);
}

/// The equations in force form (paper eq. 7–13 with F_s on the right; docs/model.md, "Equations of motion"),
/// written without the matrices of `dynamics`.
fn rhs(b: &Bogie, q: &[f64; 12], eta1: f64, eta2: f64, fs: f64) -> [f64; 12] {
    let [zb, th, zw1, zw2, zr1, zr2, vz, vth, vw1, vw2, vr1, vr2] = *q;
    let a = b.a_b;
    let fb1 = -2.0 * b.c_b1() * (vz + a * vth - vw1) - 2.0 * b.k_b * (zb + a * th - zw1);
    let fb2 = -2.0 * b.c_b2() * (vz - a * vth - vw2) - 2.0 * b.k_b * (zb - a * th - zw2);
    let q1 = -b.k_h * (zw1 - zr1 - eta1);
    let q2 = -b.k_h * (zw2 - zr2 - eta2);
    let fr1 = -2.0 * b.c_r * vr1 - 2.0 * b.k_r * zr1;
    let fr2 = -2.0 * b.c_r * vr2 - 2.0 * b.k_r * zr2;
    [
        vz,
        vth,
        vw1,
        vw2,
        vr1,
        vr2,
        (fb1 + fb2 + fs) / b.m_b,
        a * (fb1 - fb2) / b.j_b,
        (2.0 * q1 - fb1) / b.m_w,
        (2.0 * q2 - fb2) / b.m_w,
        (fr1 - 2.0 * q1) / b.m_r,
        (fr2 - 2.0 * q2) / b.m_r,
    ]
}

/// One classical RK4 step of the force equations from time τ to τ + h (relative to
/// whatever `u` measures from), with the input u(τ) = [η_1, η_2, F_s].
fn rk4(b: &Bogie, q: &mut [f64; 12], tau: f64, h: f64, u: &impl Fn(f64) -> [f64; 3]) {
    let add = |q: &[f64; 12], k: &[f64; 12], c: f64| -> [f64; 12] { std::array::from_fn(|i| q[i] + c * k[i]) };
    let f = |q: &[f64; 12], t: f64| {
        let u = u(t);
        rhs(b, q, u[0], u[1], u[2])
    };
    let k1 = f(q, tau);
    let k2 = f(&add(q, &k1, h / 2.0), tau + h / 2.0);
    let k3 = f(&add(q, &k2, h / 2.0), tau + h / 2.0);
    let k4 = f(&add(q, &k3, h), tau + h);
    for i in 0..12 {
        q[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

/// The cubic Hermite between (u0, u̇0) at 0 and (u1, u̇1) at h, at τ.
fn hermite_in_time(tau: f64, h: f64, u0: f64, du0: f64, u1: f64, du1: f64) -> f64 {
    let s = tau / h;
    let (s2, s3) = (s * s, s * s * s);
    (1.0 - 3.0 * s2 + 2.0 * s3) * u0 + (s - 2.0 * s2 + s3) * h * du0 + (3.0 * s2 - 2.0 * s3) * u1 + (s3 - s2) * h * du1
}

/// The FMU's exact discretisation against fine-step RK4 on the force equations (256
/// RK4 steps per FMU sub-step), with the same input treatment: within each sub-step of
/// ≤ 1/2048 s the cubic Hermite in time between η and V dη/dx at its ends. `speed(k)`
/// and `failure(k)` give V and d_1 for communication step k (set, as a master would,
/// before the step): a changing V re-bases ξ on every step, a changing d_1 rebuilds the
/// discretisation through the true state. Returns the error relative to the motion.
fn against_rk4(h: f64, duration: f64, speed: impl Fn(usize) -> f64, failure: impl Fn(usize) -> f64) -> f64 {
    // Start 3 s into the track so that the irregularity is fully faded in.
    let x0 = 3.0 * 137.0 / 3.6;
    let mut store = store_with(&[(vr::DAMPER1_FAILURE, failure(0)), (vr::TRACK_X0, x0), (vr::V, speed(0))]);
    let mut m = BogieTrack::new(&Params::from_store(&store), &Inputs::from_store(&store)).unwrap();
    let track = m.track().unwrap().clone();
    let mut reader = bogie_core::track::TrackReader::new(track);
    let mut q: [f64; 12] = m.state().as_slice().try_into().unwrap();
    let q_eq = q;
    let steps = (duration / h).ceil() as usize;
    let (mut max_err, mut max_dev) = (0.0f64, 0.0f64);
    let mut s = 0.0;
    for k in 0..steps {
        let (v, d1) = (speed(k), failure(k));
        store.set_real(vr::V, v);
        if d1 != m.bogie().d1 {
            let before = m.state();
            store.set_real(vr::DAMPER1_FAILURE, d1);
            m.tune(&Params::from_store(&store)).unwrap();
            // The true state is continuous through the rebuilt system.
            let jump = (m.state() - before).amax();
            assert!(jump <= 1e-14 * before.amax(), "state jumps by {jump:e} when d1 changes");
        }
        let bogie = *m.bogie();
        let n = (h / bogie_core::H_MAX * (1.0 - 1e-12)).ceil() as usize;
        let hs = h / n as f64;
        let s_start = s;
        for i in 1..=n {
            let sa = s_start + v * h * ((i - 1) as f64 / n as f64);
            let sb = s_start + v * h * (i as f64 / n as f64);
            let ends = |s: f64, r: &mut bogie_core::track::TrackReader| {
                let (e1, d1) = r.eta_and_slope(x0 + s + 2.0 * bogie.a_b);
                let (e2, d2) = r.eta_and_slope(x0 + s);
                [e1, e2, v * d1, v * d2]
            };
            let (w0, w1) = (ends(sa, &mut reader), ends(sb, &mut reader));
            let u = |tau: f64| -> [f64; 3] {
                [
                    hermite_in_time(tau, hs, w0[0], w0[2], w1[0], w1[2]),
                    hermite_in_time(tau, hs, w0[1], w0[3], w1[1], w1[3]),
                    167e3,
                ]
            };
            let micro = 256;
            for j in 0..micro {
                rk4(&bogie, &mut q, hs * j as f64 / micro as f64, hs / micro as f64, &u);
            }
            s = sb;
        }
        m.step(&Inputs::from_store(&store), h).unwrap();
        for i in 0..12 {
            max_err = max_err.max((m.state()[i] - q[i]).abs());
            max_dev = max_dev.max((q[i] - q_eq[i]).abs());
        }
    }
    assert!(max_dev > 1e-4, "the track must excite the model");
    max_err / max_dev
}

/// On a failed damper, so that the asymmetric terms count too; steps of 1/2048 s (one
/// sub-step each), longer ones split into sub-steps, and one not a multiple of 1/2048 s.
#[test]
fn exact_discretisation_matches_independent_rk4() {
    for h in [1.0 / 2048.0, 1e-3, 0.1, 0.0123] {
        let rel = against_rk4(h, 0.5, |_| 137.0 / 3.6, |_| 0.6);
        println!("h = {h}: max |q_fmu - q_rk4| / max |q - q_eq| = {rel:.2e}");
        assert!(rel < 1e-9, "h = {h}: relative error {rel:e}");
    }
}

/// V changing on every step (the hold slopes V η' change, so ξ is re-based through z
/// every time), and a damper failing and recovering mid-run (the system and its
/// discretisation rebuilt, the state carried over through z).
#[test]
fn changing_speed_and_damper_failure_match_independent_rk4() {
    for h in [1.0 / 2048.0, 0.0123] {
        let speed = |k: usize| 137.0 / 3.6 * (1.0 + 0.2 * libm::sin(0.7 * k as f64));
        let failure = |k: usize| if (k / 64) % 3 == 1 { 0.9 } else { 0.2 };
        let rel = against_rk4(
            h,
            0.5,
            speed,
            if h < 1e-3 { &failure as &dyn Fn(usize) -> f64 } else { &|k: usize| if k >= 20 { 0.9 } else { 0.2 } },
        );
        println!("h = {h}: relative error {rel:.2e}");
        assert!(rel < 1e-9, "h = {h}: relative error {rel:e}");
    }
}

/// The steady response to a sinusoidal track at 12 Hz (η_1 = A sin ωt, η_2 the same
/// 2 a_b / V later), from the exact harmonic solution Q = (iω − A)⁻¹ B U, against the
/// discretisation stepping at 2048 Hz with the cubic Hermite hold (the library's ξ
/// form, as the FMU steps): ≤ 1e-7 relative in a_b1, a_b2. The same exact transition
/// with a first-order hold (Hermite with the chord as slopes: linear interpolation)
/// is ~1e-4 off, so this would fail with it.
#[test]
fn sinusoidal_input_hermite_hold_is_exact_where_foh_is_not() {
    use bogie_core::discrete::{Basis, Discrete};
    use nalgebra::{SMatrix, SVector};
    let bogie = Bogie { d1: 0.3, ..Bogie::NOMINAL };
    let (a, b) = bogie.state_space();
    let basis = Basis::new(&a);
    assert!(basis.modal);
    let h = 1.0 / 2048.0;
    let d = Discrete::new(&a, &b, &basis, h);
    let (phi, g0, g1) = Discrete::matrices(&a, &b, h);
    let (amp, omega, tau) = (2e-3, 2.0 * std::f64::consts::PI * 12.0, 2.0 * bogie.a_b / (137.0 / 3.6));
    // u_i(t) = Im(U_i e^{iωt}).
    let uc = [Complex::new(amp, 0.0), Complex::new(amp, 0.0) * cis(-omega * tau)];
    let mut m = SMatrix::<Complex<f64>, 12, 12>::from_fn(|i, j| Complex::new(-a[(i, j)], 0.0));
    for i in 0..12 {
        m[(i, i)] += Complex::new(0.0, omega);
    }
    let bu = SVector::<Complex<f64>, 12>::from_fn(|i, _| {
        Complex::new(b[(i, 0)], 0.0) * uc[0] + Complex::new(b[(i, 1)], 0.0) * uc[1]
    });
    let qc = m.lu().solve(&bu).unwrap();
    let e = |t: f64| cis(omega * t);
    let q_exact = |t: f64| SVector::<f64, 12>::from_fn(|i, _| (qc[i] * e(t)).im);
    let w_at = |t: f64| {
        [
            (uc[0] * e(t)).im,
            (uc[1] * e(t)).im,
            (uc[0] * Complex::new(0.0, omega) * e(t)).im,
            (uc[1] * Complex::new(0.0, omega) * e(t)).im,
        ]
    };
    // a_b1 = z̈_b + a_b θ̈_b from q̇ = A q + B u (the harmonic a_b1 is −ω² (Q_0 + a_b Q_1)).
    let accel = |q: &SVector<f64, 12>, w: &[f64; 4]| {
        let qd = a * q + b * SVector::<f64, 3>::new(w[0], w[1], 0.0);
        [qd[6] + bogie.a_b * qd[7], qd[6] - bogie.a_b * qd[7]]
    };
    let a_exact = |t: f64| {
        let c = (qc[0] + qc[1] * Complex::new(bogie.a_b, 0.0)) * e(t) * Complex::new(-omega * omega, 0.0);
        let c2 = (qc[0] - qc[1] * Complex::new(bogie.a_b, 0.0)) * e(t) * Complex::new(-omega * omega, 0.0);
        [c.im, c2.im]
    };
    // The two ways to a_b1 agree (checks the harmonic solution itself).
    let t = 0.0123;
    let (x, y) = (accel(&q_exact(t), &w_at(t)), a_exact(t));
    assert!((x[0] - y[0]).abs() < 1e-9 * y[0].abs().max(1e-3), "{x:?} vs {y:?}");
    let steps = 4096;
    let mut xi = d.from_true(&basis.to_modal(&q_exact(0.0)), &w_at(0.0));
    let mut q_foh = q_exact(0.0);
    let (mut err, mut err_foh, mut scale) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..steps {
        let (t0, t1) = (k as f64 * h, (k + 1) as f64 * h);
        let (w0, w1) = (w_at(t0), w_at(t1));
        d.step_in_place(&mut xi, &w0);
        let q = basis.from_modal(&d.to_true(&xi, &w1));
        let chord = [(w1[0] - w0[0]) / h, (w1[1] - w0[1]) / h];
        let (f0, f1) = ([w0[0], w0[1], chord[0], chord[1]], [w1[0], w1[1], chord[0], chord[1]]);
        q_foh = phi * q_foh + g0 * SVector::<f64, 4>::from(f0) + g1 * SVector::<f64, 4>::from(f1);
        let (ae, ah, af) = (a_exact(t1), accel(&q, &w1), accel(&q_foh, &w1));
        for i in 0..2 {
            scale = scale.max(ae[i].abs());
            err = err.max((ah[i] - ae[i]).abs());
            err_foh = err_foh.max((af[i] - ae[i]).abs());
        }
    }
    let (rel, rel_foh) = (err / scale, err_foh / scale);
    println!("sinusoid at 12 Hz, 2048 Hz steps: Hermite hold {rel:.2e}, first-order hold {rel_foh:.2e} (max |a_b| = {scale:.3e} m/s²)");
    assert!(rel <= 1e-7, "Hermite hold: relative error {rel:e}");
    assert!(rel_foh > 1e-5, "the first-order hold should be visibly off: {rel_foh:e}");
}

/// The FMU on the synthesised track at 2048 Hz against the same FMU with 16 times
/// shorter steps (sub-steps of 1/32768 s): the hold is exact within a track grid cell,
/// so what remains is where a sub-step crosses a grid node; ≤ 1e-7 relative in a_b1,
/// a_b2 (a first-order hold gives ~1e-4).
#[test]
fn fmu_at_2048_hz_agrees_with_fine_steps() {
    let x0 = 3.0 * 137.0 / 3.6;
    let store = store_with(&[(vr::TRACK_X0, x0)]);
    let coarse_h = 1.0 / 2048.0;
    let fine = 16;
    let (mut a, mut b) = (vec![], vec![]);
    run(&store, coarse_h, 1024, |_, st| a.push([st.real(vr::A_B1), st.real(vr::A_B2)]));
    run(&store, coarse_h / fine as f64, 1024 * fine, |k, st| {
        if k % fine == 0 {
            b.push([st.real(vr::A_B1), st.real(vr::A_B2)]);
        }
    });
    assert_eq!(a.len(), b.len());
    let scale = b.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
    let err = a.iter().flatten().zip(b.iter().flatten()).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    println!("2048 Hz vs 32768 Hz: max |Δa_b| / max |a_b| = {:.2e} (max |a_b| = {scale:.3e})", err / scale);
    assert!(scale > 0.1);
    assert!(err / scale <= 1e-7, "relative difference {:e}", err / scale);
}

/// Fingerprint of the outputs over a few long runs (bit patterns, FNV-1a), pinned: the
/// speed work on the step (SSE2 kernels, the ξ form's register paths, the blocked and
/// vectorised track synthesis) is meant to give the same bits as the plain code it
/// replaced, and this holds it to that. The values were recorded with the plain
/// point-at-a-time code paths; the computation is IEEE basic operations and the
/// pure-Rust libm only, so they are the same on every x86-64 machine and C library
/// (linux64, win64, darwin64). Re-pinned once, when `Complex::norm` (the
/// platform's `hypot`) became `libm::hypot` in the modal basis and this test's own
/// external track became `libm::sin`/`cos`: those primitives differ from glibc 2.36's
/// by at most 1 ulp (4 of 48 eigenvalue moduli, 1231 of 40 000 sines and cosines), and
/// the outputs moved by at most 8e-14 of each output's peak ("500-varying", a damper
/// failing mid-run) and 1e-14 ("external"); the other three scenarios kept their bits.
/// A change that is
/// meant to alter results (physics, hold, track) must pass the accuracy tests above
/// and then re-record them: `cargo test --release -p fmu-bogie --test physics
/// fingerprint -- --nocapture` prints the new ones.
#[test]
fn fingerprint() {
    fn fnv(h: &mut u64, x: f64) {
        for b in x.to_bits().to_le_bytes() {
            *h ^= b as u64;
            *h = h.wrapping_mul(0x100000001b3);
        }
    }
    let all = [
        vr::A_B1,
        vr::A_B2,
        vr::Z_B,
        vr::THETA_B,
        vr::Z_W1,
        vr::Z_W2,
        vr::Z_R1,
        vr::Z_R2,
        vr::V_B,
        vr::OMEGA_B,
        vr::ETA1,
        vr::ETA2,
        vr::Q1,
        vr::Q2,
        vr::F_B1,
        vr::F_B2,
        vr::X,
    ];
    // (name, store, h, steps, per-step store changes)
    type Scenario = (&'static str, Store, f64, usize, Box<dyn Fn(usize, &mut Store)>);
    let scen: Vec<Scenario> = vec![
        ("2048-const", store_with(&[]), 1.0 / 2048.0, 40960, Box::new(|_, _| {})),
        (
            "500-varying",
            store_with(&[(vr::TRACK_X0, 30.0)]),
            1.0 / 500.0,
            10000,
            Box::new(|k, s| {
                s.set_real(vr::V, 30.0 + (k % 7) as f64);
                if k % 1000 == 0 {
                    s.set_real(vr::F_S, 167000.0 + 10.0 * k as f64);
                }
                if k == 5000 {
                    s.set_real(vr::DAMPER1_FAILURE, 0.5);
                }
            }),
        ),
        ("one-step", store_with(&[]), 20.0, 1, Box::new(|_, _| {})),
        ("beyond-L", store_with(&[(vr::TRACK_X0, 1800.0)]), 1.0 / 2048.0, 40960, Box::new(|_, _| {})),
        (
            "external",
            store_with(&[(vr::TRACK_ETA_ADM, 0.0)]),
            1.0 / 1000.0,
            20000,
            Box::new(|k, s| {
                s.set_real(vr::ETA1_EXT, 1e-3 * libm::sin((k as f64) * 0.01));
                s.set_real(vr::ETA2_EXT, 1e-3 * libm::cos((k as f64) * 0.013));
            }),
        ),
    ];
    let mut got = Vec::new();
    for (name, store, h, steps, change) in scen {
        let mut st = store.clone();
        if name == "external" {
            st.set_boolean(vr::TRACK_EXTERNAL, true);
        }
        let mut m = BogieTrack::new(&Params::from_store(&st), &Inputs::from_store(&st)).unwrap();
        let mut hash = 0xcbf29ce484222325u64;
        for k in 0..steps {
            let before = st.real(vr::DAMPER1_FAILURE);
            change(k, &mut st);
            if st.real(vr::DAMPER1_FAILURE) != before {
                m.tune(&Params::from_store(&st)).unwrap();
            }
            m.step(&Inputs::from_store(&st), h).unwrap();
            let me = m.measured(&Inputs::from_store(&st));
            st.set_real(vr::A_B1, me.a_b1);
            st.set_real(vr::A_B2, me.a_b2);
            fnv(&mut hash, st.real(vr::A_B1));
            fnv(&mut hash, st.real(vr::A_B2));
            if k % 97 == 0 || k + 1 == steps {
                m.outputs(&Inputs::from_store(&st)).write(&mut st);
                for v in all {
                    fnv(&mut hash, st.real(v));
                }
            }
        }
        println!("fingerprint {name}: {hash:016x}");
        got.push((name, hash));
    }
    let expected = [
        ("2048-const", 0xec2df4d47f3e0eb1u64),
        ("500-varying", 0xa568695a45686069),
        ("one-step", 0x22e74882442a203a),
        ("beyond-L", 0x91898b4383fcb9da),
        ("external", 0x2bd9447085c59109),
    ];
    assert_eq!(got, expected, "output bits changed (hashes as name, value)");
}
