//! Pose from matched segment Gaussians by virtual points: PlaneLoc2's solver ([ACC22] §V-B
//! eq. 9–15, SPEC.md §6 b).
//!
//! Each global segment is a Gaussian `N(μ^g, S^g)` with eigen-decomposition `V Λ Vᵀ`; its
//! *constraint vectors* are `c_k = v_k / √λ_k`, so that `(q − μ^g)ᵀ (S^g)⁻¹ (q − μ^g) =
//! Σ_k (c_kᵀ (q − μ^g))²` (eq. 9). Each local segment is summarised by four *virtual
//! points* on its plane, `μ^l ± K √λ_k^l v_k^l` for the two in-plane principal directions
//! (eq. 11). The residuals `r = c_kᵀ (R x + t − μ^g)` (eq. 10) are first solved linearly for
//! the twelve entries of `[R | t]`, `R` is orthonormalised by SVD with `det = +1` (eq. 12),
//! then Gauss–Newton refines the rotation increment `ω` (`R ← R exp(ω)`) and `t`
//! (eq. 13–15). The fit is under-constrained when the third singular value of `J_rᵀJ_r` or
//! `J_tᵀJ_t` at the final pose is below τ_svd,r / τ_svd,t, and rejected when the RMS residual
//! exceeds τ_e.
//!
//! Choices, and where they differ from the paper:
//! - Virtual points use `K √λ_k` with `λ_k` the eigenvalues of the covariance `S/N` and
//!   `K = localize.solver.virtual_point_scale`, default 1: one standard deviation, as the
//!   reference code (`√(λ_k(scatter)/N)`). The paper prints `K = 2` ("two standard
//!   deviations"); τ_svd,r = 284, τ_svd,t = 100 and τ_e = 2 were tuned with the reference's
//!   one-sigma points, so the default keeps them meaningful.
//! - The in-plane directions are the two largest eigenvectors of `S^l`; they are
//!   perpendicular to the fitted plane normal, so projecting onto the local plane is the
//!   identity here. Callers with a better plane (a DNN's) project the statistics first.
//! - Eigenvalues of `S^g/N` are floored at [`MIN_EIGENVALUE`] (1 mm standard deviation)
//!   before `1/√λ`: noise-free or RGB-D segments have `λ_3 ≈ 0`, which would make the
//!   normal residual infinite. PlaneLoc2's per-point covariance (eq. 5) keeps real stereo
//!   segments far above the floor.
//! - Eq. 15 omits a sign: `∂(R exp(ω) x)/∂ω|₀ = −R [x]ₓ`, as in the reference code.
//! - The GN step is applied before the `|δ| < stop` test (the reference code drops the last
//!   small step); the singular values and RMS are evaluated at the final pose.
//! - RMS residual is `√(Σ r² / #residuals)` over all `12 × pairs` residuals, as the
//!   reference code.
//! - [`mahalanobis_error`] evaluates eq. 9 over *all* points of the local segment in closed
//!   form from its statistics: `e = ‖Cᵀ m‖² + tr(Cᵀ R Σ^l Rᵀ C)`, `m = R μ^l + t − μ^g`.

use nalgebra::{
    DMatrix, DVector, Matrix3, Matrix6, Point3, Rotation3, SMatrix, SVector, Translation3,
    UnitQuaternion, Vector3, Vector6,
};

use super::{PairSide, SolveFailure, require_pairs};
use crate::config::SolverConfig;
use crate::geometry::{PointStats, Pose, se3::hat, so3_exp};

/// Floor on the eigenvalues of a global segment's covariance before `1/√λ`, in m²
/// (a 1 mm standard deviation).
pub const MIN_EIGENVALUE: f64 = 1e-6;

/// Relative tolerance below which singular values count as zero in the least-squares solves.
const PSEUDO_INVERSE_RTOL: f64 = 1e-12;

/// A matched pair of segment Gaussians: the same surface in the local and in the global map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaussianPair {
    /// Statistics of the local segment, in local-map coordinates.
    pub local: PointStats,
    /// Statistics of the global segment, in global-map coordinates.
    pub global: PointStats,
}

/// The whitening of a segment Gaussian: `r = Cᵀ (q − μ)` has unit covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Whitening {
    /// Centroid `μ`.
    pub mean: Point3<f64>,
    /// Constraint vectors `c_k = v_k / √max(λ_k, MIN_EIGENVALUE)` as columns, `λ_k` the
    /// eigenvalues of `S/N` in decreasing order.
    pub constraints: Matrix3<f64>,
}

