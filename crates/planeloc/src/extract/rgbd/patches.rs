//! Planar patches, one per graph label: the *patches* stage of [`super::extract_rgbd`]
//! ([RAS19] §3.1).
//!
//! Per label, its cells (raw depth, so the blur never bends geometry); a RANSAC plane
//! ([`ransac_inliers`]) with `patch_ransac_threshold` keeps the inlier cells (centroids in
//! the band; hypotheses score pixels); inliers whose local surface (tangents over ±3 px,
//! rounded down to whole cells, of the blurred depth) leaves the inliers' plane by more than
//! 20° plus the depth noise (`tangent_noise_allowance` σ_z along the normal) are dropped —
//! not in the paper: it removes the strip of a neighbouring surface that lies inside the
//! RANSAC band at a crease. The tangents grow with depth (to `κ_t c z / ((1 − sin 20°) pitch)`
//! pixels, `pitch` a pixel's width per metre of depth, rounded to whole cells) so that a
//! crease's tangent, across the patch plane, still reaches twice the allowance: with ±3 px
//! tangents, creases beyond 2.7 m passed and the simulated workshop and office had segments
//! below 95 % purity; with a margin of 1.5 the pose–plane refinement of one simulated drift
//! (`planeloc-cli/tests/map_optimize.rs`) went 0.76× → 1.12× of its odometry's error. A patch is kept with more than
//! `patch_min_points` inliers, curvature below `patch_max_curvature` and both `λ3/λ2`,
//! `λ3/λ1` below `patch_max_eigen_ratio`, where `λ3` is discounted by the depth noise
//! ([`super::flatness`]).
//!
//! Deliberate differences from the reference code: RANSAC is seeded per patch (by its
//! label), so the result is deterministic (its other departures are in
//! [`crate::numerics::ransac`]); normals are oriented toward the camera centre instead of by
//! per-pixel integral-image normals (the same sign for any surface the camera sees).
//!
//! Speed: patches gather their cells by a counting sort of the labels ([`group_by_label`]);
//! patch moments are computed once where the inlier set does not shrink (same cells, same
//! order: the same bits).

use nalgebra::Point3;

use super::cells::Cells;
use super::flatness::{Flatness, depth_noise_sum};
use super::moments::Moments;
use crate::config::ExtractConfig;
use crate::extract::felzenszwalb::NO_LABEL;
use crate::geometry::{Plane, UncertainStats};
use crate::numerics::ransac::{PlaneF32, ransac_inliers};
use crate::numerics::{dot, sub};

/// Half-length in pixels of the tangents that give a pixel's local surface direction.
const NORMAL_RADIUS_PX: usize = 3;

/// How many times the noise allowance a crease's tangent must reach: the tangent half-length
/// grows with depth to keep it so (module doc).
const CREASE_MARGIN: f32 = 2.0;

/// Largest angle between a pixel's local tangents and its patch plane (degrees).
const MAX_NORMAL_DEVIATION_DEG: f32 = 20.0;

/// A planar patch that passed the filter.
pub(super) struct Patch {
    /// Inlier statistics with the sum of the points' depth-noise covariances.
    pub(super) stats: UncertainStats,
    pub(super) plane: Plane,
    /// Range of its inlier cells in [`Patches::inlier_cells`].
    pub(super) inliers: std::ops::Range<usize>,
}

impl Patch {
    /// Valid pixels of its inlier cells.
    pub(super) fn pixels(&self) -> f64 {
        self.stats.n()
    }
}

/// The filtered patches of a frame.
pub(super) struct Patches {
    pub(super) patches: Vec<Patch>,
    /// Patch index per label (`None`: rejected).
    patch_of_label: Vec<Option<u32>>,
    /// Inlier cell indices of all patches, patch after patch.
    pub(super) inlier_cells: Vec<u32>,
}

impl Patches {
    pub(super) fn new(cells: &Cells, labels: &[u32], config: &ExtractConfig) -> Self {
        let (order, starts) = group_by_label(labels);
        let mut patches = Vec::new();
        let mut patch_of_label = vec![None; starts.len().saturating_sub(1)];
        let mut inlier_cells: Vec<u32> = Vec::new();
        let (mut points, mut weights) = (Vec::new(), Vec::new());
        let threshold = config.patch_ransac_threshold as f32;
        let min_points = config.patch_min_points;
        let noise = (config.tangent_noise_allowance * config.depth_noise_coefficient) as f32;
        for (label, window) in starts.windows(2).enumerate() {
            let members = order.get(window[0]..window[1]).unwrap_or(&[]);
            if cells.pixel_count(members) <= min_points {
                continue;
            }
            points.clear();
            points.extend(members.iter().map(|&c| cells.points[c as usize]));
            weights.clear();
            weights.extend(members.iter().map(|&c| cells.count[c as usize]));
            let all_moments = cells.moments_of(members.iter().map(|&c| c as usize));
            let initial = all_moments.stats().fit().map(|f| PlaneF32::of(&f.plane));
            let inliers = ransac_inliers(&points, &weights, initial, threshold, label as u64);
            // every cell an inlier: the inliers' moments are those of all cells
            let known = (inliers.len() == points.len()).then_some(all_moments);
            let (inliers, moments) = cells.normal_consistent(members, inliers, known, noise);
            if moments.n <= min_points as f64 {
                continue;
            }
            let stats = UncertainStats {
                points: moments.stats(),
                point_covariance_sum: depth_noise_sum(
                    inliers.iter().map(|&k| {
                        let c = members[k] as usize;
                        (cells.count[c], &cells.points[c])
                    }),
                    config,
                ),
            };
            let Some(fit) = stats.points.fit() else {
                continue;
            };
            if !Flatness::of(&fit, &stats, config).is_flat_patch(config) {
                continue;
            }
            let start = inlier_cells.len();
            inlier_cells.extend(inliers.iter().map(|&k| members[k]));
            patch_of_label[label] = Some(patches.len() as u32);
            patches.push(Patch {
                stats,
                plane: fit.plane.facing(&Point3::origin()),
                inliers: start..inlier_cells.len(),
            });
        }
        Self {
            patches,
            patch_of_label,
            inlier_cells,
        }
    }

