//! Procedural surface appearance: deterministic hash noise, stripes and checkers, and
//! Lambertian shading.
//!
//! Textures are functions of metric surface coordinates `(a, b)` (metres along a surface's
//! own axes), so a surface looks the same from every viewpoint and two surfaces built as
//! rigid copies of each other look identical (the `symmetric` world relies on this). There is
//! no paper section behind this module: it only has to give stereo matching and colour
//! histograms (\[RAS19\] §3.2, \[ACC22\] descriptors) a signal. Noise is value noise over an
//! integer hash, so no RNG state is involved and rendering is order-independent.

use nalgebra::Vector3;

/// A large-scale pattern mixing a material's base and accent colours.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pattern {
    /// Base colour only.
    Plain,
    /// Stripes along the `a` axis with the given period in metres (half base, half accent).
    Stripes {
        /// Period in metres.
        period: f64,
    },
    /// A checkerboard with squares of the given side in metres.
    Checker {
        /// Square side in metres.
        size: f64,
    },
    /// Smooth blotches of accent colour, with the given feature size in metres.
    Blotches {
        /// Feature size in metres.
        size: f64,
    },
}

/// How a surface reflects light: two colours, a pattern mixing them, and fine grain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Base albedo, linear RGB in `[0, 1]`.
    pub base: [f32; 3],
    /// Accent albedo used by the pattern.
    pub accent: [f32; 3],
    /// Large-scale pattern.
    pub pattern: Pattern,
    /// Cell size of the fine grain noise in metres.
    pub grain: f64,
    /// Relative amplitude of the grain in `[0, 1]`.
    pub grain_contrast: f32,
    /// Seed of this material's noise, so equal-looking materials can still differ.
    pub seed: u32,
}

impl Material {
    /// A material with a plain base colour and the default grain (1.5 cm, 40 %).
    pub fn plain(base: [f32; 3], seed: u32) -> Self {
        Self {
            base,
            accent: base,
            pattern: Pattern::Plain,
            grain: 0.015,
            grain_contrast: 0.4,
            seed,
        }
    }

    /// The same material with a pattern in an accent colour.
    pub fn with_pattern(self, pattern: Pattern, accent: [f32; 3]) -> Self {
        Self {
            pattern,
            accent,
            ..self
        }
    }

    /// The mean albedo as an 8-bit colour (what a colour histogram sees on average).
    pub fn mean_colour(&self) -> [u8; 3] {
        let mix = match self.pattern {
            Pattern::Plain => 0.0,
            _ => 0.5,
        };
        std::array::from_fn(|c| to_u8(self.base[c] * (1.0 - mix) + self.accent[c] * mix))
    }

    /// Albedo at metric surface coordinates `(a, b)`.
    pub fn albedo(&self, a: f64, b: f64) -> [f32; 3] {
        let mix = match self.pattern {
            Pattern::Plain => 0.0,
            Pattern::Stripes { period } => {
                let t = a / period;
                if t - fast_floor(t) < 0.5 { 0.0 } else { 1.0 }
            }
            Pattern::Checker { size } => {
                let parity = (fast_floor(a / size) as i64 + fast_floor(b / size) as i64) & 1;
                if parity == 0 { 0.0 } else { 1.0 }
            }
            Pattern::Blotches { size } => {
                let n = value_noise(a / size, b / size, self.seed ^ 0x5bd1_e995);
                ((n - 0.35) * 3.0).clamp(0.0, 1.0)
            }
        };
        let (ga, gb) = (a / self.grain, b / self.grain);
        let fine = 0.5 * value_noise(ga, gb, self.seed)
            + 0.5 * value_noise(2.7 * ga, 2.7 * gb, !self.seed);
        let grain = 1.0 - 0.5 * self.grain_contrast + self.grain_contrast * fine as f32;
        let mix = mix as f32;
        std::array::from_fn(|c| (self.base[c] * (1.0 - mix) + self.accent[c] * mix) * grain)
    }
}

/// Directional light plus a weak head light, fixed for a world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lighting {
    /// Unit direction towards the light, in the world frame.
    pub to_light_in_world: Vector3<f64>,
    /// Ambient term.
    pub ambient: f32,
    /// Weight of the directional (Lambertian) term.
    pub directional: f32,
    /// Weight of the head-light term (light at the camera).
    pub head: f32,
}

