//! Dense stereo matching with per-pixel disparity uncertainty ([ACC22] §IV-A eq. 3–5; SPEC §5).
//!
//! Pipeline on a rectified pair (left image = reference):
//! 1. grey levels, then a census transform ([`census`]): one `u64` bit string per pixel
//!    comparing the centre with up to 7×7 neighbours (a sparse grid of stride
//!    `⌈radius/3⌉` for `census_radius > 3`, so the string always fits 64 bits);
//! 2. matching cost `C(p, d)` = Hamming distance (popcount) between left census at `x` and
//!    right census at `x − d`, stored as `u8`; disparities reaching past the left border cost
//!    the number of census bits (the worst match);
//! 3. semi-global matching over 8 paths in `u16` arithmetic (Hirschmüller 2008), the inner
//!    loops running over disparity so that they auto-vectorise. The four paths that sweep
//!    top-down (→, ↓, ↘, ↙) and the four that sweep bottom-up run as two rayon tasks into two
//!    buffers, summed afterwards: integer sums, so the multi-threaded and the single-threaded
//!    output are bit-identical;
//! 4. per pixel: winner-takes-all, parabola sub-pixel refinement, and the disparity
//!    distribution `p(d) ∝ exp(−(S(d) − S_min)/T)` over the whole range from the aggregated
//!    costs `S` (`T` = `cost_softmax_temperature` × number of paths), whose spread is `σ_d`
//!    ([ACC22] eq. 3);
//! 5. left–right check: the right image's winners come from the same aggregated volume
//!    (`d_R(x) = argmin_d S(x + d, d)`); pixels with `|d_L(x) − d_R(x − d_L)| > 1` are
//!    inconsistent and get the smaller of the nearest consistent disparities on their row
//!    (occlusions lie behind, i.e. at the smaller disparity);
//! 6. depth `z = f_x b/d` with `σ_z` ([ACC22] eq. 4) and the point covariance
//!    `diag(σ_xy², σ_xy², σ_z²)` (eq. 5) in [`DisparityMap`].
//!
//! Deliberate differences from the paper:
//! - The papers take the distribution from a learned (PSMNet-style) cost volume; ours is the
//!   softmax of classical SGM costs with a temperature calibrated on the Middlebury
//!   "Motorcycle" pair (`T` = 2 per path: 80 / 93 / 95 % of pixels within 1 / 2 / 3 σ_d;
//!   gross errors make the tail heavier than a Gaussian's). See
//!   `planeloc-io/tests/stereo_middlebury.rs` and `scripts/stereo_vs_opencv.py`.
//! - eq. 3 centres the spread at the mean `d̄`; we centre it at the reported (sub-pixel winner)
//!   disparity `d̂`, i.e. `σ_d² = Σ p(d)(d − d̂)²` = eq. 3's variance + `(d̄ − d̂)²`, so that
//!   `σ_d` describes the error of the value actually reported. A floor
//!   `min_disparity_sigma` accounts for sub-pixel quantisation.
//! - eq. 4 as printed (`σ_d z/(f_x b)`) is not dimensionally a depth; we use first-order
//!   propagation of `z = f_x b/d`, `σ_z = σ_d z²/(f_x b)`, as the reference exporter does
//!   (SPEC §5).
//! - Pixels that fail the left–right check are filled (step 5) and their `σ_d` is widened to
//!   `sqrt(σ_d² + (d_fill − d_own)²)`, where `d_own` is the pixel's own winner, so that the
//!   output is dense and the uncertainty of the fill is still stated.

use nalgebra::Matrix3;
use rayon::prelude::*;

use crate::camera::StereoRig;
use crate::config::StereoConfig;
use crate::frame::{DepthImage, Image, RgbImage};

/// Largest SGM penalty accepted: keeps the sum of 8 paths within `u16`.
const MAX_PENALTY: f64 = 4096.0;
/// Number of SGM paths.
const PATHS: usize = 8;
/// Largest left–right disagreement, in pixels, of a consistent pixel.
const LR_TOLERANCE: i32 = 1;
/// Softmax terms with `(S − S_min)/T` above this are below `e^−20` and are skipped.
const SOFTMAX_CUTOFF: f32 = 20.0;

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
    #[error("stereo.max_disparity = {max_disparity} must be between 2 and the image width {width}")]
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

/// Matcher parameters, checked and converted from [`StereoConfig`].
#[derive(Debug, Clone, Copy)]
struct Params {
    disparities: usize,
    census_radius: usize,
    p1: u16,
    p2: u16,
    temperature: f32,
    min_sigma: f32,
}

