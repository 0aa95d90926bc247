//! Image files: colour images (PNG or JPEG, decoded to 8-bit RGB) and 16-bit single-channel
//! PNGs for depth (TUM convention: metres = value / scale, 0 = no reading) and plane labels.
//!
//! Depth encoding rounds to the nearest step of `1/scale` metres; readings that are invalid
//! (`0`, negative, non-finite) or beyond the 16-bit range (`65535/scale`, 13.1 m at scale
//! 5000) are written as 0 = no reading rather than clamped to a wrong depth.

use std::io::Cursor;
use std::path::Path;

use image::{DynamicImage, ImageBuffer, ImageFormat, Luma, Rgb};
use planeloc::{DepthImage, Image, RgbImage};

use crate::{IoError, read_bytes};

/// Decodes an image file of any supported format, naming the file on failure.
fn decode(path: &Path) -> Result<DynamicImage, IoError> {
    let bytes = read_bytes(path)?;
    image::load_from_memory(&bytes)
        .map_err(|e| IoError::invalid(path, format!("cannot decode image: {e}")))
}

/// Reads a colour image (PNG or JPEG); grey or RGBA images are converted to RGB.
pub fn read_rgb(path: &Path) -> Result<RgbImage, IoError> {
    let rgb = decode(path)?.into_rgb8();
    let (width, height) = rgb.dimensions();
    let data = rgb.pixels().map(|p| p.0).collect();
    Ok(Image {
        width,
        height,
        data,
    })
}

/// Reads a 16-bit single-channel PNG (depth or labels); any other pixel format is an error.
pub fn read_u16(path: &Path) -> Result<Image<u16>, IoError> {
    match decode(path)? {
        DynamicImage::ImageLuma16(buf) => {
            let (width, height) = buf.dimensions();
            Ok(Image {
                width,
                height,
                data: buf.into_raw(),
            })
        }
        other => Err(IoError::invalid(
            path,
            format!(
                "expected a 16-bit single-channel PNG, found pixel format {:?}",
                other.color()
            ),
        )),
    }
}

/// Checks that `data` holds `width × height` pixels.
fn check_len<T>(image: &Image<T>, path: &Path) -> Result<(), IoError> {
    if image.data.len() == image.width as usize * image.height as usize {
        Ok(())
    } else {
        Err(IoError::invalid(
            path,
            format!(
                "image of {}x{} pixels holds {} values",
                image.width,
                image.height,
                image.data.len()
            ),
        ))
    }
}

/// Encodes a decoded image as PNG bytes.
fn encode_png(image: DynamicImage, path: &Path) -> Result<Vec<u8>, IoError> {
    let mut bytes = Vec::new();
    image
        .write_to(&mut Cursor::new(&mut bytes), ImageFormat::Png)
        .map_err(|e| IoError::invalid(path, format!("cannot encode PNG: {e}")))?;
    Ok(bytes)
}

/// Encodes an RGB image as PNG; `path` names the destination in errors.
pub fn encode_rgb_png(image: &RgbImage, path: &Path) -> Result<Vec<u8>, IoError> {
    check_len(image, path)?;
    let raw: Vec<u8> = image.data.iter().flatten().copied().collect();
    let buf = ImageBuffer::<Rgb<u8>, _>::from_raw(image.width, image.height, raw)
        .ok_or_else(|| IoError::invalid(path, "RGB buffer does not match the image size"))?;
    encode_png(DynamicImage::ImageRgb8(buf), path)
}

/// Encodes a 16-bit single-channel image as PNG; `path` names the destination in errors.
pub fn encode_u16_png(image: &Image<u16>, path: &Path) -> Result<Vec<u8>, IoError> {
    check_len(image, path)?;
    let buf = ImageBuffer::<Luma<u16>, _>::from_raw(image.width, image.height, image.data.clone())
        .ok_or_else(|| IoError::invalid(path, "16-bit buffer does not match the image size"))?;
    encode_png(DynamicImage::ImageLuma16(buf), path)
}

/// Depth in metres to 16-bit steps of `1/scale` metres; see the module doc for invalid values.
pub fn depth_to_u16(depth: &DepthImage, scale: f64) -> Image<u16> {
    let data = depth
        .data
        .iter()
        .map(|&z| {
            let steps = (f64::from(z) * scale).round();
            if steps.is_finite() && steps >= 1.0 && steps <= f64::from(u16::MAX) {
                steps as u16
            } else {
                0
            }
        })
        .collect();
    Image {
        width: depth.width,
        height: depth.height,
        data,
    }
}

/// 16-bit depth steps to metres (`value / scale`; 0 stays 0 = no reading).
pub fn u16_to_depth(raw: &Image<u16>, scale: f64) -> DepthImage {
    Image {
        width: raw.width,
        height: raw.height,
        data: raw
            .data
            .iter()
            .map(|&v| (f64::from(v) / scale) as f32)
            .collect(),
    }
}

/// Fails unless `image` is `width × height`; `what` describes the expectation's source.
pub(crate) fn check_size<T>(
    image: &Image<T>,
    width: u32,
    height: u32,
    path: &Path,
    what: &str,
) -> Result<(), IoError> {
    if image.width == width && image.height == height {
        Ok(())
    } else {
        Err(IoError::invalid(
            path,
            format!(
                "image is {}x{}, expected {width}x{height} ({what})",
                image.width, image.height
            ),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_round_trips_within_half_a_step_and_maps_invalid_to_zero() {
        let depth = Image {
            width: 3,
            height: 2,
            data: vec![1.23456, 0.0, f32::NAN, -1.0, 20.0, 0.0002],
        };
        let raw = depth_to_u16(&depth, 5000.0);
        assert_eq!(raw.data, vec![6173, 0, 0, 0, 0, 1]);
        let back = u16_to_depth(&raw, 5000.0);
        assert!((back.data[0] - 1.23456).abs() <= 0.5 / 5000.0 + 1e-6);
        assert_eq!(back.data[1], 0.0);
    }

    #[test]
    fn png_encoders_round_trip_and_reject_inconsistent_buffers() {
        let dir = std::env::temp_dir().join(format!("planeloc-io-images-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let rgb = Image {
            width: 2,
            height: 1,
            data: vec![[1, 2, 3], [250, 128, 0]],
        };
        let p = dir.join("rgb.png");
        std::fs::write(&p, encode_rgb_png(&rgb, &p).unwrap()).unwrap();
        assert_eq!(read_rgb(&p).unwrap(), rgb);
        let labels = Image {
            width: 1,
            height: 2,
            data: vec![0u16, 65535],
        };
        let q = dir.join("labels.png");
        std::fs::write(&q, encode_u16_png(&labels, &q).unwrap()).unwrap();
        assert_eq!(read_u16(&q).unwrap(), labels);
        // An 8-bit PNG where 16 bits are expected names the file and the found format.
        let err = read_u16(&p).unwrap_err().to_string();
        assert!(err.contains("rgb.png") && err.contains("16-bit"), "{err}");
        let bad = Image {
            width: 2,
            height: 2,
            data: vec![0u16; 3],
        };
        assert!(encode_u16_png(&bad, &q).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
