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
//! which on a loaded 2-core machine cost more than it saved.) The volumes are the caller's
//! scratch ([`super::StereoMatcher`]), so the first path into each sum writes it and the others
//! add to it; the rows and sweeps run through [`simd::dispatch`], and whole blocks of 16
//! disparities of the recurrence through its AVX2 kernel.

use rayon::prelude::*;

use super::Params;
use super::census::cost_row;
use super::simd;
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

/// Writes the matching costs `C[(y·w + x)·D + d]` as `u8` ([`cost_row`], step 2) into `cost`
/// and, row by row in parallel, the sums of the two horizontal SGM paths over them into
/// `total` (module doc); both hold `w·h·D` values, whose old contents are ignored.
pub(super) fn cost_and_horizontal(
    left: &Image<u64>,
    right: &Image<u64>,
    bits: u8,
    params: &Params,
    cost: &mut [u8],
    total: &mut [u16],
) {
    let (w, nd) = (left.width as usize, params.disparities);
    cost.par_chunks_mut(w * nd)
        .zip(total.par_chunks_mut(w * nd))
        .zip(left.data.par_chunks(w).zip(right.data.par_chunks(w)))
        .for_each(|((row_cost, row_total), (row_left, row_right))| {
            simd::dispatch(
                #[inline(always)]
                || {
                    cost_row(row_left, row_right, bits, row_cost);
                    horizontal_paths(row_cost, row_total, nd, params);
                },
            )
        });
}

/// What a vertical sweep adds its paths to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Start {
    /// The sums already there.
    Add,
    /// Scratch: the sweep's first path writes over the old values.
    Scratch,
}

/// A path's first pixel: `L = C`, added to `total` (written over it unless `accumulate`);
/// returns `min L`. `out` holds `D + 2` values, the first and last staying [`OUTSIDE`].
#[inline(always)]
fn path_start(cost: &[u8], out: &mut [i16], total: &mut [u16], accumulate: bool) -> i16 {
    let mut least = i16::MAX;
    for ((o, t), &c) in out[1..].iter_mut().zip(total).zip(cost) {
        *o = i16::from(c);
        *t = if accumulate {
            t.wrapping_add(c.into())
        } else {
            c.into()
        };
        least = least.min(*o);
    }
    least
}

/// One SGM path step ([Hirschmüller 2008] eq. 13): `L(d) = C(d) + min(L'(d), L'(d±1) + P1,
/// min L' + P2) − min L'` from the previous pixel's `prev` (`min L'` = `prev_min`), added to
/// `total` (written over it unless `step.accumulate`); returns `min L`. `prev` and `out` hold
/// `D + 2` values with [`OUTSIDE`] at both ends, so that each `d` reads three shifted slices.
/// Whole blocks of disparities go through the vector kernel of [`simd`] where the CPU has one,
/// the rest through this loop; both give the same values.
#[inline(always)]
fn path_step(step: Step<'_>, out: &mut [i16], total: &mut [u16]) -> i16 {
    let Step {
        cost,
        prev,
        prev_min,
        p1,
        p2,
        accumulate,
    } = step;
    let (done, mut least) = simd::path_step_blocks(step, out, total);
    let nd = cost.len();
    let jump = prev_min.wrapping_add(p2);
    let lanes = out[done + 1..nd + 1]
        .iter_mut()
        .zip(&mut total[done..nd])
        .zip(cost[done..].iter().zip(prev[done..].windows(3)));
    for ((o, t), (&c, window)) in lanes {
        let (below, here, above) = (window[0], window[1], window[2]);
        let best = here.min(below.min(above).wrapping_add(p1)).min(jump);
        *o = i16::from(c).wrapping_add(best.wrapping_sub(prev_min));
        *t = if accumulate {
            t.wrapping_add(*o as u16)
        } else {
            *o as u16
        };
        least = least.min(*o);
    }
    least
}

/// The inputs of one [`path_step`]: a pixel's matching costs, the path's previous values and
/// their minimum, and the SGM penalties.
#[derive(Clone, Copy)]
pub(super) struct Step<'a> {
    /// `C(d)`, `D` values.
    pub(super) cost: &'a [u8],
    /// `L'` with [`OUTSIDE`] at both ends, `D + 2` values.
    pub(super) prev: &'a [i16],
    /// `min L'`.
    pub(super) prev_min: i16,
    /// Penalty of a one-disparity change.
    pub(super) p1: i16,
    /// Penalty of a larger change.
    pub(super) p2: i16,
    /// Whether `L` is added to the sums (else written over them: the first path into scratch).
    pub(super) accumulate: bool,
}

