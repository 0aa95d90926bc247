//! The outline of a segment's cell mask, for its hull ([RAS19] §3.1 hull; the traced
//! outline is ours, see [`super::hull`]).
//!
//! The largest 8-connected part of the mask ([`largest_component`]), its outer boundary
//! traced cell by cell (Moore neighbourhood, [`outer_boundary`]), split at cells it visits
//! twice into simple loops of which the largest is kept ([`largest_simple_loop`]: one-pixel
//! spurs and pinches fall away), and moved half a cell outward onto the cells' outer edges
//! ([`pixel_edge_outline`]). Everything here works on the grid of cells (pixels for cells of
//! one pixel); finding the largest part is one pass over the mask's runs, the rest costs
//! the perimeter.

use crate::segment::PixelRun;
use crate::union_find::UnionFind;

/// Clockwise 8-neighbourhood in image coordinates (y down), starting east.
const MOORE: [(i32, i32); 8] = [
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
    (0, -1),
    (1, -1),
];

/// Index in [`MOORE`] of a neighbour offset (`None` for `(0, 0)` or a non-neighbour).
fn moore_index(dx: i32, dy: i32) -> Option<usize> {
    MOORE.iter().position(|&o| o == (dx, dy))
}

/// First pixel (top-most, then left-most) and pixel count of the largest 8-connected part
/// of a mask given by raster-ordered runs: runs of consecutive rows that overlap or touch
/// diagonally are joined with union–find.
pub(super) fn largest_component(runs: &[PixelRun]) -> Option<((u32, u32), u64)> {
    let mut sets = UnionFind::new(runs.len());
    let row_starts: Vec<usize> = (0..runs.len())
        .filter(|&k| k == 0 || runs[k - 1].y != runs[k].y)
        .chain(std::iter::once(runs.len()))
        .collect();
    for rows in row_starts.windows(3) {
        let (above_rows, lo, hi) = (rows[0]..rows[1], rows[1], rows[2]);
        if runs[above_rows.start].y + 1 != runs[lo].y {
            continue;
        }
        let mut above = above_rows.start;
        for k in lo..hi {
            let (b0, b1) = (runs[k].x_start, runs[k].x_start + runs[k].len);
            // runs of the row above ending left of b0 − 1 touch neither this run nor later ones
            while above < lo && runs[above].x_start + runs[above].len < b0 {
                above += 1;
            }
            let mut j = above;
            while j < lo && runs[j].x_start <= b1 {
                sets.union(j, k);
                j += 1;
            }
        }
    }
    let mut size = vec![0u64; runs.len()];
    for (k, run) in runs.iter().enumerate() {
        size[sets.find(k)] += u64::from(run.len);
    }
    // roots are the smallest run index of their component, i.e. its first run
    let best = (0..runs.len()).max_by_key(|&k| (size[k], std::cmp::Reverse(k)))?;
    (size[best] > 0).then(|| ((runs[best].x_start, runs[best].y), size[best]))
}

/// The outer boundary of the 8-connected part of `{owner == index}` holding `start` (its
/// top-most, left-most pixel), traced clockwise by Moore-neighbour tracing with Jacob's
/// stopping rule: pixel indices in order, a pixel repeated where the part is one pixel thin.
pub(super) fn outer_boundary(
    owner: &[u32],
    width: usize,
    height: usize,
    start: (u32, u32),
    index: u32,
) -> Vec<u32> {
    let inside = |x: i64, y: i64| {
        x >= 0
            && y >= 0
            && (x as usize) < width
            && (y as usize) < height
            && owner[y as usize * width + x as usize] == index
    };
    // from pixel p with backtrack direction b (an outside neighbour), the next boundary
    // pixel clockwise and its backtrack direction
    let step = |(x, y): (i64, i64), b: usize| {
        (1..8).find_map(|k| {
            let dir = (b + k) % 8;
            let (dx, dy) = MOORE[dir];
            let (qx, qy) = (x + i64::from(dx), y + i64::from(dy));
            inside(qx, qy).then(|| {
                let (px, py) = MOORE[(b + k - 1) % 8];
                let back = moore_index(px - dx, py - dy).unwrap_or(4);
                ((qx, qy), back)
            })
        })
    };
    let s = (i64::from(start.0), i64::from(start.1));
    let pixel = |(x, y): (i64, i64)| (y as usize * width + x as usize) as u32;
    let mut ring = vec![pixel(s)];
    // the west neighbour of the top-left pixel is outside
    let Some(first) = step(s, 4) else {
        return ring;
    };
    let (mut p, mut b) = first;
    for _ in 0..4 * width * height + 8 {
        if p == s {
            // Jacob's rule: stop when leaving the start the same way as the first time
            match step(p, b) {
                Some(next) if next.0 == first.0 => break,
                _ => {}
            }
        }
        ring.push(pixel(p));
        match step(p, b) {
            Some(next) => (p, b) = next,
            None => break,
        }
    }
    ring
}

