//! SE(3) and SO(3) exponential and logarithm maps in closed form, and the pose distance.
//!
//! Tangent vectors are ordered `ξ = (υ, ω)`: translation part first, rotation part second,
//! as in [ECMR17] eq. 14 and SPEC.md §0. `exp(ξ) = [exp(ω^) | V(ω) υ]` with the usual
//! left Jacobian `V`. The pose distance between `T_a` and `T_b` is `‖log(T_a⁻¹ T_b)‖`
//! ([ECMR17] eq. 14; [RAS19] eq. 20 uses its square).
//!
//! Numerical care: the rotation angle is computed with `atan2` from the quaternion, so it is
//! accurate both near 0 and near π; every coefficient that is a ratio of vanishing quantities
//! switches to its Taylor series below a small angle.

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3, Vector6};

/// A rigid transform. When it is a camera pose it maps camera coordinates to world
/// coordinates (`t_world_cam`); the variable name says which frames it relates.
pub type Pose = Isometry3<f64>;

/// Angles below this use Taylor expansions of the Jacobian coefficients. The expansions are
/// carried to θ⁴, so their truncation error at this angle (≈ θ⁶/5040) is below 1e-16, while
/// the closed forms, which cancel catastrophically for small θ, are only used above it.
const SMALL_ANGLE: f64 = 1e-2;

/// Skew-symmetric (hat) matrix of `w`, so that `hat(w) * x = w × x`.
pub fn hat(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// SO(3) exponential: rotation by angle `‖ω‖` about `ω/‖ω‖`.
pub fn so3_exp(omega: &Vector3<f64>) -> UnitQuaternion<f64> {
    let theta = omega.norm();
    let half = 0.5 * theta;
    // sin(θ/2)/θ, with its series near zero.
    let k = if theta < SMALL_ANGLE {
        let t2 = theta * theta;
        0.5 - t2 / 48.0 + t2 * t2 / 3840.0
    } else {
        half.sin() / theta
    };
    UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(
        half.cos(),
        k * omega.x,
        k * omega.y,
        k * omega.z,
    ))
}

/// SO(3) logarithm: the rotation vector `ω` with `‖ω‖ ∈ [0, π]`.
pub fn so3_log(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    // q and −q are the same rotation; pick the one with w ≥ 0 so that θ ≤ π.
    let (w, v) = if q.w < 0.0 {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let s = v.norm();
    let theta = 2.0 * s.atan2(w);
    // θ / sin(θ/2) = θ / s has no cancellation (atan2 is accurate for small s); only s → 0
    // needs its limit, taken with the series 2/w·(1 − s²/(3w²)).
    let k = if s < 1e-8 {
        2.0 / w * (1.0 - s * s / (3.0 * w * w))
    } else {
        theta / s
    };
    v * k
}

/// Coefficients `(a, b)` of `V(ω) = I + a·W + b·W²`, `W = hat(ω)`.
fn left_jacobian_coefficients(theta: f64) -> (f64, f64) {
    if theta < SMALL_ANGLE {
        let t2 = theta * theta;
        (
            0.5 - t2 / 24.0 + t2 * t2 / 720.0,
            1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0,
        )
    } else {
        let t2 = theta * theta;
        (
            (1.0 - theta.cos()) / t2,
            (theta - theta.sin()) / (t2 * theta),
        )
    }
}

/// Coefficient `c` of `V(ω)⁻¹ = I − ½W + c·W²`.
fn inverse_left_jacobian_coefficient(theta: f64) -> f64 {
    if theta < SMALL_ANGLE {
        let t2 = theta * theta;
        1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    } else {
        // (1 − θ sinθ / (2(1 − cosθ))) / θ², written with the half angle for accuracy:
        // θ sinθ / (2(1 − cosθ)) = (θ/2) cot(θ/2).
        let half = 0.5 * theta;
        (1.0 - half * half.cos() / half.sin()) / (theta * theta)
    }
}

/// SE(3) exponential of `ξ = (υ, ω)`.
pub fn se3_exp(xi: &Vector6<f64>) -> Pose {
    let upsilon = xi.fixed_rows::<3>(0).into_owned();
    let omega = xi.fixed_rows::<3>(3).into_owned();
    let theta = omega.norm();
    let w = hat(&omega);
    let (a, b) = left_jacobian_coefficients(theta);
    let v = Matrix3::identity() + w * a + w * w * b;
    Isometry3::from_parts(Translation3::from(v * upsilon), so3_exp(&omega))
}

/// SE(3) logarithm `ξ = (υ, ω)` of a pose, with `‖ω‖ ∈ [0, π]`.
pub fn se3_log(pose: &Pose) -> Vector6<f64> {
    let omega = so3_log(&pose.rotation);
    let theta = omega.norm();
    let w = hat(&omega);
    let c = inverse_left_jacobian_coefficient(theta);
    let v_inv = Matrix3::identity() - w * 0.5 + w * w * c;
    let upsilon = v_inv * pose.translation.vector;
    let mut xi = Vector6::zeros();
    xi.fixed_rows_mut::<3>(0).copy_from(&upsilon);
    xi.fixed_rows_mut::<3>(3).copy_from(&omega);
    xi
}

/// The difference between two poses, `log(T_a⁻¹ T_b)`, with its parts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseDifference {
    /// `log(T_a⁻¹ T_b) = (υ, ω)`.
    pub log: Vector6<f64>,
    /// Euclidean length of the translation of `T_a⁻¹ T_b`, in metres.
    pub translation_m: f64,
}

