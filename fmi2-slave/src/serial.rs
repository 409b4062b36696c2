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

pub const MAGIC: &[u8; 8] = b"RBFMU2ST";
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

    pub fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        if n > self.remaining() {
            return Err(format!("truncated: needs {n} more bytes at offset {}, {} left", self.pos, self.remaining()));
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn arr<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }

    pub fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take(1)?[0])
    }
    pub fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.arr()?))
    }
    pub fn i32(&mut self) -> Result<i32, String> {
        Ok(i32::from_le_bytes(self.arr()?))
    }
    pub fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.arr()?))
    }
    pub fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_le_bytes(self.arr()?))
    }
    /// A finite f64 (state data never holds NaN or infinities).
    pub fn finite(&mut self, what: &str) -> Result<f64, String> {
        let x = self.f64()?;
        if x.is_finite() {
            Ok(x)
        } else {
            Err(format!("{what} is not finite"))
        }
    }
    pub fn f64s_into(&mut self, out: &mut [f64], what: &str) -> Result<(), String> {
        let n = self.u32()? as usize;
        if n != out.len() {
            return Err(format!("{what}: {n} values, expected {}", out.len()));
        }
        for x in out.iter_mut() {
            *x = self.finite(what)?;
        }
        Ok(())
    }
    /// What [`Writer::f64s`] wrote, of any length the data holds, every value finite.
    pub fn f64_vec(&mut self, what: &str) -> Result<Vec<f64>, String> {
        let n = self.u32()? as usize;
        if n > self.remaining() / 8 {
            return Err(format!("{what}: {n} values, {} bytes left", self.remaining()));
        }
        (0..n).map(|_| self.finite(what)).collect()
    }
    /// What [`Writer::bool`] wrote: 0 or 1.
    pub fn bool(&mut self, what: &str) -> Result<bool, String> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(format!("{what}: {b} is not a flag (0 or 1)")),
        }
    }
    pub fn bytes(&mut self) -> Result<&'a [u8], String> {
        let n = self.u64()?;
        if n > self.remaining() as u64 {
            return Err(format!("truncated: a field of {n} bytes at offset {}, {} left", self.pos, self.remaining()));
        }
        self.take(n as usize)
    }
    pub fn str(&mut self) -> Result<&'a str, String> {
        std::str::from_utf8(self.bytes()?).map_err(|_| "a text field is not UTF-8".to_string())
    }
    pub fn end(&self) -> Result<(), String> {
        if self.remaining() == 0 {
            Ok(())
        } else {
            Err(format!("{} unexpected bytes at the end", self.remaining()))
        }
    }
}

/// Wraps a payload with magic, version, GUID and checksum (model layout 0).
pub fn seal(guid: &str, payload: &[u8]) -> Vec<u8> {
    seal_layout(guid, 0, payload)
}

/// [`seal`] for a payload whose model part is in layout `model_layout`.
pub fn seal_layout(guid: &str, model_layout: u8, payload: &[u8]) -> Vec<u8> {
    let mut w = Writer::default();
    w.buf.extend_from_slice(MAGIC);
    w.u32(FORMAT_VERSION | (model_layout as u32) << 8);
    w.str(guid);
    w.bytes(payload);
    let crc = crc32fast::hash(&w.buf);
    w.u32(crc);
    w.buf
}

/// Checks magic, version, GUID and checksum and returns the payload of a state whose
/// model part is in layout 0.
pub fn unseal<'a>(guid: &str, data: &'a [u8]) -> Result<&'a [u8], String> {
    match unseal_layout(guid, data)? {
        (0, payload) => Ok(payload),
        (layout, _) => Err(format!("model state layout {layout}, this reader reads layout 0")),
    }
}

/// Checks magic, version, GUID and checksum and returns the model layout byte and the
/// payload.
pub fn unseal_layout<'a>(guid: &str, data: &'a [u8]) -> Result<(u8, &'a [u8]), String> {
    if data.len() < MAGIC.len() + 4 || &data[..MAGIC.len()] != MAGIC {
        return Err("not a serialised FMU state of this FMU (bad magic number)".into());
    }
    let (body, crc) = data.split_at(data.len() - 4);
    let crc = u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]);
    let mut r = Reader::new(&body[MAGIC.len()..]);
    let version = r.u32()?;
    if version & !0xff00 != FORMAT_VERSION {
        return Err(format!("serialisation format {version}, this binary reads format {FORMAT_VERSION}"));
    }
    let model_layout = (version >> 8) as u8;
    let their_guid = r.str()?;
    if their_guid != guid {
        return Err(format!("state belongs to GUID {their_guid}, this FMU is {guid}"));
    }
    if crc32fast::hash(body) != crc {
        return Err("checksum mismatch: the bytes were truncated or altered".into());
    }
    let payload = r.bytes()?;
    r.end()?;
    Ok((model_layout, payload))
}
