//! The cells of a frame and their moments: the *preprocess* stage of [`super::extract_rgbd`]
//! ([RAS19] §3.1, the depth and grey inputs of the graph; the cells are ours, for speed).
//!
//! Depth is valid in `[depth_min, depth_max]`; one pass over the pixels accumulates each
//! cell's grey `0.299 R + 0.587 G + 0.114 B` (mean of all its pixels) and the moments of its
//! valid raw-depth points. A cell keeps only the pixels within `max(merge_max_step, 6 σ_z)`
//! behind its nearest one ([`CELL_SPREAD_SIGMAS`]): a cell straddling a depth discontinuity
//! would otherwise be a phantom point between the two surfaces, and at 3 cells per
//! discontinuity those tilted the RANSAC planes of small patches by up to 26° (measured; the
//! dropped pixels belong to no segment). Gaussian blur (σ = `blur_sigma` pixels,
//! `blur_sigma / cell_size` cells) of the cells' grey and depth, the latter over valid cells
//! only.
//!
//! Point arithmetic is `f32` on flat buffers; a cell's sums are `f32` offsets (centimetres)
//! from the cell centre's ray at its nearest depth (for a cell of one pixel, the point
//! itself); [`super::moments`] combines cells in `f64`.
//!
//! Speed: per cell row, one vectorised pass over its pixels masks the invalid depths
//! (without branches, which holes in the depth made mispredict), then each cell in turn
//! finds its nearest depth and sums its pixels, all its rows at once so that its sums stay
//! in registers (the offsets' origin is known before the first point). This pixel pass is
//! ~1.5 ms of a TUM frame at cells of 3 (stage figures in the [`super`] doc). Tried and
//! measured without gain (not kept): summing the cells' moments as structures of arrays, one
//! pixel of every cell at a time, so that LLVM vectorises across cells (it did, but the
//! gathers and the per-pixel loads and stores of the sums made the pass 30 % slower), the
//! same pass without its branch (slower).

use nalgebra::{Point3, Vector3};

use super::moments::Moments;
use crate::config::ExtractConfig;
use crate::extract::felzenszwalb::{Grid, masked_gaussian_blur};
use crate::frame::RgbdFrame;
use crate::numerics::sub;

/// A cell keeps the valid pixels within `max(merge_max_step, this × σ_z)` behind its nearest
/// one: a cell across a depth discontinuity takes the front surface, not a phantom point
/// between the two (`σ_z = depth_noise_coefficient · z²`, so noise alone almost never
/// splits a cell).
const CELL_SPREAD_SIGMAS: f32 = 6.0;

/// Per-frame flat arrays shared by the stages. The graph, patches, merge and hull work on
/// square cells of `size × size` pixels (`extract.cell_size`; 1: every pixel, as the paper);
/// masks are per pixel, histograms sample one pixel row per cell row.
pub(super) struct Cells {
    /// Cell side in pixels.
    pub(super) size: usize,
    /// Cell grid size (the last column and row of cells may be partial).
    pub(super) width: usize,
    pub(super) height: usize,
    /// Image size in pixels.
    pub(super) image_width: usize,
    /// Per pixel: raw depth valid and within range.
    pub(super) pixel_valid: Vec<bool>,
    /// Image height in pixels.
    pub(super) image_height: usize,
    /// Per cell: its number of valid pixels (0: the cell is left out).
    pub(super) count: Vec<u32>,
    /// Per cell: whether it has a valid pixel.
    pub(super) valid: Vec<bool>,
    /// Per cell: centroid of its valid pixels' raw-depth points (zero where none).
    pub(super) points: Vec<[f32; 3]>,
    /// Per cell: scatter of those points about their centroid (`xx, xy, xz, yy, yz, zz`).
    pub(super) scatter: Vec<[f32; 6]>,
    /// Per cell: the cell centre's ray at the blurred depth, for the local surface test.
    pub(super) smooth: Vec<[f32; 3]>,
    /// Per cell: blurred mean grey and depth, inputs of the graph.
    pub(super) grey_blurred: Vec<f32>,
    pub(super) depth_blurred: Vec<f32>,
    /// `(u − cx)/fx` per pixel column and `(v − cy)/fy` per pixel row.
    pub(super) ray_x: Vec<f32>,
    ray_y: Vec<f32>,
    /// The larger of `1/fx`, `1/fy`: a pixel's width in metres per metre of depth.
    pub(super) pixel_pitch: f32,
}

