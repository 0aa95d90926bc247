//! Analytic primitives and their ray intersections: rectangles (boxes are six of them),
//! vertical-axis cylinders and spheres.
//!
//! Shapes are stored in the world frame. For each rendered view they are transformed once
//! into the camera frame ([`Shape::in_camera`]); rays are then `r = (x, y, 1)` through a
//! pixel, so the ray parameter of a hit *is* the depth along the optical axis. Rectangles are
//! one-sided: they are visible only from the side their normal `u × v` points to, which is
//! also what culls the back faces of boxes and the outside of rooms.

use nalgebra::{Point3, Unit, Vector3};
use planeloc::{Plane, Pose};

/// A geometric primitive in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A one-sided rectangle.
    Rect(Rect),
    /// A closed cylinder (side and top cap).
    Cylinder(Cylinder),
    /// A sphere.
    Sphere(Sphere),
}

/// A rectangle `origin + a·u + b·v`, `a ∈ [0, size_u]`, `b ∈ [0, size_v]`, visible from the
/// side of `u × v`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// One corner.
    pub origin: Point3<f64>,
    /// Unit direction of the first side.
    pub axis_u: Vector3<f64>,
    /// Unit direction of the second side, orthogonal to `axis_u`.
    pub axis_v: Vector3<f64>,
    /// Length of the first side in metres.
    pub size_u: f64,
    /// Length of the second side in metres.
    pub size_v: f64,
}

impl Rect {
    /// A rectangle from a corner and two orthogonal side vectors (their lengths are the side
    /// lengths). `None` if a side is degenerate or the sides are not orthogonal.
    pub fn from_sides(
        origin: Point3<f64>,
        side_u: Vector3<f64>,
        side_v: Vector3<f64>,
    ) -> Option<Self> {
        let (size_u, size_v) = (side_u.norm(), side_v.norm());
        if size_u < 1e-9 || size_v < 1e-9 {
            return None;
        }
        let (axis_u, axis_v) = (side_u / size_u, side_v / size_v);
        if axis_u.dot(&axis_v).abs() > 1e-9 {
            return None;
        }
        Some(Self {
            origin,
            axis_u,
            axis_v,
            size_u,
            size_v,
        })
    }

    /// Unit normal of the visible side, `u × v`.
    pub fn normal(&self) -> Vector3<f64> {
        self.axis_u.cross(&self.axis_v)
    }

    /// The supporting plane, oriented towards the visible side.
    pub fn plane(&self) -> Plane {
        Plane::from_normal_and_point(Unit::new_normalize(self.normal()), &self.origin)
    }

    /// Corners in order `origin, +u, +u+v, +v`.
    pub fn corners(&self) -> [Point3<f64>; 4] {
        let su = self.axis_u * self.size_u;
        let sv = self.axis_v * self.size_v;
        [
            self.origin,
            self.origin + su,
            self.origin + su + sv,
            self.origin + sv,
        ]
    }

    /// Metric surface coordinates `(a, b)` of a point (assumed on the plane).
    pub fn coordinates(&self, p: &Point3<f64>) -> (f64, f64) {
        let q = p - self.origin;
        (q.dot(&self.axis_u), q.dot(&self.axis_v))
    }

    fn transformed(&self, t_b_a: &Pose) -> Self {
        Self {
            origin: t_b_a * self.origin,
            axis_u: t_b_a.rotation * self.axis_u,
            axis_v: t_b_a.rotation * self.axis_v,
            ..*self
        }
    }
}

/// A cylinder with a top cap: base centre `base`, unit `axis`, `radius`, `height`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cylinder {
    /// Centre of the bottom disc.
    pub base: Point3<f64>,
    /// Unit axis from bottom to top.
    pub axis: Vector3<f64>,
    /// A unit vector orthogonal to `axis`: angle zero of the texture coordinates.
    pub reference: Vector3<f64>,
    /// Radius in metres.
    pub radius: f64,
    /// Height in metres.
    pub height: f64,
}

impl Cylinder {
    /// A cylinder standing upright (axis = world +z) on `base`.
    pub fn upright(base: Point3<f64>, radius: f64, height: f64) -> Self {
        Self {
            base,
            axis: Vector3::z(),
            reference: Vector3::x(),
            radius,
            height,
        }
    }

    fn transformed(&self, t_b_a: &Pose) -> Self {
        Self {
            base: t_b_a * self.base,
            axis: t_b_a.rotation * self.axis,
            reference: t_b_a.rotation * self.reference,
            ..*self
        }
    }
}

