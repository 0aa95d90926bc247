//! The PlaneLoc merged segment map ([RAS19] §3.2–3.4, Algorithm 1; SPEC §3).
//!
//! Each frame's segments (camera frame) are moved into the map frame with the frame's pose and
//! matched against the map segments the camera could see (depth buffer, more than `τ_mpix`
//! pixels). A new segment matches a visible map segment when the normals differ by less than
//! `τ_mnorm`, both point-to-plane metrics `f(s,m)`, `f(m,s)` ([RAS19] eq. 5–6) are below
//! `τ_mmet`, the histogram distance ([RAS19] eq. 7) is below `τ_mhist` and the hulls overlap by
//! more than `τ_marea` of one of the two areas. With no match the segment is added with
//! end-of-life `l_init`; with one it is merged ([`super::merge_segments`]); with two or more a
//! *pending association* keyed by the matched set is created (`l_init`) or bumped (`+l_inc`).
//! After the frame, pending associations above `l_exe` are executed (their segments merged
//! into one), all pending ones lose `l_dec` and those at ≤ 0 are dropped; visible map segments
//! that nothing matched lose `l_dec` and are removed at ≤ 0; matched ones gain `l_inc`.
//!
//! Deliberate choices where the paper is silent: the map segments of a set that a new segment
//! matched ambiguously count as observed (no `l_dec`, no `l_inc`); an executed association
//! keeps the smallest id and the largest end-of-life of its members; associations naming
//! segments that no longer exist are executed on the survivors (dropped if fewer than two).
//! As in the reference code, every `full_merge_interval` frames a full pass merges map
//! segments that match each other by the same criteria (groups joined transitively); a last
//! pass runs when the map is frozen ([`MergedMap::to_localization_map`]), so duplicates
//! created after the last periodic pass (or in maps shorter than the interval) do not reach
//! the localizer as duplicate candidates.
//!
//! Deliberate addition to the match test: segments coplanar within the stricter
//! `touch_max_plane_metric` (≈ 3 cm RMS instead of τ_mmet's ≈ 14 cm) also match when their
//! outlines, projected on one plane, touch, overlap by any amount or come within
//! `touch_max_gap` ([`super::hull_gap`]). The paper's overlap ratio alone keeps a wall seen
//! piecewise (a partial view overlapping a large segment by less than 30 % of both, strips
//! between shelf boards) as many segments that never merge; the merged outline closes such
//! gaps ([`super::merge_segments`]).
//!
//! Speed (ours; the outlines and clouds are those of merging each observation at once): a
//! merge appends the observation's points to the map segment's cloud, which is projected onto
//! its plane and voxel-filtered ([`super::compact_points`]) once it has doubled since its last
//! filter. A merge updates the statistics, plane and appearance at once, but the outline union
//! and the points wait ([`MergedSegment::rebuild_outline`]): matching reads no points, and it
//! reads a map segment's outline only after the normal, plane and colour tests pass, so only
//! then are that segment's waiting merges done, in order. The rest, and the filters due, run
//! after the frame's merges, in parallel over segments. On redkitchen 0..500 (4 260 merges),
//! 1 205 outline tests had to bring a segment up to date first, and the update took
//! 0.75–0.96 of the time of merging at once (six alternating rounds, medians 3.2 → 2.6 ms).

use std::collections::BTreeSet;

use rayon::prelude::*;

use crate::camera::PinholeCamera;
use crate::config::MergedMapConfig;
use crate::geometry::{Plane, Pose};
use crate::segment::Segment;

use super::visibility::VisibilityParams;
use super::{
    LocalizationMap, MapSegment, MergedSurface, RebuildParams, compact_points, connected_groups,
    hull_gap, merge_segments, merged_hull, plane_metric, projected_and_filtered, visible_pixels,
};

