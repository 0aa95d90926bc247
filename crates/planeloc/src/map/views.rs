//! The PlaneLoc2 view-based segment map ([ACC22] §V-A; SPEC §4).
//!
//! Segments are not merged: each keeps its *views*, one per observation, each holding the
//! plane, the points (voxel grid of `view_voxel` = 0.05 m), the centroid and covariance, the
//! observation pose, the appearance descriptor and the image area ([`SegmentView`]). For every
//! frame:
//! 1. each map segment is represented by its view closest to the current pose, `d = ‖t‖ +
//!    w_r·angle` of `(T^v)⁻¹ T^c` (eq. 7), among the views with at least `min_view_area_ratio`
//!    of the segment's largest image area; those views' hulls fill the depth buffer
//!    ([`super::visibility`]) and segments seen at more than `min_visible_pixels` are
//!    potentially visible;
//! 2. a new view joins the potentially visible segment whose chosen view passes the geometry
//!    test `sqrt(e(I, 0)) < τ_g` (eq. 8) in both directions; otherwise it starts a new
//!    segment. If it passes with the chosen views of several segments, those segments are
//!    merged (views joined, smallest id and largest counter kept) and the view joins the
//!    result — the view map's analogue of [RAS19]'s pending associations;
//! 3. end of life: init `eol_init`, `+eol_inc` per added view, `−eol_dec` when seen at more
//!    than `eol_min_visible_pixels` without a new view unless mature (`eol ≥ eol_mature`);
//!    removed at ≤ 0;
//! 4. a local map keeps only the views of the last `local_horizon_s` seconds; segments left
//!    without views are dropped. A global map keeps all;
//! 5. when the map is frozen ([`ViewMap::to_localization_map`]), each segment's aggregate is
//!    the union of its views' measured geometry, and segments whose aggregates are coplanar
//!    (`touch_max_plane_metric`) and touch (`touch_max_gap`) are joined.
//!
//! The error `e_{c,v}(I, 0)` of eq. 9 — the mean squared Mahalanobis distance of one view's
//! points to the other's Gaussian — is the pose solver's
//! [`mahalanobis_error`](crate::localize::pose::virtual_points::mahalanobis_error) at the
//! identity (closed form from the statistics, eigenvalues floored at 1 mm²).
//!
//! Deliberate differences: [ACC22] does not say what happens when a view matches two
//! segments; merging them at once (rather than after a delay as in [RAS19]) keeps large
//! surfaces (floor, cabinet top) one segment each, and eq. 8 both ways is strict enough (it
//! needs the two views' Gaussians to nearly coincide) that one such view is sufficient
//! evidence. Joining touching coplanar segments at freeze time (step 5) is not in [ACC22]
//! either: eq. 8 compares whole views, so pieces of a wall that no single view spans (seen
//! past a shelf, or from viewpoints that each see one part) never pass it, and each piece
//! would be a duplicate candidate for the localizer. The aggregates leave out the lateral
//! eq. 5 covariance the views carry for eq. 8: added in each camera's frame, it tilts the
//! fitted plane of obliquely seen surfaces by a few degrees. A view's voxel keeps the point nearest to the observing camera
//! (the reference code keeps the lowest depth variance, which grows with depth, so it is the
//! same point for a depth-only noise model); the covariance is the measured scatter plus the
//! lateral part `σ_xy` of the eq. 5 per-point covariance, the depth part being already in the
//! measured spread.

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::{Matrix3, Point3, Vector3};
use rayon::prelude::*;

use crate::camera::PinholeCamera;
use crate::config::ViewMapConfig;
use crate::geometry::{PointStats, Pose, PoseDifference};
use crate::localize::pose::virtual_points::mahalanobis_error;
use crate::numerics::floor_i64;
use crate::segment::Segment;

use super::visibility::VisibilityParams;
use super::{
    LocalizationMap, MapSegment, RebuildParams, connected_groups, coplanar_and_touching,
    merge_segments, visible_pixels,
};

