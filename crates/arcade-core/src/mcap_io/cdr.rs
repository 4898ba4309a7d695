//! A small CDR codec: XCDR1 (plain CDR), little-endian, as ROS 2 writes it.
//!
//! A message starts with the 4-byte encapsulation header `00 01 00 00`
//! (CDR, little-endian, no options). After it:
//! - each primitive is aligned to its own size (1, 4 or 8 bytes), counted from
//!   the first byte after the header; padding bytes are zero;
//! - a string is a `uint32` length that counts the terminating NUL, the UTF-8
//!   bytes, then the NUL (an empty string is `01 00 00 00 00`; readers also
//!   accept length 0);
//! - a sequence is a `uint32` element count, then the elements, each aligned
//!   as above (an empty sequence has no padding after its count).
//!
//! The decoder never panics: truncated input, a wrong header, a string without
//! its NUL or with invalid UTF-8, a boolean other than 0 or 1, or a sequence
//! count larger than the bytes left all give [`Error::Cdr`]. Trailing bytes
//! after the last field are ignored (some serialisers pad messages to 4 bytes).
//!
//! ```
//! use arcade_core::mcap_io::cdr::{CdrReader, CdrWriter};
//! let mut w = CdrWriter::new();
//! w.write_u8(7);
//! w.write_f64(1.5);
//! let bytes = w.into_bytes();
//! assert_eq!(bytes.len(), 4 + 8 + 8); // header, u8 + 7 bytes of padding, f64
//! let mut r = CdrReader::new(&bytes).unwrap();
//! assert_eq!(r.read_u8().unwrap(), 7);
//! assert_eq!(r.read_f64().unwrap(), 1.5);
//! ```

use crate::error::{Error, Result};

/// The encapsulation header this codec writes: CDR, little-endian, no options.
pub const ENCAPSULATION_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

fn cdr_error(reason: String) -> Error {
    Error::Cdr { reason }
}