/// A segment of the merged map, in the map frame.
#[derive(Debug, Clone, PartialEq)]
pub struct MergedSegment {
    /// Identifier, unique within the map, never reused.
    pub id: u32,
    /// Merged geometry and appearance in the map frame. Its cloud may still hold raw points
    /// of recent merges; [`MergedMap::to_localization_map`] returns it filtered.
    pub segment: Segment,
    /// End-of-life value `l_s`.
    pub eol: i32,
    /// Number of observations merged into it.
    pub observations: u32,
    /// Point count right after the last [`compact_points`]: points merged since are kept raw
    /// until they double the cloud (amortised O(1) per point instead of a full re-filter on
    /// every merge).
    compacted_len: usize,
    /// Observations merged during the running [`MergedMap::update`] whose outlines and points
    /// `segment` does not hold yet (module doc); empty between updates.
    unmerged: Vec<Unmerged>,
}

/// An observation merged into a map segment whose statistics, plane and appearance hold it
/// already, but whose outline and points wait for [`MergedSegment::rebuild_outline`].
#[derive(Debug, Clone, PartialEq)]
struct Unmerged {
    /// The observation, in the map frame.
    observation: Segment,
    /// The segment's plane before the merge: a compaction due before it projects onto it.
    plane_before: Plane,
    /// The segment's plane after the merge, on which the outlines are united.
    plane_after: Plane,
    /// Whether the observation's image area was the larger (its outline is the last
    /// fallback of the union, [`merged_hull`]).
    larger: bool,
}

impl MergedSegment {
    /// The segment with its cloud projected onto the plane and voxel-filtered.
    fn compacted(&self, voxel: f64) -> Segment {
        let mut segment = self.segment.clone();
        if segment.points.len() > self.compacted_len {
            compact_points(&mut segment, voxel);
        }
        segment
    }

    /// Compacts the cloud onto `plane` if it has doubled since the last compaction. A merge
    /// leaves that to the end of [`MergedMap::update`]'s merges (module doc) or to the next
    /// merge into the segment, whichever comes first.
    fn compact_if_grown(&mut self, plane: &Plane, voxel: f64) {
        if self.segment.points.len() > 2 * self.compacted_len {
            self.segment.points = projected_and_filtered(&self.segment.points, plane, voxel);
            self.compacted_len = self.segment.points.len();
        }
    }

    /// Merges observation `new` (map frame) into the segment: statistics, plane, histogram,
    /// descriptor, image area and mask at once, the outline and points later
    /// ([`Self::rebuild_outline`]).
    fn merge(&mut self, new: Segment) {
        let plane_before = self.segment.plane;
        let Some(surface) = MergedSurface::of(&[&self.segment, &new]) else {
            return;
        };
        let larger = surface.largest == 1;
        if larger {
            self.segment.image_area_px = new.image_area_px;
            self.segment.mask = new.mask.clone();
        }
        self.segment.stats = surface.stats;
        self.segment.plane = surface.plane;
        self.segment.histogram = surface.histogram;
        self.segment.descriptor = surface.descriptor;
        self.unmerged.push(Unmerged {
            observation: new,
            plane_before,
            plane_after: surface.plane,
            larger,
        });
    }

    /// Brings the outline and the points up to date with the merges waiting, in their order,
    /// each as [`super::merge_segments`] would have merged it at once (without its final
    /// compaction: a compaction due comes before the next merge or at the end of the update).
    fn rebuild_outline(&mut self, params: &RebuildParams) {
        for u in std::mem::take(&mut self.unmerged) {
            self.compact_if_grown(&u.plane_before, params.points_voxel);
            self.segment.points.extend_from_slice(&u.observation.points);
            let own = &self.segment.hull;
            let largest = if u.larger { &u.observation.hull } else { own };
            self.segment.hull = merged_hull(
                &[own, &u.observation.hull],
                &u.plane_after,
                &self.segment.points,
                largest,
                params,
            );
        }
    }
}

/// A postponed merge of two or more map segments ([RAS19] §3.2).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PendingAssociation {
    /// Ids of the map segments to merge, ascending.
    pub segment_ids: BTreeSet<u32>,
    /// End-of-life value `l_a`.
    pub eol: i32,
}

