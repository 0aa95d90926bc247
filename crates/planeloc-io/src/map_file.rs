//! Map files: a [`LocalizationMap`] on disk, versioned, checksummed and written atomically
//! (ARCHITECTURE "Files").
//!
//! Layout (all integers little-endian):
//!
//! | bytes | content |
//! |---|---|
//! | 0–7 | magic `PLNLCMAP` |
//! | 8–11 | format version (`u32`, currently [`FORMAT_VERSION`]; 1 to 3 are still read) |
//! | 12–19 | payload length in bytes (`u64`) |
//! | 20–27 | FNV-1a 64-bit hash of the payload (`u64`) |
//! | 28– | payload: postcard encoding of the version's record types |
//!
//! Versions: 1 is a [`MapRecord`] with `f64` points, 2 the same with `f32` points, 3 a
//! [`MapRecordV3`]: version 2's record followed by the map's gravity direction, when it was
//! measured ([`planeloc::gravity`]), 4 a [`MapRecordV4`]: version 3's record followed by the
//! learned descriptor of every segment and view ([`planeloc::learned`]), or none. Files of
//! versions 1 and 2 read as maps without gravity, files before version 4 as maps without
//! learned descriptors.
//!
//! The payload holds plain records ([`SegmentRecord`] and friends) rather than the library's
//! types, so the library can change its in-memory layout without breaking old files; every
//! field of a segment (statistics, plane, hull outline, points, histogram, image area, mask,
//! learned descriptor)
//! and of its views round-trips exactly. Reading checks, in this order: size of the header,
//! magic, version (newer versions are refused with an "upgrade" message), payload length
//! (truncated or trailing bytes), checksum (corruption), decoding, and the geometry's sanity
//! (finite values, unit normals, hulls with at least three vertices). A count in the payload is
//! never trusted for allocation: serde pre-allocates at most 1 MiB per sequence and grows only
//! with what the payload really holds, so a small file claiming 10⁹ segments fails at its end
//! (`planeloc-io/tests/hostile_readers.rs`).
//!
//! Points are stored as `f32` since version 2 (version 1 stored `f64` and is still read). The
//! points are the voxel-filtered samples of a surface on a 1 cm grid ([RAS19] §3.2), used for
//! the density and overlap checks; `f32` keeps about 1 µm within 10 m of the origin, four orders
//! of magnitude below the grid, and halves the bulk of the file. A point therefore reads back as
//! its nearest `f32` ([`as_stored`] gives that map), and a map read from a file round-trips
//! exactly from then on. Everything else (statistics, planes, hulls, histograms, poses) stays
//! `f64`: the statistics carry the aggregated geometry and are small. The stored grid is not
//! coarsened: [RAS19] §3.2 and [ACC22] §V filter the map's points with the same 1 cm voxel grid
//! the checks are tuned to, so a coarser file would change localization results.
//!
//! FNV-1a instead of CRC-32: a few lines with no dependency, and equally good at catching
//! accidental corruption (it is not meant to resist tampering).

use std::path::Path;

use geo::{LineString, Polygon};
use nalgebra::{Point3, Unit, Vector3};
use planeloc::extract::descriptor::ColorHistogram;
use planeloc::geometry::polygon::SegmentHull;
use planeloc::gravity::Gravity;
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
pub const FORMAT_VERSION: u32 = 4;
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

/// The payload; `C` is the stored point coordinate: `f32` since version 2, `f64` in version 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapRecord<C = f32> {
    /// Producing pipeline.
    pub kind: MapKind,
    /// Source description.
    pub description: String,
    /// Segments.
    pub segments: Vec<SegmentRecord<C>>,
}

/// The payload since version 3: the segments and the map's gravity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapRecordV3 {
    /// Everything version 2 stored.
    pub map: MapRecord,
    /// Gravity in the map frame, when measured.
    pub gravity: Option<GravityRecord>,
}

/// The payload since version 4: version 3's and the learned descriptors, one entry per
/// segment and view in file order (each segment, then its views).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapRecordV4 {
    /// Everything version 3 stored.
    pub map: MapRecordV3,
    /// The descriptors.
    pub descriptors: Vec<Option<Vec<f32>>>,
}

/// A [`Gravity`] on disk.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GravityRecord {
    /// Unit vector pointing down, map frame.
    pub down: [f64; 3],
    /// Angular standard deviation in radians.
    pub sigma_rad: f64,
}

/// One map segment on disk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentRecord<C = f32> {
    /// Segment id.
    pub id: u32,
    /// Aggregate geometry.
    pub geometry: GeometryRecord<C>,
    /// Views (PlaneLoc2 maps).
    pub views: Vec<ViewRecord<C>>,
}

