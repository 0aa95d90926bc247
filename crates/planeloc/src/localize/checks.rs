//! Fail-safe checks on the density maximum `x*` ([ECMR17] §V-B eq. 18–20, [RAS19] §4.5
//! eq. 24–25, [ACC22] §III; SPEC §6 e).
//!
//! - Segment matching under `x*`: every local segment moved into the global frame is
//!   compared with every global segment whose bounding sphere it can reach, with the pair test
//!   of [`scoring`](super::scoring) (`f` both ways, hull overlap, one-sided normals).
//! - Distinct planes ([RAS19] §4.5): the matched segments of each side are merged into planes
//!   by union-find on the coplanarity test `f_(a,b) < τ` and `f_(b,a) < τ` (normals agreeing),
//!   so a wall split into pieces counts once; the smaller of the two counts is reported.
//! - Distinct matched pairs ([ACC22]): the smaller of the numbers of distinct local and of
//!   distinct global segments among the matches.
//! - Fitness ([RAS19] eq. 25): the *mean* squared distance from the local segments' points
//!   moved by `x*` to their nearest neighbour among the global map's segment points, found in
//!   a [`SurfaceIndex`] built once per global map. The paper writes a sum;
//!   the reference code and τ_res = 0.07 use the mean. **Ours:** each squared distance is
//!   capped at `fitness_max_distance²` (0.5 m). The paper's test assumes the global map
//!   covers everything the local map saw (its workshop map merged three sequences); where it
//!   does not, a few unobserved surfaces dominate the mean (one wall 1.5 m from any map
//!   point adds 2.25 m² per point) and correct poses fail. Capped, a point off the map costs
//!   at most 0.25 m², so the test still rejects a pose that leaves more than
//!   τ_res / 0.25 = 28 % of the local points 0.5 m or more off the map, but no longer one
//!   whose local map merely extends past the global map's edge. It is not what rejects
//!   look-alike places (repeated rooms, symmetric rooms, a corridor): there the wrong pose
//!   aligns the points as well as the right one, and the density-ratio and distinct-plane
//!   tests decide.
//!
//!   **Speed (ours):** the nearest-neighbour search is bounded by the cap (a point with no
//!   map point within 0.5 m scores the cap without a long search), which is exact for the
//!   capped metric; and the mean runs over every `fitness_sample_stride`-th point of
//!   each local segment (8 by default), or every `s`-th where that would give more than
//!   `fitness_max_samples` points (8000). The segments' points are a 1 cm voxel filter, in
//!   voxel-key order once a map has merged observations and in the image's raster order
//!   for a segment seen in one frame, so a fixed stride is an even, deterministic spatial
//!   sample (the figures that follow were measured with every cloud in key order). On the
//!   simulated workshop (six query windows, each at the true pose and five poses 0.1–1.4 m
//!   / up to 34° off) stride 8 moved the score by at most 0.23 % of τ_res (mean 0.07 %),
//!   while a 5 cm voxel filter of the local points (centroids, unweighted) moved it by up to
//!   12 %: partially filled edge cells weigh as much as full ones. One workshop
//!   localization (`benches/localize_workshop.rs` in planeloc-sim, 2 cores) fell from
//!   0.5–0.9 s to 0.07–0.1 s. Those windows hold 140–195 thousand points; at most 8000 of
//!   them (stride 18–25) moved the score of five windows, at the same six poses each, by at
//!   most 0.6 % of τ_res against stride 8 (mean 0.2 %; 6000 points: 0.5 %, 4000: 0.9 %). The
//!   real 15-frame redkitchen windows hold 24–43 thousand points, 3 000–5 300 at stride 8,
//!   so the cap leaves them alone.
//! - Matched-area ratio ([ACC22] §III): `min(α_m^l / α_t^l, α_m^g / α_t^g)` over the local
//!   segments and the global segments visible from the local views.
//!
//! Thresholds named `min_*` are inclusive lower bounds and `max_*` inclusive upper bounds, as
//! the reference code compares them (`score ≥ 1.0`, `distinct ≥ 6`, `fitness ≤ 0.07`).

use crate::union_find::UnionFind;

use nalgebra::{Matrix2, Matrix3, Point3, Vector2, Vector3};
use rayon::prelude::*;

use crate::config::EvaluationConfig;
use crate::geometry::{Plane, PointStats, Pose, perpendicular_basis};
use crate::map::LocalizationMap;