/// What one [`MergedMap::update`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MergedUpdateReport {
    /// Map segments the camera could see.
    pub visible: usize,
    /// New segments merged into a single map segment.
    pub merged: usize,
    /// New segments added to the map.
    pub added: usize,
    /// New segments that matched two or more map segments.
    pub ambiguous: usize,
    /// Pending associations executed.
    pub executed: usize,
    /// Map segments removed by their end-of-life counter.
    pub removed: usize,
    /// Map segments absorbed into others by the periodic full merge pass.
    pub fully_merged: usize,
}

/// The PlaneLoc map of merged planar segments.
#[derive(Debug, Clone)]
pub struct MergedMap {
    config: MergedMapConfig,
    rebuild: RebuildParams,
    visibility: VisibilityParams,
    segments: Vec<MergedSegment>,
    pending: Vec<PendingAssociation>,
    next_id: u32,
    frames: usize,
}

impl MergedMap {
    /// An empty map. `rebuild` says how merged hulls and clouds are recomputed, `visibility`
    /// the depth range of the sensor (its clip and tolerance are taken from `config`).
    pub fn new(
        config: MergedMapConfig,
        rebuild: RebuildParams,
        visibility: VisibilityParams,
    ) -> Self {
        let visibility = VisibilityParams {
            near_clip: config.visibility_near_clip,
            behind_tolerance: config.visibility_depth_tolerance,
            ..visibility
        };
        Self {
            config,
            rebuild,
            visibility,
            segments: Vec::new(),
            pending: Vec::new(),
            next_id: 0,
            frames: 0,
        }
    }

    /// The map segments, in ascending id order.
    pub fn segments(&self) -> &[MergedSegment] {
        &self.segments
    }

    /// The pending associations.
    pub fn pending(&self) -> &[PendingAssociation] {
        &self.pending
    }

    /// Integrates one frame's segments (camera frame) observed from `t_world_cam`
    /// (Algorithm 1 of [RAS19]).
    pub fn update(
        &mut self,
        segments_in_cam: &[Segment],
        t_world_cam: &Pose,
        camera: &PinholeCamera,
    ) -> MergedUpdateReport {
        let mut report = MergedUpdateReport::default();
        let counts = visible_pixels(
            self.segments.iter().map(|s| &s.segment),
            t_world_cam,
            camera,
            &self.visibility,
        );
        let visible: Vec<u32> = self
            .segments
            .iter()
            .zip(&counts)
            .filter(|(_, c)| **c > self.config.min_visible_pixels)
            .map(|(s, _)| s.id)
            .collect();
        report.visible = visible.len();
        let mut observed: BTreeSet<u32> = BTreeSet::new();
        for new_in_cam in segments_in_cam {
            let new = new_in_cam.transformed(t_world_cam);
            let matches = self.matching(&new, &visible);
            match matches.len() {
                0 => {
                    self.add(new);
                    report.added += 1;
                }
                1 => {
                    if let Some(&id) = matches.first() {
                        self.merge_into(id, new);
                        observed.insert(id);
                        report.merged += 1;
                    }
                }
                _ => {
                    observed.extend(matches.iter().copied());
                    self.bump_pending(matches);
                    report.ambiguous += 1;
                }
            }
        }
        // the outlines and compactions the merges left, in parallel: matching reads no
        // points and reads an outline only after its merges are done, so each outline and
        // cloud is what merging and compacting at once gives
        let rebuild = self.rebuild;
        self.segments.par_iter_mut().for_each(|m| {
            m.rebuild_outline(&rebuild);
            let plane = m.segment.plane;
            m.compact_if_grown(&plane, rebuild.points_voxel);
        });
        report.executed = self.execute_pending();
        report.removed = self.decay_unobserved(&visible, &observed);
        self.frames += 1;
        if self
            .frames
            .is_multiple_of(self.config.full_merge_interval.max(1))
        {
            report.fully_merged = self.merge_matching_segments();
        }
        report
    }

