//! Semi-global matching of the census costs (step 3 of the [stereo pipeline](super);
//! Hirschmüller 2008, eq. 13), the aggregation that stands in for the learned cost volume of
//! [ACC22] §IV-A (SPEC §5).
//!
//! Semi-global matching over 8 paths: path costs are `i16` (bounded by `C_max + P2`), kept with
//! one sentinel (`OUTSIDE`) value at each end of the disparity range so that the recurrence is
//! three shifted slices and vectorises; the 8 path costs are summed in `u16`. The two
//! horizontal paths run per row in parallel (fused with the matching cost of step 2, into the
//! top-down sum); the vertical and diagonal paths run as two independent tasks, a top-down and
//! a bottom-up sweep of three paths each, row after row, into two sums that the selection adds
//! row by row. (Splitting the pixels of each row among threads instead needs a barrier per row,
//! which on a loaded 2-core machine cost more than it saved.)

use rayon::prelude::*;

use super::Params;
use super::census::cost_row;
use crate::frame::Image;

/// Largest SGM penalty accepted: keeps path costs within `i16` and their sum over the 8
/// paths within `u16`.
pub(super) const MAX_PENALTY: f64 = 4096.0;
/// Paths of one vertical sweep: straight, from the column behind, from the column ahead.
const SWEEP_PATHS: usize = 3;
/// Path cost beyond either end of the disparity range: larger than any real path cost
/// (at most 64 + [`MAX_PENALTY`]), small enough that adding a penalty stays within `i16`.
const OUTSIDE: i16 = 0x3fff;

/// Number of SGM paths.
pub(super) const PATHS: usize = 8;

/// Matching costs `C[(y·w + x)·D + d]` as `u8` ([`cost_row`], step 2) and, row by row in
/// parallel, the sums of the two horizontal SGM paths over them (module doc).
pub(super) fn cost_and_horizontal(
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
pub(super) fn vertical_sweep(
    cost: &[u8],
    total: &mut [u16],
    w: usize,
    params: &Params,
    rows: Vec<usize>,
) {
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
