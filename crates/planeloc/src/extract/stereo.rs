//! Dense stereo matching with per-pixel disparity uncertainty ([ACC22] §IV-A eq. 3–5; SPEC §5).
//!
//! Pipeline on a rectified pair (left image = reference); every stage runs rows (or pixels of
//! a row) in parallel on the current rayon pool, and all sums are integer, so the output is
//! bit-identical for any number of threads:
//! 1. grey levels, then a census transform ([`census`]): one `u64` bit string per pixel
//!    comparing the centre with up to 7×7 neighbours (a sparse grid of stride
//!    `⌈radius/3⌉` for `census_radius > 3`, so the string always fits 64 bits), computed on
//!    a border-replicated copy so that the inner loops run over whole rows;
//! 2. matching cost `C(p, d)` = Hamming distance (popcount) between left census at `x` and
//!    right census at `x − d`, stored as `u8` (the right row is reversed so that the loop over
//!    `d` reads forwards); disparities reaching past the left border cost the number of
//!    census bits (the worst match);
//! 3. semi-global matching over 8 paths (Hirschmüller 2008, eq. 13): path costs are `i16`
//!    (bounded by `C_max + P2`), kept with one sentinel (`OUTSIDE`) value at each end of the
//!    disparity range so that the recurrence is three shifted slices and vectorises; the 8
//!    path costs are summed in `u16`. The two horizontal paths run per row in parallel (fused
//!    with step 2, into the top-down sum); the vertical and diagonal paths run as two
//!    independent tasks, a top-down and a bottom-up sweep of three paths each, row after row,
//!    into two sums that the selection adds row by row. (Splitting the pixels of each row
//!    among threads instead needs a barrier per row, which on a loaded 2-core machine cost
//!    more than it saved.);
//! 4. per pixel: winner-takes-all, equiangular (symmetric V) sub-pixel refinement, which suits
//!    the L1-like census costs better than a parabola; a uniqueness test (a rival more than one
//!    disparity away within `uniqueness_ratio` of the winner's cost fails it, as OpenCV's
//!    `uniquenessRatio`); and `σ_d` (see below);
//! 5. left–right check: the right image's winners come from the same aggregated volume
//!    (`d_R(x) = argmin_d S(x + d, d)`); a pixel with `|d_L(x) − d_R(x − d_L)| > 1` is
//!    *mismatched* if another disparity's match line is consistent there, else *occluded*
//!    (Hirschmüller 2008 §3.4);
//! 6. a 3×3 median of the valid disparities, then speckle removal: valid regions
//!    (4-connected, steps ≤ `speckle_range`) under `speckle_window` pixels become mismatched;
//! 7. fill: every pixel that is not valid takes, from the nearest valid disparities along 8
//!    directions, the second smallest if occluded (the background, which occlusions lie on)
//!    or the median if mismatched (Hirschmüller 2008 §3.4); its `σ_d` is widened to
//!    `sqrt(σ_d² + (d_fill − d_own)² + (spread/2)²)`, `d_own` its own winner and `spread` the
//!    range of the 8 candidates, so that the output is dense and the uncertainty of the fill is
//!    stated. [`DisparityMap::consistent`] marks the pixels that were not filled;
//! 8. the discontinuity mixture of σ_d on the valid pixels (see below);
//! 9. depth `z = f_x b/d` with `σ_z` ([ACC22] eq. 4) and the point covariance
//!    `diag(σ_xy², σ_xy², σ_z²)` (eq. 5) in [`DisparityMap`].
//!
//! # σ_d
//! The disparity distribution is the softmax `p(d) ∝ exp(−(S(d) − S_min)/T)` of the aggregated
//! costs `S` (`T` = `cost_softmax_temperature` × 8 paths). Instead of summing it over the whole
//! range, `σ_d² = T/κ + w (d_o − d̂)² + σ_min² + m`: `T/κ` is its Laplace approximation at the
//! winner (`κ = S(d̂−1) − 2 S_min + S(d̂+1)`, the cost curvature); `d_o` is the best disparity
//! more than `SIGMA_WINDOW` = 3 away (the largest far mode, a bounded tail) with mixture weight
//! `w = q/(1 + q)`, `q = exp(−(S(d_o) − S_min)/T_o)` (`T_o` = `outlier_temperature` × 8);
//! `σ_min` = `min_disparity_sigma`.
//!
//! `m` (step 8, valid pixels only) is the discontinuity mixture: the mean, over the in-image
//! pixels `q` of the (2r+1)² window (`r` = `discontinuity_radius`, 3 = the census window) of
//! the filled map, of `(d_q − d̂)²` for the neighbours more than [`LR_TOLERANCE`] = 1 px away.
//! It is the spread of a mixture that gives each neighbour's surface the weight 1/n: the
//! census window of a pixel near a disparity discontinuity straddles the other surface, and
//! SGM then often hands it that surface's disparity with a single sharp cost minimum
//! (foreground fattening), which neither `T/κ` nor the far mode can see. Steps within 1 px
//! (slants, noise) add nothing, so smooth surfaces keep their σ_d. On Motorcycle before it,
//! 20 % of the valid pixels next to an invalid one were gross errors (> 2 px), against 0.2 %
//! of those 8 px or more away. (Tried and rejected on the same pairs: scaling `T` with the
//! residual `S_min`, which widens both pairs alike; an unthresholded local variance and the
//! squared jump to the nearest invalid pixel, which widen Motorcycle's core more or its tail
//! less.)
//!
//! The coefficients were fitted together on the Middlebury "Motorcycle" pair and a synthetic
//! `planeloc_sim` pair (workshop, frame 0), `r` chosen among 2–6 on the same pairs, and
//! checked on a held-out synthetic frame (workshop, frame 45)
//! (`planeloc-io/tests/stereo_middlebury.rs`); shares of the ground-truth pixels within
//! 1 / 2 / 3 σ_d (Gaussian: 68.3 / 95.4 / 99.7 %), without → with the mixture:
//! Motorcycle 68.3 / 89.4 / 94.7 → 71.8 / 91.8 / 96.4 % (median σ_d 0.192 → 0.204 px);
//! synthetic 72.0 / 95.4 / 99.6 → 72.1 / 95.4 / 99.6 % (0.134 → 0.135 px); held-out
//! 71.8 / 94.6 / 99.2 → 72.2 / 94.7 / 99.3 %. Disparities, bad-2.0 and MAE do not change.
//! Motorcycle's 3 σ_d share stays 3 % short of a Gaussian's: of the 3.6 % beyond 3 σ_d,
//! 1.3 % are sub-pixel errors (≤ 1 px) and 1.5 % gross errors (> 5 px) in regions that are
//! wrong as a whole, whose windows show no step (or too few pixels of one).
//!
//! # Deliberate differences from the paper
//! - The papers take the distribution from a learned (PSMNet-style) cost volume; ours comes
//!   from classical SGM costs, with the σ_d model above.
//! - eq. 3 centres the spread at the mean `d̄`; ours is centred at the reported (sub-pixel
//!   winner) disparity `d̂`, so that `σ_d` describes the error of the value actually reported.
//! - eq. 4 as printed (`σ_d z/(f_x b)`) is not dimensionally a depth; we use first-order
//!   propagation of `z = f_x b/d`, `σ_z = σ_d z²/(f_x b)`, as the reference exporter does
//!   (SPEC §5).

