//! The serialised FMU-state envelope of `fmi2-slave` (documented in its `serial.rs`):
//! `MAGIC` · format version u32 · GUID (u64 length + bytes) · payload (u64 length +
//! bytes) · CRC-32 of everything before. Re-implemented here so the suite can make
//! *hand-edited* states whose checksum is right, which reach the FMU's semantic checks
//! instead of stopping at the CRC.
//!
//! Payload (plumbing part): state u8 · time f64 · start f64 · has_stop u8 · stop f64 ·
//! n u32 · n × (tag u8 + value) · model flag u8 · [model blob: u64 length + bytes].

use crate::rng::Rng;

pub const MAGIC: &[u8; 8] = b"RBFMU2ST";

#[derive(Debug, Clone)]
pub struct Envelope {
    pub version: u32,
    pub guid: String,
    pub payload: Vec<u8>,
}

fn u64_at(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
}

pub fn open(b: &[u8]) -> Option<Envelope> {
    if b.len() < 8 + 4 + 8 + 8 + 4 || &b[..8] != MAGIC {
        return None;
    }
    let version = u32::from_le_bytes(b[8..12].try_into().ok()?);
    let gl = u64_at(b, 12)? as usize;
    let guid = String::from_utf8(b.get(20..20 + gl)?.to_vec()).ok()?;
    let at = 20 + gl;
    let pl = u64_at(b, at)? as usize;
    let payload = b.get(at + 8..at + 8 + pl)?.to_vec();
    Some(Envelope { version, guid, payload })
}

pub fn seal(e: &Envelope) -> Vec<u8> {
    let mut b = MAGIC.to_vec();
    b.extend(e.version.to_le_bytes());
    b.extend((e.guid.len() as u64).to_le_bytes());
    b.extend(e.guid.as_bytes());
    b.extend((e.payload.len() as u64).to_le_bytes());
    b.extend(&e.payload);
    let crc = crc32fast::hash(&b);
    b.extend(crc.to_le_bytes());
    b
}

/// Offsets in the payload: (time, start, stop flag, stop, n, first value tag).
pub const P_STATE: usize = 0;
pub const P_TIME: usize = 1;
pub const P_START: usize = 9;
pub const P_HAS_STOP: usize = 17;
pub const P_STOP: usize = 18;
pub const P_N: usize = 26;
pub const P_VALUES: usize = 30;

/// Byte offsets of each value (its tag byte) and of the model flag.
pub fn value_offsets(p: &[u8]) -> Option<(Vec<usize>, usize)> {
    let n = u32::from_le_bytes(p.get(P_N..P_N + 4)?.try_into().ok()?) as usize;
    let mut at = P_VALUES;
    let mut offs = Vec::with_capacity(n);
    for _ in 0..n {
        offs.push(at);
        at += 1 + match *p.get(at)? {
            0 => 8,
            1 => 4,
            2 => 1,
            3 => 8 + u64_at(p, at + 1)? as usize,
            _ => return None,
        };
    }
    Some((offs, at))
}

/// A random semantic edit with a valid checksum.
pub fn random_edit(good: &[u8], r: &mut Rng) -> Vec<u8> {
    let Some(mut e) = open(good) else { return good.to_vec() };
    let p = &mut e.payload;
    if p.is_empty() {
        return good.to_vec();
    }
    match r.below(6) {
        0 => {
            let i = r.below(p.len());
            p[i] = r.next_u64() as u8;
        }
        1 => {
            // An f64 somewhere := NaN / Inf / huge.
            if p.len() >= 8 {
                let i = r.below(p.len() - 7);
                let x: f64 = *r.pick(&[f64::NAN, f64::INFINITY, -1e300, -1.0]);
                p[i..i + 8].copy_from_slice(&x.to_le_bytes());
            }
        }
        2 => {
            let n = r.below(p.len());
            p.truncate(n);
        }
        3 => {
            p[P_STATE] = r.below(12) as u8;
        }
        4 => {
            if let Some((offs, _)) = value_offsets(p) {
                if !offs.is_empty() {
                    let at = *r.pick(&offs);
                    p[at] = r.below(6) as u8;
                }
            }
        }
        _ => e.version = r.below(3) as u32,
    }
    seal(&e)
}
