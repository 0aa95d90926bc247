//! Depth with uncertainty from the disparity map (step 9 of the [stereo pipeline](super);
//! [ACC22] §IV-A eq. 4–5, SPEC §5).
//!
//! 9. depth `z = f_x b/d` with `σ_z` ([ACC22] eq. 4) and the point covariance
//!    `diag(σ_xy², σ_xy², σ_z²)` (eq. 5) in [`DisparityMap`].
//!
//! # Deliberate differences from the paper
//! - eq. 4 as printed (`σ_d z/(f_x b)`) is not dimensionally a depth; we use first-order
//!   propagation of `z = f_x b/d`, `σ_z = σ_d z²/(f_x b)`, as the reference exporter does
//!   (SPEC §5).

use nalgebra::Matrix3;

use crate::camera::StereoRig;
use crate::frame::{DepthImage, Image};

/// Disparity of the left image with its uncertainty.
#[derive(Debug, Clone, PartialEq)]
pub struct DisparityMap {
    /// Disparity in pixels (sub-pixel), dense: inconsistent pixels are filled ([`super::fill`]).
    pub disparity: Image<f32>,
    /// Standard deviation `σ_d` of the disparity in pixels ([ACC22] eq. 3).
    pub sigma: Image<f32>,
    /// Whether the pixel passed the left–right check (`false`: filled).
    pub consistent: Image<bool>,
}

impl DisparityMap {
    /// Depth `z = f_x b/d` in metres; `0.0` where `d ≤ 0` (no reading).
    pub fn depth(&self, rig: &StereoRig) -> DepthImage {
        self.map_pixels(|d, _| depth_at(rig, d).unwrap_or(0.0))
    }

    /// Depth standard deviation `σ_z = σ_d z²/(f_x b)` in metres ([ACC22] eq. 4, module doc);
    /// `0.0` where there is no depth.
    pub fn depth_sigma(&self, rig: &StereoRig) -> Image<f32> {
        self.map_pixels(|d, s| depth_sigma_at(rig, d, s).unwrap_or(0.0))
    }

    /// Covariance `diag(σ_xy², σ_xy², σ_z²)` of the 3-D point at pixel `(x, y)` in the camera
    /// frame ([ACC22] eq. 5); `None` outside the image or without depth.
    pub fn point_covariance(
        &self,
        rig: &StereoRig,
        x: u32,
        y: u32,
        sigma_xy: f64,
    ) -> Option<Matrix3<f64>> {
        let d = *self.disparity.get(x, y)?;
        let s = *self.sigma.get(x, y)?;
        let sigma_z = f64::from(depth_sigma_at(rig, d, s)?);
        Some(Matrix3::from_diagonal(&nalgebra::Vector3::new(
            sigma_xy * sigma_xy,
            sigma_xy * sigma_xy,
            sigma_z * sigma_z,
        )))
    }

    fn map_pixels(&self, f: impl Fn(f32, f32) -> f32) -> Image<f32> {
        Image {
            width: self.disparity.width,
            height: self.disparity.height,
            data: self
                .disparity
                .data
                .iter()
                .zip(&self.sigma.data)
                .map(|(&d, &s)| f(d, s))
                .collect(),
        }
    }
}

fn depth_at(rig: &StereoRig, d: f32) -> Option<f32> {
    (d > 0.0).then(|| rig.depth_at_disparity(f64::from(d)) as f32)
}

fn depth_sigma_at(rig: &StereoRig, d: f32, sigma_d: f32) -> Option<f32> {
    let z = f64::from(depth_at(rig, d)?);
    Some((f64::from(sigma_d) * z * z / (rig.camera.fx * rig.baseline)) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::PinholeCamera;

    #[test]
    fn depth_and_covariance_follow_eq_4_and_5() {
        let rig = StereoRig {
            camera: PinholeCamera::kinect_like(),
            baseline: 0.1,
        };
        let map = DisparityMap {
            disparity: Image::filled(2, 1, 10.0),
            sigma: Image::filled(2, 1, 0.5),
            consistent: Image::filled(2, 1, true),
        };
        let z = rig.depth_at_disparity(10.0);
        assert!((f64::from(map.depth(&rig).data[0]) - z).abs() < 1e-4);
        let sigma_z = 0.5 * z * z / (rig.camera.fx * 0.1);
        assert!((f64::from(map.depth_sigma(&rig).data[1]) - sigma_z).abs() < 1e-5);
        let cov = map.point_covariance(&rig, 1, 0, 0.05).unwrap();
        assert!((cov[(2, 2)] - sigma_z * sigma_z).abs() < 1e-6);
        assert!((cov[(0, 0)] - 0.0025).abs() < 1e-12);
        assert!(map.point_covariance(&rig, 2, 0, 0.05).is_none());
    }
}
