//! The RANSAC plane of a weighted point set in `f32` ([RAS19] §3.1 patches; the band is the
//! caller's, `patch_ransac_threshold`, 0.025 m as in the reference code).
//!
//! Deliberate differences from the reference code: RANSAC scores its hypotheses on an evenly
//! strided subsample of at most [`RANSAC_SAMPLE`] points, starts from the least-squares
//! plane, stops adaptively (99 % confidence, the least-squares plane's inlier ratio counting
//! as the first hypothesis) and is seeded by the caller ([`super::random::SplitMix64`]), so
//! the result is deterministic.

use super::random::SplitMix64;
use super::{dot, sub};
use crate::geometry::Plane;

/// RANSAC scores hypotheses on at most this many evenly spaced points of a patch.
pub const RANSAC_SAMPLE: usize = 256;

/// Most RANSAC hypotheses per patch (the adaptive stop usually comes far earlier).
const RANSAC_MAX_ITERATIONS: usize = 64;

/// A plane `n·q = d` in `f32` for scoring many points.
#[derive(Clone, Copy)]
pub(crate) struct PlaneF32 {
    normal: [f32; 3],
    d: f32,
}

impl PlaneF32 {
    pub(crate) fn of(plane: &Plane) -> Self {
        let n = plane.normal.map(|c| c as f32);
        Self {
            normal: [n.x, n.y, n.z],
            d: plane.d as f32,
        }
    }

    /// Plane through three points, `None` if they are (nearly) collinear.
    fn through(a: &[f32; 3], b: &[f32; 3], c: &[f32; 3]) -> Option<Self> {
        let (u, v) = (sub(b, a), sub(c, a));
        let n = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let norm = dot(&n, &n).sqrt();
        (norm > 1e-12).then(|| {
            let normal = n.map(|c| c / norm);
            Self {
                normal,
                d: dot(&normal, a),
            }
        })
    }

    fn is_inlier(&self, p: &[f32; 3], threshold: f32) -> bool {
        (dot(&self.normal, p) - self.d).abs() < threshold
    }
}

/// RANSAC plane of `points` ([RAS19] reference code, 0.025 m), each standing for
/// `weights[k]` pixels (a cell's centroid; 1 for single pixels): the indices of the inliers
/// of the best hypothesis. `initial` (the least-squares plane) is the first hypothesis;
/// hypotheses score the pixels of their inliers.
pub(crate) fn ransac_inliers(
    points: &[[f32; 3]],
    weights: &[u32],
    initial: Option<PlaneF32>,
    threshold: f32,
    seed: u64,
) -> Vec<usize> {
    let stride = points.len().div_ceil(RANSAC_SAMPLE).max(1);
    let sample: Vec<(&[f32; 3], u32)> = points
        .iter()
        .zip(weights)
        .step_by(stride)
        .map(|(p, &w)| (p, w))
        .collect();
    let total: u64 = sample.iter().map(|s| u64::from(s.1)).sum();
    let score = |plane: &PlaneF32| -> u64 {
        sample
            .iter()
            .filter(|(p, _)| plane.is_inlier(p, threshold))
            .map(|s| u64::from(s.1))
            .sum()
    };
    let ratio = |s: u64| s as f64 / total.max(1) as f64;
    let mut best = initial;
    let mut best_score = best.as_ref().map_or(0, score);
    let mut needed = adaptive_iterations(ratio(best_score));
    let mut rng = SplitMix64(seed);
    let mut iteration = 0;
    while iteration < needed.min(RANSAC_MAX_ITERATIONS) && points.len() >= 3 {
        iteration += 1;
        let pick = |rng: &mut SplitMix64| points.get(rng.below(points.len()));
        let (Some(a), Some(b), Some(c)) = (pick(&mut rng), pick(&mut rng), pick(&mut rng)) else {
            continue;
        };
        let Some(plane) = PlaneF32::through(a, b, c) else {
            continue;
        };
        let s = score(&plane);
        if s > best_score {
            best_score = s;
            best = Some(plane);
            needed = adaptive_iterations(ratio(s));
        }
    }
    match best {
        Some(plane) => (0..points.len())
            .filter(|&k| plane.is_inlier(&points[k], threshold))
            .collect(),
        None => Vec::new(),
    }
}

/// Iterations for 99 % confidence of drawing an all-inlier triple at inlier ratio `w`.
fn adaptive_iterations(w: f64) -> usize {
    let p_good = w.powi(3);
    if p_good >= 1.0 - 1e-12 {
        return 1;
    }
    if p_good <= 1e-12 {
        return RANSAC_MAX_ITERATIONS;
    }
    ((0.01f64).ln() / (1.0 - p_good).ln()).ceil().max(1.0) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adaptive_iterations_shrink_with_inlier_ratio() {
        assert_eq!(adaptive_iterations(1.0), 1);
        assert!(adaptive_iterations(0.9) < adaptive_iterations(0.5));
        assert_eq!(adaptive_iterations(0.0), RANSAC_MAX_ITERATIONS);
    }
}
