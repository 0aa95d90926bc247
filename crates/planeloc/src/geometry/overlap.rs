//! The area of the intersection of two polygons, without building the intersection (ours;
//! the reference code intersects the hulls with a polygon clipper and takes the result's
//! area, as this crate did with geo's `BooleanOps`).
//!
//! By Green's theorem the area of a region is `½ ∮ (x dy − y dx)` over its boundary, and the
//! boundary of `A ∩ B` is the part of `A`'s boundary inside `B` plus the part of `B`'s
//! boundary inside `A`, both counter-clockwise. So the area needs only, for every edge of
//! each polygon, where it crosses the other polygon's boundary and whether its pieces lie
//! inside. The walk along `A`'s boundary starts from whether its first vertex lies inside
//! `B` (a ray to `+x`) and flips at every crossing; the same for `B`.
//!
//! The decisions (does an edge cross an edge, does a ray cross an edge) use exact orientation
//! predicates (Shewchuk's, from the `robust` crate), and every tie is broken as if `B` were
//! moved by `(ε, ε²)` for an infinitely small `ε > 0` (simulation of simplicity). Moved so,
//! no vertex lies on the other polygon's boundary and no edges overlap, so every crossing is
//! proper and all decisions agree with each other. The area changes continuously with the
//! move, so its limit is the intersection area of the polygons as given: identical polygons,
//! shared edges and vertices on edges (a hull mapped onto itself by the identity) come out
//! right. Only the crossing points and the sums are rounded; each crossing point is computed
//! once and used by both walks, so the boundary pieces close up. Inside means an odd number
//! of crossings, so an outline that touches itself at a vertex (an alpha shape's can) counts
//! once.
//!
//! Edges that cannot cross are skipped with horizontal slabs over the overlap of the two
//! bounding boxes: each edge is listed in the slabs its `y` range reaches, and a pair is
//! tested once, in the first slab both reach.
//!
//! Speed: on the simulated workshop query 768 of `benches/localize_workshop.rs` (planeloc-sim)
//! one localization intersects 287 pairs of hulls (global ones of 200 vertices on average,
//! local ones of 58). geo's `BooleanOps` took 18 ms for them, this 3.4 ms (summed over both
//! threads of the 2-core VM, moving and projecting the hull included), and the same 233
//! pairs passed `τ_area`. geo's clipper rounds the vertices to an integer grid, so the two
//! agree to about 1e-8 of the area.

use geo::Coord;

/// Edges per slab the slab count aims at.
const EDGES_PER_SLAB: usize = 4;
/// Most slabs.
const MAX_SLABS: usize = 1024;

/// Area of the intersection of the polygons with the vertex rings `a` and `b` (either
/// orientation; a closing vertex equal to the first, and repeated vertices, are allowed).
/// 0 when either ring has fewer than three distinct vertices, zero area or a non-finite
/// coordinate.
pub fn intersection_area(a: &[Coord<f64>], b: &[Coord<f64>]) -> f64 {
    let (Some(a), Some(b)) = (Ring::new(a), Ring::new(b)) else {
        return 0.0;
    };
    let lo = Coord {
        x: a.lo.x.max(b.lo.x),
        y: a.lo.y.max(b.lo.y),
    };
    let hi = Coord {
        x: a.hi.x.min(b.hi.x),
        y: a.hi.y.min(b.hi.y),
    };
    if !(lo.x < hi.x && lo.y < hi.y) {
        return 0.0;
    }
    let crossings = crossings(&a, &b, lo, hi);
    // cross products relative to a point of the overlap stay small
    let origin = Coord {
        x: 0.5 * (lo.x + hi.x),
        y: 0.5 * (lo.y + hi.y),
    };
    let a_inside = a_vertex_inside_b(a.vertex(0), &b);
    let b_inside = b_vertex_inside_a(b.vertex(0), &a);
    let a_part = walk(
        &a,
        crossings.iter().map(|c| (c.edge_a, c.t_a, c.point)),
        a_inside,
        origin,
    );
    let b_part = walk(
        &b,
        crossings.iter().map(|c| (c.edge_b, c.t_b, c.point)),
        b_inside,
        origin,
    );
    (0.5 * (a_part + b_part)).max(0.0)
}

