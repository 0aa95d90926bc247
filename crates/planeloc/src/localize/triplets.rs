//! Triplets of candidate pairs that pass the early consistency tests ([ECMR17] §IV-B,
//! [RAS19] §4.1; [ACC22] §III; SPEC §6 c).
//!
//! A triplet is three candidate pairs `(i, j)` (local `i`, global `j`) such that, for every two
//! of its pairs `(i, j)` and `(k, l)`:
//! - no segment repeats on either side (`i ≠ k` and `j ≠ l`);
//! - the angle between the local planes `i`, `k` equals the angle between the global planes
//!   `j`, `l` within `τ_lang`;
//! - the global segments `j` and `l` are within `τ_dist` of each other: the distance between
//!   their hull outlines (filled planar polygons in 3-D) for PlaneLoc, between their centroids
//!   for PlaneLoc2.
//!
//! All three tests are pairwise, so the triplets are exactly the triangles of the graph whose
//! nodes are candidate pairs and whose edges join compatible pairs. The enumeration builds that
//! graph once (`O(P²)` cheap tests over `P` pairs) and then lists the triangles by intersecting
//! sorted neighbour lists, instead of testing all `P³/6` triples. The reference code spent 16 s
//! of its 19 s here ([RAS19] §5).
//!
//! Speed (ours): the graph's edge test runs its cheap parts first (distinct segments, plane
//! angles) over all pairs of candidate pairs, then the hull distance of each distinct global
//! pair they leave, once per query, both in parallel. The hull test stops at the first edge
//! within `τ_dist`, and skips edges farther than `τ_dist` from the other outline's bounding
//! sphere.
//!
//! Deliberate differences from the reference code (SPEC §9): the hull distance is the true
//! minimum distance between both outlines (the reference computes `min(x, x)` of one
//! direction), and triplets come out once each, in ascending order of their pair indices,
//! with no duplicate-removal sort needed.

use geo::{Contains, Coord};
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use crate::config::{SegmentDistanceKind, TripletConfig};
use crate::geometry::polygon::SegmentHull;

use super::candidates::CandidatePair;
use super::checks::BoundingSphere;

/// Three indices into the candidate-pair list, in ascending order.
pub type Triplet = [usize; 3];

/// What the triplet tests need to know about one global segment.
#[derive(Debug, Clone)]
pub struct GlobalShape {
    /// Unit plane normal.
    pub normal: Vector3<f64>,
    /// Centroid of the segment's points.
    pub centroid: Point3<f64>,
    /// The hull outline and its 3-D vertices with a bounding sphere, for the hull distance.
    pub outline: Outline,
}

/// A hull outline prepared for distance queries.
#[derive(Debug, Clone)]
pub struct Outline {
    hull: SegmentHull,
    vertices: Vec<Point3<f64>>,
    sphere: BoundingSphere,
}

impl Outline {
    /// Prepares `hull` (vertices in 3-D and their bounding sphere).
    pub fn new(hull: &SegmentHull) -> Self {
        let vertices = hull.vertices_3d();
        Self {
            hull: hull.clone(),
            sphere: BoundingSphere::of(&vertices),
            vertices,
        }
    }

    /// The bounding sphere of the outline's vertices.
    pub fn sphere(&self) -> &BoundingSphere {
        &self.sphere
    }

    /// Whether the two filled outlines come within `limit` of each other. Bounding spheres
    /// decide most cases; a vertex pair within `limit` accepts; otherwise the exact distance
    /// of the edges near the other outline, each measured only against the edges whose
    /// bounding boxes lie within `limit` of its own (on the simulated workshop's query 768,
    /// with outlines of ~100 vertices, 51–54 → 42–44 ms per localization on 2 cores).
    pub fn within(&self, other: &Outline, limit: f64) -> bool {
        let centers = (self.sphere.center - other.sphere.center).norm();
        if centers - self.sphere.radius - other.sphere.radius > limit {
            return false;
        }
        let limit_sq = limit * limit;
        let vertex_pair_close = self.vertices.iter().any(|p| {
            other
                .vertices
                .iter()
                .any(|q| (p - q).norm_squared() <= limit_sq)
        });
        vertex_pair_close
            || self
                .edges_near(other, limit)
                .any(|(p, q)| other.segment_within(&p, &q, limit))
            || other
                .edges_near(self, limit)
                .any(|(p, q)| self.segment_within(&p, &q, limit))
    }