use nalgebra::Matrix3;
use rayon::prelude::*;

use crate::camera::StereoRig;
use crate::config::StereoConfig;
use crate::frame::{DepthImage, Image, RgbImage};

/// Largest SGM penalty accepted: keeps path costs within `i16` and their sum over the 8
/// paths within `u16`.
const MAX_PENALTY: f64 = 4096.0;
/// Paths of one vertical sweep: straight, from the column behind, from the column ahead.
const SWEEP_PATHS: usize = 3;
/// Path cost beyond either end of the disparity range: larger than any real path cost
/// (at most 64 + [`MAX_PENALTY`]), small enough that adding a penalty stays within `i16`.
const OUTSIDE: i16 = 0x3fff;
/// Largest left–right disagreement, in pixels, of a consistent pixel.
const LR_TOLERANCE: usize = 1;
/// Half-width in disparities of the window around the winner outside which the best
/// disparity is σ_d's outlier mode (module doc, σ_d).
const SIGMA_WINDOW: usize = 3;
/// Largest exponent `(S − S_min)/T_o` of the outlier weight: beyond it `q < e^−20` is
/// negligible.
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
        if d < 2 || d > width as usize {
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

/// Number of SGM paths.
const PATHS: usize = 8;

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
    let ((census_left, bits), (census_right, _)) = rayon::join(
        || census(&grey(left), params.census_radius),
        || census(&grey(right), params.census_radius),
    );
    let (cost, mut down) = cost_and_horizontal(&census_left, &census_right, bits as u8, &params);
    let mut up = vec![0u16; down.len()];
    rayon::join(
        || vertical_sweep(&cost, &mut down, w, &params, (0..h).collect()),
        || vertical_sweep(&cost, &mut up, w, &params, (0..h).rev().collect()),
    );
    drop(cost);
    let pixels = select(&down, &up, w, &params);
    drop((down, up));
    Ok(post_process(pixels, w, h, &params))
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
    // The image with `radius` replicated pixels on every side: no clamping in the loops.
    let (pw, clamp) = (w + 2 * radius, |v: isize, n: usize| {
        v.clamp(0, n as isize - 1) as usize
    });
    let padded: Vec<u8> = (0..h + 2 * radius)
        .flat_map(|py| {
            let y = clamp(py as isize - r, h);
            (0..pw).map(move |px| image.data[y * w + clamp(px as isize - r, w)])
        })
        .collect();
    let mut data = vec![0u64; w * h];
    data.par_chunks_mut(w.max(1))
        .enumerate()
        .for_each(|(y, row)| {
            let centre = &padded[(y + radius) * pw + radius..][..row.len()];
            for &(dx, dy) in &offsets {
                let start = (y as isize + r + dy) as usize * pw + (r + dx) as usize;
                let neighbour = &padded[start..start + row.len()];
                for ((bits, &n), &c) in row.iter_mut().zip(neighbour).zip(centre) {
                    *bits = (*bits << 1) | u64::from(n < c);
                }
            }
        });
    let census = Image {
        width: image.width,
        height: image.height,
        data,
    };
    (census, offsets.len() as u32)
}

