//! Segment maps: the PlaneLoc merged map ([RAS19] §3.2–3.4, Algorithm 1), the PlaneLoc2 view
//! map ([ACC22] §V-A), and the frozen [`LocalizationMap`] the localizer consumes whichever map
//! produced it.
//!
//! - [`visibility`]: the per-pixel depth buffer deciding which map segments the camera could
//!   see (both maps use it).
//! - [`merged`]: every observation of a surface is merged into one segment; end-of-life
//!   counters and delayed merging through pending associations.
//! - [`views`]: segments keep their separate views; closest-view selection (eq. 7), the
//!   Mahalanobis geometry test (eq. 8–9), maturity and a time horizon for local maps.
//!
//! A global map is built with reference poses (`t_world_cam`); a local map is the same
//! pipeline with odometry poses, frozen in the query camera's frame with
//! [`LocalizationMap::transformed`].
//!
//! Shared here: [`merge_segments`], the union of segments' geometry (statistics
//! [RAS19] eq. 3–4, points re-projected on the merged plane and voxel-filtered, hull
//! rebuilt, histograms averaged with point-count weights), used by both maps.
//!
//! Deliberate difference: [RAS19] recomputes the merged hull as the alpha shape of all
//! points; here it is the union of the parts' hull polygons on the merged plane (holes
//! dropped, simplified), which is the same region up to the alpha-shape's boundary detail and
//! costs microseconds instead of a Delaunay triangulation of ~10⁵ points per merge (≈ 100 ms
//! per frame on the cabinet data). When the outlines are disjoint but no further apart than
//! `RebuildParams::bridge_gap` (the merged map's `touch_max_gap`), the gap is closed
//! morphologically (dilate by half the gap, union, erode back); parts further apart fall back
//! to the alpha shape of the merged points as in the paper. [`hull_gap`] measures that gap.

pub mod merged;
pub mod views;
pub mod visibility;

use crate::union_find::UnionFind;
use geo::orient::{Direction, Orient};
use geo::{
    Area, BooleanOps, Buffer, Coord, Distance, Euclidean, LineString, MultiPolygon, Polygon,
    Simplify,
};
use nalgebra::Point3;
use rayon::prelude::*;

use crate::camera::PinholeCamera;
use crate::config::{Config, ExtractConfig};
use crate::extract::descriptor::ColorHistogram;
use crate::geometry::polygon::SegmentHull;
use crate::geometry::{Plane, PointStats, Pose};
use crate::gravity::Gravity;
use crate::segment::{Segment, voxel_downsample_iter};
use views::SegmentView;
use visibility::{CameraOutline, VisibilityParams, visible_pixel_counts};

/// A frozen map the localizer consumes; it does not care which map kind produced it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LocalizationMap {
    /// The map's segments, in ascending `id` order.
    pub segments: Vec<MapSegment>,
    /// Gravity in the map frame, when measured ([`crate::gravity`]): for a global map the
    /// mean over its mapping frames, for a local map over the window's frames.
    pub gravity: Option<Gravity>,
}

/// One planar surface of a [`LocalizationMap`].
#[derive(Debug, Clone, PartialEq)]
pub struct MapSegment {
    /// Identifier, unique within the map.
    pub id: u32,
    /// Aggregate geometry in the map frame: merged statistics, plane, hull, voxel-filtered points,
    /// descriptor (for the PlaneLoc merged map this is the merged segment; for the PlaneLoc2 view map
    /// it is the union of its views).
    pub segment: Segment,
    /// PlaneLoc2 views (empty for the merged map), each in the map frame with its observation pose.
    pub views: Vec<SegmentView>,
}

impl LocalizationMap {
    /// Points stored in the map: every segment's own and those of its views.
    pub fn stored_point_count(&self) -> usize {
        self.segments
            .iter()
            .map(|s| {
                s.segment.points.len()
                    + s.views
                        .iter()
                        .map(|v| v.segment.points.len())
                        .sum::<usize>()
            })
            .sum()
    }

