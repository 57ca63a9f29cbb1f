//! The byte format of snapshots: little-endian numbers and length-prefixed
//! runs behind a magic, a version and a kind, and a checksum of it all at
//! the end. Every read is checked, so truncated, altered or foreign bytes
//! give an [`Error::Snapshot`], never a panic.

use crate::error::{Error, Result};

const MAGIC: &[u8; 8] = b"RCSNAP\0\0";
/// Bumped whenever the layout of any snapshot changes.
pub const VERSION: u16 = 3;
/// Longest run a snapshot may declare: far beyond any map's cells, short of
/// an allocation that a corrupt length could make huge.
const MAX_RUN: usize = 1 << 28;

pub struct Writer {
    bytes: Vec<u8>,
}

impl Writer {
    /// A snapshot of `kind` (what the bytes hold) taken from an env whose
    /// configuration hashes to `fingerprint`.
    pub fn new(kind: u8, fingerprint: u64) -> Writer {
        let mut w = Writer { bytes: Vec::new() };
        w.bytes.extend_from_slice(MAGIC);
        w.u16(VERSION);
        w.u8(kind);
        w.u64(fingerprint);
        w
    }

    /// The bytes, with their checksum appended.
    pub fn finish(mut self) -> Vec<u8> {
        let sum = checksum(&self.bytes);
        self.bytes.extend_from_slice(&sum.to_le_bytes());
        self.bytes
    }

    pub fn u8(&mut self, v: u8) {
        self.bytes.push(v);
    }

    pub fn bool(&mut self, v: bool) {
        self.u8(u8::from(v));
    }

    pub fn u16(&mut self, v: u16) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }

    pub fn u32(&mut self, v: u32) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }

    pub fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }

    pub fn f32(&mut self, v: f32) {
        self.u32(v.to_bits());
    }

    pub fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }

    pub fn len(&mut self, n: usize) {
        self.u64(n as u64);
    }

    pub fn bytes(&mut self, v: &[u8]) {
        self.len(v.len());
        self.bytes.extend_from_slice(v);
    }

    pub fn u16s(&mut self, v: &[u16]) {
        self.len(v.len());
        v.iter().for_each(|&x| self.u16(x));
    }

    pub fn u32s(&mut self, v: &[u32]) {
        self.len(v.len());
        v.iter().for_each(|&x| self.u32(x));
    }

    pub fn u64s(&mut self, v: &[u64]) {
        self.len(v.len());
        v.iter().for_each(|&x| self.u64(x));
    }

    pub fn f32s(&mut self, v: &[f32]) {
        self.len(v.len());
        v.iter().for_each(|&x| self.f32(x));
    }

    pub fn f64s(&mut self, v: &[f64]) {
        self.len(v.len());
        v.iter().for_each(|&x| self.f64(x));
    }
}

/// One step of a 64-bit hash over words (FxHash's multiply-rotate). For a
/// given word it is a bijection of the running value, so sequences that
/// differ in any one word always hash differently.
pub fn mix(h: u64, w: u64) -> u64 {
    (h.rotate_left(5) ^ w).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95)
}

/// A 64-bit checksum of `bytes`, eight at a time (see [`mix`]).
fn checksum(bytes: &[u8]) -> u64 {
    let mut words = bytes.chunks_exact(8);
    let mut h = (&mut words).fold(0, |h, w| {
        mix(h, u64::from_le_bytes(w.try_into().expect("eight bytes")))
    });
    let mut tail = [0u8; 8];
    tail[..words.remainder().len()].copy_from_slice(words.remainder());
    h = mix(h, u64::from_le_bytes(tail));
    mix(h, bytes.len() as u64)
}

pub struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

fn bad(what: &str) -> Error {
    Error::Snapshot(format!("not a robocover snapshot of this env: {what}"))
}

