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
//!   moved by `x*` to their nearest neighbour among the global map's segment points, found in a
//!   k-d tree (kiddo `ImmutableKdTree`) built once per global map. The paper writes a sum;
//!   the reference code and τ_res = 0.07 use the mean.
//! - Matched-area ratio ([ACC22] §III): `min(α_m^l / α_t^l, α_m^g / α_t^g)` over the local
//!   segments and the global segments visible from the local views.
//!
//! Thresholds named `min_*` are inclusive lower bounds and `max_*` inclusive upper bounds, as
//! the reference code compares them (`score ≥ 1.0`, `distinct ≥ 6`, `fitness ≤ 0.07`).

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Point3;
use rayon::prelude::*;

use crate::config::EvaluationConfig;
use crate::geometry::{Plane, PointStats, Pose};

use super::scoring::{MovedSegment, SegmentGeometry};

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

/// Disjoint-set forest with path halving and union by index (deterministic roots).
struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        Self {
            parent: (0..n).collect(),
        }
    }

    fn find(&mut self, mut x: usize) -> usize {
        while let Some(&p) = self.parent.get(x) {
            if p == x {
                break;
            }
            let grandparent = self.parent.get(p).copied().unwrap_or(p);
            if let Some(slot) = self.parent.get_mut(x) {
                *slot = grandparent;
            }
            x = grandparent;
        }
        x
    }

    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        let (low, high) = (ra.min(rb), ra.max(rb));
        if let Some(slot) = self.parent.get_mut(high) {
            *slot = low;
        }
    }

    fn roots(&mut self) -> usize {
        (0..self.parent.len())
            .filter(|&x| self.find(x) == x)
            .count()
    }
}

/// Number of distinct planes among segments given by statistics and planes (one frame):
/// segments are merged when both point-to-plane metrics are below `max_plane_metric` and
/// their normals agree.
pub fn distinct_planes(segments: &[(PointStats, Plane)], max_plane_metric: f64) -> usize {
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
    sets.roots()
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

/// The global map's segment points in a k-d tree, for the fitness score.
#[derive(Debug)]
pub struct FitnessIndex {
    tree: Option<ImmutableKdTree<f64, 3>>,
}

impl FitnessIndex {
    /// Index over `points` (global frame). An empty or unbuildable set gives an index whose
    /// fitness is always `None`.
    pub fn new(points: &[Point3<f64>]) -> Self {
        let coords: Vec<[f64; 3]> = points
            .iter()
            .filter(|p| p.coords.iter().all(|v| v.is_finite()))
            .map(|p| [p.x, p.y, p.z])
            .collect();
        let tree = if coords.is_empty() {
            None
        } else {
            ImmutableKdTree::new_from_slice(&coords).ok()
        };
        Self { tree }
    }

    /// Mean squared nearest-neighbour distance of the local point sets moved by
    /// `t_global_local` ([RAS19] eq. 25, mean as in the reference code); `None` without
    /// points on either side. Sums run per set and then in set order (thread-count
    /// independent).
    pub fn fitness(&self, local_points: &[&[Point3<f64>]], t_global_local: &Pose) -> Option<f64> {
        let tree = self.tree.as_ref()?;
        let sums: Vec<(f64, usize)> = local_points
            .par_iter()
            .map(|points| {
                points.iter().fold((0.0, 0usize), |(sum, n), p| {
                    let q = t_global_local * p;
                    let nearest = tree
                        .query(&[q.x, q.y, q.z])
                        .nearest_one::<SquaredEuclidean<f64>>()
                        .execute();
                    (sum + nearest.distance, n + 1)
                })
            })
            .collect();
        let (sum, count) = sums
            .into_iter()
            .fold((0.0, 0usize), |(s, n), (a, b)| (s + a, n + b));
        (count > 0).then(|| sum / count as f64)
    }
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
        let index = FitnessIndex::new(&global);
        let local = [Point3::new(0.0, 0.1, 0.0), Point3::new(1.0, 0.0, 0.3)];
        let sets: Vec<&[Point3<f64>]> = vec![&local[..1], &local[1..]];
        let f = index.fitness(&sets, &Pose::identity()).expect("points");
        assert!((f - (0.01 + 0.09) / 2.0).abs() < 1e-12);
        let moved = index
            .fitness(&sets, &Pose::translation(0.0, -0.1, 0.0))
            .expect("points");
        assert!((moved - (0.0 + 0.01 + 0.09) / 2.0).abs() < 1e-12);
        assert!(
            FitnessIndex::new(&[])
                .fitness(&sets, &Pose::identity())
                .is_none()
        );
    }

    #[test]
    fn matched_area_ratio_takes_the_worse_side() {
        let local = [(100.0, true), (100.0, false)];
        let global = [(100.0, true), (300.0, true)];
        assert!((matched_area_ratio(&local, &global) - 0.5).abs() < 1e-12);
        assert_eq!(matched_area_ratio(&[], &global), 0.0);
    }
}
