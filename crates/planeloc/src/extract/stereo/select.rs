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
use super::uncertainty::sigma;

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
    let rows: Vec<Vec<Pixel>> = down
        .par_chunks(w * nd)
        .zip(up.par_chunks(w * nd))
        .map(|(down, up)| {
            let row: Vec<u16> = down
                .iter()
                .zip(up)
                .map(|(a, b)| a.wrapping_add(*b))
                .collect();
            simd::dispatch(
                #[inline(always)]
                || select_row(&row, w, params),
            )
        })
        .collect();
    rows.concat()
}

#[inline(always)]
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
#[inline(always)]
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
        // Branch-free, so that it vectorises.
        for ((c, best), (&v, d)) in lanes {
            *best = if v < *c { d } else { *best };
            *c = (*c).min(v);
        }
    }
    disparity.iter().rev().map(|&d| usize::from(d)).collect()
}

/// Smallest value and its first index (`(0, u16::MAX)` when empty); whole blocks go through
/// [`simd::arg_min_blocks`].
#[inline(always)]
pub(super) fn arg_min(values: &[u16]) -> (usize, u16) {
    let (done, mut index, mut least) = simd::arg_min_blocks(values);
    for (i, &v) in values.iter().enumerate().skip(done) {
        if v < least {
            (index, least) = (i, v);
        }
    }
    (index, least)
}

/// Winner, sub-pixel offset, σ_d and uniqueness of one pixel's aggregated costs.
#[inline(always)]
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
    let second = arg_min(&costs[..lo]).1.min(arg_min(&costs[hi..]).1);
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

    #[test]
    fn arg_min_is_the_first_minimum() {
        assert_eq!(arg_min(&[]), (0, u16::MAX));
        for n in [1, 7, 16, 31, 64, 128] {
            for seed in 0..20usize {
                let values: Vec<u16> = (0..n)
                    .map(|i| ((i * 7919 + seed * 104_729) % (3 + seed)) as u16 + 40)
                    .collect();
                let least = *values.iter().min().unwrap();
                let first = values.iter().position(|&v| v == least).unwrap();
                assert_eq!(arg_min(&values), (first, least), "n = {n}, seed = {seed}");
            }
            assert_eq!(arg_min(&vec![u16::MAX; n]), (0, u16::MAX), "n = {n}");
        }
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
}
