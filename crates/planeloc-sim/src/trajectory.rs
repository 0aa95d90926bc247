//! Smooth, hand-held-like camera trajectories.
//!
//! A trajectory is a closed loop of keyframes (camera position and a look-at target),
//! interpolated with a periodic uniform Catmull–Rom spline (C¹, so velocity is continuous),
//! and traversed in `period` seconds; frames are sampled at a fixed rate (30 Hz by default),
//! so any number of frames can be asked for (the loop repeats). On top of the spline sits a
//! "hand shake": a few sinusoids per axis in position (≈ 1–2 cm) and orientation (≈ 1°)
//! whose frequencies and phases come from the world's seed. The camera frame is x right,
//! y down, z forward ([`planeloc::camera`]); the world frame has z up.

use std::f64::consts::TAU;

use nalgebra::{Matrix3, Point3, Rotation3, UnitQuaternion, Vector3};
use planeloc::Pose;
use planeloc::geometry::so3_exp;
use planeloc::trajectory::StampedPose;
use rand::Rng;

/// A spline control point: where the camera is and what it looks at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Keyframe {
    /// Camera centre in the world frame.
    pub position: Point3<f64>,
    /// Point the optical axis goes through.
    pub target: Point3<f64>,
}

/// Sinusoidal hand shake: `Σ a sin(2π f t + φ)` per axis.
#[derive(Debug, Clone, PartialEq)]
pub struct HandShake {
    /// `(amplitude, frequency Hz, phase)` terms for x, y, z of the position (metres).
    pub position: [Vec<(f64, f64, f64)>; 3],
    /// The same for a rotation vector in the camera frame (radians).
    pub rotation: [Vec<(f64, f64, f64)>; 3],
}

impl HandShake {
    /// No shake.
    pub fn none() -> Self {
        Self {
            position: Default::default(),
            rotation: Default::default(),
        }
    }

    /// Random shake with the given total amplitudes (metres, radians), two terms per axis.
    pub fn random<R: Rng>(rng: &mut R, position_amplitude: f64, rotation_amplitude: f64) -> Self {
        let mut terms = |amplitude: f64| -> [Vec<(f64, f64, f64)>; 3] {
            std::array::from_fn(|_| {
                (0..2)
                    .map(|_| {
                        (
                            amplitude * rng.random_range(0.3..0.7),
                            rng.random_range(0.15..1.2),
                            rng.random_range(0.0..TAU),
                        )
                    })
                    .collect()
            })
        };
        let position = terms(position_amplitude);
        let rotation = terms(rotation_amplitude);
        Self { position, rotation }
    }

    fn eval(terms: &[Vec<(f64, f64, f64)>; 3], t: f64) -> Vector3<f64> {
        Vector3::from_fn(|i, _| {
            terms[i]
                .iter()
                .map(|(a, f, phi)| a * (TAU * f * t + phi).sin())
                .sum()
        })
    }
}

/// A named, closed camera path.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectorySpec {
    /// Name (`map`, `query`, ...).
    pub name: String,
    /// What it is for, one line.
    pub description: String,
    /// Control points of the closed loop (at least 4).
    pub keyframes: Vec<Keyframe>,
    /// Seconds for one loop.
    pub period: f64,
    /// Hand shake.
    pub shake: HandShake,
}

impl TrajectorySpec {
    /// The pose at time `t` seconds.
    pub fn pose_at(&self, t: f64) -> Pose {
        let n = self.keyframes.len();
        let s = (t / self.period).rem_euclid(1.0) * n as f64;
        let i = (s.floor() as usize).min(n.saturating_sub(1));
        let f = s - i as f64;
        let key = |k: usize| self.keyframes[(i + n + k - 1) % n];
        let ctrl = [key(0), key(1), key(2), key(3)];
        let position = catmull_rom(ctrl.map(|k| k.position.coords), f)
            + HandShake::eval(&self.shake.position, t);
        let target = catmull_rom(ctrl.map(|k| k.target.coords), f);
        let r_world_cam = look_at(&position, &target);
        let shake = so3_exp(&HandShake::eval(&self.shake.rotation, t));
        Pose::from_parts(position.into(), r_world_cam * shake)
    }

    /// `frames` poses sampled at `rate_hz`, starting at time 0.
    pub fn sample(&self, frames: usize, rate_hz: f64) -> Vec<StampedPose> {
        (0..frames)
            .map(|i| {
                let timestamp = i as f64 / rate_hz;
                StampedPose {
                    timestamp,
                    t_world_cam: self.pose_at(timestamp),
                }
            })
            .collect()
    }
}

