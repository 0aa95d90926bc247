//! Median filter and speckle removal of the selected disparities (step 6 of the [stereo
//! pipeline](super); ours, not in the papers, which take the disparity of [ACC22] §IV-A from a
//! learned matcher).
//!
//! 6. a 3×3 median of the valid disparities, then speckle removal: valid regions
//!    (4-connected, steps ≤ `speckle_range`) under `speckle_window` pixels become mismatched.

use rayon::prelude::*;

use super::Params;
use super::select::{Pixel, Status};

/// 3×3 median of the valid disparities around each valid pixel.
pub(super) fn median_filter(pixels: &[Pixel], w: usize, h: usize) -> Vec<Pixel> {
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
            p.disparity = if n == window.len() {
                median_of_9(window)
            } else {
                let window = &mut window[..n];
                window.sort_unstable_by(f32::total_cmp);
                window[n / 2]
            };
        }
    });
    out
}

/// Median of 9 values by a fixed exchange network (19 compare-exchanges that leave the
/// median at position 4; N. Devillard, "Fast median search: an ANSI C implementation", 1998),
/// the common case of the filter: a full window. Disparities are never NaN or −0, so `<`
/// orders them as `total_cmp` does.
fn median_of_9(mut v: [f32; 9]) -> f32 {
    const EXCHANGES: [(usize, usize); 19] = [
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
        (4, 2),
    ];
    for (a, b) in EXCHANGES {
        // Selects rather than `f32::min`/`max`, whose NaN rules cost extra instructions.
        let (x, y) = (v[a], v[b]);
        (v[a], v[b]) = if y < x { (y, x) } else { (x, y) };
    }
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
}
