//! Measurements and error functions of the pose–plane factor graph ([JAM16] §3–5).
//!
//! Every factor joins two variables and measures `e = h(x_a, x_b) ⊖ z` (eq. 3):
//! - odometry between two poses, `e = tq(z⁻¹ · T_a⁻¹ T_b)`;
//! - a plane seen as an SE(3) frame, `e = tq(z⁻¹ · T_world_cam⁻¹ T_world_plane)` (eq. 18),
//!   weighted by the degenerate information matrix of eq. 19–24 ([`degenerate_information`]);
//! - a plane in the minimal representation, `e = log(q[T_world_camᵀ p]⁻¹ ⊗ q(z))`
//!   (eq. 28–29, via [`MinimalPlane::difference`]).
//!
//! `tq(T)` is g2o's translation–quaternion error: the translation and the imaginary part of
//! the unit quaternion, folded to `q_w ≥ 0` (eq. 17). The plane frame of a measurement
//! follows Fig. 2: origin at the plane point nearest to the camera, z along the normal,
//! x = n × [1,0,0] (or n × [0,1,0] when nearly parallel), y = z × x.
//!
//! For real segments, [`segment_plane_covariance`] gives each observation its own
//! covariance from the segment's points (count and spread), propagated to the minimal error
//! by [`minimal_information_from_covariance`].
//!
//! Deliberate differences: the information matrices are scaled by `1/σ²` of the simulated
//! noise so that plane and odometry factors are weighed against each other (the paper
//! does not state its scale); the minimal factor's information is the first-order propagation of
//! that noise to its error ([`minimal_plane_information`]); the SE(3) factor keeps the
//! paper's eq. 19–24 matrix, scaled alike.

use nalgebra::{
    DVector, Matrix3, Matrix4, Matrix6, Quaternion, SMatrix, SVector, Translation3, UnitQuaternion,
    Vector3,
};

use crate::geometry::{MinimalPlane, Plane, PointStats, Pose};

/// Below this `‖n × e_x‖` the x axis of a plane frame is built from `e_y` instead.
const PARALLEL_LIMIT: f64 = 1e-6;
/// Smallest per-point variance of [`segment_plane_covariance`] (1 mm)², m².
const POINT_VARIANCE_MIN: f64 = 1e-6;

/// What one factor measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Measurement {
    /// Odometry: the relative motion `T_a⁻¹ T_b` between two camera poses.
    Between(Pose),
    /// A plane as the SE(3) frame `T_cam_plane` ([JAM16] §4, Fig. 2).
    PlaneFrame(Pose),
    /// A plane in the camera frame, minimal representation ([JAM16] §5).
    Plane(MinimalPlane),
}

impl Measurement {
    /// Dimension of the error vector: 6 for SE(3) measurements, 3 for minimal planes.
    pub fn dim(&self) -> usize {
        match self {
            Measurement::Between(_) | Measurement::PlaneFrame(_) => 6,
            Measurement::Plane(_) => 3,
        }
    }
}

/// g2o's translation–quaternion error vector of a pose: `(t, q_v)` with `q_w ≥ 0`.
pub fn tq_error(pose: &Pose) -> SVector<f64, 6> {
    let q = pose.rotation.quaternion();
    let sign = if q.w < 0.0 { -1.0 } else { 1.0 };
    let t = pose.translation.vector;
    SVector::<f64, 6>::new(t.x, t.y, t.z, sign * q.i, sign * q.j, sign * q.k)
}

/// Error `tq(z⁻¹ · T_a⁻¹ T_b)` of an SE(3) measurement `z` of `T_a⁻¹ T_b` (eq. 18).
pub fn se3_error(z: &Pose, t_world_a: &Pose, t_world_b: &Pose) -> DVector<f64> {
    let e = tq_error(&(z.inverse() * t_world_a.inverse() * t_world_b));
    DVector::from_column_slice(e.as_slice())
}

/// Error `log(q[p in cam]⁻¹ ⊗ q(z))` of a minimal plane measurement (eq. 28–29).
pub fn plane_error(
    z: &MinimalPlane,
    t_world_cam: &Pose,
    plane_in_world: &MinimalPlane,
) -> DVector<f64> {
    let predicted = plane_in_world.transformed(&t_world_cam.inverse());
    let e = predicted.difference(z);
    DVector::from_column_slice(e.as_slice())
}

