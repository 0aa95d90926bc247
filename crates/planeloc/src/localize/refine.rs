//! Refinement of a recognized pose against the global map's points (ours, not in the papers;
//! [RAS19] §4.5 and [ACC22] §V-B report the density maximum, or a re-estimate from the
//! matched segments' planes, as it is).
//!
//! The density maximum `x*` is one hypothesis of a triplet (or a kernel-weighted mode of a
//! few), so its error is that of three planes: on the real redkitchen windows 2–24 cm and
//! 0.5–4.5°. Point-to-plane ICP uses every matched surface at once:
//! - samples: every `sample_stride`-th point of each local segment, with its segment's normal,
//!   thinned evenly to at most `max_samples` in all (a simulated 45-frame local map holds
//!   65–86 thousand samples at stride 4 and took 1.7 s to refine; the real redkitchen windows
//!   of 15 frames hold 6–11 thousand and are not thinned);
//! - pairs: each moved sample with its nearest global map point within a reach that shrinks
//!   from 3 × `max_distance` to `max_distance` over the iterations, kept
//!   when the two segments' normals agree within `max_normal_angle_deg` (so a point near an
//!   edge does not pull toward the neighbouring surface);
//! - convergence: once a step `‖ξ‖` falls below [`CONVERGED_STEP`] (1 mm and 0.06°, a tenth
//!   of a Kinect's depth noise at 2 m and a sixteenth of the answers' mean error on the real
//!   redkitchen windows) the reach jumps to `max_distance`, and the iterations end at the
//!   first such step there. From a density maximum the pose settles in one or two steps;
//!   before this rule the reach shrank through all 15 iterations, each a nearest-neighbour
//!   search of every sample: on the simulated workshop query of `benches/localize_workshop.rs`
//!   (planeloc-sim, frame 768) the refinement of `x*` took 200 ms of a 340 ms localization,
//!   every step after the second was 6–26 µm, and another maximum crept 0.2–0.4 mm per step
//!   along its least constrained direction. Now they take 3 and 4 iterations;
//! - residual `r = n_gᵀ (T p − q)` with `n_g` the map point's segment normal, Cauchy weights
//!   `1 / (1 + (r/s)²)` (`s = robust_scale`), Gauss–Newton on the right perturbation
//!   `T ← T exp(ξ)`, `ξ = (υ, ω)` (translation first, the convention of the reported
//!   covariance): `∂r/∂υ = m`, `∂r/∂ω = p × m`, `m = Rᵀ n_g`, with a small Levenberg damping
//!   so that a direction no plane constrains stays where the density put it.
//!
//! Covariance of the refined pose (the [`Localization::Recognized`] covariance): the points
//! of one segment share its plane's error, so they are not independent measurements; each
//! matched segment counts as one, with the mean information `H_i / n_i` of its `n_i` pairs,
//! scaled by the robust residual variance `σ² = Σ w r² / Σ w`, and the density's covariance
//! at `x*` is the prior: `Σ = (Σ_i H_i / (n_i σ²) + Σ_kde⁻¹)⁻¹`. A direction that no plane
//! constrains keeps the density's spread instead of a falsely small value.
//!
//! [`Localization::Recognized`]: super::Localization::Recognized

use nalgebra::{Matrix6, Point3, Vector3, Vector6};
use rayon::prelude::*;

use crate::config::PoseRefineConfig;
use crate::geometry::{Pose, se3_exp};
use crate::map::LocalizationMap;

use super::checks::{FitnessIndex, sample_stride};

/// Relative Levenberg damping of the normal equations (times their mean diagonal).
const DAMPING: f64 = 1e-6;
/// The first iteration pairs points up to this many times `max_distance` apart; the reach
/// shrinks linearly to `max_distance` by the last, so a start a few decimetres off still
/// finds its surfaces while the final pairs stay local.
const START_REACH: f64 = 3.0;
/// A step `‖ξ‖` below this (m and rad) counts as converged: the reach jumps to
/// `max_distance`, and a converged step at that reach ends the iterations (module doc).
const CONVERGED_STEP: f64 = 1e-3;

/// A refined pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Refinement {
    /// The refined `t_global_local`.
    pub t_global_local: Pose,
    /// Information of `ξ` around it from the matched segments (see the module doc), without
    /// the density's prior.
    pub information: Matrix6<f64>,
    /// Point pairs in the last iteration.
    pub pairs: usize,
    /// Robust RMS point-to-plane residual in metres.
    pub rms: f64,
}