/// A sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    /// Centre.
    pub centre: Point3<f64>,
    /// Radius in metres.
    pub radius: f64,
}

/// What the shading pass needs about a hit: unit normal (camera frame) and texture
/// coordinates in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// Unit outward normal in the frame the shape is expressed in.
    pub normal: Vector3<f64>,
    /// Metric texture coordinates.
    pub coordinates: (f64, f64),
}

impl Shape {
    /// The same shape expressed in frame `b`, for `t_b_a` mapping frame `a` to `b`.
    pub fn in_camera(&self, t_cam_world: &Pose) -> Self {
        match self {
            Shape::Rect(r) => Shape::Rect(r.transformed(t_cam_world)),
            Shape::Cylinder(c) => Shape::Cylinder(c.transformed(t_cam_world)),
            Shape::Sphere(s) => Shape::Sphere(Sphere {
                centre: t_cam_world * s.centre,
                radius: s.radius,
            }),
        }
    }

    /// Points whose convex hull contains the shape, with the hull edges as index pairs
    /// (the rectangle itself, or the cylinder's / sphere's bounding box).
    pub fn hull(&self) -> (Vec<Point3<f64>>, &'static [(usize, usize)]) {
        const QUAD: &[(usize, usize)] = &[(0, 1), (1, 2), (2, 3), (3, 0)];
        const BOX: &[(usize, usize)] = &[
            (0, 1),
            (1, 3),
            (3, 2),
            (2, 0),
            (4, 5),
            (5, 7),
            (7, 6),
            (6, 4),
            (0, 4),
            (1, 5),
            (2, 6),
            (3, 7),
        ];
        match self {
            Shape::Rect(r) => (r.corners().to_vec(), QUAD),
            Shape::Cylinder(c) => {
                let top = c.base + c.axis * c.height;
                let r = Vector3::repeat(c.radius);
                (
                    box_corners(&(c.base.inf(&top) - r), &(c.base.sup(&top) + r)),
                    BOX,
                )
            }
            Shape::Sphere(s) => {
                let r = Vector3::repeat(s.radius);
                (box_corners(&(s.centre - r), &(s.centre + r)), BOX)
            }
        }
    }

    /// Whether the viewpoint at the frame's origin can see any of the shape (back-face test
    /// for rectangles; curved shapes are always potentially visible).
    pub fn faces_origin(&self) -> bool {
        match self {
            Shape::Rect(r) => r.normal().dot(&r.origin.coords) < 0.0,
            Shape::Cylinder(_) | Shape::Sphere(_) => true,
        }
    }

    /// Depth of the first hit of the ray `(x, y, 1)` from the origin, if any.
    pub fn depth(&self, x: f64, y: f64) -> Option<f64> {
        self.caster().depth(x, y)
    }

    /// The shape with per-view constants precomputed for casting many rays.
    pub fn caster(&self) -> Caster {
        match self {
            Shape::Rect(r) => {
                let normal = r.normal();
                Caster::Rect(RectCaster {
                    normal,
                    d: normal.dot(&r.origin.coords),
                    axis_u: r.axis_u,
                    offset_u: r.axis_u.dot(&r.origin.coords),
                    axis_v: r.axis_v,
                    offset_v: r.axis_v.dot(&r.origin.coords),
                    size_u: r.size_u,
                    size_v: r.size_v,
                })
            }
            Shape::Cylinder(c) => Caster::Cylinder(*c),
            Shape::Sphere(s) => Caster::Sphere(SphereCaster {
                centre: s.centre.coords,
                c: s.centre.coords.norm_squared() - s.radius * s.radius,
            }),
        }
    }

    /// Normal and texture coordinates at a point `p` on the shape.
    pub fn surface_point(&self, p: &Point3<f64>) -> SurfacePoint {
        match self {
            Shape::Rect(r) => SurfacePoint {
                normal: r.normal(),
                coordinates: r.coordinates(p),
            },
            Shape::Cylinder(c) => cylinder_surface(c, p),
            Shape::Sphere(s) => {
                let q = p - s.centre;
                let normal = q / s.radius;
                let lon = normal.y.atan2(normal.x);
                let lat = normal.z.clamp(-1.0, 1.0).asin();
                SurfacePoint {
                    normal,
                    coordinates: (lon * s.radius, lat * s.radius),
                }
            }
        }
    }
}