/// The loop of boundary pixel centres moved half a pixel outward (perpendicular to the
/// chord between each vertex's neighbours), so that the outline runs along the outer pixel
/// edges and a mask of `w × h` pixels spans about `w × h` pixels, not `(w − 1)(h − 1)`.
pub(super) fn pixel_edge_outline(ring: &[u32], width: usize) -> Vec<(f64, f64)> {
    let xy = |i: u32| ((i as usize % width) as f64, (i as usize / width) as f64);
    let n = ring.len();
    let twice_area: f64 = (0..n)
        .map(|k| {
            let ((ax, ay), (bx, by)) = (xy(ring[k]), xy(ring[(k + 1) % n]));
            ax * by - bx * ay
        })
        .sum();
    let side = if twice_area >= 0.0 { 0.5 } else { -0.5 };
    (0..n)
        .map(|k| {
            let (x, y) = xy(ring[k]);
            let (px, py) = xy(ring[(k + n - 1) % n]);
            let (nx, ny) = xy(ring[(k + 1) % n]);
            let (tx, ty) = (nx - px, ny - py);
            let len = tx.hypot(ty);
            if len > 0.0 {
                (x + side * ty / len, y - side * tx / len)
            } else {
                (x, y)
            }
        })
        .collect()
}

/// Splits a traced ring at pixels it visits more than once into simple loops and returns
/// the loop of largest area (spurs become loops of zero area and fall away).
pub(super) fn largest_simple_loop(ring: &[u32], width: usize) -> Vec<u32> {
    let xy = |i: u32| ((i as usize % width) as f64, (i as usize / width) as f64);
    let area = |lp: &[u32]| {
        let n = lp.len();
        (0..n)
            .map(|k| {
                let ((ax, ay), (bx, by)) = (xy(lp[k]), xy(lp[(k + 1) % n]));
                ax * by - bx * ay
            })
            .sum::<f64>()
            .abs()
    };
    let mut stack: Vec<u32> = Vec::with_capacity(ring.len());
    let mut position: std::collections::HashMap<u32, usize> = std::collections::HashMap::new();
    let mut best: (f64, Vec<u32>) = (0.0, Vec::new());
    for &pixel in ring {
        if let Some(&at) = position.get(&pixel) {
            let lp: Vec<u32> = stack.drain(at + 1..).collect();
            lp.iter().for_each(|q| {
                position.remove(q);
            });
            let mut closed = lp;
            closed.push(pixel);
            let a = area(&closed);
            if a > best.0 {
                best = (a, closed);
            }
        } else {
            position.insert(pixel, stack.len());
            stack.push(pixel);
        }
    }
    let a = area(&stack);
    if a > best.0 {
        best = (a, stack);
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::extract::felzenszwalb::NO_LABEL;
    use crate::segment::push_pixel;

    /// Owner image with the given pixels set to group 0, and its mask runs.
    fn owner_of(
        width: usize,
        height: usize,
        pixels: &[(usize, usize)],
    ) -> (Vec<u32>, Vec<PixelRun>) {
        let mut owner = vec![NO_LABEL; width * height];
        for &(x, y) in pixels {
            owner[y * width + x] = 0;
        }
        let mut runs = Vec::new();
        for (i, _) in owner.iter().enumerate().filter(|(_, o)| **o == 0) {
            push_pixel(&mut runs, (i % width) as u32, (i / width) as u32);
        }
        (owner, runs)
    }

    fn shoelace(ring: &[u32], width: usize) -> f64 {
        let xy = |i: u32| ((i as usize % width) as f64, (i as usize / width) as f64);
        let n = ring.len();
        0.5 * (0..n)
            .map(|k| {
                let ((ax, ay), (bx, by)) = (xy(ring[k]), xy(ring[(k + 1) % n]));
                ax * by - bx * ay
            })
            .sum::<f64>()
            .abs()
    }

    #[test]
    fn traced_outline_skips_spurs_pinches_and_small_parts() {
        let (w, h) = (30usize, 16usize);
        // 10 × 6 rectangle, a one-pixel spur to the right, a 3 × 3 lobe touching its
        // bottom-left corner diagonally, and a separate 2 × 2 blob
        let mut pixels: Vec<(usize, usize)> =
            (3..13).flat_map(|x| (2..8).map(move |y| (x, y))).collect();
        pixels.extend((13..17).map(|x| (x, 4)));
        pixels.extend((0..3).flat_map(|x| (8..11).map(move |y| (x, y))));
        pixels.extend([(25, 13), (26, 13), (25, 14), (26, 14)]);
        let (owner, runs) = owner_of(w, h, &pixels);
        let (start, size) = largest_component(&runs).unwrap();
        assert_eq!(start, (3, 2));
        assert_eq!(size, 60 + 4 + 9);
        let ring = outer_boundary(&owner, w, h, start, 0);
        let outline = largest_simple_loop(&ring, w);
        // the loop through the rectangle's boundary pixel centres; the spur's base pixel may
        // stay as a one-pixel bump, its tip and the lobe fall away
        let area = shoelace(&outline, w);
        assert!((45.0..=46.0).contains(&area), "area {area}: {ring:?}");
        assert!(
            outline
                .iter()
                .all(|&i| owner[i as usize] == 0 && (3..14).contains(&(i as usize % w))),
            "{outline:?}"
        );
        assert!(ring.len() > outline.len());
        // half a pixel outward: the 10 × 6 rectangle spans about 60 pixels
        let edges = pixel_edge_outline(&outline, w);
        let n = edges.len();
        let outward: f64 = 0.5
            * (0..n)
                .map(|k| {
                    let ((ax, ay), (bx, by)) = (edges[k], edges[(k + 1) % n]);
                    ax * by - bx * ay
                })
                .sum::<f64>()
                .abs();
        assert!((58.0..=62.0).contains(&outward), "outward area {outward}");
    }
}
