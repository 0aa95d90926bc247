//! A small reader of NumPy `.npy` arrays (format versions 1–3), as written by the Stereo Plane
//! R-CNN exporter ([ACC22], SPEC §5: `planes.npy`, `descs.npy`).
//!
//! Supported: little-endian (or byte-order-free) `f4`, `f8`, `i4`, `i8` in C order, any
//! shape. Values are converted to `f64`. We wrote our own rather than pulling in a crate:
//! the format is a 10-byte preamble plus a Python-literal header, and the exporter uses only
//! these dtypes, so ~100 lines avoid a dependency that must build offline. Big-endian data,
//! Fortran order, object and structured dtypes are rejected with an error naming the file.

use std::path::Path;

use crate::{IoError, read_bytes};

/// A dense array read from a `.npy` file, values in C (row-major) order.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    /// The shape; empty for a scalar.
    pub shape: Vec<usize>,
    /// `shape.iter().product()` values.
    pub data: Vec<f64>,
}

/// Element types the reader understands.
#[derive(Debug, Clone, Copy)]
enum Dtype {
    F4,
    F8,
    I4,
    I8,
}

impl Dtype {
    fn parse(descr: &str) -> Option<Self> {
        let code = descr.strip_prefix(['<', '|', '=']).unwrap_or(descr);
        match code {
            "f4" => Some(Self::F4),
            "f8" => Some(Self::F8),
            "i4" => Some(Self::I4),
            "i8" => Some(Self::I8),
            _ => None,
        }
    }

    fn size(self) -> usize {
        match self {
            Self::F4 | Self::I4 => 4,
            Self::F8 | Self::I8 => 8,
        }
    }

    fn decode(self, bytes: &[u8]) -> f64 {
        let mut b8 = [0u8; 8];
        b8[..bytes.len().min(8)].copy_from_slice(&bytes[..bytes.len().min(8)]);
        let b4 = [b8[0], b8[1], b8[2], b8[3]];
        match self {
            Self::F4 => f64::from(f32::from_le_bytes(b4)),
            Self::F8 => f64::from_le_bytes(b8),
            Self::I4 => f64::from(i32::from_le_bytes(b4)),
            Self::I8 => i64::from_le_bytes(b8) as f64,
        }
    }
}

/// Reads a `.npy` file.
pub fn read_npy(path: &Path) -> Result<NpyArray, IoError> {
    parse_npy(&read_bytes(path)?, path)
}

/// Parses the bytes of a `.npy` file; `path` names it in errors.
pub fn parse_npy(bytes: &[u8], path: &Path) -> Result<NpyArray, IoError> {
    let bad = |m: String| IoError::invalid(path, m);
    let rest = bytes
        .strip_prefix(b"\x93NUMPY")
        .ok_or_else(|| bad("not a .npy file: expected the magic bytes \\x93NUMPY".into()))?;
    let (major, rest) = rest
        .split_first()
        .and_then(|(&major, r)| r.split_first().map(|(_, r)| (major, r)))
        .ok_or_else(|| bad("truncated .npy preamble".into()))?;
    let (header_len, rest) = match major {
        1 => take(rest, 2).map(|(h, r)| (usize::from(u16::from_le_bytes([h[0], h[1]])), r)),
        2 | 3 => {
            take(rest, 4).map(|(h, r)| (u32::from_le_bytes([h[0], h[1], h[2], h[3]]) as usize, r))
        }
        v => {
            return Err(bad(format!(
                "unsupported .npy format version {v}, expected 1, 2 or 3"
            )));
        }
    }
    .ok_or_else(|| bad("truncated .npy preamble".into()))?;
    let (header, data) = take(rest, header_len).ok_or_else(|| {
        bad(format!(
            "truncated .npy header: expected {header_len} bytes"
        ))
    })?;
    let header =
        std::str::from_utf8(header).map_err(|_| bad("the .npy header is not text".into()))?;
    let (dtype, shape) = parse_header(header).map_err(bad)?;
    let expected = shape
        .iter()
        .try_fold(dtype.size(), |bytes, &side| bytes.checked_mul(side));
    if expected != Some(data.len()) {
        let needs = expected.map_or("more bytes than a usize counts".to_owned(), |e| {
            format!("{e} bytes")
        });
        return Err(bad(format!(
            "shape {shape:?} needs {needs} of data, the file holds {}",
            data.len()
        )));
    }
    let data = data
        .chunks_exact(dtype.size())
        .map(|c| dtype.decode(c))
        .collect();
    Ok(NpyArray { shape, data })
}

/// Splits off the first `n` bytes.
fn take(bytes: &[u8], n: usize) -> Option<(&[u8], &[u8])> {
    (bytes.len() >= n).then(|| bytes.split_at(n))
}

/// The value text after `'key':` in the header dictionary.
fn field<'a>(header: &'a str, key: &str) -> Result<&'a str, String> {
    let pattern = format!("'{key}':");
    let start = header
        .find(&pattern)
        .ok_or_else(|| format!("the .npy header has no '{key}' entry: {header}"))?;
    Ok(header[start + pattern.len()..].trim_start())
}

/// Dtype and shape from the header dictionary.
fn parse_header(header: &str) -> Result<(Dtype, Vec<usize>), String> {
    let descr = field(header, "descr")?;
    let descr = descr
        .strip_prefix('\'')
        .and_then(|d| d.split('\'').next())
        .ok_or_else(|| format!("cannot read the dtype in the .npy header: {header}"))?;
    let dtype = Dtype::parse(descr).ok_or_else(|| {
        format!("unsupported dtype '{descr}': expected little-endian f4, f8, i4 or i8")
    })?;
    if field(header, "fortran_order")?.starts_with("True") {
        return Err("Fortran-order arrays are not supported, expected C order".into());
    }
    let shape = field(header, "shape")?;
    let inner = shape
        .strip_prefix('(')
        .and_then(|s| s.split(')').next())
        .ok_or_else(|| format!("cannot read the shape in the .npy header: {header}"))?;
    let shape = inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.trim_end_matches('L').parse::<usize>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| format!("bad shape ({inner}) in the .npy header: {e}"))?;
    Ok((dtype, shape))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A version-1 `.npy` file with `header` and `data`.
    fn npy(header: &str, data: &[u8]) -> Vec<u8> {
        let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
        bytes.extend((header.len() as u16).to_le_bytes());
        bytes.extend(header.as_bytes());
        bytes.extend(data);
        bytes
    }

    #[test]
    fn shapes_are_checked_against_the_data_without_overflow() {
        let path = Path::new("a.npy");
        let header = "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 1), }";
        let data: Vec<u8> = [1.5f32, -2.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let array = parse_npy(&npy(header, &data), path).expect("valid");
        assert_eq!((array.shape, array.data), (vec![2, 1], vec![1.5, -2.0]));
        // a shape whose byte count wraps a usize (2^62 · 2^2 · 4) must not pass the check
        let huge = "{'descr': '<f4', 'fortran_order': False, 'shape': (4611686018427387904, 4), }";
        let err = parse_npy(&npy(huge, &[]), path).unwrap_err().to_string();
        assert!(
            err.contains("a.npy") && err.contains("more bytes than"),
            "{err}"
        );
        let short = parse_npy(&npy(header, &data[..4]), path)
            .unwrap_err()
            .to_string();
        assert!(short.contains("needs 8 bytes"), "{short}");
    }
}