impl<'a> Reader<'a> {
    /// Checks the header: magic, version, kind and fingerprint.
    pub fn new(bytes: &'a [u8], kind: u8, fingerprint: u64) -> Result<Reader<'a>> {
        let mut r = Reader { bytes, at: 0 };
        if r.take(MAGIC.len()).ok() != Some(&MAGIC[..]) {
            return Err(bad("the bytes do not start with a snapshot header"));
        }
        let version = r.u16()?;
        if version != VERSION {
            return Err(Error::Snapshot(format!(
                "snapshot format version {version}; this robocover reads version {VERSION}"
            )));
        }
        let body = bytes.len().checked_sub(8).filter(|&n| n >= r.at);
        let body = body.ok_or_else(|| bad("the bytes end early (truncated)"))?;
        let (held, sum) = bytes.split_at(body);
        if checksum(held) != u64::from_le_bytes(sum.try_into().expect("eight bytes")) {
            return Err(Error::Snapshot(
                "the snapshot is damaged: its bytes do not match their checksum (truncated or \
                 altered)"
                    .into(),
            ));
        }
        r.bytes = held;
        if r.u8()? != kind {
            return Err(bad("it holds another kind of object"));
        }
        if r.u64()? != fingerprint {
            return Err(Error::Snapshot(
                "the snapshot was taken from an env with another map, team size or \
                 configuration"
                    .into(),
            ));
        }
        Ok(r)
    }

    /// Fails unless every byte was read.
    pub fn done(&self) -> Result<()> {
        if self.at == self.bytes.len() {
            Ok(())
        } else {
            Err(bad("bytes left over after the snapshot"))
        }
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let end = end.ok_or_else(|| bad("the bytes end early (truncated)"))?;
        let out = &self.bytes[self.at..end];
        self.at = end;
        Ok(out)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N]> {
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(N)?);
        Ok(out)
    }

    pub fn u8(&mut self) -> Result<u8> {
        Ok(self.array::<1>()?[0])
    }

    pub fn bool(&mut self) -> Result<bool> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err(bad("a flag is neither 0 nor 1")),
        }
    }

    pub fn u16(&mut self) -> Result<u16> {
        Ok(u16::from_le_bytes(self.array()?))
    }

    pub fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.array()?))
    }

    pub fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.array()?))
    }

    pub fn f32(&mut self) -> Result<f32> {
        Ok(f32::from_bits(self.u32()?))
    }

    pub fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_bits(self.u64()?))
    }

    /// A run length, checked against what is left (each item takes at
    /// least `item` bytes).
    pub fn len(&mut self, item: usize) -> Result<usize> {
        let n = self.u64()?;
        let left = (self.bytes.len() - self.at) / item.max(1);
        if n as usize > MAX_RUN.min(left) {
            return Err(bad("a length runs past the end (truncated or corrupt)"));
        }
        Ok(n as usize)
    }

    /// A run that must hold exactly `n` items.
    pub fn len_of(&mut self, item: usize, n: usize, what: &str) -> Result<usize> {
        let got = self.len(item)?;
        if got != n {
            return Err(bad(&format!("{what} holds {got} items, expected {n}")));
        }
        Ok(got)
    }

    pub fn bytes(&mut self) -> Result<Vec<u8>> {
        let n = self.len(1)?;
        Ok(self.take(n)?.to_vec())
    }

    pub fn u16s(&mut self) -> Result<Vec<u16>> {
        let n = self.len(2)?;
        (0..n).map(|_| self.u16()).collect()
    }

    pub fn u32s(&mut self) -> Result<Vec<u32>> {
        let n = self.len(4)?;
        (0..n).map(|_| self.u32()).collect()
    }

    pub fn u64s(&mut self) -> Result<Vec<u64>> {
        let n = self.len(8)?;
        (0..n).map(|_| self.u64()).collect()
    }

    pub fn f32s(&mut self) -> Result<Vec<f32>> {
        let n = self.len(4)?;
        (0..n).map(|_| self.f32()).collect()
    }

    pub fn f64s(&mut self) -> Result<Vec<f64>> {
        let n = self.len(8)?;
        (0..n).map(|_| self.f64()).collect()
    }
}

/// FNV-1a over `bytes`: a stable fingerprint of what a snapshot must match.
pub fn fingerprint(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf29ce484222325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x100000001b3)
    })
}