/// A polygon's vertices, counter-clockwise, without repeated consecutive vertices or a
/// closing one, and their bounding box.
struct Ring {
    vertices: Vec<Coord<f64>>,
    lo: Coord<f64>,
    hi: Coord<f64>,
}

impl Ring {
    /// `None` for fewer than three distinct vertices, zero area or a non-finite coordinate.
    fn new(coords: &[Coord<f64>]) -> Option<Self> {
        if !coords.iter().all(|c| c.x.is_finite() && c.y.is_finite()) {
            return None;
        }
        let mut vertices: Vec<Coord<f64>> = Vec::with_capacity(coords.len());
        for &c in coords {
            if vertices.last() != Some(&c) {
                vertices.push(c);
            }
        }
        while vertices.len() > 1 && vertices.first() == vertices.last() {
            vertices.pop();
        }
        let first = *vertices.first()?;
        let twice_area: f64 = vertices
            .iter()
            .zip(vertices.iter().skip(1))
            .map(|(&p, &q)| cross(p - first, q - first))
            .sum();
        if vertices.len() < 3 || twice_area == 0.0 || !twice_area.is_finite() {
            return None;
        }
        if twice_area < 0.0 {
            vertices.reverse();
        }
        let (mut lo, mut hi) = (first, first);
        for c in &vertices {
            lo = Coord {
                x: lo.x.min(c.x),
                y: lo.y.min(c.y),
            };
            hi = Coord {
                x: hi.x.max(c.x),
                y: hi.y.max(c.y),
            };
        }
        Some(Self { vertices, lo, hi })
    }

    fn len(&self) -> usize {
        self.vertices.len()
    }

    fn vertex(&self, i: usize) -> Coord<f64> {
        self.vertices[i % self.vertices.len()]
    }

    /// Edge `i`, from vertex `i` to the next.
    fn edge(&self, i: usize) -> (Coord<f64>, Coord<f64>) {
        (self.vertex(i), self.vertex(i + 1))
    }
}

/// A crossing of edge `edge_a` of `A` with edge `edge_b` of `B`: the point, and its
/// parameters along both edges (0 at the edge's start, 1 at its end).
struct Crossing {
    edge_a: usize,
    edge_b: usize,
    point: Coord<f64>,
    t_a: f64,
    t_b: f64,
}

/// `(q − p) × (r − p)`, positive when `r` lies left of `p → q`, exactly.
fn orient(p: Coord<f64>, q: Coord<f64>, r: Coord<f64>) -> f64 {
    let c = |c: Coord<f64>| robust::Coord { x: c.x, y: c.y };
    robust::orient2d(c(p), c(q), c(r))
}

fn cross(u: Coord<f64>, v: Coord<f64>) -> f64 {
    u.x * v.y - u.y * v.x
}

/// Whether the point `r` of `B`, moved by `δ = (ε, ε²)`, lies left of `A`'s edge `p → q`
/// (`p ≠ q`): the orientation `(q − p) × (r + δ − p) = (q − p) × (r − p) + u_x ε² − u_y ε`
/// with `u = q − p`, whose sign for an infinitely small `ε` is that of the first term that
/// is not zero.
fn left_of_a_edge(p: Coord<f64>, q: Coord<f64>, r: Coord<f64>) -> bool {
    let det = orient(p, q, r);
    if det != 0.0 {
        return det > 0.0;
    }
    let u = q - p;
    if u.y != 0.0 { u.y < 0.0 } else { u.x > 0.0 }
}

/// Whether the point `r` of `A` lies left of `B`'s edge `p → q` (`p ≠ q`) moved by `δ`:
/// `(q − p) × (r − δ − p) = (q − p) × (r − p) − u_x ε² + u_y ε`.
fn left_of_b_edge(p: Coord<f64>, q: Coord<f64>, r: Coord<f64>) -> bool {
    let det = orient(p, q, r);
    if det != 0.0 {
        return det > 0.0;
    }
    let u = q - p;
    if u.y != 0.0 { u.y > 0.0 } else { u.x < 0.0 }
}

