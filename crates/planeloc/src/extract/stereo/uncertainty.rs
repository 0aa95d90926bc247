//! σ_d, the standard deviation of the disparity (steps 4 and 8 of the [stereo
//! pipeline](super); [ACC22] §IV-A eq. 3): `sigma` for each winner in step 4,
//! `discontinuity_mixture` on the dense map in step 8.
//!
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

use rayon::prelude::*;

use super::Params;
use super::select::LR_TOLERANCE;
use super::simd;

/// Half-width in disparities of the window around the winner outside which the best
/// disparity is σ_d's outlier mode (module doc); at least 1, so that the uniqueness test's
/// rival (more than one disparity away) is either this one or within the window.
pub(super) const SIGMA_WINDOW: u32 = 3;
const _: () = assert!(SIGMA_WINDOW >= 1);
/// Largest exponent `(S − S_min)/T_o` of the outlier weight: beyond it `q < e^−20` is
/// negligible.
const SOFTMAX_CUTOFF: f32 = 20.0;

/// σ_d of one pixel (module doc, step 4): the Laplace approximation `T/κ` of the softmax
/// `p(d) ∝ exp(−(S(d) − S_min)/T)` around the winner (`κ` = `S(d̂−1) − 2 S_min + S(d̂+1)`),
/// plus an outlier mixture with `rival`, the cost `S(d_o)` and index `d_o` of the best
/// disparity outside ±[`SIGMA_WINDOW`] (the first on ties; `None` when there is none):
/// `w (d_o − d̂)²`, `w = q/(1 + q)`, `q = exp(−(S(d_o) − S_min)/T_o)`, plus the floor².
#[inline(always)]
pub(super) fn sigma(
    costs: &[u16],
    index: usize,
    disparity: f32,
    best: u16,
    rival: Option<(u16, usize)>,
    params: &Params,
) -> f32 {
    let at = |d: usize| costs.get(d).map(|&c| f32::from(c));
    let least = f32::from(best);
    let curvature = match (index.checked_sub(1).and_then(at), at(index + 1)) {
        (Some(a), Some(c)) => a + c - 2.0 * least,
        (Some(a), None) | (None, Some(a)) => 2.0 * (a - least),
        (None, None) => 0.0,
    };
    let centre = params.temperature / curvature.max(1.0);
    let outlier = rival.map_or(0.0, |(c, d)| {
        let q = (-(f32::from(c - best) / params.outlier_temperature).min(SOFTMAX_CUTOFF)).exp();
        let delta = d as f32 - disparity;
        q / (1.0 + q) * delta * delta
    });
    (centre + outlier + params.min_sigma * params.min_sigma).sqrt()
}

/// Widens the σ_d of the valid pixels by the discontinuity mixture (module doc): σ_d²
/// gains the mean, over the in-image neighbours `q` within `discontinuity_radius` of the dense
/// (filled) map, of `(d_q − d̂)²` where `|d_q − d̂|` exceeds [`LR_TOLERANCE`].
pub(super) fn discontinuity_mixture(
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
    sigma.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        simd::dispatch(
            #[inline(always)]
            || mixture_row(disparity, valid, row, y, w, radius),
        )
    });
    sigma
}

/// [`discontinuity_mixture`] of row `y`, whose σ_d are `row`. The window sums run over the
/// whole row per window offset, in the per-pixel order of the definition (rows, then columns,
/// ascending), so that the loops vectorise and each sum is the same float.
#[inline(always)]
fn mixture_row(
    disparity: &[f32],
    valid: &[bool],
    row: &mut [f32],
    y: usize,
    w: usize,
    radius: usize,
) {
    let h = disparity.len() / w;
    let step = (LR_TOLERANCE * LR_TOLERANCE) as f32;
    let centre = &disparity[y * w..(y + 1) * w];
    let mut sums = vec![0.0f32; w];
    let rows = y.saturating_sub(radius)..(y + radius + 1).min(h);
    for ny in rows.clone() {
        let neighbours = &disparity[ny * w..(ny + 1) * w];
        for dx in -(radius as isize)..=radius as isize {
            // Pixels x whose neighbour x + dx is in the image.
            let (first, last) = ((-dx).max(0) as usize, (w as isize - dx.max(0)) as usize);
            if first >= last {
                continue;
            }
            let shifted = &neighbours[(first as isize + dx) as usize..];
            let lanes = sums[first..last].iter_mut().zip(&centre[first..last]);
            for ((sum, &c), &q) in lanes.zip(shifted) {
                let square = (q - c) * (q - c);
                *sum += if square > step { square } else { 0.0 };
            }
        }
    }
    for (x, (s, sum)) in row.iter_mut().zip(sums).enumerate() {
        if valid[y * w + x] {
            let columns = (x + radius + 1).min(w) - x.saturating_sub(radius);
            *s = (*s * *s + sum / (rows.len() * columns) as f32).sqrt();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::config;
    use super::*;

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
}