/// Matching costs `C[(y·w + x)·D + d]` as `u8` (module doc, step 2) and, row by row in
/// parallel, the sums of the two horizontal SGM paths over them (step 3).
fn cost_and_horizontal(
    left: &Image<u64>,
    right: &Image<u64>,
    bits: u8,
    params: &Params,
) -> (Vec<u8>, Vec<u16>) {
    let (w, nd) = (left.width as usize, params.disparities);
    let mut cost = vec![0u8; left.data.len() * nd];
    let mut total = vec![0u16; cost.len()];
    cost.par_chunks_mut(w * nd)
        .zip(total.par_chunks_mut(w * nd))
        .zip(left.data.par_chunks(w).zip(right.data.par_chunks(w)))
        .for_each(|((row_cost, row_total), (row_left, row_right))| {
            cost_row(row_left, row_right, bits, row_cost);
            horizontal_paths(row_cost, row_total, nd, params);
        });
    (cost, total)
}

/// One row of Hamming costs: `C(x, d) = popcount(census_L(x) ⊕ census_R(x − d))`, the number
/// of census bits where `x − d` leaves the image.
fn cost_row(left: &[u64], right: &[u64], bits: u8, out: &mut [u8]) {
    let w = left.len();
    let nd = out.len() / w.max(1);
    // `right[x − d]` = `reversed[w − 1 − x + d]`: increasing in `d`, so the loop vectorises.
    let reversed: Vec<u64> = right.iter().rev().copied().collect();
    for (x, (pixel, &cl)) in out.chunks_exact_mut(nd).zip(left).enumerate() {
        let reach = nd.min(x + 1);
        let (inside, outside) = pixel.split_at_mut(reach);
        for (c, &cr) in inside.iter_mut().zip(&reversed[w - 1 - x..]) {
            *c = (cl ^ cr).count_ones() as u8;
        }
        outside.fill(bits);
    }
}

/// A path's first pixel: `L = C`; returns `min L`. `out` holds `D + 2` values, the first and
/// last staying [`OUTSIDE`].
fn path_start(cost: &[u8], out: &mut [i16]) -> i16 {
    let mut least = i16::MAX;
    for (o, &c) in out[1..].iter_mut().zip(cost) {
        *o = i16::from(c);
        least = least.min(*o);
    }
    least
}