/// Whether the vertex `r` of `A` lies inside `b` moved by `δ`: the parity of `b`'s edges
/// that cross the ray from `r` to `+x`. A moved vertex lies above the ray's line when
/// `y + ε² > r_y`, that is `y ≥ r_y`.
fn a_vertex_inside_b(r: Coord<f64>, b: &Ring) -> bool {
    (0..b.len()).fold(false, |inside, j| {
        let (p, q) = b.edge(j);
        let q_above = q.y >= r.y;
        // an upward edge crosses the ray when `r` lies left of it, a downward one when right
        inside ^ ((p.y >= r.y) != q_above && left_of_b_edge(p, q, r) == q_above)
    })
}

/// Whether the vertex `r` of `B`, moved by `δ`, lies inside `a`: as
/// [`a_vertex_inside_b`], with `a`'s vertex above the moved ray's line when `y > r_y + ε²`,
/// that is `y > r_y`.
fn b_vertex_inside_a(r: Coord<f64>, a: &Ring) -> bool {
    (0..a.len()).fold(false, |inside, i| {
        let (p, q) = a.edge(i);
        let q_above = q.y > r.y;
        inside ^ ((p.y > r.y) != q_above && left_of_a_edge(p, q, r) == q_above)
    })
}

/// The crossing of `A`'s edge `a0 → a1` with `B`'s edge `b0 → b1` moved by `δ`, if they
/// cross: the point (on `A`'s edge) and its parameters along both edges.
fn crossing(
    (a0, a1): (Coord<f64>, Coord<f64>),
    (b0, b1): (Coord<f64>, Coord<f64>),
) -> Option<(Coord<f64>, f64, f64)> {
    if left_of_a_edge(a0, a1, b0) == left_of_a_edge(a0, a1, b1)
        || left_of_b_edge(b0, b1, a0) == left_of_b_edge(b0, b1, a1)
    {
        return None;
    }
    let (da, db) = (a1 - a0, b1 - b0);
    let t_a = cross(b0 - a0, db) / cross(da, db);
    // nearly parallel edges: any point of the short overlap will do
    let t_a = if t_a.is_finite() {
        t_a.clamp(0.0, 1.0)
    } else {
        0.5
    };
    let point = a0 + da * t_a;
    let along = point - b0;
    let t_b = ((along.x * db.x + along.y * db.y) / (db.x * db.x + db.y * db.y)).clamp(0.0, 1.0);
    Some((point, t_a, t_b))
}

/// Every crossing of an edge of `a` with an edge of `b` (moved by `δ`); `lo`, `hi` bound
/// the overlap of their bounding boxes, where every crossing lies.
fn crossings(a: &Ring, b: &Ring, lo: Coord<f64>, hi: Coord<f64>) -> Vec<Crossing> {
    let slabs = ((a.len() + b.len()) / EDGES_PER_SLAB).clamp(1, MAX_SLABS);
    let height = (hi.y - lo.y) / slabs as f64;
    let slab = |y: f64| (((y - lo.y) / height).max(0.0) as usize).min(slabs - 1);
    // an edge's bounding box, and its first and last slab; `None` when it misses the overlap
    let reach = |(p, q): (Coord<f64>, Coord<f64>)| {
        let (x0, x1) = (p.x.min(q.x), p.x.max(q.x));
        let (y0, y1) = (p.y.min(q.y), p.y.max(q.y));
        (x0 <= hi.x && x1 >= lo.x && y0 <= hi.y && y1 >= lo.y)
            .then(|| ([x0, x1, y0, y1], slab(y0), slab(y1)))
    };
    let b_reach: Vec<_> = (0..b.len()).map(|j| reach(b.edge(j))).collect();
    // `b`'s edges per slab: `listed[starts[s]..starts[s + 1]]`
    let mut starts = vec![0usize; slabs + 1];
    for &(_, first, last) in b_reach.iter().flatten() {
        for s in first..=last {
            starts[s + 1] += 1;
        }
    }
    for s in 0..slabs {
        starts[s + 1] += starts[s];
    }
    let mut fill = starts.clone();
    let mut listed = vec![0usize; starts[slabs]];
    for (j, &(_, first, last)) in b_reach
        .iter()
        .enumerate()
        .filter_map(|(j, r)| Some((j, r.as_ref()?)))
    {
        for s in first..=last {
            listed[fill[s]] = j;
            fill[s] += 1;
        }
    }
    let mut found = Vec::new();
    for i in 0..a.len() {
        let edge_a = a.edge(i);
        let Some((a_box, a_first, a_last)) = reach(edge_a) else {
            continue;
        };
        for s in a_first..=a_last {
            for &j in &listed[starts[s]..starts[s + 1]] {
                let Some((b_box, b_first, _)) = b_reach[j] else {
                    continue;
                };
                // each pair once, in the first slab both reach
                let boxes_meet = a_box[0] <= b_box[1]
                    && b_box[0] <= a_box[1]
                    && a_box[2] <= b_box[3]
                    && b_box[2] <= a_box[3];
                if s != a_first.max(b_first) || !boxes_meet {
                    continue;
                }
                if let Some((point, t_a, t_b)) = crossing(edge_a, b.edge(j)) {
                    found.push(Crossing {
                        edge_a: i,
                        edge_b: j,
                        point,
                        t_a,
                        t_b,
                    });
                }
            }
        }
    }
    found
}

