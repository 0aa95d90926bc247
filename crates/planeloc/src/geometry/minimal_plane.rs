//! The minimal "unit quaternion" plane representation and its exp/log maps ([JAM16] §5,
//! [ECMR17] §IV-D).
//!
//! A plane `π = (n, −d)` is scaled to unit length, `p = (n_x, n_y, n_z, −d)/√(1+d²)`
//! ([ECMR17] eq. 9, [JAM16] eq. 43), and treated as a unit quaternion with imaginary part
//! `p_v = n/√(1+d²)` and real part `p_w = −d/√(1+d²)`. The maps are those of unit
//! quaternions ([JAM16] eq. 32 and 34):
//!
//! - `log(p) = 2 acos(p_w) · p_v/‖p_v‖`,
//! - `exp(ω) = (sin(‖ω‖/2) ω/‖ω‖, cos(‖ω‖/2))`,
//! - difference `log(p_a⁻¹ ⊗ p_b)` ([ECMR17] eq. 10, [JAM16] eq. 29),
//! - transform `p_b ∝ T_{b,a}^{-T} p_a`, renormalised ([ECMR17] eq. 11, [JAM16] eq. 30–31).
//!
//! Deliberate differences:
//! - [JAM16] eq. 34 prints the imaginary part as `½ sin(½‖ω‖) ω`; that is not a unit
//!   quaternion and does not invert eq. 32. We use the standard `sin(‖ω‖/2) ω/‖ω‖`.
//! - [JAM16] restricts `p_4 ≥ 0` so that three numbers suffice; our planes are one-sided
//!   (SPEC.md §0), so `p` and `−p` are different planes and no sign is folded. Accordingly
//!   the logarithm keeps the full angle range `‖log p‖ ∈ [0, 2π]` instead of the shortest
//!   rotation, and the difference between a plane and its flipped self is `2π` in norm.
//! - The angle is computed as `2 atan2(‖p_v‖, p_w)`, equal to `2 acos(p_w)` for unit `p`
//!   but accurate near `p_w = ±1`; below a small `‖p_v‖` the ratio `θ/‖p_v‖` uses its series.
//!   When `p_v` is exactly zero and `p_w < 0` the axis is undefined; a fixed axis
//!   `(1, 1, 1)/√3` is used.

use nalgebra::{Quaternion, Vector3, Vector4};

use super::{Plane, Pose};

/// Below this `‖p_v‖` (or `‖ω‖`) the ratio coefficients use their Taylor series.
const SMALL: f64 = 1e-8;

/// A plane as a unit 4-vector `p = (n, −d)/√(1+d²)`, used as a unit quaternion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MinimalPlane {
    /// Unit coefficients `(p_x, p_y, p_z, p_w)`: imaginary part first, real part last.
    p: Vector4<f64>,
}

impl MinimalPlane {
    /// The representation of `plane` ([ECMR17] eq. 9).
    pub fn from_plane(plane: &Plane) -> Self {
        Self::normalised(&plane.homogeneous())
    }

    /// Normalises homogeneous plane coefficients to unit length. `π` must be non-zero; for a
    /// plane with unit normal the norm is `√(1+d²) ≥ 1`.
    fn normalised(pi: &Vector4<f64>) -> Self {
        Self { p: pi / pi.norm() }
    }

    /// The unit coefficients `(n_x, n_y, n_z, −d)/√(1+d²)`.
    pub fn vector(&self) -> Vector4<f64> {
        self.p
    }

    /// The plane this represents; `None` for the "plane at infinity" `p_v = 0`.
    pub fn to_plane(&self) -> Option<Plane> {
        Plane::from_homogeneous(&self.p)
    }

    fn quaternion(&self) -> Quaternion<f64> {
        Quaternion::from_vector(self.p)
    }

    fn from_quaternion(q: Quaternion<f64>) -> Self {
        Self::normalised(&q.coords)
    }