    /// The edges of this outline that could come within `limit` of the filled `other`: the
    /// edge's distance to `other`'s bounding sphere is a lower bound (the polygon lies in the
    /// sphere, which holds its vertices and is convex).
    fn edges_near<'a>(
        &'a self,
        other: &'a Outline,
        limit: f64,
    ) -> impl Iterator<Item = (Point3<f64>, Point3<f64>)> + 'a {
        let (center, radius) = (other.sphere.center, other.sphere.radius);
        self.edges().filter(move |(p, q)| {
            segment_segment_distance(p, q, &center, &center) - radius <= limit
        })
    }

    /// Minimum distance between the two filled planar polygons (0 when they intersect).
    pub fn distance(&self, other: &Outline) -> f64 {
        let a_to_b = self.edges().map(|(p, q)| other.segment_distance(&p, &q));
        let b_to_a = other.edges().map(|(p, q)| self.segment_distance(&p, &q));
        a_to_b.chain(b_to_a).fold(f64::INFINITY, f64::min)
    }

    /// Closed-ring edges as point pairs.
    fn edges(&self) -> impl Iterator<Item = (Point3<f64>, Point3<f64>)> + '_ {
        let n = self.vertices.len();
        (0..n).filter_map(move |i| Some((*self.vertices.get(i)?, *self.vertices.get((i + 1) % n)?)))
    }

    /// Distance from segment `pq` to this filled polygon: to its boundary edges, to its
    /// interior through an endpoint's orthogonal projection, or 0 where `pq` pierces it.
    fn segment_distance(&self, p: &Point3<f64>, q: &Point3<f64>) -> f64 {
        let plane = &self.hull.plane;
        let (dp, dq) = (plane.signed_distance(p), plane.signed_distance(q));
        if dp * dq < 0.0 {
            let crossing = p + (q - p) * (dp / (dp - dq));
            if self.contains_projection(&crossing) {
                return 0.0;
            }
        }
        let interior = [(p, dp), (q, dq)]
            .into_iter()
            .filter(|(x, _)| self.contains_projection(x))
            .map(|(_, d)| d.abs());
        let boundary = self
            .edges()
            .map(|(a, b)| segment_segment_distance(p, q, &a, &b));
        interior.chain(boundary).fold(f64::INFINITY, f64::min)
    }

    /// Whether segment `pq` comes within `limit` of this filled polygon, as
    /// [`Self::segment_distance`]` <= limit` decides it; an edge whose bounding box lies
    /// farther than `limit` from `pq`'s along an axis is not measured (boxes hold their
    /// segments, so that gap bounds the distance from below).
    fn segment_within(&self, p: &Point3<f64>, q: &Point3<f64>, limit: f64) -> bool {
        let plane = &self.hull.plane;
        let (dp, dq) = (plane.signed_distance(p), plane.signed_distance(q));
        if dp * dq < 0.0 && self.contains_projection(&(p + (q - p) * (dp / (dp - dq)))) {
            return true;
        }
        let interior = [(p, dp), (q, dq)]
            .into_iter()
            .any(|(x, d)| d.abs() <= limit && self.contains_projection(x));
        let reach = Vector3::repeat(limit);
        let (lo, hi) = (
            p.coords.inf(&q.coords) - reach,
            p.coords.sup(&q.coords) + reach,
        );
        interior
            || self.edges().any(|(a, b)| {
                let apart = (0..3).any(|k| a[k].min(b[k]) > hi[k] || a[k].max(b[k]) < lo[k]);
                !apart && segment_segment_distance(p, q, &a, &b) <= limit
            })
    }

    /// Whether the orthogonal projection of `x` on the plane lies inside the polygon.
    fn contains_projection(&self, x: &Point3<f64>) -> bool {
        let plane = &self.hull.plane;
        let (u, v) = plane.basis();
        let e = x - plane.origin_point();
        self.hull.polygon.contains(&Coord {
            x: u.dot(&e),
            y: v.dot(&e),
        })
    }
}

