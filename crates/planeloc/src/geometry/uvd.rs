//! The camera-agnostic, disparity-normalised space `(ũ, ṽ, d̃)` of [RAL22] §III-C eq. 1–6.
//!
//! For a rectified stereo rig with focal lengths `f_x, f_y`, principal point `c_x, c_y` and
//! baseline `b`, a camera-frame point `(x, y, z)` is seen at ([RAL22] eq. 1)
//! `u = f_x x/z + c_x − o_x`, `v = f_y y/z + c_y − o_y`, `d = f_x b/z`, where `(u, v)` are
//! pixel coordinates relative to a chosen origin `(o_x, o_y)` and `d` is the disparity in
//! pixels. Normalising by the disparity ([RAL22] eq. 4),
//! `ũ = u/d`, `ṽ = v/d`, `d̃ = a/d`, gives a space that is a *linear* image of XYZ
//! ([RAL22] eq. 5): `p_D̃ = G p` with
//!
//! ```text
//!     ⎡ f_x/(f_x b)   0            (c_x − o_x)/(f_x b)   0 ⎤
//! G = ⎢ 0             f_y/(f_x b)  (c_y − o_y)/(f_x b)   0 ⎥
//!     ⎢ 0             0            a/(f_x b)             0 ⎥
//!     ⎣ 0             0            0                     1 ⎦
//! ```
//!
//! so planes map to planes: `π = Gᵀ π_D̃ = G_{C,D̃}^{-T} π_D̃` and `π_D̃ = G^{-T} π`
//! ([RAL22] eq. 3 and 6). Plane conversions here normalise the result to a unit normal and
//! keep the orientation (the sign of `π·p` is preserved, since `π_D̃·p_D̃ = π·p`).
//! The paper uses `a = 320` ([`PAPER_SCALE_A`]) and `(o_x, o_y)` near `(c_x, c_y)`.

use nalgebra::{Matrix3, Matrix4, Point3, Unit, Vector3};
use thiserror::Error;

use super::Plane;
use crate::camera::StereoRig;

/// The scale constant `a` of [RAL22] eq. 4 used in the paper's experiments.
pub const PAPER_SCALE_A: f64 = 320.0;

/// Why a disparity-normalised space cannot be built.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum UvdError {
    /// `G` would be singular or non-finite.
    #[error(
        "invalid stereo rig for the UVD space: need finite f_x, f_y > 0, baseline b > 0 and scale a > 0, \
         got f_x = {fx}, f_y = {fy}, b = {baseline}, a = {scale_a}"
    )]
    InvalidRig {
        /// Focal length along u.
        fx: f64,
        /// Focal length along v.
        fy: f64,
        /// Stereo baseline in metres.
        baseline: f64,
        /// Scale constant `a`.
        scale_a: f64,
    },
    /// The origin `(o_x, o_y)` is not finite.
    #[error("invalid UVD origin: need finite o_x, o_y, got ({o_x}, {o_y})")]
    InvalidOrigin {
        /// Origin u.
        o_x: f64,
        /// Origin v.
        o_y: f64,
    },
}

/// The linear map between camera XYZ and the disparity-normalised space `(ũ, ṽ, d̃)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UvdSpace {
    /// Linear part of `G_{D̃,C}` (XYZ → ŨṼD̃).
    uvd_from_cam: Matrix3<f64>,
    /// Its inverse (ŨṼD̃ → XYZ).
    cam_from_uvd: Matrix3<f64>,
    /// `(o_x, o_y)`.
    origin: (f64, f64),
    /// Scale constant `a`.
    scale_a: f64,
}

impl UvdSpace {
    /// The space for `rig` with pixel origin `(o_x, o_y)` and scale `a` ([RAL22] eq. 4–5).
    pub fn new(rig: &StereoRig, origin: (f64, f64), scale_a: f64) -> Result<Self, UvdError> {
        let cam = &rig.camera;
        let fb = cam.fx * rig.baseline;
        let valid = |x: f64| x.is_finite() && x > 0.0;
        if !(valid(cam.fx) && valid(cam.fy) && valid(rig.baseline) && valid(scale_a) && valid(fb)) {
            return Err(UvdError::InvalidRig {
                fx: cam.fx,
                fy: cam.fy,
                baseline: rig.baseline,
                scale_a,
            });
        }
        let (o_x, o_y) = origin;
        if !(o_x.is_finite() && o_y.is_finite()) {
            return Err(UvdError::InvalidOrigin { o_x, o_y });
        }
        let (k_x, k_y, k_z) = (cam.fx / fb, cam.fy / fb, scale_a / fb);
        let (c_u, c_v) = ((cam.cx - o_x) / fb, (cam.cy - o_y) / fb);
        let uvd_from_cam = Matrix3::new(k_x, 0.0, c_u, 0.0, k_y, c_v, 0.0, 0.0, k_z);
        // Upper-triangular inverse in closed form.
        let cam_from_uvd = Matrix3::new(
            1.0 / k_x,
            0.0,
            -c_u / (k_x * k_z),
            0.0,
            1.0 / k_y,
            -c_v / (k_y * k_z),
            0.0,
            0.0,
            1.0 / k_z,
        );
        Ok(Self {
            uvd_from_cam,
            cam_from_uvd,
            origin,
            scale_a,
        })
    }