/// One observation of a planar segment ([ACC22] Fig. 5), in the map frame.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentView {
    /// Plane, statistics, hull, voxel-filtered points, descriptor and image area of this
    /// observation, in the map frame.
    pub segment: Segment,
    /// Pose of the observing camera in the map frame.
    pub t_map_cam: Pose,
    /// Time of the observation in seconds.
    pub timestamp: f64,
}

impl SegmentView {
    /// A view of `segment_in_cam` seen from `t_map_cam` at `timestamp`, its points reduced to
    /// the one nearest to the camera in each `voxel`-sized cube.
    ///
    /// The covariance follows eq. 5–6: every point adds `diag(σ_xy², σ_xy², 0)` (camera
    /// frame, `σ_xy = point_sigma_xy`) to the scatter, on top of the depth spread the
    /// extraction measured (which already holds the depth noise `σ_z`).
    pub fn from_observation(
        segment_in_cam: &Segment,
        t_map_cam: &Pose,
        timestamp: f64,
        voxel: f64,
        point_sigma_xy: f64,
    ) -> Self {
        let points = nearest_per_voxel(&segment_in_cam.points, voxel)
            .iter()
            .map(|p| t_map_cam * p)
            .collect();
        let mut segment = segment_in_cam.transformed_with_points(t_map_cam, points);
        let stats = &segment_in_cam.stats;
        let inflated = PointStats {
            scatter: stats.scatter + lateral_scatter_in_cam(stats.n, point_sigma_xy),
            ..*stats
        };
        segment.stats = inflated.transformed(t_map_cam);
        Self {
            segment,
            t_map_cam: *t_map_cam,
            timestamp,
        }
    }

    /// The observed segment with the lateral part of eq. 5 taken out of the scatter again
    /// (`point_sigma_xy` as given to [`SegmentView::from_observation`]): the measured
    /// geometry. Its plane fit is not tilted by the camera-frame inflation, which leans the
    /// normal of a surface seen obliquely by a few degrees toward the camera.
    pub fn measured_segment(&self, point_sigma_xy: f64) -> Segment {
        let mut segment = self.segment.clone();
        let r = self.t_map_cam.rotation.to_rotation_matrix();
        let lateral = lateral_scatter_in_cam(segment.stats.n, point_sigma_xy);
        segment.stats.scatter -= r.matrix() * lateral * r.matrix().transpose();
        segment
    }

    /// This view, given in frame `a`, expressed in frame `b`.
    pub fn transformed(&self, t_b_a: &Pose) -> Self {
        Self {
            segment: self.segment.transformed(t_b_a),
            t_map_cam: t_b_a * self.t_map_cam,
            timestamp: self.timestamp,
        }
    }
}

/// The scatter `n·diag(σ_xy², σ_xy², 0)` that the lateral per-point covariance of eq. 5 adds
/// to `n` points, in the camera frame.
fn lateral_scatter_in_cam(n: f64, point_sigma_xy: f64) -> Matrix3<f64> {
    let lateral = n * point_sigma_xy * point_sigma_xy;
    Matrix3::from_diagonal(&Vector3::new(lateral, lateral, 0.0))
}

/// For each occupied cube of side `voxel` (camera frame), the point with the smallest depth;
/// in cube order. A non-positive `voxel` keeps all points.
fn nearest_per_voxel(points_in_cam: &[Point3<f64>], voxel: f64) -> Vec<Point3<f64>> {
    if !(voxel > 0.0 && voxel.is_finite()) {
        return points_in_cam.to_vec();
    }
    let mut cells: BTreeMap<[i64; 3], Point3<f64>> = BTreeMap::new();
    for p in points_in_cam
        .iter()
        .filter(|p| p.iter().all(|c| c.is_finite()))
    {
        let key = [p.x, p.y, p.z].map(|c| floor_i64(c / voxel));
        cells
            .entry(key)
            .and_modify(|q| {
                if p.z < q.z {
                    *q = *p;
                }
            })
            .or_insert(*p);
    }
    cells.into_values().collect()
}

