//! Gravity as a measurement: the direction "down" in some frame with an angular standard
//! deviation, from an accelerometer or from ground truth (ours; the orientation-sensor future
//! work of [RAS19] §6 and [ACC22] §VII).
//!
//! An accelerometer at rest measures the specific force, `+9.81 m/s²` *upward*, so
//! [`Gravity::from_specific_force`] negates it. On a moving camera the sample also holds the
//! camera's own acceleration; [`GravityMean`] drops samples whose magnitude is further than
//! [`MAX_MOTION_ACCELERATION`] from `g` (dominated by motion) and averages the rest as unit
//! vectors in one frame.
//!
//! The σ of a mean is the root mean square of its samples' σ, **not** divided by `√n`: over
//! a window of half a second a hand-held camera's acceleration is one correlated motion, not
//! independent noise, and a sensor tilt in its mount (a Kinect's accelerometer sits about 3°
//! off its camera) is a bias that no averaging removes. A map's gravity built from thousands
//! of frames keeps the σ of one sample for the same reason.
//!
//! How the localizer uses a gravity pair (local map in the query camera's frame, global map
//! in the map frame) is in [`crate::localize`]: the tilt of a plane (its normal's angle to
//! down) does not depend on the yaw, so a candidate pair must keep it, and a pose must turn
//! the local down onto the global one.

use nalgebra::{Unit, UnitQuaternion, UnitVector3, Vector3};

use crate::config::GravityConfig;
use crate::geometry::Pose;

/// Standard gravity in m/s².
pub const STANDARD_GRAVITY: f64 = 9.806_65;

/// A sample whose magnitude differs from [`STANDARD_GRAVITY`] by more than this (m/s²) is
/// dominated by the sensor's own acceleration and is not a gravity measurement (about 0.1 g;
/// a hand-held camera's typical acceleration stays below it, a brisk swing does not).
pub const MAX_MOTION_ACCELERATION: f64 = 1.0;

/// One accelerometer reading: the specific force in the sensor's frame (m/s², `+g` upward at
/// rest), as TUM RGB-D's `accelerometer.txt` stores it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelerometerSample {
    /// Time stamp in seconds.
    pub timestamp: f64,
    /// Specific force in m/s².
    pub specific_force: Vector3<f64>,
}

/// The direction of gravity in one frame and its angular uncertainty.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gravity {
    /// Unit vector pointing down.
    pub down: UnitVector3<f64>,
    /// Angular standard deviation of `down` in radians.
    pub sigma_rad: f64,
}

impl Gravity {
    /// Gravity along `down` (any length > 0), `None` for a zero or non-finite vector or a
    /// σ that is negative or not finite.
    pub fn new(down: Vector3<f64>, sigma_rad: f64) -> Option<Self> {
        let finite = down.iter().all(|v| v.is_finite());
        if !(sigma_rad.is_finite() && sigma_rad >= 0.0 && finite) {
            return None;
        }
        Unit::try_new(down, 1e-12).map(|down| Self { down, sigma_rad })
    }

    /// Gravity from an accelerometer's specific force `f` (m/s², upward at rest).
    pub fn from_specific_force(f: &Vector3<f64>, sigma_rad: f64) -> Option<Self> {
        Self::new(-f, sigma_rad)
    }

    /// The same measurement in frame `b`, given in frame `a` (`t_b_a` maps `a` to `b`).
    pub fn transformed(&self, t_b_a: &Pose) -> Self {
        Self {
            down: t_b_a.rotation * self.down,
            sigma_rad: self.sigma_rad,
        }
    }

    /// The tilt of `direction`: its angle in radians to down, in `[0, π]`.
    pub fn tilt(&self, direction: &Vector3<f64>) -> f64 {
        angle(&self.down, direction)
    }
}

/// The angle in radians between two directions (any length > 0), robust near 0 and π.
pub fn angle(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

/// Gravity measured in a local map (query camera frame) and in the global map (map frame),
/// with the tolerances of the tests that use them ([`GravityConfig`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GravityPrior {
    /// Down in the local map's frame.
    pub local: Gravity,
    /// Down in the global map's frame.
    pub global: Gravity,
    /// σ of a segment normal in radians.
    pub normal_sigma_rad: f64,
    /// Tests accept differences up to this many combined σ.
    pub max_sigmas: f64,
}