fn box_corners(lo: &Point3<f64>, hi: &Point3<f64>) -> Vec<Point3<f64>> {
    (0..8)
        .map(|i| {
            Point3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            )
        })
        .collect()
}

/// A shape prepared for casting rays `(x, y, 1)` from the origin of its frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Caster {
    /// A rectangle.
    Rect(RectCaster),
    /// A cylinder.
    Cylinder(Cylinder),
    /// A sphere.
    Sphere(SphereCaster),
}

impl Caster {
    /// Depth of the first hit of the ray `(x, y, 1)`, if any.
    #[inline]
    pub fn depth(&self, x: f64, y: f64) -> Option<f64> {
        match self {
            Caster::Rect(r) => r.depth(x, y),
            Caster::Cylinder(c) => cylinder_depth(c, &Vector3::new(x, y, 1.0)),
            Caster::Sphere(s) => s.depth(x, y),
        }
    }
}

/// A rectangle with its plane and side offsets precomputed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RectCaster {
    normal: Vector3<f64>,
    d: f64,
    axis_u: Vector3<f64>,
    offset_u: f64,
    axis_v: Vector3<f64>,
    offset_v: f64,
    size_u: f64,
    size_v: f64,
}

impl RectCaster {
    /// Depth of the hit of the ray `(x, y, 1)`, if it hits the front side.
    #[inline(always)]
    pub fn depth(&self, x: f64, y: f64) -> Option<f64> {
        let dot = |a: &Vector3<f64>| a.x * x + a.y * y + a.z;
        let denom = dot(&self.normal);
        if denom >= -1e-12 {
            return None;
        }
        let z = self.d / denom;
        let a = dot(&self.axis_u) * z - self.offset_u;
        let b = dot(&self.axis_v) * z - self.offset_v;
        (z > 0.0 && a >= 0.0 && a <= self.size_u && b >= 0.0 && b <= self.size_v).then_some(z)
    }
}

/// A sphere with its constant term precomputed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereCaster {
    centre: Vector3<f64>,
    c: f64,
}

impl SphereCaster {
    /// Depth of the first hit of the ray `(x, y, 1)`, if any.
    #[inline(always)]
    pub fn depth(&self, x: f64, y: f64) -> Option<f64> {
        let a = x * x + y * y + 1.0;
        let half_b = -(self.centre.x * x + self.centre.y * y + self.centre.z);
        let disc = half_b * half_b - a * self.c;
        if disc < 0.0 {
            return None;
        }
        let t = (-half_b - disc.sqrt()) / a;
        (t > 0.0).then_some(t)
    }
}

#[inline]
fn cylinder_depth(c: &Cylinder, ray: &Vector3<f64>) -> Option<f64> {
    let w = -c.base.coords;
    let (ra, wa) = (ray.dot(&c.axis), w.dot(&c.axis));
    let rp = ray - c.axis * ra;
    let wp = w - c.axis * wa;
    let a = rp.norm_squared();
    let side = if a > 1e-18 {
        let b = 2.0 * wp.dot(&rp);
        let disc = b * b - 4.0 * a * (wp.norm_squared() - c.radius * c.radius);
        let t = (-b - disc.max(0.0).sqrt()) / (2.0 * a);
        let h = wa + t * ra;
        (disc >= 0.0 && t > 0.0 && (0.0..=c.height).contains(&h)).then_some(t)
    } else {
        None
    };
    // Top cap, seen from above only.
    let cap = if ra < -1e-12 {
        let t = (c.height - wa) / ra;
        let radial = wp + rp * t;
        (t > 0.0 && radial.norm_squared() <= c.radius * c.radius).then_some(t)
    } else {
        None
    };
    match (side, cap) {
        (Some(s), Some(t)) => Some(s.min(t)),
        (s, t) => s.or(t),
    }
}

