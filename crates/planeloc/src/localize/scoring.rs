//! Evaluation of a transformation against matched segments and the hypothesis weights
//! ([ECMR17] §IV-D, §V-A; [RAS19] §4.3–4.4 eq. 16–21; [ACC22] §III eq. 2; SPEC §6 c–d).
//!
//! A pair `(i, j)` (local `i`, global `j`) agrees with a transformation `t_global_local` when,
//! after moving the local segment into the global frame:
//! - both point-to-plane metrics are small, `f_(i,j) < τ_imet` and `f_(j,i) < τ_imet`
//!   (eq. 16, with `f` of [RAS19] eq. 5–6);
//! - the hulls overlap, `area(G_(i,j)) / min(area_i, area_j) > τ_area` (eq. 17–18), with the
//!   local hull projected onto the global plane;
//! - the normals point the same way (`n_i · n_j > 0`). The planes are one-sided ([RAS19]
//!   §4.2) but `f` ignores orientation, so without this the two faces of a thin wall would
//!   match; the papers leave it implicit in the solver.
//!
//! Speed (ours): [`MovedSegment::planes_agree`] also rejects a pair whose hulls' bounding
//! rectangles (in the global plane) overlap by no more than `τ_area` of the smaller hull,
//! since the hull intersection lies inside both rectangles. The localizer runs that cheap
//! half on all three pairs of a triplet before any exact polygon intersection, so most
//! intersections of wrong poses are never computed; the outcome is unchanged.
//!
//! Weights of the hypotheses:
//! - PlaneLoc ([RAS19] eq. 19–21): `w_a = Σ_(i,j)∈S_a area(G_(i,j)) w_(a,(i,j)) exp(−h_(i,j))`
//!   with the occurrence factor `w_(a,(i,j)) = [Σ_b 1[i ∈ S_b] exp(−‖log(T_a⁻¹T_b)‖²)]⁻¹`
//!   (the sum includes `b = a`, the reference code's `1 + Σ`).
//! - PlaneLoc2 ([ACC22] eq. 2): `w_a = Σ` image areas (pixels) of the local segments used.

use nalgebra::Vector2;
use rayon::prelude::*;

use crate::config::EvaluationConfig;
use crate::geometry::polygon::SegmentHull;
use crate::geometry::{Plane, PointStats, Pose, PoseDifference};

/// The geometry of a segment the pair test needs: statistics, plane and hull.
#[derive(Debug, Clone, Copy)]
pub struct SegmentGeometry<'a> {
    /// Point statistics `(N, μ, S)`.
    pub stats: &'a PointStats,
    /// Supporting plane.
    pub plane: &'a Plane,
    /// Hull outline.
    pub hull: &'a SegmentHull,
}

/// A local segment moved into the global frame by a candidate transformation. The hull is
/// moved only when an overlap is asked for: most candidate poses fail the plane test first.
#[derive(Debug, Clone)]
pub struct MovedSegment<'a> {
    stats: PointStats,
    plane: Plane,
    local_hull: &'a SegmentHull,
    t_global_local: Pose,
}

impl<'a> MovedSegment<'a> {
    /// `local` expressed in the global frame with `t_global_local`.
    pub fn new(local: &SegmentGeometry<'a>, t_global_local: &Pose) -> Self {
        Self {
            stats: local.stats.transformed(t_global_local),
            plane: local.plane.transformed(t_global_local),
            local_hull: local.hull,
            t_global_local: *t_global_local,
        }
    }

    /// The hull in the global frame.
    pub fn hull(&self) -> SegmentHull {
        self.local_hull.transformed(&self.t_global_local)
    }

    /// Area of the co-observed part `G_(i,j)` if this (moved local) segment agrees with
    /// `global` under [RAS19] eq. 16–18 and the one-sided normal test, `None` otherwise.
    pub fn agreement(
        &self,
        global: &SegmentGeometry<'_>,
        config: &EvaluationConfig,
    ) -> Option<f64> {
        if self.planes_agree(global, config) {
            self.overlap(global, config)
        } else {
            None
        }
    }