    /// Number of segments.
    pub fn len(&self) -> usize {
        self.segments.len()
    }

    /// Whether the map has no segments.
    pub fn is_empty(&self) -> bool {
        self.segments.is_empty()
    }

    /// The map, given in frame `a`, expressed in frame `b` (`t_b_a` maps points of `a` to
    /// `b`); e.g. a local map moved into the query camera's frame with `t_cam_world`.
    pub fn transformed(&self, t_b_a: &Pose) -> LocalizationMap {
        LocalizationMap {
            segments: self
                .segments
                .iter()
                .map(|s| MapSegment {
                    id: s.id,
                    segment: s.segment.transformed(t_b_a),
                    views: s.views.iter().map(|v| v.transformed(t_b_a)).collect(),
                })
                .collect(),
            gravity: self.gravity.map(|g| g.transformed(t_b_a)),
        }
    }

    /// The segment with the given id.
    pub fn segment(&self, id: u32) -> Option<&MapSegment> {
        self.segments.iter().find(|s| s.id == id)
    }
}

/// Which mapping pipeline to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapMethod {
    /// The PlaneLoc merged map ([RAS19]).
    PlaneLoc,
    /// The PlaneLoc2 view map ([ACC22]).
    PlaneLoc2,
}

/// A map being built from a sequence of frames, of either kind.
#[derive(Debug, Clone)]
pub enum MapBuilder {
    /// PlaneLoc merged map.
    Merged(merged::MergedMap),
    /// PlaneLoc2 view map.
    Views(views::ViewMap),
}

impl MapBuilder {
    /// An empty global map of the given kind, configured from `config` (the sensor's depth
    /// range is `extract.depth_min ..= extract.depth_max`).
    pub fn global(method: MapMethod, config: &Config) -> Self {
        Self::new(method, config, false)
    }

    /// An empty local map: the merged map is the same pipeline; the view map keeps the
    /// `view_map.local_horizon_s` time horizon.
    pub fn local(method: MapMethod, config: &Config) -> Self {
        Self::new(method, config, true)
    }

    fn new(method: MapMethod, config: &Config, local: bool) -> Self {
        let visibility = VisibilityParams {
            depth_min: config.extract.depth_min,
            depth_max: config.extract.depth_max,
            ..VisibilityParams::default()
        };
        match method {
            MapMethod::PlaneLoc => Self::Merged(merged::MergedMap::new(
                config.merged_map.clone(),
                RebuildParams {
                    bridge_gap: config.merged_map.touch_max_gap,
                    ..RebuildParams::from_extract(&config.extract, config.extract.points_voxel)
                },
                visibility,
            )),
            MapMethod::PlaneLoc2 => {
                let rebuild = RebuildParams {
                    bridge_gap: config.view_map.touch_max_gap,
                    ..RebuildParams::from_extract(&config.extract, config.view_map.view_voxel)
                };
                let view_config = config.view_map.clone();
                let sigma = config.stereo.point_sigma_xy;
                Self::Views(if local {
                    views::ViewMap::local(view_config, rebuild, visibility, sigma)
                } else {
                    views::ViewMap::global(view_config, rebuild, visibility, sigma)
                })
            }
        }
    }

    /// Integrates one frame's segments (camera frame) seen from `t_world_cam` at `timestamp`.
    pub fn update(
        &mut self,
        segments_in_cam: &[Segment],
        t_world_cam: &Pose,
        timestamp: f64,
        camera: &PinholeCamera,
    ) {
        match self {
            Self::Merged(map) => {
                map.update(segments_in_cam, t_world_cam, camera);
            }
            Self::Views(map) => {
                map.update(segments_in_cam, t_world_cam, timestamp, camera);
            }
        }
    }

    /// Number of segments now.
    pub fn len(&self) -> usize {
        match self {
            Self::Merged(map) => map.segments().len(),
            Self::Views(map) => map.segments().len(),
        }
    }