    /// Whether new segment `s` and map segment `m` (both in the map frame) are observations
    /// of the same surface ([RAS19] §3.4): normals, histograms and both plane metrics `f`
    /// agree, and the hulls overlap by more than `τ_marea` of one of them — or, for segments
    /// coplanar within `touch_max_plane_metric`, the outlines touch or overlap at all (come
    /// within `touch_max_gap`).
    pub fn matches(&self, s: &Segment, m: &Segment) -> bool {
        surfaces_agree(&self.config, s, m)
            .is_some_and(|metric| outlines_agree(&self.config, s, m, metric))
    }

    /// The ids of the `visible` map segments that new segment `s` matches
    /// ([`Self::matches`]). A map segment's merges of this update are rebuilt
    /// ([`MergedSegment::rebuild_outline`]) before its outline is read.
    fn matching(&mut self, s: &Segment, visible: &[u32]) -> BTreeSet<u32> {
        let mut found = BTreeSet::new();
        for &id in visible {
            let Ok(i) = self.segments.binary_search_by_key(&id, |m| m.id) else {
                continue;
            };
            let Some(m) = self.segments.get_mut(i) else {
                continue;
            };
            let Some(metric) = surfaces_agree(&self.config, s, &m.segment) else {
                continue;
            };
            m.rebuild_outline(&self.rebuild);
            if outlines_agree(&self.config, s, &m.segment, metric) {
                found.insert(id);
            }
        }
        found
    }

    /// The map frozen for localization, keeping segments with `eol ≥ min_eol`
    /// (`local_min_eol` for local maps; `i32::MIN` keeps all), after a last full merge pass
    /// over the kept segments (so the frozen map does not depend on where the periodic pass
    /// happened to fall).
    pub fn to_localization_map(&self, min_eol: i32) -> LocalizationMap {
        let kept: Vec<&MergedSegment> = self.segments.iter().filter(|s| s.eol >= min_eol).collect();
        let segments = self
            .matching_groups(&kept)
            .into_iter()
            .filter_map(|group| {
                let members: Vec<&MergedSegment> =
                    group.iter().filter_map(|&i| kept.get(i).copied()).collect();
                let id = members.iter().map(|m| m.id).min()?;
                let segment = match members.as_slice() {
                    [single] => single.compacted(self.rebuild.points_voxel),
                    _ => {
                        let parts: Vec<&Segment> = members.iter().map(|m| &m.segment).collect();
                        merge_segments(&parts, &self.rebuild)?
                    }
                };
                Some(MapSegment {
                    id,
                    segment,
                    views: Vec::new(),
                })
            })
            .collect::<Vec<_>>();
        let mut segments = segments;
        segments.sort_by_key(|s| s.id);
        LocalizationMap {
            segments,
            gravity: None,
        }
    }

    fn add(&mut self, segment: Segment) {
        self.segments.push(MergedSegment {
            id: self.next_id,
            compacted_len: segment.points.len(),
            segment,
            eol: self.config.eol_init,
            observations: 1,
            unmerged: Vec::new(),
        });
        self.next_id += 1;
    }

    fn merge_into(&mut self, id: u32, new: Segment) {
        let inc = self.config.eol_inc;
        if let Ok(i) = self.segments.binary_search_by_key(&id, |s| s.id)
            && let Some(m) = self.segments.get_mut(i)
        {
            m.merge(new);
            m.eol += inc;
            m.observations += 1;
        }
    }

    fn bump_pending(&mut self, segment_ids: BTreeSet<u32>) {
        match self
            .pending
            .iter_mut()
            .find(|p| p.segment_ids == segment_ids)
        {
            Some(p) => p.eol += self.config.eol_inc,
            None => self.pending.push(PendingAssociation {
                segment_ids,
                eol: self.config.eol_init,
            }),
        }
    }

