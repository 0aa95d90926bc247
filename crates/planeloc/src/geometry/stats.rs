//! Point statistics `(N, μ, S)` of a planar segment ([RAS19] §3.3–3.4).
//!
//! `S` is the scatter matrix `Σ (q − μ)(q − μ)ᵀ` (not divided by `N`), so statistics of two
//! point sets merge exactly without the points ([RAS19] eq. 3–4). The plane is the
//! eigenvector of the smallest eigenvalue; curvature is `λ3 / (λ1 + λ2 + λ3)`.
//!
//! [`UncertainStats`] adds per-point covariances `S_i` ([ACC22] §IV-A eq. 5–6): the segment
//! covariance is that of the mixture of the points' Gaussians,
//! `S = (1/N) Σ_i (S_i + x_i x_iᵀ) − μ μᵀ`. Eq. 6 as printed omits the `1/N`; without it the
//! result is not a covariance (it grows with `N` and `μμᵀ` is subtracted once), so we read it
//! as the mixture moment above. It is kept as `(N, μ, scatter of the x_i, Σ S_i)` so that it
//! merges exactly, like [`PointStats`].

use nalgebra::{Matrix3, Point3, SymmetricEigen, Unit, Vector3};
use serde::{Deserialize, Serialize};

use super::{Plane, Pose};

/// Point count, centroid and scatter matrix of a set of 3-D points.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PointStats {
    /// Number of points `N` (a real number so that weighted statistics fit too).
    pub n: f64,
    /// Centroid `μ`.
    pub mean: Point3<f64>,
    /// Scatter `S = Σ (q − μ)(q − μ)ᵀ`.
    pub scatter: Matrix3<f64>,
}

/// Eigen-decomposition of a segment's scatter: plane fit and shape descriptors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneFit {
    /// Plane through the centroid, normal = eigenvector of the smallest eigenvalue
    /// (orientation arbitrary; orient it with [`Plane::facing`]).
    pub plane: Plane,
    /// Eigenvalues of `S / N` in decreasing order `λ1 ≥ λ2 ≥ λ3`.
    pub eigenvalues: Vector3<f64>,
    /// Matching unit eigenvectors as columns (`λ1`, `λ2`, `λ3`).
    pub eigenvectors: Matrix3<f64>,
}

impl PlaneFit {
    /// Curvature `λ3 / (λ1 + λ2 + λ3)`, 0 for a perfect plane.
    pub fn curvature(&self) -> f64 {
        let sum = self.eigenvalues.sum();
        if sum > 0.0 {
            self.eigenvalues.z / sum
        } else {
            0.0
        }
    }

    /// `λ3 / λ2` (∞ when `λ2 = 0`): small for a flat, two-dimensional patch.
    pub fn ratio_3_2(&self) -> f64 {
        self.eigenvalues.z / self.eigenvalues.y
    }

    /// `λ3 / λ1` (∞ when `λ1 = 0`).
    pub fn ratio_3_1(&self) -> f64 {
        self.eigenvalues.z / self.eigenvalues.x
    }
}

impl Default for PointStats {
    fn default() -> Self {
        Self::empty()
    }
}

impl PointStats {
    /// Statistics of no points.
    pub fn empty() -> Self {
        Self {
            n: 0.0,
            mean: Point3::origin(),
            scatter: Matrix3::zeros(),
        }
    }

    /// Statistics of a point set (two-pass, numerically stable).
    pub fn from_points<'a, I>(points: I) -> Self
    where
        I: IntoIterator<Item = &'a Point3<f64>>,
        I::IntoIter: Clone,
    {
        let iter = points.into_iter();
        let mut n = 0.0;
        let mut sum = Vector3::zeros();
        for q in iter.clone() {
            n += 1.0;
            sum += q.coords;
        }
        if n == 0.0 {
            return Self::empty();
        }
        let mean = Point3::from(sum / n);
        let mut scatter = Matrix3::zeros();
        for q in iter {
            let e = q - mean;
            scatter += e * e.transpose();
        }
        Self { n, mean, scatter }
    }

    /// Statistics of the union of two disjoint point sets ([RAS19] eq. 3–4).
    pub fn merged(&self, other: &PointStats) -> Self {
        let n = self.n + other.n;
        if n == 0.0 {
            return Self::empty();
        }
        if self.n == 0.0 {
            return *other;
        }
        if other.n == 0.0 {
            return *self;
        }
        let diff = self.mean - other.mean;
        let mean = Point3::from((self.mean.coords * self.n + other.mean.coords * other.n) / n);
        let scatter =
            self.scatter + other.scatter + diff * diff.transpose() * (self.n * other.n / n);
        Self { n, mean, scatter }
    }

    /// Covariance `S / N` (zero for an empty set).
    pub fn covariance(&self) -> Matrix3<f64> {
        if self.n > 0.0 {
            self.scatter / self.n
        } else {
            Matrix3::zeros()
        }
    }

    /// The statistics of the same points after `q ↦ t_b_a q`.
    pub fn transformed(&self, t_b_a: &Pose) -> Self {
        let r = t_b_a.rotation.to_rotation_matrix();
        Self {
            n: self.n,
            mean: t_b_a * self.mean,
            scatter: r.matrix() * self.scatter * r.matrix().transpose(),
        }
    }