/// The SE(3) frame `T_cam_plane` of a plane given in the camera frame ([JAM16] Fig. 2).
pub fn plane_frame(plane_in_cam: &Plane) -> Pose {
    let z = plane_in_cam.normal.into_inner();
    let x_raw = z.cross(&Vector3::x());
    let x = if x_raw.norm() > PARALLEL_LIMIT {
        x_raw.normalize()
    } else {
        z.cross(&Vector3::y()).normalize()
    };
    let y = z.cross(&x);
    let rotation = UnitQuaternion::from_matrix(&Matrix3::from_columns(&[x, y, z]));
    let origin = z * plane_in_cam.d;
    Pose::from_parts(Translation3::from(origin), rotation)
}

/// The information matrix of an SE(3) plane measurement, eq. 19–24: covariance
/// `C = diag(C_t, J_qr C_rr J_qrᵀ)` with `C_t = diag(c, c, 1)` and
/// `C_rr = diag(c, c, 1, c, c, 1, 1, 1, 1)` (row-major rotation matrix), and
/// `Ω = [C⁻¹]_{6×6}`; `c` is the large variance of the unconstrained directions.
pub fn degenerate_information(c: f64) -> Matrix6<f64> {
    // Eq. 23 as printed: rows are the rotation-matrix elements, columns (q_x, q_y, q_z, q_w).
    #[rustfmt::skip]
    let j_rq = SMatrix::<f64, 9, 4>::from_row_slice(&[
        0.0, 0.0, 0.0, 0.125,
        0.0, 0.0, 0.25, 0.0,
        0.0, -0.25, 0.0, 0.0,
        0.0, 0.0, -0.25, 0.0,
        0.0, 0.0, 0.0, 0.125,
        0.25, 0.0, 0.0, 0.0,
        0.0, 0.25, 0.0, 0.0,
        -0.25, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.125,
    ]);
    let c_rr = SMatrix::<f64, 9, 9>::from_diagonal(&SVector::<f64, 9>::from_column_slice(&[
        c, c, 1.0, c, c, 1.0, 1.0, 1.0, 1.0,
    ]));
    let c_rq = j_rq.transpose() * c_rr * j_rq;
    // C is block diagonal, so [C⁻¹] is the block-wise inverse; C_rq is diagonal here
    // (each quaternion component depends on disjoint matrix elements) but is inverted in full.
    let c_rq_inv = c_rq
        .try_inverse()
        .unwrap_or_else(SMatrix::<f64, 4, 4>::zeros);
    let mut omega = Matrix6::zeros();
    omega[(0, 0)] = 1.0 / c;
    omega[(1, 1)] = 1.0 / c;
    omega[(2, 2)] = 1.0;
    omega
        .fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&c_rq_inv.fixed_view::<3, 3>(0, 0));
    omega
}

/// A fixed-size information matrix as the dynamic matrix [`super::graph::FactorGraph`] takes.
pub(crate) fn to_dynamic<const D: usize>(
    m: &nalgebra::SMatrix<f64, D, D>,
) -> nalgebra::DMatrix<f64> {
    nalgebra::DMatrix::from_column_slice(D, D, m.as_slice())
}

/// Information of an odometry step with per-step noise `ξ = (υ, ω)`, `σ_t` and `σ_r`,
/// in the TQ error (whose rotation part is `ω/2` to first order).
pub fn odometry_information(sigma_translation: f64, sigma_rotation: f64) -> Matrix6<f64> {
    let t = 1.0 / (sigma_translation * sigma_translation);
    let r = 4.0 / (sigma_rotation * sigma_rotation);
    Matrix6::from_diagonal(&SVector::<f64, 6>::new(t, t, t, r, r, r))
}

/// Information of a minimal plane measurement with noise `σ` on the normal components
/// (renormalised, so `σ²(I − nnᵀ)`) and on `d`, propagated to first order through the
/// normalisation `p = π/‖π‖`, `π = (n, −d)`, and the error `e ≈ 2 Im(z⁻¹ ⊗ δz)` of eq. 29.
/// The distance direction is `√(1+d²)` times better determined than the normal directions.
/// `None` when the propagated covariance is singular.
pub fn minimal_plane_information(plane_in_cam: &Plane, sigma: f64) -> Option<Matrix3<f64>> {
    minimal_information_from_covariance(
        plane_in_cam,
        &isotropic_plane_covariance(plane_in_cam, sigma),
    )
}