/// The view-selection distance of eq. 7: translation of `(T^v)⁻¹ T^c` in metres plus
/// `rotation_weight` times its rotation angle in radians.
pub fn view_distance(t_map_view: &Pose, t_map_current: &Pose, rotation_weight: f64) -> f64 {
    let diff = PoseDifference::between(t_map_view, t_map_current);
    diff.translation_m + rotation_weight * diff.rotation_rad()
}

/// The view closest to `t_map_current` (eq. 7) among views with at least `min_area_ratio`
/// of the largest view's image area.
pub fn closest_view<'a>(
    views: &'a [SegmentView],
    t_map_current: &Pose,
    rotation_weight: f64,
    min_area_ratio: f64,
) -> Option<&'a SegmentView> {
    let largest = views.iter().map(|v| v.segment.image_area_px).max()?;
    let min_area = min_area_ratio * f64::from(largest);
    views
        .iter()
        .filter(|v| f64::from(v.segment.image_area_px) >= min_area)
        .map(|v| {
            (
                view_distance(&v.t_map_cam, t_map_current, rotation_weight),
                v,
            )
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, v)| v)
}

/// The geometry test of eq. 8 in both directions: `Some(max(√e(a→b), √e(b→a)))` when both
/// are below `max_rms`, else `None`.
pub fn geometry_match(a: &PointStats, b: &PointStats, max_rms: f64) -> Option<f64> {
    let identity = Pose::identity();
    let forward = mahalanobis_error(a, b, &identity)?.sqrt();
    let backward = mahalanobis_error(b, a, &identity)?.sqrt();
    let worst = forward.max(backward);
    (worst < max_rms).then_some(worst)
}

/// A segment of the view map.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewSegment {
    /// Identifier, unique within the map, never reused.
    pub id: u32,
    /// Its views, oldest first.
    pub views: Vec<SegmentView>,
    /// End-of-life counter.
    pub eol: i32,
}

/// What one [`ViewMap::update`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ViewUpdateReport {
    /// Segments potentially visible from the current pose.
    pub visible: usize,
    /// New views added to existing segments.
    pub added_views: usize,
    /// New segments created.
    pub new_segments: usize,
    /// Segments absorbed into another because a new view matched both.
    pub merged_segments: usize,
    /// Segments removed (end of life or no views left within the horizon).
    pub removed: usize,
}

/// The PlaneLoc2 map of segments with views.
#[derive(Debug, Clone)]
pub struct ViewMap {
    config: ViewMapConfig,
    point_sigma_xy: f64,
    rebuild: RebuildParams,
    visibility: VisibilityParams,
    horizon_s: Option<f64>,
    segments: Vec<ViewSegment>,
    next_id: u32,
}

impl ViewMap {
    /// An empty global map (keeps all views). `rebuild` says how the union of a segment's
    /// views is rebuilt for [`ViewMap::to_localization_map`]; `point_sigma_xy` is the lateral
    /// per-point standard deviation of eq. 5 (`stereo.point_sigma_xy`, 0.05 m).
    pub fn global(
        config: ViewMapConfig,
        rebuild: RebuildParams,
        visibility: VisibilityParams,
        point_sigma_xy: f64,
    ) -> Self {
        Self {
            config,
            point_sigma_xy,
            rebuild,
            visibility,
            horizon_s: None,
            segments: Vec::new(),
            next_id: 0,
        }
    }

    /// An empty local map: views older than `local_horizon_s` are dropped.
    pub fn local(
        config: ViewMapConfig,
        rebuild: RebuildParams,
        visibility: VisibilityParams,
        point_sigma_xy: f64,
    ) -> Self {
        let horizon = config.local_horizon_s;
        Self {
            horizon_s: Some(horizon),
            ..Self::global(config, rebuild, visibility, point_sigma_xy)
        }
    }