/// One view on disk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ViewRecord<C = f32> {
    /// The view's geometry.
    pub geometry: GeometryRecord<C>,
    /// Observation pose in the map frame.
    pub t_map_cam: Pose,
    /// Observation time in seconds.
    pub timestamp: f64,
}

/// A [`Segment`] as plain data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GeometryRecord<C = f32> {
    /// Point statistics.
    pub stats: PointStats,
    /// Plane.
    pub plane: Plane,
    /// The hull's plane (defines the 2-D coordinates of the outline).
    pub hull_plane: Plane,
    /// Hull outline in the hull plane's coordinates.
    pub hull_outline: Vec<[f64; 2]>,
    /// Voxel-filtered points.
    pub points: Vec<[C; 3]>,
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

/// A point as stored: its nearest `f32` coordinates.
fn stored_point(p: &Point3<f64>) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

impl GeometryRecord<f32> {
    /// The record of a segment (points rounded to `f32`).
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
            points: s.points.iter().map(stored_point).collect(),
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
}

impl<C: Copy + Into<f64>> GeometryRecord<C> {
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
            && self
                .points
                .iter()
                .flatten()
                .all(|&v| Into::<f64>::into(v).is_finite());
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
                .map(|p| Point3::new(p[0].into(), p[1].into(), p[2].into()))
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
            descriptor: None,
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

/// `map` exactly as writing and reading it back returns it: every point rounded to `f32`.
pub fn as_stored(map: &MapFile) -> MapFile {
    let round = |s: &mut Segment| {
        for p in &mut s.points {
            let [x, y, z] = stored_point(p);
            *p = Point3::new(x.into(), y.into(), z.into());
        }
    };
    let mut stored = map.clone();
    for s in &mut stored.map.segments {
        round(&mut s.segment);
        for v in &mut s.views {
            round(&mut v.segment);
        }
    }
    stored
}

/// The current version's payload record of `map`.
fn map_record_v4(map: &MapFile) -> MapRecordV4 {
    MapRecordV4 {
        map: map_record_v3(map),
        descriptors: map
            .map
            .segments
            .iter()
            .flat_map(|s| {
                std::iter::once(&s.segment)
                    .chain(s.views.iter().map(|v| &v.segment))
                    .map(|s| s.descriptor.clone())
            })
            .collect(),
    }
}

/// Version 3's payload record of `map`.
fn map_record_v3(map: &MapFile) -> MapRecordV3 {
    MapRecordV3 {
        map: map_record(map),
        gravity: map.map.gravity.map(|g| GravityRecord {
            down: g.down.into_inner().into(),
            sigma_rad: g.sigma_rad,
        }),
    }
}

/// Version 2's payload record of `map`.
fn map_record(map: &MapFile) -> MapRecord {
    MapRecord {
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
    }
}

/// The file's bytes for `map` (points as `f32`, see the module docs).
pub fn encode_map(map: &MapFile) -> Result<Vec<u8>, postcard::Error> {
    Ok(frame_payload(
        FORMAT_VERSION,
        &postcard::to_allocvec(&map_record_v4(map))?,
    ))
}

/// Header and `payload` of a file of format `version`.
fn frame_payload(version: u32, payload: &[u8]) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(HEADER_BYTES + payload.len());
    bytes.extend_from_slice(&MAGIC);
    bytes.extend_from_slice(&version.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&fnv1a64(payload).to_le_bytes());
    bytes.extend_from_slice(payload);
    bytes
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
        return Err(invalid(format!(
            "map format version 0 does not exist; expected 1 to {FORMAT_VERSION}"
        )));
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
    match version {
        1 => decode_record(
            &decode_payload::<MapRecord<f64>>(payload, path)?,
            None,
            path,
        ),
        2 => decode_record(&decode_payload::<MapRecord>(payload, path)?, None, path),
        3 => {
            let record: MapRecordV3 = decode_payload(payload, path)?;
            decode_record(&record.map, record.gravity, path)
        }
        _ => {
            let record: MapRecordV4 = decode_payload(payload, path)?;
            let mut map = decode_record(&record.map.map, record.map.gravity, path)?;
            attach_descriptors(&mut map.map, record.descriptors, path)?;
            Ok(map)
        }
    }
}