/// Minimum distance between segments `p1q1` and `p2q2` (Ericson, Real-Time Collision
/// Detection §5.1.9).
fn segment_segment_distance(
    p1: &Point3<f64>,
    q1: &Point3<f64>,
    p2: &Point3<f64>,
    q2: &Point3<f64>,
) -> f64 {
    const EPS: f64 = 1e-15;
    let d1 = q1 - p1;
    let d2 = q2 - p2;
    let r = p1 - p2;
    let a = d1.norm_squared();
    let e = d2.norm_squared();
    let f = d2.dot(&r);
    let (s, t) = if a <= EPS && e <= EPS {
        (0.0, 0.0)
    } else if a <= EPS {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(&r);
        if e <= EPS {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let s = if denom > EPS {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let t = (b * s + f) / e;
            if t < 0.0 {
                ((-c / a).clamp(0.0, 1.0), 0.0)
            } else if t > 1.0 {
                (((b - c) / a).clamp(0.0, 1.0), 1.0)
            } else {
                (s, t)
            }
        }
    };
    ((p1 + d1 * s) - (p2 + d2 * t)).norm()
}

/// Enumerates every consistent triplet of `pairs`, in ascending lexicographic order.
///
/// `local_normals[i]` is the unit normal of local segment `i`, `globals[j]` describes global
/// segment `j` (indices as in the pairs).
pub fn enumerate(
    pairs: &[CandidatePair],
    local_normals: &[Vector3<f64>],
    globals: &[GlobalShape],
    config: &TripletConfig,
) -> Vec<Triplet> {
    let compatible = compatibility_lists(pairs, local_normals, globals, config);
    let mut triplets = Vec::new();
    for (a, after_a) in compatible.iter().enumerate() {
        for (pos, &b) in after_a.iter().enumerate() {
            let Some(after_b) = compatible.get(b) else {
                continue;
            };
            let rest = after_a.get(pos + 1..).unwrap_or(&[]);
            for_each_common(rest, after_b, |c| triplets.push([a, b, c]));
        }
    }
    triplets
}

/// Every compatible pair of `pairs` (the edges of the graph whose triangles are the
/// triplets), in ascending lexicographic order: the minimal sets of a partial pose
/// ([`super::partial`]). Arguments as for [`enumerate`].
pub fn enumerate_pairs(
    pairs: &[CandidatePair],
    local_normals: &[Vector3<f64>],
    globals: &[GlobalShape],
    config: &TripletConfig,
) -> Vec<[usize; 2]> {
    compatibility_lists(pairs, local_normals, globals, config)
        .into_iter()
        .enumerate()
        .flat_map(|(a, after_a)| after_a.into_iter().map(move |b| [a, b]))
        .collect()
}

/// Calls `f` for every value present in both ascending lists.
fn for_each_common(x: &[usize], y: &[usize], mut f: impl FnMut(usize)) {
    let (mut i, mut j) = (0, 0);
    while let (Some(&u), Some(&v)) = (x.get(i), y.get(j)) {
        match u.cmp(&v) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                f(u);
                i += 1;
                j += 1;
            }
        }
    }
}

