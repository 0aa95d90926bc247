//! Segments from the merged groups of patches, all but their hulls: the *segments* stage of
//! [`super::extract_rgbd`] ([RAS19] §3.1; the histogram of [RAS19] eq. 7).
//!
//! Merged sets with at least `segment_min_points` points and a curvature below the segment
//! limit ([`super::flatness`]) become segments: exact `(N, μ, S)`, plane facing the camera,
//! points voxel-filtered (`points_voxel`; of cells, see [`Cells::push_samples`] and the
//! [`super`] doc), hue/saturation histogram, pixel mask (the valid pixels of its cells). A
//! raster pass over the cells accumulates every segment's moments, one over the pixels its
//! mask runs and, in the sampled rows, its histogram bins.
//!
//! A segment's colour histogram samples the middle pixel row of each cell row (every row for
//! cells of one pixel): binning every pixel was ~1 ms of a 10.5 ms TUM frame at cells of 3,
//! and on the 58 TUM keyframes the sampled histograms lie within L1 distance 0.039 (mean;
//! max 0.251) of the every-pixel histograms of the same masks, against the candidate
//! threshold 2.5 (`tum_extraction` tests it).
//!
//! Speed: the pass over the pixels uses tabled reciprocals instead of divisions
//! ([`HueSaturationBinner`]), walks the runs of equal owners of each cell row and pushes
//! whole runs of valid pixels; the voxel filter merges runs of points sharing a voxel, in a
//! table sized for one voxel per point. At cells of 3 the mask-and-histogram pass and the
//! voxel filter take ~0.8 ms each of a TUM frame. Tried and measured without gain (not
//! kept): holding back repeated histogram bins, counting neighbouring pixels into four
//! histogram copies, binning colours without branches or without the last-colour cache (no
//! change beyond noise), packing colours for that cache, a sort of the voxel filter's runs
//! instead of its hash table (0.4–3 % more instructions).

use nalgebra::{Matrix3, Point3};

use super::cells::Cells;
use super::flatness::Flatness;
use super::moments::Moments;
use super::patches::Patches;
use crate::config::ExtractConfig;
use crate::extract::descriptor::{ColorHistogram, HueSaturationBinner};
use crate::extract::felzenszwalb::NO_LABEL;
use crate::frame::RgbdFrame;
use crate::geometry::{Plane, PointStats, UncertainStats};
use crate::segment::{PixelMask, PixelRun, push_pixel, push_run, voxel_downsample_first_seen};

/// What the raster passes gather per candidate segment.
struct Gathered {
    moments: Moments,
    /// `Σ_i S_i` of the depth noise, summed over the group's patches.
    noise: Matrix3<f64>,
    /// Pixel counts per hue bin, then per saturation bin.
    bins: Vec<u32>,
    /// Runs of its valid pixels.
    runs: Vec<PixelRun>,
    /// Runs of its cells on the cell grid.
    cell_runs: Vec<PixelRun>,
}