    /// Whether the map has no segments.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The `min_eol` a map of `method` is frozen with by default: a global merged map keeps
    /// every segment, a global view map those with `view_map.global_min_eol`, a local merged
    /// map those with `merged_map.local_min_eol` (the reference code's filter, observed at
    /// least twice with the default counters), a local view map every segment within its
    /// time horizon.
    pub fn default_min_eol(method: MapMethod, config: &Config, local: bool) -> i32 {
        match (method, local) {
            (MapMethod::PlaneLoc, false) | (MapMethod::PlaneLoc2, true) => i32::MIN,
            (MapMethod::PlaneLoc, true) => config.merged_map.local_min_eol,
            (MapMethod::PlaneLoc2, false) => config.view_map.global_min_eol,
        }
    }

    /// The map frozen for localization, keeping segments with `eol ≥ min_eol`.
    pub fn to_localization_map(&self, min_eol: i32) -> LocalizationMap {
        match self {
            Self::Merged(map) => map.to_localization_map(min_eol),
            Self::Views(map) => map.to_localization_map(min_eol),
        }
    }
}

/// How segment hulls and point clouds are rebuilt after merging (the extraction values:
/// `hull_voxel`, `hull_alpha`, `hull_simplify_stop`, `points_voxel`, and the gap that merged
/// outlines bridge).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RebuildParams {
    /// 2-D voxel of the hull's alpha shape (m).
    pub hull_voxel: f64,
    /// Alpha-shape radius (m).
    pub hull_alpha: f64,
    /// Outline simplification tolerance.
    pub hull_simplify: f64,
    /// 3-D voxel of the merged point cloud (m).
    pub points_voxel: f64,
    /// Gaps up to this width (m) between the parts' outlines are closed in the merged outline
    /// (`merged_map.touch_max_gap` or `view_map.touch_max_gap`; 0 keeps disjoint outlines
    /// apart).
    pub bridge_gap: f64,
}

impl RebuildParams {
    /// The extraction's hull and voxel parameters, with the cloud voxel `points_voxel` and no
    /// gap bridging.
    pub fn from_extract(extract: &ExtractConfig, points_voxel: f64) -> Self {
        Self {
            hull_voxel: extract.hull_voxel,
            hull_alpha: extract.hull_alpha,
            hull_simplify: extract.hull_simplify_stop,
            points_voxel,
            bridge_gap: 0.0,
        }
    }
}

/// The union of segments given in the same frame ([RAS19] §3.3): statistics merged
/// (eq. 3–4), plane refitted and oriented like the first part's, points of all parts
/// projected onto the new plane and voxel-filtered, hull = union of the parts' outlines on the
/// new plane ([`merged_hull`]), histograms averaged weighted by point count (exactly the
/// histogram of the union when each is normalised by its own count). Image area and mask are
/// those of the largest observation. `None` for no parts.
pub fn merge_segments(parts: &[&Segment], params: &RebuildParams) -> Option<Segment> {
    let points = parts
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .collect();
    let mut merged = merge_with_points(parts, points, params)?;
    compact_points(&mut merged, params.points_voxel);
    Some(merged)
}

/// [`merge_segments`] with the parts' points given, concatenated, and left unfiltered.
pub(crate) fn merge_with_points(
    parts: &[&Segment],
    points: Vec<Point3<f64>>,
    params: &RebuildParams,
) -> Option<Segment> {
    let surface = MergedSurface::of(parts)?;
    let largest = parts.get(surface.largest)?;
    let hulls: Vec<&SegmentHull> = parts.iter().map(|s| &s.hull).collect();
    let hull = merged_hull(&hulls, &surface.plane, &points, &largest.hull, params);
    Some(Segment {
        stats: surface.stats,
        plane: surface.plane,
        hull,
        points,
        histogram: surface.histogram,
        image_area_px: largest.image_area_px,
        mask: largest.mask.clone(),
        descriptor: surface.descriptor,
    })
}