/// For each pair `a`, the ascending list of pairs `b > a` compatible with it: first the
/// cheap tests (distinct segments, plane angles) of every pair of pairs, then the distance
/// of each distinct global segment pair those leave (the costly test, once per pair), both
/// in parallel.
fn compatibility_lists(
    pairs: &[CandidatePair],
    local_normals: &[Vector3<f64>],
    globals: &[GlobalShape],
    config: &TripletConfig,
) -> Vec<Vec<usize>> {
    let max_angle = config.max_angle_difference_deg.to_radians();
    let angle = |x: Option<&Vector3<f64>>, y: Option<&Vector3<f64>>| {
        x.zip(y).map(|(x, y)| x.dot(y).clamp(-1.0, 1.0).acos())
    };
    let consistent = |p: &CandidatePair, q: &CandidatePair| {
        if p.local == q.local || p.global == q.global {
            return false;
        }
        let local_angle = angle(local_normals.get(p.local), local_normals.get(q.local));
        let global_angle = angle(
            globals.get(p.global).map(|g| &g.normal),
            globals.get(q.global).map(|g| &g.normal),
        );
        local_angle
            .zip(global_angle)
            .is_some_and(|(l, g)| (l - g).abs() <= max_angle)
    };
    let candidates: Vec<Vec<usize>> = pairs
        .par_iter()
        .enumerate()
        .map(|(a, p)| {
            let later = pairs.iter().enumerate().skip(a + 1);
            later
                .filter(|(_, q)| consistent(p, q))
                .map(|(b, _)| b)
                .collect()
        })
        .collect();
    let near = GlobalProximity::of_edges(pairs, &candidates, globals, config);
    candidates
        .into_iter()
        .enumerate()
        .map(|(a, after_a)| {
            let ga = pairs.get(a).map(|p| p.global);
            after_a
                .into_iter()
                .filter(|&b| {
                    let gb = pairs.get(b).map(|p| p.global);
                    ga.zip(gb).is_some_and(|(ga, gb)| near.is_near(ga, gb))
                })
                .collect()
        })
        .collect()
}

/// Which global segments used by the candidate pairs lie within `τ_dist` of each other, for
/// the global pairs some edge of the graph needs (each measured once).
struct GlobalProximity {
    /// Global segment index → dense index among the used ones (`u32::MAX`: unused).
    dense: Vec<u32>,
    used: usize,
    /// Per dense pair `lo · used + hi`: whether near (false where not needed).
    near: Vec<bool>,
}

impl GlobalProximity {
    /// The proximity of the global pairs behind the graph edges `edges` (per pair `a`, its
    /// candidate partners `b`).
    fn of_edges(
        pairs: &[CandidatePair],
        edges: &[Vec<usize>],
        globals: &[GlobalShape],
        config: &TripletConfig,
    ) -> Self {
        let mut ids: Vec<usize> = pairs.iter().map(|p| p.global).collect();
        ids.sort_unstable();
        ids.dedup();
        let mut dense = vec![u32::MAX; ids.last().map_or(0, |&g| g + 1)];
        for (d, &g) in (0u32..).zip(&ids) {
            if let Some(slot) = dense.get_mut(g) {
                *slot = d;
            }
        }
        let used = ids.len();
        let mut proximity = Self {
            dense,
            used,
            near: vec![false; used * used],
        };
        let mut needed = vec![false; used * used];
        for (a, after_a) in edges.iter().enumerate() {
            for &b in after_a {
                let slot = pairs
                    .get(a)
                    .zip(pairs.get(b))
                    .and_then(|(p, q)| proximity.slot(p.global, q.global));
                if let Some(n) = slot.and_then(|k| needed.get_mut(k)) {
                    *n = true;
                }
            }
        }
        let todo: Vec<usize> = (0..needed.len()).filter(|&k| needed[k]).collect();
        let measured: Vec<bool> = todo
            .par_iter()
            .map(|&k| {
                let (lo, hi) = (ids.get(k / used), ids.get(k % used));
                lo.zip(hi)
                    .is_some_and(|(&ga, &gb)| globals_near(globals, ga, gb, config))
            })
            .collect();
        for (k, near) in todo.into_iter().zip(measured) {
            if let Some(slot) = proximity.near.get_mut(k) {
                *slot = near;
            }
        }
        proximity
    }

    /// The dense slot of the global pair `{ga, gb}`, smaller index first.
    fn slot(&self, ga: usize, gb: usize) -> Option<usize> {
        let a = *self.dense.get(ga).filter(|&&d| d != u32::MAX)? as usize;
        let b = *self.dense.get(gb).filter(|&&d| d != u32::MAX)? as usize;
        Some(a.min(b) * self.used + a.max(b))
    }

    fn is_near(&self, ga: usize, gb: usize) -> bool {
        self.slot(ga, gb)
            .and_then(|k| self.near.get(k))
            .copied()
            .unwrap_or(false)
    }
}