/// Twice the signed area (about `origin`) of the pieces of `ring`'s boundary that lie
/// inside the other polygon: `inside` is whether the first vertex does, and `crossings`
/// gives each crossing's edge of `ring`, parameter along it and point.
fn walk(
    ring: &Ring,
    crossings: impl Iterator<Item = (usize, f64, Coord<f64>)>,
    mut inside: bool,
    origin: Coord<f64>,
) -> f64 {
    let mut ordered: Vec<(usize, f64, Coord<f64>)> = crossings.collect();
    ordered.sort_unstable_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)));
    let mut ordered = ordered.into_iter().peekable();
    let mut twice = 0.0;
    for i in 0..ring.len() {
        let (start, end) = ring.edge(i);
        let mut from = start;
        while let Some((_, _, point)) = ordered.next_if(|c| c.0 == i) {
            if inside {
                twice += cross(from - origin, point - origin);
            }
            inside = !inside;
            from = point;
        }
        if inside {
            twice += cross(from - origin, end - origin);
        }
    }
    twice
}

#[cfg(test)]
mod tests {
    use super::*;
    use geo::{Area, BooleanOps, LineString, Polygon};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn ring(points: &[(f64, f64)]) -> Vec<Coord<f64>> {
        points.iter().map(|&(x, y)| Coord { x, y }).collect()
    }

    /// The area of geo's boolean intersection, the clipper this module replaces. It rounds
    /// the vertices to an integer grid, so it agrees to about 1e-8 of the area.
    fn clipped_area(a: &[Coord<f64>], b: &[Coord<f64>]) -> f64 {
        use geo::orient::{Direction, Orient};
        let polygon = |r: &[Coord<f64>]| {
            Polygon::new(LineString::new(r.to_vec()), vec![]).orient(Direction::Default)
        };
        polygon(a).intersection(&polygon(b)).unsigned_area()
    }

    /// A random simple star-shaped polygon of `n` vertices around `center`, radii in
    /// `0.3 ..= 1.0` times `scale`, optionally rounded to a grid of `grid` (to make
    /// collinear edges and shared vertices likely; drawn again until the rounded ring is
    /// simple).
    fn star(
        rng: &mut ChaCha8Rng,
        center: (f64, f64),
        scale: f64,
        n: usize,
        grid: f64,
    ) -> Vec<Coord<f64>> {
        loop {
            let ring: Vec<Coord<f64>> = (0..n)
                .map(|k| {
                    let angle =
                        std::f64::consts::TAU * (k as f64 + rng.random_range(0.0..0.8)) / n as f64;
                    let radius = scale * rng.random_range(0.3..=1.0);
                    let c = Coord {
                        x: center.0 + radius * angle.cos(),
                        y: center.1 + radius * angle.sin(),
                    };
                    if grid > 0.0 {
                        Coord {
                            x: (c.x / grid).round() * grid,
                            y: (c.y / grid).round() * grid,
                        }
                    } else {
                        c
                    }
                })
                .collect();
            if is_simple(&ring) {
                return ring;
            }
        }
    }