impl GravityPrior {
    /// The prior of two measurements under `config`.
    pub fn new(local: Gravity, global: Gravity, config: &GravityConfig) -> Self {
        Self {
            local,
            global,
            normal_sigma_rad: config.normal_sigma_deg.to_radians(),
            max_sigmas: config.max_sigmas,
        }
    }

    /// Variance (rad²) of the two gravity measurements together.
    fn gravity_variance(&self) -> f64 {
        self.local.sigma_rad.powi(2) + self.global.sigma_rad.powi(2)
    }

    /// Largest tilt difference in radians of a matched pair: each tilt carries its normal's
    /// and its gravity's error.
    pub fn max_tilt_difference(&self) -> f64 {
        self.max_sigmas * (self.gravity_variance() + 2.0 * self.normal_sigma_rad.powi(2)).sqrt()
    }

    /// Whether a local normal and a global normal can be the same surface: the same tilt.
    pub fn tilts_agree(&self, local_normal: &Vector3<f64>, global_normal: &Vector3<f64>) -> bool {
        (self.local.tilt(local_normal) - self.global.tilt(global_normal)).abs()
            <= self.max_tilt_difference()
    }

    /// Largest angle in radians between `R · down_local` and `down_global` for a rotation
    /// solved from noisy normals (each of the normal's σ).
    pub fn max_rotation_error(&self) -> f64 {
        self.max_sigmas * (self.gravity_variance() + self.normal_sigma_rad.powi(2)).sqrt()
    }

    /// The angle in radians between the local down turned by `r_global_local` and the
    /// global down.
    pub fn rotation_error(&self, r_global_local: &UnitQuaternion<f64>) -> f64 {
        angle(&(r_global_local * self.local.down), &self.global.down)
    }

    /// Whether `r_global_local` turns the local down onto the global one.
    pub fn rotation_agrees(&self, r_global_local: &UnitQuaternion<f64>) -> bool {
        self.rotation_error(r_global_local) <= self.max_rotation_error()
    }

    /// Weight of the gravity pair relative to one normal pair in a rotation fit: the ratio of
    /// their variances (Wahba's problem with weights `1/σ²`), at most [`MAX_GRAVITY_WEIGHT`].
    pub fn weight(&self) -> f64 {
        let variance = self.gravity_variance();
        if variance > 0.0 {
            (self.normal_sigma_rad.powi(2) / variance).min(MAX_GRAVITY_WEIGHT)
        } else {
            MAX_GRAVITY_WEIGHT
        }
    }
}

/// Gravity never outweighs this many normal pairs in a rotation fit (an exact gravity would
/// otherwise make the fit ignore the planes' own tilt).
pub const MAX_GRAVITY_WEIGHT: f64 = 10.0;

/// The mean of gravity samples taken in several frames, in one common frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GravityMean {
    sum: Vector3<f64>,
    sigma_sq_sum: f64,
    used: usize,
    dropped: usize,
}

impl GravityMean {
    /// Adds a specific-force sample `f_frame` (m/s²) measured in a frame whose pose in the
    /// common frame is `t_common_frame`; dropped when its magnitude says the sensor was
    /// accelerating (see the module doc).
    pub fn add_specific_force(
        &mut self,
        f_frame: &Vector3<f64>,
        sigma_rad: f64,
        t_common_frame: &Pose,
    ) {
        let moving = (f_frame.norm() - STANDARD_GRAVITY).abs() > MAX_MOTION_ACCELERATION;
        match Gravity::from_specific_force(f_frame, sigma_rad) {
            Some(g) if !moving => self.add(&g.transformed(t_common_frame)),
            _ => self.dropped += 1,
        }
    }

    /// Adds a direction already known to be gravity, given in the common frame.
    pub fn add(&mut self, g_common: &Gravity) {
        self.sum += g_common.down.into_inner();
        self.sigma_sq_sum += g_common.sigma_rad * g_common.sigma_rad;
        self.used += 1;
    }

