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
//! Design (what makes this stage a few milliseconds rather than the reference's hundred):
//! - Edge weights are quantised to 1/64 into `u16` keys, computed row by row per offset into
//!   flat buffers (a whole row per call of [`EdgeWeights::row`], so that the caller's weight
//!   vectorises), and ordered by a counting sort (stable: raster order, then offset, within
//!   one key) instead of a comparison sort of floats. The order equals a sort of the true
//!   weights up to ties within 1/64, which FH does not care about.
//! - Union–find with union by size and path halving; the parent array is separate from
//!   sizes and thresholds, so the finds walk a compact array.
//! - The minimum-size pass visits only the edges the first pass rejected: every other edge
//!   already joins one component, so the result is that of a pass over all edges.
//! - The blur ignores invalid pixels (normalised convolution) so that holes in the depth image
//!   do not bleed in; it runs as two separable passes of whole-row multiply–adds that the
//!   compiler vectorises, and skips the weight channel when every pixel is valid.
//! - The majority filter computes the mode only where the window is not uniform: a pixel
//!   whose whole window carries its own label keeps it (the mode of a uniform window), found
//!   with per-row run lengths.

/// Label of a pixel that belongs to no component (invalid input).
pub const NO_LABEL: u32 = u32::MAX;

/// Forward neighbour offsets `(dx, dy)`: with their mirror images, the 8-neighbourhood.
pub const FORWARD_OFFSETS: [(i32, i32); 4] = [(1, 0), (0, 1), (1, 1), (1, -1)];

/// Weight quantisation: weights are sorted and compared in steps of `1 / WEIGHT_SCALE`.
const WEIGHT_SCALE: f32 = 64.0;

/// Key of an absent edge (an endpoint invalid or outside the image).
const NO_EDGE: u16 = u16::MAX;

