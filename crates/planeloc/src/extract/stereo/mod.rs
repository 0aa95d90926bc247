//! Dense stereo matching with per-pixel disparity uncertainty ([ACC22] §IV-A eq. 3–5; SPEC §5).
//!
//! Pipeline on a rectified pair (left image = reference), run by [`match_stereo`] (or a
//! [`StereoMatcher`], which keeps its scratch volumes between pairs); every stage runs rows (or
//! pixels of a row) in parallel on the current rayon pool, and all sums are integer, so the
//! output is bit-identical for any number of threads and instruction sets (the kernels choose
//! AVX2 at run time, `simd`). Steps, each in the module named:
//! 1. [`census`](mod@census): grey levels, then a census transform, one `u64` bit string per
//!    pixel;
//! 2. [`census`](mod@census): matching cost `C(p, d)` = Hamming distance between left census
//!    at `x` and right census at `x − d`;
//! 3. [`sgm`]: semi-global matching over 8 paths (Hirschmüller 2008, eq. 13) into the
//!    aggregated costs `S`;
//! 4. [`select`](mod@select): per pixel, winner-takes-all, sub-pixel refinement, a uniqueness test and
//!    `σ_d` ([`uncertainty`]);
//! 5. [`select`](mod@select): left–right check, each pixel *valid*, *mismatched* or *occluded*
//!    (Hirschmüller 2008 §3.4);
//! 6. [`filter`]: a 3×3 median of the valid disparities, then speckle removal;
//! 7. [`fill`](mod@fill): every pixel that is not valid takes a disparity from the nearest valid ones
//!    along 8 directions and a widened `σ_d`, so that the output is dense;
//!    [`DisparityMap::consistent`] marks the pixels that were not filled;
//! 8. [`uncertainty`]: the discontinuity mixture of `σ_d` on the valid pixels;
//! 9. [`depth`]: depth `z = f_x b/d` with `σ_z` ([ACC22] eq. 4) and the point covariance
//!    (eq. 5) in [`DisparityMap`].
//!
//! ```text
//! left, right ─ census ─▶ C(p, d) ─ sgm ─▶ S = down + up ─ select ─▶ winners, σ_d, status
//!   ─ filter ─▶ ─ fill ─▶ dense d, σ_d ─ uncertainty ─▶ DisparityMap ─ depth ─▶ z, σ_z, Σ
//! ```

pub mod census;
pub mod depth;
pub mod fill;
pub mod filter;
pub mod select;
pub mod sgm;
mod simd;
pub mod uncertainty;

pub use census::census;
pub use depth::DisparityMap;

use census::grey;
use fill::fill;
use filter::{median_filter, remove_speckles};
use select::{Pixel, Status, select};
use sgm::{MAX_PENALTY, PATHS, Start, cost_and_horizontal, vertical_sweep};
use uncertainty::discontinuity_mixture;

use crate::config::StereoConfig;
use crate::frame::{Image, RgbImage};

/// Why a pair cannot be matched.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StereoError {
    /// Left and right images differ in size.
    #[error(
        "left image is {left_width}x{left_height} but right is {right_width}x{right_height}; expected a rectified pair of equal size"
    )]
    SizeMismatch {
        /// Left width.
        left_width: u32,
        /// Left height.
        left_height: u32,
        /// Right width.
        right_width: u32,
        /// Right height.
        right_height: u32,
    },
    /// An image's buffer does not hold `width × height` pixels.
    #[error("{image} image holds {len} pixels, expected {width}x{height}")]
    BufferLength {
        /// `"left"` or `"right"`.
        image: &'static str,
        /// Pixels held.
        len: usize,
        /// Declared width.
        width: u32,
        /// Declared height.
        height: u32,
    },
    /// The disparity range does not fit the image.
    #[error(
        "stereo.max_disparity = {max_disparity} must be between 2 and the image width {width} (at most {MAX_DISPARITIES})"
    )]
    DisparityRange {
        /// Requested number of disparities.
        max_disparity: usize,
        /// Image width.
        width: u32,
    },
    /// An SGM penalty is not representable in the `u16` arithmetic.
    #[error("stereo.{name} = {value} must be within 0..={MAX_PENALTY} and sgm_p1 <= sgm_p2")]
    Penalty {
        /// Which penalty.
        name: &'static str,
        /// The value given.
        value: f64,
    },
}

