//! Map files: a [`LocalizationMap`] on disk, versioned, checksummed and written atomically
//! (ARCHITECTURE "Files").
//!
//! Layout (all integers little-endian):
//!
//! | bytes | content |
//! |---|---|
//! | 0–7 | magic `PLNLCMAP` |
//! | 8–11 | format version (`u32`, currently [`FORMAT_VERSION`]) |
//! | 12–19 | payload length in bytes (`u64`) |
//! | 20–27 | FNV-1a 64-bit hash of the payload (`u64`) |
//! | 28– | payload: postcard encoding of the version's record types |
//!
//! The payload holds plain records ([`SegmentRecord`] and friends) rather than the library's
//! types, so the library can change its in-memory layout without breaking old files; every
//! field of a segment (statistics, plane, hull outline, points, histogram, image area, mask)
//! and of its views round-trips exactly. Reading checks, in this order: size of the header,
//! magic, version (newer versions are refused with an "upgrade" message), payload length
//! (truncated or trailing bytes), checksum (corruption), decoding, and the geometry's sanity
//! (finite values, unit normals, hulls with at least three vertices).
//!
//! FNV-1a instead of CRC-32: a few lines with no dependency, and equally good at catching
//! accidental corruption (it is not meant to resist tampering).

use std::path::Path;

use geo::{LineString, Polygon};
use nalgebra::{Point3, Vector3};
use planeloc::extract::descriptor::ColorHistogram;
use planeloc::geometry::polygon::SegmentHull;
use planeloc::map::views::SegmentView;
use planeloc::map::{LocalizationMap, MapSegment};
use planeloc::segment::{PixelMask, PixelRun, Segment};
use planeloc::{Plane, PointStats, Pose};
use serde::{Deserialize, Serialize};

use crate::IoError;
use crate::atomic::write_atomic;

/// The eight bytes every map file starts with.
pub const MAGIC: [u8; 8] = *b"PLNLCMAP";
/// The format version this build writes and the newest it reads.
pub const FORMAT_VERSION: u32 = 1;
/// Size of the fixed header in bytes.
pub const HEADER_BYTES: usize = 28;

/// Which mapping pipeline produced a map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum MapKind {
    /// The PlaneLoc merged map ([RAS19]).
    Merged,
    /// The PlaneLoc2 view map ([ACC22]).
    Views,
}

impl MapKind {
    /// The CLI name of the method: `planeloc` or `planeloc2`.
    pub fn method_name(self) -> &'static str {
        match self {
            MapKind::Merged => "planeloc",
            MapKind::Views => "planeloc2",
        }
    }
}

/// A map with what produced it.
#[derive(Debug, Clone, PartialEq)]
pub struct MapFile {
    /// The producing pipeline.
    pub kind: MapKind,
    /// Free text describing the source (dataset, frames, configuration).
    pub description: String,
    /// The map, in the world frame.
    pub map: LocalizationMap,
}

/// Version-1 payload.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapRecord {
    /// Producing pipeline.
    pub kind: MapKind,
    /// Source description.
    pub description: String,
    /// Segments.
    pub segments: Vec<SegmentRecord>,
}

/// One map segment on disk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentRecord {
    /// Segment id.
    pub id: u32,
    /// Aggregate geometry.
    pub geometry: GeometryRecord,
    /// Views (PlaneLoc2 maps).
    pub views: Vec<ViewRecord>,
}

/// One view on disk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ViewRecord {
    /// The view's geometry.
    pub geometry: GeometryRecord,
    /// Observation pose in the map frame.
    pub t_map_cam: Pose,
    /// Observation time in seconds.
    pub timestamp: f64,
}

/// A [`Segment`] as plain data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GeometryRecord {
    /// Point statistics.
    pub stats: PointStats,
    /// Plane.
    pub plane: Plane,
    /// The hull's plane (defines the 2-D coordinates of the outline).
    pub hull_plane: Plane,
    /// Hull outline in the hull plane's coordinates.
    pub hull_outline: Vec<[f64; 2]>,
    /// Voxel-filtered points.
    pub points: Vec<[f64; 3]>,
    /// Number of hue bins of the histogram.
    pub hue_bins: u32,
    /// Histogram values.
    pub histogram: Vec<f64>,
    /// Image area in pixels.
    pub image_area_px: u32,
    /// Mask image width.
    pub mask_width: u32,
    /// Mask image height.
    pub mask_height: u32,
    /// Mask runs `[y, x_start, len]`.
    pub mask_runs: Vec<[u32; 3]>,
}

