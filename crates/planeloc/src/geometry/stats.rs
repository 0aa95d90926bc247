//! Point statistics `(N, μ, S)` of a planar segment ([RAS19] §3.3–3.4).
//!
//! `S` is the scatter matrix `Σ (q − μ)(q − μ)ᵀ` (not divided by `N`), so statistics of two
//! point sets merge exactly without the points ([RAS19] eq. 3–4). The plane is the
//! eigenvector of the smallest eigenvalue; curvature is `λ3 / (λ1 + λ2 + λ3)`.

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
}