/// Uniform Catmull–Rom between `p[1]` and `p[2]` at `f ∈ [0, 1)`.
fn catmull_rom(p: [Vector3<f64>; 4], f: f64) -> Vector3<f64> {
    let (f2, f3) = (f * f, f * f * f);
    0.5 * (p[1] * 2.0
        + (p[2] - p[0]) * f
        + (p[0] * 2.0 - p[1] * 5.0 + p[2] * 4.0 - p[3]) * f2
        + (p[1] * 3.0 - p[0] - p[2] * 3.0 + p[3]) * f3)
}

/// Camera orientation looking from `eye` at `target` with world z up (camera y down).
pub fn look_at(eye: &Vector3<f64>, target: &Vector3<f64>) -> UnitQuaternion<f64> {
    let forward = (target - eye)
        .try_normalize(1e-12)
        .unwrap_or_else(Vector3::x);
    let right = forward
        .cross(&Vector3::z())
        .try_normalize(1e-9)
        .unwrap_or_else(|| forward.cross(&Vector3::x()).normalize());
    let down = forward.cross(&right);
    let m = Matrix3::from_columns(&[right, down, forward]);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

/// Keyframes on an ellipse around `centre` (z = camera height), heading outwards rotated by
/// `heading_offset` radians and looking at a point `look_distance` ahead at height
/// `look_height`; `clockwise` reverses the direction of travel.
pub fn orbit(
    centre: Point3<f64>,
    radii: (f64, f64),
    heading_offset: f64,
    look: (f64, f64),
    clockwise: bool,
) -> Vec<Keyframe> {
    const N: usize = 12;
    let (look_distance, look_height) = look;
    (0..N)
        .map(|k| {
            let sign = if clockwise { -1.0 } else { 1.0 };
            let theta = sign * TAU * k as f64 / N as f64;
            let position = centre + Vector3::new(radii.0 * theta.cos(), radii.1 * theta.sin(), 0.0);
            let heading = theta + heading_offset;
            let mut target =
                position + Vector3::new(heading.cos(), heading.sin(), 0.0) * look_distance;
            target.z = look_height;
            Keyframe { position, target }
        })
        .collect()
}

/// Keyframes on a circle of radius `radius` around `target` at height `height`, all looking
/// at `target`.
pub fn orbit_looking_at(
    target: Point3<f64>,
    radius: f64,
    height: f64,
    clockwise: bool,
) -> Vec<Keyframe> {
    orbit(
        Point3::new(target.x, target.y, height),
        (radius, radius),
        0.0,
        (0.0, 0.0),
        clockwise,
    )
    .into_iter()
    .map(|k| Keyframe { target, ..k })
    .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn look_at_points_the_optical_axis_at_the_target() {
        let eye = Vector3::new(1.0, 2.0, 1.5);
        let target = Vector3::new(3.0, 1.0, 0.5);
        let q = look_at(&eye, &target);
        let axis = q * Vector3::z();
        assert!((axis - (target - eye).normalize()).norm() < 1e-12);
        // Camera y (down) has a negative world z component.
        assert!((q * Vector3::y()).z < 0.0);
    }

    #[test]
    fn motion_is_smooth_and_periodic() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let spec = TrajectorySpec {
            name: "t".into(),
            description: String::new(),
            keyframes: orbit(
                Point3::new(0.0, 0.0, 1.5),
                (1.5, 1.0),
                0.3,
                (3.0, 1.0),
                false,
            ),
            period: 40.0,
            shake: HandShake::random(&mut rng, 0.02, 0.02),
        };
        let poses = spec.sample(1300, 30.0);
        for w in poses.windows(2) {
            let step = planeloc::PoseDifference::between(&w[0].t_world_cam, &w[1].t_world_cam);
            assert!(
                step.upsilon_norm() < 0.03,
                "jump of {} m",
                step.upsilon_norm()
            );
            assert!(
                step.rotation_rad() < 0.05,
                "jump of {} rad",
                step.rotation_rad()
            );
        }
        let a = spec.pose_at(1.0);
        let b = TrajectorySpec {
            shake: HandShake::none(),
            ..spec.clone()
        }
        .pose_at(41.0);
        assert!(((a.translation.vector - b.translation.vector).norm()) < 0.05);
    }
}
