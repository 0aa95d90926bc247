//! Segment outlines: 2-D polygons on a plane, built as alpha shapes, and their overlap area
//! ([RAS19] §3.1 step "hull" and §3.4/§4.3 overlap tests; [ECMR17] eq. 12; SPEC.md §1.6).
//!
//! A [`SegmentHull`] stores its polygon in the plane coordinates `(u·(q−o), v·(q−o))`, with
//! `(u, v) = plane.basis()` and `o = plane.origin_point()`. Construction: project the points
//! on the plane, voxel-filter them in 2-D (centroid per cell), Delaunay-triangulate (spade),
//! keep the triangles whose circumradius is below `α`, take the edge-connected region of
//! largest area, trace its outer boundary and simplify it with Ramer–Douglas–Peucker (geo's
//! `Simplify`). The overlap of two hulls projects the other outline orthogonally onto this
//! hull's plane and takes the area of their intersection ([`super::overlap`]).
//!
//! [`SegmentHull::from_outline`] builds the same kind of hull from an outline that is already
//! ordered (RGB-D extraction traces it on the pixel mask): projection, orientation and
//! simplification only, linear in the outline's length.
//!
//! Deliberate differences from the reference code (PCL `ConcaveHull`):
//! - Only the outer boundary of the largest region is kept; holes and smaller regions are
//!   dropped, so the hull is always one simple polygon without interiors.
//! - If simplification would leave fewer than three vertices, zero area or a self-intersecting
//!   ring, the unsimplified outline is kept.
//! - [ECMR17] used convex hulls; an alpha shape with large `α` gives the convex hull.

use std::collections::BTreeMap;

use geo::{Area, Coord, LineString, MapCoords, Polygon, Simplify, Validation};
use nalgebra::{Point3, Vector2, Vector3};
use spade::handles::{FixedFaceHandle, InnerTag};
use spade::{DelaunayTriangulation, Triangulation};

use super::{Plane, Pose, overlap};

type Tri = DelaunayTriangulation<spade::Point2<f64>>;
type Edge<'a> = spade::handles::DirectedEdgeHandle<'a, spade::Point2<f64>, (), (), ()>;

/// Normals closer to perpendicular than this (|cos|) make a projection degenerate.
const MIN_PROJECTION_COS: f64 = 1e-9;

/// A planar segment's outline: a simple polygon in the 2-D coordinates of its plane.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentHull {
    /// The supporting plane.
    pub plane: Plane,
    /// Outline in the plane coordinates `(u·(q−o), v·(q−o))` of [`Plane::basis`] with origin
    /// [`Plane::origin_point`], counter-clockwise.
    pub polygon: Polygon<f64>,
}

/// The affine map from 3-D points to a plane's 2-D coordinates and back.
struct PlaneFrame {
    origin: Point3<f64>,
    u: Vector3<f64>,
    v: Vector3<f64>,
}

impl PlaneFrame {
    fn of(plane: &Plane) -> Self {
        let (u, v) = plane.basis();
        Self {
            origin: plane.origin_point(),
            u,
            v,
        }
    }

    /// Coordinates of the orthogonal projection of `q` on the plane.
    fn to_2d(&self, q: &Point3<f64>) -> Coord<f64> {
        let e = q - self.origin;
        Coord {
            x: self.u.dot(&e),
            y: self.v.dot(&e),
        }
    }

    fn to_3d(&self, c: Coord<f64>) -> Point3<f64> {
        self.origin + self.u * c.x + self.v * c.y
    }
}

impl SegmentHull {
    /// The alpha-shape outline of `points` on `plane`: points are projected on the plane,
    /// voxel-filtered with cell size `voxel` (no filtering unless `voxel > 0`), triangles with
    /// circumradius `≥ alpha` are dropped, and the outline is simplified with tolerance
    /// `simplify_eps` (none unless `> 0`). Non-finite points are ignored. `None` when no
    /// region of positive area remains (fewer than three points, collinear points, `alpha`
    /// too small).
    pub fn from_points(
        plane: &Plane,
        points: &[Point3<f64>],
        voxel: f64,
        alpha: f64,
        simplify_eps: f64,
    ) -> Option<SegmentHull> {
        let frame = PlaneFrame::of(plane);
        let projected: Vec<Coord<f64>> = points
            .iter()
            .filter(|q| q.iter().all(|c| c.is_finite()))
            .map(|q| frame.to_2d(q))
            .collect();
        let filtered = voxel_filter(&projected, voxel);
        let outline = alpha_shape_outline(&filtered, alpha)?;
        let polygon = simplified(Polygon::new(LineString::new(outline), vec![]), simplify_eps);
        Some(SegmentHull {
            plane: *plane,
            polygon,
        })
    }