    /// The cheap half of [`MovedSegment::agreement`]: normals on the same side, both
    /// point-to-plane metrics below `τ_imet` (eq. 16), and an upper bound on the hull
    /// overlap (the overlap of the outlines' bounding rectangles) above `τ_area`
    /// (eq. 18). Only pairs that pass it need the exact intersection of
    /// [`MovedSegment::overlap`]; the bound never rejects a pair the exact area accepts.
    pub fn planes_agree(&self, global: &SegmentGeometry<'_>, config: &EvaluationConfig) -> bool {
        if self.plane.normal.dot(&global.plane.normal) <= 0.0 {
            return false;
        }
        let f_local = self.stats.mean_squared_distance_to(global.plane);
        let f_global = global.stats.mean_squared_distance_to(&self.plane);
        if !(f_local < config.max_plane_metric && f_global < config.max_plane_metric) {
            return false;
        }
        let smaller = self.local_hull.area().min(global.hull.area());
        self.overlap_bound(global.hull).is_none_or(|bound| {
            bound * (1.0 + BOUND_RELATIVE_SLACK) + BOUND_ABSOLUTE_SLACK
                > config.min_overlap * smaller
        })
    }

    /// The expensive half of [`MovedSegment::agreement`]: the co-observed area if the hull
    /// overlap ratio exceeds `τ_area` (eq. 17–18).
    pub fn overlap(&self, global: &SegmentGeometry<'_>, config: &EvaluationConfig) -> Option<f64> {
        let smaller = self.local_hull.area().min(global.hull.area());
        if smaller.is_nan() || smaller <= 0.0 {
            return None;
        }
        let overlap = global.hull.intersection_area(&self.hull());
        (overlap / smaller > config.min_overlap).then_some(overlap)
    }

    /// An upper bound on `global.intersection_area(&self.hull())`: the area where the
    /// bounding rectangles of both outlines, in the global plane's coordinates, overlap
    /// (valid for any outline, as the intersection lies inside both rectangles). `None` when
    /// an outline is empty or not finite.
    fn overlap_bound(&self, global: &SegmentHull) -> Option<f64> {
        let (u_local, v_local) = self.local_hull.plane.basis();
        let origin_local = self.local_hull.plane.origin_point();
        let (u_global, v_global) = global.plane.basis();
        let origin_global = global.plane.origin_point();
        let moved = self.local_hull.polygon.exterior().0.iter().map(|c| {
            let q = self.t_global_local * (origin_local + u_local * c.x + v_local * c.y);
            let e = q - origin_global;
            Vector2::new(u_global.dot(&e), v_global.dot(&e))
        });
        let fixed = global
            .polygon
            .exterior()
            .0
            .iter()
            .map(|c| Vector2::new(c.x, c.y));
        let (moved_min, moved_max) = bounds(moved)?;
        let (fixed_min, fixed_max) = bounds(fixed)?;
        let size = moved_max.inf(&fixed_max) - moved_min.sup(&fixed_min);
        Some(size.x.max(0.0) * size.y.max(0.0))
    }
}

/// Relative slack on [`MovedSegment::planes_agree`]'s overlap bound, far above the rounding
/// of the projections, so that the bound never rejects a pair the exact area would accept.
const BOUND_RELATIVE_SLACK: f64 = 1e-6;
/// Absolute slack on that bound, m².
const BOUND_ABSOLUTE_SLACK: f64 = 1e-9;

/// Component-wise minimum and maximum of `points`; `None` when empty or not finite.
fn bounds(mut points: impl Iterator<Item = Vector2<f64>>) -> Option<(Vector2<f64>, Vector2<f64>)> {
    let first = points.next()?;
    let (min, max) = points.fold((first, first), |(lo, hi), p| (lo.inf(&p), hi.sup(&p)));
    min.iter()
        .chain(max.iter())
        .all(|v| v.is_finite())
        .then_some((min, max))
}

/// One pair of a hypothesis as the PlaneLoc weight sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairScore {
    /// Index of the local segment.
    pub local: usize,
    /// Area of the co-observed hull part `α(G_(i,j))`, m².
    pub overlap_area: f64,
    /// Appearance distance `h_(i,j)`.
    pub appearance_distance: f64,
}