/// One SGM path step ([Hirschmüller 2008] eq. 13): `L(d) = C(d) + min(L'(d), L'(d±1) + P1,
/// min L' + P2) − min L'` from the previous pixel's `prev` (`min L'` = `prev_min`); returns
/// `min L`. `prev` and `out` hold `D + 2` values with [`OUTSIDE`] at both ends, so the loop
/// reads three shifted slices and vectorises.
fn path_step(cost: &[u8], prev: &[i16], prev_min: i16, out: &mut [i16], p1: i16, p2: i16) -> i16 {
    let nd = cost.len();
    let (below, here, above) = (&prev[..nd], &prev[1..nd + 1], &prev[2..nd + 2]);
    let jump = prev_min.wrapping_add(p2);
    let mut least = i16::MAX;
    let lanes = out[1..nd + 1]
        .iter_mut()
        .zip(cost)
        .zip(here.iter().zip(below.iter().zip(above)));
    for ((o, &c), (&h, (&b, &a))) in lanes {
        let best = h.min(b.min(a).wrapping_add(p1)).min(jump);
        *o = i16::from(c).wrapping_add(best.wrapping_sub(prev_min));
        least = least.min(*o);
    }
    least
}

/// `total += L` over the `D` interior values of a padded path buffer.
fn accumulate(total: &mut [u16], path: &[i16]) {
    for (t, &l) in total.iter_mut().zip(&path[1..]) {
        *t = t.wrapping_add(l as u16);
    }
}

/// Adds the left-to-right and right-to-left path costs of one row to `total`.
fn horizontal_paths(cost: &[u8], total: &mut [u16], nd: usize, params: &Params) {
    let w = cost.len() / nd;
    let mut prev = vec![OUTSIDE; nd + 2];
    let mut curr = vec![OUTSIDE; nd + 2];
    for columns in [
        Box::new(0..w) as Box<dyn Iterator<Item = usize>>,
        Box::new((0..w).rev()),
    ] {
        let mut prev_min = None;
        for x in columns {
            let c = &cost[x * nd..(x + 1) * nd];
            let least = match prev_min {
                Some(m) => path_step(c, &prev, m, &mut curr, params.p1, params.p2),
                None => path_start(c, &mut curr),
            };
            accumulate(&mut total[x * nd..(x + 1) * nd], &curr);
            prev_min = Some(least);
            std::mem::swap(&mut prev, &mut curr);
        }
    }
}

/// Adds the vertical and the two diagonal paths that enter each row from the previous one
/// in `rows` order to `total`, row after row (each pixel reads only the previous row).
fn vertical_sweep(cost: &[u8], total: &mut [u16], w: usize, params: &Params, rows: Vec<usize>) {
    let nd = params.disparities;
    let per_pixel = SWEEP_PATHS * (nd + 2);
    let mut prev = vec![OUTSIDE; w * per_pixel];
    let mut curr = prev.clone();
    let mut prev_min = vec![0i16; w * SWEEP_PATHS];
    let mut curr_min = prev_min.clone();
    for (row_index, &y) in rows.iter().enumerate() {
        let row_cost = &cost[y * w * nd..(y + 1) * w * nd];
        let row_total = &mut total[y * w * nd..(y + 1) * w * nd];
        let pixels = curr
            .chunks_exact_mut(per_pixel)
            .zip(curr_min.chunks_exact_mut(SWEEP_PATHS))
            .zip(
                row_total
                    .chunks_exact_mut(nd)
                    .zip(row_cost.chunks_exact(nd)),
            );
        for (x, ((paths, mins), (totals, c))) in pixels.enumerate() {
            let sources = [Some(x), x.checked_sub(1), (x + 1 < w).then_some(x + 1)];
            let outs = paths.chunks_exact_mut(nd + 2).zip(sources);
            for (path, (out, source)) in outs.enumerate() {
                mins[path] = match source.filter(|_| row_index > 0) {
                    Some(s) => {
                        let from = (s * SWEEP_PATHS + path) * (nd + 2);
                        let m = prev_min[s * SWEEP_PATHS + path];
                        let previous = &prev[from..from + nd + 2];
                        path_step(c, previous, m, out, params.p1, params.p2)
                    }
                    None => path_start(c, out),
                };
                accumulate(totals, out);
            }
        }
        std::mem::swap(&mut prev, &mut curr);
        std::mem::swap(&mut prev_min, &mut curr_min);
    }
}

