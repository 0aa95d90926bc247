//! OMG CDR, the wire encoding of ROS 2 messages (`message_encoding: cdr` in MCAP): a 4-byte
//! encapsulation header (`00 00` big-endian, `00 01` little-endian, two option bytes), then
//! the fields in declaration order, each primitive aligned to its own size counted from the
//! end of the header. Strings are a `u32` length (terminating NUL included) and the bytes;
//! sequences a `u32` count and the elements; fixed arrays the elements alone.
//!
//! Only plain CDR is read (the parameter-list encodings `00 02`/`00 03` do not carry ROS 2
//! messages); the writer writes little-endian CDR, as every ROS 2 middleware does.

/// Reads the fields of one CDR message in order.
pub(crate) struct CdrReader<'a> {
    body: &'a [u8],
    pos: usize,
    little_endian: bool,
}

/// Why a message could not be decoded.
pub(crate) type CdrResult<T> = Result<T, String>;

impl<'a> CdrReader<'a> {
    /// Starts after the encapsulation header of `bytes`.
    pub(crate) fn new(bytes: &'a [u8]) -> CdrResult<Self> {
        let (header, body) = bytes
            .split_at_checked(4)
            .ok_or_else(|| format!("{} bytes, shorter than a CDR header", bytes.len()))?;
        let little_endian = match (header[0], header[1]) {
            (0, 0) => false,
            (0, 1) => true,
            (a, b) => {
                return Err(format!(
                    "CDR encapsulation {a:02x} {b:02x}, expected 00 00 or 00 01 (plain CDR)"
                ));
            }
        };
        Ok(Self {
            body,
            pos: 0,
            little_endian,
        })
    }

    fn take(&mut self, n: usize, what: &str) -> CdrResult<&'a [u8]> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&end| end <= self.body.len())
            .ok_or_else(|| {
                format!(
                    "message ends inside {what} ({n} bytes needed at offset {}, {} left)",
                    self.pos,
                    self.body.len() - self.pos.min(self.body.len())
                )
            })?;
        let bytes = &self.body[self.pos..end];
        self.pos = end;
        Ok(bytes)
    }

    fn fixed<const N: usize>(&mut self, what: &str) -> CdrResult<[u8; N]> {
        self.pos = self.pos.next_multiple_of(N);
        let mut bytes = [0; N];
        bytes.copy_from_slice(self.take(N, what)?);
        if self.little_endian == cfg!(target_endian = "big") {
            bytes.reverse();
        }
        Ok(bytes)
    }

    pub(crate) fn u8(&mut self, what: &str) -> CdrResult<u8> {
        Ok(self.take(1, what)?[0])
    }

    pub(crate) fn u32(&mut self, what: &str) -> CdrResult<u32> {
        Ok(u32::from_ne_bytes(self.fixed(what)?))
    }

    pub(crate) fn i32(&mut self, what: &str) -> CdrResult<i32> {
        Ok(i32::from_ne_bytes(self.fixed(what)?))
    }

    pub(crate) fn f64(&mut self, what: &str) -> CdrResult<f64> {
        Ok(f64::from_ne_bytes(self.fixed(what)?))
    }

    /// `N` consecutive `f64`s (a fixed-size array).
    pub(crate) fn f64_array<const N: usize>(&mut self, what: &str) -> CdrResult<[f64; N]> {
        let mut values = [0.0; N];
        for v in &mut values {
            *v = self.f64(what)?;
        }
        Ok(values)
    }

    /// A `u32` count checked against the bytes left (at least `element_size` each).
    fn count(&mut self, element_size: usize, what: &str) -> CdrResult<usize> {
        let n = self.u32(what)? as usize;
        let left = self.body.len() - self.pos;
        if n.saturating_mul(element_size) > left {
            return Err(format!(
                "{what} claims {n} elements but only {left} bytes are left"
            ));
        }
        Ok(n)
    }

    pub(crate) fn string(&mut self, what: &str) -> CdrResult<String> {
        let n = self.count(1, what)?;
        let bytes = self.take(n, what)?;
        let text = bytes.strip_suffix(&[0]).unwrap_or(bytes);
        String::from_utf8(text.to_vec()).map_err(|_| format!("{what} is not UTF-8"))
    }

    /// A `uint8[]` sequence, borrowed.
    pub(crate) fn bytes(&mut self, what: &str) -> CdrResult<&'a [u8]> {
        let n = self.count(1, what)?;
        self.take(n, what)
    }

    /// A `float64[]` sequence.
    pub(crate) fn f64_seq(&mut self, what: &str) -> CdrResult<Vec<f64>> {
        let n = self.count(8, what)?;
        (0..n).map(|_| self.f64(what)).collect()
    }
}

