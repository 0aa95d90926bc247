//! Global segments visible from a local map placed at a pose, for the matched-area ratio of
//! the PlaneLoc2 checks ([ACC22] §III, §V-B; SPEC §6 e).
//!
//! With a camera ([`Localizer::with_camera`]), the global segments are rendered into depth
//! buffers from (at most [`MAX_VISIBILITY_POSES`]) local view poses moved by `x*`, and a
//! segment's visible area is its largest pixel count above `min_visible_pixels`. Without a
//! camera, a global segment counts as visible when it faces a local view camera and its
//! bounding sphere reaches a local segment's; its area is its own image area.

use nalgebra::Point3;

use crate::camera::PinholeCamera;
use crate::geometry::Pose;
use crate::map::{LocalizationMap, visible_pixels};

use super::checks::{BoundingSphere, SegmentMatch, matched_area_ratio};
use super::localizer::Localizer;

/// Most local view poses from which global visibility is rendered for the matched-area
/// ratio (evenly spaced over the distinct poses).
pub const MAX_VISIBILITY_POSES: usize = 8;

impl Localizer<'_> {
    /// `min(α_m^l/α_t^l, α_m^g/α_t^g)` under `pose` ([ACC22] §III).
    pub(super) fn matched_ratio(
        &self,
        local: &LocalizationMap,
        pose: &Pose,
        matches: &[SegmentMatch],
    ) -> f64 {
        let local_entries: Vec<(f64, bool)> = local
            .segments
            .iter()
            .enumerate()
            .flat_map(|(i, s)| {
                let matched = matches.iter().any(|m| m.local == i);
                let areas: Vec<u32> = if s.views.is_empty() {
                    vec![s.segment.image_area_px]
                } else {
                    s.views.iter().map(|v| v.segment.image_area_px).collect()
                };
                areas.into_iter().map(move |a| (f64::from(a), matched))
            })
            .collect();
        let visible = self.visible_global_areas(local, pose);
        let global_entries: Vec<(f64, bool)> = visible
            .into_iter()
            .map(|(j, area)| (area, matches.iter().any(|m| m.global == j)))
            .collect();
        matched_area_ratio(&local_entries, &global_entries)
    }

    /// Camera poses of the local views in the global frame (distinct, evenly subsampled).
    fn local_view_poses(&self, local: &LocalizationMap, pose: &Pose) -> Vec<Pose> {
        let mut poses: Vec<Pose> = Vec::new();
        for view in local.segments.iter().flat_map(|s| &s.views) {
            let t_global_cam = pose * view.t_map_cam;
            let seen = poses.iter().any(|p| {
                (p.translation.vector - t_global_cam.translation.vector).norm() < 1e-9
                    && p.rotation.angle_to(&t_global_cam.rotation) < 1e-9
            });
            if !seen {
                poses.push(t_global_cam);
            }
        }
        if poses.is_empty() {
            poses.push(*pose);
        }
        let step = poses.len().div_ceil(MAX_VISIBILITY_POSES).max(1);
        poses.into_iter().step_by(step).collect()
    }

    /// `(global index, visible area)` of the global segments visible from the local views.
    fn visible_global_areas(&self, local: &LocalizationMap, pose: &Pose) -> Vec<(usize, f64)> {
        let camera_poses = self.local_view_poses(local, pose);
        let reach: Vec<BoundingSphere> = local
            .segments
            .iter()
            .map(|s| {
                let sphere = BoundingSphere::of(&s.segment.hull.vertices_3d());
                BoundingSphere {
                    center: pose * sphere.center,
                    radius: sphere.radius,
                }
            })
            .collect();
        match &self.camera {
            Some(camera) => self.rendered_areas(camera, &camera_poses),
            None => self
                .global
                .segments
                .iter()
                .enumerate()
                .filter(|(j, s)| {
                    let faces = camera_poses.iter().any(|c| {
                        s.segment
                            .plane
                            .signed_distance(&Point3::from(c.translation.vector))
                            > 0.0
                    });
                    let near = self
                        .shapes
                        .get(*j)
                        .is_some_and(|g| reach.iter().any(|r| r.touches(g.outline.sphere())));
                    faces && near
                })
                .map(|(j, s)| (j, f64::from(s.segment.image_area_px)))
                .collect(),
        }
    }

    /// Largest visible pixel count per global segment over the camera poses, for those
    /// seen above `min_visible_pixels`.
    fn rendered_areas(&self, camera: &PinholeCamera, camera_poses: &[Pose]) -> Vec<(usize, f64)> {
        let mut best = vec![0usize; self.global.segments.len()];
        for t_global_cam in camera_poses {
            let eye = Point3::from(t_global_cam.translation.vector);
            let in_range: Vec<usize> = self
                .shapes
                .iter()
                .enumerate()
                .filter(|(_, g)| {
                    let sphere = g.outline.sphere();
                    (sphere.center - eye).norm() <= self.visibility.depth_max + sphere.radius
                })
                .map(|(j, _)| j)
                .collect();
            let counts = visible_pixels(
                in_range
                    .iter()
                    .filter_map(|&j| self.global.segments.get(j))
                    .map(|s| &s.segment),
                t_global_cam,
                camera,
                &self.visibility,
            );
            for (&j, count) in in_range.iter().zip(counts) {
                if let Some(slot) = best.get_mut(j) {
                    *slot = (*slot).max(count);
                }
            }
        }
        best.into_iter()
            .enumerate()
            .filter(|&(_, c)| c > self.config.checks.min_visible_pixels)
            .map(|(j, c)| (j, c as f64))
            .collect()
    }
}