impl GeometryRecord {
    /// The record of a segment.
    pub fn from_segment(s: &Segment) -> Self {
        Self {
            stats: s.stats,
            plane: s.plane,
            hull_plane: s.hull.plane,
            hull_outline: s
                .hull
                .polygon
                .exterior()
                .0
                .iter()
                .map(|c| [c.x, c.y])
                .collect(),
            points: s.points.iter().map(|p| [p.x, p.y, p.z]).collect(),
            hue_bins: s.histogram.hue_bins,
            histogram: s.histogram.values.clone(),
            image_area_px: s.image_area_px,
            mask_width: s.mask.width,
            mask_height: s.mask.height,
            mask_runs: s
                .mask
                .runs
                .iter()
                .map(|r| [r.y, r.x_start, r.len])
                .collect(),
        }
    }

    /// The segment back, after checking its geometry; `what` names it in errors.
    fn to_segment(&self, path: &Path, what: &str) -> Result<Segment, IoError> {
        let invalid = |message: String| IoError::Invalid {
            path: path.to_path_buf(),
            message: format!("{what}: {message}"),
        };
        check_plane(&self.plane).map_err(|m| invalid(format!("plane {m}")))?;
        check_plane(&self.hull_plane).map_err(|m| invalid(format!("hull plane {m}")))?;
        let finite_stats = self.stats.n.is_finite()
            && self.stats.n >= 0.0
            && self
                .stats
                .mean
                .iter()
                .chain(self.stats.scatter.iter())
                .all(|v| v.is_finite());
        if !finite_stats {
            return Err(invalid("point statistics are not finite".into()));
        }
        if self.hull_outline.len() < 3 {
            return Err(invalid(format!(
                "hull has {} vertices, expected at least 3",
                self.hull_outline.len()
            )));
        }
        let all_finite = self.hull_outline.iter().flatten().all(|v| v.is_finite())
            && self.points.iter().flatten().all(|v| v.is_finite());
        if !all_finite {
            return Err(invalid(
                "hull or points contain non-finite coordinates".into(),
            ));
        }
        let outline: Vec<(f64, f64)> = self.hull_outline.iter().map(|c| (c[0], c[1])).collect();
        Ok(Segment {
            stats: self.stats,
            plane: self.plane,
            hull: SegmentHull {
                plane: self.hull_plane,
                polygon: Polygon::new(LineString::from(outline), vec![]),
            },
            points: self
                .points
                .iter()
                .map(|p| Point3::new(p[0], p[1], p[2]))
                .collect(),
            histogram: ColorHistogram {
                hue_bins: self.hue_bins,
                values: self.histogram.clone(),
            },
            image_area_px: self.image_area_px,
            mask: PixelMask {
                width: self.mask_width,
                height: self.mask_height,
                runs: self
                    .mask_runs
                    .iter()
                    .map(|r| PixelRun {
                        y: r[0],
                        x_start: r[1],
                        len: r[2],
                    })
                    .collect(),
            },
        })
    }
}

/// `Err` with the reason if a stored plane is not finite with a unit normal.
fn check_plane(plane: &Plane) -> Result<(), String> {
    let n: &Vector3<f64> = plane.normal.as_ref();
    if !(n.iter().all(|v| v.is_finite()) && plane.d.is_finite()) {
        return Err("is not finite".into());
    }
    if (n.norm() - 1.0).abs() > 1e-6 {
        return Err(format!("normal has length {}, expected 1", n.norm()));
    }
    Ok(())
}

/// FNV-1a, 64 bits.
fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The file's bytes for `map`.
pub fn encode_map(map: &MapFile) -> Result<Vec<u8>, postcard::Error> {
    let record = MapRecord {
        kind: map.kind,
        description: map.description.clone(),
        segments: map
            .map
            .segments
            .iter()
            .map(|s| SegmentRecord {
                id: s.id,
                geometry: GeometryRecord::from_segment(&s.segment),
                views: s
                    .views
                    .iter()
                    .map(|v| ViewRecord {
                        geometry: GeometryRecord::from_segment(&v.segment),
                        t_map_cam: v.t_map_cam,
                        timestamp: v.timestamp,
                    })
                    .collect(),
            })
            .collect(),
    };
    let payload = postcard::to_allocvec(&record)?;
    let mut bytes = Vec::with_capacity(HEADER_BYTES + payload.len());
    bytes.extend_from_slice(&MAGIC);
    bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&fnv1a64(&payload).to_le_bytes());
    bytes.extend_from_slice(&payload);
    Ok(bytes)
}