impl PoseDifference {
    /// Difference between `a` and `b`, expressed in the frame of `a`.
    pub fn between(a: &Pose, b: &Pose) -> Self {
        let delta = a.inverse() * b;
        Self {
            log: se3_log(&delta),
            translation_m: delta.translation.vector.norm(),
        }
    }

    /// [`Self::between`] without the translation along `free_axis_a` (a unit vector in the
    /// frame of `a`): how far apart `a` and `b` are in the directions a partial pose fixes
    /// ([`crate::localize::partial`]). The component is removed from `υ` and from the
    /// translation of `T_a⁻¹ T_b` alike.
    pub fn between_fixed(a: &Pose, b: &Pose, free_axis_a: &Vector3<f64>) -> Self {
        let delta = a.inverse() * b;
        let without = |v: Vector3<f64>| v - free_axis_a * free_axis_a.dot(&v);
        let mut log = se3_log(&delta);
        let upsilon = without(log.fixed_rows::<3>(0).into_owned());
        log.fixed_rows_mut::<3>(0).copy_from(&upsilon);
        Self {
            log,
            translation_m: without(delta.translation.vector).norm(),
        }
    }

    /// `‖log(T_a⁻¹ T_b)‖` ([ECMR17] eq. 14).
    pub fn norm(&self) -> f64 {
        self.log.norm()
    }

    /// `‖log(T_a⁻¹ T_b)‖²` ([RAS19] eq. 20; the correctness criterion uses it ≤ 0.16).
    pub fn norm_squared(&self) -> f64 {
        self.log.norm_squared()
    }

    /// `‖υ‖`, the translation part of the logarithm.
    pub fn upsilon_norm(&self) -> f64 {
        self.log.fixed_rows::<3>(0).norm()
    }

    /// `‖ω‖`, the rotation angle in radians.
    pub fn rotation_rad(&self) -> f64 {
        self.log.fixed_rows::<3>(3).norm()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn identity_round_trips() {
        let xi = se3_log(&Pose::identity());
        assert!(xi.norm() < 1e-15);
        let p = se3_exp(&Vector6::zeros());
        assert!((p.to_homogeneous() - Pose::identity().to_homogeneous()).norm() < 1e-15);
    }

    #[test]
    fn fixed_difference_ignores_the_free_axis() {
        let a = Pose::new(Vector3::new(1.0, 2.0, 0.5), Vector3::new(0.1, -0.2, 0.3));
        let free_a = Vector3::new(0.0, 0.6, 0.8);
        // b: a moved 7 m along the free axis (in a's frame) and 3 cm across it
        let across_a: Vector3<f64> = Vector3::new(0.03, 0.0, 0.0);
        let b = a * Pose::translation(0.0, 4.2, 5.6) * Pose::translation(0.03, 0.0, 0.0);
        let fixed = PoseDifference::between_fixed(&a, &b, &free_a);
        assert!(
            (fixed.translation_m - across_a.norm()).abs() < 1e-12,
            "{fixed:?}"
        );
        assert!((fixed.norm() - 0.03).abs() < 1e-12, "{fixed:?}");
        assert!(PoseDifference::between(&a, &b).translation_m > 6.9);
    }

    #[test]
    fn rotation_of_exactly_pi_has_angle_pi() {
        let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), PI);
        let w = so3_log(&q);
        assert!((w.norm() - PI).abs() < 1e-12);
        assert!((so3_exp(&w).angle_to(&q)).abs() < 1e-12);
    }

    #[test]
    fn pure_translation_log_is_translation() {
        let p = Pose::translation(1.0, -2.0, 3.0);
        let d = PoseDifference::between(&Pose::identity(), &p);
        assert!((d.upsilon_norm() - 14f64.sqrt()).abs() < 1e-12);
        assert!(d.rotation_rad() < 1e-15);
        assert!((d.translation_m - 14f64.sqrt()).abs() < 1e-12);
    }
}