impl Whitening {
    /// Whitening of a segment; `None` with fewer than three points or non-finite values.
    pub fn of(stats: &PointStats) -> Option<Self> {
        let fit = stats.fit()?;
        let mut constraints = fit.eigenvectors;
        for (k, mut column) in constraints.column_iter_mut().enumerate() {
            column /= fit.eigenvalues[k].max(MIN_EIGENVALUE).sqrt();
        }
        Some(Self {
            mean: stats.mean,
            constraints,
        })
    }

    /// The three whitened residuals `c_kᵀ (q − μ)` of a point.
    pub fn residuals(&self, q: &Point3<f64>) -> Vector3<f64> {
        self.constraints.transpose() * (q - self.mean)
    }
}

/// The four virtual points `μ ± scale·√λ_k v_k` (k = 1, 2: the in-plane principal
/// directions, `λ_k` eigenvalues of `S/N`) of a segment; `None` when it has no plane fit.
pub fn virtual_points(stats: &PointStats, scale: f64) -> Option<[Point3<f64>; 4]> {
    let fit = stats.fit()?;
    let offset = |k: usize| fit.eigenvectors.column(k) * (scale * fit.eigenvalues[k].sqrt());
    let (a, b) = (offset(0), offset(1));
    let mu = stats.mean;
    Some([mu + a, mu - a, mu + b, mu - b])
}

/// `e_{l,g}(R, t)` of [ACC22] eq. 9: the mean squared Mahalanobis distance of the local
/// segment's points, mapped by `t_global_local`, to the global segment's Gaussian (with the
/// [`MIN_EIGENVALUE`] floor). `None` when the local segment is empty or the global one has
/// no plane fit. The view map's geometry test is `√e(I, 0) < τ_g` ([ACC22] eq. 8).
pub fn mahalanobis_error(
    local: &PointStats,
    global: &PointStats,
    t_global_local: &Pose,
) -> Option<f64> {
    if local.n <= 0.0 {
        return None;
    }
    let whitening = Whitening::of(global)?;
    let m = whitening.residuals(&(t_global_local * local.mean));
    let r = t_global_local.rotation.to_rotation_matrix();
    let c = whitening.constraints;
    let spread = c.transpose() * r.matrix() * local.covariance() * r.matrix().transpose() * c;
    Some(m.norm_squared() + spread.trace())
}

/// A pose from virtual points with the diagnostics needed to tune τ_svd,r, τ_svd,t and τ_e.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VirtualPointsFit {
    /// The transform mapping local-map to global-map coordinates.
    pub t_global_local: Pose,
    /// Third (smallest) singular value of `J_rᵀJ_r` at the final pose.
    pub rotation_singular_value: f64,
    /// Third (smallest) singular value of `J_tᵀJ_t` at the final pose.
    pub translation_singular_value: f64,
    /// `√(Σ r² / #residuals)` at the final pose.
    pub rms_residual: f64,
    /// Gauss–Newton steps taken.
    pub iterations: usize,
}

/// The virtual points of one local segment and the whitening of its global match.
struct PreparedPair {
    points: [Point3<f64>; 4],
    whitening: Whitening,
}

/// Normal equations and residual summary at one pose.
struct Linearization {
    jtj: Matrix6<f64>,
    jtr: Vector6<f64>,
    sum_squared: f64,
    count: usize,
}

/// `t_global_local` from at least three matched segment Gaussians ([ACC22] eq. 9–15), with
/// the constraint and residual tests of `config`; a failure carries the diagnostics.
pub fn solve_virtual_points(
    pairs: &[GaussianPair],
    config: &SolverConfig,
) -> Result<VirtualPointsFit, SolveFailure> {
    let fit = fit_virtual_points(pairs, config)?;
    if fit.rotation_singular_value < config.min_rotation_singular_value
        || fit.translation_singular_value < config.min_translation_singular_value
    {
        return Err(SolveFailure::UnderConstrained {
            rotation_singular_value: fit.rotation_singular_value,
            translation_singular_value: fit.translation_singular_value,
            min_rotation: config.min_rotation_singular_value,
            min_translation: config.min_translation_singular_value,
        });
    }
    if fit.rms_residual.is_nan() || fit.rms_residual > config.max_rms_residual {
        return Err(SolveFailure::ResidualTooLarge {
            rms: fit.rms_residual,
            max: config.max_rms_residual,
        });
    }
    Ok(fit)
}

