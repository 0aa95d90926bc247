//! Felzenszwalb–Huttenlocher graph segmentation on a pixel grid (IJCV 2004), as used by
//! [RAS19] §3.1 (eq. 1) for the first, over-segmented patches; plus the masked Gaussian blur
//! run before it and the majority filter of labels run after it (reference code, SPEC §10).
//!
//! The graph is 8-connected through the four forward offsets `(1,0), (0,1), (1,1), (1,−1)`
//! and contains only pixels marked valid; the caller supplies the edge weight (for RGB-D
//! frames, eq. 1). Components merge when the edge weight does not exceed
//! `min(Int(C1) + k/|C1|, Int(C2) + k/|C2|)`; a second pass joins components smaller than
//! the minimum size along the remaining edges in weight order.
//!
//! Deliberate differences from the reference: edge weights are quantised to 1/64 and sorted
//! by a counting sort instead of a comparison sort (same order up to ties within 1/64, which
//! FH does not care about; it is what makes this stage a few milliseconds); the blur ignores
//! invalid pixels (normalised convolution) so that holes in the depth image do not bleed in.

/// Label of a pixel that belongs to no component (invalid input).
pub const NO_LABEL: u32 = u32::MAX;

/// Forward neighbour offsets `(dx, dy)`: with their mirror images, the 8-neighbourhood.
pub const FORWARD_OFFSETS: [(i32, i32); 4] = [(1, 0), (0, 1), (1, 1), (1, -1)];

/// Weight quantisation: weights are sorted and compared in steps of `1 / WEIGHT_SCALE`.
const WEIGHT_SCALE: f32 = 64.0;

/// Largest quantised weight; heavier edges are clamped to it (≈ 1024, four times the
/// intensity range: such edges never merge in the first pass).
const MAX_WEIGHT_KEY: usize = u16::MAX as usize;

/// Parameters of the graph segmentation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FhParams {
    /// Scale `k` of the threshold function `τ(C) = k / |C|`.
    pub k: f32,
    /// Components smaller than this many pixels are merged into a neighbour.
    pub min_component: u32,
}

/// A grid of pixels: size and per-pixel validity.
#[derive(Debug, Clone, Copy)]
pub struct Grid<'a> {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width * height` flags; invalid pixels are left out of the graph.
    pub valid: &'a [bool],
}

impl Grid<'_> {
    fn is_valid(&self, i: usize) -> bool {
        self.valid.get(i).copied().unwrap_or(false)
    }
}

/// Result of the segmentation: compact labels `0..count` in raster order of first
/// appearance, [`NO_LABEL`] for invalid pixels.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Components {
    /// Per-pixel label.
    pub labels: Vec<u32>,
    /// Number of components.
    pub count: u32,
}

/// Disjoint sets with union by size and path halving.
struct DisjointSets {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl DisjointSets {
    fn new(n: usize) -> Self {
        Self {
            parent: (0..n as u32).collect(),
            size: vec![1; n],
        }
    }

    fn find(&mut self, mut i: usize) -> usize {
        while let Some(&p) = self.parent.get(i) {
            let p = p as usize;
            if p == i {
                break;
            }
            let grand = self.parent.get(p).copied().unwrap_or(p as u32);
            if let Some(slot) = self.parent.get_mut(i) {
                *slot = grand;
            }
            i = grand as usize;
        }
        i
    }

    fn size(&self, root: usize) -> u32 {
        self.size.get(root).copied().unwrap_or(0)
    }