    /// The paper's choice: origin at the principal point and `a = 320`.
    pub fn centred(rig: &StereoRig) -> Result<Self, UvdError> {
        Self::new(rig, (rig.camera.cx, rig.camera.cy), PAPER_SCALE_A)
    }

    /// `G_{D̃,C}` of [RAL22] eq. 5 as a homogeneous 4×4 matrix (XYZ → ŨṼD̃).
    pub fn g_uvd_cam(&self) -> Matrix4<f64> {
        self.uvd_from_cam.to_homogeneous()
    }

    /// `G_{C,D̃} = G_{D̃,C}⁻¹` (ŨṼD̃ → XYZ).
    pub fn g_cam_uvd(&self) -> Matrix4<f64> {
        self.cam_from_uvd.to_homogeneous()
    }

    /// A camera-frame point in `(ũ, ṽ, d̃)`.
    pub fn point_to_uvd(&self, p_cam: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.uvd_from_cam * p_cam.coords)
    }

    /// A `(ũ, ṽ, d̃)` point in the camera frame.
    pub fn point_to_cam(&self, p_uvd: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.cam_from_uvd * p_uvd.coords)
    }

    /// The `(ũ, ṽ, d̃)` point of pixel `(u_px, v_px)` (image coordinates) with disparity
    /// `disparity` in pixels ([RAL22] eq. 4); `None` unless the disparity is positive and
    /// everything is finite.
    pub fn pixel_to_uvd(&self, u_px: f64, v_px: f64, disparity: f64) -> Option<Point3<f64>> {
        if !(disparity > 0.0 && u_px.is_finite() && v_px.is_finite() && disparity.is_finite()) {
            return None;
        }
        let (o_x, o_y) = self.origin;
        Some(Point3::new(
            (u_px - o_x) / disparity,
            (v_px - o_y) / disparity,
            self.scale_a / disparity,
        ))
    }

    /// A camera-frame plane in ŨṼD̃: `π_D̃ ∝ G^{-T} π`, normal normalised.
    pub fn plane_to_uvd(&self, plane_in_cam: &Plane) -> Plane {
        map_plane(&self.cam_from_uvd, plane_in_cam)
    }

    /// A ŨṼD̃ plane in the camera frame: `π ∝ G_{C,D̃}^{-T} π_D̃ = Gᵀ π_D̃` ([RAL22] eq. 6).
    pub fn plane_to_cam(&self, plane_in_uvd: &Plane) -> Plane {
        map_plane(&self.uvd_from_cam, plane_in_uvd)
    }
}

/// The plane `π_b ∝ Mᵀ π_a` for the point map `p_a = M p_b` (no translation part):
/// `n_b ∝ Mᵀ n_a`, and `d` scales with the same factor. `M` is invertible, so `Mᵀ n_a ≠ 0`.
fn map_plane(m_a_from_b: &Matrix3<f64>, plane_a: &Plane) -> Plane {
    let n: Vector3<f64> = m_a_from_b.transpose() * plane_a.normal.into_inner();
    let norm = n.norm();
    Plane::new(Unit::new_unchecked(n / norm), plane_a.d / norm)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::PinholeCamera;

    fn rig() -> StereoRig {
        StereoRig {
            camera: PinholeCamera {
                fx: 550.0,
                fy: 540.0,
                cx: 320.0,
                cy: 240.0,
                width: 640,
                height: 480,
            },
            baseline: 0.2,
        }
    }

    #[test]
    fn pixel_and_point_conversions_agree() {
        let space = UvdSpace::new(&rig(), (300.0, 250.0), PAPER_SCALE_A).expect("valid rig");
        let p = Point3::new(0.4, -0.3, 3.0);
        let uv = rig().camera.project(&p).expect("in front");
        let d = rig().disparity_at_depth(p.z);
        let from_pixel = space
            .pixel_to_uvd(uv.x, uv.y, d)
            .expect("positive disparity");
        assert!((from_pixel - space.point_to_uvd(&p)).norm() < 1e-12);
        assert!((space.point_to_cam(&from_pixel) - p).norm() < 1e-12);
    }

    #[test]
    fn g_matrices_are_inverse() {
        let space = UvdSpace::centred(&rig()).expect("valid rig");
        let prod = space.g_uvd_cam() * space.g_cam_uvd();
        assert!((prod - Matrix4::identity()).norm() < 1e-12);
    }

    #[test]
    fn invalid_rig_is_rejected() {
        let mut bad = rig();
        bad.baseline = 0.0;
        assert!(matches!(
            UvdSpace::centred(&bad),
            Err(UvdError::InvalidRig { .. })
        ));
        assert!(matches!(
            UvdSpace::new(&rig(), (f64::NAN, 0.0), 1.0),
            Err(UvdError::InvalidOrigin { .. })
        ));
    }
}
