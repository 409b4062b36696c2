//! A small, explicit little-endian byte format for serialised FMU states.
//!
//! Layout: `MAGIC` · format version (4 bytes) · GUID (length-prefixed) · payload length
//! (u64) · payload · CRC-32 of everything before it. Every read is bounds-checked, so
//! truncated, random or hand-edited bytes give an `Err`, never a panic.
//!
//! The format version is two version bytes and two zero bytes: byte 0 is the layout
//! of the envelope and of the plumbing's part of the payload ([`FORMAT_VERSION`], 1),
//! byte 1 the layout of the model's part ([`Model::STATE_LAYOUT`](crate::Model::STATE_LAYOUT)),
//! which the model is handed back on load, so that it can read an older layout of its
//! own or refuse it by name. Every state written before the model byte existed has
//! version `1, 0, 0, 0` (the u32 1): model layout 0, which is what a model writes
//! unless it says otherwise, so those bytes are unchanged and still load.

use crate::Api;

/// The first bytes of a state serialised through FMI 2.0 (FMI 3.0's are
/// [`MAGIC_FMI3`]: an edition's state is refused by name by the other).
pub const MAGIC: &[u8; 8] = b"RBFMU2ST";
/// The first bytes of a state serialised through FMI 3.0.
pub const MAGIC_FMI3: &[u8; 8] = b"RBFMU3ST";

/// Why serialised bytes are refused: the envelope's checks, every bounds-checked read,
/// and what the plumbing and the model find in the payload. `Display` is the reason
/// the FMU logs (after "fmi2DeSerializeFMUstate: rejected: ").
///
/// A model's `load` returns its message as a `String` (see [`crate::Model::load`]), so
/// that `r.u32()?` works there: this converts into one.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Error {
    #[error("truncated: needs {needs} more bytes at offset {at}, {left} left")]
    Truncated { needs: usize, at: usize, left: usize },
    #[error("truncated: a field of {len} bytes at offset {at}, {left} left")]
    TruncatedField { len: u64, at: usize, left: usize },
    #[error("{what} is not finite")]
    NotFinite { what: String },
    #[error("{what}: {n} values, expected {expected}")]
    Count { what: String, n: usize, expected: usize },
    #[error("{what}: {n} values, {left} bytes left")]
    TooLong { what: String, n: usize, left: usize },
    #[error("{what}: {value} is not a flag (0 or 1)")]
    NotAFlag { what: String, value: u8 },
    #[error("a text field is not UTF-8")]
    NotUtf8,
    #[error("{0} unexpected bytes at the end")]
    Trailing(usize),
    #[error("not a serialised FMU state of this FMU (bad magic number)")]
    Magic,
    #[error("the state was serialised by the {theirs} edition of this FMU; the {ours} edition cannot load it (load it with the FMU it came from)")]
    Edition { theirs: &'static str, ours: &'static str },
    #[error("serialisation format {0}, this binary reads format {FORMAT_VERSION}")]
    Format(u32),
    #[error("model state layout {0}, this reader reads layout 0")]
    Layout(u8),
    #[error("state belongs to GUID {theirs}, this FMU is {ours}")]
    Guid { theirs: String, ours: String },
    #[error("checksum mismatch: the bytes were truncated or altered")]
    Checksum,
    /// Well-formed bytes whose content does not fit this FMU: an unknown tag, a count,
    /// a value out of range, parameters or model data the model refuses.
    #[error("{0}")]
    Content(String),
}

impl From<Error> for String {
    fn from(e: Error) -> String {
        e.to_string()
    }
}
/// The envelope and plumbing-payload layout (byte 0 of the format version).
pub const FORMAT_VERSION: u32 = 1;

#[derive(Default)]
pub struct Writer {
    pub buf: Vec<u8>,
}

impl Writer {
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    pub fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn i32(&mut self, v: i32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64s(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        for x in v {
            self.f64(*x);
        }
    }
    pub fn bool(&mut self, v: bool) {
        self.u8(v as u8);
    }
    pub fn bytes(&mut self, v: &[u8]) {
        self.u64(v.len() as u64);
        self.buf.extend_from_slice(v);
    }
    pub fn str(&mut self, s: &str) {
        self.bytes(s.as_bytes());
    }
}

pub struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    pub fn new(data: &'a [u8]) -> Self {
        Reader { data, pos: 0 }
    }