/// The `N` header bytes at `at` (zeros past the end; the caller checked the header's length).
fn header_bytes<const N: usize>(bytes: &[u8], at: usize) -> [u8; N] {
    let mut b = [0u8; N];
    if let Some(s) = bytes.get(at..at + N) {
        b.copy_from_slice(s);
    }
    b
}

/// Parses a map file's bytes; `path` names the file in errors.
pub fn decode_map(bytes: &[u8], path: &Path) -> Result<MapFile, IoError> {
    let invalid = |message: String| IoError::Invalid {
        path: path.to_path_buf(),
        message,
    };
    if bytes.len() < HEADER_BYTES {
        return Err(invalid(format!(
            "truncated map file: {} bytes, expected at least the {HEADER_BYTES}-byte header",
            bytes.len()
        )));
    }
    if bytes.get(..8) != Some(&MAGIC[..]) {
        return Err(invalid(
            "not a planeloc map file (expected the magic bytes \"PLNLCMAP\")".into(),
        ));
    }
    let version = u32::from_le_bytes(header_bytes(bytes, 8));
    if version > FORMAT_VERSION {
        return Err(invalid(format!(
            "map format version {version} is newer than this build reads \
             (up to {FORMAT_VERSION}); upgrade planeloc"
        )));
    }
    if version == 0 {
        return Err(invalid(
            "map format version 0 does not exist; expected 1".into(),
        ));
    }
    let length = u64::from_le_bytes(header_bytes(bytes, 12));
    let payload = bytes.get(HEADER_BYTES..).unwrap_or_default();
    if payload.len() as u64 != length {
        let kind = if (payload.len() as u64) < length {
            "truncated"
        } else {
            "has trailing bytes"
        };
        return Err(invalid(format!(
            "map file {kind}: payload is {} bytes, the header says {length}",
            payload.len()
        )));
    }
    let stored = u64::from_le_bytes(header_bytes(bytes, 20));
    let actual = fnv1a64(payload);
    if stored != actual {
        return Err(invalid(format!(
            "map file is corrupted: checksum {actual:016x} does not match the stored {stored:016x}"
        )));
    }
    let record: MapRecord = postcard::from_bytes(payload).map_err(|e| {
        invalid(format!(
            "map payload cannot be decoded ({e}); the file is damaged"
        ))
    })?;
    let segments = record
        .segments
        .iter()
        .map(|s| decode_segment(s, path))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(MapFile {
        kind: record.kind,
        description: record.description,
        map: LocalizationMap { segments },
    })
}

fn decode_segment(s: &SegmentRecord, path: &Path) -> Result<MapSegment, IoError> {
    let segment = s.geometry.to_segment(path, &format!("segment {}", s.id))?;
    let views = s
        .views
        .iter()
        .enumerate()
        .map(|(k, v)| {
            let what = format!("segment {} view {k}", s.id);
            let q = v.t_map_cam.rotation.into_inner();
            let mut values = q.coords.iter().chain(v.t_map_cam.translation.vector.iter());
            if !(values.all(|c| c.is_finite()) && (q.norm() - 1.0).abs() < 1e-6) {
                return Err(IoError::Invalid {
                    path: path.to_path_buf(),
                    message: format!("{what}: observation pose is not a finite rigid transform"),
                });
            }
            Ok(SegmentView {
                segment: v.geometry.to_segment(path, &what)?,
                t_map_cam: v.t_map_cam,
                timestamp: v.timestamp,
            })
        })
        .collect::<Result<Vec<_>, IoError>>()?;
    Ok(MapSegment {
        id: s.id,
        segment,
        views,
    })
}

/// Writes `map` to `path` atomically.
pub fn write_map(path: &Path, map: &MapFile) -> Result<(), IoError> {
    let bytes = encode_map(map).map_err(|e| IoError::Invalid {
        path: path.to_path_buf(),
        message: format!("cannot encode the map: {e}"),
    })?;
    write_atomic(path, &bytes)
}