use super::scoring::{MovedSegment, SegmentGeometry};
use super::surface_index::{Nearest, SurfaceIndex};

/// A local segment matched to a global segment under a pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentMatch {
    /// Index of the local segment.
    pub local: usize,
    /// Index of the global segment.
    pub global: usize,
    /// Area of the co-observed hull part, m².
    pub overlap_area: f64,
}

/// A bounding sphere of a segment's hull, to skip hopeless comparisons.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundingSphere {
    /// Centre.
    pub center: Point3<f64>,
    /// Radius.
    pub radius: f64,
}

impl BoundingSphere {
    /// Sphere around the vertex centroid of `vertices`.
    pub fn of(vertices: &[Point3<f64>]) -> Self {
        let count = vertices.len().max(1) as f64;
        let center = Point3::from(
            vertices
                .iter()
                .map(|p| p.coords)
                .sum::<nalgebra::Vector3<f64>>()
                / count,
        );
        let radius = vertices
            .iter()
            .map(|p| (p - center).norm())
            .fold(0.0, f64::max);
        Self { center, radius }
    }

    /// Whether the two spheres intersect (touching counts).
    pub fn touches(&self, other: &BoundingSphere) -> bool {
        (self.center - other.center).norm() <= self.radius + other.radius
    }
}

/// Matches every moved local segment with every agreeing global segment, in `(local,
/// global)` order. `local_spheres` are already in the global frame.
pub fn match_segments(
    moved_locals: &[MovedSegment<'_>],
    local_spheres: &[BoundingSphere],
    globals: &[SegmentGeometry<'_>],
    global_spheres: &[BoundingSphere],
    config: &EvaluationConfig,
) -> Vec<SegmentMatch> {
    let per_local: Vec<Vec<SegmentMatch>> = moved_locals
        .par_iter()
        .zip(local_spheres.par_iter())
        .enumerate()
        .map(|(local, (moved, sphere))| {
            globals
                .iter()
                .zip(global_spheres)
                .enumerate()
                .filter(|(_, (_, g_sphere))| sphere.touches(g_sphere))
                .filter_map(|(global, (g, _))| {
                    moved.agreement(g, config).map(|overlap_area| SegmentMatch {
                        local,
                        global,
                        overlap_area,
                    })
                })
                .collect()
        })
        .collect();
    per_local.into_iter().flatten().collect()
}

/// The distinct planes among segments given by statistics and planes (one frame), each as
/// the smallest index of its coplanar set: segments are merged when both point-to-plane
/// metrics are below `max_plane_metric` and their normals agree.
pub fn plane_groups(segments: &[(PointStats, Plane)], max_plane_metric: f64) -> Vec<usize> {
    let mut sets = UnionFind::new(segments.len());
    for (a, (stats_a, plane_a)) in segments.iter().enumerate() {
        for (b, (stats_b, plane_b)) in segments.iter().enumerate().skip(a + 1) {
            let coplanar = plane_a.normal.dot(&plane_b.normal) > 0.0
                && stats_a.mean_squared_distance_to(plane_b) < max_plane_metric
                && stats_b.mean_squared_distance_to(plane_a) < max_plane_metric;
            if coplanar {
                sets.union(a, b);
            }
        }
    }
    (0..segments.len()).filter(|&x| sets.find(x) == x).collect()
}

/// One normal per distinct plane among segments ([`plane_groups`], each plane's first
/// segment's).
pub fn plane_normals(segments: &[(PointStats, Plane)], max_plane_metric: f64) -> Vec<Vector3<f64>> {
    plane_groups(segments, max_plane_metric)
        .iter()
        .filter_map(|&k| segments.get(k))
        .map(|(_, plane)| plane.normal.into_inner())
        .collect()
}

/// The number of distinct planes among segments ([`plane_groups`]) and the
/// [`translation_constraint`] of their normals ([`plane_normals`]).
pub fn plane_structure(segments: &[(PointStats, Plane)], max_plane_metric: f64) -> (usize, f64) {
    let normals = plane_normals(segments, max_plane_metric);
    (normals.len(), translation_constraint(&normals))
}

/// Number of distinct planes among segments ([`plane_groups`]).
pub fn distinct_planes(segments: &[(PointStats, Plane)], max_plane_metric: f64) -> usize {
    plane_groups(segments, max_plane_metric).len()
}

/// How well unit plane normals fix a translation: the smallest eigenvalue of `Σ n nᵀ`. The
/// plane distances constrain a translation `t` through `n · t` only, so a direction `u` with
/// `Σ (n · u)² = λ_min` is the one they fix least; 0 when the normals leave a direction free
/// (a corridor's floor and walls), 1 for three orthogonal planes, `sin² θ`-like when a third
/// normal leaves the plane of two others by `θ`.
pub fn translation_constraint(normals: &[Vector3<f64>]) -> f64 {
    let scatter: Matrix3<f64> = normals.iter().map(|n| n * n.transpose()).sum();
    scatter.symmetric_eigenvalues().min().max(0.0)
}

/// [`translation_constraint`] in the plane across unit `free_axis`: the smallest
/// eigenvalue of `Σ n nᵀ` restricted to the directions a partial pose fixes
/// ([`super::partial`]); 0 when the normals leave one of them free too.
pub fn translation_constraint_across(normals: &[Vector3<f64>], free_axis: &Vector3<f64>) -> f64 {
    let (e1, e2) = perpendicular_basis(free_axis);
    let scatter: Matrix2<f64> = normals
        .iter()
        .map(|n| {
            let row = Vector2::new(n.dot(&e1), n.dot(&e2));
            row * row.transpose()
        })
        .sum();
    scatter.symmetric_eigenvalues().min().max(0.0)
}

/// The share of the local map's hull area that `matches` explain:
/// `Σ_i min(A_i, Σ_j overlap_ij) / Σ_i A_i` over the local segments' hull areas `A_i`
/// (ours, see the module doc); 0 without area.
pub fn explained_ratio(local_areas: &[f64], matches: &[SegmentMatch]) -> f64 {
    let mut explained = vec![0.0; local_areas.len()];
    for m in matches {
        if let Some(e) = explained.get_mut(m.local) {
            *e += m.overlap_area;
        }
    }
    let total: f64 = local_areas.iter().sum();
    let covered: f64 = explained
        .iter()
        .zip(local_areas)
        .map(|(e, a)| e.min(*a))
        .sum();
    if total > 0.0 { covered / total } else { 0.0 }
}

/// The number of distinct segments on the poorer side of the matches (the distinct matched
/// pairs `|M|` of [ACC22]).
pub fn distinct_pairs(matches: &[SegmentMatch]) -> usize {
    let count = |key: fn(&SegmentMatch) -> usize| {
        let mut ids: Vec<usize> = matches.iter().map(key).collect();
        ids.sort_unstable();
        ids.dedup();
        ids.len()
    };
    count(|m| m.local).min(count(|m| m.global))
}

/// The global map's segment points indexed for nearest-neighbour search
/// ([`SurfaceIndex`]), each with its segment's normal, for the fitness score and the pose
/// refinement ([`super::refine`]).
#[derive(Debug)]
pub struct FitnessIndex {
    index: Option<SurfaceIndex>,
}

impl FitnessIndex {
    /// Index over `segments` (global frame), each its points and the unit normal of its
    /// plane. Points with a non-finite coordinate are left out; an empty set gives an index
    /// whose fitness is always `None`.
    pub fn new(segments: &[(&[Point3<f64>], Vector3<f64>)]) -> Self {
        Self {
            index: SurfaceIndex::new(segments),
        }
    }

    /// [`Self::new`] over the segments of `map`, each with its plane's normal.
    pub fn of_map(map: &LocalizationMap) -> Self {
        let surfaces: Vec<(&[Point3<f64>], Vector3<f64>)> = map
            .segments
            .iter()
            .map(|s| {
                (
                    s.segment.points.as_slice(),
                    s.segment.plane.normal.into_inner(),
                )
            })
            .collect();
        Self::new(&surfaces)
    }

    /// The nearest map point to `point` within `max_distance`.
    pub fn nearest(&self, point: &Point3<f64>, max_distance: f64) -> Option<Nearest> {
        self.index.as_ref()?.nearest(point, max_distance)
    }

    /// Mean squared nearest-neighbour distance of every `stride`-th point (from the first;
    /// 0 counts as 1) of each local point set moved by `t_global_local` ([RAS19] eq. 25,
    /// mean as in the reference code), each squared distance capped at `max_distance²`
    /// (see the module doc); `None` without points on either side. The distances are found
    /// in parallel; the sums run per set and then in set order (thread-count independent).
    pub fn fitness(
        &self,
        local_points: &[&[Point3<f64>]],
        t_global_local: &Pose,
        max_distance: f64,
        stride: usize,
    ) -> Option<f64> {
        let index = self.index.as_ref()?;
        let stride = stride.max(1);
        let sampled: Vec<&Point3<f64>> = local_points
            .iter()
            .flat_map(|points| points.iter().step_by(stride))
            .collect();
        // the distances in parallel over points, not sets: a floor can hold most of the
        // local map's points
        let distances: Vec<f64> = sampled
            .par_iter()
            .with_min_len(256)
            .map(|p| capped_squared_distance(index, &(t_global_local * *p), max_distance))
            .collect();
        let mut rest = distances.as_slice();
        let (sum, count) = local_points
            .iter()
            .map(|points| {
                let (set, tail) = rest.split_at(points.len().div_ceil(stride).min(rest.len()));
                rest = tail;
                (set.iter().fold(0.0, |sum, d| sum + d), set.len())
            })
            .fold((0.0, 0usize), |(s, n), (a, b)| (s + a, n + b));
        (count > 0).then(|| sum / count as f64)
    }
}

/// The stride that samples every `stride`-th of `points` points, or a larger one where that
/// would give more than `max_samples` (at least 1). Applied per segment from its first
/// point, it gives at most `max_samples` plus one per segment.
pub fn sample_stride(points: usize, stride: usize, max_samples: usize) -> usize {
    stride.max(points.div_ceil(max_samples.max(1))).max(1)
}

/// The squared distance from `point` to its nearest neighbour in `index`, or
/// `max_distance²` when none lies closer. The search is bounded by `max_distance`, so a
/// point far off the map costs little, and the value equals `min(nearest², max_distance²)`
/// exactly.
fn capped_squared_distance(index: &SurfaceIndex, point: &Point3<f64>, max_distance: f64) -> f64 {
    let cap = max_distance * max_distance;
    index
        .nearest(point, max_distance)
        .map_or(cap, |n| n.squared_distance.min(cap))
}

/// `min(α_m^l / α_t^l, α_m^g / α_t^g)` of [ACC22] §III from `(area, matched)` entries of
/// the local views and of the visible global views; 0 when a side has no area.
pub fn matched_area_ratio(local: &[(f64, bool)], global_visible: &[(f64, bool)]) -> f64 {
    let ratio = |entries: &[(f64, bool)]| {
        let total: f64 = entries.iter().map(|e| e.0).sum();
        let matched: f64 = entries.iter().filter(|e| e.1).map(|e| e.0).sum();
        if total > 0.0 { matched / total } else { 0.0 }
    };
    ratio(local).min(ratio(global_visible))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Unit, Vector3};

    /// Tolerance on a squared distance from the surface index, whose points are single
    /// precision in their segment's frame: coordinates of up to 2 m round by up to 1.2e-7 m,
    /// which moves a squared distance of up to 4 m² by less than 1e-6 m².
    const SINGLE_PRECISION_SQ: f64 = 1e-6;

    /// The points as one segment with an arbitrary normal (the fitness ignores normals).
    fn one_segment(points: &[Point3<f64>]) -> FitnessIndex {
        FitnessIndex::new(&[(points, Vector3::z())])
    }

    fn patch(center: Point3<f64>, normal: Vector3<f64>) -> (PointStats, Plane) {
        let plane = Plane::from_normal_and_point(Unit::new_normalize(normal), &center);
        let (u, v) = plane.basis();
        let points: Vec<Point3<f64>> = (0..5)
            .flat_map(|i| (0..5).map(move |j| (i as f64 * 0.1, j as f64 * 0.1)))
            .map(|(a, b)| center + u * a + v * b)
            .collect();
        (PointStats::from_points(&points), plane)
    }

    #[test]
    fn coplanar_pieces_count_as_one_plane() {
        let segments = vec![
            patch(Point3::new(0.0, 0.0, 1.0), Vector3::z()),
            patch(Point3::new(3.0, 0.0, 1.0), Vector3::z()),
            patch(Point3::new(0.0, 0.0, 2.0), Vector3::z()),
            patch(Point3::new(0.0, 0.0, 1.0), -Vector3::z()),
            patch(Point3::new(0.0, 0.0, 0.0), Vector3::x()),
        ];
        assert_eq!(distinct_planes(&segments, 0.02), 4);
        assert_eq!(distinct_planes(&segments[..2], 0.02), 1);
        assert_eq!(distinct_planes(&[], 0.02), 0);
    }

    #[test]
    fn distinct_pairs_counts_the_poorer_side() {
        let m = |local, global| SegmentMatch {
            local,
            global,
            overlap_area: 1.0,
        };
        assert_eq!(distinct_pairs(&[m(0, 0), m(1, 0), m(2, 1)]), 2);
        assert_eq!(distinct_pairs(&[m(0, 0), m(0, 1), m(0, 2)]), 1);
    }

    #[test]
    fn fitness_is_mean_squared_nearest_distance() {
        let global = [Point3::new(0.0, 0.0, 0.0), Point3::new(1.0, 0.0, 0.0)];
        let index = one_segment(&global);
        let local = [Point3::new(0.0, 0.1, 0.0), Point3::new(1.0, 0.0, 0.3)];
        let sets: Vec<&[Point3<f64>]> = vec![&local[..1], &local[1..]];
        let f = index
            .fitness(&sets, &Pose::identity(), 10.0, 1)
            .expect("points");
        assert!((f - (0.01 + 0.09) / 2.0).abs() < SINGLE_PRECISION_SQ);
        let moved = index
            .fitness(&sets, &Pose::translation(0.0, -0.1, 0.0), 10.0, 1)
            .expect("points");
        assert!((moved - (0.0 + 0.01 + 0.09) / 2.0).abs() < SINGLE_PRECISION_SQ);
        // Distances beyond the cap count as the cap: 0.3 m becomes 0.2 m.
        let capped = index
            .fitness(&sets, &Pose::identity(), 0.2, 1)
            .expect("points");
        assert!((capped - (0.01 + 0.04) / 2.0).abs() < SINGLE_PRECISION_SQ);
        assert!(
            FitnessIndex::new(&[])
                .fitness(&sets, &Pose::identity(), 10.0, 1)
                .is_none()
        );
    }

    #[test]
    fn bounded_search_equals_capped_nearest_distance() {
        // a grid of map points and queries at every distance from on the map to far off it
        let global: Vec<Point3<f64>> = (0..20)
            .flat_map(|i| (0..20).map(move |j| Point3::new(i as f64 * 0.1, j as f64 * 0.1, 0.0)))
            .collect();
        let index = one_segment(&global);
        let surfaces = index.index.as_ref().expect("points");
        for k in 0..200 {
            let t = k as f64 * 0.013;
            let q = Point3::new(-0.5 + t, 0.37 * t, 0.9 - 0.6 * t);
            let nearest = global
                .iter()
                .map(|g| (g - q).norm_squared())
                .fold(f64::INFINITY, f64::min);
            for cap in [0.01f64, 0.25, 4.0] {
                let d = capped_squared_distance(surfaces, &q, cap.sqrt());
                assert!(
                    (d - nearest.min(cap)).abs() < SINGLE_PRECISION_SQ,
                    "query {k}, cap {cap}"
                );
            }
        }
    }

    #[test]
    fn stride_takes_every_nth_point_of_each_set() {
        let global = [Point3::new(0.0, 0.0, 0.0)];
        let index = one_segment(&global);
        let local: Vec<Point3<f64>> = (1..=5)
            .map(|i| Point3::new(0.1 * i as f64, 0.0, 0.0))
            .collect();
        let sets: Vec<&[Point3<f64>]> = vec![&local[..], &local[..2]];
        // stride 2: points 1, 3, 5 of the first set and point 1 of the second
        let f = index
            .fitness(&sets, &Pose::identity(), 10.0, 2)
            .expect("points");
        assert!((f - (0.01 + 0.09 + 0.25 + 0.01) / 4.0).abs() < SINGLE_PRECISION_SQ);
        let all = index
            .fitness(&sets, &Pose::identity(), 10.0, 0)
            .expect("points");
        let one = index
            .fitness(&sets, &Pose::identity(), 10.0, 1)
            .expect("points");
        assert_eq!(all, one);
    }

    #[test]
    fn matched_area_ratio_takes_the_worse_side() {
        let local = [(100.0, true), (100.0, false)];
        let global = [(100.0, true), (300.0, true)];
        assert!((matched_area_ratio(&local, &global) - 0.5).abs() < 1e-12);
        assert_eq!(matched_area_ratio(&[], &global), 0.0);
    }
}