/// What [`merge_segments`] makes of its parts apart from the outline and the cloud: all that
/// matching a segment reads except its outline.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct MergedSurface {
    /// The parts' statistics merged (eq. 3–4).
    pub stats: PointStats,
    /// The plane fitted to them, oriented like the first part's (the first part's plane when
    /// the fit fails).
    pub plane: Plane,
    /// The point-count-weighted mean of the parts' histograms.
    pub histogram: ColorHistogram,
    /// The point-count-weighted mean of the parts' learned descriptors.
    pub descriptor: Option<Vec<f32>>,
    /// The index of the part with the largest image area (the first of equals).
    pub largest: usize,
}

impl MergedSurface {
    /// The merged surface of `parts`; `None` for no parts.
    pub(crate) fn of(parts: &[&Segment]) -> Option<Self> {
        let first = parts.first()?;
        let mut largest = 0;
        for (i, s) in parts.iter().enumerate() {
            if parts
                .get(largest)
                .is_some_and(|best| s.image_area_px > best.image_area_px)
            {
                largest = i;
            }
        }
        let stats = parts
            .iter()
            .fold(PointStats::empty(), |acc, s| acc.merged(&s.stats));
        let plane = stats
            .fit()
            .map(|fit| orient_like(&fit.plane, &first.plane))
            .unwrap_or(first.plane);
        Some(Self {
            stats,
            plane,
            histogram: weighted_histogram(parts),
            descriptor: weighted_descriptor(parts),
            largest,
        })
    }
}

/// The outline of merged parts with outlines `hulls` on the merged `plane`: the union of the
/// outlines ([`union_hull`]), else the alpha shape of the merged `points` (the parts are
/// further apart than the bridged gap), else the `largest` part's outline.
pub(crate) fn merged_hull(
    hulls: &[&SegmentHull],
    plane: &Plane,
    points: &[Point3<f64>],
    largest: &SegmentHull,
    params: &RebuildParams,
) -> SegmentHull {
    union_hull(hulls, plane, params)
        .or_else(|| {
            SegmentHull::from_points(
                plane,
                points,
                params.hull_voxel,
                params.hull_alpha,
                params.hull_simplify,
            )
        })
        .unwrap_or_else(|| largest.clone())
}

/// Projects a segment's points onto its plane and voxel-filters them ([RAS19] §3.3).
pub fn compact_points(segment: &mut Segment, voxel: f64) {
    segment.points = projected_and_filtered(&segment.points, &segment.plane, voxel);
}

/// `points` projected onto `plane` and voxel-filtered.
pub(crate) fn projected_and_filtered(
    points: &[Point3<f64>],
    plane: &Plane,
    voxel: f64,
) -> Vec<Point3<f64>> {
    voxel_downsample_iter(points.iter().map(|p| plane.project(p)), voxel)
}

/// Share of the union's area its largest polygon must hold for [`union_hull`] to accept it.
const UNION_MAIN_SHARE: f64 = 0.95;

/// The union of the parts' hull outlines projected onto `plane`, holes dropped, simplified
/// with `params.hull_simplify`. When the outlines are disjoint, gaps up to
/// `params.bridge_gap` are closed (dilate by half the gap, union, erode back). `None` unless
/// one polygon holds nearly all of the union (parts further apart need the alpha shape of
/// their points instead).
fn union_hull(
    hulls: &[&SegmentHull],
    plane: &Plane,
    params: &RebuildParams,
) -> Option<SegmentHull> {
    let union = hulls
        .iter()
        .fold(MultiPolygon::new(Vec::new()), |acc, hull| {
            acc.union(&MultiPolygon::new(vec![project_outline(hull, plane)]))
        });
    let main = main_polygon(&union).or_else(|| {
        let half = 0.5 * params.bridge_gap;
        (half > 0.0)
            .then(|| union.buffer(half).buffer(-half))
            .and_then(|closed| main_polygon(&closed))
    })?;
    let simplify = params.hull_simplify;
    let outline = Polygon::new(main.exterior().clone(), Vec::new());
    let simplified = if simplify > 0.0 {
        outline.simplify(simplify)
    } else {
        outline.clone()
    };
    let polygon = if simplified.exterior().0.len() >= 4 && simplified.unsigned_area() > 0.0 {
        simplified
    } else {
        outline
    };
    Some(SegmentHull {
        plane: *plane,
        polygon,
    })
}