    /// The segments, in ascending id order.
    pub fn segments(&self) -> &[ViewSegment] {
        &self.segments
    }

    /// Integrates one frame's segments (camera frame) seen from `t_map_cam` at `timestamp`.
    pub fn update(
        &mut self,
        segments_in_cam: &[Segment],
        t_map_cam: &Pose,
        timestamp: f64,
        camera: &PinholeCamera,
    ) -> ViewUpdateReport {
        let c = &self.config;
        let chosen: Vec<Option<&SegmentView>> = self
            .segments
            .par_iter()
            .map(|s| {
                closest_view(
                    &s.views,
                    t_map_cam,
                    c.rotation_weight,
                    c.min_view_area_ratio,
                )
            })
            .collect();
        let outlines: Vec<&Segment> = chosen.iter().flatten().map(|v| &v.segment).collect();
        let ids: Vec<u32> = self.segments.iter().map(|s| s.id).collect();
        let counts_dense = visible_pixels(outlines, t_map_cam, camera, &self.visibility);
        let mut dense = counts_dense.into_iter();
        let counts: Vec<usize> = chosen
            .iter()
            .map(|v| v.map_or(0, |_| dense.next().unwrap_or(0)))
            .collect();
        let candidates: Vec<(usize, &SegmentView)> = chosen
            .iter()
            .enumerate()
            .filter_map(|(i, v)| v.map(|v| (i, v)))
            .filter(|(i, _)| counts.get(*i).is_some_and(|&n| n > c.min_visible_pixels))
            .collect();
        let mut report = ViewUpdateReport {
            visible: candidates.len(),
            ..Default::default()
        };
        let views: Vec<SegmentView> = segments_in_cam
            .par_iter()
            .map(|s| {
                SegmentView::from_observation(
                    s,
                    t_map_cam,
                    timestamp,
                    c.view_voxel,
                    self.point_sigma_xy,
                )
            })
            .collect();
        let matched: Vec<BTreeSet<u32>> = views
            .iter()
            .map(|view| {
                candidates
                    .iter()
                    .filter(|(_, chosen)| {
                        geometry_match(
                            &view.segment.stats,
                            &chosen.segment.stats,
                            c.max_mahalanobis_rms,
                        )
                        .is_some()
                    })
                    .filter_map(|(i, _)| ids.get(*i).copied())
                    .collect()
            })
            .collect();
        let mut observed = BTreeSet::new();
        let mut absorbed_into: BTreeMap<u32, u32> = BTreeMap::new();
        for (view, matched_ids) in views.into_iter().zip(matched) {
            let targets: BTreeSet<u32> = matched_ids
                .iter()
                .map(|id| absorbed_into.get(id).copied().unwrap_or(*id))
                .collect();
            let Some(&keep) = targets.first() else {
                self.add(view);
                report.new_segments += 1;
                continue;
            };
            if targets.len() >= 2 {
                report.merged_segments += self.merge_set(&targets);
                absorbed_into.values_mut().for_each(|into| {
                    if targets.contains(into) {
                        *into = keep;
                    }
                });
                absorbed_into.extend(targets.iter().map(|&id| (id, keep)));
            }
            if self.add_view(keep, view) {
                observed.insert(keep);
                report.added_views += 1;
            }
        }
        let counts: BTreeMap<u32, usize> = ids.into_iter().zip(counts).collect();
        report.removed = self.decay(&counts, &observed, timestamp);
        report
    }

    /// A new segment holding one view.
    fn add(&mut self, view: SegmentView) {
        self.segments.push(ViewSegment {
            id: self.next_id,
            views: vec![view],
            eol: self.config.eol_init,
        });
        self.next_id += 1;
    }

    fn segment_mut(&mut self, id: u32) -> Option<&mut ViewSegment> {
        self.segments.iter_mut().find(|s| s.id == id)
    }