    /// Joins two roots; returns the new root.
    fn union(&mut self, a: usize, b: usize) -> usize {
        let (big, small) = if self.size(a) >= self.size(b) {
            (a, b)
        } else {
            (b, a)
        };
        let small_size = self.size(small);
        if let Some(p) = self.parent.get_mut(small) {
            *p = big as u32;
        }
        if let Some(s) = self.size.get_mut(big) {
            *s += small_size;
        }
        big
    }
}

/// Index deltas of [`FORWARD_OFFSETS`] in a row-major image of the given width.
fn offset_deltas(width: usize) -> [isize; 4] {
    FORWARD_OFFSETS.map(|(dx, dy)| dy as isize * width as isize + dx as isize)
}

/// Edge `code = pixel * 4 + offset index` of every valid forward edge, sorted by quantised
/// weight (counting sort), together with the quantised weights in the same order.
fn sorted_edges<F>(grid: &Grid<'_>, weight: &F) -> (Vec<u32>, Vec<u16>)
where
    F: Fn(usize, usize) -> f32,
{
    let (width, height) = (grid.width, grid.height);
    let mut edges: Vec<(u32, u16)> = Vec::with_capacity(width * height * FORWARD_OFFSETS.len());
    let mut counts = vec![0u32; MAX_WEIGHT_KEY + 1];
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            if !grid.is_valid(i) {
                continue;
            }
            for (dir, &(dx, dy)) in FORWARD_OFFSETS.iter().enumerate() {
                let (nx, ny) = (x as i64 + dx as i64, y as i64 + dy as i64);
                if nx < 0 || ny < 0 || nx >= width as i64 || ny >= height as i64 {
                    continue;
                }
                let j = ny as usize * width + nx as usize;
                if !grid.is_valid(j) {
                    continue;
                }
                let w = weight(i, j);
                let key = if w.is_finite() {
                    ((w.max(0.0) * WEIGHT_SCALE) as usize).min(MAX_WEIGHT_KEY)
                } else {
                    MAX_WEIGHT_KEY
                };
                counts[key] += 1;
                edges.push(((i * 4 + dir) as u32, key as u16));
            }
        }
    }
    // exclusive prefix sums: first output slot of each key
    let mut next = 0u32;
    for c in counts.iter_mut() {
        let here = *c;
        *c = next;
        next += here;
    }
    let mut codes = vec![0u32; edges.len()];
    let mut keys = vec![0u16; edges.len()];
    for &(code, key) in &edges {
        let slot = &mut counts[key as usize];
        codes[*slot as usize] = code;
        keys[*slot as usize] = key;
        *slot += 1;
    }
    (codes, keys)
}

/// Both endpoints of an edge code produced by [`sorted_edges`] (in range by construction).
fn endpoints(deltas: &[isize; 4], code: u32) -> (usize, usize) {
    let i = (code / 4) as usize;
    (i, (i as isize + deltas[(code % 4) as usize]) as usize)
}