impl Refinement {
    /// `(information + prior⁻¹)⁻¹`: the covariance of `ξ` with `prior` (the density's
    /// covariance at `x*`) as the prior; `prior` itself when the sum is singular.
    pub fn covariance(&self, prior: &Matrix6<f64>) -> Matrix6<f64> {
        prior
            .try_inverse()
            .and_then(|p| (self.information + p).try_inverse())
            .unwrap_or(*prior)
    }
}

/// One local sample: a point and its segment's normal (local frame), and the segment.
#[derive(Debug, Clone, Copy)]
struct Sample {
    point: Point3<f64>,
    normal: Vector3<f64>,
    segment: usize,
}

/// Sums of one segment's pairs in one iteration.
#[derive(Debug, Clone, Copy)]
struct Sums {
    hessian: Matrix6<f64>,
    gradient: Vector6<f64>,
    weighted_squares: f64,
    weights: f64,
    pairs: usize,
}

impl Default for Sums {
    fn default() -> Self {
        Self {
            hessian: Matrix6::zeros(),
            gradient: Vector6::zeros(),
            weighted_squares: 0.0,
            weights: 0.0,
            pairs: 0,
        }
    }
}

/// Refines `initial` (`t_global_local`) by point-to-plane ICP of `local`'s points against
/// `index` (module doc); `None` when no pair is found.
pub fn refine_pose(
    local: &LocalizationMap,
    index: &FitnessIndex,
    initial: &Pose,
    config: &PoseRefineConfig,
) -> Option<Refinement> {
    let points: usize = local.segments.iter().map(|s| s.segment.points.len()).sum();
    let stride = sample_stride(points, config.sample_stride, config.max_samples);
    let samples: Vec<Sample> = local
        .segments
        .iter()
        .enumerate()
        .flat_map(|(segment, s)| {
            let normal = s.segment.plane.normal.into_inner();
            s.segment
                .points
                .iter()
                .step_by(stride)
                .map(move |&point| Sample {
                    point,
                    normal,
                    segment,
                })
        })
        .collect();
    let segments = local.segments.len();
    let iterations = config.max_iterations.max(1);
    let mut pose = *initial;
    let mut last = None;
    let mut converged = false;
    for k in 0..iterations {
        // the pair distance shrinks from START_REACH × max_distance to max_distance, at
        // once when a step has converged
        let progress = if converged {
            1.0
        } else {
            k as f64 / (iterations - 1).max(1) as f64
        };
        let reach = config.max_distance * (START_REACH - (START_REACH - 1.0) * progress);
        let sums = segment_sums(&samples, segments, index, &pose, reach, config);
        let total = sums.iter().fold(Sums::default(), |a, b| Sums {
            hessian: a.hessian + b.hessian,
            gradient: a.gradient + b.gradient,
            weighted_squares: a.weighted_squares + b.weighted_squares,
            weights: a.weights + b.weights,
            pairs: a.pairs + b.pairs,
        });
        if total.pairs < 6 {
            return None;
        }
        let damping = DAMPING * total.hessian.trace() / 6.0;
        let step = (total.hessian + Matrix6::identity() * damping)
            .cholesky()?
            .solve(&(-total.gradient));
        last = Some(sums);
        if !step.iter().all(|v| v.is_finite()) {
            return None;
        }
        pose *= se3_exp(&step);
        if step.norm() < CONVERGED_STEP {
            if progress >= 1.0 {
                break;
            }
            converged = true;
        }
    }
    let sums = segment_sums(
        &samples,
        segments,
        index,
        &pose,
        config.max_distance,
        config,
    );
    let sums = if sums.iter().any(|s| s.pairs > 0) {
        sums
    } else {
        last?
    };
    Some(summary(pose, &sums))
}

/// The refined pose with the segment-level information of its last pairs.
fn summary(pose: Pose, sums: &[Sums]) -> Refinement {
    let (weighted_squares, weights, pairs) = sums.iter().fold((0.0, 0.0, 0), |a, s| {
        (a.0 + s.weighted_squares, a.1 + s.weights, a.2 + s.pairs)
    });
    let variance = if weights > 0.0 {
        (weighted_squares / weights).max(f64::EPSILON)
    } else {
        f64::INFINITY
    };
    let information = sums
        .iter()
        .filter(|s| s.pairs > 0)
        .map(|s| s.hessian / (s.pairs as f64 * variance))
        .fold(Matrix6::zeros(), |a, h| a + h);
    Refinement {
        t_global_local: pose,
        information,
        pairs,
        rms: variance.sqrt(),
    }
}