/// Appends CDR-encoded values to a buffer that starts with the encapsulation header.
#[derive(Clone, Debug)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    /// A writer holding only the encapsulation header.
    pub fn new() -> Self {
        Self::with_capacity(64)
    }

    /// A writer whose buffer has room for `capacity` bytes of payload.
    pub fn with_capacity(capacity: usize) -> Self {
        let mut buf = Vec::with_capacity(capacity.saturating_add(4));
        buf.extend_from_slice(&ENCAPSULATION_HEADER);
        Self { buf }
    }

    /// Pads with zeros so the next value starts at a multiple of `size`, counted
    /// from after the header.
    fn align(&mut self, size: usize) {
        let offset = self.buf.len() - ENCAPSULATION_HEADER.len();
        let pad = (size - offset % size) % size;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    /// Writes a `uint8` (also `byte`, `char`).
    pub fn write_u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    /// Writes a `bool` as one byte, 0 or 1.
    pub fn write_bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }

    /// Writes an `int32`.
    pub fn write_i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// Writes a `uint32`.
    pub fn write_u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// Writes a `float64`.
    pub fn write_f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// Writes a sequence's element count. Fails past `u32::MAX` elements.
    pub fn write_sequence_len(&mut self, len: usize) -> Result<()> {
        let n = u32::try_from(len).map_err(|_| {
            cdr_error(format!(
                "a sequence of {len} elements exceeds the CDR limit"
            ))
        })?;
        self.write_u32(n);
        Ok(())
    }

    /// Writes a `string`: length (with the NUL), bytes, NUL.
    pub fn write_string(&mut self, s: &str) -> Result<()> {
        let n = u32::try_from(s.len() + 1).map_err(|_| {
            cdr_error(format!(
                "a string of {} bytes exceeds the CDR limit",
                s.len()
            ))
        })?;
        self.write_u32(n);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
        Ok(())
    }

    /// Writes a `float64[]`: count, then the values.
    pub fn write_f64_sequence(&mut self, values: &[f64]) -> Result<()> {
        self.write_sequence_len(values.len())?;
        if !values.is_empty() {
            self.align(8);
            self.buf.reserve(values.len() * 8);
            for v in values {
                self.buf.extend_from_slice(&v.to_le_bytes());
            }
        }
        Ok(())
    }

    /// Writes a `string[]`: count, then the strings.
    pub fn write_string_sequence<S: AsRef<str>>(&mut self, values: &[S]) -> Result<()> {
        self.write_sequence_len(values.len())?;
        for s in values {
            self.write_string(s.as_ref())?;
        }
        Ok(())
    }

    /// The encoded bytes, header included.
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads CDR-encoded values from a message (header included).
#[derive(Clone, Debug)]
pub struct CdrReader<'a> {
    /// The payload, after the encapsulation header.
    data: &'a [u8],
    /// Position in `data`.
    pos: usize,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header (CDR little-endian; the two option
    /// bytes are ignored) and returns a reader positioned after it.
    pub fn new(message: &'a [u8]) -> Result<Self> {
        let (header, data) = match message.split_first_chunk::<4>() {
            Some((h, d)) => (h, d),
            None => {
                return Err(cdr_error(format!(
                    "message of {} bytes is shorter than the 4-byte encapsulation header",
                    message.len()
                )));
            }
        };
        match (header[0], header[1]) {
            (0x00, 0x01) => Ok(Self { data, pos: 0 }),
            (0x00, 0x00) => Err(cdr_error(
                "big-endian CDR (encapsulation 00 00) is not supported".to_owned(),
            )),
            (a, b) => Err(cdr_error(format!(
                "unsupported encapsulation {a:02x} {b:02x} (expected 00 01, XCDR1 little-endian)"
            ))),
        }
    }

    /// Bytes left after the current position.
    pub fn remaining(&self) -> usize {
        self.data.len().saturating_sub(self.pos)
    }

    /// Position after the header, in bytes.
    pub fn position(&self) -> usize {
        self.pos
    }

    fn align(&mut self, size: usize) {
        let pad = (size - self.pos % size) % size;
        self.pos = self.pos.saturating_add(pad);
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8]> {
        let end = self.pos.checked_add(n);
        match end.and_then(|end| self.data.get(self.pos..end)) {
            Some(bytes) => {
                self.pos += n;
                Ok(bytes)
            }
            None => Err(cdr_error(format!(
                "truncated: {what} needs {n} bytes at offset {}, {} left",
                self.pos,
                self.remaining()
            ))),
        }
    }

    fn take_array<const N: usize>(&mut self, what: &str) -> Result<[u8; N]> {
        let bytes = self.take(N, what)?;
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        Ok(out)
    }

    /// Reads a `uint8`.
    pub fn read_u8(&mut self) -> Result<u8> {
        Ok(self.take_array::<1>("uint8")?[0])
    }

    /// Reads a `bool`; a byte other than 0 or 1 is an error.
    pub fn read_bool(&mut self) -> Result<bool> {
        let at = self.pos;
        match self.take_array::<1>("bool")?[0] {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(cdr_error(format!(
                "bool at offset {at} has value {v}, expected 0 or 1"
            ))),
        }
    }

    /// Reads an `int32`.
    pub fn read_i32(&mut self) -> Result<i32> {
        self.align(4);
        Ok(i32::from_le_bytes(self.take_array("int32")?))
    }

    /// Reads a `uint32`.
    pub fn read_u32(&mut self) -> Result<u32> {
        self.align(4);
        Ok(u32::from_le_bytes(self.take_array("uint32")?))
    }

    /// Reads a `float64`.
    pub fn read_f64(&mut self) -> Result<f64> {
        self.align(8);
        Ok(f64::from_le_bytes(self.take_array("float64")?))
    }

    /// Reads a sequence count and checks that `count * min_element_size`
    /// bytes are left (so garbage cannot make the caller allocate much).
    pub fn read_sequence_len(&mut self, min_element_size: usize) -> Result<usize> {
        let at = self.pos;
        let n = self.read_u32()? as usize;
        let need = n.saturating_mul(min_element_size);
        if need > self.remaining() {
            return Err(cdr_error(format!(
                "sequence at offset {at} claims {n} elements ({need} bytes at least), {} bytes left",
                self.remaining()
            )));
        }
        Ok(n)
    }

    /// Reads a `string` (UTF-8, NUL-terminated; length 0 reads as "").
    pub fn read_string(&mut self) -> Result<String> {
        let at = self.pos;
        let n = self.read_u32()? as usize;
        if n == 0 {
            return Ok(String::new());
        }
        let bytes = self.take(n, "string")?;
        let (text, nul) = match bytes.split_last() {
            Some((nul, text)) => (text, *nul),
            None => (bytes, 0),
        };
        if nul != 0 {
            return Err(cdr_error(format!(
                "string at offset {at} does not end with NUL"
            )));
        }
        match std::str::from_utf8(text) {
            Ok(s) => Ok(s.to_owned()),
            Err(e) => Err(cdr_error(format!(
                "string at offset {at} is not UTF-8 ({e})"
            ))),
        }
    }

    /// Reads a `float64[]`.
    pub fn read_f64_sequence(&mut self) -> Result<Vec<f64>> {
        let n = self.read_sequence_len(8)?;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            out.push(self.read_f64()?);
        }
        Ok(out)
    }

    /// Reads a `string[]`.
    pub fn read_string_sequence(&mut self) -> Result<Vec<String>> {
        let n = self.read_sequence_len(4)?;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            out.push(self.read_string()?);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn primitives_are_aligned_after_the_header() {
        let mut w = CdrWriter::new();
        w.write_u8(1);
        w.write_u32(2);
        w.write_bool(true);
        w.write_f64(0.5);
        let b = w.into_bytes();
        let mut expected = vec![0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0];
        expected.extend_from_slice(&0.5f64.to_le_bytes());
        assert_eq!(b, expected);
        let mut r = CdrReader::new(&b).unwrap();
        assert_eq!(r.read_u8().unwrap(), 1);
        assert_eq!(r.read_u32().unwrap(), 2);
        assert!(r.read_bool().unwrap());
        assert_eq!(r.read_f64().unwrap(), 0.5);
        assert_eq!(r.remaining(), 0);
    }

    #[test]
    fn strings_carry_their_nul() {
        let mut w = CdrWriter::new();
        w.write_string("ab").unwrap();
        w.write_string("").unwrap();
        let b = w.into_bytes();
        assert_eq!(b, [0, 1, 0, 0, 3, 0, 0, 0, b'a', b'b', 0, 0, 1, 0, 0, 0, 0]);
        let mut r = CdrReader::new(&b).unwrap();
        assert_eq!(r.read_string().unwrap(), "ab");
        assert_eq!(r.read_string().unwrap(), "");
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(CdrReader::new(&[0, 1]).is_err());
        assert!(CdrReader::new(&[0, 0, 0, 0]).is_err());
        assert!(CdrReader::new(&[0, 7, 0, 0]).is_err());
        let mut r = CdrReader::new(&[0, 1, 0, 0, 1, 0]).unwrap();
        assert!(r.read_u32().is_err());
        // A string without its NUL.
        let mut r = CdrReader::new(&[0, 1, 0, 0, 1, 0, 0, 0, b'x']).unwrap();
        assert!(r.read_string().is_err());
        // Invalid UTF-8.
        let mut r = CdrReader::new(&[0, 1, 0, 0, 2, 0, 0, 0, 0xff, 0]).unwrap();
        assert!(r.read_string().is_err());
        // A huge sequence count.
        let mut r = CdrReader::new(&[0, 1, 0, 0, 0xff, 0xff, 0xff, 0xff]).unwrap();
        assert!(r.read_f64_sequence().is_err());
        let mut r = CdrReader::new(&[0, 1, 0, 0, 2]).unwrap();
        assert!(r.read_bool().is_err());
    }
}
