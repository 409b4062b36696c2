//! The serialised-state envelope: intact bytes round-trip, damaged bytes are refused
//! (never a panic).
use fmi2_slave::serial::{seal, unseal, Error};

#[test]
fn seal_round_trips_and_rejects_damage() {
    let payload: Vec<u8> = (0..200u32).map(|i| (i * 7) as u8).collect();
    let sealed = seal("{guid}", &payload);
    assert_eq!(unseal("{guid}", &sealed).unwrap(), &payload[..]);
    let e = unseal("{other}", &sealed).unwrap_err();
    assert_eq!(e, Error::Guid { theirs: "{guid}".into(), ours: "{other}".into() });
    assert_eq!(e.to_string(), "state belongs to GUID {guid}, this FMU is {other}");
    for cut in 0..sealed.len() {
        assert!(unseal("{guid}", &sealed[..cut]).is_err(), "truncated at {cut}");
    }
    for i in 0..sealed.len() {
        let mut b = sealed.clone();
        b[i] ^= 0x01;
        assert!(unseal("{guid}", &b).is_err(), "bit flipped at {i}");
    }
    // Pseudo-random garbage of every length up to 300 bytes.
    let mut x: u64 = 0x9e3779b97f4a7c15;
    for n in 0..300 {
        let junk: Vec<u8> = (0..n)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                x as u8
            })
            .collect();
        assert!(unseal("{guid}", &junk).is_err());
    }
}

#[test]
fn the_model_layout_byte_round_trips() {
    use fmi2_slave::serial::{seal_layout, unseal_layout};
    use fmi2_slave::Api::Fmi2;
    let sealed = seal("{guid}", b"abc");
    assert_eq!(sealed[8..12], [1, 0, 0, 0], "layout 0 is the format version of every older state");
    assert_eq!(unseal_layout(Fmi2, "{guid}", &sealed).unwrap(), (0, &b"abc"[..]));
    let v3 = seal_layout(Fmi2, "{guid}", 3, b"abc");
    assert_eq!(v3[8..12], [1, 3, 0, 0]);
    assert_eq!(unseal_layout(Fmi2, "{guid}", &v3).unwrap(), (3, &b"abc"[..]));
    assert_eq!(unseal("{guid}", &v3).unwrap_err().to_string(), "model state layout 3, this reader reads layout 0");
    // The two bytes after the layouts are not free either.
    let mut v = sealed.clone();
    v[10] = 1;
    let e = unseal_layout(Fmi2, "{guid}", &v).unwrap_err();
    assert_eq!(e, Error::Format(65537));
    assert_eq!(e.to_string(), "serialisation format 65537, this binary reads format 1");
}

/// A state of one edition (FMI 2.0, FMI 3.0) is refused by the other by name, not as
/// foreign bytes: the same binary serves both, with one GUID.
#[test]
fn a_state_of_the_other_fmi_edition_is_refused_by_name() {
    use fmi2_slave::serial::{seal_layout, unseal_layout};
    use fmi2_slave::Api::{Fmi2, Fmi3};
    let v2 = seal_layout(Fmi2, "{guid}", 3, b"abc");
    let v3 = seal_layout(Fmi3, "{guid}", 3, b"abc");
    assert_eq!(unseal_layout(Fmi3, "{guid}", &v3).unwrap(), (3, &b"abc"[..]));
    let e = unseal_layout(Fmi2, "{guid}", &v3).unwrap_err();
    assert_eq!(e, Error::Edition { theirs: "FMI 3.0", ours: "FMI 2.0" });
    assert_eq!(
        e.to_string(),
        "the state was serialised by the FMI 3.0 edition of this FMU; the FMI 2.0 edition cannot load it (load it with the FMU it came from)"
    );
    assert_eq!(unseal_layout(Fmi3, "{guid}", &v2).unwrap_err(), Error::Edition { theirs: "FMI 2.0", ours: "FMI 3.0" });
    assert_eq!(unseal("{guid}", &b"RBFMU9ST12345678"[..]).unwrap_err(), Error::Magic);
}