/// Gives every segment and view of `map` its descriptor from `descriptors` (file order),
/// after checking that there is one entry each and that every descriptor is finite.
fn attach_descriptors(
    map: &mut LocalizationMap,
    descriptors: Vec<Option<Vec<f32>>>,
    path: &Path,
) -> Result<(), IoError> {
    let invalid = |message: String| IoError::Invalid {
        path: path.to_path_buf(),
        message,
    };
    let expected: usize = map.segments.iter().map(|s| 1 + s.views.len()).sum();
    if descriptors.len() != expected {
        return Err(invalid(format!(
            "{} learned descriptors for {expected} segments and views",
            descriptors.len()
        )));
    }
    let targets = map.segments.iter_mut().flat_map(|s| {
        let id = s.id;
        std::iter::once((id, &mut s.segment))
            .chain(s.views.iter_mut().map(move |v| (id, &mut v.segment)))
    });
    for ((id, segment), descriptor) in targets.zip(descriptors) {
        if descriptor
            .as_ref()
            .is_some_and(|d| d.is_empty() || d.iter().any(|v| !v.is_finite()))
        {
            return Err(invalid(format!(
                "segment {id}: learned descriptor is empty or not finite"
            )));
        }
        segment.descriptor = descriptor;
    }
    Ok(())
}

/// The postcard payload as `R`.
fn decode_payload<R: for<'de> Deserialize<'de>>(payload: &[u8], path: &Path) -> Result<R, IoError> {
    postcard::from_bytes(payload).map_err(|e| IoError::Invalid {
        path: path.to_path_buf(),
        message: format!("map payload cannot be decoded ({e}); the file is damaged"),
    })
}

/// The map of a decoded record whose points are stored as `C`, after checking it.
fn decode_record<C: Copy + Into<f64>>(
    record: &MapRecord<C>,
    gravity: Option<GravityRecord>,
    path: &Path,
) -> Result<MapFile, IoError> {
    let segments = record
        .segments
        .iter()
        .map(|s| decode_segment(s, path))
        .collect::<Result<Vec<_>, _>>()?;
    let gravity = gravity
        .map(|g| {
            let down = Vector3::from(g.down);
            // a finite unit vector within 1e-6 and a valid σ, kept bit for bit
            let valid =
                Gravity::new(down, g.sigma_rad).is_some() && (down.norm() - 1.0).abs() < 1e-6;
            valid
                .then(|| Gravity {
                    down: Unit::new_unchecked(down),
                    sigma_rad: g.sigma_rad,
                })
                .ok_or_else(|| IoError::Invalid {
                    path: path.to_path_buf(),
                    message: format!(
                        "map gravity {:?} with σ {} rad is not a finite unit vector with σ ≥ 0",
                        g.down, g.sigma_rad
                    ),
                })
        })
        .transpose()?;
    Ok(MapFile {
        kind: record.kind,
        description: record.description.clone(),
        map: LocalizationMap { segments, gravity },
    })
}

