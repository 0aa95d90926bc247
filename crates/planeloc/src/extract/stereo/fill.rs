//! Fill of the pixels that are not valid, and the σ_d of the fill (step 7 of the [stereo
//! pipeline](super); Hirschmüller 2008 §3.4), so that the disparity and σ_d of [ACC22] §IV-A
//! are dense.
//!
//! 7. fill: every pixel that is not valid takes, from the nearest valid disparities along 8
//!    directions, the second smallest if occluded (the background, which occlusions lie on)
//!    or the median if mismatched (Hirschmüller 2008 §3.4); its `σ_d` is widened to
//!    `sqrt(σ_d² + (d_fill − d_own)² + (spread/2)²)`, `d_own` its own winner and `spread` the
//!    range of the 8 candidates, so that the output is dense and the uncertainty of the fill is
//!    stated. [`DisparityMap::consistent`] marks the pixels that were not filled.
//!
//! [`DisparityMap::consistent`]: super::DisparityMap::consistent

use rayon::prelude::*;

use super::select::{Pixel, Status};

/// Steps across columns of the directions that come from the row behind (`dy = ±1`): straight,
/// from the column before, from the column after. With the two along the row (`dy = 0`,
/// `dx = ±1`), the 8 directions along which an invalid pixel looks for its nearest valid
/// neighbour.
const ACROSS: [isize; 3] = [0, 1, -1];

/// Disparity and σ_d of every pixel: valid pixels keep theirs; the others take, from the
/// nearest valid disparities along the 8 directions, the second smallest (occluded:
/// background) or the median (mismatched) (Hirschmüller 2008 §3.4), and their σ_d is widened
/// (module doc).
///
/// The nearest valid disparity along a direction that comes from the row behind is carried
/// from row to row, by a sweep down the image and one up it (run in parallel), which keep
/// those of the invalid pixels; the two along a row are scans of the row itself, rows in
/// parallel.
pub(super) fn fill(pixels: &[Pixel], w: usize, h: usize) -> (Vec<f32>, Vec<f32>) {
    let own: Vec<f32> = pixels
        .iter()
        .map(|p| match p.status {
            Status::Valid => p.disparity,
            _ => f32::NAN,
        })
        .collect();
    let invalid: Vec<usize> = (0..pixels.len())
        .filter(|&i| pixels[i].status != Status::Valid)
        .collect();
    let (down, up) = rayon::join(
        || sweep_nearest(&own, &invalid, w, h, 1),
        || sweep_nearest(&own, &invalid, w, h, -1),
    );
    let mut disparity: Vec<f32> = pixels.iter().map(|p| p.disparity).collect();
    let mut sigma: Vec<f32> = pixels.iter().map(|p| p.sigma).collect();
    let rows = disparity.par_chunks_mut(w).zip(sigma.par_chunks_mut(w));
    rows.enumerate().for_each(|(y, (disparity, sigma))| {
        let start = y * w;
        let own_row = &own[start..start + w];
        let (from_left, from_right) = (row_nearest(own_row, 1), row_nearest(own_row, -1));
        for k in row_slots(&invalid, w, y) {
            let x = invalid[k] - start;
            let [a, b, c] = down[k];
            let [d, e, f] = up[k];
            let candidates = [from_left[x], from_right[x], a, b, c, d, e, f];
            if let Some((value, spread)) = fill_value(pixels[invalid[k]], candidates) {
                (disparity[x], sigma[x]) = (value, spread);
            }
        }
    });
    (disparity, sigma)
}

/// The fill of an invalid pixel `p` from the nearest valid disparities of the 8 directions
/// (NaN where there is none): `(disparity, σ_d)`, or `None` when there is none at all.
fn fill_value(p: Pixel, nearest: [f32; 8]) -> Option<(f32, f32)> {
    let mut candidates = [0.0f32; 8];
    let mut n = 0;
    for d in nearest.into_iter().filter(|d| d.is_finite()) {
        candidates[n] = d;
        n += 1;
    }
    if n == 0 {
        return None;
    }
    let found = &mut candidates[..n];
    found.sort_unstable_by(f32::total_cmp);
    let pick = match p.status {
        Status::Occluded => n.min(2) - 1,
        _ => n / 2,
    };
    let value = found[pick];
    let gap = value - p.disparity;
    let spread = found[n - 1] - found[0];
    let sigma = (p.sigma * p.sigma + gap * gap + 0.25 * spread * spread).sqrt();
    Some((value, sigma))
}

/// The positions in `invalid` (pixel indices in image order) of the invalid pixels of row `y`.
fn row_slots(invalid: &[usize], w: usize, y: usize) -> std::ops::Range<usize> {
    let first = invalid.partition_point(|&i| i < y * w);
    first..first + invalid[first..].partition_point(|&i| i < (y + 1) * w)
}

/// `own` where it is a valid disparity, else `behind`.
#[inline(always)]
fn take(own: f32, behind: f32) -> f32 {
    if own.is_nan() { behind } else { own }
}