    /// The hull of an ordered, closed outline (either orientation, first vertex not
    /// repeated): projected on `plane`, oriented counter-clockwise, started at its extreme
    /// vertex and simplified with tolerance `simplify_eps` (none unless `> 0`), as
    /// [`Self::from_points`] finishes its alpha shape. Non-finite points are ignored. `None`
    /// for fewer than three points or zero area.
    pub fn from_outline(
        plane: &Plane,
        outline: &[Point3<f64>],
        simplify_eps: f64,
    ) -> Option<SegmentHull> {
        let frame = PlaneFrame::of(plane);
        let mut ring: Vec<Coord<f64>> = outline
            .iter()
            .filter(|q| q.iter().all(|c| c.is_finite()))
            .map(|q| frame.to_2d(q))
            .collect();
        let area = signed_area(&ring);
        if ring.len() < 3 || area == 0.0 || !area.is_finite() {
            return None;
        }
        if area < 0.0 {
            ring.reverse();
        }
        let ring = starting_at_extreme_vertex(ring);
        let polygon = simplified(Polygon::new(LineString::new(ring), vec![]), simplify_eps);
        Some(SegmentHull {
            plane: *plane,
            polygon,
        })
    }

    /// Area of the outline in square metres.
    pub fn area(&self) -> f64 {
        self.polygon.unsigned_area()
    }

    /// The outline's vertices in 3-D (exterior ring, without repeating the first vertex).
    pub fn vertices_3d(&self) -> Vec<Point3<f64>> {
        let frame = PlaneFrame::of(&self.plane);
        let ring = &self.polygon.exterior().0;
        let open = ring
            .len()
            .saturating_sub(usize::from(self.polygon.exterior().is_closed()));
        ring.iter().take(open).map(|&c| frame.to_3d(c)).collect()
    }

    /// This hull, given in frame `a`, expressed in frame `b` (`t_b_a` maps points of `a` to
    /// `b`).
    pub fn transformed(&self, t_b_a: &Pose) -> SegmentHull {
        let plane_b = self.plane.transformed(t_b_a);
        let frame_a = PlaneFrame::of(&self.plane);
        let frame_b = PlaneFrame::of(&plane_b);
        let polygon = self
            .polygon
            .map_coords(|c| frame_b.to_2d(&(t_b_a * frame_a.to_3d(c))));
        SegmentHull {
            plane: plane_b,
            polygon,
        }
    }

    /// Area of the intersection of this outline with `other`'s outline projected orthogonally
    /// onto this hull's plane ([RAS19] hull overlap, [ECMR17] eq. 12). Zero when the planes are
    /// perpendicular.
    pub fn intersection_area(&self, other: &SegmentHull) -> f64 {
        let cos = self.plane.normal.dot(&other.plane.normal);
        if cos.abs() < MIN_PROJECTION_COS {
            return 0.0;
        }
        let frame_self = PlaneFrame::of(&self.plane);
        let frame_other = PlaneFrame::of(&other.plane);
        let projected: Vec<Coord<f64>> = other
            .polygon
            .exterior()
            .coords()
            .map(|&c| frame_self.to_2d(&frame_other.to_3d(c)))
            .collect();
        overlap::intersection_area(&self.polygon.exterior().0, &projected)
    }
}

/// One representative (the centroid) per `voxel × voxel` cell, in cell order.
fn voxel_filter(points: &[Coord<f64>], voxel: f64) -> Vec<Coord<f64>> {
    if !(voxel > 0.0 && voxel.is_finite()) {
        return points.to_vec();
    }
    let mut cells: BTreeMap<(i64, i64), (Vector2<f64>, f64)> = BTreeMap::new();
    for c in points {
        // `as` saturates for huge values, which only merges far-away cells.
        let key = ((c.x / voxel).floor() as i64, (c.y / voxel).floor() as i64);
        let cell = cells.entry(key).or_insert((Vector2::zeros(), 0.0));
        cell.0 += Vector2::new(c.x, c.y);
        cell.1 += 1.0;
    }
    cells
        .values()
        .map(|(sum, n)| Coord {
            x: sum.x / n,
            y: sum.y / n,
        })
        .collect()
}

