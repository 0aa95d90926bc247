//! Infinite planes `n·q − d = 0` with a unit normal, and their rigid transformation.
//!
//! Convention (SPEC.md §0): the thesis writes a plane as `π = (n, −d)`; for a point `q` on it
//! `n·q = d`. Planes are one-sided: `n` points toward the camera that observed them, so a
//! camera at `c` has `n·c − d > 0`. Planes transform with the inverse transpose of the point
//! transform ([JAM16] eq. 30–31, [ECMR17] eq. 11): for `q_b = R q_a + t`,
//! `n_b = R n_a` and `d_b = d_a + n_b·t`.

use nalgebra::{Point3, Unit, Vector3, Vector4};
use serde::{Deserialize, Serialize};

use super::se3::Pose;

/// An infinite, one-sided plane: `normal · q − d = 0`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Plane {
    /// Unit normal `n`.
    pub normal: Unit<Vector3<f64>>,
    /// Signed distance `d`: `n·q = d` on the plane.
    pub d: f64,
}

impl Plane {
    /// Plane from a unit normal and distance.
    pub fn new(normal: Unit<Vector3<f64>>, d: f64) -> Self {
        Self { normal, d }
    }

    /// Plane through `point` with the given normal.
    pub fn from_normal_and_point(normal: Unit<Vector3<f64>>, point: &Point3<f64>) -> Self {
        Self {
            normal,
            d: normal.dot(&point.coords),
        }
    }

    /// Plane from homogeneous coefficients `(a, b, c, e)` of `a x + b y + c z + e = 0`,
    /// i.e. the thesis' `π = (n, −d)` up to scale. `None` if the normal part is (near) zero.
    pub fn from_homogeneous(pi: &Vector4<f64>) -> Option<Self> {
        let n = Vector3::new(pi.x, pi.y, pi.z);
        let norm = n.norm();
        if norm.is_nan() || norm <= 1e-12 || !pi.w.is_finite() {
            return None;
        }
        Some(Self {
            normal: Unit::new_unchecked(n / norm),
            d: -pi.w / norm,
        })
    }

    /// Homogeneous coefficients `π = (n, −d)`.
    pub fn homogeneous(&self) -> Vector4<f64> {
        Vector4::new(self.normal.x, self.normal.y, self.normal.z, -self.d)
    }

    /// Signed distance of a point: positive on the side the normal points to.
    pub fn signed_distance(&self, q: &Point3<f64>) -> f64 {
        self.normal.dot(&q.coords) - self.d
    }

    /// Orthogonal projection of a point onto the plane.
    pub fn project(&self, q: &Point3<f64>) -> Point3<f64> {
        q - self.normal.into_inner() * self.signed_distance(q)
    }

    /// The same plane with the opposite orientation.
    pub fn flipped(&self) -> Self {
        Self {
            normal: -self.normal,
            d: -self.d,
        }
    }

    /// The same plane oriented so that `viewpoint` is on its positive side.
    pub fn facing(&self, viewpoint: &Point3<f64>) -> Self {
        if self.signed_distance(viewpoint) < 0.0 {
            self.flipped()
        } else {
            *self
        }
    }

    /// This plane, given in frame `a`, expressed in frame `b`, where `t_b_a` maps points of
    /// frame `a` to frame `b`.
    pub fn transformed(&self, t_b_a: &Pose) -> Self {
        let normal = t_b_a.rotation * self.normal;
        Self {
            normal,
            d: self.d + normal.dot(&t_b_a.translation.vector),
        }
    }

    /// Angle between the normals in radians, in `[0, π]` (orientation matters).
    pub fn angle_to(&self, other: &Plane) -> f64 {
        self.normal.dot(&other.normal).clamp(-1.0, 1.0).acos()
    }

    /// An orthonormal basis `(u, v)` of the plane's directions with `u × v = n`.
    pub fn basis(&self) -> (Vector3<f64>, Vector3<f64>) {
        perpendicular_basis(&self.normal)
    }

    /// The point of the plane closest to the origin, `d·n`.
    pub fn origin_point(&self) -> Point3<f64> {
        Point3::from(self.normal.into_inner() * self.d)
    }
}

/// An orthonormal basis `(u, v)` of the directions perpendicular to unit `n`, with
/// `u × v = n`.
pub fn perpendicular_basis(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let u = n.cross(&helper).normalize();
    let v = n.cross(&u);
    (u, v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Vector3};

    #[test]
    fn transform_matches_points() {
        let plane = Plane::new(Unit::new_normalize(Vector3::new(0.2, -0.3, 1.0)), 1.5);
        let t = Isometry3::new(Vector3::new(0.3, 1.0, -2.0), Vector3::new(0.1, 0.7, -0.4));
        let (u, v) = plane.basis();
        let moved = plane.transformed(&t);
        for (a, b) in [(0.0, 0.0), (1.0, 2.0), (-3.0, 0.5)] {
            let q = plane.origin_point() + u * a + v * b;
            assert!(moved.signed_distance(&(t * q)).abs() < 1e-12);
        }
    }

    #[test]
    fn facing_puts_viewpoint_on_positive_side() {
        let plane = Plane::new(Vector3::z_axis(), 2.0);
        let facing = plane.facing(&Point3::origin());
        assert!(facing.signed_distance(&Point3::origin()) > 0.0);
        assert_eq!(facing.d, -2.0);
    }
}