    pub fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }

    pub fn take(&mut self, n: usize) -> Result<&'a [u8], Error> {
        if n > self.remaining() {
            return Err(Error::Truncated { needs: n, at: self.pos, left: self.remaining() });
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn arr<const N: usize>(&mut self) -> Result<[u8; N], Error> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }

    pub fn u8(&mut self) -> Result<u8, Error> {
        Ok(self.take(1)?[0])
    }
    pub fn u32(&mut self) -> Result<u32, Error> {
        Ok(u32::from_le_bytes(self.arr()?))
    }
    pub fn i32(&mut self) -> Result<i32, Error> {
        Ok(i32::from_le_bytes(self.arr()?))
    }
    pub fn u64(&mut self) -> Result<u64, Error> {
        Ok(u64::from_le_bytes(self.arr()?))
    }
    pub fn f64(&mut self) -> Result<f64, Error> {
        Ok(f64::from_le_bytes(self.arr()?))
    }
    /// A finite f64 (state data never holds NaN or infinities).
    pub fn finite(&mut self, what: &str) -> Result<f64, Error> {
        let x = self.f64()?;
        if x.is_finite() {
            Ok(x)
        } else {
            Err(Error::NotFinite { what: what.to_owned() })
        }
    }
    pub fn f64s_into(&mut self, out: &mut [f64], what: &str) -> Result<(), Error> {
        let n = self.u32()? as usize;
        if n != out.len() {
            return Err(Error::Count { what: what.to_owned(), n, expected: out.len() });
        }
        for x in out.iter_mut() {
            *x = self.finite(what)?;
        }
        Ok(())
    }
    /// What [`Writer::f64s`] wrote, of any length the data holds, every value finite.
    pub fn f64_vec(&mut self, what: &str) -> Result<Vec<f64>, Error> {
        let n = self.u32()? as usize;
        if n > self.remaining() / 8 {
            return Err(Error::TooLong { what: what.to_owned(), n, left: self.remaining() });
        }
        (0..n).map(|_| self.finite(what)).collect()
    }
    /// What [`Writer::bool`] wrote: 0 or 1.
    pub fn bool(&mut self, what: &str) -> Result<bool, Error> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            value => Err(Error::NotAFlag { what: what.to_owned(), value }),
        }
    }
    pub fn bytes(&mut self) -> Result<&'a [u8], Error> {
        let n = self.u64()?;
        if n > self.remaining() as u64 {
            return Err(Error::TruncatedField { len: n, at: self.pos, left: self.remaining() });
        }
        self.take(n as usize)
    }
    pub fn str(&mut self) -> Result<&'a str, Error> {
        std::str::from_utf8(self.bytes()?).map_err(|_| Error::NotUtf8)
    }
    pub fn end(&self) -> Result<(), Error> {
        if self.remaining() == 0 {
            Ok(())
        } else {
            Err(Error::Trailing(self.remaining()))
        }
    }
}

/// Wraps a payload with FMI 2.0's magic, version, GUID and checksum (model layout 0).
pub fn seal(guid: &str, payload: &[u8]) -> Vec<u8> {
    seal_layout(Api::Fmi2, guid, 0, payload)
}

/// [`seal`] for a payload whose model part is in layout `model_layout`, serialised
/// through `api` (its magic number).
pub fn seal_layout(api: Api, guid: &str, model_layout: u8, payload: &[u8]) -> Vec<u8> {
    let mut w = Writer::default();
    w.buf.extend_from_slice(api.state_magic());
    w.u32(FORMAT_VERSION | (model_layout as u32) << 8);
    w.str(guid);
    w.bytes(payload);
    let crc = crc32fast::hash(&w.buf);
    w.u32(crc);
    w.buf
}

/// Checks magic, version, GUID and checksum and returns the payload of a state whose
/// model part is in layout 0.
pub fn unseal<'a>(guid: &str, data: &'a [u8]) -> Result<&'a [u8], Error> {
    match unseal_layout(Api::Fmi2, guid, data)? {
        (0, payload) => Ok(payload),
        (layout, _) => Err(Error::Layout(layout)),
    }
}

/// Checks magic, version, GUID and checksum and returns the model layout byte and the
/// payload of a state serialised through `api`; one of the other API is refused by name.
pub fn unseal_layout<'a>(api: Api, guid: &str, data: &'a [u8]) -> Result<(u8, &'a [u8]), Error> {
    if data.len() < MAGIC.len() + 4 {
        return Err(Error::Magic);
    }
    if &data[..MAGIC.len()] != api.state_magic() {
        let other = [Api::Fmi2, Api::Fmi3].into_iter().find(|a| &data[..MAGIC.len()] == a.state_magic());
        return Err(match other {
            Some(theirs) => Error::Edition { theirs: theirs.version(), ours: api.version() },
            None => Error::Magic,
        });
    }
    let (body, crc) = data.split_at(data.len() - 4);
    let crc = u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]);
    let mut r = Reader::new(&body[MAGIC.len()..]);
    let version = r.u32()?;
    if version & !0xff00 != FORMAT_VERSION {
        return Err(Error::Format(version));
    }
    let model_layout = (version >> 8) as u8;
    let their_guid = r.str()?;
    if their_guid != guid {
        return Err(Error::Guid { theirs: their_guid.to_owned(), ours: guid.to_owned() });
    }
    if crc32fast::hash(body) != crc {
        return Err(Error::Checksum);
    }
    let payload = r.bytes()?;
    r.end()?;
    Ok((model_layout, payload))
}
