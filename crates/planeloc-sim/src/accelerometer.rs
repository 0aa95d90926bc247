//! A simulated accelerometer on the camera: the specific force of the camera's motion and of
//! gravity in the camera frame, with a constant bias and white noise, as `accelerometer.txt`
//! of a TUM RGB-D sequence stores it ([`planeloc::gravity`]).
//!
//! The worlds have `z` up, so at rest the camera measures `R_world_camᵀ (0, 0, +g)`. The
//! motion's acceleration is the second central difference of the ground-truth positions at the
//! frame rate (zero at the first and last frame). Noise, both as angles of the measured
//! direction: a **bias**, one constant vector of length `g · tan(bias)` in a random direction
//! per seed (a sensor mounted slightly off its camera, or an offset), and **white noise** with
//! per-axis σ `g · σ / √2`, so that its component across the true direction has an RMS angle
//! of σ.

use nalgebra::Vector3;
use planeloc::gravity::{AccelerometerSample, STANDARD_GRAVITY};
use planeloc::trajectory::StampedPose;
use rand::Rng;
use rand_distr::{Distribution, Normal, UnitSphere};

/// The accelerometer's errors, as angles of the measured direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelerometerNoise {
    /// RMS angle in degrees of the white noise.
    pub sigma_deg: f64,
    /// Angle in degrees of the constant bias.
    pub bias_deg: f64,
}

impl AccelerometerNoise {
    /// A consumer-grade IMU after calibration: 1° white noise and a 0.5° bias.
    pub const TYPICAL: Self = Self {
        sigma_deg: 1.0,
        bias_deg: 0.5,
    };
}

/// One sample per pose of `truth` (see the module doc), drawing the bias and the noise from
/// `rng`.
pub fn accelerometer_samples(
    truth: &[StampedPose],
    noise: &AccelerometerNoise,
    rng: &mut impl Rng,
) -> Vec<AccelerometerSample> {
    let up = Vector3::new(0.0, 0.0, STANDARD_GRAVITY);
    let direction: [f64; 3] = UnitSphere.sample(rng);
    let bias = Vector3::from(direction) * STANDARD_GRAVITY * noise.bias_deg.to_radians().tan();
    let per_axis = STANDARD_GRAVITY * noise.sigma_deg.to_radians() / std::f64::consts::SQRT_2;
    let white = Normal::new(0.0, per_axis.max(0.0)).ok();
    let position = |i: usize| truth[i].t_world_cam.translation.vector;
    (0..truth.len())
        .map(|i| {
            let acceleration = if i > 0 && i + 1 < truth.len() {
                let dt = (truth[i + 1].timestamp - truth[i - 1].timestamp) / 2.0;
                (position(i + 1) - 2.0 * position(i) + position(i - 1)) / (dt * dt)
            } else {
                Vector3::zeros()
            };
            let mut draw = || white.map_or(0.0, |n| n.sample(rng));
            let white = Vector3::new(draw(), draw(), draw());
            let f_cam = truth[i].t_world_cam.rotation.inverse() * (acceleration + up);
            AccelerometerSample {
                timestamp: truth[i].timestamp,
                specific_force: f_cam + bias + white,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use planeloc::Pose;
    use planeloc::gravity::angle;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn still(n: usize) -> Vec<StampedPose> {
        (0..n)
            .map(|i| StampedPose {
                timestamp: i as f64 / 30.0,
                t_world_cam: Pose::rotation(Vector3::new(0.4, 0.0, 0.0)),
            })
            .collect()
    }

    #[test]
    fn a_still_camera_measures_up_within_the_stated_angles() {
        let truth = still(4000);
        let noise = AccelerometerNoise {
            sigma_deg: 1.0,
            bias_deg: 0.0,
        };
        let samples = accelerometer_samples(&truth, &noise, &mut ChaCha8Rng::seed_from_u64(3));
        let up_cam = truth[0].t_world_cam.rotation.inverse() * Vector3::z();
        let angles: Vec<f64> = samples
            .iter()
            .map(|s| angle(&s.specific_force, &up_cam).to_degrees())
            .collect();
        let rms = (angles.iter().map(|a| a * a).sum::<f64>() / angles.len() as f64).sqrt();
        // RMS of 4000 draws of a 1° angle: within a few per cent of 1°
        assert!((rms - 1.0).abs() < 0.05, "RMS angle {rms}°");
        let biased = AccelerometerNoise {
            sigma_deg: 0.0,
            bias_deg: 2.0,
        };
        let samples = accelerometer_samples(&truth, &biased, &mut ChaCha8Rng::seed_from_u64(3));
        let tilt = angle(&samples[7].specific_force, &up_cam).to_degrees();
        // a 2° bias in a random direction tilts by at most 2°, at least 0 (along the axis)
        assert!(tilt <= 2.0 + 1e-9, "{tilt}°");
        let norm = samples[7].specific_force.norm();
        assert!((norm - STANDARD_GRAVITY).abs() < 0.35, "{norm}");
    }

    #[test]
    fn motion_adds_its_acceleration() {
        // x = t² / 2 · a with a = 2 m/s²: the camera (identity rotation) measures (2, 0, g)
        let truth: Vec<StampedPose> = (0..10)
            .map(|i| {
                let t = i as f64 / 30.0;
                StampedPose {
                    timestamp: t,
                    t_world_cam: Pose::translation(t * t, 0.0, 0.0),
                }
            })
            .collect();
        let none = AccelerometerNoise {
            sigma_deg: 0.0,
            bias_deg: 0.0,
        };
        let samples = accelerometer_samples(&truth, &none, &mut ChaCha8Rng::seed_from_u64(1));
        let f = samples[5].specific_force;
        assert!(
            (f - Vector3::new(2.0, 0.0, STANDARD_GRAVITY)).norm() < 1e-9,
            "{f}"
        );
    }
}
