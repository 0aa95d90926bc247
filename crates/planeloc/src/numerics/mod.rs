//! Small numerical tools shared by the extraction stages, kept apart from the stages that use
//! them:
//! - [`ransac`]: the RANSAC plane of a weighted point set in `f32` with an adaptive stop
//!   ([RAS19] §3.1 patches);
//! - [`random`]: SplitMix64, the tiny deterministic generator RANSAC draws from;
//! - [`gaussian`]: the error function and the variance of a truncated Gaussian (the depth
//!   noise kept by a RANSAC band);
//! - [`dot`] and [`sub`] on `[f32; 3]`.

pub(crate) mod gaussian;
pub(crate) mod random;
pub(crate) mod ransac;

/// Dot product of two `f32` 3-vectors.
pub(crate) fn dot(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Difference `a − b` of two `f32` 3-vectors.
pub(crate) fn sub(a: &[f32; 3], b: &[f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