/// What the left–right check and the uniqueness test say about a pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Status {
    /// Consistent and unique.
    Valid,
    /// No right pixel matches it: occluded in the right image, filled from the background.
    Occluded,
    /// Another disparity's match line crosses it, or the winner is not unique: filled with
    /// the median of its neighbours.
    Mismatched,
}

/// Per-pixel result of the selection.
#[derive(Debug, Clone, Copy)]
struct Pixel {
    disparity: f32,
    sigma: f32,
    status: Status,
}

/// Winner of one pixel's aggregated costs.
#[derive(Debug, Clone, Copy)]
struct Winner {
    index: usize,
    disparity: f32,
    sigma: f32,
    unique: bool,
}

/// Winner-takes-all, sub-pixel refinement, σ_d, uniqueness and left–right check, rows in
/// parallel (steps 4–5), on the sums `S = down + up` of the two halves of the aggregation.
fn select(down: &[u16], up: &[u16], w: usize, params: &Params) -> Vec<Pixel> {
    let nd = params.disparities;
    let rows: Vec<Vec<Pixel>> = down
        .par_chunks(w * nd)
        .zip(up.par_chunks(w * nd))
        .map(|(down, up)| {
            let row: Vec<u16> = down
                .iter()
                .zip(up)
                .map(|(a, b)| a.wrapping_add(*b))
                .collect();
            select_row(&row, w, params)
        })
        .collect();
    rows.concat()
}

fn select_row(row: &[u16], w: usize, params: &Params) -> Vec<Pixel> {
    let nd = params.disparities;
    let winners: Vec<Winner> = row.chunks_exact(nd).map(|s| winner(s, params)).collect();
    let right_winner = right_winners(row, w, nd);
    winners
        .iter()
        .enumerate()
        .map(|(x, win)| {
            let matches = |d: usize| {
                x.checked_sub(d)
                    .and_then(|xr| right_winner.get(xr))
                    .is_some_and(|&dr| dr.abs_diff(d) <= LR_TOLERANCE)
            };
            let status = if matches(win.index) {
                if win.unique {
                    Status::Valid
                } else {
                    Status::Mismatched
                }
            } else if (0..nd).any(matches) {
                Status::Mismatched
            } else {
                Status::Occluded
            };
            Pixel {
                disparity: win.disparity,
                sigma: win.sigma,
                status,
            }
        })
        .collect()
}

/// The right image's winners from the left image's aggregated row: `d_R(x_R) = argmin_d
/// S(x_R + d, d)` (the smallest `d` on ties). Indexed internally by `w − 1 − x_R`, so that
/// a left pixel's disparities update a forward slice and the loop vectorises.
fn right_winners(row: &[u16], w: usize, nd: usize) -> Vec<usize> {
    let mut cost = vec![u16::MAX; w];
    let mut disparity = vec![0u16; w];
    for (x, costs) in row.chunks_exact(nd).enumerate() {
        let reach = nd.min(x + 1);
        let start = w - 1 - x;
        let lanes = cost[start..start + reach]
            .iter_mut()
            .zip(&mut disparity[start..start + reach])
            .zip(costs[..reach].iter().zip(0u16..));
        for ((c, best), (&v, d)) in lanes {
            if v < *c {
                *c = v;
                *best = d;
            }
        }
    }
    disparity.iter().rev().map(|&d| usize::from(d)).collect()
}

/// Smallest value and its first index.
fn arg_min(values: &[u16]) -> (usize, u16) {
    let least = values.iter().copied().fold(u16::MAX, u16::min);
    (values.iter().position(|&v| v == least).unwrap_or(0), least)
}

/// Winner, sub-pixel offset, σ_d and uniqueness of one pixel's aggregated costs.
fn winner(costs: &[u16], params: &Params) -> Winner {
    let (index, best) = arg_min(costs);
    let offset = match (index.checked_sub(1), costs.get(index + 1)) {
        (Some(below), Some(&above)) => sub_pixel(costs[below], best, above),
        _ => 0.0,
    };
    let disparity = index as f32 + offset;
    // Uniqueness: the best cost more than one disparity away from the winner.
    let lo = index.saturating_sub(1);
    let hi = (index + 2).min(costs.len());
    let second = costs[..lo]
        .iter()
        .chain(&costs[hi..])
        .copied()
        .fold(u16::MAX, u16::min);
    let unique = f32::from(second) * (1.0 - params.uniqueness) >= f32::from(best);
    Winner {
        index,
        disparity,
        sigma: sigma(costs, index, disparity, best, params),
        unique,
    }
}

