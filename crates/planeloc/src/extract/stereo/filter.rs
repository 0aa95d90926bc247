//! Median filter and speckle removal of the selected disparities (step 6 of the [stereo
//! pipeline](super); ours, not in the papers, which take the disparity of [ACC22] §IV-A from a
//! learned matcher).
//!
//! 6. a 3×3 median of the valid disparities, then speckle removal: valid regions
//!    (4-connected, steps ≤ `speckle_range`) under `speckle_window` pixels become mismatched.

use rayon::prelude::*;

use super::Params;
use super::select::{Pixel, Status};
use super::simd;

/// 3×3 median of the valid disparities around each valid pixel, in place (from a copy of the
/// disparities and validity). Rows in parallel; within a row, the windows of 9 valid pixels
/// (most of them) go through [`full_window_medians`], the others through a sort of their
/// valid values.
pub(super) fn median_filter(pixels: &mut [Pixel], w: usize, h: usize) {
    let disparity: Vec<f32> = pixels.iter().map(|p| p.disparity).collect();
    let valid: Vec<bool> = pixels.iter().map(|p| p.status == Status::Valid).collect();
    pixels.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let full = simd::dispatch(
            #[inline(always)]
            || full_window_medians(&disparity, &valid, w, h, y),
        );
        for (x, p) in row.iter_mut().enumerate() {
            if p.status != Status::Valid {
                continue;
            }
            p.disparity = match full.get(x) {
                Some(&median) if !median.is_nan() => median,
                _ => partial_window_median(&disparity, &valid, w, x, y),
            };
        }
    });
}

/// For each pixel `x` of row `y` whose 3×3 window lies in the image and holds 9 valid
/// pixels, the median of their disparities; NaN for the other pixels, and empty in the
/// first and last rows. Branch-free over the row, so that it vectorises.
#[inline(always)]
fn full_window_medians(
    disparity: &[f32],
    valid: &[bool],
    w: usize,
    h: usize,
    y: usize,
) -> Vec<f32> {
    if y == 0 || y + 1 >= h || w < 3 {
        return Vec::new();
    }
    // Window entry i of the pixel 1 + x: row y − 1 + i / 3, column x + i % 3.
    let n = w - 2;
    let values: [&[f32]; 9] =
        std::array::from_fn(|i| &disparity[(y + i / 3 - 1) * w + i % 3..][..n]);
    let flags: [&[bool]; 9] = std::array::from_fn(|i| &valid[(y + i / 3 - 1) * w + i % 3..][..n]);
    let mut out = vec![f32::NAN; w];
    for (x, o) in out[1..w - 1].iter_mut().enumerate() {
        let median = median_of_9(std::array::from_fn(|i| values[i][x]));
        let all = flags.iter().fold(true, |all, f| all & f[x]);
        *o = if all { median } else { f32::NAN };
    }
    out
}

/// Median of the valid disparities of the 3×3 window around `(x, y)` that are in the image
/// (the upper one of the middle two for an even count), by a sort.
fn partial_window_median(disparity: &[f32], valid: &[bool], w: usize, x: usize, y: usize) -> f32 {
    let h = disparity.len() / w;
    let mut window = [0.0f32; 9];
    let mut n = 0;
    for ny in y.saturating_sub(1)..(y + 2).min(h) {
        for nx in x.saturating_sub(1)..(x + 2).min(w) {
            if valid[ny * w + nx] {
                window[n] = disparity[ny * w + nx];
                n += 1;
            }
        }
    }
    let window = &mut window[..n];
    window.sort_unstable_by(f32::total_cmp);
    window[n / 2]
}

/// Median of 9 values by a fixed exchange network (19 compare-exchanges that leave the
/// median at position 4; N. Devillard, "Fast median search: an ANSI C implementation", 1998),
/// the common case of the filter: a full window. Written out rather than looped over a table,
/// so that it vectorises over a row. Disparities are never NaN or −0, so `<` orders them as
/// `total_cmp` does.
#[inline(always)]
fn median_of_9(mut v: [f32; 9]) -> f32 {
    macro_rules! exchanges {
        ($(($a:literal, $b:literal)),*) => {$(
            // Selects rather than `f32::min`/`max`, whose NaN rules cost extra instructions.
            let (x, y) = (v[$a], v[$b]);
            (v[$a], v[$b]) = if y < x { (y, x) } else { (x, y) };
        )*};
    }
    exchanges!(
        (1, 2),
        (4, 5),
        (7, 8),
        (0, 1),
        (3, 4),
        (6, 7),
        (1, 2),
        (4, 5),
        (7, 8),
        (0, 3),
        (5, 8),
        (4, 7),
        (3, 6),
        (1, 4),
        (2, 5),
        (4, 7),
        (4, 2),
        (6, 4),
        (4, 2)
    );
    v[4]
}

/// Marks valid regions (4-connected, neighbours within `speckle_range`) smaller than
/// `speckle_window` pixels as mismatched.
pub(super) fn remove_speckles(pixels: &mut [Pixel], w: usize, h: usize, params: &Params) {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_9_is_the_sorted_middle() {
        for seed in 0..2000u32 {
            let window: [f32; 9] = std::array::from_fn(|i| {
                ((seed.wrapping_mul(2_654_435_761) ^ (i as u32 * 40_503)) % 17) as f32 * 0.5
            });
            let mut sorted = window;
            sorted.sort_unstable_by(f32::total_cmp);
            assert_eq!(median_of_9(window), sorted[4], "{window:?}");
        }
    }

    /// The filter (full windows through the exchange network, the others sorted) equals
    /// sorting every valid pixel's window of valid values.
    #[test]
    fn median_filter_matches_sorting_each_window() {
        for (w, h, seed) in [(1, 1, 1u32), (2, 7, 2), (7, 2, 3), (23, 17, 4)] {
            let pixels: Vec<Pixel> = (0..w * h)
                .map(|i| {
                    let r = (seed.wrapping_mul(2_654_435_761) ^ (i as u32).wrapping_mul(40_503))
                        .wrapping_mul(2_246_822_519);
                    Pixel {
                        disparity: (r >> 20) as f32 * 0.25,
                        sigma: 0.5,
                        // About one pixel in seven is not valid.
                        status: if (r >> 8).is_multiple_of(7) {
                            Status::Mismatched
                        } else {
                            Status::Valid
                        },
                    }
                })
                .collect();
            let mut filtered = pixels.clone();
            median_filter(&mut filtered, w, h);
            for (i, (p, f)) in pixels.iter().zip(&filtered).enumerate() {
                let expected = if p.status == Status::Valid {
                    let (x, y) = (i % w, i / w);
                    let mut window: Vec<f32> = (y.saturating_sub(1)..(y + 2).min(h))
                        .flat_map(|ny| {
                            (x.saturating_sub(1)..(x + 2).min(w)).map(move |nx| ny * w + nx)
                        })
                        .filter(|&j| pixels[j].status == Status::Valid)
                        .map(|j| pixels[j].disparity)
                        .collect();
                    window.sort_by(f32::total_cmp);
                    window[window.len() / 2]
                } else {
                    p.disparity
                };
                assert_eq!(f.disparity, expected, "{w}x{h}, pixel {i}");
                assert_eq!(f.status, p.status);
            }
        }
    }
}
