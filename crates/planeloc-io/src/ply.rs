//! Coloured point clouds as PLY files (binary little-endian, `x y z` float, `red green blue`
//! uchar), written atomically with [`crate::atomic::write_atomic`].
//!
//! Used to export extracted segments (`planeloc segment`) and maps for viewing in MeshLab,
//! CloudCompare or Open3D. Coordinates are stored as 32-bit floats, which is what those
//! viewers expect; this is an export format, not a lossless one.

use std::path::Path;

use nalgebra::Point3;

use crate::IoError;
use crate::atomic::write_atomic;

/// One point with an 8-bit RGB colour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColoredPoint {
    /// Position.
    pub position: Point3<f64>,
    /// Colour `[r, g, b]`.
    pub color: [u8; 3],
}

/// Bytes per vertex: three `f32` and three `u8`.
const VERTEX_BYTES: usize = 3 * 4 + 3;

/// The PLY file for `points` as bytes.
pub fn ply_bytes(points: &[ColoredPoint]) -> Vec<u8> {
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment written by planeloc\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
        points.len()
    );
    let mut bytes = Vec::with_capacity(header.len() + points.len() * VERTEX_BYTES);
    bytes.extend_from_slice(header.as_bytes());
    for p in points {
        for c in p.position.iter() {
            bytes.extend_from_slice(&(*c as f32).to_le_bytes());
        }
        bytes.extend_from_slice(&p.color);
    }
    bytes
}

/// Writes `points` as a binary PLY file at `path`, atomically.
pub fn write_ply(path: &Path, points: &[ColoredPoint]) -> Result<(), IoError> {
    write_atomic(path, &ply_bytes(points))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_matches_header() {
        let points = [
            ColoredPoint {
                position: Point3::new(1.0, -2.0, 0.5),
                color: [255, 0, 7],
            },
            ColoredPoint {
                position: Point3::new(0.25, 0.0, 3.0),
                color: [1, 2, 3],
            },
        ];
        let bytes = ply_bytes(&points);
        let marker = b"end_header\n";
        let body_at = bytes
            .windows(marker.len())
            .position(|w| w == marker)
            .map(|p| p + marker.len())
            .unwrap();
        let header = std::str::from_utf8(&bytes[..body_at]).unwrap();
        assert!(header.starts_with("ply\nformat binary_little_endian 1.0\n"));
        assert!(header.contains("element vertex 2\n"));
        let body = &bytes[body_at..];
        assert_eq!(body.len(), 2 * VERTEX_BYTES);
        let f = |k: usize| f32::from_le_bytes(body[k..k + 4].try_into().unwrap());
        assert_eq!((f(0), f(4), f(8)), (1.0, -2.0, 0.5));
        assert_eq!(&body[12..15], &[255, 0, 7]);
        assert_eq!(f(VERTEX_BYTES + 8), 3.0);
        assert_eq!(&body[VERTEX_BYTES + 12..], &[1, 2, 3]);
    }

    #[test]
    fn writes_file_atomically_and_reports_bad_paths() {
        let dir = std::env::temp_dir().join(format!("planeloc-ply-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("cloud.ply");
        write_ply(&path, &[]).unwrap();
        let written = std::fs::read(&path).unwrap();
        assert_eq!(written, ply_bytes(&[]));
        let bad = dir.join("missing-folder").join("cloud.ply");
        let err = write_ply(&bad, &[]).unwrap_err();
        assert!(err.to_string().contains("missing-folder"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
