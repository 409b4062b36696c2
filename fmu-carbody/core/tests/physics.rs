//! The carbody's physics facts: equilibrium, the analytic free vibration, and the exact
//! discretisation against an independent RK4 of the equations as written in
//! docs/vehicle.md (forces first, not the state-space matrices).

use carbody_core::{CarBody, Error, Inputs, Params};

const H: f64 = 1.0 / 2048.0;

fn inputs(zb: [f64; 2], vb: [f64; 2]) -> Inputs {
    Inputs { front_z_b: zb[0], front_v_b: vb[0], rear_z_b: zb[1], rear_v_b: vb[1] }
}

#[test]
fn on_still_bogies_the_carbody_stays_in_its_equilibrium_and_carries_half_its_weight_on_each() {
    let p = Params::DEFAULT;
    let mut m = CarBody::new(&p).unwrap();
    let inp = inputs([0.0684, 0.0684], [0.0, 0.0]);
    let o = m.outputs(&inp);
    let w = p.m_c * p.g / 2.0;
    assert!((o.front_F_s - w).abs() < 1e-9 && (o.rear_F_s - w).abs() < 1e-9, "{o:?}");
    // The default mass puts BogieTrack's F_s start on each bogie.
    assert!((w - 167e3).abs() < 10.0, "{w}");
    let z0 = o.z_c;
    assert!((z0 - (0.0684 + w / p.k_s)).abs() < 1e-12);
    for _ in 0..20_000 {
        m.step(&inp, H).unwrap();
    }
    let o = m.outputs(&inp);
    assert!((o.z_c - z0).abs() < 1e-12 && o.theta_c.abs() < 1e-15, "{o:?}");
    assert!(o.a_z.abs() < 1e-9 && o.alpha_c.abs() < 1e-9, "{o:?}");
}

/// Undamped, on fixed bogies: z_c − z_eq = Δz cos(ω t) with ω² = 2 k_s / m_c, and
/// θ_c = Δθ cos(Ω t) with Ω² = 2 k_s a_c² / J_c.
#[test]
fn undamped_bounce_and_pitch_follow_their_analytic_solutions() {
    let p = Params { c_s: 0.0, dz_c0: 0.01, dtheta_c0: 0.002, ..Params::DEFAULT };
    let mut m = CarBody::new(&p).unwrap();
    let inp = inputs([0.0, 0.0], [0.0, 0.0]);
    let z_eq = p.m_c * p.g / (2.0 * p.k_s);
    let w = (2.0 * p.k_s / p.m_c).sqrt();
    let big_w = (2.0 * p.k_s * p.a_c * p.a_c / p.J_c).sqrt();
    let n = 8192;
    for k in 1..=n {
        m.step(&inp, H).unwrap();
        let t = k as f64 * H;
        let o = m.outputs(&inp);
        assert!((o.z_c - z_eq - 0.01 * (w * t).cos()).abs() < 1e-11, "t {t}: {}", o.z_c);
        assert!((o.theta_c - 0.002 * (big_w * t).cos()).abs() < 1e-12, "t {t}: {}", o.theta_c);
    }
    // The defaults: about 0.94 Hz bounce and 1.27 Hz pitch on rigid bogies.
    assert!((w / std::f64::consts::TAU - 0.9445).abs() < 1e-3, "{}", w / std::f64::consts::TAU);
    assert!((big_w / std::f64::consts::TAU - 1.2703).abs() < 1e-3, "{}", big_w / std::f64::consts::TAU);
}