/// The larger of the point-to-plane metrics `f(a, b)` and `f(b, a)` ([RAS19] eq. 5–6), in m².
pub fn plane_metric(a: &Segment, b: &Segment) -> f64 {
    a.stats
        .mean_squared_distance_to(&b.plane)
        .max(b.stats.mean_squared_distance_to(&a.plane))
}

/// Whether `a` and `b` are coplanar within `max_plane_metric` ([`plane_metric`]) and their
/// outlines touch, overlap or come within `max_gap` metres ([`hull_gap`]).
pub fn coplanar_and_touching(
    a: &Segment,
    b: &Segment,
    max_plane_metric: f64,
    max_gap: f64,
) -> bool {
    plane_metric(a, b) < max_plane_metric && hull_gap(&a.hull, &b.hull) <= max_gap
}

/// The indices `0..n` grouped into the connected components of the relation `linked(i, j)`
/// (asked for `i < j` only, and not for pairs already connected); groups in order of their
/// smallest index, indices ascending within each.
pub(crate) fn connected_groups(n: usize, linked: impl Fn(usize, usize) -> bool) -> Vec<Vec<usize>> {
    let mut sets = UnionFind::new(n);
    for i in 0..n {
        for j in i + 1..n {
            if sets.find(i) != sets.find(j) && linked(i, j) {
                sets.union(i, j);
            }
        }
    }
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for i in 0..n {
        groups.entry(sets.find(i)).or_default().push(i);
    }
    groups.into_values().collect()
}

/// The gap in metres between two outlines: `b`'s outline projected orthogonally onto `a`'s
/// plane, then the Euclidean distance between the polygons (0 when they touch or overlap);
/// infinite when the planes are perpendicular.
pub fn hull_gap(a: &SegmentHull, b: &SegmentHull) -> f64 {
    if a.plane.normal.dot(&b.plane.normal).abs() < 1e-9 {
        return f64::INFINITY;
    }
    let b_on_a = project_outline(b, &a.plane);
    Euclidean.distance(&a.polygon, &b_on_a)
}

/// `hull`'s outline projected orthogonally onto `plane`, in `plane`'s 2-D coordinates,
/// counter-clockwise.
fn project_outline(hull: &SegmentHull, plane: &Plane) -> Polygon<f64> {
    let (u, v) = plane.basis();
    let origin = plane.origin_point();
    let ring: Vec<Coord<f64>> = hull
        .vertices_3d()
        .iter()
        .map(|q| {
            let e = q - origin;
            Coord {
                x: u.dot(&e),
                y: v.dot(&e),
            }
        })
        .collect();
    Polygon::new(LineString::new(ring), Vec::new()).orient(Direction::Default)
}

/// The largest polygon of `union` if it holds at least [`UNION_MAIN_SHARE`] of the area.
fn main_polygon(union: &MultiPolygon<f64>) -> Option<Polygon<f64>> {
    let total = union.unsigned_area();
    let main = union
        .0
        .iter()
        .max_by(|a, b| a.unsigned_area().total_cmp(&b.unsigned_area()))?;
    (total > 0.0 && main.unsigned_area() >= UNION_MAIN_SHARE * total).then(|| main.clone())
}

/// `plane`, flipped if needed so that its normal agrees with `reference`'s.
fn orient_like(plane: &Plane, reference: &Plane) -> Plane {
    if plane.normal.dot(&reference.normal) < 0.0 {
        plane.flipped()
    } else {
        *plane
    }
}

/// The normalised point-count-weighted mean of the parts' learned descriptors; `None` unless
/// every part has one of the same length and the mean is not zero.
fn weighted_descriptor(parts: &[&Segment]) -> Option<Vec<f32>> {
    let len = parts.first()?.descriptor.as_ref()?.len();
    let mut mean = vec![0.0f64; len];
    for s in parts {
        let d = s.descriptor.as_ref().filter(|d| d.len() == len)?;
        mean.iter_mut()
            .zip(d)
            .for_each(|(m, v)| *m += f64::from(*v) * s.stats.n.max(1.0));
    }
    let norm = mean.iter().map(|v| v * v).sum::<f64>().sqrt();
    (norm > 0.0 && norm.is_finite()).then(|| mean.iter().map(|v| (v / norm) as f32).collect())
}