/// Per local segment, the weighted normal equations of its pairs under `pose` (sequential
/// sums per segment, so the result is the same for any thread count).
fn segment_sums(
    samples: &[Sample],
    segments: usize,
    index: &FitnessIndex,
    pose: &Pose,
    reach: f64,
    config: &PoseRefineConfig,
) -> Vec<Sums> {
    let min_cos = config.max_normal_angle_deg.to_radians().cos();
    let scale_sq = config.robust_scale * config.robust_scale;
    let rotation_t = pose.rotation.inverse();
    let per_sample: Vec<Option<(usize, Vector6<f64>, f64)>> = samples
        .par_iter()
        .map(|s| {
            let moved = pose * s.point;
            let nearest = index.nearest(&moved, reach)?;
            if (pose.rotation * s.normal).dot(&nearest.normal) < min_cos {
                return None;
            }
            let residual = nearest.normal_offset;
            let m = rotation_t * nearest.normal;
            let mut jacobian = Vector6::zeros();
            jacobian.fixed_rows_mut::<3>(0).copy_from(&m);
            jacobian
                .fixed_rows_mut::<3>(3)
                .copy_from(&s.point.coords.cross(&m));
            Some((s.segment, jacobian, residual))
        })
        .collect();
    let mut sums = vec![Sums::default(); segments];
    for (segment, jacobian, residual) in per_sample.into_iter().flatten() {
        let Some(sum) = sums.get_mut(segment) else {
            continue;
        };
        let weight = 1.0 / (1.0 + residual * residual / scale_sq);
        sum.hessian += jacobian * jacobian.transpose() * weight;
        sum.gradient += jacobian * (weight * residual);
        sum.weighted_squares += weight * residual * residual;
        sum.weights += weight;
        sum.pairs += 1;
    }
    sums
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::se3_log;
    use crate::map::MapSegment;
    use crate::map::test_support::rectangle;

    /// A room corner (floor and two walls, 2 m × 2 m, 5 cm point spacing) as a map.
    fn corner() -> LocalizationMap {
        let o = Point3::origin();
        let eye = Point3::new(1.0, 1.0, 1.0);
        let (x, y, z) = (Vector3::x(), Vector3::y(), Vector3::z());
        let segments = vec![
            rectangle(o, x, y, 2.0, 2.0, 0.05, eye, 0),
            rectangle(o, x, z, 2.0, 2.0, 0.05, eye, 1),
            rectangle(o, y, z, 2.0, 2.0, 0.05, eye, 2),
        ];
        LocalizationMap {
            segments: segments
                .into_iter()
                .enumerate()
                .map(|(i, segment)| MapSegment {
                    id: i as u32,
                    segment,
                    views: Vec::new(),
                })
                .collect(),
            gravity: None,
        }
    }

    #[test]
    fn a_perturbed_pose_returns_to_the_truth() {
        let global = corner();
        let index = FitnessIndex::of_map(&global);
        // the local map is the global one seen from `truth`: points in the local frame
        let truth = Pose::new(Vector3::new(0.3, -0.2, 0.1), Vector3::new(0.05, -0.1, 0.2));
        let local = global.transformed(&truth.inverse());
        let start = truth * se3_exp(&Vector6::new(0.04, -0.03, 0.05, 0.02, -0.015, 0.01));
        let refined =
            refine_pose(&local, &index, &start, &PoseRefineConfig::default()).expect("pairs");
        let error = se3_log(&(truth.inverse() * refined.t_global_local)).norm();
        assert!(error < 1e-4, "error {error}");
        assert!(refined.rms < 1e-3, "rms {}", refined.rms);
        // three orthogonal planes constrain every direction
        let eigen = refined.information.symmetric_eigenvalues();
        assert!(eigen.min() > 0.0, "{eigen:?}");
    }

    #[test]
    fn a_direction_no_plane_fixes_keeps_the_prior() {
        // floor and one wall: the translation along the wall (x) is free
        let mut global = corner();
        global.segments.truncate(2);
        let index = FitnessIndex::of_map(&global);
        let start = Pose::translation(0.2, 0.03, -0.02);
        let refined =
            refine_pose(&global, &index, &start, &PoseRefineConfig::default()).expect("pairs");
        let moved = refined.t_global_local.translation.vector;
        assert!((moved.x - 0.2).abs() < 1e-3, "free x moved to {}", moved.x);
        assert!(moved.y.abs() < 1e-3 && moved.z.abs() < 1e-3, "{moved:?}");
        let prior = Matrix6::identity() * 0.01;
        let covariance = refined.covariance(&prior);
        // x keeps (almost all of) the prior's variance, y and z are far below it
        assert!(covariance[(0, 0)] > 0.9 * 0.01, "{}", covariance[(0, 0)]);
        assert!(covariance[(1, 1)] < 0.1 * 0.01 && covariance[(2, 2)] < 0.1 * 0.01);
    }
}