/// The equations, integrated by RK4 with 16 sub-steps per step, the bogies' bounce
/// z_b + v_b τ within each step: the exact steps agree to 1e-9 of the motion.
#[test]
fn the_exact_steps_agree_with_an_independent_rk4_of_the_equations() {
    let p = Params { dz_c0: 0.004, dtheta_c0: -0.001, ..Params::DEFAULT };
    let mut m = CarBody::new(&p).unwrap();
    // Bogies moving like a rough track: two sinusoids each, the rear one delayed.
    let bogie = |t: f64, lag: f64| {
        let t = t - lag;
        let z = 0.0684 + 0.003 * (2.0 * t).sin() + 0.001 * (13.0 * t).sin();
        let v = 0.006 * (2.0 * t).cos() + 0.013 * (13.0 * t).cos();
        (z, v)
    };
    let f = |x: [f64; 4], zb: [f64; 2], vb: [f64; 2]| -> [f64; 4] {
        let (z, th, v, w) = (x[0], x[1], x[2], x[3]);
        let ff = p.k_s * (z + p.a_c * th - zb[0]) + p.c_s * (v + p.a_c * w - vb[0]);
        let fr = p.k_s * (z - p.a_c * th - zb[1]) + p.c_s * (v - p.a_c * w - vb[1]);
        [v, w, p.g - (ff + fr) / p.m_c, p.a_c * (fr - ff) / p.J_c]
    };
    let mut x = m.state(&inputs([bogie(0.0, 0.0).0, bogie(0.0, 0.3).0], [bogie(0.0, 0.0).1, bogie(0.0, 0.3).1]));
    let mut worst: f64 = 0.0;
    for k in 0..4096 {
        let t = k as f64 * H;
        let (f0, r0) = (bogie(t, 0.0), bogie(t, 0.3));
        let inp = inputs([f0.0, r0.0], [f0.1, r0.1]);
        m.step(&inp, H).unwrap();
        let sub = H / 16.0;
        for s in 0..16 {
            let tau = s as f64 * sub;
            let at = |tau: f64| ([f0.0 + f0.1 * tau, r0.0 + r0.1 * tau], [f0.1, r0.1]);
            let add = |x: [f64; 4], d: [f64; 4], h: f64| [0, 1, 2, 3].map(|i| x[i] + h * d[i]);
            let (z1, v1) = at(tau);
            let k1 = f(x, z1, v1);
            let (z2, v2) = at(tau + sub / 2.0);
            let k2 = f(add(x, k1, sub / 2.0), z2, v2);
            let k3 = f(add(x, k2, sub / 2.0), z2, v2);
            let (z4, v4) = at(tau + sub);
            let k4 = f(add(x, k3, sub), z4, v4);
            x = [0, 1, 2, 3].map(|i| x[i] + sub / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        }
        let got = m.save().x;
        worst = worst.max((got[0] - x[0]).abs() / 0.004).max((got[1] - x[1]).abs() / 0.001);
    }
    assert!(worst < 1e-9, "largest relative difference {worst:e}");
}

#[test]
fn each_refusal_says_what_is_wrong() {
    let p = Params { m_c: 0.0, c_s: -1.0, ..Params::DEFAULT };
    let Err(e) = CarBody::new(&p) else { panic!("m_c = 0 accepted") };
    assert_eq!(e.to_string(), "m_c = 0 kg must be positive; c_s = -1 N.s/m must not be negative");
    let mut m = CarBody::new(&Params::DEFAULT).unwrap();
    assert_eq!(m.step(&Inputs::DEFAULT, 0.0).unwrap_err(), Error::Step(0.0));
    assert!(!m.started(), "a refused step leaves the carbody as it was");
    let bad = carbody_core::SavedState { x: [f64::NAN, 0.0, 0.0, 0.0], started: true };
    assert!(m.load(&bad).is_err());
}

/// Parameters within the model description's ranges but of no carbody (1e-300 kg) are
/// refused, not stepped into infinite accelerations.
#[test]
fn absurd_rates_are_refused() {
    let p = Params { m_c: 1e-300, ..Params::DEFAULT };
    let e = CarBody::new(&p).unwrap_err().to_string();
    assert!(e.contains("at most 1e12"), "{e}");
    let p = Params { m_c: 1e9, J_c: 1e12, a_c: 1000.0, k_s: 1e12, c_s: 1e12, ..Params::DEFAULT };
    assert!(CarBody::new(&p).is_ok(), "the largest values of the model description are a carbody");
}