    pub(super) fn patch_index(&self, label: u32) -> Option<u32> {
        self.patch_of_label.get(label as usize).copied().flatten()
    }

    /// Number of inlier pixels of a group of patches.
    pub(super) fn pixel_count(&self, group: &[u32]) -> usize {
        group
            .iter()
            .map(|&p| self.patches[p as usize].pixels() as usize)
            .sum()
    }
}

/// Pixel indices grouped by label (counting sort): pixels of label `l` are
/// `order[starts[l]..starts[l+1]]`, in raster order. Unlabelled pixels are left out.
fn group_by_label(labels: &[u32]) -> (Vec<u32>, Vec<usize>) {
    let count = labels
        .iter()
        .filter(|&&l| l != NO_LABEL)
        .max()
        .map_or(0, |&m| m as usize + 1);
    let mut starts = vec![0usize; count + 1];
    for &l in labels.iter().filter(|&&l| l != NO_LABEL) {
        starts[l as usize + 1] += 1;
    }
    for k in 1..starts.len() {
        starts[k] += starts[k - 1];
    }
    let mut next = starts.clone();
    let mut order = vec![0u32; starts.last().copied().unwrap_or(0)];
    for (i, &l) in labels.iter().enumerate() {
        if l != NO_LABEL {
            let slot = &mut next[l as usize];
            order[*slot] = i as u32;
            *slot += 1;
        }
    }
    (order, starts)
}

impl Cells {
    /// Whether the surface around cell `i` runs along a plane of normal `normal`: the
    /// horizontal and vertical tangents over ±[`NORMAL_RADIUS_PX`] pixels (rounded down to
    /// whole cells, at least one) of the blurred depth both stay within
    /// [`MAX_NORMAL_DEVIATION_DEG`] of the plane, plus `noise · z²` along the normal (`z` the
    /// tangent's mean depth; `noise = κ_t c`, see `tangent_noise_allowance`). Tangents with an
    /// end outside the image or on invalid depth are not tested.
    fn runs_along(&self, i: usize, normal: &[f32; 3], max_sin: f32, noise: f32) -> bool {
        let z = self.smooth[i][2];
        // long enough that a crease's tangent (across the plane) still exceeds the allowance
        let crease_px = CREASE_MARGIN * noise * z / ((1.0 - max_sin) * 2.0 * self.pixel_pitch);
        let radius_px = crease_px.max(NORMAL_RADIUS_PX as f32);
        let r = ((radius_px / self.size as f32).round() as usize).max(1);
        let x = i % self.width;
        let tangent_ok = |a: usize, b: usize| {
            let (a, b) = (self.smooth[a], self.smooth[b]);
            if a[2] <= 0.0 || b[2] <= 0.0 {
                return true;
            }
            let t = sub(&b, &a);
            let z = 0.5 * (a[2] + b[2]);
            let bound = max_sin * dot(&t, &t).sqrt() + noise * z * z;
            dot(normal, &t).abs() <= bound
        };
        let horizontal = x < r || x + r >= self.width || tangent_ok(i - r, i + r);
        let up = r * self.width;
        horizontal && (i < up || i + up >= self.smooth.len() || tangent_ok(i - up, i + up))
    }

    /// The RANSAC inlier cells (indices into `cells`) whose local surface agrees with their
    /// least-squares plane ([`Self::runs_along`]): drops the strip of a neighbouring surface
    /// that falls inside the RANSAC band at a crease. Returns the kept inliers and their
    /// moments; `known` are the moments of `inliers` when the caller has them (they are
    /// reused, as are these when nothing is dropped: the same cells added in the same order
    /// give the same moments, bit for bit).
    fn normal_consistent(
        &self,
        cells: &[u32],
        inliers: Vec<usize>,
        known: Option<Moments>,
        noise: f32,
    ) -> (Vec<usize>, Moments) {
        let moments =
            known.unwrap_or_else(|| self.moments_of(inliers.iter().map(|&k| cells[k] as usize)));
        let Some(fit) = moments.stats().fit() else {
            return (inliers, moments);
        };
        let normal = fit.plane.normal.map(|c| c as f32);
        let normal = [normal.x, normal.y, normal.z];
        let max_sin = MAX_NORMAL_DEVIATION_DEG.to_radians().sin();
        let count = inliers.len();
        let kept: Vec<usize> = inliers
            .into_iter()
            .filter(|&k| self.runs_along(cells[k] as usize, &normal, max_sin, noise))
            .collect();
        if kept.len() == count {
            return (kept, moments);
        }
        let moments = self.moments_of(kept.iter().map(|&k| cells[k] as usize));
        (kept, moments)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ransac_rejects_outliers() {
        let mut points: Vec<[f32; 3]> = (0..400)
            .map(|k| [(k % 20) as f32 * 0.05, (k / 20) as f32 * 0.05, 2.0])
            .collect();
        points.extend((0..40).map(|k| [k as f32 * 0.02, 0.3, 2.5]));
        let weights = vec![1; points.len()];
        let initial = Moments::of(points.iter()).stats().fit();
        let initial = initial.map(|f| PlaneF32::of(&f.plane));
        let inliers = ransac_inliers(&points, &weights, initial, 0.025, 3);
        assert_eq!(inliers.len(), 400);
        assert!(inliers.iter().all(|&k| k < 400));
    }
}