    /// Executes pending associations above `l_exe`, then decays and drops the rest; returns
    /// how many were executed.
    fn execute_pending(&mut self) -> usize {
        let (ready, waiting): (Vec<_>, Vec<_>) = std::mem::take(&mut self.pending)
            .into_iter()
            .partition(|p| p.eol > self.config.eol_execute);
        let executed = ready
            .iter()
            .filter(|p| self.merge_set(&p.segment_ids))
            .count();
        let dec = self.config.eol_dec;
        self.pending = waiting
            .into_iter()
            .map(|p| PendingAssociation {
                eol: p.eol - dec,
                ..p
            })
            .filter(|p| p.eol > 0)
            .collect();
        executed
    }

    /// Merges the existing segments among `ids` into the one with the smallest id; false if
    /// fewer than two of them exist.
    fn merge_set(&mut self, ids: &BTreeSet<u32>) -> bool {
        let (members, rest): (Vec<_>, Vec<_>) = std::mem::take(&mut self.segments)
            .into_iter()
            .partition(|s| ids.contains(&s.id));
        self.segments = rest;
        if members.len() < 2 {
            self.insert_sorted(members);
            return false;
        }
        let parts: Vec<&Segment> = members.iter().map(|m| &m.segment).collect();
        let merged = merge_segments(&parts, &self.rebuild).and_then(|segment| {
            Some(MergedSegment {
                id: members.iter().map(|m| m.id).min()?,
                compacted_len: segment.points.len(),
                segment,
                eol: members.iter().map(|m| m.eol).max()?,
                observations: members.iter().map(|m| m.observations).sum(),
                unmerged: Vec::new(),
            })
        });
        self.insert_sorted(merged);
        true
    }

    /// Inserts segments keeping the ascending id order.
    fn insert_sorted(&mut self, segments: impl IntoIterator<Item = MergedSegment>) {
        for m in segments {
            let at = self.segments.partition_point(|s| s.id < m.id);
            self.segments.insert(at, m);
        }
    }

    /// The full merge pass: map segments that match each other are merged, groups joined
    /// transitively; returns how many segments were absorbed.
    pub fn merge_matching_segments(&mut self) -> usize {
        let all: Vec<&MergedSegment> = self.segments.iter().collect();
        let sets: Vec<BTreeSet<u32>> = self
            .matching_groups(&all)
            .into_iter()
            .filter(|group| group.len() >= 2)
            .map(|group| {
                group
                    .iter()
                    .filter_map(|&i| all.get(i).map(|s| s.id))
                    .collect()
            })
            .collect();
        let mut absorbed = 0;
        for ids in &sets {
            if self.merge_set(ids) {
                absorbed += ids.len() - 1;
            }
        }
        absorbed
    }

    /// The indices of `segments` grouped by [`MergedMap::matches`], joined transitively.
    fn matching_groups(&self, segments: &[&MergedSegment]) -> Vec<Vec<usize>> {
        connected_groups(
            segments.len(),
            |i, j| matches!((segments.get(i), segments.get(j)), (Some(a), Some(b)) if self.matches(&a.segment, &b.segment)),
        )
    }

    /// Applies the end-of-life rules to visible map segments; returns how many were removed.
    fn decay_unobserved(&mut self, visible: &[u32], observed: &BTreeSet<u32>) -> usize {
        let dec = self.config.eol_dec;
        for s in &mut self.segments {
            if visible.contains(&s.id) && !observed.contains(&s.id) {
                s.eol -= dec;
            }
        }
        let before = self.segments.len();
        self.segments.retain(|s| s.eol > 0);
        before - self.segments.len()
    }
}

/// The tests of [`MergedMap::matches`] that do not read the outlines: normals, both plane
/// metrics `f` and histograms agree. The plane metric when they do.
fn surfaces_agree(c: &MergedMapConfig, s: &Segment, m: &Segment) -> Option<f64> {
    if s.plane.angle_to(&m.plane) >= c.max_normal_angle_deg.to_radians() {
        return None;
    }
    let metric = plane_metric(s, m);
    if metric >= c.max_plane_metric {
        return None;
    }
    (s.histogram.l1_distance(&m.histogram) < c.max_hist_distance).then_some(metric)
}