    /// Adds `view` to segment `id` (`+eol_inc`); false if there is no such segment.
    fn add_view(&mut self, id: u32, view: SegmentView) -> bool {
        let inc = self.config.eol_inc;
        self.segment_mut(id)
            .map(|segment| {
                segment.views.push(view);
                segment.eol += inc;
            })
            .is_some()
    }

    /// Merges the segments among `ids` into the one with the smallest id: views joined in
    /// time order, the largest end-of-life kept. Returns how many segments were absorbed.
    fn merge_set(&mut self, ids: &BTreeSet<u32>) -> usize {
        let Some(&keep) = ids.first() else {
            return 0;
        };
        let (members, rest): (Vec<_>, Vec<_>) = std::mem::take(&mut self.segments)
            .into_iter()
            .partition(|s| ids.contains(&s.id) && s.id != keep);
        self.segments = rest;
        let absorbed = members.len();
        if let Some(target) = self.segment_mut(keep) {
            for m in members {
                target.eol = target.eol.max(m.eol);
                target.views.extend(m.views);
            }
            target
                .views
                .sort_by(|a, b| a.timestamp.total_cmp(&b.timestamp));
        }
        absorbed
    }

    /// End of life for visible (`counts` by segment id), unobserved, immature segments; the
    /// time horizon; returns the number of segments removed.
    fn decay(
        &mut self,
        counts: &BTreeMap<u32, usize>,
        observed: &BTreeSet<u32>,
        timestamp: f64,
    ) -> usize {
        let c = &self.config;
        for s in &mut self.segments {
            let seen = counts
                .get(&s.id)
                .is_some_and(|&n| n > c.eol_min_visible_pixels);
            if seen && !observed.contains(&s.id) && s.eol < c.eol_mature {
                s.eol -= c.eol_dec;
            }
        }
        if let Some(horizon) = self.horizon_s {
            for s in &mut self.segments {
                s.views.retain(|v| v.timestamp >= timestamp - horizon);
            }
        }
        let before = self.segments.len();
        self.segments.retain(|s| s.eol > 0 && !s.views.is_empty());
        before - self.segments.len()
    }

    /// The map frozen for localization, keeping segments with `eol ≥ min_eol`
    /// (`global_min_eol` for a saved global map). Each segment's aggregate is the union of its
    /// views' measured geometry ([`SegmentView::measured_segment`], [`super::merge_segments`]);
    /// the views keep their eq. 5–6 covariances. Kept segments whose aggregates are coplanar
    /// and touch (`touch_max_plane_metric`, `touch_max_gap`, [`super::coplanar_and_touching`])
    /// are joined: ids ascending, the smallest id of each group kept.
    pub fn to_localization_map(&self, min_eol: i32) -> LocalizationMap {
        let c = &self.config;
        let kept: Vec<MapSegment> = self
            .segments
            .iter()
            .filter(|s| s.eol >= min_eol)
            .filter_map(|s| {
                Some(MapSegment {
                    id: s.id,
                    segment: self.aggregate(&s.views)?,
                    views: s.views.clone(),
                })
            })
            .collect();
        let groups = connected_groups(kept.len(), |i, j| {
            matches!((kept.get(i), kept.get(j)), (Some(a), Some(b))
                if coplanar_and_touching(&a.segment, &b.segment, c.touch_max_plane_metric, c.touch_max_gap))
        });
        let segments = groups
            .into_iter()
            .filter_map(|group| {
                let members: Vec<&MapSegment> = group.iter().filter_map(|&i| kept.get(i)).collect();
                match members.as_slice() {
                    [single] => Some((*single).clone()),
                    _ => self.joined(&members),
                }
            })
            .collect();
        LocalizationMap {
            segments,
            gravity: None,
        }
    }

    /// The union of `views`' measured geometry ([`SegmentView::measured_segment`]).
    fn aggregate(&self, views: &[SegmentView]) -> Option<Segment> {
        let measured: Vec<Segment> = views
            .iter()
            .map(|v| v.measured_segment(self.point_sigma_xy))
            .collect();
        let parts: Vec<&Segment> = measured.iter().collect();
        merge_segments(&parts, &self.rebuild)
    }