/// `masked[i]` = `depth[i]` where in `[lo, hi]`, ∞ elsewhere (NaN included). Branch-free,
/// so that it vectorises (holes in the depth made a branch mispredict).
fn mask_depth(depth: &[f32], (lo, hi): (f32, f32), masked: &mut [f32]) {
    for (&z, m) in depth.iter().zip(masked) {
        let ok = z.is_finite() & (z >= lo) & (z <= hi) & (z > 0.0);
        *m = if ok { z } else { f32::INFINITY };
    }
}

/// Running sums of one cell during the pixel pass: colour sums of all its pixels and the
/// moments of its valid points about `origin`, the cell centre's ray at the cell's nearest
/// depth (so that `f32` keeps the centimetre offsets exact enough; for cells of one pixel
/// it is the point itself).
#[derive(Clone, Copy, Default)]
struct CellSums {
    rgb: [u32; 3],
    pixels: u32,
    valid: u32,
    origin: [f32; 3],
    sum: [f32; 3],
    outer: [f32; 6],
}

impl CellSums {
    fn add_point(&mut self, p: [f32; 3]) {
        self.valid += 1;
        let e = sub(&p, &self.origin);
        for (s, v) in self.sum.iter_mut().zip(e) {
            *s += v;
        }
        let o = &mut self.outer;
        o[0] += e[0] * e[0];
        o[1] += e[0] * e[1];
        o[2] += e[0] * e[2];
        o[3] += e[1] * e[1];
        o[4] += e[1] * e[2];
        o[5] += e[2] * e[2];
    }

    /// Mean grey `0.299 R + 0.587 G + 0.114 B`, valid count, centroid and scatter about it.
    fn finish(&self) -> (f32, u32, [f32; 3], [f32; 6]) {
        let [r, g, b] = self.rgb.map(|c| c as f32);
        let grey = (0.299 * r + 0.587 * g + 0.114 * b) / self.pixels.max(1) as f32;
        if self.valid == 0 {
            return (grey, 0, [0.0; 3], [0.0; 6]);
        }
        let n = self.valid as f32;
        let m = self.sum.map(|s| s / n);
        let o = &self.outer;
        let scatter = [
            o[0] - m[0] * self.sum[0],
            o[1] - m[0] * self.sum[1],
            o[2] - m[0] * self.sum[2],
            o[3] - m[1] * self.sum[1],
            o[4] - m[1] * self.sum[2],
            o[5] - m[2] * self.sum[2],
        ];
        let centroid = [
            self.origin[0] + m[0],
            self.origin[1] + m[1],
            self.origin[2] + m[2],
        ];
        (grey, self.valid, centroid, scatter)
    }
}

/// The ray coordinate of the centre of cell `c` of `size` pixels along an axis whose pixel
/// rays are `rays` (a partial last cell's centre is that of its pixels).
fn centre_ray(rays: &[f32], size: usize, c: usize) -> f32 {
    let first = c * size;
    let last = ((c + 1) * size).min(rays.len()) - 1;
    0.5 * (rays[first] + rays[last])
}

/// Per cell: mean grey, valid pixel count, centroid and scatter (the fields of [`Cells`]).
struct CellMoments {
    grey: Vec<f32>,
    count: Vec<u32>,
    points: Vec<[f32; 3]>,
    scatter: Vec<[f32; 6]>,
}

