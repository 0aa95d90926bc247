//! Map exports for people and other tools: a JSON segment list (planes in the world frame)
//! and a PLY point cloud with one colour per segment.
//!
//! [`MapSummary`] is also what `planeloc map inspect` prints, so the inspection and the
//! export never disagree. Colours come from a fixed golden-ratio hue walk over segment ids,
//! so the same segment keeps its colour across exports.

use std::path::Path;

use planeloc::map::LocalizationMap;
use serde::Serialize;

use crate::IoError;
use crate::atomic::write_atomic;
use crate::map_file::MapFile;
use crate::ply::{ColoredPoint, write_ply};

/// One segment of a map, summarised in the world frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentSummary {
    /// Segment id.
    pub id: u32,
    /// Unit plane normal `n` (toward the observing cameras).
    pub normal: [f64; 3],
    /// Plane distance `d` of `n·q = d`, in metres.
    pub d: f64,
    /// Point count `N` of the segment's statistics.
    pub n_points: f64,
    /// Number of PlaneLoc2 views (0 for a merged map).
    pub n_views: usize,
    /// Hull area in m².
    pub area_m2: f64,
    /// Centroid `μ`.
    pub centroid: [f64; 3],
    /// Hull outline vertices in the world frame.
    pub hull: Vec<[f64; 3]>,
}

/// A whole map, summarised.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MapSummary {
    /// `planeloc` (merged map) or `planeloc2` (view map).
    pub method: String,
    /// The source description stored in the file.
    pub description: String,
    /// Number of segments.
    pub n_segments: usize,
    /// Total number of views.
    pub n_views: usize,
    /// Total number of stored (voxel-filtered) points over segments and views.
    pub n_stored_points: usize,
    /// Gravity in the map frame (`down`, unit) and its σ in degrees, when measured.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gravity: Option<GravitySummary>,
    /// The segments.
    pub segments: Vec<SegmentSummary>,
}

/// A map's gravity in [`MapSummary`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GravitySummary {
    /// Unit vector pointing down, map frame.
    pub down: [f64; 3],
    /// Angular σ in degrees.
    pub sigma_deg: f64,
}

impl MapSummary {
    /// The summary of a map file.
    pub fn of(file: &MapFile) -> Self {
        let map = &file.map;
        Self {
            method: file.kind.method_name().to_owned(),
            description: file.description.clone(),
            n_segments: map.len(),
            n_views: map.segments.iter().map(|s| s.views.len()).sum(),
            n_stored_points: map.stored_point_count(),
            gravity: map.gravity.map(|g| GravitySummary {
                down: g.down.into_inner().into(),
                sigma_deg: g.sigma_rad.to_degrees(),
            }),
            segments: map
                .segments
                .iter()
                .map(|s| {
                    let seg = &s.segment;
                    SegmentSummary {
                        id: s.id,
                        normal: [seg.plane.normal.x, seg.plane.normal.y, seg.plane.normal.z],
                        d: seg.plane.d,
                        n_points: seg.stats.n,
                        n_views: s.views.len(),
                        area_m2: seg.area_m2(),
                        centroid: [seg.stats.mean.x, seg.stats.mean.y, seg.stats.mean.z],
                        hull: seg
                            .hull
                            .vertices_3d()
                            .iter()
                            .map(|p| [p.x, p.y, p.z])
                            .collect(),
                    }
                })
                .collect(),
        }
    }
}

/// Writes the JSON summary of `file` to `path`, atomically.
pub fn write_map_json(path: &Path, file: &MapFile) -> Result<(), IoError> {
    let json = serde_json::to_vec_pretty(&MapSummary::of(file)).map_err(|e| IoError::Invalid {
        path: path.to_path_buf(),
        message: format!("cannot encode the map summary as JSON: {e}"),
    })?;
    write_atomic(path, &json)
}

/// A distinct, stable colour for segment `id`.
pub fn segment_color(id: u32) -> [u8; 3] {
    let hue = (f64::from(id) * 0.618_033_988_749_895).fract() * 6.0;
    let x = 1.0 - (hue % 2.0 - 1.0).abs();
    let (r, g, b) = match hue as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    [r, g, b].map(|c: f64| (40.0 + 215.0 * c).round() as u8)
}

/// The segments' points, each coloured by its segment.
pub fn colored_points(map: &LocalizationMap) -> Vec<ColoredPoint> {
    map.segments
        .iter()
        .flat_map(|s| {
            let color = segment_color(s.id);
            s.segment
                .points
                .iter()
                .map(move |&position| ColoredPoint { position, color })
        })
        .collect()
}

/// Writes the map's points coloured by segment as a binary PLY file, atomically.
pub fn write_map_ply(path: &Path, map: &LocalizationMap) -> Result<(), IoError> {
    write_ply(path, &colored_points(map))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map_file::tests::sample_map;

    #[test]
    fn summary_lists_planes_and_counts() {
        let file = sample_map();
        let summary = MapSummary::of(&file);
        assert_eq!(summary.method, "planeloc2");
        assert_eq!(summary.n_segments, 2);
        assert_eq!(summary.n_views, 1);
        let s = &summary.segments[1];
        assert_eq!(s.id, 7);
        assert_eq!(s.normal, [0.0, 0.0, 1.0]);
        assert_eq!(s.d, -2.0);
        assert_eq!(s.n_points, 121.0);
        assert!((s.area_m2 - 1.0).abs() < 1e-9);
        let json = serde_json::to_value(&summary).unwrap();
        assert_eq!(json["segments"][0]["n_views"], 1);
    }

    #[test]
    fn ply_has_every_point_coloured_by_segment() {
        let file = sample_map();
        let points = colored_points(&file.map);
        assert_eq!(points.len(), 242);
        assert_eq!(points[0].color, segment_color(3));
        assert_eq!(points[241].color, segment_color(7));
        assert_ne!(segment_color(3), segment_color(7));
    }
}