/// The counter-clockwise outer boundary of the largest edge-connected region of Delaunay
/// triangles with circumradius below `alpha`.
fn alpha_shape_outline(points: &[Coord<f64>], alpha: f64) -> Option<Vec<Coord<f64>>> {
    let vertices: Vec<spade::Point2<f64>> = points
        .iter()
        .map(|c| spade::Point2::new(c.x, c.y))
        .collect();
    let tri = Tri::bulk_load(vertices).ok()?;
    let alpha_2 = alpha * alpha;
    let kept: Vec<FixedFaceHandle<InnerTag>> = tri
        .inner_faces()
        .filter(|f| {
            let r2 = f.circumcircle().1;
            f.area() > 0.0 && r2.is_finite() && r2 < alpha_2
        })
        .map(|f| f.fix())
        .collect();
    let region = largest_region(&tri, &kept)?;
    let loops = boundary_loops(&tri, &region);
    loops
        .into_iter()
        .filter(|ring| ring.len() >= 3)
        .map(|ring| (signed_area(&ring), ring))
        .filter(|(area, _)| *area > 0.0)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, ring)| starting_at_extreme_vertex(ring))
}

/// The ring rotated to start at the vertex farthest from the vertex mean. That vertex is a
/// strict corner of the convex hull, so the simplification (which always keeps the first
/// vertex) does not keep a point inside a straight edge.
fn starting_at_extreme_vertex(mut ring: Vec<Coord<f64>>) -> Vec<Coord<f64>> {
    let n = ring.len().max(1) as f64;
    let mean = ring
        .iter()
        .fold(Coord { x: 0.0, y: 0.0 }, |acc, &c| acc + c / n);
    let distance_2 = |c: &Coord<f64>| (c.x - mean.x).powi(2) + (c.y - mean.y).powi(2);
    let first = ring
        .iter()
        .enumerate()
        .max_by(|a, b| distance_2(a.1).total_cmp(&distance_2(b.1)))
        .map_or(0, |(i, _)| i);
    ring.rotate_left(first);
    ring
}

/// Membership of the faces (by face index) in the traced region.
type Regions = Vec<bool>;

/// Label of a face: not kept, kept but not yet labelled, or its region's number.
#[derive(Clone, Copy, PartialEq)]
enum Label {
    Dropped,
    Unvisited,
    Region(usize),
}

/// The kept faces of the edge-connected region with the largest area.
fn largest_region(tri: &Tri, kept: &[FixedFaceHandle<InnerTag>]) -> Option<Regions> {
    let mut label = vec![Label::Dropped; tri.num_all_faces()];
    for f in kept {
        if let Some(l) = label.get_mut(f.index()) {
            *l = Label::Unvisited;
        }
    }
    let mut areas: Vec<f64> = Vec::new();
    for start in kept {
        if label.get(start.index()) != Some(&Label::Unvisited) {
            continue;
        }
        let id = Label::Region(areas.len());
        let mut area = 0.0;
        let mut stack = vec![*start];
        if let Some(l) = label.get_mut(start.index()) {
            *l = id;
        }
        while let Some(f) = stack.pop() {
            let face = tri.face(f);
            area += face.area();
            for e in face.adjacent_edges() {
                let Some(n) = e.rev().face().as_inner() else {
                    continue;
                };
                if let Some(l) = label.get_mut(n.fix().index())
                    && *l == Label::Unvisited
                {
                    *l = id;
                    stack.push(n.fix());
                }
            }
        }
        areas.push(area);
    }
    let best = areas
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(i, _)| Label::Region(i))?;
    Some(label.into_iter().map(|l| l == best).collect())
}

fn in_region(region: &Regions, e: &Edge<'_>) -> bool {
    e.face()
        .as_inner()
        .is_some_and(|f| region.get(f.fix().index()).copied().unwrap_or(false))
}

/// The boundary edge following boundary edge `e` (region on its left) at `v = e.to()`: turning
/// counter-clockwise from `v → e.from()` through the faces outside the region to the first
/// edge with the region on its left. The loop so keeps one outside sector on its right, so
/// at a vertex where the region touches itself the outer boundary and the hole boundary are
/// separate loops and each loop stays simple.
fn next_boundary<'a>(region: &Regions, e: Edge<'a>, max_steps: usize) -> Option<Edge<'a>> {
    let mut c = e.rev();
    for _ in 0..max_steps {
        // `c.prev()` ends at `v` in the face left of `c`; its reverse is the next edge out of
        // `v` counter-clockwise.
        c = c.prev().rev();
        if in_region(region, &c) {
            return Some(c);
        }
    }
    None
}

/// All boundary loops of the region (region on the left), as vertex positions.
fn boundary_loops(tri: &Tri, region: &Regions) -> Vec<Vec<Coord<f64>>> {
    let max_steps = tri.num_directed_edges();
    let mut boundary: Vec<Edge<'_>> = tri
        .directed_edges()
        .filter(|e| in_region(region, e) && !in_region(region, &e.rev()))
        .collect();
    boundary.sort_by_key(|e| e.fix().index());
    let mut used = vec![false; max_steps];
    let mut loops = Vec::new();
    for start in boundary {
        if used.get(start.fix().index()).copied().unwrap_or(true) {
            continue;
        }
        let mut ring = Vec::new();
        let mut e = start;
        for _ in 0..max_steps {
            if let Some(u) = used.get_mut(e.fix().index()) {
                *u = true;
            }
            let p = e.from().position();
            ring.push(Coord { x: p.x, y: p.y });
            match next_boundary(region, e, max_steps) {
                Some(n) if n.fix() != start.fix() => e = n,
                _ => break,
            }
        }
        loops.push(ring);
    }
    loops
}