/// The virtual-points fit without the acceptance tests (for tuning thresholds from data).
pub fn fit_virtual_points(
    pairs: &[GaussianPair],
    config: &SolverConfig,
) -> Result<VirtualPointsFit, SolveFailure> {
    require_pairs(pairs.len())?;
    let prepared = prepare(pairs, config.virtual_point_scale)?;
    let (mut rotation, mut translation) = linear_solution(&prepared);
    let mut iterations = 0;
    for _ in 0..config.gauss_newton_iterations {
        let lin = linearize(&prepared, &rotation, &translation);
        let delta = Vector6::from_column_slice(
            solve_symmetric(6, lin.jtj.as_slice(), (-lin.jtr).as_slice()).as_slice(),
        );
        let omega = delta.fixed_rows::<3>(0).into_owned();
        rotation *= so3_exp(&omega).to_rotation_matrix();
        translation += delta.fixed_rows::<3>(3);
        iterations += 1;
        let step = delta.norm();
        if step.is_nan() || step < config.gauss_newton_stop {
            break;
        }
    }
    let lin = linearize(&prepared, &rotation, &translation);
    let smallest = |m: Matrix3<f64>| m.symmetric_eigenvalues().min().max(0.0);
    Ok(VirtualPointsFit {
        t_global_local: Pose::from_parts(
            Translation3::from(translation),
            UnitQuaternion::from_rotation_matrix(&rotation),
        ),
        rotation_singular_value: smallest(lin.jtj.fixed_view::<3, 3>(0, 0).into_owned()),
        translation_singular_value: smallest(lin.jtj.fixed_view::<3, 3>(3, 3).into_owned()),
        rms_residual: (lin.sum_squared / lin.count as f64).sqrt(),
        iterations,
    })
}

/// Virtual points and whitenings of every pair, or the first degenerate segment.
fn prepare(pairs: &[GaussianPair], scale: f64) -> Result<Vec<PreparedPair>, SolveFailure> {
    let degenerate = |pair, side| SolveFailure::DegenerateSegment {
        pair,
        side,
        reason: "fewer than three points or non-finite statistics",
    };
    pairs
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let points = virtual_points(&p.local, scale)
                .filter(|pts| pts.iter().all(|q| q.iter().all(|v| v.is_finite())))
                .ok_or(degenerate(i, PairSide::Local))?;
            let whitening = Whitening::of(&p.global)
                .filter(|w| w.mean.iter().all(|v| v.is_finite()))
                .ok_or(degenerate(i, PairSide::Global))?;
            Ok(PreparedPair { points, whitening })
        })
        .collect()
}

/// Linear least squares for the 12 entries of `[R | t]` (eq. 10), `R` orthonormalised
/// (eq. 12).
fn linear_solution(prepared: &[PreparedPair]) -> (Rotation3<f64>, Vector3<f64>) {
    let mut ata = SMatrix::<f64, 12, 12>::zeros();
    let mut atb = SVector::<f64, 12>::zeros();
    for p in prepared {
        for c in p.whitening.constraints.column_iter() {
            let rhs = c.dot(&p.whitening.mean.coords);
            for x in &p.points {
                let mut row = SVector::<f64, 12>::zeros();
                for a in 0..3 {
                    row.fixed_rows_mut::<3>(3 * a).copy_from(&(x.coords * c[a]));
                }
                row.fixed_rows_mut::<3>(9).copy_from(&c);
                ata += row * row.transpose();
                atb += row * rhs;
            }
        }
    }
    let rt = solve_symmetric(12, ata.as_slice(), atb.as_slice());
    let r = Matrix3::from_fn(|a, b| rt[3 * a + b]);
    (orthonormalize(&r), rt.fixed_rows::<3>(9).into_owned())
}

/// The rotation nearest to `m`: `U Vᵀ` with the sign of the weakest direction fixed so that
/// `det = +1` (eq. 12).
fn orthonormalize(m: &Matrix3<f64>) -> Rotation3<f64> {
    let svd = m.svd(true, true);
    match (svd.u, svd.v_t) {
        (Some(mut u), Some(v_t)) => {
            if (u * v_t).determinant() < 0.0 {
                let weakest = svd.singular_values.imin();
                let flipped = -u.column(weakest);
                u.set_column(weakest, &flipped);
            }
            Rotation3::from_matrix_unchecked(u * v_t)
        }
        _ => Rotation3::identity(),
    }
}

/// `x` with `a x = b` for a symmetric positive semi-definite `n × n` matrix `a` (column
/// major), by pseudo-inverse: singular values below `PSEUDO_INVERSE_RTOL` of the largest are
/// dropped, so an under-determined system gets its minimum-norm solution.
fn solve_symmetric(n: usize, a: &[f64], b: &[f64]) -> DVector<f64> {
    let svd = DMatrix::from_column_slice(n, n, a).svd(true, true);
    let eps = svd.singular_values.max() * PSEUDO_INVERSE_RTOL;
    svd.solve(&DVector::from_column_slice(b), eps)
        .unwrap_or_else(|_| DVector::zeros(n))
}