/// Adds the left-to-right and right-to-left path costs of one row to `total`.
#[inline(always)]
fn horizontal_paths(cost: &[u8], total: &mut [u16], nd: usize, params: &Params) {
    let w = cost.len() / nd;
    let mut prev = vec![OUTSIDE; nd + 2];
    let mut curr = vec![OUTSIDE; nd + 2];
    // The first pass writes the row's sums, the second adds to them.
    for backwards in [false, true] {
        let mut prev_min = None;
        for step in 0..w {
            let x = if backwards { w - 1 - step } else { step };
            let c = &cost[x * nd..(x + 1) * nd];
            let t = &mut total[x * nd..(x + 1) * nd];
            let least = match prev_min {
                Some(m) => path_step(Step::new(c, &prev, m, params, backwards), &mut curr, t),
                None => path_start(c, &mut curr, t, backwards),
            };
            prev_min = Some(least);
            std::mem::swap(&mut prev, &mut curr);
        }
    }
}

impl<'a> Step<'a> {
    #[inline(always)]
    fn new(
        cost: &'a [u8],
        prev: &'a [i16],
        prev_min: i16,
        params: &Params,
        accumulate: bool,
    ) -> Self {
        Self {
            cost,
            prev,
            prev_min,
            p1: params.p1,
            p2: params.p2,
            accumulate,
        }
    }
}

/// Adds the vertical and the two diagonal paths that enter each row from the previous one
/// in `rows` order to `total` (over scratch with [`Start::Scratch`]), row after row (each pixel reads
/// only the previous row).
pub(super) fn vertical_sweep(
    cost: &[u8],
    total: &mut [u16],
    w: usize,
    params: &Params,
    rows: Vec<usize>,
    start: Start,
) {
    simd::dispatch(
        #[inline(always)]
        || sweep(cost, total, w, params, &rows, start),
    );
}

/// [`vertical_sweep`]'s body, for [`simd::dispatch`].
#[inline(always)]
fn sweep(cost: &[u8], total: &mut [u16], w: usize, params: &Params, rows: &[usize], start: Start) {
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
                let accumulate = start == Start::Add || path > 0;
                mins[path] = match source.filter(|_| row_index > 0) {
                    Some(s) => {
                        let from = (s * SWEEP_PATHS + path) * (nd + 2);
                        let m = prev_min[s * SWEEP_PATHS + path];
                        let previous = &prev[from..from + nd + 2];
                        path_step(Step::new(c, previous, m, params, accumulate), out, totals)
                    }
                    None => path_start(c, out, totals, accumulate),
                };
            }
        }
        std::mem::swap(&mut prev, &mut curr);
        std::mem::swap(&mut prev_min, &mut curr_min);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `path_step` (vector blocks and the loop for the rest) equals eq. 13 written out, for
    /// disparity counts below, at and between multiples of the vector width.
    #[test]
    fn path_step_matches_the_recurrence() {
        for nd in [2, 5, 16, 17, 37, 64, 128] {
            let cost: Vec<u8> = (0..nd).map(|d| ((d * 37 + 11) % 61) as u8).collect();
            let mut prev = vec![OUTSIDE; nd + 2];
            for (d, p) in prev[1..=nd].iter_mut().enumerate() {
                *p = ((d * 53 + 7) % 200) as i16;
            }
            let prev_min = *prev[1..=nd].iter().min().unwrap();
            let (p1, p2) = (10, 120);
            let mut out = vec![OUTSIDE; nd + 2];
            let mut total: Vec<u16> = (0..nd).map(|d| (d * 3) as u16).collect();
            let step = Step {
                cost: &cost,
                prev: &prev,
                prev_min,
                p1,
                p2,
                accumulate: true,
            };
            let mut written = total.clone();
            let over = Step {
                accumulate: false,
                ..step
            };
            let least_written = path_step(over, &mut out.clone(), &mut written);
            let least = path_step(step, &mut out, &mut total);
            assert_eq!(least, least_written, "D = {nd}");
            let expected: Vec<i16> = (0..nd)
                .map(|d| {
                    let neighbours = prev[d].min(prev[d + 2]) + p1;
                    let best = prev[d + 1].min(neighbours).min(prev_min + p2);
                    i16::from(cost[d]) + best - prev_min
                })
                .collect();
            assert_eq!(&out[1..=nd], &expected[..], "D = {nd}");
            assert_eq!((out[0], out[nd + 1]), (OUTSIDE, OUTSIDE), "D = {nd}");
            assert_eq!(least, *expected.iter().min().unwrap(), "D = {nd}");
            for (d, (&t, &l)) in total.iter().zip(&expected).enumerate() {
                assert_eq!(t, (d * 3) as u16 + l as u16, "D = {nd}, d = {d}");
                assert_eq!(written[d], l as u16, "D = {nd}, d = {d}");
            }
        }
    }
}