/// Largest number of disparities: the selection indexes them in 16 bits.
pub const MAX_DISPARITIES: usize = u16::MAX as usize;

/// Matcher parameters, checked and converted from [`StereoConfig`].
#[derive(Debug, Clone, Copy)]
struct Params {
    disparities: usize,
    census_radius: usize,
    p1: i16,
    p2: i16,
    temperature: f32,
    outlier_temperature: f32,
    discontinuity_radius: usize,
    min_sigma: f32,
    uniqueness: f32,
    speckle_window: usize,
    speckle_range: f32,
}

impl Params {
    fn new(config: &StereoConfig, width: u32) -> Result<Self, StereoError> {
        let d = config.max_disparity;
        if d < 2 || d > (width as usize).min(MAX_DISPARITIES) {
            return Err(StereoError::DisparityRange {
                max_disparity: d,
                width,
            });
        }
        let penalty = |name, value: f64| {
            if (0.0..=MAX_PENALTY).contains(&value) && config.sgm_p1 <= config.sgm_p2 {
                Ok(value.round() as i16)
            } else {
                Err(StereoError::Penalty { name, value })
            }
        };
        Ok(Self {
            disparities: d,
            census_radius: config.census_radius,
            p1: penalty("sgm_p1", config.sgm_p1)?,
            p2: penalty("sgm_p2", config.sgm_p2)?,
            temperature: (config.cost_softmax_temperature * PATHS as f64) as f32,
            outlier_temperature: (config.outlier_temperature * PATHS as f64) as f32,
            discontinuity_radius: config.discontinuity_radius,
            min_sigma: config.min_disparity_sigma as f32,
            uniqueness: config.uniqueness_ratio as f32,
            speckle_window: config.speckle_window,
            speckle_range: config.speckle_range as f32,
        })
    }
}

/// Matches a rectified pair (module doc); runs on the current rayon pool, and gives the same
/// output for any number of threads. Each thread that calls it keeps a [`StereoMatcher`]'s
/// scratch volumes for its next pair (5 bytes per pixel and disparity: 197 MB at 640×480 with
/// 128 disparities); use a [`StereoMatcher`] of your own to decide when they are freed.
pub fn match_stereo(
    left: &RgbImage,
    right: &RgbImage,
    config: &StereoConfig,
) -> Result<DisparityMap, StereoError> {
    thread_local! {
        static MATCHER: std::cell::RefCell<StereoMatcher> = Default::default();
    }
    // Taken out for the call, so that a nested call on this thread (rayon may run another
    // pair's job here while this one waits) starts with empty scratch instead of sharing it.
    let mut matcher = MATCHER.with(std::cell::RefCell::take);
    let result = matcher.match_pair(left, right, config);
    MATCHER.with(|kept| kept.replace(matcher));
    result
}

/// The matcher with its scratch volumes: the matching costs and the two halves of the SGM
/// sums, kept between pairs. Fresh memory is what the matching spends most on otherwise: on
/// the 640×480×128 bench pair, reusing the volumes took the costs and SGM paths from 286 to
/// 102 ms on one thread, almost all of it the kernel's page faults and page clearing.
#[derive(Debug, Default)]
pub struct StereoMatcher {
    cost: Vec<u8>,
    down: Vec<u16>,
    up: Vec<u16>,
}

impl StereoMatcher {
    /// A matcher without scratch; the first pair allocates it.
    pub fn new() -> Self {
        Self::default()
    }

    /// Matches a rectified pair (module doc), as [`match_stereo`].
    pub fn match_pair(
        &mut self,
        left: &RgbImage,
        right: &RgbImage,
        config: &StereoConfig,
    ) -> Result<DisparityMap, StereoError> {
        check_images(left, right)?;
        let params = Params::new(config, left.width)?;
        let (w, h) = (left.width as usize, left.height as usize);
        let ((census_left, bits), (census_right, _)) = rayon::join(
            || census(&grey(left), params.census_radius),
            || census(&grey(right), params.census_radius),
        );
        let volume = w * h * params.disparities;
        // The old contents are never read: `sgm` writes every value before adding to it.
        self.cost.resize(volume, 0);
        self.down.resize(volume, 0);
        self.up.resize(volume, 0);
        let (cost, down, up) = (&mut self.cost[..], &mut self.down[..], &mut self.up[..]);
        cost_and_horizontal(&census_left, &census_right, bits as u8, &params, cost, down);
        rayon::join(
            || vertical_sweep(cost, down, w, &params, (0..h).collect(), Start::Add),
            || vertical_sweep(cost, up, w, &params, (0..h).rev().collect(), Start::Scratch),
        );
        let pixels = select(down, up, w, &params);
        Ok(post_process(pixels, w, h, &params))
    }
}