/// Reads a map file.
pub fn read_map(path: &Path) -> Result<MapFile, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::Os {
        path: path.to_path_buf(),
        action: "read",
        source: e,
    })?;
    decode_map(&bytes, path)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use nalgebra::{Translation3, Unit, UnitQuaternion};

    /// A small hand-built segment on the plane z = `z`.
    pub(crate) fn square_segment(z: f64, side: f64) -> Segment {
        let points: Vec<Point3<f64>> = (0..=10)
            .flat_map(|i| {
                (0..=10)
                    .map(move |j| Point3::new(i as f64 * side / 10.0, j as f64 * side / 10.0, z))
            })
            .collect();
        let plane = Plane::new(Vector3::z_axis(), z);
        Segment {
            stats: PointStats::from_points(&points),
            plane,
            hull: SegmentHull::from_points(&plane, &points, 0.0, side, 0.0).expect("hull"),
            points,
            histogram: ColorHistogram {
                hue_bins: 2,
                values: vec![0.25, 0.75, 1.0, 0.0],
            },
            image_area_px: 1234,
            mask: PixelMask::from_indices(8, 8, &[1, 2, 3, 9, 40]),
        }
    }

    pub(crate) fn sample_map() -> MapFile {
        let view = SegmentView {
            segment: square_segment(1.0, 0.5),
            t_map_cam: Pose::from_parts(
                Translation3::new(0.1, 0.2, -0.3),
                UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
            ),
            timestamp: 12.5,
        };
        MapFile {
            kind: MapKind::Views,
            description: "test".into(),
            map: LocalizationMap {
                segments: vec![
                    MapSegment {
                        id: 3,
                        segment: square_segment(1.0, 0.5),
                        views: vec![view],
                    },
                    MapSegment {
                        id: 7,
                        segment: square_segment(-2.0, 1.0),
                        views: vec![],
                    },
                ],
            },
        }
    }

    fn path() -> &'static Path {
        Path::new("test.plmap")
    }

    fn message(result: Result<MapFile, IoError>) -> String {
        match result {
            Ok(_) => panic!("expected an error"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn round_trip_is_exact() {
        let map = sample_map();
        let bytes = encode_map(&map).unwrap();
        let back = decode_map(&bytes, path()).unwrap();
        assert_eq!(back, map);
    }

    #[test]
    fn written_file_reads_back() {
        let dir = std::env::temp_dir().join(format!("planeloc-map-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("map.plmap");
        write_map(&file, &sample_map()).unwrap();
        assert_eq!(read_map(&file).unwrap(), sample_map());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn truncated_file_is_refused() {
        let bytes = encode_map(&sample_map()).unwrap();
        let short = message(decode_map(&bytes[..bytes.len() - 5], path()));
        assert!(
            short.contains("truncated") && short.contains("test.plmap"),
            "{short}"
        );
        let header_only = message(decode_map(&bytes[..10], path()));
        assert!(header_only.contains("truncated"), "{header_only}");
    }

    #[test]
    fn corrupted_payload_is_refused() {
        let mut bytes = encode_map(&sample_map()).unwrap();
        let middle = HEADER_BYTES + (bytes.len() - HEADER_BYTES) / 2;
        bytes[middle] ^= 0x40;
        let m = message(decode_map(&bytes, path()));
        assert!(m.contains("corrupted"), "{m}");
    }

    #[test]
    fn future_version_and_foreign_files_are_refused() {
        let mut bytes = encode_map(&sample_map()).unwrap();
        bytes[8..12].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
        let m = message(decode_map(&bytes, path()));
        assert!(m.contains("newer") && m.contains("upgrade"), "{m}");
        let png = b"\x89PNG\r\n\x1a\n0000000000000000000000000000";
        let m = message(decode_map(png, path()));
        assert!(m.contains("not a planeloc map file"), "{m}");
    }

    #[test]
    fn invalid_geometry_is_refused_even_with_a_valid_checksum() {
        let mut map = sample_map();
        map.map.segments[1].segment.plane.normal = Unit::new_unchecked(Vector3::new(0.0, 0.0, 2.0));
        let bytes = encode_map(&map).unwrap();
        let m = message(decode_map(&bytes, path()));
        assert!(m.contains("segment 7") && m.contains("length 2"), "{m}");
    }
}