/// Equiangular (symmetric V) sub-pixel offset of the minimum `b` between `a` (at −1) and `c`
/// (at +1), suited to the L1-like census costs.
fn sub_pixel(a: u16, b: u16, c: u16) -> f32 {
    let (a, b, c) = (f32::from(a), f32::from(b), f32::from(c));
    let rise = a.max(c) - b;
    if rise > 0.0 {
        (0.5 * (a - c) / rise).clamp(-0.5, 0.5)
    } else {
        0.0
    }
}

/// σ_d of one pixel (module doc, step 4): the Laplace approximation `T/κ` of the softmax
/// `p(d) ∝ exp(−(S(d) − S_min)/T)` around the winner (`κ` = `S(d̂−1) − 2 S_min + S(d̂+1)`),
/// plus an outlier mixture with the best disparity `d_o` outside ±[`SIGMA_WINDOW`]:
/// `w (d_o − d̂)²`, `w = q/(1 + q)`, `q = exp(−(S(d_o) − S_min)/T_o)`, plus the floor².
fn sigma(costs: &[u16], index: usize, disparity: f32, best: u16, params: &Params) -> f32 {
    let at = |d: usize| costs.get(d).map(|&c| f32::from(c));
    let least = f32::from(best);
    let curvature = match (index.checked_sub(1).and_then(at), at(index + 1)) {
        (Some(a), Some(c)) => a + c - 2.0 * least,
        (Some(a), None) | (None, Some(a)) => 2.0 * (a - least),
        (None, None) => 0.0,
    };
    let centre = params.temperature / curvature.max(1.0);
    let lo = index.saturating_sub(SIGMA_WINDOW);
    let hi = (index + SIGMA_WINDOW + 1).min(costs.len());
    let (below, b) = arg_min(&costs[..lo]);
    let (above, a) = arg_min(&costs[hi..]);
    let rival = match (lo > 0, hi < costs.len()) {
        (true, true) if b <= a => Some((below, b)),
        (_, true) => Some((hi + above, a)),
        (true, false) => Some((below, b)),
        (false, false) => None,
    };
    let outlier = rival.map_or(0.0, |(d, c)| {
        let q = (-(f32::from(c - best) / params.outlier_temperature).min(SOFTMAX_CUTOFF)).exp();
        let delta = d as f32 - disparity;
        q / (1.0 + q) * delta * delta
    });
    (centre + outlier + params.min_sigma * params.min_sigma).sqrt()
}

/// Median filter, speckle removal and fill of the pixels that are not valid (steps 6–7).
fn post_process(pixels: Vec<Pixel>, w: usize, h: usize, params: &Params) -> DisparityMap {
    let mut pixels = median_filter(&pixels, w, h);
    remove_speckles(&mut pixels, w, h, params);
    let (disparity, sigma): (Vec<f32>, Vec<f32>) = fill(&pixels, w, h).into_iter().unzip();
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

/// Widens the σ_d of the valid pixels by the discontinuity mixture (module doc, σ_d): σ_d²
/// gains the mean, over the in-image neighbours `q` within `discontinuity_radius` of the dense
/// (filled) map, of `(d_q − d̂)²` where `|d_q − d̂|` exceeds [`LR_TOLERANCE`].
fn discontinuity_mixture(
    disparity: &[f32],
    mut sigma: Vec<f32>,
    valid: &[bool],
    w: usize,
    params: &Params,
) -> Vec<f32> {
    let radius = params.discontinuity_radius;
    if radius == 0 || w == 0 {
        return sigma;
    }
    let h = disparity.len() / w;
    let step = (LR_TOLERANCE * LR_TOLERANCE) as f32;
    sigma.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let rows = y.saturating_sub(radius)..(y + radius + 1).min(h);
        for (x, s) in row.iter_mut().enumerate() {
            if !valid[y * w + x] {
                continue;
            }
            let centre = disparity[y * w + x];
            let (lo, hi) = (x.saturating_sub(radius), (x + radius + 1).min(w));
            let mut sum = 0.0f32;
            for ny in rows.clone() {
                for &q in &disparity[ny * w + lo..ny * w + hi] {
                    let square = (q - centre) * (q - centre);
                    sum += if square > step { square } else { 0.0 };
                }
            }
            let mean = sum / (rows.len() * (hi - lo)) as f32;
            *s = (*s * *s + mean).sqrt();
        }
    });
    sigma
}