fn cylinder_surface(c: &Cylinder, p: &Point3<f64>) -> SurfacePoint {
    let q = p - c.base;
    let h = q.dot(&c.axis);
    let radial = q - c.axis * h;
    let second = c.axis.cross(&c.reference);
    let angle = radial.dot(&second).atan2(radial.dot(&c.reference));
    if h >= c.height - 1e-9 && radial.norm() < c.radius * (1.0 - 1e-6) {
        return SurfacePoint {
            normal: c.axis,
            coordinates: (radial.dot(&c.reference), radial.dot(&second)),
        };
    }
    let n = radial.norm();
    SurfacePoint {
        normal: if n > 0.0 { radial / n } else { c.reference },
        coordinates: (angle * c.radius, h),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rect_hit_and_back_face() {
        // Facing the camera at z = 2 (normal -z).
        let r = Rect::from_sides(
            Point3::new(-1.0, -1.0, 2.0),
            Vector3::new(0.0, 2.0, 0.0),
            Vector3::new(2.0, 0.0, 0.0),
        )
        .expect("valid rect");
        assert!((r.normal() + Vector3::z()).norm() < 1e-12);
        let s = Shape::Rect(r);
        assert!(s.faces_origin());
        assert_eq!(s.depth(0.1, 0.2), Some(2.0));
        assert_eq!(s.depth(0.6, 0.0), None);
        let flipped = Rect::from_sides(r.origin, r.axis_v * 2.0, r.axis_u * 2.0).expect("valid");
        assert_eq!(Shape::Rect(flipped).depth(0.1, 0.2), None);
    }

    #[test]
    fn sphere_and_cylinder_hits() {
        let s = Shape::Sphere(Sphere {
            centre: Point3::new(0.0, 0.0, 3.0),
            radius: 0.5,
        });
        assert!((s.depth(0.0, 0.0).expect("hit") - 2.5).abs() < 1e-12);
        assert_eq!(s.depth(0.5, 0.0), None);
        // Cylinder axis along camera -y (up in the image), base below the optical axis.
        let c = Shape::Cylinder(Cylinder {
            base: Point3::new(0.0, 1.0, 4.0),
            axis: -Vector3::y(),
            reference: Vector3::x(),
            radius: 0.5,
            height: 1.5,
        });
        assert!((c.depth(0.0, 0.0).expect("side") - 3.5).abs() < 1e-12);
        // Above the cap (y < -0.5 at depth ~4) the ray misses.
        assert_eq!(c.depth(0.0, -0.3), None);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(128))]

        /// The ray through the projection of a point on a shape, cast against that shape
        /// in any camera pose, comes back with the point's depth.
        #[test]
        fn casting_through_a_projected_surface_point_returns_its_depth(
            tx in -1.0..1.0f64, ty in -1.0..1.0f64, yaw in -0.4..0.4f64, pitch in -0.3..0.3f64,
            a in 0.05..0.95f64, b in 0.05..0.95f64, lon in -1.0..1.0f64, lat in -0.8..0.8f64,
        ) {
            let t_cam_world = Pose::from_parts(
                nalgebra::Translation3::new(tx, ty, 0.0),
                nalgebra::UnitQuaternion::from_euler_angles(pitch, yaw, 0.1),
            );
            // Facing the camera (normal -z): sides (y, x).
            let rect = Rect::from_sides(
                Point3::new(-1.5, -1.5, 4.0),
                Vector3::new(0.0, 3.0, 0.0),
                Vector3::new(3.0, 0.0, 0.0),
            ).expect("valid");
            let sphere = Sphere { centre: Point3::new(0.2, -0.1, 3.0), radius: 0.6 };
            let on_rect = rect.origin + rect.axis_u * (a * rect.size_u) + rect.axis_v * (b * rect.size_v);
            // A point on the sphere's camera-facing cap.
            let dir = Vector3::new(lat.sin() * lon.cos() * 0.7, lat.sin() * lon.sin() * 0.7, -1.0).normalize();
            let on_sphere = sphere.centre + dir * sphere.radius;
            for (shape, point) in [(Shape::Rect(rect), on_rect), (Shape::Sphere(sphere), on_sphere)] {
                let in_cam = shape.in_camera(&t_cam_world);
                let p = t_cam_world * point;
                let hit = in_cam.depth(p.x / p.z, p.y / p.z);
                if let Shape::Sphere(_) = shape {
                    // Points on the far side of the silhouette are occluded by the near side.
                    let visible = (p - in_cam_centre(&in_cam)).dot(&p.coords) < 0.0;
                    if !visible { continue; }
                }
                proptest::prop_assert!(hit.is_some_and(|z| (z - p.z).abs() < 1e-9), "{:?} vs {}", hit, p.z);
            }
        }
    }

    fn in_cam_centre(shape: &Shape) -> Point3<f64> {
        match shape {
            Shape::Sphere(s) => s.centre,
            Shape::Rect(r) => r.origin,
            Shape::Cylinder(c) => c.base,
        }
    }
}