/// Writes a little-endian CDR message field by field.
pub(crate) struct CdrWriter {
    bytes: Vec<u8>,
}

/// Length of the encapsulation header, where alignment counts from.
const HEADER_LEN: usize = 4;

impl CdrWriter {
    pub(crate) fn new() -> Self {
        Self {
            bytes: vec![0, 1, 0, 0],
        }
    }

    fn align(&mut self, n: usize) {
        let body = self.bytes.len() - HEADER_LEN;
        self.bytes.resize(HEADER_LEN + body.next_multiple_of(n), 0);
    }

    pub(crate) fn u32(&mut self, v: u32) {
        self.align(4);
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }

    pub(crate) fn i32(&mut self, v: i32) {
        self.align(4);
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }

    pub(crate) fn f64(&mut self, v: f64) {
        self.align(8);
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }

    /// A string; `text` must not hold NUL (the writer's callers pass fixed names).
    pub(crate) fn string(&mut self, text: &str) {
        self.u32(text.len() as u32 + 1);
        self.bytes.extend_from_slice(text.as_bytes());
        self.bytes.push(0);
    }

    /// A byte, for the tests' messages (the writer's own message has none).
    #[cfg(test)]
    pub(crate) fn u8(&mut self, v: u8) {
        self.bytes.push(v);
    }

    /// A `uint8[]` sequence, for the tests' messages.
    #[cfg(test)]
    pub(crate) fn bytes(&mut self, data: &[u8]) {
        self.u32(data.len() as u32);
        self.bytes.extend_from_slice(data);
    }

    pub(crate) fn finish(self) -> Vec<u8> {
        self.bytes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_written_are_read_back_with_their_alignment() {
        let mut w = CdrWriter::new();
        w.i32(-7);
        w.string("map");
        w.f64(1.25);
        w.u32(3);
        let bytes = w.finish();
        // i32 at 0, string length at 4 and "map\0" at 8..12, f64 aligned to 16, u32 at 24
        assert_eq!(bytes.len(), HEADER_LEN + 28);
        let mut r = CdrReader::new(&bytes).expect("header");
        assert_eq!(r.i32("a"), Ok(-7));
        assert_eq!(r.string("b").as_deref(), Ok("map"));
        assert_eq!(r.f64("c"), Ok(1.25));
        assert_eq!(r.u32("d"), Ok(3));
        assert!(r.u8("past the end").is_err());
    }

    #[test]
    fn big_endian_messages_are_read() {
        let bytes = [0, 0, 0, 0, 0, 0, 1, 2];
        assert_eq!(CdrReader::new(&bytes).and_then(|mut r| r.u32("x")), Ok(258));
    }

    #[test]
    fn hostile_lengths_and_headers_are_errors() {
        assert!(CdrReader::new(&[0, 1]).is_err());
        assert!(CdrReader::new(&[0, 2, 0, 0]).is_err());
        let huge = [0, 1, 0, 0, 0xff, 0xff, 0xff, 0xff, 1, 2];
        let error = CdrReader::new(&huge)
            .and_then(|mut r| r.bytes("data").map(<[u8]>::len))
            .expect_err("a count past the end");
        assert!(error.contains("claims 4294967295 elements"), "{error}");
    }
}
