//! Timestamped camera poses and drifting odometry made by noising relative motions
//! ([JAM16] §6 eq. 44).
//!
//! Eq. 44: `O_{i+1} = O_i · T̃_{i,i+1}` with `T̃_{i,i+1} = T_i⁻¹ T_{i+1} · exp(ξ)`,
//! `ξ = (υ, ω) ~ N(0, diag(σ_t² I, σ_r² I))` drawn independently per step, and `O_0 = T_0`.
//! The paper noises the differences without naming a distribution; a right-multiplied
//! Gaussian in se(3) is the usual reading. One home for the model: the simulator's odometry,
//! the `localize --odometry drift` option and the [JAM16] experiment all call it.

use nalgebra::Vector6;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::geometry::{Pose, se3_exp};

/// A camera pose at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StampedPose {
    /// Time stamp in seconds.
    pub timestamp: f64,
    /// Camera-to-world transform.
    pub t_world_cam: Pose,
}

/// Per-step standard deviations of the relative-motion noise of eq. 44.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Drift {
    /// Translation σ per step, metres.
    pub sigma_translation: f64,
    /// Rotation σ per step, radians.
    pub sigma_rotation: f64,
}

impl Drift {
    /// A draw of `ξ = (υ, ω)`, translation first.
    fn sample<R: Rng>(&self, rng: &mut R) -> Vector6<f64> {
        Vector6::from_fn(|k, _| {
            let n: f64 = StandardNormal.sample(rng);
            n * if k < 3 {
                self.sigma_translation
            } else {
                self.sigma_rotation
            }
        })
    }
}

/// The noised relative motions `T̃_{i,i+1} = T_i⁻¹ T_{i+1} exp(ξ)` along `truth` (one fewer
/// than poses).
pub fn noised_steps<R: Rng>(truth: &[Pose], drift: &Drift, rng: &mut R) -> Vec<Pose> {
    truth
        .windows(2)
        .map(|w| w[0].inverse() * w[1] * se3_exp(&drift.sample(rng)))
        .collect()
}

/// Chains relative motions from `first`: `O_0 = first`, `O_{i+1} = O_i · step_i`.
pub fn integrate(first: &Pose, steps: &[Pose]) -> Vec<Pose> {
    let mut out = Vec::with_capacity(steps.len() + 1);
    out.push(*first);
    let mut current = *first;
    for step in steps {
        current *= step;
        out.push(current);
    }
    out
}

/// The odometry trajectory for ground truth `truth` (eq. 44), with the same time stamps.
pub fn drifting_odometry<R: Rng>(
    truth: &[StampedPose],
    drift: &Drift,
    rng: &mut R,
) -> Vec<StampedPose> {
    let Some(first) = truth.first() else {
        return Vec::new();
    };
    let poses: Vec<Pose> = truth.iter().map(|s| s.t_world_cam).collect();
    let steps = noised_steps(&poses, drift, rng);
    integrate(&first.t_world_cam, &steps)
        .into_iter()
        .zip(truth)
        .map(|(t_world_cam, sample)| StampedPose {
            timestamp: sample.timestamp,
            t_world_cam,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::PoseDifference;
    use nalgebra::{Translation3, UnitQuaternion};
    use rand::SeedableRng;

    fn straight_line(n: usize) -> Vec<StampedPose> {
        (0..n)
            .map(|i| StampedPose {
                timestamp: i as f64 / 30.0,
                t_world_cam: Pose::from_parts(
                    Translation3::new(0.01 * i as f64, 0.0, 1.0),
                    UnitQuaternion::from_euler_angles(0.0, 0.0, 0.002 * i as f64),
                ),
            })
            .collect()
    }

    #[test]
    fn steps_integrate_back_to_the_truth_without_noise() {
        let truth: Vec<Pose> = straight_line(20).iter().map(|s| s.t_world_cam).collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let steps = noised_steps(&truth, &Drift::default(), &mut rng);
        assert_eq!(steps.len(), 19);
        let back = integrate(&truth[0], &steps);
        for (a, b) in truth.iter().zip(&back) {
            assert!(PoseDifference::between(a, b).norm() < 1e-12);
        }
    }

    #[test]
    fn zero_drift_reproduces_truth_and_drift_grows() {
        let truth = straight_line(300);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let exact = drifting_odometry(
            &truth,
            &Drift {
                sigma_translation: 0.0,
                sigma_rotation: 0.0,
            },
            &mut rng,
        );
        for (a, b) in truth.iter().zip(&exact) {
            assert!(PoseDifference::between(&a.t_world_cam, &b.t_world_cam).norm() < 1e-9);
        }
        let drift = Drift {
            sigma_translation: 0.002,
            sigma_rotation: 0.001,
        };
        let noisy = drifting_odometry(&truth, &drift, &mut rng);
        let err =
            |i: usize| PoseDifference::between(&truth[i].t_world_cam, &noisy[i].t_world_cam).norm();
        assert!(err(0) < 1e-12);
        assert!(
            err(299) > err(10),
            "drift does not accumulate: {} vs {}",
            err(299),
            err(10)
        );
        // Relative motions stay close to the truth (noise is per step).
        let step = PoseDifference::between(
            &(truth[100].t_world_cam.inverse() * truth[101].t_world_cam),
            &(noisy[100].t_world_cam.inverse() * noisy[101].t_world_cam),
        );
        assert!(step.norm() < 0.02);
    }
}