/// PlaneLoc weights ([RAS19] eq. 19–21) of hypotheses with poses `poses` and pairs `pairs`
/// (same order). Hypotheses are compared only with those sharing a local segment; the sums
/// run in hypothesis order, so the result does not depend on the thread count.
pub fn occurrence_area_weights(poses: &[Pose], pairs: &[Vec<PairScore>]) -> Vec<f64> {
    let local_count = pairs
        .iter()
        .flatten()
        .map(|p| p.local + 1)
        .max()
        .unwrap_or(0);
    let mut sharing: Vec<Vec<usize>> = vec![Vec::new(); local_count];
    for (b, hypothesis_pairs) in pairs.iter().enumerate() {
        for p in hypothesis_pairs {
            if let Some(list) = sharing.get_mut(p.local) {
                list.push(b);
            }
        }
    }
    (0..poses.len())
        .into_par_iter()
        .map(|a| {
            let (Some(pose_a), Some(pairs_a)) = (poses.get(a), pairs.get(a)) else {
                return 0.0;
            };
            pairs_a
                .iter()
                .map(|p| {
                    let others = sharing.get(p.local).map_or(&[][..], |v| v.as_slice());
                    let occurrence: f64 = others
                        .iter()
                        .filter_map(|&b| poses.get(b))
                        .map(|pose_b| {
                            (-PoseDifference::between(pose_a, pose_b).norm_squared()).exp()
                        })
                        .sum();
                    p.overlap_area * (-p.appearance_distance).exp() / occurrence.max(1.0)
                })
                .sum()
        })
        .collect()
}