/// The outline test of [`MergedMap::matches`] for segments whose surfaces agree with plane
/// metric `metric`: the hulls overlap by more than `τ_marea` of one of them, or touch (come
/// within `touch_max_gap`) when coplanar within `touch_max_plane_metric`.
fn outlines_agree(c: &MergedMapConfig, s: &Segment, m: &Segment, metric: f64) -> bool {
    if metric < c.touch_max_plane_metric && hull_gap(&m.hull, &s.hull) <= c.touch_max_gap {
        return true;
    }
    let intersection = m.hull.intersection_area(&s.hull);
    let ratio = |area: f64| if area > 0.0 { intersection / area } else { 0.0 };
    ratio(s.area_m2()).max(ratio(m.area_m2())) > c.min_overlap
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::merge_with_points;
    use crate::map::test_support::{box_face_in_front, rectangle, wall};
    use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};

    fn map() -> MergedMap {
        let rebuild = RebuildParams {
            hull_voxel: 0.01,
            hull_alpha: 0.1,
            hull_simplify: 0.0025,
            points_voxel: 0.02,
            bridge_gap: 0.1,
        };
        MergedMap::new(
            MergedMapConfig::default(),
            rebuild,
            VisibilityParams::default(),
        )
    }

    /// A camera at `eye` looking along world +y (world z up), as a camera-to-world pose.
    fn camera_looking_north(eye: Point3<f64>) -> Pose {
        // Camera axes in the world: x = east, y = down, z = north.
        let r = nalgebra::Matrix3::from_columns(&[Vector3::x(), -Vector3::z(), Vector3::y()]);
        let rot = UnitQuaternion::from_matrix(&r);
        Pose::from_parts(Translation3::from(eye.coords), rot)
    }

    #[test]
    fn repeated_observations_merge_into_one_segment() {
        let mut map = map();
        let cam = PinholeCamera::kinect_like();
        let eye = Point3::new(0.5, 0.0, 1.0);
        let pose = camera_looking_north(eye);
        let observed = wall(-0.5, 3.0, 2.0, eye).transformed(&pose.inverse());
        for _ in 0..5 {
            map.update(std::slice::from_ref(&observed), &pose, &cam);
        }
        assert_eq!(map.segments().len(), 1);
        let s = &map.segments()[0];
        assert_eq!(s.observations, 5);
        assert_eq!(s.eol, 4 + 4 * 2);
        assert!((s.segment.plane.normal.y + 1.0).abs() < 1e-9);
        assert!((s.segment.area_m2() - 4.0).abs() < 0.1);
    }

    #[test]
    fn transient_object_disappears_through_end_of_life() {
        let mut map = map();
        let cam = PinholeCamera::kinect_like();
        let eye = Point3::new(0.5, 0.0, 1.0);
        let pose = camera_looking_north(eye);
        let t_cam_world = pose.inverse();
        let background = wall(-0.5, 3.0, 2.0, eye).transformed(&t_cam_world);
        // A box face 1 m in front of the wall, seen in two frames only.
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
        map.update(&both, &pose, &cam);
        map.update(&both, &pose, &cam);
        assert_eq!(map.segments().len(), 2);
        let mut frames_until_gone = 0;
        while map.segments().len() > 1 && frames_until_gone < 20 {
            map.update(std::slice::from_ref(&background), &pose, &cam);
            frames_until_gone += 1;
        }
        // l = 4 + 2 = 6 after two sightings, then −1 per frame in which it is visible.
        assert_eq!(frames_until_gone, 6);
        assert_eq!(map.segments().len(), 1);
        assert!(map.segments()[0].segment.plane.normal.y < -0.999);
    }

    #[test]
    fn wall_seen_in_two_pieces_merges_through_pending_association() {
        let mut map = map();
        let cam = PinholeCamera::kinect_like();
        let eye = Point3::new(1.0, 0.0, 1.0);
        let pose = camera_looking_north(eye);
        let t_cam_world = pose.inverse();
        // First two separate pieces with a 4 cm gap (their hulls do not overlap each other).
        let left = wall(0.0, 3.0, 0.98, eye).transformed(&t_cam_world);
        let right = wall(1.02, 3.0, 0.98, eye).transformed(&t_cam_world);
        map.update(&[left, right], &pose, &cam);
        assert_eq!(map.segments().len(), 2);
        // Then views spanning both pieces.
        let whole = wall(0.0, 3.0, 2.0, eye).transformed(&t_cam_world);
        let mut executed_at = None;
        for frame in 1..=6 {
            let report = map.update(std::slice::from_ref(&whole), &pose, &cam);
            if report.executed > 0 {
                executed_at = Some(frame);
                break;
            }
            assert_eq!(report.ambiguous, 1);
            assert_eq!(map.segments().len(), 2);
            assert_eq!(map.pending().len(), 1);
        }
        // l_a: 4 → 3, 5 → 4, 6 → 5, 7 > l_exe = 6 executes at the fourth spanning view.
        assert_eq!(executed_at, Some(4));
        assert_eq!(map.segments().len(), 1);
        assert!(map.pending().is_empty());
        assert!((map.segments()[0].segment.area_m2() - 4.0).abs() < 0.15);
        // Afterwards the spanning view merges directly.
        let report = map.update(std::slice::from_ref(&whole), &pose, &cam);
        assert_eq!(report.merged, 1);
    }

    /// `m` with `observations` merged one at a time, surface, outline and points at once
    /// ([`merge_with_points`]; a compaction due before each merge, onto the plane of the
    /// time, and one at the end): the reference for the deferred outlines of
    /// [`MergedMap::update`].
    fn merged_at_once(
        m: &MergedSegment,
        observations: &[Segment],
        rebuild: &RebuildParams,
        eol_inc: i32,
    ) -> MergedSegment {
        let mut m = m.clone();
        let voxel = rebuild.points_voxel;
        for new in observations {
            let plane = m.segment.plane;
            m.compact_if_grown(&plane, voxel);
            let mut points = m.segment.points.clone();
            points.extend_from_slice(&new.points);
            m.segment = merge_with_points(&[&m.segment, new], points, rebuild).expect("two parts");
            m.eol += eol_inc;
            m.observations += 1;
        }
        let plane = m.segment.plane;
        m.compact_if_grown(&plane, voxel);
        m
    }

    #[test]
    fn deferred_outlines_equal_merging_each_observation_at_once() {
        let mut map = map();
        let cam = PinholeCamera::kinect_like();
        let eye = Point3::new(1.0, 0.0, 1.0);
        let pose = camera_looking_north(eye);
        let t_cam_world = pose.inverse();
        map.update(
            &[wall(0.0, 3.0, 1.0, eye).transformed(&t_cam_world)],
            &pose,
            &cam,
        );
        let before = map.segments()[0].clone();
        // three pieces a centimetre off each other's planes, so that each merge refits the
        // plane: the second overlaps only the outline merged with the first (it is 0.7 m
        // from the map segment's own), and its merge doubles the cloud, compacted onto the
        // plane after the first merge
        let pieces = [
            wall(0.8, 3.01, 1.2, eye),
            wall(1.7, 2.995, 1.0, eye),
            wall(0.1, 3.005, 0.5, eye),
        ];
        let in_cam: Vec<Segment> = pieces.iter().map(|p| p.transformed(&t_cam_world)).collect();
        let report = map.update(&in_cam, &pose, &cam);
        assert_eq!((report.merged, report.added), (3, 0));
        let inc = MergedMapConfig::default().eol_inc;
        // the observations as the map saw them, moved into the map frame
        let in_world: Vec<Segment> = in_cam.iter().map(|s| s.transformed(&pose)).collect();
        let expected = merged_at_once(&before, &in_world, &map.rebuild, inc);
        assert!(
            expected.compacted_len > before.compacted_len,
            "no compaction"
        );
        let got = map.segments();
        assert_eq!(got.len(), 1);
        assert!(
            got[0] == expected,
            "the deferred merges differ from merging at once"
        );
    }

    #[test]
    fn full_merge_pass_joins_overlapping_duplicates() {
        let mut map = map();
        let cam = PinholeCamera::kinect_like();
        let eye = Point3::new(1.0, 0.0, 1.0);
        let pose = camera_looking_north(eye);
        let t_cam_world = pose.inverse();
        // Two overlapping pieces of one wall seen in one frame both enter the map.
        let a = wall(0.0, 3.0, 1.2, eye).transformed(&t_cam_world);
        let b = wall(0.8, 3.0, 1.2, eye).transformed(&t_cam_world);
        map.update(&[a, b], &pose, &cam);
        assert_eq!(map.segments().len(), 2);
        // Freezing runs the last pass without changing the map.
        let frozen = map.to_localization_map(i32::MIN);
        assert_eq!(frozen.len(), 1);
        assert_eq!(frozen.segments[0].id, 0);
        assert!((frozen.segments[0].segment.area_m2() - 4.0).abs() < 0.15);
        assert_eq!(map.segments().len(), 2);
        assert_eq!(map.merge_matching_segments(), 1);
        assert_eq!(map.segments().len(), 1);
        assert_eq!(map.segments()[0].id, 0);
        assert!((map.segments()[0].segment.area_m2() - 4.0).abs() < 0.15);
    }

    #[test]
    fn touching_coplanar_pieces_merge_but_a_face_in_front_of_the_wall_does_not() {
        let mut map = map();
        let cam = PinholeCamera::kinect_like();
        let eye = Point3::new(1.0, 0.0, 1.0);
        let pose = camera_looking_north(eye);
        let t_cam_world = pose.inverse();
        let left = wall(0.0, 3.0, 1.0, eye).transformed(&t_cam_world);
        map.update(std::slice::from_ref(&left), &pose, &cam);
        // A piece 5 cm to the right: no overlap at all, but within touch_max_gap.
        let right = wall(1.05, 3.0, 1.0, eye).transformed(&t_cam_world);
        let report = map.update(std::slice::from_ref(&right), &pose, &cam);
        assert_eq!((report.merged, report.added), (1, 0));
        assert_eq!(map.segments().len(), 1);
        // The merged outline bridges the gap: 2.05 m × 2 m.
        let area = map.segments()[0].segment.area_m2();
        assert!((area - 4.1).abs() < 0.1, "{area}");
        // A box face 5 cm in front of the wall, next to it in projection: f = 0.0025 passes
        // τ_mmet but not the touching test's 0.001, and there is no overlap.
        let face = box_face_in_front(eye);
        assert!(!map.matches(&face, &map.segments()[0].segment));
        let report = map.update(&[face.transformed(&t_cam_world)], &pose, &cam);
        assert_eq!((report.merged, report.added), (0, 1));
        assert_eq!(map.to_localization_map(i32::MIN).len(), 2);
    }

    #[test]
    fn parallel_offset_and_perpendicular_surfaces_do_not_match() {
        let map = map();
        let eye = Point3::new(0.5, 0.0, 1.0);
        let a = wall(0.0, 3.0, 1.0, eye);
        let shifted = rectangle(
            Point3::new(0.0, 3.2, 0.0),
            Vector3::x(),
            Vector3::z(),
            1.0,
            2.0,
            0.02,
            eye,
            5,
        );
        let floor = rectangle(
            Point3::new(0.0, 1.0, 0.0),
            Vector3::x(),
            Vector3::y(),
            1.0,
            2.0,
            0.02,
            eye,
            5,
        );
        let other_colour = rectangle(
            Point3::new(0.0, 3.0, 0.0),
            Vector3::x(),
            Vector3::z(),
            1.0,
            2.0,
            0.02,
            eye,
            25,
        );
        assert!(map.matches(&a, &wall(0.3, 3.0, 1.0, eye)));
        assert!(!map.matches(&a, &shifted));
        assert!(!map.matches(&a, &floor));
        // Hue and saturation both differ: 2 + 0 ≤ 4.5, so colour alone passes.
        assert!(map.matches(&a, &other_colour));
        assert!(!map.matches(&a, &wall(1.5, 3.0, 1.0, eye)));
    }
}