    /// Samples averaged.
    pub fn used(&self) -> usize {
        self.used
    }

    /// Samples dropped as accelerating or invalid.
    pub fn dropped(&self) -> usize {
        self.dropped
    }

    /// The mean direction with the RMS σ of its samples, `None` without samples (or when
    /// they cancel out).
    pub fn mean(&self) -> Option<Gravity> {
        if self.used == 0 {
            return None;
        }
        Gravity::new(self.sum, (self.sigma_sq_sum / self.used as f64).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn pose(axis: Vector3<f64>, angle: f64) -> Pose {
        Pose::from_parts(
            Translation3::new(1.0, 2.0, 3.0),
            UnitQuaternion::from_scaled_axis(axis * angle),
        )
    }

    #[test]
    fn specific_force_points_up_and_gravity_down() {
        let g = Gravity::from_specific_force(&Vector3::new(0.0, 0.0, STANDARD_GRAVITY), 0.01)
            .expect("valid");
        assert!((g.down.into_inner() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        assert!(Gravity::new(Vector3::zeros(), 0.01).is_none());
        assert!(Gravity::new(Vector3::new(f64::NAN, 0.0, 1.0), 0.01).is_none());
        assert!(Gravity::new(Vector3::z(), -1.0).is_none());
    }

    #[test]
    fn tilt_does_not_change_with_a_rotation_about_down() {
        let g = Gravity::new(-Vector3::z(), 0.0).expect("valid");
        let wall = Vector3::new(1.0, 0.0, 0.0);
        let yawed = pose(Vector3::z(), 1.1);
        let moved = g.transformed(&yawed);
        let tilt = g.tilt(&wall);
        assert!((moved.tilt(&(yawed.rotation * wall)) - tilt).abs() < 1e-12);
        assert!((tilt - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((g.tilt(&Vector3::z()) - std::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn mean_rotates_samples_into_the_common_frame_and_drops_accelerating_ones() {
        let t_world_cam = pose(Vector3::new(1.0, 0.3, 0.0).normalize(), 0.7);
        let f_world = Vector3::new(0.0, 0.0, STANDARD_GRAVITY);
        let f_cam = t_world_cam.rotation.inverse() * f_world;
        let mut mean = GravityMean::default();
        mean.add_specific_force(&f_cam, 0.02, &t_world_cam);
        mean.add_specific_force(&(f_cam * 1.3), 0.02, &t_world_cam);
        mean.add_specific_force(&f_cam, 0.04, &t_world_cam);
        assert_eq!((mean.used(), mean.dropped()), (2, 1));
        let g = mean.mean().expect("two samples");
        assert!(angle(&g.down, &-Vector3::z()) < 1e-9);
        assert!((g.sigma_rad - (0.001f64).sqrt()).abs() < 1e-12);
        assert!(GravityMean::default().mean().is_none());
    }

    #[test]
    fn prior_accepts_a_yaw_and_rejects_a_tilt() {
        let global = Gravity::new(-Vector3::z(), 1f64.to_radians()).expect("valid");
        let t_global_local = pose(Vector3::new(0.2, 1.0, 0.1).normalize(), 0.9);
        let local = global.transformed(&t_global_local.inverse());
        let prior = GravityPrior::new(local, global, &GravityConfig::default());
        let yaw = UnitQuaternion::from_scaled_axis(Vector3::z() * 2.0);
        assert!(prior.rotation_agrees(&(yaw * t_global_local.rotation)));
        let tilt = UnitQuaternion::from_scaled_axis(Vector3::x() * 0.3);
        assert!(!prior.rotation_agrees(&(tilt * t_global_local.rotation)));
        let wall_global = Vector3::new(0.0, 1.0, 0.0);
        let wall_local = t_global_local.rotation.inverse() * wall_global;
        assert!(prior.tilts_agree(&wall_local, &wall_global));
        assert!(!prior.tilts_agree(&wall_local, &Vector3::z()));
        // 2° normals and 1° + 1° gravity: variance ratio 4 / 2
        assert!((prior.weight() - 2.0).abs() < 1e-9);
    }
}