fn check_images(left: &RgbImage, right: &RgbImage) -> Result<(), StereoError> {
    if !left.same_size(right) {
        return Err(StereoError::SizeMismatch {
            left_width: left.width,
            left_height: left.height,
            right_width: right.width,
            right_height: right.height,
        });
    }
    for (image, name) in [(left, "left"), (right, "right")] {
        if image.data.len() != image.width as usize * image.height as usize {
            return Err(StereoError::BufferLength {
                image: name,
                len: image.data.len(),
                width: image.width,
                height: image.height,
            });
        }
    }
    Ok(())
}

/// Median filter, speckle removal and fill of the pixels that are not valid (steps 6–7).
fn post_process(mut pixels: Vec<Pixel>, w: usize, h: usize, params: &Params) -> DisparityMap {
    median_filter(&mut pixels, w, h);
    remove_speckles(&mut pixels, w, h, params);
    let (disparity, sigma) = fill(&pixels, w, h);
    let consistent: Vec<bool> = pixels.iter().map(|p| p.status == Status::Valid).collect();
    let sigma = discontinuity_mixture(&disparity, sigma, &consistent, w, params);
    let image = |data| Image {
        width: w as u32,
        height: h as u32,
        data,
    };
    DisparityMap {
        disparity: image(disparity),
        sigma: image(sigma),
        consistent: Image {
            width: w as u32,
            height: h as u32,
            data: consistent,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A textured pair whose right image is the left shifted by `shift` pixels.
    fn shifted_pair(w: u32, h: u32, shift: u32) -> (RgbImage, RgbImage) {
        let texture = |x: i64, y: i64| {
            let v = (x * 7919 + y * 104_729 + (x * y) % 97).rem_euclid(251) as u8;
            [v, v.wrapping_mul(3), v / 2]
        };
        let make = |dx: i64| {
            let data = (0..h as i64)
                .flat_map(|y| (0..w as i64).map(move |x| texture(x + dx, y)))
                .collect();
            Image {
                width: w,
                height: h,
                data,
            }
        };
        (make(0), make(i64::from(shift)))
    }

    pub(super) fn config(max_disparity: usize) -> StereoConfig {
        StereoConfig {
            max_disparity,
            ..StereoConfig::default()
        }
    }

    #[test]
    fn constant_shift_is_recovered_with_small_sigma() {
        let (left, right) = shifted_pair(96, 40, 9);
        let map = match_stereo(&left, &right, &config(24)).unwrap();
        let interior: Vec<usize> = (5..35)
            .flat_map(|y| (30..90).map(move |x| y * 96 + x))
            .collect();
        for &i in &interior {
            assert!(
                (map.disparity.data[i] - 9.0).abs() < 0.5,
                "pixel {i}: {}",
                map.disparity.data[i]
            );
            assert!(
                map.sigma.data[i] < 1.0,
                "pixel {i}: σ {}",
                map.sigma.data[i]
            );
            assert!(map.consistent.data[i]);
        }
    }

    #[test]
    fn output_is_identical_single_and_multi_threaded() {
        let (left, right) = shifted_pair(64, 24, 5);
        let cfg = config(16);
        let single = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| match_stereo(&left, &right, &cfg).unwrap());
        let multi = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap()
            .install(|| match_stereo(&left, &right, &cfg).unwrap());
        assert_eq!(single, multi);
    }

    #[test]
    fn invalid_inputs_are_typed_errors() {
        let (left, right) = shifted_pair(32, 8, 2);
        let small = Image::filled(16, 8, [0u8; 3]);
        assert!(matches!(
            match_stereo(&left, &small, &config(8)),
            Err(StereoError::SizeMismatch { .. })
        ));
        assert!(matches!(
            match_stereo(&left, &right, &config(64)),
            Err(StereoError::DisparityRange { .. })
        ));
        let bad = StereoConfig {
            sgm_p1: 40.0,
            sgm_p2: 10.0,
            ..config(8)
        };
        assert!(matches!(
            match_stereo(&left, &right, &bad),
            Err(StereoError::Penalty { .. })
        ));
    }
}
