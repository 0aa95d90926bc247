//! Pinhole camera and rectified stereo rig: projection and back-projection.
//!
//! Camera frame: x right, y down, z forward (optical axis), as in TUM RGB-D.
//! Pixel `(u, v)` has its centre at integer coordinates.

use nalgebra::{Point2, Point3, Vector3};
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics and image size.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PinholeCamera {
    /// Focal length in pixels along u.
    pub fx: f64,
    /// Focal length in pixels along v.
    pub fy: f64,
    /// Principal point u.
    pub cx: f64,
    /// Principal point v.
    pub cy: f64,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

impl PinholeCamera {
    /// The default simulated sensor: 640×480, f = 525, centred principal point.
    pub fn kinect_like() -> Self {
        Self {
            fx: 525.0,
            fy: 525.0,
            cx: 319.5,
            cy: 239.5,
            width: 640,
            height: 480,
        }
    }

    /// Projects a point in camera coordinates; `None` behind the camera (z ≤ 0).
    pub fn project(&self, p_cam: &Point3<f64>) -> Option<Point2<f64>> {
        if p_cam.z <= 0.0 {
            return None;
        }
        Some(Point2::new(
            self.fx * p_cam.x / p_cam.z + self.cx,
            self.fy * p_cam.y / p_cam.z + self.cy,
        ))
    }

    /// Whether a (sub)pixel position lies inside the image.
    pub fn contains(&self, uv: &Point2<f64>) -> bool {
        uv.x >= -0.5
            && uv.y >= -0.5
            && uv.x < self.width as f64 - 0.5
            && uv.y < self.height as f64 - 0.5
    }

    /// Direction of the ray through pixel `(u, v)`, scaled so that its z component is 1.
    pub fn ray(&self, u: f64, v: f64) -> Vector3<f64> {
        Vector3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0)
    }

    /// The point at depth `z` (along the optical axis) seen at pixel `(u, v)`.
    pub fn back_project(&self, u: f64, v: f64, z: f64) -> Point3<f64> {
        Point3::from(self.ray(u, v) * z)
    }

    /// Number of pixels.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }
}

/// A rectified stereo pair: the left camera's intrinsics (shared by the right one) and the
/// baseline; the right camera sits at `+baseline` along the left camera's x axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StereoRig {
    /// Intrinsics of the (rectified) left camera; the right one is identical.
    pub camera: PinholeCamera,
    /// Baseline `b` in metres.
    pub baseline: f64,
}

impl StereoRig {
    /// Disparity in pixels of a point at depth `z`: `f_x b / z`.
    pub fn disparity_at_depth(&self, z: f64) -> f64 {
        self.camera.fx * self.baseline / z
    }

    /// Depth of a pixel with disparity `d`: `f_x b / d`.
    pub fn depth_at_disparity(&self, d: f64) -> f64 {
        self.camera.fx * self.baseline / d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn project_back_project_round_trip() {
        let cam = PinholeCamera::kinect_like();
        let p = Point3::new(0.3, -0.2, 2.5);
        let uv = cam.project(&p).expect("in front");
        let q = cam.back_project(uv.x, uv.y, p.z);
        assert!((p - q).norm() < 1e-12);
    }
}