/// Owner image of the cells (per cell the index of its draft, [`NO_LABEL`]: none) and the
/// drafts of the groups with at least `segment_min_points` points and a flat union.
pub(super) fn build_drafts(
    cells: &Cells,
    frame: &RgbdFrame,
    patches: &Patches,
    groups: &[Vec<u32>],
    config: &ExtractConfig,
) -> (Vec<u32>, Vec<Draft>) {
    let kept: Vec<&Vec<u32>> = groups
        .iter()
        .filter(|g| patches.pixel_count(g) >= config.segment_min_points)
        .collect();
    let mut owner = vec![NO_LABEL; cells.width * cells.height];
    for (k, group) in kept.iter().enumerate() {
        for &p in group.iter() {
            let range = patches.patches[p as usize].inliers.clone();
            for &c in &patches.inlier_cells[range] {
                owner[c as usize] = k as u32;
            }
        }
    }
    let (hue_bins, sat_bins) = (config.hist_hue_bins as u32, config.hist_sat_bins as u32);
    let mut gathered: Vec<Gathered> = kept
        .iter()
        .map(|group| Gathered {
            moments: Moments::default(),
            noise: group
                .iter()
                .map(|&p| patches.patches[p as usize].stats.point_covariance_sum)
                .sum(),
            bins: vec![0; (hue_bins + sat_bins) as usize],
            runs: Vec::new(),
            cell_runs: Vec::new(),
        })
        .collect();
    for (c, &k) in owner.iter().enumerate() {
        let Some(g) = gathered.get_mut(k as usize) else {
            continue;
        };
        g.moments
            .add_cell(cells.count[c], &cells.points[c], &cells.scatter[c]);
        let (x, y) = (c % cells.width, c / cells.width);
        push_pixel(&mut g.cell_runs, x as u32, y as u32);
    }
    let binner = HueSaturationBinner::new(hue_bins, sat_bins);
    // neighbouring pixels often share a colour: remember the last one's bins
    let mut last: Option<([u8; 3], (usize, usize))> = None;
    let (size, image_width) = (cells.size, cells.image_width);
    let mut owner_runs = Vec::new();
    for y in 0..cells.image_height {
        if y % size == 0 {
            owner_runs_of_row(
                &owner[(y / size) * cells.width..][..cells.width],
                &mut owner_runs,
            );
        }
        let row = y * image_width;
        // the histogram samples the middle pixel row of each cell row (every row for cells
        // of one pixel); masks take every row
        let binned = y % size == size / 2;
        for &(k, cx0, cx1) in &owner_runs {
            let g = &mut gathered[k as usize];
            let (x0, x1) = (cx0 * size, (cx1 * size).min(image_width));
            let valid = &cells.pixel_valid[row + x0..row + x1];
            let rgb = &frame.rgb.data[row + x0..row + x1];
            let mut x = 0;
            while x < valid.len() {
                let len = valid[x..].iter().take_while(|&&ok| ok).count();
                if len > 0 {
                    if binned {
                        for colour in &rgb[x..x + len] {
                            let (h, s) = match last {
                                Some((c, bins)) if c == *colour => bins,
                                _ => {
                                    let bins = binner.bins(*colour);
                                    last = Some((*colour, bins));
                                    bins
                                }
                            };
                            g.bins[h] += 1;
                            g.bins[hue_bins as usize + s] += 1;
                        }
                    }
                    push_run(&mut g.runs, (x0 + x) as u32, y as u32, len as u32);
                }
                x += len + 1;
            }
        }
    }
    let drafts = gathered
        .into_iter()
        .enumerate()
        .filter_map(|(k, g)| Draft::new(cells, &frame.depth.data, k as u32, g, hue_bins, config))
        .collect();
    (owner, drafts)
}

/// The runs `(owner, first cell, one past the last)` of equal owners in one cell row,
/// cells without an owner left out.
fn owner_runs_of_row(owners: &[u32], runs: &mut Vec<(u32, usize, usize)>) {
    runs.clear();
    let mut start = 0;
    for equal in owners.chunk_by(|a, b| a == b) {
        let end = start + equal.len();
        if equal[0] != NO_LABEL {
            runs.push((equal[0], start, end));
        }
        start = end;
    }
}

/// A segment before its hull: everything but the polygon.
pub(super) struct Draft {
    /// Its index in the owner image.
    pub(super) index: u32,
    pub(super) stats: PointStats,
    pub(super) plane: Plane,
    pub(super) points: Vec<Point3<f64>>,
    pub(super) histogram: ColorHistogram,
    pub(super) mask: PixelMask,
    /// Its cells, as a mask on the cell grid.
    pub(super) cells: PixelMask,
}

impl Draft {
    /// `None` when the union is not flat enough for a segment.
    fn new(
        cells: &Cells,
        depth: &[f32],
        index: u32,
        gathered: Gathered,
        hue_bins: u32,
        config: &ExtractConfig,
    ) -> Option<Self> {
        let stats = gathered.moments.stats();
        let fit = stats.fit()?;
        let uncertain = UncertainStats {
            points: stats,
            point_covariance_sum: gathered.noise,
        };
        if !Flatness::of(&fit, &uncertain, config).is_flat_segment(config) {
            return None;
        }
        let mask = PixelMask {
            width: cells.image_width as u32,
            height: cells.image_height as u32,
            runs: gathered.runs,
        };
        let cell_mask = PixelMask {
            width: cells.width as u32,
            height: cells.height as u32,
            runs: gathered.cell_runs,
        };
        let voxel = config.points_voxel as f32;
        // room for the most a cell can add (`cell_size²` points), so the buffer never moves:
        // growing it moved up to 1 MB per segment into fresh, page-faulting memory each frame
        // (perf, a loop extracting one TUM frame with cells of 3: ~600 → ~0 page faults per
        // frame, 12.0 against 14.0 ms median per frame, alternating builds)
        let mut samples =
            Vec::with_capacity(cell_mask.pixel_count() as usize * cells.size * cells.size);
        for c in cell_mask.indices() {
            cells.push_samples(c as usize, depth, voxel, &mut samples);
        }
        let points = voxel_downsample_first_seen(&samples, config.points_voxel);
        Some(Self {
            index,
            stats,
            plane: fit.plane.facing(&Point3::origin()),
            points,
            histogram: ColorHistogram::from_bin_counts(&gathered.bins, hue_bins),
            mask,
            cells: cell_mask,
        })
    }
}