/// Largest quantised weight; heavier edges are clamped to it (≈ 1024, four times the
/// intensity range: such edges never merge in the first pass).
const MAX_WEIGHT_KEY: u16 = u16::MAX - 1;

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

    /// Number of pixels, `width × height`.
    fn len(&self) -> usize {
        self.width * self.height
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

/// Disjoint sets with union by size and path halving, with the FH threshold
/// `Int(C) + k/|C|` per root. Parents sit in their own array: finds, the bulk of the work,
/// touch nothing else, so the array they walk stays in cache. A root's size and threshold,
/// read together by every merge test, share one entry (one cache miss instead of two).
struct DisjointSets {
    parent: Vec<u32>,
    roots: Vec<RootData>,
}

/// Size and FH threshold of a component, valid at its root.
#[derive(Debug, Clone, Copy)]
struct RootData {
    size: u32,
    threshold: f32,
}

impl DisjointSets {
    /// `n` singletons of one pixel each, threshold `k`.
    fn new(n: usize, k: f32) -> Self {
        Self {
            parent: (0..n as u32).collect(),
            roots: vec![
                RootData {
                    size: 1,
                    threshold: k
                };
                n
            ],
        }
    }

    /// Singletons of `sizes[i]` pixels each (at least one), threshold `k / size`.
    fn with_sizes(sizes: &[u32], k: f32) -> Self {
        Self {
            parent: (0..sizes.len() as u32).collect(),
            roots: sizes
                .iter()
                .map(|&s| {
                    let size = s.max(1);
                    RootData {
                        size,
                        threshold: k / size as f32,
                    }
                })
                .collect(),
        }
    }

    /// Root of `i` (`i` must be a node index).
    fn find(&mut self, mut i: usize) -> usize {
        loop {
            let p = self.parent[i] as usize;
            if p == i {
                return i;
            }
            let grand = self.parent[p];
            self.parent[i] = grand;
            i = grand as usize;
        }
    }

    fn size(&self, root: usize) -> u32 {
        self.roots[root].size
    }

    fn threshold(&self, root: usize) -> f32 {
        self.roots[root].threshold
    }

    fn set_threshold(&mut self, root: usize, threshold: f32) {
        self.roots[root].threshold = threshold;
    }

    /// Joins two roots; returns the new root.
    fn union(&mut self, a: usize, b: usize) -> usize {
        let (big, small) = if self.roots[a].size >= self.roots[b].size {
            (a, b)
        } else {
            (b, a)
        };
        self.parent[small] = big as u32;
        self.roots[big].size += self.roots[small].size;
        big
    }
}

/// Index deltas of [`FORWARD_OFFSETS`] in a row-major image of the given width.
fn offset_deltas(width: usize) -> [isize; 4] {
    FORWARD_OFFSETS.map(|(dx, dy)| dy as isize * width as isize + dx as isize)
}

/// Quantised key of weight `w` (non-finite weights get the largest key).
fn weight_key(w: f32) -> u16 {
    if w.is_finite() {
        (w.max(0.0) * WEIGHT_SCALE).min(f32::from(MAX_WEIGHT_KEY)) as u16
    } else {
        MAX_WEIGHT_KEY
    }
}

/// The rows of a `width × height` row-major image in which forward offset `(dx, dy)` (one of
/// [`FORWARD_OFFSETS`]) stays inside the image, as `(here, there, len)`: the edges from pixels
/// `here..here + len` go to `there..there + len`.
pub fn forward_rows(
    width: usize,
    height: usize,
    (dx, dy): (i32, i32),
) -> impl Iterator<Item = (usize, usize, usize)> {
    let rows = if dy < 0 {
        1..height
    } else {
        0..height.saturating_sub(dy as usize)
    };
    let len = width.saturating_sub(dx as usize);
    rows.map(move |y| {
        let there_row = (y as isize + dy as isize) as usize;
        (y * width, there_row * width + dx as usize, len)
    })
}

/// Edge weights of a pixel grid, asked for a run of edges at a time so that an
/// implementation over flat buffers can compute a whole row in one vectorised loop.
pub trait EdgeWeights {
    /// `out[x]` = weight of the edge from pixel `here + x` to pixel `there + x`, for every
    /// `x < out.len()`. Called for pairs with an invalid endpoint too; those weights are
    /// ignored, so any value (NaN included) will do.
    fn row(&self, here: usize, there: usize, out: &mut [f32]);
}

/// Any `weight(i, j)` closure, edge by edge.
impl<F: Fn(usize, usize) -> f32> EdgeWeights for F {
    fn row(&self, here: usize, there: usize, out: &mut [f32]) {
        for (x, o) in out.iter_mut().enumerate() {
            *o = self(here + x, there + x);
        }
    }
}

/// Quantised weight of every forward edge, one buffer per offset: `keys[dir][i]` belongs to
/// the edge from pixel `i` to `i + delta[dir]`, [`NO_EDGE`] where that edge does not exist.
fn edge_keys<W: EdgeWeights>(grid: &Grid<'_>, weights: &W) -> [Vec<u16>; 4] {
    let (width, height) = (grid.width, grid.height);
    let mut valid = grid.valid.get(..grid.len()).unwrap_or(grid.valid).to_vec();
    valid.resize(grid.len(), false);
    let mut row_weights = vec![0.0f32; width];
    std::array::from_fn(|dir| {
        let mut keys = vec![NO_EDGE; grid.len()];
        for (i0, j0, x_end) in forward_rows(width, height, FORWARD_OFFSETS[dir]) {
            let (here, there) = (&valid[i0..i0 + x_end], &valid[j0..j0 + x_end]);
            let w = &mut row_weights[..x_end];
            weights.row(i0, j0, w);
            let out = &mut keys[i0..i0 + x_end];
            for (((o, &a), &b), &w) in out.iter_mut().zip(here).zip(there).zip(w.iter()) {
                let key = weight_key(w);
                *o = if a && b { key } else { NO_EDGE };
            }
        }
        keys
    })
}

/// Edges sorted by key with a counting sort: edge `code = pixel * 4 + offset index`, in
/// raster then offset order within a key; `ends[key]` is one past the last edge of `key`.
fn sorted_edges(keys: &[Vec<u16>; 4], n: usize) -> (Vec<u32>, Vec<u32>) {
    let mut ends = vec![0u32; usize::from(NO_EDGE) + 1];
    for plane in keys {
        for &k in plane {
            ends[usize::from(k)] += 1;
        }
    }
    ends[usize::from(NO_EDGE)] = 0;
    // exclusive prefix sums: first output slot of each key
    let mut next = 0u32;
    for c in ends.iter_mut() {
        let here = *c;
        *c = next;
        next += here;
    }
    let mut codes = vec![0u32; next as usize];
    for i in 0..n {
        for (dir, plane) in keys.iter().enumerate() {
            let k = plane[i];
            if k != NO_EDGE {
                let slot = &mut ends[usize::from(k)];
                codes[*slot as usize] = (i * 4 + dir) as u32;
                *slot += 1;
            }
        }
    }
    (codes, ends)
}

/// Both endpoints of an edge code produced by [`sorted_edges`] (in range by construction).
fn endpoints(deltas: &[isize; 4], code: u32) -> (usize, usize) {
    let i = (code / 4) as usize;
    (i, (i as isize + deltas[(code % 4) as usize]) as usize)
}

/// Segments the valid pixels of `grid` with edge weights `weights` (a closure
/// `weight(i, j)` of pixel indices, or a row-wise [`EdgeWeights`]). A `valid` slice shorter
/// than the grid marks the missing pixels invalid.
pub fn segment_grid<W: EdgeWeights>(grid: &Grid<'_>, weights: W, params: &FhParams) -> Components {
    segment_nodes(
        grid,
        weights,
        params,
        DisjointSets::new(grid.len(), params.k),
    )
}

/// [`segment_grid`] on a grid whose nodes are cells of `pixels[i]` pixels each: component
/// sizes, and so the threshold `k/|C|` and the minimum size, count pixels, not nodes.
pub fn segment_cells<W: EdgeWeights>(
    grid: &Grid<'_>,
    weights: W,
    params: &FhParams,
    pixels: &[u32],
) -> Components {
    let mut sizes = pixels.get(..grid.len()).unwrap_or(pixels).to_vec();
    sizes.resize(grid.len(), 1);
    segment_nodes(
        grid,
        weights,
        params,
        DisjointSets::with_sizes(&sizes, params.k),
    )
}

fn segment_nodes<W: EdgeWeights>(
    grid: &Grid<'_>,
    weights: W,
    params: &FhParams,
    mut sets: DisjointSets,
) -> Components {
    let n = grid.len();
    let keys = edge_keys(grid, &weights);
    let (codes, ends) = sorted_edges(&keys, n);
    drop(keys);
    let deltas = offset_deltas(grid.width);
    let mut rejected: Vec<u32> = Vec::new();
    let mut start = 0usize;
    for (key, &end) in ends.iter().enumerate() {
        let end = end as usize;
        let w = key as f32 / WEIGHT_SCALE;
        for &code in codes.get(start..end).unwrap_or(&[]) {
            let (i, j) = endpoints(&deltas, code);
            let (a, b) = (sets.find(i), sets.find(j));
            if a == b {
                continue;
            }
            if w <= sets.threshold(a) && w <= sets.threshold(b) {
                let root = sets.union(a, b);
                let size = sets.size(root) as f32;
                sets.set_threshold(root, w + params.k / size);
            } else {
                rejected.push(code);
            }
        }
        start = end;
    }
    for &code in &rejected {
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
    let n = grid.len();
    let mut root_label = vec![NO_LABEL; n];
    let mut labels = vec![NO_LABEL; n];
    let mut count = 0u32;
    for (i, label) in labels.iter_mut().enumerate() {
        if !grid.is_valid(i) {
            continue;
        }
        let slot = &mut root_label[sets.find(i)];
        if *slot == NO_LABEL {
            *slot = count;
            count += 1;
        }
        *label = *slot;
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

/// `out[x] = Σ_t kernel[t] · src[x + t − r]` along one line, taps outside the line dropped
/// (the kernel is clipped at the border, not renormalised). Taps are added in order, one
/// shifted whole-line multiply–add each.
fn convolve_line(src: &[f32], out: &mut [f32], kernel: &[f32]) {
    let radius = kernel.len() / 2;
    let n = src.len().min(out.len());
    out.fill(0.0);
    for (t, &k) in kernel.iter().enumerate() {
        let shift = t.abs_diff(radius);
        let len = n.saturating_sub(shift);
        let (dst, from) = if t < radius {
            (&mut out[shift..shift + len], &src[..len])
        } else {
            (&mut out[..len], &src[shift..shift + len])
        };
        for (o, &v) in dst.iter_mut().zip(from) {
            *o += k * v;
        }
    }
}

/// Horizontal pass of a clipped convolution over a row-major image.
fn convolve_rows(src: &[f32], width: usize, kernel: &[f32]) -> Vec<f32> {
    let mut out = vec![0.0f32; src.len()];
    for (row, dst) in src.chunks_exact(width).zip(out.chunks_exact_mut(width)) {
        convolve_line(row, dst, kernel);
    }
    out
}

/// Vertical pass of a clipped convolution: each output row is the kernel-weighted sum of
/// the rows around it, added tap by tap.
fn convolve_cols(src: &[f32], width: usize, height: usize, kernel: &[f32]) -> Vec<f32> {
    let radius = kernel.len() / 2;
    let mut out = vec![0.0f32; src.len()];
    for (y, dst) in out.chunks_exact_mut(width).enumerate().take(height) {
        for (t, &k) in kernel.iter().enumerate() {
            let Some(yy) = (y + t).checked_sub(radius).filter(|&yy| yy < height) else {
                continue;
            };
            let row = &src[yy * width..(yy + 1) * width];
            for (o, &v) in dst.iter_mut().zip(row) {
                *o += k * v;
            }
        }
    }
    out
}

/// Gaussian blur of `values` over the valid pixels only (normalised convolution): each valid
/// output pixel is the kernel-weighted mean of the valid pixels around it; invalid pixels
/// come out as 0. `sigma ≤ 0` returns the input with invalid pixels zeroed. Buffers shorter
/// than the grid give an all-zero result.
pub fn masked_gaussian_blur(grid: &Grid<'_>, values: &[f32], sigma: f32) -> Vec<f32> {
    let n = grid.len();
    if values.len() < n || grid.valid.len() < n || grid.width == 0 {
        return vec![0.0; n];
    }
    let masked: Vec<f32> = values[..n]
        .iter()
        .zip(grid.valid)
        .map(|(&v, &ok)| if ok { v } else { 0.0 })
        .collect();
    if sigma.is_nan() || sigma <= 0.0 {
        return masked;
    }
    let kernel = gaussian_kernel(sigma);
    let (width, height) = (grid.width, grid.height);
    let blurred = convolve_cols(
        &convolve_rows(&masked, width, &kernel),
        width,
        height,
        &kernel,
    );
    let weight = if grid.valid[..n].iter().all(|&ok| ok) {
        // every pixel valid: the weight image is the product of two clipped kernel sums
        let mut along_x = vec![0.0f32; width];
        convolve_line(&vec![1.0; width], &mut along_x, &kernel);
        let mut along_y = vec![0.0f32; height];
        convolve_line(&vec![1.0; height], &mut along_y, &kernel);
        along_y
            .iter()
            .flat_map(|&wy| along_x.iter().map(move |&wx| wx * wy))
            .collect()
    } else {
        let ones: Vec<f32> = grid.valid[..n].iter().map(|&ok| f32::from(ok)).collect();
        convolve_cols(
            &convolve_rows(&ones, width, &kernel),
            width,
            height,
            &kernel,
        )
    };
    blurred
        .iter()
        .zip(&weight)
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
        while let Some(&label) = row.get(start) {
            let end = start + row[start..].iter().take_while(|&&l| l == label).count();
            for (x, o) in out.iter_mut().enumerate().take(end).skip(start) {
                let left_ok = x - start >= radius || start == 0;
                let right_ok = end - x > radius || end == row.len();
                *o = left_ok && right_ok;
            }
            start = end;
        }
    }
    uniform
}

/// Per pixel of row `y`, whether its whole window (rows `y0..=y1`, columns `x ± r`) carries
/// its own label.
fn interior_row(
    labels: &[u32],
    uniform: &[bool],
    width: usize,
    rows: (usize, usize),
    y: usize,
    out: &mut [bool],
) {
    let own = &labels[y * width..(y + 1) * width];
    out.fill(true);
    for yy in rows.0..=rows.1 {
        let other = &labels[yy * width..(yy + 1) * width];
        let flat = &uniform[yy * width..(yy + 1) * width];
        for (((o, &a), &b), &f) in out.iter_mut().zip(own).zip(other).zip(flat) {
            *o &= f & (a == b);
        }
    }
}

/// Majority (mode) filter of labels over a `size × size` window: each labelled pixel takes
/// the most frequent label among the labelled pixels of its window (ties keep the pixel's
/// own label, then the smallest). Unlabelled pixels stay unlabelled. Pixels whose whole
/// window carries their own label keep it without counting; along a stretch of other pixels
/// the window's label counts slide by one column per pixel. A label buffer that does not
/// hold `width × height` labels is returned unchanged.
pub fn majority_filter(labels: &[u32], width: usize, height: usize, size: usize) -> Vec<u32> {
    let radius = size / 2;
    if radius == 0 || width == 0 || labels.len() != width * height {
        return labels.to_vec();
    }
    let uniform = row_uniform(labels, width, radius);
    let mut out = labels.to_vec();
    let mut interior = vec![false; width];
    let mut counts: Vec<(u32, u32)> = Vec::new();
    for y in 0..height {
        let rows = (y.saturating_sub(radius), (y + radius).min(height - 1));
        interior_row(labels, &uniform, width, rows, y, &mut interior);
        let column = |x: usize| (rows.0..=rows.1).map(move |yy| labels[yy * width + x]);
        // the window of counts describes columns x − r ..= x + r of the previous pixel
        let mut window_of: Option<usize> = None;
        for x in 0..width {
            let own = labels[y * width + x];
            if own == NO_LABEL || interior[x] {
                continue;
            }
            match window_of {
                Some(prev) if prev + 1 == x => {
                    if let Some(gone) = x.checked_sub(radius + 1) {
                        column(gone).for_each(|l| uncount_label(&mut counts, l));
                    }
                    if x + radius < width {
                        column(x + radius).for_each(|l| count_label(&mut counts, l));
                    }
                }
                _ => {
                    counts.clear();
                    for xx in x.saturating_sub(radius)..=(x + radius).min(width - 1) {
                        column(xx).for_each(|l| count_label(&mut counts, l));
                    }
                }
            }
            window_of = Some(x);
            out[y * width + x] = mode_of_counts(&counts, own);
        }
    }
    out
}

/// Removes one occurrence of `label` from a count list (unlabelled pixels are not counted).
fn uncount_label(counts: &mut Vec<(u32, u32)>, label: u32) {
    if let Some(k) = counts.iter().position(|(l, _)| *l == label) {
        counts[k].1 -= 1;
        if counts[k].1 == 0 {
            counts.swap_remove(k);
        }
    }
}

/// Adds one occurrence of `label` to a short `(label, count)` list (windows hold few
/// distinct labels, so a linear list beats sorting or hashing); unlabelled pixels are not
/// counted.
fn count_label(counts: &mut Vec<(u32, u32)>, label: u32) {
    if label == NO_LABEL {
        return;
    }
    match counts.iter_mut().find(|(l, _)| *l == label) {
        Some((_, c)) => *c += 1,
        None => counts.push((label, 1)),
    }
}

/// Most frequent label of a count list; ties prefer `own`, then the smallest label (the
/// result does not depend on the list's order).
fn mode_of_counts(counts: &[(u32, u32)], own: u32) -> u32 {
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
        let comps = segment_grid(
            &grid,
            |i: usize, j: usize| (values[i] - values[j]).abs(),
            &params,
        );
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
            |i: usize, j: usize| (values[i] - values[j]).abs(),
            &FhParams {
                k: 1.0,
                min_component: 1,
            },
        );
        assert_eq!(keep.count, 2);
        let merged = segment_grid(
            &grid,
            |i: usize, j: usize| (values[i] - values[j]).abs(),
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

    fn mode_of(values: &[u32], own: u32) -> u32 {
        let mut counts = Vec::new();
        values.iter().for_each(|&v| count_label(&mut counts, v));
        mode_of_counts(&counts, own)
    }

    #[test]
    fn mode_prefers_own_label_on_ties() {
        assert_eq!(mode_of(&[3, 3, 5, 5], 5), 5);
        assert_eq!(mode_of(&[5, 5, 3, 3], 7), 3);
        assert_eq!(mode_of(&[3, 5, 5, 5], 3), 5);
        assert_eq!(mode_of(&[9, 4, 4, 9, 1], 1), 4);
    }

    /// Textbook FH: every edge sorted by (quantised weight, raster, offset), merge pass and
    /// minimum-size pass over all edges.
    fn reference_segmentation(
        width: usize,
        height: usize,
        valid: &[bool],
        weight: impl Fn(usize, usize) -> f32,
        params: &FhParams,
    ) -> Vec<u32> {
        let mut edges = Vec::new();
        for y in 0..height as i64 {
            for x in 0..width as i64 {
                for (dir, (dx, dy)) in FORWARD_OFFSETS.iter().enumerate() {
                    let (nx, ny) = (x + *dx as i64, y + *dy as i64);
                    if nx < 0 || ny < 0 || nx >= width as i64 || ny >= height as i64 {
                        continue;
                    }
                    let (i, j) = (
                        (y * width as i64 + x) as usize,
                        (ny * width as i64 + nx) as usize,
                    );
                    if valid[i] && valid[j] {
                        edges.push((weight_key(weight(i, j)), i, dir, j));
                    }
                }
            }
        }
        edges.sort();
        let mut sets = DisjointSets::new(width * height, params.k);
        for &(key, i, _, j) in &edges {
            let (a, b) = (sets.find(i), sets.find(j));
            let w = f32::from(key) / WEIGHT_SCALE;
            if a != b && w <= sets.threshold(a) && w <= sets.threshold(b) {
                let root = sets.union(a, b);
                let threshold = w + params.k / sets.size(root) as f32;
                sets.set_threshold(root, threshold);
            }
        }
        for &(_, i, _, j) in &edges {
            let (a, b) = (sets.find(i), sets.find(j));
            if a != b
                && (sets.size(a) < params.min_component || sets.size(b) < params.min_component)
            {
                sets.union(a, b);
            }
        }
        let grid = Grid {
            width,
            height,
            valid,
        };
        compact_labels(&grid, &mut sets).labels
    }

    #[test]
    fn counting_sort_and_rejected_edge_pass_match_textbook_fh() {
        let mut rng = 12345u64;
        let mut next = move || {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (rng >> 33) as u32
        };
        for case in 0..12 {
            let (w, h) = (23 + case, 17 + 2 * case);
            // blocky random image with noise and holes
            let values: Vec<f32> = (0..w * h)
                .map(|i| (((i % w) / 5 + (i / w) / 4) % 3) as f32 * 40.0 + (next() % 9) as f32)
                .collect();
            let valid: Vec<bool> = (0..w * h).map(|_| next() % 13 != 0).collect();
            let params = FhParams {
                k: 5.0 + case as f32 * 3.0,
                min_component: 4 + case as u32,
            };
            let weight = |i: usize, j: usize| (values[i] - values[j]).abs();
            let grid = Grid {
                width: w,
                height: h,
                valid: &valid,
            };
            let fast = segment_grid(&grid, weight, &params);
            assert_eq!(
                fast.labels,
                reference_segmentation(w, h, &valid, weight, &params),
                "case {case}"
            );
            assert!(fast.count > 1);
        }
    }

    #[test]
    fn majority_filter_matches_brute_force_mode() {
        let (w, h) = (31usize, 19usize);
        let mut rng = 99u64;
        let labels: Vec<u32> = (0..w * h)
            .map(|i| {
                rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1);
                let noisy = (rng >> 60) == 0;
                match ((i % w) / 7 + (i / w) / 5) % 4 {
                    _ if noisy => (rng >> 40) as u32 % 6,
                    3 => NO_LABEL,
                    l => l as u32,
                }
            })
            .collect();
        let out = majority_filter(&labels, w, h, 5);
        for y in 0..h {
            for x in 0..w {
                let own = labels[y * w + x];
                if own == NO_LABEL {
                    assert_eq!(out[y * w + x], NO_LABEL);
                    continue;
                }
                let window: Vec<u32> = (y.saturating_sub(2)..=(y + 2).min(h - 1))
                    .flat_map(|yy| {
                        (x.saturating_sub(2)..=(x + 2).min(w - 1)).map(move |xx| yy * w + xx)
                    })
                    .map(|j| labels[j])
                    .filter(|&l| l != NO_LABEL)
                    .collect();
                assert_eq!(out[y * w + x], mode_of(&window, own), "pixel ({x}, {y})");
            }
        }
    }
}
