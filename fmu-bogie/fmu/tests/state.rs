//! The FMU's saved state: the layout the adapter writes, read back bit for bit, and the
//! layout before ξ still loaded.

use bogie_core::variables::{vr, MODEL};
use fmi2_slave::{Logger, Model, Reader, Store, Writer};
use fmu_bogie::BogieTrack;

fn store_with(set: &[(u32, f64)]) -> Store {
    let mut s = Store::from_start(&MODEL);
    for &(v, x) in set {
        s.set_real(v, x);
    }
    s
}

/// A serialised state continues bit for bit (ξ and what it is relative to are saved
/// next to the true state z); a state of the layout before ξ (z, s, F_s, tag) still
/// loads and continues to rounding.
#[test]
fn saved_state_continues_bit_for_bit_and_the_previous_layout_loads() {
    let mut store = store_with(&[(vr::TRACK_X0, 50.0)]);
    let log = Logger::silent();
    let mut m = BogieTrack::new(&store, &log).unwrap();
    let h = 1.0 / 2048.0;
    for k in 0..300 {
        store.set_real(vr::V, 30.0 + (k % 7) as f64);
        m.step(&store, k as f64 * h, h, &log).unwrap();
    }
    let mut w = Writer::default();
    m.save(&mut w);
    let mut copy = BogieTrack::new(&store, &log).unwrap();
    let mut r = Reader::new(&w.buf);
    copy.load(&mut r).unwrap();
    r.end().unwrap();
    // The previous layout: z, s, F_s, tag.
    let mut old = Writer::default();
    let mut r = Reader::new(&w.buf);
    let mut z = [0.0; 12];
    r.f64s_into(&mut z, "z").unwrap();
    old.f64s(&z);
    old.f64(r.f64().unwrap());
    old.f64(r.f64().unwrap());
    old.u8(*w.buf.last().unwrap());
    // Layout 1 (the version byte says so) is read strictly: the short layout is refused.
    assert_eq!(<BogieTrack as Model>::STATE_LAYOUT, 1);
    let mut strict = BogieTrack::new(&store, &log).unwrap();
    assert!(strict.load_layout(1, &mut Reader::new(&old.buf)).is_err());
    // Layout 0 (before the version byte) reads both of its forms.
    let mut same = BogieTrack::new(&store, &log).unwrap();
    same.load_layout(0, &mut Reader::new(&w.buf)).unwrap();
    assert_eq!(same.core().save(), m.core().save());
    let mut legacy = BogieTrack::new(&store, &log).unwrap();
    let mut r = Reader::new(&old.buf);
    legacy.load_layout(0, &mut r).unwrap();
    r.end().unwrap();
    // A newer binary's layout is refused by name.
    let e = BogieTrack::new(&store, &log).unwrap().load_layout(2, &mut Reader::new(&w.buf)).unwrap_err();
    assert!(e.contains("layout 2 (of a newer binary)") && e.contains("layout 1 ("), "{e}");
    assert!((legacy.core().state() - m.core().state()).amax() <= 1e-15 * m.core().state().amax());
    let (mut s1, mut s2, mut s3) = (store.clone(), store.clone(), store.clone());
    let mut worst = 0.0f64;
    for k in 300..600 {
        for s in [&mut s1, &mut s2, &mut s3] {
            s.set_real(vr::V, 30.0 + (k % 5) as f64);
        }
        m.step(&s1, k as f64 * h, h, &log).unwrap();
        copy.step(&s2, k as f64 * h, h, &log).unwrap();
        legacy.step(&s3, k as f64 * h, h, &log).unwrap();
        m.outputs(&mut s1);
        copy.outputs(&mut s2);
        legacy.outputs(&mut s3);
        for v in [vr::A_B1, vr::A_B2, vr::Z_B, vr::Q1, vr::F_B2] {
            assert_eq!(s1.real(v).to_bits(), s2.real(v).to_bits(), "step {k}, vr {v}");
        }
        worst = worst.max((s3.real(vr::A_B1) - s1.real(vr::A_B1)).abs());
    }
    assert!(worst <= 1e-12, "previous layout: a_b1 differs by {worst:e}");
    // A ξ that does not belong to z is refused.
    let mut bad = w.buf.clone();
    let at = 4 + 12 * 8 + 16 + 4; // ξ[0]
    let x = f64::from_le_bytes(bad[at..at + 8].try_into().unwrap());
    bad[at..at + 8].copy_from_slice(&(x + 1e-3).to_le_bytes());
    let mut r = Reader::new(&bad);
    assert!(BogieTrack::new(&store, &log).unwrap().load(&mut r).is_err());
}