/// For each pixel of a row, the nearest valid disparity reached by stepping back along the
/// row by `dx` (the pixel itself when valid; NaN when there is none). `own` holds the row's
/// disparities where valid, else NaN.
fn row_nearest(own: &[f32], dx: isize) -> Vec<f32> {
    let mut row = own.to_vec();
    let w = row.len();
    if dx > 0 {
        (1..w).for_each(|x| row[x] = take(row[x], row[x - 1]));
    } else {
        (1..w)
            .rev()
            .for_each(|x| row[x - 1] = take(row[x - 1], row[x]));
    }
    row
}

/// For each invalid pixel (`invalid`, in image order), the nearest valid disparity reached by
/// stepping back along each direction `(dx, dy)` of [`ACROSS`] × `dy` (NaN when there is
/// none): row after row in the order of `dy`, each row takes its invalid pixels' values from
/// the finished row behind it, shifted by `dx` (a loop without a carried dependency, which
/// vectorises).
fn sweep_nearest(own: &[f32], invalid: &[usize], w: usize, h: usize, dy: isize) -> Vec<[f32; 3]> {
    let mut found = vec![[f32::NAN; 3]; invalid.len()];
    let mut behind: [Vec<f32>; 3] = std::array::from_fn(|_| vec![f32::NAN; w]);
    let mut current = behind.clone();
    let rows: Vec<usize> = if dy > 0 {
        (0..h).collect()
    } else {
        (0..h).rev().collect()
    };
    for (index, &y) in rows.iter().enumerate() {
        let own_row = &own[y * w..(y + 1) * w];
        for ((row, previous), &dx) in current.iter_mut().zip(&behind).zip(&ACROSS) {
            row.copy_from_slice(own_row);
            if index == 0 {
                continue;
            }
            // Pixels x whose source x − dx is in the image.
            let (first, last) = (dx.max(0) as usize, (w as isize + dx.min(0)) as usize);
            let sources = &previous[(first as isize - dx) as usize..];
            for (c, &b) in row[first..last].iter_mut().zip(sources) {
                *c = take(*c, b);
            }
        }
        let slots = row_slots(invalid, w, y);
        for (slot, &i) in found[slots.clone()].iter_mut().zip(&invalid[slots]) {
            *slot = std::array::from_fn(|k| current[k][i - y * w]);
        }
        std::mem::swap(&mut behind, &mut current);
    }
    found
}

#[cfg(test)]
mod tests {
    use super::super::Params;
    use super::super::filter::remove_speckles;
    use super::super::tests::config;
    use super::*;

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
        let (disparity, sigma) = fill(&pixels, w, h);
        assert_eq!(disparity[5 * w + 5], 5.0);
        // σ_d covers the gap between the fill and the pixel's own winner.
        assert!(sigma[5 * w + 5] >= 15.0);
    }

    /// The fill equals its definition written out: for each invalid pixel, walk back along
    /// each of the 8 directions to the first valid pixel, then pick as [`fill_value`] does.
    #[test]
    fn fill_matches_walking_the_eight_directions() {
        const DIRECTIONS: [(isize, isize); 8] = [
            (1, 0),
            (-1, 0),
            (0, 1),
            (1, 1),
            (-1, 1),
            (0, -1),
            (1, -1),
            (-1, -1),
        ];
        for (w, h, seed) in [(1, 1, 1u64), (1, 9, 2), (9, 1, 3), (17, 13, 4), (40, 31, 5)] {
            let mut state = seed;
            let mut next = move || {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1);
                (state >> 33) as u32
            };
            let pixels: Vec<Pixel> = (0..w * h)
                .map(|_| Pixel {
                    disparity: (next() % 50) as f32 * 0.5,
                    sigma: 0.25,
                    status: match next() % 5 {
                        0 => Status::Occluded,
                        1 => Status::Mismatched,
                        _ => Status::Valid,
                    },
                })
                .collect();
            let (disparity, sigma) = fill(&pixels, w, h);
            for (i, p) in pixels.iter().enumerate() {
                let expected = if p.status == Status::Valid {
                    Some((p.disparity, p.sigma))
                } else {
                    let (x, y) = ((i % w) as isize, (i / w) as isize);
                    let nearest = DIRECTIONS.map(|(dx, dy)| {
                        let walk = (1..).map(|k| (x - k * dx, y - k * dy));
                        let inside = walk.take_while(|&(qx, qy)| {
                            (0..w as isize).contains(&qx) && (0..h as isize).contains(&qy)
                        });
                        let valid = inside
                            .map(|(qx, qy)| pixels[qy as usize * w + qx as usize])
                            .find(|q| q.status == Status::Valid);
                        valid.map_or(f32::NAN, |q| q.disparity)
                    });
                    fill_value(*p, nearest).or(Some((p.disparity, p.sigma)))
                };
                assert_eq!(
                    Some((disparity[i], sigma[i])),
                    expected,
                    "{w}x{h}, pixel {i}"
                );
            }
        }
    }
}