/// Shoelace signed area of an open ring (positive when counter-clockwise).
fn signed_area(ring: &[Coord<f64>]) -> f64 {
    let n = ring.len();
    let twice: f64 = (0..n)
        .map(|i| {
            let (a, b) = (ring[i], ring[(i + 1) % n]);
            a.x * b.y - b.x * a.y
        })
        .sum();
    0.5 * twice
}

/// Ramer–Douglas–Peucker simplification, unless it degenerates the polygon or makes it
/// self-intersect (RDP does not preserve topology).
fn simplified(polygon: Polygon<f64>, eps: f64) -> Polygon<f64> {
    if !(eps > 0.0 && eps.is_finite()) {
        return polygon;
    }
    let candidate = polygon.simplify(eps);
    if candidate.exterior().0.len() >= 4 && candidate.unsigned_area() > 0.0 && candidate.is_valid()
    {
        candidate
    } else {
        polygon
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(nx: usize, ny: usize, step: f64) -> Vec<Point3<f64>> {
        (0..nx)
            .flat_map(|i| (0..ny).map(move |j| Point3::new(i as f64 * step, j as f64 * step, 2.0)))
            .collect()
    }

    #[test]
    fn square_grid_gives_square() {
        let plane = Plane::new(Vector3::z_axis(), 2.0);
        let hull = SegmentHull::from_points(&plane, &grid(21, 11, 0.05), 0.01, 0.1, 0.005)
            .expect("dense grid");
        assert!((hull.area() - 0.5).abs() < 1e-9, "area {}", hull.area());
        assert_eq!(hull.vertices_3d().len(), 4);
    }

    #[test]
    fn degenerate_inputs_give_none() {
        let plane = Plane::new(Vector3::z_axis(), 0.0);
        let line: Vec<Point3<f64>> = (0..50).map(|i| Point3::new(i as f64, 0.0, 0.0)).collect();
        assert!(SegmentHull::from_points(&plane, &line, 0.01, 10.0, 0.0).is_none());
        let two = [Point3::origin(), Point3::new(1.0, 0.0, 0.0)];
        assert!(SegmentHull::from_points(&plane, &two, 0.01, 10.0, 0.0).is_none());
        assert!(SegmentHull::from_points(&plane, &[], 0.01, 10.0, 0.0).is_none());
        let nan = [Point3::new(f64::NAN, 0.0, 0.0); 5];
        assert!(SegmentHull::from_points(&plane, &nan, 0.01, 10.0, 0.0).is_none());
        assert!(SegmentHull::from_points(&plane, &grid(5, 5, 1.0), 0.01, 0.1, 0.0).is_none());
    }

    #[test]
    fn outline_of_a_square_in_either_orientation() {
        let plane = Plane::new(Vector3::z_axis(), 2.0);
        // 1 m square sampled every 1 cm, clockwise, with a small bump that RDP removes
        let mut clockwise: Vec<Point3<f64>> = Vec::new();
        for k in 0..100 {
            clockwise.push(Point3::new(0.0, k as f64 * 0.01, 2.0));
        }
        for k in 0..100 {
            let bump = if k == 50 { 0.002 } else { 0.0 };
            clockwise.push(Point3::new(k as f64 * 0.01, 1.0 + bump, 2.0));
        }
        for k in 0..100 {
            clockwise.push(Point3::new(1.0, 1.0 - k as f64 * 0.01, 2.0));
        }
        for k in 0..100 {
            clockwise.push(Point3::new(1.0 - k as f64 * 0.01, 0.0, 2.0));
        }
        let hull = SegmentHull::from_outline(&plane, &clockwise, 0.05).expect("square");
        assert!((hull.area() - 1.0).abs() < 1e-6, "area {}", hull.area());
        assert_eq!(hull.vertices_3d().len(), 4);
        clockwise.reverse();
        let again = SegmentHull::from_outline(&plane, &clockwise, 0.05).expect("square");
        assert!((again.area() - 1.0).abs() < 1e-6);
        let line: Vec<Point3<f64>> = (0..10).map(|k| Point3::new(k as f64, 0.0, 2.0)).collect();
        assert!(SegmentHull::from_outline(&plane, &line, 0.05).is_none());
        assert!(SegmentHull::from_outline(&plane, &line[..2], 0.05).is_none());
    }
}