    /// Frozen segments joined into one: smallest id, views in time order, aggregates merged.
    fn joined(&self, members: &[&MapSegment]) -> Option<MapSegment> {
        let id = members.iter().map(|m| m.id).min()?;
        let parts: Vec<&Segment> = members.iter().map(|m| &m.segment).collect();
        let mut views: Vec<SegmentView> = members
            .iter()
            .flat_map(|m| m.views.iter().cloned())
            .collect();
        views.sort_by(|a, b| a.timestamp.total_cmp(&b.timestamp));
        Some(MapSegment {
            id,
            segment: merge_segments(&parts, &self.rebuild)?,
            views,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::test_support::{box_face_in_front, rectangle, wall};
    use nalgebra::{Matrix3, Translation3, UnitQuaternion, Vector3};

    fn map(local: bool) -> ViewMap {
        let rebuild = RebuildParams {
            hull_voxel: 0.01,
            hull_alpha: 0.1,
            hull_simplify: 0.0025,
            points_voxel: 0.05,
            bridge_gap: 0.1,
        };
        if local {
            ViewMap::local(
                ViewMapConfig::default(),
                rebuild,
                VisibilityParams::default(),
                0.05,
            )
        } else {
            ViewMap::global(
                ViewMapConfig::default(),
                rebuild,
                VisibilityParams::default(),
                0.05,
            )
        }
    }

    fn camera_looking_north(eye: Point3<f64>) -> Pose {
        let r = Matrix3::from_columns(&[Vector3::x(), -Vector3::z(), Vector3::y()]);
        Pose::from_parts(
            Translation3::from(eye.coords),
            UnitQuaternion::from_matrix(&r),
        )
    }

    #[test]
    fn eq7_prefers_close_pose_and_weights_rotation() {
        let a = Pose::identity();
        let b = Pose::translation(0.5, 0.0, 0.0);
        let c = Pose::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 5f64.to_radians()),
        );
        assert!((view_distance(&a, &b, 5.0) - 0.5).abs() < 1e-12);
        // 5° weighs about as much as 0.5 m.
        assert!((view_distance(&a, &c, 5.0) - 0.436).abs() < 1e-3);
    }

    #[test]
    fn closest_view_skips_views_below_half_the_largest_area() {
        let eye = Point3::new(0.5, 0.0, 1.0);
        let view = |x: f64, area: u32| {
            let mut segment = wall(0.0, 3.0, 1.0, eye);
            segment.image_area_px = area;
            SegmentView {
                segment,
                t_map_cam: Pose::translation(x, 0.0, 0.0),
                timestamp: 0.0,
            }
        };
        let views = [view(0.0, 10_000), view(1.0, 4_000), view(2.0, 6_000)];
        let at = |x: f64| {
            closest_view(&views, &Pose::translation(x, 0.0, 0.0), 5.0, 0.5)
                .map(|v| v.t_map_cam.translation.x)
        };
        assert_eq!(at(0.2), Some(0.0));
        // The view at x = 1 is closest but has less than half of 10 000 px.
        assert_eq!(at(1.1), Some(2.0));
        assert_eq!(at(1.9), Some(2.0));
        assert_eq!(closest_view(&[], &Pose::identity(), 5.0, 0.5), None);
    }

    #[test]
    fn geometry_test_accepts_coplanar_and_rejects_offset() {
        let eye = Point3::new(0.5, 0.0, 1.0);
        let a = wall(0.0, 3.0, 1.0, eye).stats;
        let same = wall(0.05, 3.0, 1.0, eye).stats;
        let offset = wall(0.0, 3.05, 1.0, eye).stats;
        let far = wall(2.0, 3.0, 1.0, eye).stats;
        assert!(geometry_match(&a, &same, 2.0).is_some());
        assert!(geometry_match(&a, &offset, 2.0).is_none());
        assert!(geometry_match(&a, &far, 2.0).is_none());
    }

    #[test]
    fn views_accumulate_and_a_transient_segment_dies() {
        let mut map = map(false);
        let cam = PinholeCamera::kinect_like();
        let eye = Point3::new(0.5, 0.0, 1.0);
        let pose = camera_looking_north(eye);
        let t_cam_world = pose.inverse();
        let background = wall(-0.5, 3.0, 2.0, eye).transformed(&t_cam_world);
        let transient = rectangle(
            Point3::new(0.2, 2.0, 0.5),
            Vector3::x(),
            Vector3::z(),
            0.6,
            0.8,
            0.02,
            eye,
            20,
        )
        .transformed(&t_cam_world);
        let both = [background.clone(), transient];
        map.update(&both, &pose, 0.0, &cam);
        let report = map.update(&both, &pose, 0.1, &cam);
        assert_eq!(report.added_views, 2);
        assert_eq!(map.segments().len(), 2);
        let mut frames = 0;
        while map.segments().len() > 1 && frames < 20 {
            map.update(
                std::slice::from_ref(&background),
                &pose,
                0.2 + frames as f64,
                &cam,
            );
            frames += 1;
        }
        assert_eq!(frames, 6);
        let wall_segment = &map.segments()[0];
        assert_eq!(wall_segment.views.len(), 8);
        // Mature: eol reached 4 + 7·2 and is no longer decremented.
        assert_eq!(wall_segment.eol, 18);
        let frozen = map.to_localization_map(ViewMapConfig::default().global_min_eol);
        assert_eq!(frozen.len(), 1);
        assert_eq!(frozen.segments[0].views.len(), 8);
        assert!(frozen.segments[0].segment.plane.normal.y < -0.999);
        assert!((frozen.segments[0].segment.area_m2() - 4.0).abs() < 0.2);
    }

    #[test]
    fn a_view_spanning_two_segments_merges_them() {
        let mut map = map(false);
        let cam = PinholeCamera::kinect_like();
        let eye = Point3::new(0.8, 0.0, 1.0);
        let pose = camera_looking_north(eye);
        let t_cam_world = pose.inverse();
        // Two pieces of one wall whose centres are too far apart for eq. 8 ...
        let left = wall(0.0, 3.0, 1.0, eye).transformed(&t_cam_world);
        let right = wall(0.6, 3.0, 1.0, eye).transformed(&t_cam_world);
        assert!(geometry_match(&left.stats, &right.stats, 2.0).is_none());
        let report = map.update(&[left, right], &pose, 0.0, &cam);
        assert_eq!(report.new_segments, 2);
        // ... and a view between them that passes eq. 8 both ways with each.
        let middle = wall(0.3, 3.0, 1.0, eye).transformed(&t_cam_world);
        let report = map.update(std::slice::from_ref(&middle), &pose, 0.1, &cam);
        assert_eq!((report.merged_segments, report.added_views), (1, 1));
        assert_eq!(map.segments().len(), 1);
        let merged = &map.segments()[0];
        assert_eq!(merged.id, 0);
        assert_eq!(merged.views.len(), 3);
        // The larger counter of the two (4) plus one added view.
        assert_eq!(merged.eol, 6);
        // From then on a view of either piece joins the merged segment.
        let report = map.update(std::slice::from_ref(&middle), &pose, 0.2, &cam);
        assert_eq!((report.added_views, report.new_segments), (1, 0));
        let frozen = map.to_localization_map(i32::MIN);
        assert_eq!(frozen.len(), 1);
        assert!((frozen.segments[0].segment.area_m2() - 3.2).abs() < 0.15);
    }

    #[test]
    fn freezing_joins_touching_coplanar_segments_but_not_a_face_in_front() {
        let mut map = map(false);
        let cam = PinholeCamera::kinect_like();
        let eye = Point3::new(1.0, 0.0, 1.0);
        let pose = camera_looking_north(eye);
        let t_cam_world = pose.inverse();
        // Two pieces 5 cm apart that no view spans, and a box face 5 cm in front of the wall.
        let left = wall(0.0, 3.0, 1.0, eye);
        let right = wall(1.05, 3.0, 1.0, eye);
        let face = box_face_in_front(eye);
        let observed: Vec<Segment> = [left, right, face]
            .iter()
            .map(|s| s.transformed(&t_cam_world))
            .collect();
        map.update(&observed, &pose, 0.0, &cam);
        assert_eq!(map.segments().len(), 3);
        let frozen = map.to_localization_map(i32::MIN);
        assert_eq!(frozen.len(), 2);
        let joined = &frozen.segments[0];
        assert_eq!((joined.id, joined.views.len()), (0, 2));
        // The outline bridges the gap: 2.05 m × 2 m.
        assert!(
            (joined.segment.area_m2() - 4.1).abs() < 0.1,
            "{}",
            joined.segment.area_m2()
        );
        assert_eq!(
            (frozen.segments[1].id, frozen.segments[1].views.len()),
            (2, 1)
        );
    }

    #[test]
    fn local_map_drops_views_beyond_the_horizon() {
        let mut map = map(true);
        let cam = PinholeCamera::kinect_like();
        let eye = Point3::new(0.5, 0.0, 1.0);
        let pose = camera_looking_north(eye);
        let t_cam_world = pose.inverse();
        let left = wall(-0.5, 3.0, 1.0, eye).transformed(&t_cam_world);
        let right = wall(0.7, 3.0, 0.8, eye).transformed(&t_cam_world);
        map.update(std::slice::from_ref(&left), &pose, 0.0, &cam);
        map.update(std::slice::from_ref(&right), &pose, 1.0, &cam);
        assert_eq!(map.segments().len(), 2);
        for t in [1.5, 2.5] {
            map.update(std::slice::from_ref(&right), &pose, t, &cam);
        }
        // At t = 2.5 the left piece's only view (t = 0) is older than 2 s.
        assert_eq!(map.segments().len(), 1);
        assert!(map.segments()[0].views.iter().all(|v| v.timestamp >= 0.5));
    }

    #[test]
    fn measured_segment_removes_the_lateral_inflation_from_the_plane_fit() {
        let eye = Point3::new(0.5, 0.0, 1.5);
        // Looking north and 35° down at the wall y = 3.
        let pitch = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -35f64.to_radians());
        let level = camera_looking_north(eye);
        let pose = Pose::from_parts(level.translation, pitch * level.rotation);
        // A low strip (a cabinet face): 1 m × 0.3 m.
        let strip = rectangle(
            Point3::new(0.0, 3.0, 0.5),
            Vector3::x(),
            Vector3::z(),
            1.0,
            0.3,
            0.02,
            eye,
            5,
        );
        let observed = strip.transformed(&pose.inverse());
        let view = SegmentView::from_observation(&observed, &pose, 0.0, 0.05, 0.05);
        let tilt = |stats: &PointStats| {
            let fit = stats.fit().expect("a plane");
            fit.plane.normal.y.abs().min(1.0).acos().to_degrees()
        };
        assert!(tilt(&view.segment.stats) > 1.0);
        let measured = view.measured_segment(0.05);
        assert!(tilt(&measured.stats) < 1e-6);
        assert!((measured.stats.scatter - strip.stats.scatter).norm() < 1e-6);
    }

    #[test]
    fn view_points_keep_the_nearest_point_per_voxel() {
        let points = [
            Point3::new(0.01, 0.01, 1.04),
            Point3::new(0.02, 0.02, 1.01),
            Point3::new(0.2, 0.0, 1.0),
        ];
        let kept = nearest_per_voxel(&points, 0.05);
        assert_eq!(kept.len(), 2);
        assert!(kept.contains(&points[1]));
        assert!(kept.contains(&points[2]));
    }
}