/// The pass over the pixels, a cell row at a time: marks `pixel_valid` (in range and within
/// the spread of [`CELL_SPREAD_SIGMAS`] behind the cell's nearest depth) and sums each cell.
/// `ray_x`, `ray_y` are the pixel columns' and rows' rays, `cell_rx`, `cell_ry` those of the
/// centres of the cell columns and rows of `size` pixels.
fn accumulate_cells(
    frame: &RgbdFrame,
    config: &ExtractConfig,
    size: usize,
    (ray_x, ray_y): (&[f32], &[f32]),
    (cell_rx, cell_ry): (&[f32], &[f32]),
    pixel_valid: &mut [bool],
) -> CellMoments {
    let (image_width, image_height) = (frame.depth.width as usize, frame.depth.height as usize);
    let width = cell_rx.len();
    let cells = width * cell_ry.len();
    let mut out = CellMoments {
        grey: vec![0.0; cells],
        count: vec![0; cells],
        points: vec![[0.0; 3]; cells],
        scatter: vec![[0.0; 6]; cells],
    };
    let range = (config.depth_min as f32, config.depth_max as f32);
    let (step, noise) = (
        config.merge_max_step as f32,
        config.depth_noise_coefficient as f32,
    );
    let mut masked = vec![0.0f32; size * image_width];
    for (cy, &cry) in cell_ry.iter().enumerate() {
        let rows = cy * size..((cy + 1) * size).min(image_height);
        let pixels = rows.start * image_width..rows.end * image_width;
        let masked = &mut masked[..pixels.len()];
        mask_depth(&frame.depth.data[pixels.clone()], range, masked);
        let (rgb, valid) = (&frame.rgb.data[pixels.clone()], &mut pixel_valid[pixels]);
        // a cell at a time, all its rows, so that its sums stay in registers
        for (cx, &crx) in cell_rx.iter().enumerate() {
            let cols = cx * size..((cx + 1) * size).min(image_width);
            let spans = || {
                (0..rows.len()).map(|r| r * image_width + cols.start..r * image_width + cols.end)
            };
            let nearest = spans()
                .flat_map(|span| &masked[span])
                // never NaN: a plain comparison, not `f32::min`
                .fold(f32::INFINITY, |near, &z| if z < near { z } else { near });
            // a cell without valid pixels (nearest ∞) admits none, not even ∞
            let far = if nearest < f32::INFINITY {
                nearest + step.max(CELL_SPREAD_SIGMAS * noise * nearest * nearest)
            } else {
                f32::NEG_INFINITY
            };
            let mut cell = CellSums {
                origin: [crx * nearest, cry * nearest, nearest],
                ..CellSums::default()
            };
            for (span, &ry) in spans().zip(&ray_y[rows.clone()]) {
                cell.pixels += span.len() as u32;
                let pixels = masked[span.clone()]
                    .iter()
                    .zip(&mut valid[span.clone()])
                    .zip(&rgb[span])
                    .zip(&ray_x[cols.clone()]);
                for (((&z, ok), &[r, g, b]), &rx) in pixels {
                    cell.rgb[0] += u32::from(r);
                    cell.rgb[1] += u32::from(g);
                    cell.rgb[2] += u32::from(b);
                    *ok = z <= far;
                    if *ok {
                        cell.add_point([rx * z, ry * z, z]);
                    }
                }
            }
            let i = cy * width + cx;
            (out.grey[i], out.count[i], out.points[i], out.scatter[i]) = cell.finish();
        }
    }
    out
}

impl Cells {
    /// `None` when no pixel has valid depth.
    pub(super) fn new(frame: &RgbdFrame, config: &ExtractConfig) -> Option<Self> {
        let (image_width, image_height) = (frame.depth.width as usize, frame.depth.height as usize);
        let size = config.cell_size.max(1);
        let (width, height) = (image_width.div_ceil(size), image_height.div_ceil(size));
        let cam = &frame.camera;
        let ray_x: Vec<f32> = (0..image_width)
            .map(|u| ((u as f64 - cam.cx) / cam.fx) as f32)
            .collect();
        let ray_y: Vec<f32> = (0..image_height)
            .map(|v| ((v as f64 - cam.cy) / cam.fy) as f32)
            .collect();
        let cell_rx: Vec<f32> = (0..width).map(|c| centre_ray(&ray_x, size, c)).collect();
        let cell_ry: Vec<f32> = (0..height).map(|c| centre_ray(&ray_y, size, c)).collect();
        let mut pixel_valid = vec![false; image_width * image_height];
        let CellMoments {
            grey,
            count,
            points,
            scatter,
        } = accumulate_cells(
            frame,
            config,
            size,
            (&ray_x, &ray_y),
            (&cell_rx, &cell_ry),
            &mut pixel_valid,
        );
        if count.iter().all(|&n| n == 0) {
            return None;
        }
        let cells = width * height;
        let valid: Vec<bool> = count.iter().map(|&n| n > 0).collect();
        let everywhere = vec![true; cells];
        let sigma = config.blur_sigma as f32 / size as f32;
        let grid = |valid| Grid {
            width,
            height,
            valid,
        };
        let grey_blurred = masked_gaussian_blur(&grid(&everywhere), &grey, sigma);
        let depth: Vec<f32> = points.iter().map(|p| p[2]).collect();
        let depth_blurred = masked_gaussian_blur(&grid(&valid), &depth, sigma);
        let smooth = depth_blurred
            .iter()
            .zip(&valid)
            .enumerate()
            .map(|(i, (&z, &ok))| {
                if ok {
                    [cell_rx[i % width] * z, cell_ry[i / width] * z, z]
                } else {
                    [0.0; 3]
                }
            })
            .collect();
        Some(Self {
            size,
            width,
            height,
            image_width,
            image_height,
            pixel_valid,
            count,
            valid,
            points,
            scatter,
            smooth,
            grey_blurred,
            depth_blurred,
            ray_x,
            ray_y,
            pixel_pitch: (1.0 / cam.fx.min(cam.fy)) as f32,
        })
    }