/// 3×3 median of the valid disparities around each valid pixel.
fn median_filter(pixels: &[Pixel], w: usize, h: usize) -> Vec<Pixel> {
    let mut out = pixels.to_vec();
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, p) in row.iter_mut().enumerate() {
            if p.status != Status::Valid {
                continue;
            }
            let mut window = [0.0f32; 9];
            let mut n = 0;
            for ny in y.saturating_sub(1)..(y + 2).min(h) {
                for nx in x.saturating_sub(1)..(x + 2).min(w) {
                    let q = pixels[ny * w + nx];
                    if q.status == Status::Valid {
                        window[n] = q.disparity;
                        n += 1;
                    }
                }
            }
            let window = &mut window[..n];
            window.sort_unstable_by(f32::total_cmp);
            p.disparity = window[n / 2];
        }
    });
    out
}

/// Marks valid regions (4-connected, neighbours within `speckle_range`) smaller than
/// `speckle_window` pixels as mismatched.
fn remove_speckles(pixels: &mut [Pixel], w: usize, h: usize, params: &Params) {
    let mut seen = vec![false; pixels.len()];
    let mut region = Vec::new();
    let mut stack = Vec::new();
    for start in 0..pixels.len() {
        if seen[start] || pixels[start].status != Status::Valid {
            continue;
        }
        region.clear();
        stack.push(start);
        seen[start] = true;
        while let Some(i) = stack.pop() {
            region.push(i);
            let (x, y) = (i % w, i / w);
            let neighbours = [
                (x > 0).then(|| i - 1),
                (x + 1 < w).then(|| i + 1),
                (y > 0).then(|| i - w),
                (y + 1 < h).then(|| i + w),
            ];
            for j in neighbours.into_iter().flatten() {
                let q = pixels[j];
                if !seen[j]
                    && q.status == Status::Valid
                    && (q.disparity - pixels[i].disparity).abs() <= params.speckle_range
                {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        if region.len() < params.speckle_window {
            for &i in &region {
                pixels[i].status = Status::Mismatched;
            }
        }
    }
}

/// The 8 directions along which an invalid pixel looks for its nearest valid neighbour.
const DIRECTIONS: [(isize, isize); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (-1, -1),
    (1, -1),
    (-1, 1),
];

/// `(disparity, σ_d)` of every pixel: valid pixels keep theirs; the others take, from the
/// nearest valid disparities along the 8 [`DIRECTIONS`], the second smallest (occluded:
/// background) or the median (mismatched) (Hirschmüller 2008 §3.4), and their σ_d is widened
/// (module doc).
fn fill(pixels: &[Pixel], w: usize, h: usize) -> Vec<(f32, f32)> {
    let nearest: Vec<Vec<f32>> = DIRECTIONS
        .par_iter()
        .map(|&direction| nearest_valid(pixels, w, h, direction))
        .collect();
    pixels
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            if p.status == Status::Valid {
                return (p.disparity, p.sigma);
            }
            let mut candidates = [0.0f32; DIRECTIONS.len()];
            let mut n = 0;
            for d in nearest.iter().map(|n| n[i]).filter(|d| d.is_finite()) {
                candidates[n] = d;
                n += 1;
            }
            if n == 0 {
                return (p.disparity, p.sigma);
            }
            let found = &mut candidates[..n];
            found.sort_unstable_by(f32::total_cmp);
            let pick = match p.status {
                Status::Occluded => n.min(2) - 1,
                _ => n / 2,
            };
            let value = found[pick];
            let gap = value - p.disparity;
            let spread = found[found.len() - 1] - found[0];
            let sigma = (p.sigma * p.sigma + gap * gap + 0.25 * spread * spread).sqrt();
            (value, sigma)
        })
        .collect()
}

/// For each pixel, the disparity of the nearest valid pixel reached by stepping back along
/// `direction` (the pixel itself when valid); NaN when there is none.
fn nearest_valid(pixels: &[Pixel], w: usize, h: usize, (dx, dy): (isize, isize)) -> Vec<f32> {
    let mut out = vec![f32::NAN; pixels.len()];
    let rows: Vec<usize> = if dy < 0 {
        (0..h).rev().collect()
    } else {
        (0..h).collect()
    };
    let columns: Vec<usize> = if dx < 0 {
        (0..w).rev().collect()
    } else {
        (0..w).collect()
    };
    for &y in &rows {
        for &x in &columns {
            let i = y * w + x;
            out[i] = if pixels[i].status == Status::Valid {
                pixels[i].disparity
            } else {
                let (sx, sy) = (x as isize - dx, y as isize - dy);
                if (0..w as isize).contains(&sx) && (0..h as isize).contains(&sy) {
                    out[sy as usize * w + sx as usize]
                } else {
                    f32::NAN
                }
            };
        }
    }
    out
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

    #[test]
    fn right_winners_match_brute_force() {
        let (w, nd) = (23, 6);
        let row: Vec<u16> = (0..w * nd).map(|i| ((i * 7919) % 37) as u16).collect();
        let fast = right_winners(&row, w, nd);
        for (xr, &d) in fast.iter().enumerate() {
            let brute = (0..nd.min(w - xr))
                .min_by_key(|&d| row[(xr + d) * nd + d])
                .unwrap();
            assert_eq!(d, brute, "x_R = {xr}");
        }
    }

    #[test]
    fn discontinuity_mixture_widens_sigma_next_to_a_step_only() {
        // Left half at disparity 10, right half at 20 on a slant of 0.25 px per column.
        let (w, h) = (16, 9);
        let disparity: Vec<f32> = (0..w * h)
            .map(|i| {
                if i % w < 8 {
                    10.0
                } else {
                    20.0 + 0.25 * (i % w) as f32
                }
            })
            .collect();
        let mut valid = vec![true; w * h];
        valid[4 * w + 7] = false;
        let params = Params::new(&config(8), w as u32).unwrap();
        let sigma = discontinuity_mixture(&disparity, vec![0.2; w * h], &valid, w, &params);
        // Far from the step (on the slant, steps within the window stay under 1 px): unchanged.
        assert_eq!(sigma[4 * w], 0.2);
        assert_eq!(sigma[4 * w + 15], 0.2);
        // Invalid pixels keep the σ_d of their fill.
        assert_eq!(sigma[4 * w + 7], 0.2);
        // Next to the step: the mean of the squared jumps over the in-image 7×7 window.
        let (x, y) = (6, 4);
        let jumps: f32 = (8..10)
            .map(|nx| disparity[y * w + nx] - 10.0)
            .map(|j| j * j)
            .sum();
        let expected = (0.04 + 7.0 * jumps / 49.0).sqrt();
        assert!(
            (sigma[y * w + x] - expected).abs() < 1e-4,
            "{}",
            sigma[y * w + x]
        );
        // Turned off with radius 0.
        let off = Params {
            discontinuity_radius: 0,
            ..params
        };
        let same = discontinuity_mixture(&disparity, vec![0.2; w * h], &valid, w, &off);
        assert!(same.iter().all(|&s| s == 0.2));
    }

    #[test]
    fn small_speckles_are_invalid_and_filled_from_their_neighbours() {
        let (w, h) = (12, 12);
        let valid = |disparity| Pixel {
            disparity,
            sigma: 0.1,
            status: Status::Valid,
        };
        let mut pixels = vec![valid(5.0); w * h];
        pixels[5 * w + 5] = valid(20.0);
        let params = Params::new(&config(8), w as u32).unwrap();
        remove_speckles(
            &mut pixels,
            w,
            h,
            &Params {
                speckle_window: 4,
                ..params
            },
        );
        assert_eq!(pixels[5 * w + 5].status, Status::Mismatched);
        assert_eq!(pixels[0].status, Status::Valid);
        let filled = fill(&pixels, w, h);
        assert_eq!(filled[5 * w + 5].0, 5.0);
        // σ_d covers the gap between the fill and the pixel's own winner.
        assert!(filled[5 * w + 5].1 >= 15.0);
    }
}