    /// Whether the closed segments `p0 p1` and `q0 q1` share a point (exactly).
    fn segments_meet(
        (p0, p1): (Coord<f64>, Coord<f64>),
        (q0, q1): (Coord<f64>, Coord<f64>),
    ) -> bool {
        let within = |a: Coord<f64>, b: Coord<f64>, c: Coord<f64>| {
            a.x.min(b.x) <= c.x && c.x <= a.x.max(b.x) && a.y.min(b.y) <= c.y && c.y <= a.y.max(b.y)
        };
        let sides = [
            orient(p0, p1, q0),
            orient(p0, p1, q1),
            orient(q0, q1, p0),
            orient(q0, q1, p1),
        ];
        let opposite = |a: f64, b: f64| (a > 0.0 && b < 0.0) || (a < 0.0 && b > 0.0);
        (opposite(sides[0], sides[1]) && opposite(sides[2], sides[3]))
            || (sides[0] == 0.0 && within(p0, p1, q0))
            || (sides[1] == 0.0 && within(p0, p1, q1))
            || (sides[2] == 0.0 && within(q0, q1, p0))
            || (sides[3] == 0.0 && within(q0, q1, p1))
    }

    /// Whether the ring is a simple polygon: no repeated vertex, no two edges meeting except
    /// neighbours at their shared vertex, and no neighbour folding back along the other.
    fn is_simple(r: &[Coord<f64>]) -> bool {
        let n = r.len();
        let edge = |i: usize| (r[i], r[(i + 1) % n]);
        for i in 0..n {
            for j in i + 1..n {
                if r[i] == r[j] {
                    return false;
                }
                let neighbours = j == i + 1 || (i == 0 && j == n - 1);
                if !neighbours && segments_meet(edge(i), edge(j)) {
                    return false;
                }
            }
            let (a, b, c) = (r[i], r[(i + 1) % n], r[(i + 2) % n]);
            let back = (b - a).x * (c - b).x + (b - a).y * (c - b).y < 0.0;
            if orient(a, b, c) == 0.0 && back {
                return false;
            }
        }
        true
    }

    #[test]
    fn rectangles_overlap_by_the_product_of_their_spans() {
        let a = ring(&[(0.0, 0.0), (4.0, 0.0), (4.0, 3.0), (0.0, 3.0)]);
        let cases = [
            // (b, expected area)
            (ring(&[(1.0, 1.0), (6.0, 1.0), (6.0, 2.0), (1.0, 2.0)]), 3.0),
            // sharing the edge x = 4 from outside: touching only
            (ring(&[(4.0, 0.0), (5.0, 0.0), (5.0, 3.0), (4.0, 3.0)]), 0.0),
            // sharing the edges x = 0, y = 0 from inside
            (ring(&[(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)]), 4.0),
            // the same rectangle
            (a.clone(), 12.0),
            // containing it, sharing the edge y = 3
            (
                ring(&[(-1.0, -1.0), (5.0, -1.0), (5.0, 3.0), (-1.0, 3.0)]),
                12.0,
            ),
            // a corner on a corner
            (ring(&[(4.0, 3.0), (5.0, 3.0), (5.0, 4.0), (4.0, 4.0)]), 0.0),
            // far away
            (ring(&[(10.0, 10.0), (11.0, 10.0), (11.0, 11.0)]), 0.0),
            // clockwise, closed, with a repeated vertex: the square (1, 1)–(3, 2)
            (
                ring(&[
                    (1.0, 1.0),
                    (1.0, 2.0),
                    (3.0, 2.0),
                    (3.0, 2.0),
                    (3.0, 1.0),
                    (1.0, 1.0),
                ]),
                2.0,
            ),
        ];
        for (b, expected) in &cases {
            for (x, y) in [(&a, b), (b, &a)] {
                let area = intersection_area(x, y);
                assert!(
                    (area - expected).abs() < 1e-12,
                    "{area} vs {expected} for {b:?}"
                );
            }
        }
    }

    /// Twice the signed area of a ring (shoelace).
    fn twice_signed_area(r: &[Coord<f64>]) -> f64 {
        (0..r.len())
            .map(|i| cross(r[i], r[(i + 1) % r.len()]))
            .sum()
    }