    /// Exponential map ([JAM16] eq. 34, corrected): `(sin(‖ω‖/2) ω/‖ω‖, cos(‖ω‖/2))`.
    pub fn exp(omega: &Vector3<f64>) -> Self {
        let theta = omega.norm();
        let half = 0.5 * theta;
        // sin(θ/2)/θ with its series near zero.
        let k = if theta < SMALL {
            0.5 - theta * theta / 48.0
        } else {
            half.sin() / theta
        };
        let v = omega * k;
        Self::normalised(&Vector4::new(v.x, v.y, v.z, half.cos()))
    }

    /// Logarithm map ([JAM16] eq. 32): `2 acos(p_w) p_v/‖p_v‖`, with norm in `[0, 2π]`.
    pub fn log(&self) -> Vector3<f64> {
        let v = self.p.xyz();
        let w = self.p.w;
        let s = v.norm();
        let theta = 2.0 * s.atan2(w);
        if s >= SMALL {
            return v * (theta / s);
        }
        if w > 0.0 {
            // θ/s = 2 atan(s/w)/s ≈ (2/w)(1 − s²/(3w²)).
            return v * (2.0 / w * (1.0 - s * s / (3.0 * w * w)));
        }
        if s > 0.0 {
            return v * (theta / s);
        }
        Vector3::new(1.0, 1.0, 1.0).normalize() * theta
    }

    /// Quaternion product `self ⊗ other`.
    pub fn compose(&self, other: &MinimalPlane) -> Self {
        Self::from_quaternion(self.quaternion() * other.quaternion())
    }

    /// Inverse (conjugate) of the unit quaternion.
    pub fn inverse(&self) -> Self {
        Self {
            p: Vector4::new(-self.p.x, -self.p.y, -self.p.z, self.p.w),
        }
    }

    /// The log-map difference `log(self⁻¹ ⊗ other)` ([ECMR17] eq. 10); its norm is the
    /// plane-equation test `‖f_(i,j)‖ < τ_f`.
    pub fn difference(&self, other: &MinimalPlane) -> Vector3<f64> {
        self.inverse().compose(other).log()
    }

    /// The update `exp(δ) ⊗ self` of an optimiser step ([JAM16] eq. 33).
    pub fn perturbed(&self, delta: &Vector3<f64>) -> Self {
        Self::exp(delta).compose(self)
    }

    /// This plane, given in frame `a`, expressed in frame `b`, where `t_b_a` maps points of
    /// frame `a` to frame `b`: `p_b ∝ T_{b,a}^{-T} p_a` = `T_{a,b}ᵀ p_a`, renormalised
    /// ([ECMR17] eq. 11).
    pub fn transformed(&self, t_b_a: &Pose) -> Self {
        let t_a_b = t_b_a.inverse().to_homogeneous();
        Self::normalised(&(t_a_b.transpose() * self.p))
    }
}

impl From<&Plane> for MinimalPlane {
    fn from(plane: &Plane) -> Self {
        Self::from_plane(plane)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Unit;
    use std::f64::consts::PI;

    #[test]
    fn representation_matches_eq_9() {
        let plane = Plane::new(Unit::new_normalize(Vector3::new(1.0, 2.0, 2.0)), 3.0);
        let p = MinimalPlane::from_plane(&plane).vector();
        let s = 1.0 / 10f64.sqrt();
        let expected = Vector4::new(s / 3.0, 2.0 * s / 3.0, 2.0 * s / 3.0, -3.0 * s);
        assert!((p - expected).norm() < 1e-14);
    }

    #[test]
    fn flipped_plane_differs_by_full_turn() {
        let plane = Plane::new(Vector3::z_axis(), 0.7);
        let a = MinimalPlane::from_plane(&plane);
        let b = MinimalPlane::from_plane(&plane.flipped());
        assert!((a.difference(&b).norm() - 2.0 * PI).abs() < 1e-9);
    }

    #[test]
    fn to_plane_round_trips() {
        let plane = Plane::new(Unit::new_normalize(Vector3::new(-0.3, 0.1, 0.9)), -2.5);
        let back = MinimalPlane::from_plane(&plane)
            .to_plane()
            .expect("finite plane");
        assert!((back.normal.into_inner() - plane.normal.into_inner()).norm() < 1e-14);
        assert!((back.d - plane.d).abs() < 1e-13);
    }
}