/// Gauss–Newton normal equations of the residuals `r = c_kᵀ (R x + t − μ^g)` with Jacobian
/// rows `(−c_kᵀ R [x]ₓ, c_kᵀ)` (eq. 13–15).
fn linearize(
    prepared: &[PreparedPair],
    rotation: &Rotation3<f64>,
    translation: &Vector3<f64>,
) -> Linearization {
    let mut lin = Linearization {
        jtj: Matrix6::zeros(),
        jtr: Vector6::zeros(),
        sum_squared: 0.0,
        count: 0,
    };
    for p in prepared {
        for x in &p.points {
            let moved = rotation * x + translation;
            let d_omega = -(rotation.matrix() * hat(&x.coords));
            for c in p.whitening.constraints.column_iter() {
                let r = c.dot(&(moved - p.whitening.mean));
                let mut j = Vector6::zeros();
                j.fixed_rows_mut::<3>(0)
                    .copy_from(&(d_omega.transpose() * c));
                j.fixed_rows_mut::<3>(3).copy_from(&c);
                lin.jtj += j * j.transpose();
                lin.jtr += j * r;
                lin.sum_squared += r * r;
                lin.count += 1;
            }
        }
    }
    lin
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rectangle(center: Point3<f64>, u: Vector3<f64>, v: Vector3<f64>) -> Vec<Point3<f64>> {
        (0..9)
            .flat_map(|i| (0..7).map(move |j| (i as f64 / 8.0 - 0.5, j as f64 / 6.0 - 0.5)))
            .map(|(a, b)| center + u * a + v * b)
            .collect()
    }

    #[test]
    fn closed_form_error_equals_mean_over_points() {
        let local_points = rectangle(
            Point3::new(0.3, -0.2, 1.5),
            Vector3::new(1.2, 0.1, 0.0),
            Vector3::new(0.0, 0.2, 0.7),
        );
        let global_points = rectangle(
            Point3::new(0.1, 0.0, 1.4),
            Vector3::new(0.0, 0.9, 0.1),
            Vector3::new(0.6, 0.0, 0.3),
        );
        let local = PointStats::from_points(&local_points);
        let global = PointStats::from_points(&global_points);
        let pose = Pose::new(Vector3::new(0.2, 0.1, -0.3), Vector3::new(0.1, -0.2, 0.3));
        let whitening = Whitening::of(&global).expect("planar");
        let explicit = local_points
            .iter()
            .map(|q| whitening.residuals(&(pose * q)).norm_squared())
            .sum::<f64>()
            / local_points.len() as f64;
        let closed = mahalanobis_error(&local, &global, &pose).expect("non-empty");
        assert!((closed - explicit).abs() < 1e-9 * explicit.max(1.0));
    }

    #[test]
    fn a_segment_fits_itself_with_two_in_plane_units() {
        let points = rectangle(Point3::new(1.0, 2.0, 3.0), Vector3::x() * 2.0, Vector3::y());
        let stats = PointStats::from_points(&points);
        let e = mahalanobis_error(&stats, &stats, &Pose::identity()).expect("non-empty");
        assert!((e - 2.0).abs() < 1e-9, "e = {e}");
    }

    #[test]
    fn virtual_points_lie_one_sigma_along_the_in_plane_axes() {
        let points = rectangle(Point3::new(0.0, 0.0, 2.0), Vector3::x() * 3.0, Vector3::y());
        let stats = PointStats::from_points(&points);
        let fit = stats.fit().expect("planar");
        let pts = virtual_points(&stats, 1.0).expect("planar");
        assert!(((pts[0] - stats.mean).norm() - fit.eigenvalues[0].sqrt()).abs() < 1e-12);
        assert!(((pts[2] - stats.mean).norm() - fit.eigenvalues[1].sqrt()).abs() < 1e-12);
        assert!(pts.iter().all(|q| (q.z - 2.0).abs() < 1e-12));
        assert!((pts[0] - stats.mean).x.abs() > (pts[2] - stats.mean).x.abs());
    }

    #[test]
    fn orthonormalize_returns_a_proper_rotation() {
        let reflection = Matrix3::new(1.0, 0.1, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -0.9);
        let r = orthonormalize(&reflection);
        assert!((r.matrix().determinant() - 1.0).abs() < 1e-12);
        assert!((r.matrix() * r.matrix().transpose() - Matrix3::identity()).norm() < 1e-12);
    }
}