    /// Moments of the given cells' valid pixels, added in order.
    pub(super) fn moments_of(&self, cells: impl Iterator<Item = usize>) -> Moments {
        let mut moments = Moments::default();
        cells.for_each(|c| moments.add_cell(self.count[c], &self.points[c], &self.scatter[c]));
        moments
    }

    /// Valid pixels of the given cells.
    pub(super) fn pixel_count(&self, cells: &[u32]) -> usize {
        cells.iter().map(|&c| self.count[c as usize] as usize).sum()
    }

    /// The points cell `c` adds to its segment's cloud before the voxel filter (`voxel`
    /// m): its centroid where the cell is at most about 1.5 voxels wide, else the raw
    /// points of `m × m` of its pixels, evenly spread, `m` the cell's width in voxels
    /// (rounded, at most `cell_size`). Centroids alone would sample a surface farther than
    /// that (cells of 3 at 1 cm: 2.6 m) more sparsely than the voxel grid, so far surfaces
    /// would weigh less in the point-based checks than with every pixel (see the
    /// [`super`] doc). For cells of one pixel it is the pixel's point.
    pub(super) fn push_samples(
        &self,
        c: usize,
        depth: &[f32],
        voxel: f32,
        out: &mut Vec<Point3<f64>>,
    ) {
        let centroid = &self.points[c];
        let across = self.size as f32 * centroid[2] * self.pixel_pitch / voxel;
        // `round(across) ≤ 1`, without the library call (no rounding instruction on the
        // x86-64 baseline) for the many cells narrower than a voxel
        if across < 1.5 {
            out.push(Point3::from(centroid.map(f64::from)));
            return;
        }
        let m = (across.round() as usize).min(self.size);
        let (x0, y0) = ((c % self.width) * self.size, (c / self.width) * self.size);
        // pixel offsets inside the cell; a partial last cell keeps those inside the image
        let offsets = (0..m).map(move |i| (2 * i + 1) * self.size / (2 * m));
        let rows = offsets
            .clone()
            .map(|o| y0 + o)
            .take_while(|&y| y < self.image_height);
        for y in rows {
            for x in offsets
                .clone()
                .map(|o| x0 + o)
                .take_while(|&x| x < self.image_width)
            {
                let i = y * self.image_width + x;
                if self.pixel_valid[i] {
                    let z = depth[i];
                    out.push(Point3::new(
                        f64::from(self.ray_x[x] * z),
                        f64::from(self.ray_y[y] * z),
                        f64::from(z),
                    ));
                }
            }
        }
    }

    /// Pixel coordinates `(u, v)` of cell coordinates `(cu, cv)` (cell centres at integers;
    /// a cell's outer edge, half a cell from its centre, maps to its outer pixels' edge).
    pub(super) fn cell_to_pixel(&self, (cu, cv): (f64, f64)) -> (f64, f64) {
        let s = self.size as f64;
        (s * cu + 0.5 * (s - 1.0), s * cv + 0.5 * (s - 1.0))
    }

    /// The ray (`z = 1`) through image point `(u, v)` (pixel centres at integers), by
    /// linear interpolation of the per-column and per-row rays.
    pub(super) fn ray_at(&self, u: f64, v: f64) -> Vector3<f64> {
        let lerp = |rays: &[f32], t: f64| {
            let first = rays.first().map_or(0.0, |&r| f64::from(r));
            let step = rays.get(1).map_or(0.0, |&r| f64::from(r) - first);
            first + step * t
        };
        Vector3::new(lerp(&self.ray_x, u), lerp(&self.ray_y, v), 1.0)
    }
}