/// Whether global segments `ga < gb` lie within `τ_dist` of each other (hull or centroid
/// distance, as configured).
fn globals_near(globals: &[GlobalShape], ga: usize, gb: usize, config: &TripletConfig) -> bool {
    let limit = config.max_segment_distance;
    match (globals.get(ga), globals.get(gb)) {
        (Some(x), Some(y)) => match config.distance_kind {
            SegmentDistanceKind::Centroid => (x.centroid - y.centroid).norm() <= limit,
            SegmentDistanceKind::Hull => x.outline.within(&y.outline, limit),
        },
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Plane;
    use geo::{LineString, Polygon};
    use nalgebra::Unit;

    /// A square outline of side `side` centred at `center` on the plane with `normal`.
    fn square(normal: Vector3<f64>, center: Point3<f64>, side: f64) -> SegmentHull {
        let plane = Plane::from_normal_and_point(Unit::new_normalize(normal), &center);
        let (u, v) = plane.basis();
        let e = center - plane.origin_point();
        let (cu, cv) = (u.dot(&e), v.dot(&e));
        let h = side / 2.0;
        let ring = vec![
            (cu - h, cv - h),
            (cu + h, cv - h),
            (cu + h, cv + h),
            (cu - h, cv + h),
        ];
        SegmentHull {
            plane,
            polygon: Polygon::new(LineString::from(ring), vec![]),
        }
    }

    /// A star-shaped outline of `n` vertices at random radii up to `radius` around `center`
    /// (one vertex per sector of an `n`-gon, so the ring is simple), mostly not convex.
    fn star(
        rng: &mut impl rand::Rng,
        normal: Vector3<f64>,
        center: Point3<f64>,
        radius: f64,
        n: usize,
    ) -> SegmentHull {
        let plane = Plane::from_normal_and_point(Unit::new_normalize(normal), &center);
        let (u, v) = plane.basis();
        let e = center - plane.origin_point();
        let (cu, cv) = (u.dot(&e), v.dot(&e));
        let sector = std::f64::consts::TAU / n as f64;
        let ring: Vec<(f64, f64)> = (0..n)
            .map(|k| {
                let angle = (k as f64 + rng.random_range(0.0..0.9)) * sector;
                let r = radius * rng.random_range(0.3..1.0);
                (cu + r * angle.cos(), cv + r * angle.sin())
            })
            .collect();
        SegmentHull {
            plane,
            polygon: Polygon::new(LineString::from(ring), vec![]),
        }
    }

    #[test]
    fn hull_distance_of_parallel_squares_is_their_gap() {
        let a = Outline::new(&square(Vector3::z(), Point3::origin(), 1.0));
        let b = Outline::new(&square(Vector3::z(), Point3::new(3.0, 0.0, 0.0), 1.0));
        assert!((a.distance(&b) - 2.0).abs() < 1e-9);
        // Stacked squares: the gap is the interior-to-interior distance along the normal.
        let c = Outline::new(&square(Vector3::z(), Point3::new(0.0, 0.0, 0.7), 0.5));
        assert!((a.distance(&c) - 0.7).abs() < 1e-9);
        assert!(a.within(&c, 0.71) && !a.within(&c, 0.69));
    }

    #[test]
    fn within_agrees_with_the_distance() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut near = 0;
        for _ in 0..128 {
            let mut r = || rng.random_range(-1.0..1.0);
            let a = Outline::new(&square(
                Vector3::new(r(), r(), r()),
                Point3::new(r(), r(), r()),
                1.0,
            ));
            let b = Outline::new(&square(
                Vector3::new(r(), r(), r()),
                Point3::new(3.0 * r(), 3.0 * r(), 3.0 * r()),
                1.5,
            ));
            let limit = 1.0 + r();
            let expected = a.distance(&b) <= limit;
            assert_eq!(a.within(&b, limit), expected);
            assert_eq!(b.within(&a, limit), expected);
            near += usize::from(expected);
        }
        assert!(near > 16 && near < 112, "{near}");
        // outlines of many edges, where most edge pairs are far apart
        let mut near = 0;
        for _ in 0..128 {
            let mut r = || rng.random_range(-1.0..1.0);
            let (na, ca) = (Vector3::new(r(), r(), r()), Point3::new(r(), r(), r()));
            let (nb, cb) = (
                Vector3::new(r(), r(), r()),
                Point3::new(3.0 * r(), 3.0 * r(), 3.0 * r()),
            );
            let limit = 0.6 + 0.5 * r();
            let a = Outline::new(&star(&mut rng, na, ca, 1.0, 40));
            let b = Outline::new(&star(&mut rng, nb, cb, 1.5, 60));
            let expected = a.distance(&b) <= limit;
            assert_eq!(a.within(&b, limit), expected);
            assert_eq!(b.within(&a, limit), expected);
            near += usize::from(expected);
        }
        assert!(near > 16 && near < 112, "{near}");
    }

    #[test]
    fn piercing_squares_have_zero_distance() {
        let a = Outline::new(&square(Vector3::z(), Point3::origin(), 2.0));
        let b = Outline::new(&square(Vector3::x(), Point3::origin(), 2.0));
        assert!(a.distance(&b) < 1e-12);
    }

    #[test]
    fn segment_distance_handles_skew_and_parallel_lines() {
        let d = segment_segment_distance(
            &Point3::new(0.0, 0.0, 0.0),
            &Point3::new(1.0, 0.0, 0.0),
            &Point3::new(0.5, -1.0, 2.0),
            &Point3::new(0.5, 1.0, 2.0),
        );
        assert!((d - 2.0).abs() < 1e-12);
        let d = segment_segment_distance(
            &Point3::new(0.0, 0.0, 0.0),
            &Point3::new(1.0, 0.0, 0.0),
            &Point3::new(2.0, 1.0, 0.0),
            &Point3::new(3.0, 1.0, 0.0),
        );
        assert!((d - 2f64.sqrt()).abs() < 1e-12);
    }

    fn shape(normal: Vector3<f64>, center: Point3<f64>) -> GlobalShape {
        let hull = square(normal, center, 1.0);
        GlobalShape {
            normal: hull.plane.normal.into_inner(),
            centroid: center,
            outline: Outline::new(&hull),
        }
    }

    fn pair(local: usize, global: usize) -> CandidatePair {
        CandidatePair {
            local,
            global,
            appearance_distance: 0.0,
        }
    }

    #[test]
    fn triplets_are_the_triangles_of_compatible_pairs() {
        let normals = [Vector3::x(), Vector3::y(), Vector3::z(), Vector3::z()];
        let globals = vec![
            shape(Vector3::x(), Point3::new(1.0, 0.0, 0.0)),
            shape(Vector3::y(), Point3::new(0.0, 1.0, 0.0)),
            shape(Vector3::z(), Point3::new(0.0, 0.0, 1.0)),
            shape(Vector3::z(), Point3::new(0.0, 0.0, 40.0)),
            shape(Vector3::x(), Point3::new(1.0, 0.2, 0.0)),
        ];
        let pairs = vec![
            pair(0, 0),
            pair(1, 1),
            pair(2, 2),
            pair(3, 3), // too far from the others
            pair(0, 4), // repeats local 0 with pair 0
            pair(2, 4), // plane angles inconsistent with pairs 0 and 1
        ];
        let config = TripletConfig::default();
        let triplets = enumerate(&pairs, &normals, &globals, &config);
        assert_eq!(triplets, vec![[0, 1, 2], [1, 2, 4]]);
    }

    #[test]
    fn centroid_distance_is_used_when_configured() {
        let normals = [Vector3::x(), Vector3::y(), Vector3::z()];
        let globals = vec![
            shape(Vector3::x(), Point3::new(0.0, 0.0, 0.0)),
            shape(Vector3::y(), Point3::new(4.9, 0.0, 0.0)),
            shape(Vector3::z(), Point3::new(5.2, 0.0, 0.0)),
        ];
        let pairs = vec![pair(0, 0), pair(1, 1), pair(2, 2)];
        let mut config = TripletConfig {
            distance_kind: SegmentDistanceKind::Centroid,
            ..TripletConfig::default()
        };
        assert!(enumerate(&pairs, &normals, &globals, &config).is_empty());
        config.max_segment_distance = 5.3;
        assert_eq!(
            enumerate(&pairs, &normals, &globals, &config),
            vec![[0, 1, 2]]
        );
    }
}
