//! Drifting odometry made by noising relative motions, \[JAM16\] §6 eq. 44:
//! `O_{i+1} = O_i · T̃_{i,i+1}` with `T̃_{i,i+1} = T_i⁻¹ T_{i+1} · exp(ξ)`,
//! `ξ = (υ, ω) ~ N(0, diag(σ_t² I, σ_r² I))` drawn independently per step, and `O_0 = T_0`.
//! The paper noises the differences without naming a distribution; a right-multiplied
//! Gaussian in se(3) is the usual reading.

use nalgebra::Vector6;
use planeloc::geometry::se3_exp;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::trajectory::TimedPose;

/// Per-step standard deviations of the relative-motion noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drift {
    /// Translation σ per step, metres.
    pub sigma_translation: f64,
    /// Rotation σ per step, radians.
    pub sigma_rotation: f64,
}

/// The odometry trajectory for ground truth `truth` (eq. 44); same time stamps.
pub fn drifting_odometry<R: Rng>(
    truth: &[TimedPose],
    drift: &Drift,
    rng: &mut R,
) -> Vec<TimedPose> {
    let mut out: Vec<TimedPose> = Vec::with_capacity(truth.len());
    for (i, sample) in truth.iter().enumerate() {
        let t_world_cam = match (i.checked_sub(1).and_then(|j| truth.get(j)), out.last()) {
            (Some(prev_truth), Some(prev_odo)) => {
                let relative = prev_truth.t_world_cam.inverse() * sample.t_world_cam;
                let xi = Vector6::from_fn(|k, _| {
                    let n: f64 = StandardNormal.sample(rng);
                    n * if k < 3 {
                        drift.sigma_translation
                    } else {
                        drift.sigma_rotation
                    }
                });
                prev_odo.t_world_cam * relative * se3_exp(&xi)
            }
            _ => sample.t_world_cam,
        };
        out.push(TimedPose {
            timestamp: sample.timestamp,
            t_world_cam,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};
    use planeloc::{Pose, PoseDifference};
    use rand::SeedableRng;

    fn straight_line(n: usize) -> Vec<TimedPose> {
        (0..n)
            .map(|i| TimedPose {
                timestamp: i as f64 / 30.0,
                t_world_cam: Pose::from_parts(
                    Translation3::new(0.01 * i as f64, 0.0, 1.0),
                    UnitQuaternion::from_euler_angles(0.0, 0.0, 0.002 * i as f64),
                ),
            })
            .collect()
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
