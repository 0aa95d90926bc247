//! Kinect-like depth sensor model applied to noise-free rendered depth.
//!
//! Per valid pixel, in this order:
//! 1. no reading beyond `max_depth` (≈ 4.5 m), below `min_depth`, or at grazing incidence
//!    (angle between ray and normal above `max_incidence_deg`);
//! 2. dropouts at depth edges: a pixel whose 4-neighbour jumps by more than
//!    `edge_jump_per_metre · z` (or has no reading) is dropped with probability
//!    `edge_dropout` — structured light fails at occluding contours;
//! 3. axial Gaussian noise `σ_z = sigma_coefficient · z²` with `sigma_coefficient = 1.425e-3`
//!    (Khoshelham & Elberink 2012, the model \[RAS19\] §3.1 uses for the segment covariances);
//! 4. disparity quantisation: `d = f b / z` rounded to `1/subpixel` pixels with the Kinect's
//!    IR focal length `f = 580 px`, projector baseline `b = 0.075 m` and 1/8-pixel steps, then
//!    back to depth (a step of ≈ 2.9 mm at 1 m, 7 cm at 5 m). The quantisation belongs to the
//!    sensor, not to the rendered image, so it does not change with the simulated intrinsics.
//!
//! Randomness comes from the RNG passed in (the simulator seeds one ChaCha stream per frame),
//! so output is reproducible. Lateral noise and multipath are not modelled.

use planeloc::DepthImage;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::render::RenderedView;

/// Parameters of the Kinect-like model (defaults in each field's doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinectNoise {
    /// `σ_z = sigma_coefficient · z²`; 1.425e-3 m⁻¹.
    pub sigma_coefficient: f64,
    /// Largest depth with a reading; 4.5 m.
    pub max_depth: f64,
    /// Smallest depth with a reading; 0.4 m.
    pub min_depth: f64,
    /// Readings need the incidence angle below this; 78°.
    pub max_incidence_deg: f64,
    /// Relative depth jump that marks an edge; 0.05 (5 cm per metre of depth).
    pub edge_jump_per_metre: f64,
    /// Probability of dropping an edge pixel; 0.6.
    pub edge_dropout: f64,
    /// Projector–camera baseline in metres; 0.075.
    pub baseline: f64,
    /// Disparity steps per pixel; 8.
    pub subpixel: f64,
    /// Focal length of the sensor's IR camera in pixels; 580.
    pub focal: f64,
}

impl Default for KinectNoise {
    fn default() -> Self {
        Self {
            sigma_coefficient: 1.425e-3,
            max_depth: 4.5,
            min_depth: 0.4,
            max_incidence_deg: 78.0,
            edge_jump_per_metre: 0.05,
            edge_dropout: 0.6,
            baseline: 0.075,
            subpixel: 8.0,
            focal: 580.0,
        }
    }
}

/// Which depth the simulated sensor returns.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum DepthNoise {
    /// Exact rendered depth.
    None,
    /// The Kinect-like model.
    #[default]
    Kinect,
    /// The Kinect-like model with custom parameters.
    KinectWith(KinectNoise),
}

impl DepthNoise {
    /// Applies the model to a rendered view.
    pub fn apply<R: Rng>(&self, view: &RenderedView, rng: &mut R) -> DepthImage {
        match self {
            DepthNoise::None => view.depth.clone(),
            DepthNoise::Kinect => KinectNoise::default().apply(view, rng),
            DepthNoise::KinectWith(model) => model.apply(view, rng),
        }
    }
}

impl KinectNoise {
    /// Noisy depth for a rendered view.
    pub fn apply<R: Rng>(&self, view: &RenderedView, rng: &mut R) -> DepthImage {
        let depth = &view.depth;
        let (w, h) = (depth.width as usize, depth.height as usize);
        let min_cos = self.max_incidence_deg.to_radians().cos() as f32;
        let fb = self.focal * self.baseline;
        let mut out = depth.clone();
        for (i, value) in out.data.iter_mut().enumerate() {
            let z = f64::from(depth.data[i]);
            if !(z >= self.min_depth && z <= self.max_depth) || view.cos_incidence.data[i] < min_cos
            {
                *value = 0.0;
                continue;
            }
            if self.is_edge(depth, i % w, i / w, w, h, z) && rng.random_bool(self.edge_dropout) {
                *value = 0.0;
                continue;
            }
            let noise: f64 = StandardNormal.sample(rng);
            let noisy = z + noise * self.sigma_coefficient * z * z;
            // Rounding by truncation: the library `round` is a slow call here, and the
            // argument is positive whenever a reading survives.
            let steps = fb / noisy * self.subpixel;
            let disparity = if steps > 0.0 {
                (steps + 0.5) as i64 as f64
            } else {
                0.0
            } / self.subpixel;
            *value = if disparity > 0.0 {
                (fb / disparity) as f32
            } else {
                0.0
            };
        }
        out
    }

    fn is_edge(&self, depth: &DepthImage, u: usize, v: usize, w: usize, h: usize, z: f64) -> bool {
        let jump = self.edge_jump_per_metre * z;
        let neighbours = [
            (u > 0).then(|| v * w + u - 1),
            (u + 1 < w).then(|| v * w + u + 1),
            (v > 0).then(|| (v - 1) * w + u),
            (v + 1 < h).then(|| (v + 1) * w + u),
        ];
        neighbours.into_iter().flatten().any(|j| {
            let zn = f64::from(depth.data[j]);
            zn <= 0.0 || (zn - z).abs() > jump
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use planeloc::Image;
    use rand::SeedableRng;

    /// A 3×1 view with the given depths and incidence cosines.
    fn view(depth: [f32; 3], cos: [f32; 3]) -> RenderedView {
        RenderedView {
            depth: Image {
                width: 3,
                height: 1,
                data: depth.to_vec(),
            },
            labels: Image::filled(3, 1, 1),
            rgb: Image::filled(3, 1, [0; 3]),
            cos_incidence: Image {
                width: 3,
                height: 1,
                data: cos.to_vec(),
            },
        }
    }

    #[test]
    fn range_and_grazing_limits_drop_readings() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let model = KinectNoise {
            edge_dropout: 0.0,
            ..KinectNoise::default()
        };
        let out = model.apply(&view([2.0, 2.0, 2.0], [1.0, 0.1, 1.0]), &mut rng);
        assert!(out.data[0] > 1.9 && out.data[2] > 1.9);
        assert_eq!(out.data[1], 0.0, "grazing reading kept");
        let out = model.apply(&view([5.0, 5.0, 0.3], [1.0; 3]), &mut rng);
        assert_eq!(out.data, vec![0.0; 3]);
    }

    #[test]
    fn depth_edges_drop_out() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let model = KinectNoise {
            edge_dropout: 1.0,
            ..KinectNoise::default()
        };
        let out = model.apply(&view([1.0, 1.0, 3.0], [1.0; 3]), &mut rng);
        assert!(out.data[0] > 0.9, "pixel away from the edge dropped");
        assert_eq!(&out.data[1..], &[0.0, 0.0]);
    }

    #[test]
    fn quantised_depth_sits_on_disparity_steps() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let model = KinectNoise::default();
        let out = model.apply(&view([3.0; 3], [1.0; 3]), &mut rng);
        let fb = model.focal * model.baseline;
        for z in out.data {
            let steps = fb / f64::from(z) * model.subpixel;
            assert!(
                (steps - steps.round()).abs() < 1e-3,
                "{z} is not on a disparity step"
            );
        }
    }
}