/// Point-count-weighted average of the parts' histograms; parts whose bin layout differs
/// from the first one's are left out.
fn weighted_histogram(parts: &[&Segment]) -> ColorHistogram {
    let Some(first) = parts.first().map(|s| &s.histogram) else {
        return ColorHistogram {
            hue_bins: 0,
            values: Vec::new(),
        };
    };
    let mut values = vec![0.0; first.values.len()];
    let mut total = 0.0;
    for s in parts {
        let h = &s.histogram;
        if h.hue_bins == first.hue_bins && h.values.len() == values.len() {
            values
                .iter_mut()
                .zip(&h.values)
                .for_each(|(acc, v)| *acc += v * s.stats.n);
            total += s.stats.n;
        }
    }
    if total <= 0.0 {
        return first.clone();
    }
    values.iter_mut().for_each(|v| *v /= total);
    ColorHistogram {
        hue_bins: first.hue_bins,
        values,
    }
}

/// The outline of a segment given in the world (map) frame, seen from a camera with pose
/// `t_world_cam`.
pub fn camera_outline(segment_in_world: &Segment, t_cam_world: &Pose) -> CameraOutline {
    let hull_in_cam = segment_in_world.hull.transformed(t_cam_world);
    CameraOutline {
        plane_in_cam: segment_in_world.plane.transformed(t_cam_world),
        vertices_in_cam: hull_in_cam.vertices_3d(),
    }
}

/// Visible pixel counts of world-frame segments from a camera at `t_world_cam`
/// (see [`visibility::visible_pixel_counts`]).
pub fn visible_pixels<'a>(
    segments_in_world: impl IntoIterator<Item = &'a Segment>,
    t_world_cam: &Pose,
    camera: &PinholeCamera,
    params: &VisibilityParams,
) -> Vec<usize> {
    let t_cam_world = t_world_cam.inverse();
    let segments: Vec<&Segment> = segments_in_world.into_iter().collect();
    let outlines: Vec<CameraOutline> = segments
        .par_iter()
        .map(|s| camera_outline(s, &t_cam_world))
        .collect();
    visible_pixel_counts(camera, &outlines, params)
}

#[cfg(test)]
pub(crate) mod test_support {
    //! Hand-built segments for the map tests.

    use nalgebra::{Point3, Unit, Vector3};

    use crate::extract::descriptor::ColorHistogram;
    use crate::geometry::polygon::SegmentHull;
    use crate::geometry::{Plane, PointStats};
    use crate::segment::{PixelMask, Segment};

    /// A wall piece on the plane y = `y` from `x0` to `x0 + w`, z from 0 to 2, facing `eye`.
    pub fn wall(x0: f64, y: f64, w: f64, eye: Point3<f64>) -> Segment {
        rectangle(
            Point3::new(x0, y, 0.0),
            Vector3::x(),
            Vector3::z(),
            w,
            2.0,
            0.02,
            eye,
            5,
        )
    }

    /// A 0.5 × 1 m box face 5 cm in front of the wall at y = 3, beside its pieces in
    /// projection (x from 2.06 m): coplanar enough for τ_mmet, not for the touching test.
    pub fn box_face_in_front(eye: Point3<f64>) -> Segment {
        rectangle(
            Point3::new(2.06, 2.95, 0.0),
            Vector3::x(),
            Vector3::z(),
            0.5,
            1.0,
            0.02,
            eye,
            5,
        )
    }

