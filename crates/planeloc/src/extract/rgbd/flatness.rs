//! The noise-aware flatness tests of patches, merges and segments ([RAS19] §3.1 shape
//! measures; the noise discount is ours, not in the paper).
//!
//! The paper's tests compare `λ3`, the variance of the points along the fitted normal, with
//! fixed fractions of the other eigenvalues. For a small patch far away that variance is the
//! sensor's depth noise, not non-flatness: at 3.5 m the Kinect's `σ_z = 1.425e-3·z²` is
//! 1.7 cm, while a 300-pixel Felzenszwalb component there is only ~3 cm wide (RMS), so a
//! perfectly flat desk panel gave patch curvatures of 0.09–0.13 > τ_ecurv = 0.06 and was
//! never found. Every test therefore uses `max(0, λ3 − κ σ̄_n²)` instead of `λ3`, where
//! `σ̄_n²` is the mean noise variance along the normal `n`, `nᵀ (Σ_i S_i) n / N`, of the
//! points' axial depth noise `S_i = σ_z² r rᵀ` (`r` the pixel's ray with `z = 1`,
//! `σ_z = c z²`, `c = depth_noise_coefficient`, `κ = flatness_noise_allowance`), truncated
//! like a Gaussian to the RANSAC band `±patch_ransac_threshold` the inliers were kept in
//! (beyond 3.5 m the noise reaches the band and the inliers' spread is then smaller than
//! `σ_z`). `Σ_i S_i` merges by addition ([`UncertainStats`]), so merged segments, made of
//! such inliers, are tested the same way. Only the part of the spread the noise cannot
//! explain counts: with `c = 0` or `κ = 0` the tests are the paper's, and near surfaces,
//! whose noise is small, are judged almost as before. Stereo depth
//! (`crate::extract::stereo_segments` runs this extractor) is noisier than the Kinect model,
//! so there the discount is conservative.

use nalgebra::Matrix3;

use crate::config::ExtractConfig;
use crate::geometry::{PlaneFit, UncertainStats};
use crate::numerics::gaussian::truncated_variance;

/// `Σ_i S_i` of the points' axial depth noise: a depth error `δz` moves `p = z r`
/// (`r = (x/z, y/z, 1)`) by `r δz`, so `S_i = σ_z² r rᵀ = c² z² p pᵀ` with
/// `σ_z = c z²` (`c = depth_noise_coefficient`). Points come as `(n, p)`: `n` pixels at
/// `p` (a cell's pixels are taken at its centroid, a second-order difference).
pub(super) fn depth_noise_sum<'a>(
    points: impl Iterator<Item = (u32, &'a [f32; 3])>,
    config: &ExtractConfig,
) -> Matrix3<f64> {
    let mut o = [0.0f64; 6];
    for (n, p) in points {
        let p = p.map(f64::from);
        let w = f64::from(n) * p[2] * p[2];
        o[0] += w * p[0] * p[0];
        o[1] += w * p[0] * p[1];
        o[2] += w * p[0] * p[2];
        o[3] += w * p[1] * p[1];
        o[4] += w * p[1] * p[2];
        o[5] += w * p[2] * p[2];
    }
    let c2 = config.depth_noise_coefficient * config.depth_noise_coefficient;
    Matrix3::new(o[0], o[1], o[2], o[1], o[3], o[4], o[2], o[4], o[5]) * c2
}

/// Noise variance along the normal of points kept by the RANSAC band: RANSAC keeps whole
/// cells of `m = cell_size²` pixels by their centroid, so of a pixel's offset `σ²` only the
/// centroid's share `σ²/m` is truncated to the band, the spread inside the cell,
/// `σ² (1 − 1/m)`, is kept whole (for single pixels, `m = 1`, the truncated variance).
fn band_limited_noise(variance: f64, config: &ExtractConfig) -> f64 {
    let m = (config.cell_size.max(1) as f64).powi(2);
    variance * (1.0 - 1.0 / m) + truncated_variance(variance / m, config.patch_ransac_threshold)
}

/// Largest curvature of a merged segment: the reference code's `curvThresh`, half of the
/// patch limit (`patch_max_curvature` = 2 × `curvThresh`, SPEC §10).
fn segment_max_curvature(config: &ExtractConfig) -> f64 {
    0.5 * config.patch_max_curvature
}

/// The [RAS19] §3.1 shape measures of a point set with its smallest eigenvalue `λ3`
/// replaced by its excess over `flatness_noise_allowance` times the depth-noise variance
/// expected along the fitted normal: `σ̄_n² = nᵀ (Σ_i S_i) n / N`, truncated to the RANSAC
/// band `±patch_ransac_threshold` that the inliers were kept in (ours; see the module doc).
#[derive(Debug, Clone, Copy)]
pub(super) struct Flatness {
    curvature: f64,
    ratio_3_2: f64,
    ratio_3_1: f64,
}

impl Flatness {
    pub(super) fn of(fit: &PlaneFit, stats: &UncertainStats, config: &ExtractConfig) -> Self {
        let n = fit.plane.normal.into_inner();
        let noise = if stats.n() > 0.0 {
            let along_normal = n.dot(&(stats.point_covariance_sum * n)) / stats.n();
            band_limited_noise(along_normal, config)
        } else {
            0.0
        };
        let l = &fit.eigenvalues;
        let excess = (l.z - config.flatness_noise_allowance * noise).max(0.0);
        let sum = l.sum();
        Self {
            curvature: if sum > 0.0 { excess / sum } else { 0.0 },
            ratio_3_2: excess / l.y,
            ratio_3_1: excess / l.x,
        }
    }

    /// The patch criteria (point count is checked by the caller).
    pub(super) fn is_flat_patch(&self, config: &ExtractConfig) -> bool {
        self.curvature < config.patch_max_curvature
            && self.ratio_3_2 < config.patch_max_eigen_ratio
            && self.ratio_3_1 < config.patch_max_eigen_ratio
    }

    /// The criterion of a merged segment: curvature below [`segment_max_curvature`].
    pub(super) fn is_flat_segment(&self, config: &ExtractConfig) -> bool {
        self.curvature < segment_max_curvature(config)
    }
}

#[cfg(test)]
mod tests {
    use super::super::moments::Moments;
    use super::*;

    #[test]
    fn noise_discount_keeps_curved_near_patches_out() {
        let config = ExtractConfig::default();
        // a 20 × 20 grid on a cylinder of radius 0.1 m at 1 m, ±69° of arc (sagitta 6 cm)
        let points: Vec<[f32; 3]> = (0..400)
            .map(|k| {
                let (a, y) = ((k % 20) as f32 * 0.126 - 1.2, (k / 20) as f32 * 0.005);
                [0.1 * a.sin(), y, 1.0 - 0.1 * a.cos()]
            })
            .collect();
        let flatness = |config: &ExtractConfig| {
            let stats = UncertainStats {
                points: Moments::of(points.iter()).stats(),
                point_covariance_sum: depth_noise_sum(points.iter().map(|p| (1, p)), config),
            };
            let fit = stats.points.fit().unwrap();
            Flatness::of(&fit, &stats, config)
        };
        let paper = ExtractConfig {
            depth_noise_coefficient: 0.0,
            ..config.clone()
        };
        let (aware, fixed) = (flatness(&config), flatness(&paper));
        assert!(aware.curvature > 0.5 * fixed.curvature && aware.curvature <= fixed.curvature);
        assert!(!aware.is_flat_patch(&config), "{aware:?}");
    }
}