/// Segments the valid pixels of `grid` with edge weights `weight(i, j)` (pixel indices).
pub fn segment_grid<F>(grid: &Grid<'_>, weight: F, params: &FhParams) -> Components
where
    F: Fn(usize, usize) -> f32,
{
    let n = grid.width * grid.height;
    let (codes, keys) = sorted_edges(grid, &weight);
    let deltas = offset_deltas(grid.width);
    let mut sets = DisjointSets::new(n);
    let mut threshold = vec![params.k; n];
    for (&code, &key) in codes.iter().zip(&keys) {
        let (i, j) = endpoints(&deltas, code);
        let (a, b) = (sets.find(i), sets.find(j));
        if a == b {
            continue;
        }
        let w = key as f32 / WEIGHT_SCALE;
        let ta = threshold.get(a).copied().unwrap_or(0.0);
        let tb = threshold.get(b).copied().unwrap_or(0.0);
        if w <= ta && w <= tb {
            let root = sets.union(a, b);
            let size = sets.size(root).max(1) as f32;
            if let Some(t) = threshold.get_mut(root) {
                *t = w + params.k / size;
            }
        }
    }
    for &code in &codes {
        let (i, j) = endpoints(&deltas, code);
        let (a, b) = (sets.find(i), sets.find(j));
        if a != b && (sets.size(a) < params.min_component || sets.size(b) < params.min_component) {
            sets.union(a, b);
        }
    }
    compact_labels(grid, &mut sets)
}

/// Numbers the roots `0..count` in raster order of first appearance.
fn compact_labels(grid: &Grid<'_>, sets: &mut DisjointSets) -> Components {
    let n = grid.width * grid.height;
    let mut root_label = vec![NO_LABEL; n];
    let mut labels = vec![NO_LABEL; n];
    let mut count = 0u32;
    for (i, label) in labels.iter_mut().enumerate() {
        if !grid.is_valid(i) {
            continue;
        }
        let root = sets.find(i);
        if let Some(slot) = root_label.get_mut(root) {
            if *slot == NO_LABEL {
                *slot = count;
                count += 1;
            }
            *label = *slot;
        }
    }
    Components { labels, count }
}

/// Odd Gaussian kernel of standard deviation `sigma`, radius `⌈3σ⌉`, normalised.
fn gaussian_kernel(sigma: f32) -> Vec<f32> {
    let radius = (3.0 * sigma).ceil().max(0.0) as i32;
    let mut kernel: Vec<f32> = (-radius..=radius)
        .map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f32 = kernel.iter().sum();
    kernel.iter_mut().for_each(|v| *v /= sum);
    kernel
}

/// One separable pass of a masked convolution along x or y: sums of `kernel·value` and of
/// `kernel·weight`, the kernel clipped at the image border.
fn convolve_pass(
    values: &[f32],
    weights: &[f32],
    width: usize,
    height: usize,
    along_x: bool,
    kernel: &[f32],
) -> (Vec<f32>, Vec<f32>) {
    let radius = kernel.len() / 2;
    let (extent, stride) = if along_x { (width, 1) } else { (height, width) };
    let mut out_v = vec![0.0f32; values.len()];
    let mut out_w = vec![0.0f32; values.len()];
    for y in 0..height {
        for x in 0..width {
            let pos = if along_x { x } else { y };
            let i = y * width + x;
            let t_lo = radius.saturating_sub(pos);
            let t_hi = kernel.len().min(extent + radius - pos);
            let (mut sv, mut sw) = (0.0f32, 0.0f32);
            for (t, &k) in kernel.iter().enumerate().take(t_hi).skip(t_lo) {
                let s = i + t * stride - radius * stride;
                sv += k * values[s];
                sw += k * weights[s];
            }
            out_v[i] = sv;
            out_w[i] = sw;
        }
    }
    (out_v, out_w)
}

/// Gaussian blur of `values` over the valid pixels only (normalised convolution): each valid
/// output pixel is the kernel-weighted mean of the valid pixels around it; invalid pixels
/// come out as 0. `sigma ≤ 0` returns the input with invalid pixels zeroed.
pub fn masked_gaussian_blur(grid: &Grid<'_>, values: &[f32], sigma: f32) -> Vec<f32> {
    let masked: Vec<f32> = values
        .iter()
        .zip(grid.valid)
        .map(|(&v, &ok)| if ok { v } else { 0.0 })
        .collect();
    if sigma.is_nan() || sigma <= 0.0 {
        return masked;
    }
    let kernel = gaussian_kernel(sigma);
    let weights: Vec<f32> = grid.valid.iter().map(|&ok| f32::from(ok)).collect();
    let (hv, hw) = convolve_pass(&masked, &weights, grid.width, grid.height, true, &kernel);
    let (vv, vw) = convolve_pass(&hv, &hw, grid.width, grid.height, false, &kernel);
    vv.iter()
        .zip(&vw)
        .zip(grid.valid)
        .map(|((&v, &w), &ok)| if ok && w > 0.0 { v / w } else { 0.0 })
        .collect()
}

/// For every pixel, whether the labels `x − r ..= x + r` of its row (clipped to the image)
/// all equal its own.
fn row_uniform(labels: &[u32], width: usize, radius: usize) -> Vec<bool> {
    let mut uniform = vec![false; labels.len()];
    for (row, out) in labels.chunks(width).zip(uniform.chunks_mut(width)) {
        let mut start = 0;
        while start < row.len() {
            let label = row.get(start).copied().unwrap_or(NO_LABEL);
            let end = start + row[start..].iter().take_while(|&&l| l == label).count();
            for x in start..end {
                let left_ok = x - start >= radius || start == 0;
                let right_ok = end - x > radius || end == row.len();
                if let Some(o) = out.get_mut(x) {
                    *o = left_ok && right_ok;
                }
            }
            start = end;
        }
    }
    uniform
}

/// Majority (mode) filter of labels over a `size × size` window: each labelled pixel takes
/// the most frequent label among the labelled pixels of its window (ties keep the pixel's
/// own label, then the smallest). Unlabelled pixels stay unlabelled. A fast path skips
/// pixels whose whole window carries their own label.
pub fn majority_filter(labels: &[u32], width: usize, height: usize, size: usize) -> Vec<u32> {
    let radius = size / 2;
    if radius == 0 || width == 0 {
        return labels.to_vec();
    }
    let uniform = row_uniform(labels, width, radius);
    let mut out = labels.to_vec();
    let mut window: Vec<u32> = Vec::with_capacity((2 * radius + 1).pow(2));
    let mut counts: Vec<(u32, u32)> = Vec::new();
    for y in 0..height {
        let (y0, y1) = (y.saturating_sub(radius), (y + radius).min(height - 1));
        for x in 0..width {
            let i = y * width + x;
            let own = labels.get(i).copied().unwrap_or(NO_LABEL);
            if own == NO_LABEL {
                continue;
            }
            let interior = (y0..=y1).all(|yy| {
                let j = yy * width + x;
                uniform.get(j).copied().unwrap_or(false) && labels.get(j) == Some(&own)
            });
            if interior {
                continue;
            }
            let (x0, x1) = (x.saturating_sub(radius), (x + radius).min(width - 1));
            window.clear();
            for yy in y0..=y1 {
                let row = labels.get(yy * width + x0..=yy * width + x1).unwrap_or(&[]);
                window.extend(row.iter().copied().filter(|&l| l != NO_LABEL));
            }
            if let Some(o) = out.get_mut(i) {
                *o = mode_of(&window, own, &mut counts);
            }
        }
    }
    out
}

/// Most frequent value; ties prefer `own`, then the smallest value. Windows hold few distinct
/// labels, so a linear list of `(label, count)` beats sorting.
fn mode_of(values: &[u32], own: u32, counts: &mut Vec<(u32, u32)>) -> u32 {
    counts.clear();
    for &v in values {
        match counts.iter_mut().find(|(label, _)| *label == v) {
            Some((_, c)) => *c += 1,
            None => counts.push((v, 1)),
        }
    }
    let own_count = counts
        .iter()
        .find(|(l, _)| *l == own)
        .map_or(0, |&(_, c)| c);
    counts
        .iter()
        .fold((own, own_count), |(best, best_count), &(l, c)| {
            if c > best_count || (c == best_count && best != own && l < best) {
                (l, c)
            } else {
                (best, best_count)
            }
        })
        .0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all_valid(n: usize) -> Vec<bool> {
        vec![true; n]
    }

    #[test]
    fn two_flat_halves_give_two_components() {
        let (w, h) = (40usize, 20usize);
        let values: Vec<f32> = (0..w * h)
            .map(|i| if i % w < 20 { 10.0 } else { 200.0 })
            .collect();
        let valid = all_valid(w * h);
        let grid = Grid {
            width: w,
            height: h,
            valid: &valid,
        };
        let params = FhParams {
            k: 20.0,
            min_component: 10,
        };
        let comps = segment_grid(&grid, |i, j| (values[i] - values[j]).abs(), &params);
        assert_eq!(comps.count, 2);
        assert_eq!(comps.labels[0], 0);
        assert_eq!(comps.labels[w - 1], 1);
        assert!(comps.labels.iter().all(|&l| l < 2));
    }

    #[test]
    fn invalid_pixels_are_unlabelled_and_split_components() {
        let (w, h) = (30usize, 10usize);
        let valid: Vec<bool> = (0..w * h).map(|i| i % w != 15).collect();
        let grid = Grid {
            width: w,
            height: h,
            valid: &valid,
        };
        let params = FhParams {
            k: 20.0,
            min_component: 5,
        };
        let comps = segment_grid(&grid, |_, _| 0.0, &params);
        assert_eq!(comps.count, 2);
        assert_eq!(comps.labels[15], NO_LABEL);
        assert_ne!(comps.labels[14], comps.labels[16]);
    }

    #[test]
    fn small_components_are_merged() {
        let (w, h) = (30usize, 30usize);
        // a 3×3 bright speck in a dark field
        let values: Vec<f32> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                if (10..13).contains(&x) && (10..13).contains(&y) {
                    255.0
                } else {
                    0.0
                }
            })
            .collect();
        let valid = all_valid(w * h);
        let grid = Grid {
            width: w,
            height: h,
            valid: &valid,
        };
        let keep = segment_grid(
            &grid,
            |i, j| (values[i] - values[j]).abs(),
            &FhParams {
                k: 1.0,
                min_component: 1,
            },
        );
        assert_eq!(keep.count, 2);
        let merged = segment_grid(
            &grid,
            |i, j| (values[i] - values[j]).abs(),
            &FhParams {
                k: 1.0,
                min_component: 20,
            },
        );
        assert_eq!(merged.count, 1);
    }

    #[test]
    fn masked_blur_ignores_invalid_pixels() {
        let (w, h) = (9usize, 9usize);
        let valid: Vec<bool> = (0..w * h).map(|i| i != 40).collect();
        let mut values = vec![2.0f32; w * h];
        values[40] = 1000.0; // garbage under the invalid pixel
        let grid = Grid {
            width: w,
            height: h,
            valid: &valid,
        };
        let out = masked_gaussian_blur(&grid, &values, 0.8);
        for (i, v) in out.iter().enumerate() {
            if i == 40 {
                assert_eq!(*v, 0.0);
            } else {
                assert!((v - 2.0).abs() < 1e-5, "pixel {i}: {v}");
            }
        }
    }

    #[test]
    fn blur_smooths_a_step() {
        let (w, h) = (10usize, 3usize);
        let values: Vec<f32> = (0..w * h)
            .map(|i| if i % w < 5 { 0.0 } else { 10.0 })
            .collect();
        let valid = all_valid(w * h);
        let grid = Grid {
            width: w,
            height: h,
            valid: &valid,
        };
        let out = masked_gaussian_blur(&grid, &values, 0.8);
        assert!(out[4] > 0.5 && out[4] < 5.0);
        assert!(out[5] > 5.0 && out[5] < 9.5);
        assert!(out[0].abs() < 1e-6 && (out[9] - 10.0).abs() < 1e-5);
    }

    #[test]
    fn majority_filter_removes_isolated_labels_and_keeps_unlabelled() {
        let (w, h) = (7usize, 7usize);
        let mut labels = vec![1u32; w * h];
        labels[24] = 2; // isolated pixel in the middle
        labels[0] = NO_LABEL;
        let out = majority_filter(&labels, w, h, 5);
        assert_eq!(out[24], 1);
        assert_eq!(out[0], NO_LABEL);
        assert!(out.iter().skip(1).all(|&l| l == 1));
    }

    #[test]
    fn majority_filter_keeps_straight_boundaries() {
        let (w, h) = (12usize, 6usize);
        let labels: Vec<u32> = (0..w * h).map(|i| u32::from(i % w >= 6)).collect();
        assert_eq!(majority_filter(&labels, w, h, 5), labels);
    }

    #[test]
    fn mode_prefers_own_label_on_ties() {
        let mut counts = Vec::new();
        assert_eq!(mode_of(&[3, 3, 5, 5], 5, &mut counts), 5);
        assert_eq!(mode_of(&[5, 5, 3, 3], 7, &mut counts), 3);
        assert_eq!(mode_of(&[3, 5, 5, 5], 3, &mut counts), 5);
        assert_eq!(mode_of(&[9, 4, 4, 9, 1], 1, &mut counts), 4);
    }
}