    /// Eigen-decomposition of the covariance, `None` with fewer than three points or
    /// non-finite values.
    pub fn fit(&self) -> Option<PlaneFit> {
        if self.n < 3.0 || !self.scatter.iter().all(|v| v.is_finite()) {
            return None;
        }
        let eig = SymmetricEigen::new(self.covariance());
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let eigenvalues = Vector3::from_fn(|i, _| eig.eigenvalues[order[i]].max(0.0));
        let eigenvectors = Matrix3::from_columns(&[
            eig.eigenvectors.column(order[0]).into_owned(),
            eig.eigenvectors.column(order[1]).into_owned(),
            eig.eigenvectors.column(order[2]).into_owned(),
        ]);
        let normal = Unit::new_normalize(eigenvectors.column(2).into_owned());
        Some(PlaneFit {
            plane: Plane::from_normal_and_point(normal, &self.mean),
            eigenvalues,
            eigenvectors,
        })
    }

    /// Point-to-plane similarity `f_(i,j)` of [RAS19] eq. 5–6: the mean squared distance of
    /// this segment's points to `plane_j` through centroid `mean_j`.
    /// Not symmetric; callers test both directions.
    pub fn mean_squared_distance_to(&self, plane_j: &Plane) -> f64 {
        if self.n == 0.0 {
            return 0.0;
        }
        let n_j = plane_j.normal.into_inner();
        let offset = plane_j.signed_distance(&self.mean);
        // nᵀ S n / N + (n·(μ_i − μ_j))², with n·(μ_i − μ_j) the signed distance of μ_i.
        (n_j.transpose() * self.scatter * n_j)[(0, 0)] / self.n + offset * offset
    }
}

/// Point statistics with a covariance per point ([ACC22] eq. 6): the scatter of the point
/// positions plus the sum of the points' own covariances.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct UncertainStats {
    /// `N`, centroid and scatter of the point positions `x_i`.
    pub points: PointStats,
    /// `Σ_i S_i`, the sum of the per-point covariances.
    pub point_covariance_sum: Matrix3<f64>,
}

impl UncertainStats {
    /// Statistics of no points.
    pub fn empty() -> Self {
        Self::default()
    }

    /// Statistics of points `x_i` with covariances `S_i`.
    pub fn from_points<'a, I>(points: I) -> Self
    where
        I: IntoIterator<Item = &'a (Point3<f64>, Matrix3<f64>)>,
        I::IntoIter: Clone,
    {
        let iter = points.into_iter();
        Self {
            points: PointStats::from_points(iter.clone().map(|(x, _)| x)),
            point_covariance_sum: iter.map(|(_, s)| s).sum(),
        }
    }

    /// Point count `N`.
    pub fn n(&self) -> f64 {
        self.points.n
    }

    /// Centroid `μ`.
    pub fn mean(&self) -> Point3<f64> {
        self.points.mean
    }

    /// Statistics of the union of two disjoint point sets.
    pub fn merged(&self, other: &UncertainStats) -> Self {
        Self {
            points: self.points.merged(&other.points),
            point_covariance_sum: self.point_covariance_sum + other.point_covariance_sum,
        }
    }

    /// The segment covariance `(1/N) Σ_i (S_i + x_i x_iᵀ) − μ μᵀ` (zero for no points).
    pub fn covariance(&self) -> Matrix3<f64> {
        self.total().covariance()
    }

    /// The equivalent [`PointStats`] whose scatter is `Σ (x_i − μ)(x_i − μ)ᵀ + Σ S_i`, i.e.
    /// `N` times the mixture covariance: plane fit and `f_(i,j)` then account for the
    /// point uncertainty.
    pub fn total(&self) -> PointStats {
        PointStats {
            scatter: self.points.scatter + self.point_covariance_sum,
            ..self.points
        }
    }

    /// The statistics of the same points after `x ↦ t_b_a x` (covariances rotate too).
    pub fn transformed(&self, t_b_a: &Pose) -> Self {
        let r = t_b_a.rotation.to_rotation_matrix();
        Self {
            points: self.points.transformed(t_b_a),
            point_covariance_sum: r.matrix() * self.point_covariance_sum * r.matrix().transpose(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_of_planar_points_recovers_plane() {
        let pts: Vec<Point3<f64>> = (0..10)
            .flat_map(|i| (0..10).map(move |j| Point3::new(i as f64 * 0.1, j as f64 * 0.2, 1.0)))
            .collect();
        let fit = PointStats::from_points(&pts).fit().expect("enough points");
        assert!((fit.plane.normal.z.abs() - 1.0).abs() < 1e-12);
        assert!(fit.curvature() < 1e-12);
    }

    #[test]
    fn uncertain_stats_add_point_covariance_and_rotate_it() {
        let sigma_z = Matrix3::from_diagonal(&Vector3::new(0.0025, 0.0025, 0.04));
        let pts: Vec<(Point3<f64>, Matrix3<f64>)> =
            [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
                .iter()
                .map(|&(x, y)| (Point3::new(x, y, 2.0), sigma_z))
                .collect();
        let stats = UncertainStats::from_points(&pts);
        // Positions spread 0.25 in x and y, none in z; the point covariance adds to each.
        let expected = Matrix3::from_diagonal(&Vector3::new(0.2525, 0.2525, 0.04));
        assert!((stats.covariance() - expected).norm() < 1e-12);
        let quarter_turn = Pose::from_parts(
            nalgebra::Translation3::identity(),
            nalgebra::UnitQuaternion::from_axis_angle(
                &Vector3::x_axis(),
                std::f64::consts::FRAC_PI_2,
            ),
        );
        let moved = stats.transformed(&quarter_turn);
        // z uncertainty becomes y uncertainty.
        assert!((moved.point_covariance_sum[(1, 1)] - 4.0 * 0.04).abs() < 1e-12);
        assert!((moved.mean() - Point3::new(0.5, -2.0, 0.5)).norm() < 1e-12);
    }
}
