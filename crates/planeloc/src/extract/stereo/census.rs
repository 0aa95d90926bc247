//! Census transform and its Hamming matching cost (steps 1–2 of the [stereo pipeline](super)),
//! the classical costs that stand in for the learned cost volume of [ACC22] §IV-A (SPEC §5).
//!
//! 1. grey levels, then a census transform ([`census()`]): one `u64` bit string per pixel
//!    comparing the centre with up to 7×7 neighbours (a sparse grid of stride
//!    `⌈radius/3⌉` for `census_radius > 3`, so the string always fits 64 bits), computed on
//!    a border-replicated copy so that the inner loops run over whole rows;
//! 2. matching cost `C(p, d)` = Hamming distance (popcount) between left census at `x` and
//!    right census at `x − d`, stored as `u8` (the right row is reversed so that the loop over
//!    `d` reads forwards); disparities reaching past the left border cost the number of
//!    census bits (the worst match).

use rayon::prelude::*;

use super::simd;
use crate::frame::{Image, RgbImage};

/// Grey levels (ITU-R BT.601 luma) of an RGB image.
pub(super) fn grey(image: &RgbImage) -> Image<u8> {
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
    let mut data = vec![0u64; w * h];
    if w > 0 && h > 0 {
        census_rows(image, radius, &offsets, &mut data);
    }
    let census = Image {
        width: image.width,
        height: image.height,
        data,
    };
    (census, offsets.len() as u32)
}

/// The bit strings of a non-empty image, rows in parallel.
fn census_rows(image: &Image<u8>, radius: usize, offsets: &[(isize, isize)], data: &mut [u64]) {
    let (w, h, r) = (image.width as usize, image.height as usize, radius as isize);
    // The image with `radius` replicated pixels on every side: no clamping in the loops.
    let pw = w + 2 * radius;
    let mut padded = Vec::with_capacity(pw * (h + 2 * radius));
    for py in 0..h + 2 * radius {
        let y = py.saturating_sub(radius).min(h - 1);
        let row = &image.data[y * w..(y + 1) * w];
        padded.extend(std::iter::repeat_n(row[0], radius));
        padded.extend_from_slice(row);
        padded.extend(std::iter::repeat_n(row[w - 1], radius));
    }
    data.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        simd::dispatch(
            #[inline(always)]
            || {
                let centre = &padded[(y + radius) * pw + radius..][..row.len()];
                for &(dx, dy) in offsets {
                    let start = (y as isize + r + dy) as usize * pw + (r + dx) as usize;
                    let neighbour = &padded[start..start + row.len()];
                    for ((bits, &n), &c) in row.iter_mut().zip(neighbour).zip(centre) {
                        *bits = (*bits << 1) | u64::from(n < c);
                    }
                }
            },
        )
    });
}

/// One row of Hamming costs: `C(x, d) = popcount(census_L(x) ⊕ census_R(x − d))`, the number
/// of census bits where `x − d` leaves the image.
#[inline(always)]
pub(super) fn cost_row(left: &[u64], right: &[u64], bits: u8, out: &mut [u8]) {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn census_marks_darker_neighbours() {
        let mut image = Image::filled(3, 3, 10u8);
        image.data[4] = 20;
        let (bits, count) = census(&image, 1);
        assert_eq!(count, 8);
        assert_eq!(bits.data[4], 0xff);
        assert_eq!(bits.data[0] & 0xff, 0b0000_0000);
    }
}