/// Covariance of `π = (n, −d)` with `N(0, σ²)` on the normal components (renormalised) and
/// on `d`: `σ² diag(I − nnᵀ, 1)`.
pub fn isotropic_plane_covariance(plane: &Plane, sigma: f64) -> Matrix4<f64> {
    let n = plane.normal.into_inner();
    let mut sigma_pi = Matrix4::zeros();
    sigma_pi
        .fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(Matrix3::identity() - n * n.transpose()));
    sigma_pi[(3, 3)] = 1.0;
    sigma_pi * (sigma * sigma)
}

/// Covariance of `π = (n, −d)` of a plane fitted to the points summarised by `stats`
/// (least squares, each point off the plane by `N(0, σ_p²)`), plus `floor`.
///
/// With `S/N = Σ λ_k e_k e_kᵀ` (`λ1 ≥ λ2 ≥ λ3`, `e3 ≈ n`), the normal tilts along `e1`, `e2`
/// and the offset at the centroid are independent with variances `σ_p²/(N λ1)`,
/// `σ_p²/(N λ2)` and `σ_p²/N`, and `d = n·μ` couples the tilt into `d`. `σ_p²` is the
/// fit's own residual `λ3` (at least `1 mm²`). The floor stands for what the point noise does
/// not show (depth bias, calibration, segmentation): without it a segment of 10⁵ points
/// would claim a normal to 10⁻⁵ rad. `None` when the points do not span a plane.
pub fn segment_plane_covariance(
    stats: &PointStats,
    plane: &Plane,
    floor: &Matrix4<f64>,
) -> Option<Matrix4<f64>> {
    let fit = stats.fit()?;
    let (l1, l2) = (fit.eigenvalues.x, fit.eigenvalues.y);
    if l2 <= 0.0 {
        return None;
    }
    let point_var = fit.eigenvalues.z.max(POINT_VARIANCE_MIN);
    let mean = stats.mean.coords;
    let mut jacobian = SMatrix::<f64, 4, 3>::zeros();
    for (k, e) in [fit.eigenvectors.column(0), fit.eigenvectors.column(1)]
        .iter()
        .enumerate()
    {
        // Tilt of n along e_k, kept orthogonal to n.
        let tilt = e.into_owned() - plane.normal.into_inner() * plane.normal.dot(e);
        jacobian.fixed_view_mut::<3, 1>(0, k).copy_from(&tilt);
        jacobian[(3, k)] = -tilt.dot(&mean);
    }
    jacobian[(3, 2)] = -1.0;
    let variances = Vector3::new(1.0 / l1, 1.0 / l2, 1.0) * (point_var / stats.n);
    Some(jacobian * Matrix3::from_diagonal(&variances) * jacobian.transpose() + floor)
}

