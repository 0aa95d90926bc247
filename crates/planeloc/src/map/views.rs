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
//!    test `sqrt(e(I, 0)) < τ_g` (eq. 8) in both directions, the one with the smallest error
//!    if several do; otherwise it starts a new segment;
//! 3. end of life: init `eol_init`, `+eol_inc` per added view, `−eol_dec` when seen at more
//!    than `eol_min_visible_pixels` without a new view unless mature (`eol ≥ eol_mature`);
//!    removed at ≤ 0;
//! 4. a local map keeps only the views of the last `local_horizon_s` seconds; segments left
//!    without views are dropped. A global map keeps all.
//!
//! The error `e_{c,v}(I, 0)` of eq. 9 — the mean squared Mahalanobis distance of one view's
//! points to the other's Gaussian — is the pose solver's
//! [`mahalanobis_error`](crate::localize::pose::virtual_points::mahalanobis_error) at the
//! identity (closed form from the statistics, eigenvalues floored at 1 mm²).
//!
//! Deliberate differences: a view's voxel keeps the point nearest to the observing camera
//! (the reference code keeps the lowest depth variance, which grows with depth, so it is the
//! same point for a depth-only noise model); the covariance is the measured scatter plus the
//! lateral part `σ_xy` of the eq. 5 per-point covariance, the depth part being already in the
//! measured spread.

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Point3, Vector3};

use crate::camera::PinholeCamera;
use crate::config::ViewMapConfig;
use crate::geometry::{PointStats, Pose, PoseDifference};
use crate::localize::pose::virtual_points::mahalanobis_error;
use crate::segment::Segment;

use super::visibility::VisibilityParams;
use super::{LocalizationMap, MapSegment, RebuildParams, merge_segments, visible_pixels};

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
        let mut inflated = segment_in_cam.clone();
        let lateral = inflated.stats.n * point_sigma_xy * point_sigma_xy;
        inflated.stats.scatter += Matrix3::from_diagonal(&Vector3::new(lateral, lateral, 0.0));
        let mut segment = inflated.transformed(t_map_cam);
        segment.points = nearest_per_voxel(&segment_in_cam.points, voxel)
            .iter()
            .map(|p| t_map_cam * p)
            .collect();
        Self {
            segment,
            t_map_cam: *t_map_cam,
            timestamp,
        }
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
        let key = [p.x, p.y, p.z].map(|c| (c / voxel).floor() as i64);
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
            .iter()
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
            .iter()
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
        let assignments: Vec<Option<usize>> = views
            .iter()
            .map(|view| {
                candidates
                    .iter()
                    .filter_map(|(i, chosen)| {
                        let err = geometry_match(
                            &view.segment.stats,
                            &chosen.segment.stats,
                            c.max_mahalanobis_rms,
                        )?;
                        Some((*i, err))
                    })
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|(i, _)| i)
            })
            .collect();
        let mut observed = vec![false; self.segments.len()];
        for (view, target) in views.into_iter().zip(assignments) {
            match target.and_then(|i| self.segments.get_mut(i).map(|s| (i, s))) {
                Some((i, segment)) => {
                    segment.views.push(view);
                    segment.eol += self.config.eol_inc;
                    if let Some(o) = observed.get_mut(i) {
                        *o = true;
                    }
                    report.added_views += 1;
                }
                None => {
                    self.segments.push(ViewSegment {
                        id: self.next_id,
                        views: vec![view],
                        eol: self.config.eol_init,
                    });
                    self.next_id += 1;
                    report.new_segments += 1;
                }
            }
        }
        report.removed = self.decay(&counts, &observed, timestamp);
        report
    }

    /// End of life for visible, unobserved, immature segments; the time horizon; returns the
    /// number of segments removed.
    fn decay(&mut self, counts: &[usize], observed: &[bool], timestamp: f64) -> usize {
        let c = &self.config;
        for (i, s) in self.segments.iter_mut().enumerate() {
            let seen = counts.get(i).is_some_and(|&n| n > c.eol_min_visible_pixels);
            let matched = observed.get(i).copied().unwrap_or(false);
            if seen && !matched && s.eol < c.eol_mature {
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
    /// views ([`super::merge_segments`]).
    pub fn to_localization_map(&self, min_eol: i32) -> LocalizationMap {
        LocalizationMap {
            segments: self
                .segments
                .iter()
                .filter(|s| s.eol >= min_eol)
                .filter_map(|s| {
                    let parts: Vec<&Segment> = s.views.iter().map(|v| &v.segment).collect();
                    Some(MapSegment {
                        id: s.id,
                        segment: merge_segments(&parts, &self.rebuild)?,
                        views: s.views.clone(),
                    })
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::test_support::rectangle;
    use nalgebra::{Matrix3, Translation3, UnitQuaternion, Vector3};

    fn map(local: bool) -> ViewMap {
        let rebuild = RebuildParams {
            hull_voxel: 0.01,
            hull_alpha: 0.1,
            hull_simplify: 0.0025,
            points_voxel: 0.05,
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

    fn wall(x0: f64, y: f64, w: f64, eye: Point3<f64>) -> Segment {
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
