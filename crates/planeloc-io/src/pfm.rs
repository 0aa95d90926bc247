//! Greyscale PFM ("Portable Float Map") images as used by the Middlebury stereo benchmark.
//!
//! Layout: the header `Pf`, `width height` and a scale whose sign gives the byte order
//! (negative: little endian, positive: big endian), each followed by one whitespace
//! character, then `width × height` `f32` values with rows stored **bottom to top**. The
//! returned [`Image`] is row-major top to bottom like every other image in planeloc, so the
//! rows are flipped on read and on write. Non-finite values (Middlebury's `inf` = no ground
//! truth) are kept as they are. Colour PFM (`PF`) is refused: disparity maps are single
//! channel. The scale's magnitude is ignored on read and written as 1.

use std::path::Path;

use planeloc::Image;

use crate::atomic::write_atomic;
use crate::{IoError, MAX_IMAGE_SIDE, read_bytes};

/// Reads a greyscale PFM file (module doc).
pub fn read_pfm(path: &Path) -> Result<Image<f32>, IoError> {
    decode_pfm(&read_bytes(path)?, path)
}

/// Writes a greyscale PFM file, little endian, atomically.
pub fn write_pfm(image: &Image<f32>, path: &Path) -> Result<(), IoError> {
    write_atomic(path, &encode_pfm(image, path)?)
}

/// Encodes an image as little-endian greyscale PFM; `path` names the destination in errors.
pub fn encode_pfm(image: &Image<f32>, path: &Path) -> Result<Vec<u8>, IoError> {
    let w = image.width as usize;
    if image.data.len() != w * image.height as usize {
        return Err(IoError::invalid(
            path,
            format!(
                "image holds {} values, expected {}x{}",
                image.data.len(),
                image.width,
                image.height
            ),
        ));
    }
    let mut bytes = format!("Pf\n{} {}\n-1\n", image.width, image.height).into_bytes();
    for row in image.data.chunks(w.max(1)).rev() {
        row.iter().for_each(|v| bytes.extend(v.to_le_bytes()));
    }
    Ok(bytes)
}

/// Decodes greyscale PFM bytes; `path` names the source in errors.
pub fn decode_pfm(bytes: &[u8], path: &Path) -> Result<Image<f32>, IoError> {
    let mut rest = bytes;
    let magic = header_token(&mut rest, path, "the magic `Pf`")?;
    if magic != "Pf" {
        return Err(IoError::invalid(
            path,
            format!("PFM magic is {magic:?}, expected \"Pf\" (greyscale float map)"),
        ));
    }
    let width = dimension(&header_token(&mut rest, path, "the width")?, path, "width")?;
    let height = dimension(
        &header_token(&mut rest, path, "the height")?,
        path,
        "height",
    )?;
    let scale_text = header_token(&mut rest, path, "the scale")?;
    let scale: f32 = scale_text
        .parse()
        .ok()
        .filter(|s: &f32| s.is_finite() && *s != 0.0)
        .ok_or_else(|| {
            IoError::invalid(
                path,
                format!("PFM scale is {scale_text:?}, expected a non-zero number"),
            )
        })?;
    let (w, h) = (width as usize, height as usize);
    // both sides are at most MAX_IMAGE_SIDE, so w · h · 4 ≤ 2^32 fits a 64-bit usize
    if rest.len() != w * h * 4 {
        return Err(IoError::invalid(
            path,
            format!(
                "PFM data holds {} bytes, expected {width}x{height}x4 = {}",
                rest.len(),
                w * h * 4
            ),
        ));
    }
    let value = |c: &[u8]| {
        let b = [c[0], c[1], c[2], c[3]];
        if scale < 0.0 {
            f32::from_le_bytes(b)
        } else {
            f32::from_be_bytes(b)
        }
    };
    let mut data = Vec::with_capacity(w * h);
    for row in rest.chunks_exact(w * 4).rev() {
        data.extend(row.chunks_exact(4).map(value));
    }
    Ok(Image {
        width,
        height,
        data,
    })
}

/// The next whitespace-terminated header token; consumes exactly one whitespace after it.
fn header_token(rest: &mut &[u8], path: &Path, what: &str) -> Result<String, IoError> {
    let start = rest
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .unwrap_or(rest.len());
    let body = &rest[start..];
    let end = body
        .iter()
        .position(|b| b.is_ascii_whitespace())
        .ok_or_else(|| IoError::invalid(path, format!("PFM header ends before {what}")))?;
    let token = String::from_utf8_lossy(&body[..end]).into_owned();
    *rest = &body[end + 1..];
    Ok(token)
}

fn dimension(token: &str, path: &Path, what: &str) -> Result<u32, IoError> {
    token
        .parse()
        .ok()
        .filter(|&v| v > 0 && v <= MAX_IMAGE_SIDE)
        .ok_or_else(|| {
            IoError::invalid(
                path,
                format!("PFM {what} is {token:?}, expected an integer from 1 to {MAX_IMAGE_SIDE}"),
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_keeps_values_rows_and_inf() {
        let image = Image {
            width: 3,
            height: 2,
            data: vec![1.0, 2.5, f32::INFINITY, -4.0, 0.0, 7.25],
        };
        let path = Path::new("d.pfm");
        let bytes = encode_pfm(&image, path).unwrap();
        assert!(bytes.starts_with(b"Pf\n3 2\n-1\n"));
        // Bottom row first on disk.
        assert_eq!(&bytes[10..14], &(-4.0f32).to_le_bytes());
        assert_eq!(decode_pfm(&bytes, path).unwrap(), image);
    }

    #[test]
    fn big_endian_is_read() {
        let mut bytes = b"Pf\n1 2\n1.0\n".to_vec();
        bytes.extend(3.0f32.to_be_bytes());
        bytes.extend(5.0f32.to_be_bytes());
        let image = decode_pfm(&bytes, Path::new("b.pfm")).unwrap();
        assert_eq!(image.data, vec![5.0, 3.0]);
    }

    #[test]
    fn bad_files_name_the_problem() {
        let path = Path::new("x.pfm");
        let err = decode_pfm(b"PF\n1 1\n-1\n0000", path).unwrap_err();
        assert!(err.to_string().contains("x.pfm") && err.to_string().contains("magic"));
        let err = decode_pfm(b"Pf\n2 1\n-1\n0000", path).unwrap_err();
        assert!(err.to_string().contains("expected 2x1x4"), "{err}");
        let err = decode_pfm(b"Pf\n2 1\n0\n", path).unwrap_err();
        assert!(err.to_string().contains("scale"), "{err}");
        assert!(decode_pfm(b"Pf\n2", path).is_err());
        // a 27-byte header claiming 2^31 × 2^31 pixels: refused, not overflowed
        let err = decode_pfm(b"Pf\n2147483648 2147483648\n-1\n", path).unwrap_err();
        assert!(err.to_string().contains("width"), "{err}");
        let err = decode_pfm(b"Pf\n32768 32768\n-1\n", path).unwrap_err();
        assert!(err.to_string().contains("expected 32768x32768x4"), "{err}");
    }
}