impl Params {
    fn new(config: &StereoConfig, width: u32) -> Result<Self, StereoError> {
        let d = config.max_disparity;
        if d < 2 || d > width as usize {
            return Err(StereoError::DisparityRange {
                max_disparity: d,
                width,
            });
        }
        let penalty = |name, value: f64| {
            if (0.0..=MAX_PENALTY).contains(&value) && config.sgm_p1 <= config.sgm_p2 {
                Ok(value.round() as u16)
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
            min_sigma: config.min_disparity_sigma as f32,
        })
    }
}

/// Disparity of the left image with its uncertainty.
#[derive(Debug, Clone, PartialEq)]
pub struct DisparityMap {
    /// Disparity in pixels (sub-pixel), dense: inconsistent pixels are filled (module doc).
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

/// Matches a rectified pair (module doc); runs on the current rayon pool, and gives the same
/// output for any number of threads.
pub fn match_stereo(
    left: &RgbImage,
    right: &RgbImage,
    config: &StereoConfig,
) -> Result<DisparityMap, StereoError> {
    check_images(left, right)?;
    let params = Params::new(config, left.width)?;
    let (w, h) = (left.width as usize, left.height as usize);
    let (census_left, bits) = census(&grey(left), params.census_radius);
    let (census_right, _) = census(&grey(right), params.census_radius);
    let cost = cost_volume(&census_left, &census_right, w, params.disparities, bits);
    let aggregated = aggregate(&cost, w, h, &params);
    drop(cost);
    Ok(select(&aggregated, w, h, &params))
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

/// Grey levels (ITU-R BT.601 luma) of an RGB image.
fn grey(image: &RgbImage) -> Image<u8> {
    Image {
        width: image.width,
        height: image.height,
        data: image
            .data
            .iter()
            .map(|&[r, g, b]| {
                ((299 * u32::from(r) + 587 * u32::from(g) + 114 * u32::from(b) + 500) / 1000) as u8
            })
            .collect(),
    }
}

/// Census transform (module doc, step 1): one bit per neighbour, set when the neighbour is
/// darker than the centre; coordinates are clamped at the borders. Returns the bit strings
/// and the number of bits used.
pub fn census(image: &Image<u8>, radius: usize) -> (Image<u64>, u32) {
    let (w, h) = (image.width as usize, image.height as usize);
    let stride = radius.div_ceil(3).max(1);
    let r = radius as isize;
    let offsets: Vec<(isize, isize)> = (-r..=r)
        .step_by(stride)
        .flat_map(|dy| (-r..=r).step_by(stride).map(move |dx| (dx, dy)))
        .filter(|&o| o != (0, 0))
        .collect();
    let clamp = |v: isize, n: usize| v.clamp(0, n as isize - 1) as usize;
    let mut data = vec![0u64; w * h];
    data.par_chunks_mut(w.max(1))
        .enumerate()
        .for_each(|(y, row)| {
            for (x, out) in row.iter_mut().enumerate() {
                let centre = image.data[y * w + x];
                let mut bits = 0u64;
                for &(dx, dy) in &offsets {
                    let (nx, ny) = (clamp(x as isize + dx, w), clamp(y as isize + dy, h));
                    bits = (bits << 1) | u64::from(image.data[ny * w + nx] < centre);
                }
                *out = bits;
            }
        });
    let census = Image {
        width: image.width,
        height: image.height,
        data,
    };
    (census, offsets.len() as u32)
}

/// Hamming cost volume `C[(y·w + x)·D + d]` as `u8` (module doc, step 2).
fn cost_volume(left: &Image<u64>, right: &Image<u64>, w: usize, nd: usize, bits: u32) -> Vec<u8> {
    let mut cost = vec![bits as u8; left.data.len() * nd];
    cost.par_chunks_mut(w * nd)
        .zip(left.data.par_chunks(w).zip(right.data.par_chunks(w)))
        .for_each(|(row_cost, (row_left, row_right))| {
            for (x, (pixel_cost, &cl)) in row_cost.chunks_exact_mut(nd).zip(row_left).enumerate() {
                let reach = nd.min(x + 1);
                for (d, c) in pixel_cost[..reach].iter_mut().enumerate() {
                    *c = (cl ^ row_right[x - d]).count_ones() as u8;
                }
            }
        });
    cost
}

/// One SGM path step ([Hirschmüller 2008] eq. 13): `out(d) = C(d) + min(L(d), L(d±1) + P1,
/// min L + P2) − min L` from the previous pixel's `prev`; returns `min out`.
fn path_step(cost: &[u8], prev: &[u16], out: &mut [u16], p1: u16, p2: u16) -> u16 {
    let nd = cost.len();
    let (prev, out) = (&prev[..nd], &mut out[..nd]);
    let prev_min = prev.iter().copied().fold(u16::MAX, u16::min);
    let jump = prev_min + p2;
    let edge = |c: u8, here: u16, next: u16| {
        u16::from(c) + here.min(next.saturating_add(p1)).min(jump) - prev_min
    };
    out[0] = edge(cost[0], prev[0], prev[1]);
    out[nd - 1] = edge(cost[nd - 1], prev[nd - 1], prev[nd - 2]);
    let interior = out[1..nd - 1]
        .iter_mut()
        .zip(&cost[1..nd - 1])
        .zip(prev.windows(3));
    for ((o, &c), w) in interior {
        let best = w[1].min(w[0].min(w[2]).saturating_add(p1)).min(jump);
        *o = u16::from(c) + best - prev_min;
    }
    out.iter().copied().fold(u16::MAX, u16::min)
}

/// Direction of a sweep over the rows.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Sweep {
    /// Rows top to bottom, the horizontal path left to right.
    Down,
    /// Rows bottom to top, the horizontal path right to left.
    Up,
}

/// Sum over the 8 paths of the SGM path costs, `S[(y·w + x)·D + d]` (module doc, step 3).
fn aggregate(cost: &[u8], w: usize, h: usize, params: &Params) -> Vec<u16> {
    let (mut down, up) = rayon::join(
        || sweep(cost, w, h, params, Sweep::Down),
        || sweep(cost, w, h, params, Sweep::Up),
    );
    down.par_chunks_mut(w * params.disparities)
        .zip(up.par_chunks(w * params.disparities))
        .for_each(|(a, b)| a.iter_mut().zip(b).for_each(|(a, b)| *a += *b));
    down
}

/// The four paths of one sweep: horizontal, vertical and the two diagonals, each entering
/// the current row from the previous one (in sweep order).
fn sweep(cost: &[u8], w: usize, h: usize, params: &Params, direction: Sweep) -> Vec<u16> {
    let nd = params.disparities;
    let mut total = vec![0u16; cost.len()];
    // Previous and current rows of the vertical, diagonal (x−1) and anti-diagonal (x+1) paths.
    let mut prev = vec![vec![0u16; w * nd]; 3];
    let mut curr = vec![vec![0u16; w * nd]; 3];
    let mut horizontal_prev = vec![0u16; nd];
    let mut horizontal = vec![0u16; nd];
    let rows: Vec<usize> = match direction {
        Sweep::Down => (0..h).collect(),
        Sweep::Up => (0..h).rev().collect(),
    };
    let (p1, p2) = (params.p1, params.p2);
    for (row_index, &y) in rows.iter().enumerate() {
        let first_row = row_index == 0;
        let columns: Vec<usize> = match direction {
            Sweep::Down => (0..w).collect(),
            Sweep::Up => (0..w).rev().collect(),
        };
        for (column_index, &x) in columns.iter().enumerate() {
            let at = (y * w + x) * nd;
            let c = &cost[at..at + nd];
            let px = x * nd;
            if column_index == 0 {
                widen(c, &mut horizontal);
            } else {
                path_step(c, &horizontal_prev, &mut horizontal, p1, p2);
            }
            // Sources in the previous row: same column, the column behind, the column ahead.
            let sources = [Some(x), x.checked_sub(1), (x + 1 < w).then_some(x + 1)];
            for (path, source) in sources.iter().enumerate() {
                let out = &mut curr[path][px..px + nd];
                match source {
                    Some(sx) if !first_row => {
                        path_step(c, &prev[path][sx * nd..sx * nd + nd], out, p1, p2);
                    }
                    _ => widen(c, out),
                }
            }
            let paths = horizontal
                .iter()
                .zip(&curr[0][px..px + nd])
                .zip(&curr[1][px..px + nd])
                .zip(&curr[2][px..px + nd]);
            for (t, (((a, b), c), d)) in total[at..at + nd].iter_mut().zip(paths) {
                *t = a + b + c + d;
            }
            std::mem::swap(&mut horizontal_prev, &mut horizontal);
        }
        std::mem::swap(&mut prev, &mut curr);
    }
    total
}

/// A path's first pixel: `L = C`.
fn widen(cost: &[u8], out: &mut [u16]) {
    out.iter_mut()
        .zip(cost)
        .for_each(|(o, &c)| *o = u16::from(c));
}

/// Per-pixel result of the selection before the left–right check.
#[derive(Debug, Clone, Copy)]
struct Winner {
    index: usize,
    disparity: f32,
    sigma: f32,
}

/// Winner-takes-all, sub-pixel refinement, σ_d, left–right check and fill (steps 4–5).
fn select(aggregated: &[u16], w: usize, h: usize, params: &Params) -> DisparityMap {
    let nd = params.disparities;
    let rows: Vec<(Vec<f32>, Vec<f32>, Vec<bool>)> = aggregated
        .par_chunks(w * nd)
        .map(|row| select_row(row, w, params))
        .collect();
    let image = |data| Image {
        width: w as u32,
        height: h as u32,
        data,
    };
    let mut disparity = Vec::with_capacity(w * h);
    let mut sigma = Vec::with_capacity(w * h);
    let mut consistent = Vec::with_capacity(w * h);
    for (d, s, c) in rows {
        disparity.extend(d);
        sigma.extend(s);
        consistent.extend(c);
    }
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

fn select_row(row: &[u16], w: usize, params: &Params) -> (Vec<f32>, Vec<f32>, Vec<bool>) {
    let nd = params.disparities;
    let winners: Vec<Winner> = row.chunks_exact(nd).map(|s| winner(s, params)).collect();
    let right_winner: Vec<usize> = (0..w)
        .map(|xr| {
            (0..nd.min(w - xr))
                .min_by_key(|&d| row[(xr + d) * nd + d])
                .unwrap_or(0)
        })
        .collect();
    let consistent: Vec<bool> = winners
        .iter()
        .enumerate()
        .map(|(x, win)| {
            x.checked_sub(win.index)
                .and_then(|xr| right_winner.get(xr))
                .is_some_and(|&dr| (dr as i32 - win.index as i32).abs() <= LR_TOLERANCE)
        })
        .collect();
    let (disparity, sigma) = fill_row(&winners, &consistent);
    (disparity, sigma, consistent)
}

/// Winner, parabola sub-pixel offset and `σ_d` of one pixel's aggregated costs.
fn winner(costs: &[u16], params: &Params) -> Winner {
    let (index, &best) = costs
        .iter()
        .enumerate()
        .min_by_key(|&(_, &c)| c)
        .unwrap_or((0, &0));
    let offset = match (index.checked_sub(1), costs.get(index + 1)) {
        (Some(below), Some(&above)) => {
            let (a, b, c) = (f32::from(costs[below]), f32::from(best), f32::from(above));
            let curvature = a - 2.0 * b + c;
            if curvature > 0.0 {
                (0.5 * (a - c) / curvature).clamp(-0.5, 0.5)
            } else {
                0.0
            }
        }
        _ => 0.0,
    };
    let disparity = index as f32 + offset;
    let (mut weight, mut moment) = (0.0f32, 0.0f32);
    for (d, &c) in costs.iter().enumerate() {
        let energy = f32::from(c - best) / params.temperature;
        if energy < SOFTMAX_CUTOFF {
            let p = (-energy).exp();
            let delta = d as f32 - disparity;
            weight += p;
            moment += p * delta * delta;
        }
    }
    let variance = moment / weight.max(f32::MIN_POSITIVE);
    Winner {
        index,
        disparity,
        sigma: (variance + params.min_sigma * params.min_sigma).sqrt(),
    }
}

/// Fills inconsistent pixels with the smaller of the nearest consistent disparities on the
/// row and widens their σ_d (module doc); a row without consistent pixels keeps its winners.
fn fill_row(winners: &[Winner], consistent: &[bool]) -> (Vec<f32>, Vec<f32>) {
    let w = winners.len();
    let mut from_left = vec![None; w];
    let mut last = None;
    for x in 0..w {
        if consistent[x] {
            last = Some(winners[x].disparity);
        }
        from_left[x] = last;
    }
    let mut from_right = None;
    let mut disparity = vec![0.0; w];
    let mut sigma = vec![0.0; w];
    for x in (0..w).rev() {
        let own = winners[x];
        if consistent[x] {
            from_right = Some(own.disparity);
            disparity[x] = own.disparity;
            sigma[x] = own.sigma;
            continue;
        }
        let fill = match (from_left[x], from_right) {
            (Some(a), Some(b)) => a.min(b),
            (Some(a), None) | (None, Some(a)) => a,
            (None, None) => own.disparity,
        };
        let gap = fill - own.disparity;
        disparity[x] = fill;
        sigma[x] = (own.sigma * own.sigma + gap * gap).sqrt();
    }
    (disparity, sigma)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::PinholeCamera;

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

    fn config(max_disparity: usize) -> StereoConfig {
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

    #[test]
    fn census_marks_darker_neighbours() {
        let mut image = Image::filled(3, 3, 10u8);
        image.data[4] = 20;
        let (bits, count) = census(&image, 1);
        assert_eq!(count, 8);
        assert_eq!(bits.data[4], 0xff);
        assert_eq!(bits.data[0] & 0xff, 0b0000_0000);
    }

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
