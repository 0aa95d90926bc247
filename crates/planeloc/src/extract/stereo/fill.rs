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
pub(super) fn fill(pixels: &[Pixel], w: usize, h: usize) -> Vec<(f32, f32)> {
    let own: Vec<f32> = pixels
        .iter()
        .map(|p| match p.status {
            Status::Valid => p.disparity,
            _ => f32::NAN,
        })
        .collect();
    let nearest: Vec<Vec<f32>> = DIRECTIONS
        .par_iter()
        .map(|&direction| nearest_valid(&own, w, h, direction))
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
/// `direction` (the pixel itself when valid); NaN when there is none. `own` is each pixel's
/// disparity when valid, else NaN. For `dy = 0` a scan along each row; otherwise each row
/// takes its invalid pixels from the finished row behind it, shifted by `dx` (a loop without
/// a carried dependency, which vectorises).
fn nearest_valid(own: &[f32], w: usize, h: usize, (dx, dy): (isize, isize)) -> Vec<f32> {
    let take = |own: f32, behind: f32| if own.is_nan() { behind } else { own };
    let mut out = own.to_vec();
    if dy == 0 {
        for row in out.chunks_exact_mut(w) {
            if dx > 0 {
                (1..w).for_each(|x| row[x] = take(row[x], row[x - 1]));
            } else {
                (1..w)
                    .rev()
                    .for_each(|x| row[x - 1] = take(row[x - 1], row[x]));
            }
        }
        return out;
    }
    // Pixels x whose source x − dx is in the image.
    let (first, last) = (dx.max(0) as usize, (w as isize + dx.min(0)) as usize);
    let shift_from = |current: &mut [f32], behind: &[f32]| {
        let sources = &behind[(first as isize - dx) as usize..];
        for (c, &b) in current[first..last].iter_mut().zip(sources) {
            *c = take(*c, b);
        }
    };
    if dy > 0 {
        for y in 1..h {
            let (done, rest) = out.split_at_mut(y * w);
            shift_from(&mut rest[..w], &done[(y - 1) * w..]);
        }
    } else {
        for y in (0..h.saturating_sub(1)).rev() {
            let (rest, done) = out.split_at_mut((y + 1) * w);
            shift_from(&mut rest[y * w..], &done[..w]);
        }
    }
    out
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
        let filled = fill(&pixels, w, h);
        assert_eq!(filled[5 * w + 5].0, 5.0);
        // σ_d covers the gap between the fill and the pixel's own winner.
        assert!(filled[5 * w + 5].1 >= 15.0);
    }
}
