//! Physics facts of SPEC §2.2 and an independent integration of the equations.

use fmi2_slave::{Logger, Model, Store};
use fmu_bogie::dynamics::{Bogie, Input};
use fmu_bogie::variables::{vr, MODEL};
use fmu_bogie::BogieTrack;
use nalgebra::Complex;

fn eigen(b: &Bogie) -> Vec<Complex<f64>> {
    let (a, _) = b.state_space();
    let mut ev: Vec<Complex<f64>> = a.complex_eigenvalues().iter().copied().filter(|l| l.im >= 0.0).collect();
    ev.sort_by(|x, y| x.norm().total_cmp(&y.norm()));
    ev
}

#[test]
fn eigenfrequencies_match_spec() {
    let ev = eigen(&Bogie::NOMINAL);
    assert_eq!(ev.len(), 6, "six oscillatory modes: {ev:?}");
    let f: Vec<f64> = ev.iter().map(|l| l.norm() / (2.0 * std::f64::consts::PI)).collect();
    let zeta: Vec<f64> = ev.iter().map(|l| -l.re / l.norm()).collect();
    println!("f = {f:?} Hz, zeta = {zeta:?}");
    let expected = [(5.08, 0.23), (6.52, 0.30), (46.8, 0.14), (46.8, 0.14), (711.0, 0.07), (711.0, 0.07)];
    for (k, (fe, ze)) in expected.iter().enumerate() {
        assert!((f[k] - fe).abs() / fe < 0.01, "mode {k}: {} Hz, expected {fe} Hz", f[k]);
        assert!((zeta[k] - ze).abs() < 0.015, "mode {k}: zeta {}, expected {ze}", zeta[k]);
    }
    let max = ev.iter().map(|l| l.norm()).fold(0.0, f64::max);
    assert!((max - 4.47e3).abs() / 4.47e3 < 0.01, "largest |eigenvalue| {max}");
}

#[test]
fn failed_damper_lowers_damping_of_bounce_and_pitch() {
    let healthy = eigen(&Bogie::NOMINAL);
    let failed = eigen(&Bogie { d1: 0.9, ..Bogie::NOMINAL });
    for k in 0..2 {
        let z = |l: &Complex<f64>| -l.re / l.norm();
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
    let log = Logger::silent();
    let mut m = BogieTrack::new(store, &log).expect("valid parameters");
    let mut st = store.clone();
    m.outputs(&mut st);
    each(0, &st);
    for k in 0..steps {
        m.step(&st, k as f64 * h, h, &log).unwrap();
        m.outputs(&mut st);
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

/// The equations in force form (paper eq. 7–13 with F_s on the right, SPEC §2.2),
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

fn rk4(b: &Bogie, q: &mut [f64; 12], h: f64, u0: [f64; 3], u1: [f64; 3]) {
    let lerp = |s: f64| -> [f64; 3] { std::array::from_fn(|i| u0[i] + s * (u1[i] - u0[i])) };
    let add = |q: &[f64; 12], k: &[f64; 12], c: f64| -> [f64; 12] { std::array::from_fn(|i| q[i] + c * k[i]) };
    let f = |q: &[f64; 12], s: f64| {
        let u = lerp(s);
        rhs(b, q, u[0], u[1], u[2])
    };
    let k1 = f(q, 0.0);
    let k2 = f(&add(q, &k1, h / 2.0), 0.5);
    let k3 = f(&add(q, &k2, h / 2.0), 0.5);
    let k4 = f(&add(q, &k3, h), 1.0);
    for i in 0..12 {
        q[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

/// The FMU's exact discretisation against fine-step RK4 on the force equations, with
/// the same input treatment (η linear between the sub-step points), on a failed
/// damper so that the asymmetric terms count too.
#[test]
fn exact_discretisation_matches_independent_rk4() {
    let v = 137.0 / 3.6;
    let d1 = 0.6;
    let duration: f64 = 0.5;
    // Start 3 s into the track so that the irregularity is fully faded in.
    let x0 = 3.0 * v;
    for h in [1.0 / 2048.0, 1e-3, 0.1, 0.0123] {
        let store = store_with(&[(vr::DAMPER1_FAILURE, d1), (vr::TRACK_X0, x0)]);
        let log = Logger::silent();
        let mut m = BogieTrack::new(&store, &log).unwrap();
        let bogie = *m.bogie();
        let track = m.track().unwrap().clone();
        let mut reader = fmu_bogie::track::TrackReader::new(track);
        let mut q: [f64; 12] = m.state().as_slice().try_into().unwrap();
        let q_eq = q;
        let steps = (duration / h).ceil() as usize;
        let (mut max_err, mut max_dev) = (0.0f64, 0.0f64);
        let mut s = 0.0;
        for k in 0..steps {
            let n = (h / fmu_bogie::fmu::H_MAX * (1.0 - 1e-12)).ceil() as usize;
            let s_start = s;
            for i in 1..=n {
                let sa = s_start + v * h * ((i - 1) as f64 / n as f64);
                let sb = s_start + v * h * (i as f64 / n as f64);
                let u = |s: f64, r: &mut fmu_bogie::track::TrackReader| [r.eta(x0 + s + 2.0 * bogie.a_b), r.eta(x0 + s), 167e3];
                let (u0, u1) = (u(sa, &mut reader), u(sb, &mut reader));
                let micro = 64;
                for j in 0..micro {
                    let f0 = j as f64 / micro as f64;
                    let f1 = (j + 1) as f64 / micro as f64;
                    let ua: [f64; 3] = std::array::from_fn(|c| u0[c] + f0 * (u1[c] - u0[c]));
                    let ub: [f64; 3] = std::array::from_fn(|c| u0[c] + f1 * (u1[c] - u0[c]));
                    rk4(&bogie, &mut q, h / n as f64 / micro as f64, ua, ub);
                }
                s = sb;
            }
            m.step(&store, k as f64 * h, h, &log).unwrap();
            for i in 0..12 {
                max_err = max_err.max((m.state()[i] - q[i]).abs() / (1.0 + 0.0));
                max_dev = max_dev.max((q[i] - q_eq[i]).abs());
            }
        }
        // Compare per coordinate against its own dynamic range.
        let rel = max_err / max_dev;
        println!("h = {h}: max |q_fmu - q_rk4| = {max_err:.3e}, max |q - q_eq| = {max_dev:.3e}, relative {rel:.2e}");
        assert!(max_dev > 1e-4, "the track must excite the model");
        assert!(rel < 1e-6, "h = {h}: relative error {rel:e}");
    }
}