impl Default for Lighting {
    fn default() -> Self {
        Self {
            to_light_in_world: Vector3::new(0.3, 0.5, 0.81).normalize(),
            ambient: 0.25,
            directional: 0.45,
            head: 0.35,
        }
    }
}

impl Lighting {
    /// Shading factor for unit normal `normal` and unit viewing ray `ray` (both in the camera
    /// frame), with the light direction `to_light` already in the camera frame.
    pub fn shade(&self, normal: &Vector3<f64>, ray: &Vector3<f64>, to_light: &Vector3<f64>) -> f32 {
        let lambert = normal.dot(to_light).max(0.0) as f32;
        let head = (-normal.dot(ray)).max(0.0) as f32;
        self.ambient + self.directional * lambert + self.head * head
    }
}

/// Converts a linear value in `[0, 1]` to 8 bits with clamping.
pub fn to_u8(value: f32) -> u8 {
    (value * 255.0 + 0.5).clamp(0.0, 255.0) as u8
}

/// A 32-bit integer hash of a lattice point and a seed (one multiply–xorshift round: enough
/// for texture noise, and cheap).
#[inline(always)]
fn hash(ix: i64, iy: i64, seed: u32) -> u32 {
    let mut h =
        seed ^ (ix as u32).wrapping_mul(0x9e37_79b1) ^ (iy as u32).wrapping_mul(0x85eb_ca77);
    h ^= h >> 15;
    h = h.wrapping_mul(0x2c1b_3c6d);
    h ^= h >> 12;
    h
}

/// Smooth value noise in `[0, 1]`: a bilinear blend (smoothstep weights) of hashed lattice
/// values.
pub fn value_noise(x: f64, y: f64, seed: u32) -> f64 {
    let (fx, fy) = (fast_floor(x), fast_floor(y));
    let (ix, iy) = (fx as i64, fy as i64);
    let (tx, ty) = (smoothstep(x - fx), smoothstep(y - fy));
    const SCALE: f64 = 1.0 / u32::MAX as f64;
    let corner = |dx: i64, dy: i64| f64::from(hash(ix + dx, iy + dy, seed)) * SCALE;
    let (c00, c10, c01, c11) = (corner(0, 0), corner(1, 0), corner(0, 1), corner(1, 1));
    let bottom = c00 + (c10 - c00) * tx;
    let top = c01 + (c11 - c01) * tx;
    bottom + (top - bottom) * ty
}

/// `floor` by truncation (the library call is slow without SSE4.1); exact for the
/// magnitudes texture coordinates have (|x| < 2⁵²).
#[inline(always)]
fn fast_floor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x { t - 1.0 } else { t }
}

fn smoothstep(t: f64) -> f64 {
    t * t * (3.0 - 2.0 * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_noise_is_bounded_continuous_and_varied() {
        let mut min = f64::MAX;
        let mut max = f64::MIN;
        for i in 0..1000 {
            let x = i as f64 * 0.0731;
            let n = value_noise(x, 0.5 * x, 7);
            assert!((0.0..=1.0).contains(&n));
            let step = (value_noise(x + 1e-6, 0.5 * x, 7) - n).abs();
            assert!(step < 1e-4, "noise jumps by {step} at {x}");
            min = min.min(n);
            max = max.max(n);
        }
        assert!(max - min > 0.6, "noise range only {min}..{max}");
    }

    #[test]
    fn fast_floor_matches_floor() {
        for x in [-2.5, -2.0, -1e-9, 0.0, 0.3, 1.0, 7.999, 1e12 + 0.5] {
            assert_eq!(fast_floor(x), x.floor(), "at {x}");
        }
    }

    #[test]
    fn patterns_mix_base_and_accent() {
        let m = Material::plain([0.8, 0.2, 0.2], 1)
            .with_pattern(Pattern::Checker { size: 0.5 }, [0.1, 0.1, 0.9]);
        let red = m.albedo(0.25, 0.25);
        let blue = m.albedo(0.75, 0.25);
        assert!(red[0] > red[2]);
        assert!(blue[2] > blue[0]);
    }
}