/// Information of a minimal plane measurement whose `π = (n, −d)` has covariance
/// `sigma_pi`, propagated to first order to the error of eq. 29 (see
/// [`minimal_plane_information`]); `None` when singular.
pub fn minimal_information_from_covariance(
    plane_in_cam: &Plane,
    sigma_pi: &Matrix4<f64>,
) -> Option<Matrix3<f64>> {
    let pi = plane_in_cam.homogeneous();
    let norm = pi.norm();
    let p = pi / norm;
    let normalisation = (Matrix4::identity() - p * p.transpose()) / norm;
    let z_inv = Quaternion::from_vector(p).conjugate();
    let mut to_error = SMatrix::<f64, 3, 4>::zeros();
    for k in 0..4 {
        let dz = Quaternion::from_vector(normalisation.column(k).into_owned());
        to_error.set_column(k, &((z_inv * dz).imag() * 2.0));
    }
    let covariance = to_error * sigma_pi * to_error.transpose();
    covariance.try_inverse()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Unit;

    #[test]
    fn plane_frame_follows_fig_2() {
        let plane = Plane::new(Unit::new_normalize(Vector3::new(0.2, -0.3, 0.9)), 2.0);
        let frame = plane_frame(&plane);
        let z = frame.rotation * Vector3::z();
        assert!((z - plane.normal.into_inner()).norm() < 1e-12);
        assert!(
            plane
                .signed_distance(&frame.translation.vector.into())
                .abs()
                < 1e-12
        );
        let x = frame.rotation * Vector3::x();
        assert!(
            x.dot(&Vector3::x()).abs() < 1e-12,
            "x ⟂ e_x by construction"
        );
    }

    #[test]
    fn degenerate_information_frees_in_plane_directions() {
        let omega = degenerate_information(1000.0);
        assert!((omega[(0, 0)] - 1e-3).abs() < 1e-15);
        assert!((omega[(2, 2)] - 1.0).abs() < 1e-15);
        // q_x, q_y each take two matrix elements of variance 1: 1/(2·0.25²) = 8.
        assert!((omega[(3, 3)] - 8.0).abs() < 1e-9);
        assert!((omega[(4, 4)] - 8.0).abs() < 1e-9);
        // q_z (rotation about the normal) takes two elements of variance c.
        assert!((omega[(5, 5)] - 8.0 / 1000.0).abs() < 1e-12);
    }

    #[test]
    fn minimal_information_is_tighter_along_the_distance() {
        let plane = Plane::new(Vector3::z_axis(), 3.0);
        let omega = minimal_plane_information(&plane, 0.01).expect("regular");
        let eig = omega.symmetric_eigenvalues();
        let (lo, hi) = (eig.min(), eig.max());
        // Normal directions: σ_e = 2σ/√(1+d²); distance direction: 2σ/(1+d²).
        assert!((lo - 10.0 / 4e-4).abs() / lo < 1e-9, "{lo}");
        assert!((hi - 100.0 / 4e-4).abs() / hi < 1e-9, "{hi}");
    }

    #[test]
    fn segment_covariance_follows_count_and_spread() {
        // A 2 m × 0.1 m strip of the plane z = 1 seen from the origin, normal toward it.
        let points: Vec<nalgebra::Point3<f64>> = (0..400)
            .map(|i| {
                let (u, v) = ((i % 40) as f64 / 39.0 - 0.5, (i / 40) as f64 / 9.0 - 0.5);
                let bump = if i % 2 == 0 { 0.002 } else { -0.002 };
                nalgebra::Point3::new(2.0 * u, 0.1 * v, 1.0 + bump)
            })
            .collect();
        let stats = PointStats::from_points(points.iter());
        let plane = Plane::new(-Vector3::z_axis(), -1.0);
        let zero = Matrix4::zeros();
        let cov = segment_plane_covariance(&stats, &plane, &zero).expect("a plane");
        // Tilting across the strip (n along y) is ~20× less certain than along it.
        let ratio = cov[(1, 1)] / cov[(0, 0)];
        assert!(ratio > 100.0 && ratio < 1000.0, "{ratio}");
        // More points of the same spread: a smaller covariance.
        let twice: Vec<_> = points.iter().chain(points.iter()).copied().collect();
        let cov2 = segment_plane_covariance(&PointStats::from_points(twice.iter()), &plane, &zero)
            .expect("a plane");
        assert!((cov2[(1, 1)] / cov[(1, 1)] - 0.5).abs() < 1e-6);
        // The floor is added, and the information follows from it.
        let floor = isotropic_plane_covariance(&plane, 0.01);
        let floored = segment_plane_covariance(&stats, &plane, &floor).expect("a plane");
        assert!((floored - cov - floor).amax() < 1e-15);
        assert!(minimal_information_from_covariance(&plane, &floored).is_some());
        let iso = minimal_plane_information(&plane, 0.01).expect("regular");
        let from_iso = minimal_information_from_covariance(&plane, &floor).expect("regular");
        assert!((iso - from_iso).amax() < 1e-6 * iso.amax());
    }

    #[test]
    fn errors_vanish_at_the_truth() {
        let t_world_cam =
            crate::geometry::se3_exp(&SVector::<f64, 6>::new(0.3, -1.0, 2.0, 0.1, 0.2, -0.4));
        let plane_world = Plane::new(Unit::new_normalize(Vector3::new(-1.0, 0.1, 0.3)), -3.0);
        let plane_cam = plane_world.transformed(&t_world_cam.inverse());
        let z = MinimalPlane::from_plane(&plane_cam);
        let e = plane_error(&z, &t_world_cam, &MinimalPlane::from_plane(&plane_world));
        assert!(e.norm() < 1e-12);
        let t_cam_plane = plane_frame(&plane_cam);
        let e = se3_error(&t_cam_plane, &t_world_cam, &(t_world_cam * t_cam_plane));
        assert!(e.norm() < 1e-12);
    }
}
