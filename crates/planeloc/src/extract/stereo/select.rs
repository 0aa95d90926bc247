//! Disparity selection and the left–right check (steps 4–5 of the [stereo pipeline](super);
//! [ACC22] §IV-A, Hirschmüller 2008 §3.4).
//!
//! 4. per pixel: winner-takes-all, equiangular (symmetric V) sub-pixel refinement, which suits
//!    the L1-like census costs better than a parabola; a uniqueness test (a rival more than one
//!    disparity away within `uniqueness_ratio` of the winner's cost fails it, as OpenCV's
//!    `uniquenessRatio`); and `σ_d` ([`uncertainty`](super::uncertainty));
//! 5. left–right check: the right image's winners come from the same aggregated volume
//!    (`d_R(x) = argmin_d S(x + d, d)`); a pixel with `|d_L(x) − d_R(x − d_L)| > 1` is
//!    *mismatched* if another disparity's match line is consistent there, else *occluded*
//!    (Hirschmüller 2008 §3.4).

use rayon::prelude::*;

use super::Params;
use super::simd;
use super::uncertainty::{SIGMA_WINDOW, sigma};

/// Largest left–right disagreement, in pixels, of a consistent pixel.
pub(super) const LR_TOLERANCE: usize = 1;

/// What the left–right check and the uniqueness test say about a pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Status {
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
pub(super) struct Pixel {
    pub(super) disparity: f32,
    pub(super) sigma: f32,
    pub(super) status: Status,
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
pub(super) fn select(down: &[u16], up: &[u16], w: usize, params: &Params) -> Vec<Pixel> {
    let nd = params.disparities;
    // Every pixel is written by its row.
    let unset = Pixel {
        disparity: 0.0,
        sigma: 0.0,
        status: Status::Occluded,
    };
    let mut pixels = vec![unset; down.len() / nd];
    let rows = down.par_chunks(w * nd).zip(up.par_chunks(w * nd));
    pixels
        .par_chunks_mut(w)
        .zip(rows)
        .for_each(|(out, (down, up))| {
            let row: Vec<u16> = down
                .iter()
                .zip(up)
                .map(|(a, b)| a.wrapping_add(*b))
                .collect();
            simd::dispatch(
                #[inline(always)]
                || select_row(&row, w, params, out),
            )
        });
    pixels
}

/// [`select`] of one row of sums `row` into its pixels `out`.
#[inline(always)]
fn select_row(row: &[u16], w: usize, params: &Params, out: &mut [Pixel]) {
    let nd = params.disparities;
    // A loop rather than an iterator adapter, which the compiler may leave out of line, out
    // of the AVX2 copy (`simd` module doc).
    let mut winners = Vec::with_capacity(w);
    for costs in row.chunks_exact(nd) {
        winners.push(winner(costs, params));
    }
    let right_winner = right_winners(row, w, nd);
    for (x, (win, pixel)) in winners.iter().zip(out).enumerate() {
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
        *pixel = Pixel {
            disparity: win.disparity,
            sigma: win.sigma,
            status,
        };
    }
}

/// The right image's winners from the left image's aggregated row: `d_R(x_R) = argmin_d
/// S(x_R + d, d)` (the smallest `d` on ties), as the smallest [`key`]. Indexed internally by
/// `w − 1 − x_R`, so that a left pixel's disparities update a forward slice and the loop
/// vectorises. The keys make the result independent of the order of the left pixels, which
/// are taken [`STORE_STRIDE`] apart: neighbouring pixels' slices overlap shifted by one value,
/// and reading back a store shifted that way stalls the processor.
#[inline(always)]
fn right_winners(row: &[u16], w: usize, nd: usize) -> Vec<usize> {
    let mut keys = vec![u32::MAX; w];
    for phase in 0..STORE_STRIDE.min(w) {
        for x in (phase..w).step_by(STORE_STRIDE) {
            let reach = nd.min(x + 1);
            let start = w - 1 - x;
            let lanes = keys[start..start + reach]
                .iter_mut()
                .zip(&row[x * nd..][..reach]);
            for (d, (k, &v)) in lanes.enumerate() {
                *k = (*k).min(key(v, d as u32));
            }
        }
    }
    keys.iter().rev().map(|&k| unkey(k).1).collect()
}

/// Distance between the left pixels that [`right_winners`] takes one after the other: 16
/// values, whole vectors of `u32` keys on AVX-512 and two on AVX2, so that each read matches
/// an earlier store exactly.
const STORE_STRIDE: usize = 16;

/// Key of the value `v` at index `d` (`d < 2^16`, which [`Params`] ensures) for a
/// first-minimum search: the smallest key holds the smallest value at its first index.
#[inline(always)]
fn key(v: u16, d: u32) -> u32 {
    u32::from(v) << 16 | d
}

/// The smallest [`key`] of `costs` (`u32::MAX` when empty), one branch-free reduction that
/// vectorises.
#[inline(always)]
fn least_key(costs: &[u16]) -> u32 {
    let mut least = u32::MAX;
    for (d, &v) in costs.iter().enumerate() {
        least = least.min(key(v, d as u32));
    }
    least
}

/// The smallest [`key`] of `costs` over the indices more than `gap` from `centre`
/// (`u32::MAX` when there is none), branch-free as [`least_key`]: a near index's key becomes
/// `u32::MAX` by an OR with its all-ones mask.
#[inline(always)]
fn least_key_beyond(costs: &[u16], centre: usize, gap: u32) -> u32 {
    let centre = centre as i32;
    let mut least = u32::MAX;
    for (d, &v) in costs.iter().enumerate() {
        let near = u32::from((d as i32 - centre).unsigned_abs() <= gap);
        least = least.min(key(v, d as u32) | near.wrapping_neg());
    }
    least
}

/// The value and index held by a [`key`].
#[inline(always)]
fn unkey(key: u32) -> (u16, usize) {
    ((key >> 16) as u16, (key & 0xffff) as usize)
}

/// Winner, sub-pixel offset, σ_d and uniqueness of one pixel's aggregated costs.
#[inline(always)]
fn winner(costs: &[u16], params: &Params) -> Winner {
    let (best, index) = unkey(least_key(costs));
    let offset = match (index.checked_sub(1), costs.get(index + 1)) {
        (Some(below), Some(&above)) => sub_pixel(costs[below], best, above),
        _ => 0.0,
    };
    let disparity = index as f32 + offset;
    // σ_d's rival: the best beyond its window (`u32::MAX` when there is none).
    let rival = least_key_beyond(costs, index, SIGMA_WINDOW);
    // Uniqueness: the best cost more than one disparity away from the winner, beyond that
    // window or within it (`u16::MAX`, the value of the empty key, when there is none).
    let mut second = unkey(rival).0;
    for k in 2..=SIGMA_WINDOW as usize {
        let pair = [index.checked_sub(k), Some(index + k)];
        for c in pair.into_iter().flatten().filter_map(|d| costs.get(d)) {
            second = second.min(*c);
        }
    }
    let unique = f32::from(second) * (1.0 - params.uniqueness) >= f32::from(best);
    let rival = (rival != u32::MAX).then(|| unkey(rival));
    Winner {
        index,
        disparity,
        sigma: sigma(costs, index, disparity, best, rival, params),
        unique,
    }
}

/// Equiangular (symmetric V) sub-pixel offset of the minimum `b` between `a` (at −1) and `c`
/// (at +1), suited to the L1-like census costs.
#[inline(always)]
fn sub_pixel(a: u16, b: u16, c: u16) -> f32 {
    let (a, b, c) = (f32::from(a), f32::from(b), f32::from(c));
    let rise = a.max(c) - b;
    if rise > 0.0 {
        (0.5 * (a - c) / rise).clamp(-0.5, 0.5)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The key reductions give the first minimum overall and beyond a gap, as a search
    /// written out.
    #[test]
    fn key_reductions_are_first_minima() {
        assert_eq!(least_key(&[]), u32::MAX);
        for n in [1, 2, 7, 16, 31, 64, 128] {
            for seed in 0..20usize {
                let values: Vec<u16> = (0..n)
                    .map(|i| ((i * 7919 + seed * 104_729) % (3 + seed)) as u16 + 40)
                    .collect();
                let first_min = |indices: Vec<usize>| {
                    let least = indices.iter().map(|&d| values[d]).min()?;
                    let first = indices.into_iter().find(|&d| values[d] == least)?;
                    Some((least, first))
                };
                let all = first_min((0..n).collect());
                assert_eq!(Some(unkey(least_key(&values))), all, "n = {n}");
                for (centre, gap) in [(0, 1), (n / 2, 1), (n - 1, 3), (n / 3, 3), (n / 2, 200)] {
                    let far = (0..n)
                        .filter(|&d| d.abs_diff(centre) > gap as usize)
                        .collect();
                    let fast = least_key_beyond(&values, centre, gap);
                    let expected = first_min(far);
                    assert_eq!(
                        (fast != u32::MAX).then(|| unkey(fast)),
                        expected,
                        "n = {n}, seed = {seed}, centre = {centre}, gap = {gap}"
                    );
                }
            }
        }
    }

    #[test]
    fn right_winners_match_brute_force() {
        for (w, nd, modulus) in [(23, 6, 37), (5, 4, 3), (100, 37, 5), (70, 64, 2)] {
            let row: Vec<u16> = (0..w * nd).map(|i| ((i * 7919) % modulus) as u16).collect();
            let fast = right_winners(&row, w, nd);
            for (xr, &d) in fast.iter().enumerate() {
                // `min_by_key` returns the first of equal minima.
                let brute = (0..nd.min(w - xr))
                    .min_by_key(|&d| row[(xr + d) * nd + d])
                    .unwrap();
                assert_eq!(d, brute, "w = {w}, D = {nd}, x_R = {xr}");
            }
        }
    }
}