/// PlaneLoc2 weight ([ACC22] eq. 2): the sum of the local segments' image areas in pixels.
pub fn image_area_weight(local_areas_px: impl IntoIterator<Item = u32>) -> f64 {
    local_areas_px.into_iter().map(f64::from).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use geo::{LineString, Polygon};
    use nalgebra::{Point3, Unit, Vector3};

    fn square_segment(side: f64) -> (PointStats, Plane, SegmentHull) {
        let points: Vec<Point3<f64>> = (0..=10)
            .flat_map(|i| {
                (0..=10)
                    .map(move |j| Point3::new(i as f64 * side / 10.0, j as f64 * side / 10.0, 0.0))
            })
            .collect();
        let plane = Plane::new(Unit::new_normalize(Vector3::z()), 0.0);
        let (u, v) = plane.basis();
        let corners = [(0.0, 0.0), (side, 0.0), (side, side), (0.0, side)];
        let ring: Vec<(f64, f64)> = corners
            .iter()
            .map(|&(x, y)| {
                let q = Vector3::new(x, y, 0.0);
                (u.dot(&q), v.dot(&q))
            })
            .collect();
        let hull = SegmentHull {
            plane,
            polygon: Polygon::new(LineString::from(ring), vec![]),
        };
        (PointStats::from_points(&points), plane, hull)
    }

    #[test]
    fn pair_agrees_under_the_right_transform_only() {
        let (stats, plane, hull) = square_segment(1.0);
        let local = SegmentGeometry {
            stats: &stats,
            plane: &plane,
            hull: &hull,
        };
        let t_global_local = Pose::translation(0.3, -0.2, 1.0);
        let global_stats = stats.transformed(&t_global_local);
        let global_plane = plane.transformed(&t_global_local);
        let global_hull = hull.transformed(&t_global_local);
        let global = SegmentGeometry {
            stats: &global_stats,
            plane: &global_plane,
            hull: &global_hull,
        };
        let config = EvaluationConfig::default();
        let area = MovedSegment::new(&local, &t_global_local)
            .agreement(&global, &config)
            .expect("exact transform agrees");
        assert!((area - 1.0).abs() < 1e-9);
        // Shifted off the plane: f fails.
        let off_plane = Pose::translation(0.3, -0.2, 1.5);
        assert!(
            MovedSegment::new(&local, &off_plane)
                .agreement(&global, &config)
                .is_none()
        );
        // Slid along the plane by 0.8 m: the overlap ratio 0.2 fails τ_area = 0.3.
        let slid = Pose::translation(1.1, -0.2, 1.0);
        assert!(
            MovedSegment::new(&local, &slid)
                .agreement(&global, &config)
                .is_none()
        );
        // Flipped normal: one-sided planes do not match.
        let flipped = global_plane.flipped();
        let global_flipped = SegmentGeometry {
            plane: &flipped,
            ..global
        };
        assert!(
            MovedSegment::new(&local, &t_global_local)
                .agreement(&global_flipped, &config)
                .is_none()
        );
    }

    /// A random star-shaped (hence simple) outline around `center` on `plane`.
    fn star_hull(rng: &mut impl rand::Rng, plane: Plane, center: (f64, f64)) -> SegmentHull {
        // One vertex per sector of an n-gon: angular gaps stay below π, so the centre is
        // inside and the ring is simple.
        let n = rng.random_range(3..12);
        let sector = std::f64::consts::TAU / n as f64;
        let angles: Vec<f64> = (0..n)
            .map(|k| (k as f64 + rng.random_range(0.0..0.9)) * sector)
            .collect();
        let ring: Vec<(f64, f64)> = angles
            .iter()
            .map(|a| {
                let r = rng.random_range(0.2..1.2);
                (center.0 + r * a.cos(), center.1 + r * a.sin())
            })
            .collect();
        SegmentHull {
            plane,
            polygon: Polygon::new(LineString::from(ring), vec![]),
        }
    }

    #[test]
    fn overlap_bound_is_never_below_the_exact_overlap() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (stats, plane, _) = square_segment(1.0);
        let (mut overlapping, mut tight) = (0, 0);
        for _ in 0..256 {
            let local_hull = star_hull(&mut rng, plane, (0.0, 0.0));
            let mut r = || rng.random_range(-1.0..1.0);
            let t_global_local = Pose::new(
                Vector3::new(r(), r(), r()),
                Vector3::new(0.3 * r(), 0.3 * r(), 3.0 * r()),
            );
            let tilt = Pose::new(Vector3::zeros(), Vector3::new(0.2 * r(), 0.2 * r(), 0.0));
            let global_plane = plane.transformed(&(t_global_local * tilt));
            let center = (0.5 * r(), 0.5 * r());
            let global_hull = star_hull(&mut rng, global_plane, center);
            let local = SegmentGeometry {
                stats: &stats,
                plane: &plane,
                hull: &local_hull,
            };
            let moved = MovedSegment::new(&local, &t_global_local);
            let exact = global_hull.intersection_area(&moved.hull());
            let bound = moved.overlap_bound(&global_hull).expect("finite outlines");
            assert!(bound + 1e-9 >= exact, "bound {bound} < exact {exact}");
            overlapping += usize::from(exact > 0.0);
            tight += usize::from(bound < local_hull.area().min(global_hull.area()));
        }
        // The cases exercise both overlapping hulls and a bound tighter than the trivial one.
        assert!(overlapping > 64 && tight > 64, "{overlapping} {tight}");
    }

    #[test]
    fn occurrence_factor_discounts_hypotheses_sharing_a_segment() {
        let pair = |local| PairScore {
            local,
            overlap_area: 1.0,
            appearance_distance: 0.0,
        };
        let poses = vec![
            Pose::identity(),
            Pose::identity(),
            Pose::translation(50.0, 0.0, 0.0),
        ];
        let pairs = vec![
            vec![pair(0), pair(1)],
            vec![pair(0), pair(2)],
            vec![pair(0), pair(3)],
        ];
        let w = occurrence_area_weights(&poses, &pairs);
        // Hypotheses 0 and 1 coincide and share local 0: that pair counts 1/2 each.
        assert!((w[0] - 1.5).abs() < 1e-9, "{w:?}");
        assert!((w[1] - 1.5).abs() < 1e-9);
        // Hypothesis 2 is far from both: no discount.
        assert!((w[2] - 2.0).abs() < 1e-9);
        assert_eq!(image_area_weight([100, 250, 50]), 400.0);
    }
}