    /// A rectangular planar segment: a grid of points spaced `step` on the plane through
    /// `origin` spanned by the unit vectors `u`, `v`, of extent `w × h`, normal `u × v`
    /// (flipped to face `viewpoint`), with a uniform colour histogram of hue bin `hue_bin`.
    #[allow(clippy::too_many_arguments)]
    pub fn rectangle(
        origin: Point3<f64>,
        u: Vector3<f64>,
        v: Vector3<f64>,
        w: f64,
        h: f64,
        step: f64,
        viewpoint: Point3<f64>,
        hue_bin: usize,
    ) -> Segment {
        let nu = (w / step).round() as usize + 1;
        let nv = (h / step).round() as usize + 1;
        let points: Vec<Point3<f64>> = (0..nu)
            .flat_map(|i| {
                (0..nv).map(move |j| origin + u * (i as f64 * step) + v * (j as f64 * step))
            })
            .collect();
        let normal = Unit::new_normalize(u.cross(&v));
        let plane = Plane::from_normal_and_point(normal, &origin).facing(&viewpoint);
        let stats = PointStats::from_points(&points);
        let hull = SegmentHull::from_points(&plane, &points, 0.01, 0.1, 0.0025)
            .expect("rectangle has a hull");
        let mut values = vec![0.0; 64];
        values[hue_bin.min(31)] = 1.0;
        values[32] = 1.0;
        Segment {
            stats,
            plane,
            hull,
            points,
            histogram: ColorHistogram {
                hue_bins: 32,
                values,
            },
            image_area_px: (nu * nv) as u32,
            mask: PixelMask::from_indices(1, 1, &[]),
            descriptor: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::test_support::rectangle;
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn localization_map_moves_between_frames_and_back() {
        let eye = Point3::new(0.5, 0.5, 2.0);
        let segment = rectangle(
            Point3::new(0.0, 0.0, 0.0),
            Vector3::x(),
            Vector3::y(),
            1.0,
            1.0,
            0.05,
            eye,
            0,
        );
        let view = SegmentView {
            segment: segment.clone(),
            t_map_cam: Pose::translation(0.5, 0.5, 2.0),
            timestamp: 1.0,
        };
        let map = LocalizationMap {
            segments: vec![MapSegment {
                id: 4,
                segment,
                views: vec![view],
            }],
            gravity: None,
        };
        let t_cam_world = Pose::translation(0.5, 0.5, 2.0).inverse();
        let in_cam = map.transformed(&t_cam_world);
        let s = &in_cam.segments[0];
        assert!((s.segment.plane.d + 2.0).abs() < 1e-12);
        assert!(s.views[0].t_map_cam.translation.vector.norm() < 1e-12);
        let back = in_cam.transformed(&t_cam_world.inverse());
        let p = &back.segment(4).expect("id kept").segment.points[7];
        assert!((p - map.segments[0].segment.points[7]).norm() < 1e-12);
        assert!(back.segment(5).is_none());
    }

    #[test]
    fn hull_gap_measures_the_distance_between_outlines_on_one_plane() {
        let eye = Point3::new(1.0, 1.0, 2.0);
        let piece = |x0: f64, z: f64| {
            rectangle(
                Point3::new(x0, 0.0, z),
                Vector3::x(),
                Vector3::y(),
                1.0,
                1.0,
                0.02,
                eye,
                3,
            )
        };
        let a = piece(0.0, 0.0);
        assert!(hull_gap(&a.hull, &piece(0.5, 0.0).hull) < 1e-9);
        // 5 cm apart along x; 3 cm above (projected orthogonally, the height does not count).
        let gap = hull_gap(&a.hull, &piece(1.05, 0.03).hull);
        assert!((gap - 0.05).abs() < 0.005, "{gap}");
        let wall = rectangle(
            Point3::new(0.0, 0.0, 0.0),
            Vector3::x(),
            Vector3::z(),
            1.0,
            1.0,
            0.02,
            eye,
            3,
        );
        assert_eq!(hull_gap(&a.hull, &wall.hull), f64::INFINITY);
    }

    #[test]
    fn merged_outline_bridges_gaps_up_to_bridge_gap() {
        let eye = Point3::new(1.0, 1.0, 2.0);
        let piece = |x0: f64| {
            rectangle(
                Point3::new(x0, 0.0, 0.0),
                Vector3::x(),
                Vector3::y(),
                1.0,
                1.0,
                0.02,
                eye,
                3,
            )
        };
        let (left, right) = (piece(0.0), piece(1.08));
        let params = RebuildParams {
            hull_voxel: 0.01,
            hull_alpha: 0.03,
            hull_simplify: 0.0025,
            points_voxel: 0.01,
            bridge_gap: 0.1,
        };
        let bridged = merge_segments(&[&left, &right], &params).expect("two parts");
        // Both squares and the 8 cm strip between them.
        assert!(
            (bridged.area_m2() - 2.08).abs() < 0.03,
            "{}",
            bridged.area_m2()
        );
        // Without bridging the alpha shape (α = 3 cm) cannot span 8 cm: one square remains.
        let apart = RebuildParams {
            bridge_gap: 0.0,
            ..params
        };
        let one = merge_segments(&[&left, &right], &apart).expect("two parts");
        assert!((one.area_m2() - 1.0).abs() < 0.03, "{}", one.area_m2());
        // A gap wider than bridge_gap stays open too.
        let far = merge_segments(&[&left, &piece(1.2)], &params).expect("two parts");
        assert!((far.area_m2() - 1.0).abs() < 0.03, "{}", far.area_m2());
    }

    #[test]
    fn merged_descriptor_is_the_normalised_point_weighted_mean_or_none() {
        let eye = Point3::new(1.0, 1.0, 2.0);
        let base = rectangle(
            Point3::origin(),
            Vector3::x(),
            Vector3::y(),
            1.0,
            1.0,
            0.1,
            eye,
            3,
        );
        let part = |n: f64, descriptor: Option<Vec<f32>>| Segment {
            stats: PointStats { n, ..base.stats },
            descriptor,
            ..base.clone()
        };
        // 3 × (1, 0) + 1 × (0, 1) = (3, 1), normalised
        let (a, b) = (
            part(3.0, Some(vec![1.0, 0.0])),
            part(1.0, Some(vec![0.0, 1.0])),
        );
        let mean = weighted_descriptor(&[&a, &b]).expect("both described");
        let norm = 10f32.sqrt();
        assert!((mean[0] - 3.0 / norm).abs() < 1e-6 && (mean[1] - 1.0 / norm).abs() < 1e-6);
        assert_eq!(weighted_descriptor(&[&a, &part(1.0, None)]), None);
        assert_eq!(
            weighted_descriptor(&[&a, &part(1.0, Some(vec![1.0]))]),
            None
        );
        assert_eq!(
            weighted_descriptor(&[&a, &part(3.0, Some(vec![-1.0, 0.0]))]),
            None
        );
    }

    #[test]
    fn merging_two_halves_of_a_wall_gives_the_whole_wall() {
        let eye = Point3::new(1.0, 1.0, 2.0);
        let left = rectangle(
            Point3::new(0.0, 0.0, 0.0),
            Vector3::x(),
            Vector3::y(),
            1.0,
            1.0,
            0.02,
            eye,
            3,
        );
        let right = rectangle(
            Point3::new(1.0, 0.0, 0.0),
            Vector3::x(),
            Vector3::y(),
            1.0,
            1.0,
            0.02,
            eye,
            3,
        );
        let params = RebuildParams {
            hull_voxel: 0.01,
            hull_alpha: 0.1,
            hull_simplify: 0.0025,
            points_voxel: 0.01,
            bridge_gap: 0.0,
        };
        let merged = merge_segments(&[&left, &right], &params).expect("two parts");
        assert!(
            (merged.area_m2() - 2.0).abs() < 0.05,
            "{}",
            merged.area_m2()
        );
        assert!(merged.plane.normal.z > 0.999);
        assert!(merged.plane.d.abs() < 1e-9);
        assert_eq!(merged.stats.n, left.stats.n + right.stats.n);
        assert!((merged.histogram.values[3] - 1.0).abs() < 1e-12);
    }
}