fn decode_segment<C: Copy + Into<f64>>(
    s: &SegmentRecord<C>,
    path: &Path,
) -> Result<MapSegment, IoError> {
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
            descriptor: None,
        }
    }

    /// [`square_segment`] with a learned descriptor.
    fn described(z: f64, side: f64, descriptor: &[f32]) -> Segment {
        Segment {
            descriptor: Some(descriptor.to_vec()),
            ..square_segment(z, side)
        }
    }

    pub(crate) fn sample_map() -> MapFile {
        let view = SegmentView {
            segment: described(1.0, 0.5, &[1.0, 0.0, 0.0]),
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
                        segment: described(1.0, 0.5, &[0.6, 0.0, 0.8]),
                        views: vec![view],
                    },
                    MapSegment {
                        id: 7,
                        segment: square_segment(-2.0, 1.0),
                        views: vec![],
                    },
                ],
                gravity: Gravity::new(Vector3::new(0.1, -0.2, -1.0), 0.02),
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
    fn round_trip_rounds_points_to_f32_and_is_exact_from_then_on() {
        let map = sample_map();
        let back = decode_map(&encode_map(&map).unwrap(), path()).unwrap();
        assert_ne!(back, map, "0.05 is not an f32, so the sample must round");
        assert_eq!(back, as_stored(&map));
        let again = decode_map(&encode_map(&back).unwrap(), path()).unwrap();
        assert_eq!(again, back);
        let pairs = map.map.segments.iter().zip(&back.map.segments);
        for (a, b) in pairs {
            assert_eq!(a.segment.stats, b.segment.stats);
            for (p, q) in a.segment.points.iter().zip(&b.segment.points) {
                assert!(
                    (p - q).norm() < 1e-6 * (1.0 + p.coords.norm()),
                    "{p} vs {q}"
                );
            }
        }
    }

    #[test]
    fn points_take_half_the_bytes_of_version_1() {
        let map = sample_map();
        let v2 = frame_payload(2, &postcard::to_allocvec(&map_record(&map)).unwrap());
        let v1 = frame_payload(1, &postcard::to_allocvec(&v1_record(&map)).unwrap());
        let n_points = map.map.stored_point_count();
        assert_eq!(v1.len() - v2.len(), n_points * 12);
    }

    /// `map` as a file of version 3 stores it: without learned descriptors.
    fn without_descriptors(map: &MapFile) -> MapFile {
        let mut map = as_stored(map);
        for s in &mut map.map.segments {
            s.segment.descriptor = None;
            s.views.iter_mut().for_each(|v| v.segment.descriptor = None);
        }
        map
    }

    /// `map` as a file of version 1 or 2 stores it: without gravity or descriptors.
    fn without_gravity(map: &MapFile) -> MapFile {
        let mut map = without_descriptors(map);
        map.map.gravity = None;
        map
    }

    #[test]
    fn descriptors_round_trip_and_older_or_bad_ones_read_as_such() {
        let map = sample_map();
        assert_eq!(
            decode_map(&encode_map(&map).unwrap(), path()).unwrap(),
            as_stored(&map)
        );
        let v3 = frame_payload(3, &postcard::to_allocvec(&map_record_v3(&map)).unwrap());
        assert_eq!(decode_map(&v3, path()).unwrap(), without_descriptors(&map));
        let mut short = map_record_v4(&map);
        short.descriptors.pop();
        let bytes = frame_payload(4, &postcard::to_allocvec(&short).unwrap());
        let m = message(decode_map(&bytes, path()));
        assert!(m.contains("2 learned descriptors for 3"), "{m}");
        let mut bad = map_record_v4(&map);
        bad.descriptors[1] = Some(vec![f32::NAN, 1.0, 0.0]);
        let bytes = frame_payload(4, &postcard::to_allocvec(&bad).unwrap());
        let m = message(decode_map(&bytes, path()));
        assert!(m.contains("segment 3") && m.contains("not finite"), "{m}");
    }

    #[test]
    fn version_2_files_read_without_gravity() {
        let map = sample_map();
        let v2 = frame_payload(2, &postcard::to_allocvec(&map_record(&map)).unwrap());
        assert_eq!(decode_map(&v2, path()).unwrap(), without_gravity(&map));
    }

    #[test]
    fn gravity_round_trips_and_a_bad_one_is_refused() {
        let map = sample_map();
        let back = decode_map(&encode_map(&map).unwrap(), path()).unwrap();
        assert_eq!(back.map.gravity, map.map.gravity);
        let mut record = map_record_v4(&map);
        record.map.gravity = Some(GravityRecord {
            down: [0.0, 0.0, 2.0],
            sigma_rad: 0.01,
        });
        let bytes = frame_payload(4, &postcard::to_allocvec(&record).unwrap());
        let m = message(decode_map(&bytes, path()));
        assert!(m.contains("gravity") && m.contains("test.plmap"), "{m}");
    }

    /// The version-1 record of `map` (points as `f64`, here the `f32`-rounded ones).
    fn v1_record(map: &MapFile) -> MapRecord<f64> {
        let geometry = |g: GeometryRecord| GeometryRecord {
            points: g.points.iter().map(|p| p.map(f64::from)).collect(),
            stats: g.stats,
            plane: g.plane,
            hull_plane: g.hull_plane,
            hull_outline: g.hull_outline,
            hue_bins: g.hue_bins,
            histogram: g.histogram,
            image_area_px: g.image_area_px,
            mask_width: g.mask_width,
            mask_height: g.mask_height,
            mask_runs: g.mask_runs,
        };
        let record = map_record(map);
        MapRecord {
            kind: record.kind,
            description: record.description,
            segments: record
                .segments
                .into_iter()
                .map(|s| SegmentRecord {
                    id: s.id,
                    geometry: geometry(s.geometry),
                    views: s
                        .views
                        .into_iter()
                        .map(|v| ViewRecord {
                            geometry: geometry(v.geometry),
                            t_map_cam: v.t_map_cam,
                            timestamp: v.timestamp,
                        })
                        .collect(),
                })
                .collect(),
        }
    }

    #[test]
    fn version_1_files_still_read() {
        let map = sample_map();
        let v1 = frame_payload(1, &postcard::to_allocvec(&v1_record(&map)).unwrap());
        assert_eq!(decode_map(&v1, path()).unwrap(), without_gravity(&map));
    }

    #[test]
    fn written_file_reads_back() {
        let dir = std::env::temp_dir().join(format!("planeloc-map-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("map.plmap");
        write_map(&file, &sample_map()).unwrap();
        assert_eq!(read_map(&file).unwrap(), as_stored(&sample_map()));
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