    #[test]
    fn a_polygon_overlaps_itself_by_its_area() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for grid in [0.0, 0.25] {
            for _ in 0..200 {
                let n = rng.random_range(3..if grid > 0.0 { 16 } else { 40 });
                let a = star(&mut rng, (0.0, 0.0), 2.0, n, grid);
                let own = 0.5 * twice_signed_area(&a).abs();
                let area = intersection_area(&a, &a);
                assert!(
                    (area - own).abs() <= 1e-12 * own.max(1.0),
                    "{area} vs {own}"
                );
            }
        }
    }

    /// `subject` clipped by the convex counter-clockwise `clip` (Sutherland–Hodgman).
    fn clipped_by_convex(subject: &[Coord<f64>], clip: &[Coord<f64>]) -> Vec<Coord<f64>> {
        let mut out = subject.to_vec();
        for k in 0..clip.len() {
            let (p, q) = (clip[k], clip[(k + 1) % clip.len()]);
            let side = |c: Coord<f64>| cross(q - p, c - p);
            let input = std::mem::take(&mut out);
            for i in 0..input.len() {
                let (s, e) = (input[i], input[(i + 1) % input.len()]);
                let (ds, de) = (side(s), side(e));
                if ds >= 0.0 {
                    out.push(s);
                }
                if (ds >= 0.0) != (de >= 0.0) {
                    out.push(s + (e - s) * (ds / (ds - de)));
                }
            }
        }
        out
    }

    /// The convex hull of `points`, counter-clockwise (monotone chain).
    fn convex_hull(mut points: Vec<Coord<f64>>) -> Vec<Coord<f64>> {
        points.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        let mut hull: Vec<Coord<f64>> = Vec::new();
        for pass in [points.clone(), points.into_iter().rev().collect()] {
            let start = hull.len();
            for p in pass {
                while hull.len() >= start + 2
                    && cross(
                        hull[hull.len() - 1] - hull[hull.len() - 2],
                        p - hull[hull.len() - 2],
                    ) <= 0.0
                {
                    hull.pop();
                }
                hull.push(p);
            }
            hull.pop();
        }
        hull
    }

    #[test]
    fn convex_polygons_overlap_as_clipping_says() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..2000 {
            let a = convex_hull(star(&mut rng, (0.0, 0.0), 2.0, 12, 0.0));
            let center = (rng.random_range(-2.5..2.5), rng.random_range(-2.5..2.5));
            let scale = rng.random_range(0.5..3.0);
            let b = convex_hull(star(&mut rng, center, scale, 12, 0.0));
            let expected = 0.5 * twice_signed_area(&clipped_by_convex(&a, &b));
            for value in [intersection_area(&a, &b), intersection_area(&b, &a)] {
                assert!(
                    (value - expected).abs() <= 1e-12 * expected.max(1.0),
                    "{value} vs {expected}"
                );
            }
        }
    }

    #[test]
    fn random_polygons_overlap_as_the_clipper_says() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        // grid 0.25 puts vertices on each other's edges and makes edges overlap
        for grid in [0.0, 0.25] {
            for _ in 0..2000 {
                // rounded rings of many vertices are seldom simple
                let most = if grid > 0.0 { 16 } else { 60 };
                let (n_a, n_b) = (rng.random_range(3..most), rng.random_range(3..most));
                let a = star(&mut rng, (0.0, 0.0), 2.0, n_a, grid);
                let center = (rng.random_range(-2.5..2.5), rng.random_range(-2.5..2.5));
                let scale = rng.random_range(0.5..3.0);
                let b = star(&mut rng, center, scale, n_b, grid);
                let expected = clipped_area(&a, &b);
                let area = intersection_area(&a, &b);
                let reverse = intersection_area(&b, &a);
                for value in [area, reverse] {
                    assert!(
                        (value - expected).abs() <= 1e-7 * expected.max(1.0),
                        "{value} vs {expected}: {a:?} {b:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn degenerate_rings_have_no_overlap() {
        let square = ring(&[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]);
        let degenerate = [
            ring(&[]),
            ring(&[(0.0, 0.0), (1.0, 1.0)]),
            ring(&[(0.0, 0.0), (0.5, 0.5), (1.0, 1.0)]),
            ring(&[(0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0)]),
            ring(&[(0.0, 0.0), (f64::NAN, 0.5), (1.0, 1.0), (0.0, 1.0)]),
            ring(&[(0.0, 0.0), (f64::INFINITY, 0.0), (1.0, 1.0)]),
        ];
        for d in &degenerate {
            assert_eq!(intersection_area(&square, d), 0.0);
            assert_eq!(intersection_area(d, &square), 0.0);
        }
    }
}
