//! Planar segments from one RGB-D frame ([RAS19] §3.1, Fig. 4; SPEC §1 and §10).
//!
//! The graph, patches, merge and hull work on *cells*: squares of `cell_size × cell_size`
//! pixels (ours, for speed; `cell_size = 1` is the paper's every-pixel pipeline, bit for bit
//! the extractor before cells existed). A cell is the exact moments (count, centroid,
//! scatter) of its valid pixels' raw points, so every statistic built from cells is the
//! statistic of those pixels; masks and pixel counts stay per pixel. A segment's colour
//! histogram samples the middle pixel row of each cell row (every row for cells of one
//! pixel): binning every pixel was ~1 ms of a 10.5 ms TUM frame at cells of 3, and on the
//! 58 TUM keyframes the sampled histograms lie within L1 distance 0.039 (mean; max 0.251)
//! of the every-pixel histograms of the same masks, against the candidate threshold 2.5
//! (`tum_extraction` tests it). Component sizes, thresholds and point counts are counted in
//! pixels throughout.
//!
//! Stages (each timed in [`ExtractionTimings`]):
//! 1. *preprocess*: depth valid in `[depth_min, depth_max]`; one pass over the pixels
//!    accumulates each cell's grey `0.299 R + 0.587 G + 0.114 B` (mean of all its pixels)
//!    and the moments of its valid raw-depth points. A cell keeps only the pixels within
//!    `max(merge_max_step, 6 σ_z)` behind its nearest one ([`CELL_SPREAD_SIGMAS`]): a cell
//!    straddling a depth discontinuity would otherwise be a phantom point between the two
//!    surfaces, and at 3 cells per discontinuity those tilted the RANSAC planes of small
//!    patches by up to 26° (measured; the dropped pixels belong to no segment). Gaussian
//!    blur (σ = `blur_sigma` pixels, `blur_sigma / cell_size` cells) of the cells' grey and
//!    depth, the latter over valid cells only.
//! 2. *graph*: Felzenszwalb–Huttenlocher on the valid cells with the [RAS19] eq. 1 weight
//!    `ω = 0.5 |ΔI| + 0.5 c |ΔD| / D` (`c = fh_depth_weight`, `D` the mean depth of the two
//!    cells, as the reference code divides by depth), `k = fh_k · cell_size`,
//!    `fh_min_component`; a cell enters as a component of its valid pixel count, so
//!    `k/|C|` counts pixels. The factor `cell_size` is ours (1 for the paper's pixels): a
//!    cell hides its internal differences (its `Int(C)` starts at 0) and cell components
//!    stayed smaller than the pixel components of the same surface — with `k = fh_k` the
//!    workshop floor came out as 172.6 k + 22.7 k + 3.4 k px at cells of 3 against one
//!    197.7 k px segment at every pixel, the pieces kept apart by the 5 cm step test. With
//!    the factor it is one segment of 207.7 k px, and the simulated worlds' segment counts
//!    are those of every pixel again (workshop 22 vs 23, office 30 vs 28; were 25 and 35).
//! 3. *label filter*: majority filter of the labels over `label_filter_size` pixels
//!    (`label_filter_size / cell_size` cells, made odd; none when that is 1).
//! 4. *patches*: per label, its cells (raw depth, so the blur never bends geometry); a
//!    RANSAC plane with `patch_ransac_threshold` keeps the inlier cells (centroids in the
//!    band; hypotheses score pixels); inliers whose local surface (tangents over ±3 px,
//!    rounded down to whole cells, of the blurred depth) leaves the inliers' plane by more
//!    than 20° are dropped — not in the paper: it removes the strip of a neighbouring surface
//!    that lies inside the RANSAC band at a crease; a patch is kept with more than
//!    `patch_min_points` inliers, curvature below `patch_max_curvature` and both `λ3/λ2`,
//!    `λ3/λ1` below `patch_max_eigen_ratio`, where `λ3` is discounted by the depth noise
//!    (below).
//! 5. *merge*: patches are adjacent when more than `adjacency_min_pixels` 8-neighbour pixel
//!    pairs join them (counted over the four forward offsets, like the reference code; a pair
//!    of cells stands for `cell_size` pairs of pixels).
//!    Flood fill from the largest unassigned patch: a neighbour joins when its normal and the
//!    growing segment's normal have a dot product above `merge_normal_dot`, neither centroid
//!    lies more than `merge_max_step` off the other's plane, and the merged statistics stay
//!    flatter than the reference code's `curvThresh`, half of `patch_max_curvature`
//!    (patches may reach twice the segment limit, SPEC §10), again with `λ3` discounted.
//! 6. *segments*: merged sets with at least `segment_min_points` points and a curvature
//!    below that limit become segments: exact `(N, μ, S)`, plane facing the camera, points
//!    voxel-filtered (`points_voxel`; of cells, see below), hue/saturation
//!    histogram, pixel mask (the valid pixels of its cells). A raster pass over the cells
//!    accumulates every segment's moments, one over the pixels its mask runs and, in the
//!    sampled rows, its histogram bins.
//! 7. *hulls*: the outer boundary of the largest 8-connected part of the segment's cell
//!    mask, traced cell by cell (Moore neighbourhood), split at cells it visits twice into
//!    simple loops of which the largest is kept (one-pixel spurs and pinches fall away), its
//!    cells' outer edges (in pixels) intersected with the segment plane, and simplified with Ramer–Douglas–Peucker of
//!    tolerance `√hull_simplify_stop` (the reference stops on an area change of 0.05²; RDP
//!    needs a distance, 0.05 m). Masks whose largest part holds under 90 % of the pixels
//!    (noisy far surfaces whose inliers scatter) get the alpha shape instead (`hull_voxel`,
//!    `hull_alpha`) of their boundary cells' centroids and a grid subsample of the interior, since it
//!    bridges the gaps between the parts. Segments with a hull under `hull_min_area` are
//!    dropped.
//!
//! Noise-aware flatness (ours, not in the paper): the paper's tests compare `λ3`, the
//! variance of the points along the fitted normal, with fixed fractions of the other
//! eigenvalues. For a small patch far away that variance is the sensor's depth noise, not
//! non-flatness: at 3.5 m the Kinect's `σ_z = 1.425e-3·z²` is 1.7 cm, while a 300-pixel
//! Felzenszwalb component there is only ~3 cm wide (RMS), so a perfectly flat desk panel
//! gave patch curvatures of 0.09–0.13 > τ_ecurv = 0.06 and was never found. Every test
//! therefore uses `max(0, λ3 − κ σ̄_n²)` instead of `λ3`, where `σ̄_n²` is the mean noise
//! variance along the normal `n`, `nᵀ (Σ_i S_i) n / N`, of the points' axial depth noise
//! `S_i = σ_z² r rᵀ` (`r` the pixel's ray with `z = 1`, `σ_z = c z²`,
//! `c = depth_noise_coefficient`, `κ = flatness_noise_allowance`), truncated like a
//! Gaussian to the RANSAC band `±patch_ransac_threshold` the inliers were kept in (beyond
//! 3.5 m the noise reaches the band and the inliers' spread is then smaller than `σ_z`).
//! `Σ_i S_i` merges by addition ([`UncertainStats`]), so merged segments, made of such
//! inliers, are tested the same way. Only the part of the spread the noise cannot explain
//! counts: with `c = 0` or `κ = 0` the tests are the paper's, and near surfaces, whose noise
//! is small, are judged almost as before. Stereo depth (`super::stereo_segments` runs this
//! extractor) is noisier than the Kinect model, so there the discount is conservative.
//!
//! Deliberate differences from the reference code: the graph uses grey + depth as the paper
//! says (the reference code segments RGB only); the growing segment's plane (not the
//! neighbouring patch's) is the reference of the merge tests, which stops drift along gently
//! curved surfaces; RANSAC scores its hypotheses on an evenly strided subsample of at most
//! [`RANSAC_SAMPLE`] points, starts from the least-squares plane, stops adaptively (99 %
//! confidence, the least-squares plane's inlier ratio counting as the first hypothesis) and
//! is seeded per patch, so the result is deterministic; normals are oriented toward the
//! camera centre instead of by per-pixel integral-image normals (the same sign for any
//! surface the camera sees). The hull of a (nearly) connected mask is its traced outline
//! instead of a PCL alpha shape of the points: it costs the perimeter instead of a Delaunay
//! triangulation, and differs from the alpha shape only where the latter bridges notches
//! narrower than about 2α; its vertices sit half a pixel outward of the boundary pixel
//! centres, on the pixel edges (on the TUM keyframes hull areas are 2 % smaller than the
//! alpha shape's at the median). Point arithmetic is `f32` on flat buffers; a cell's sums
//! are `f32` offsets (centimetres) from the cell centre's ray at its nearest depth (for a
//! cell of one pixel, the point itself), cells are combined in `f64` about a point of the
//! set (parallel axes), so `(N, μ, S)` keep full precision.
//!
//! Cells (`cell_size > 1`) and what they change, measured (figures in the issue 4 notes):
//! at 2 and 3 pixels every simulated world passes the purity/recall/normal gates and the TUM
//! cabinet test passes; at 4 a 3279 px workshop surface is lost, at 5 two office surfaces.
//! A segment's points are not only its cells' centroids: a cell wider than about 1.5
//! voxels adds `m × m` of its valid pixels' raw points instead, `m` its width in voxels
//! ([`Cells::push_samples`]). With centroids alone a surface beyond 2.6 m (cells of 3,
//! 1 cm voxels) kept up to 5× fewer points than with every pixel, so the near floor
//! outweighed the walls in the fitness check's mean ([RAS19] eq. 25): with cells of 3 as
//! the default the simulated workshop localized 11/15 (73 %), one query failing on fitness
//! 0.075 > 0.07 (0.043 with every pixel); with the samples 12/15 (80 %, the test's bound;
//! office 24/25, corridor, symmetric and cross-world queries all unknown, 0 incorrect), for
//! 3 % more instructions per TUM frame. Cells of 3 are the default, 6–10× faster than every
//! pixel on a TUM frame. The PlaneLoc2 preset keeps every pixel: with cells its calibrated
//! stereo localization (`stereo_localize`) gave 6 correct, 1 incorrect and 21 unknown of 28
//! queries (every pixel: 8 / 0 / 20), and a view map of RGB-D cells held one workshop
//! surface by 11 segments, 25 of 33 surfaces by one (every pixel: 29 of 34). Optimised maps
//! (`map build --optimize`) refine slightly worse from cells: over ten odometry draws 86.3
//! → 42.1 mm ATE, worst draw 0.81×, against 35.1 mm and 0.76× from every pixel, with plane
//! errors alike (`tests/optimized_map.rs`). RANSAC keeps or drops whole cells by their
//! centroid, so the band truncates only the centroid's share of the depth noise
//! ([`band_limited_noise`]). On a far (3.3 m) noisy wall of 20 × 12 px bricks each brick
//! stays one component of cells (pixel components sometimes span two), so fewer patches
//! merge past `segment_min_points` (cells of 3: 39 k px in segments against 129 k). There,
//! 7-cell-wide strips at the image's left and right edges came out with normals ≈ 6° off:
//! not an error of cells but the least-squares plane's errors-in-variables bias — depth
//! noise runs along rays 31° off the optical axis, which adds `r_x σ_z²` per point to the
//! x–z scatter, as much as a 13 cm wide strip's own spread can outweigh; the pixel
//! pipeline's wider segments hide it. Fitting `S − Σ_i S_i` instead of `S` would remove it
//! (not done: it changes every plane).
//!
//! Speed (issue 4): every stage is a pass over flat row-major buffers with no per-pixel
//! allocation: per cell row, one vectorised pass over its pixels masks the invalid depths
//! (without branches, which holes in the depth made mispredict), then each cell in turn
//! finds its nearest depth and sums its pixels, all its rows at once so that its sums stay
//! in registers (the offsets' origin is known before the first point); patches gather
//! their cells by a counting sort of the labels; one raster pass over the cells gathers
//! each segment's moments, one over the pixels its mask runs and, in the sampled rows, its
//! colour bins (tabled reciprocals instead of divisions, [`HueSaturationBinner`]), walking
//! the runs of equal owners of each cell row and pushing whole runs of valid pixels; the
//! voxel filter merges runs of points sharing a voxel, in a table sized for one voxel per
//! point; the hull costs the perimeter. The graph, label filter and blur are described in
//! [`super::felzenszwalb`]. Patch moments are computed once where the inlier set does not
//! shrink (same cells, same order: the same bits). `cargo bench -p planeloc --bench
//! extract` measures cells of 3, 2 and 1 pixels in one run (TUM fr3/cabinet keyframe, one
//! thread; the shared 2-core AMD EPYC VM, ms, stage means): cells of 3 preprocess 2.15,
//! graph 2.33, label filter 0.00, patches 1.51, merge 0.48, segments 2.12, hulls 0.50,
//! total 9.10 (criterion 9.63); of 2 criterion 20.8; of 1 preprocess 26.6, graph 28.5,
//! label filter 7.0, patches 13.2, merge 2.0, segments 11.1, hulls 1.9, total 90.2
//! (criterion 92.6). The VM's speed drifts by up to 40 % within an hour (the same build gave
//! 11.0 ms for cells of 3 an hour earlier, and cells of 1 took 65 ms on other days), so
//! only figures from one run compare. What is left at cells of 3 is spread thin: the graph
//! (~2.3 ms for 35 k cells, its union-find walks bound by memory latency), the cells' pixel
//! pass (~1.5 ms), the segments' mask-and-histogram pass and the voxel filter of their
//! points (~0.8 ms each). Tried and measured without gain (not kept): summing the cells'
//! moments as structures of arrays, one pixel of every cell at a time, so that LLVM
//! vectorises across cells (it did, but the gathers and the per-pixel loads and stores of
//! the sums made the pass 30 % slower), the same pass without its branch (slower), holding
//! back repeated histogram bins, counting neighbouring pixels into four histogram copies,
//! binning colours without branches or without the last-colour cache (no change beyond
//! noise), packing colours for that cache, skipping equal label pairs of the adjacency
//! scan eight at a time (slower), a radix sort for the adjacency pairs, a sort of the voxel
//! filter's runs instead of its hash table (0.4–3 % more instructions), keeping every
//! allocation on the heap across frames (glibc tunables), and building for x86-64-v3
//! (AVX2; ~4 % faster, not worth a less portable binary).

use crate::union_find::UnionFind;
use std::time::{Duration, Instant};

use nalgebra::{Matrix3, Point3, Vector3};

use super::ExtractError;
use super::descriptor::{ColorHistogram, HueSaturationBinner};
use super::felzenszwalb::{
    EdgeWeights, FORWARD_OFFSETS, FhParams, Grid, NO_LABEL, forward_rows, majority_filter,
    masked_gaussian_blur,
};
use crate::config::ExtractConfig;
use crate::frame::RgbdFrame;
use crate::geometry::polygon::SegmentHull;
use crate::geometry::{Plane, PlaneFit, PointStats, UncertainStats};
use crate::segment::{
    PixelMask, PixelRun, Segment, push_pixel, push_run, voxel_downsample_first_seen,
};

/// RANSAC scores hypotheses on at most this many evenly spaced points of a patch.
pub const RANSAC_SAMPLE: usize = 256;

/// Half-length in pixels of the tangents that give a pixel's local surface direction.
const NORMAL_RADIUS_PX: usize = 3;

/// Largest angle between a pixel's local tangents and its patch plane (degrees).
const MAX_NORMAL_DEVIATION_DEG: f32 = 20.0;

/// A cell keeps the valid pixels within `max(merge_max_step, this × σ_z)` behind its nearest
/// one: a cell across a depth discontinuity takes the front surface, not a phantom point
/// between the two (`σ_z = depth_noise_coefficient · z²`, so noise alone almost never
/// splits a cell).
const CELL_SPREAD_SIGMAS: f32 = 6.0;

/// Most RANSAC hypotheses per patch (the adaptive stop usually comes far earlier).
const RANSAC_MAX_ITERATIONS: usize = 64;

/// Masks whose largest 8-connected part holds at least this share of the pixels get the
/// traced outline; more fragmented ones the alpha shape, which bridges the gaps between parts.
const MIN_TRACED_SHARE: f64 = 0.9;

/// Outline pixels whose ray meets the segment plane at a smaller cosine than this use their
/// measured point projected on the plane instead of the ray intersection.
const MIN_RAY_COS: f64 = 0.05;

/// Wall-clock time of each stage of [`extract_rgbd`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ExtractionTimings {
    /// Validity mask, grey image, blurs, back-projection.
    pub preprocess: Duration,
    /// Felzenszwalb–Huttenlocher graph segmentation.
    pub graph: Duration,
    /// Majority filter of the labels.
    pub label_filter: Duration,
    /// Patch points, RANSAC, statistics and filter.
    pub patches: Duration,
    /// Patch adjacency and flood-fill merge.
    pub merge: Duration,
    /// Segment statistics, voxel filter, histograms, masks.
    pub segments: Duration,
    /// Hull outlines.
    pub hulls: Duration,
}

impl ExtractionTimings {
    /// Sum of all stages.
    pub fn total(&self) -> Duration {
        self.preprocess
            + self.graph
            + self.label_filter
            + self.patches
            + self.merge
            + self.segments
            + self.hulls
    }
}

/// The segments of one frame, in the camera frame, and the stage timings.
#[derive(Debug, Clone, PartialEq)]
pub struct Extraction {
    /// Extracted segments, in merge order (seeded from the largest patch first).
    pub segments: Vec<Segment>,
    /// Time spent in each stage.
    pub timings: ExtractionTimings,
}

/// Extracts the planar segments of `frame` ([RAS19] §3.1). All geometry is in the camera
/// frame. A frame without valid depth gives no segments; inconsistent image or camera sizes
/// are errors.
pub fn extract_rgbd(frame: &RgbdFrame, config: &ExtractConfig) -> Result<Extraction, ExtractError> {
    check_frame(frame)?;
    let mut timings = ExtractionTimings::default();
    let mut clock = Instant::now();
    let mut lap = |slot: &mut Duration| {
        let now = Instant::now();
        *slot = now - clock;
        clock = now;
    };

    let Some(cells) = Cells::new(frame, config) else {
        lap(&mut timings.preprocess);
        return Ok(Extraction {
            segments: Vec::new(),
            timings,
        });
    };
    lap(&mut timings.preprocess);
    let labels = cells.segment_graph(config);
    lap(&mut timings.graph);
    let filter_size = cells.label_filter_size(config);
    let labels = majority_filter(&labels, cells.width, cells.height, filter_size);
    lap(&mut timings.label_filter);
    let patches = Patches::new(&cells, &labels, config);
    lap(&mut timings.patches);
    let groups = patches.merge(&labels, &cells, config);
    lap(&mut timings.merge);
    let (owner, drafts) = build_drafts(&cells, frame, &patches, &groups, config);
    lap(&mut timings.segments);
    let segments = drafts
        .into_iter()
        .filter_map(|d| d.into_segment(&cells, &owner, config))
        .collect();
    lap(&mut timings.hulls);
    Ok(Extraction { segments, timings })
}

/// Checks that images and camera agree in size.
fn check_frame(frame: &RgbdFrame) -> Result<(), ExtractError> {
    let (rgb, depth, cam) = (&frame.rgb, &frame.depth, &frame.camera);
    if !rgb.same_size(depth) {
        return Err(ExtractError::SizeMismatch {
            timestamp: frame.timestamp,
            rgb_width: rgb.width,
            rgb_height: rgb.height,
            depth_width: depth.width,
            depth_height: depth.height,
        });
    }
    if cam.width != rgb.width || cam.height != rgb.height {
        return Err(ExtractError::CameraMismatch {
            timestamp: frame.timestamp,
            image_width: rgb.width,
            image_height: rgb.height,
            camera_width: cam.width,
            camera_height: cam.height,
        });
    }
    let expected = rgb.width as usize * rgb.height as usize;
    for (image, len) in [("rgb", rgb.data.len()), ("depth", depth.data.len())] {
        if len != expected {
            return Err(ExtractError::BufferLength {
                timestamp: frame.timestamp,
                image,
                len,
                width: rgb.width,
                height: rgb.height,
                expected,
            });
        }
    }
    Ok(())
}

/// Per-frame flat arrays shared by the stages. The graph, patches, merge and hull work on
/// square cells of `size × size` pixels (`extract.cell_size`; 1: every pixel, as the paper);
/// masks are per pixel, histograms sample one pixel row per cell row.
struct Cells {
    /// Cell side in pixels.
    size: usize,
    /// Cell grid size (the last column and row of cells may be partial).
    width: usize,
    height: usize,
    /// Image size in pixels.
    image_width: usize,
    /// Per pixel: raw depth valid and within range.
    pixel_valid: Vec<bool>,
    /// Image height in pixels.
    image_height: usize,
    /// Per cell: its number of valid pixels (0: the cell is left out).
    count: Vec<u32>,
    /// Per cell: whether it has a valid pixel.
    valid: Vec<bool>,
    /// Per cell: centroid of its valid pixels' raw-depth points (zero where none).
    points: Vec<[f32; 3]>,
    /// Per cell: scatter of those points about their centroid (`xx, xy, xz, yy, yz, zz`).
    scatter: Vec<[f32; 6]>,
    /// Per cell: the cell centre's ray at the blurred depth, for the local surface test.
    smooth: Vec<[f32; 3]>,
    /// Per cell: blurred mean grey and depth, inputs of the graph.
    grey_blurred: Vec<f32>,
    depth_blurred: Vec<f32>,
    /// `(u − cx)/fx` per pixel column and `(v − cy)/fy` per pixel row.
    ray_x: Vec<f32>,
    ray_y: Vec<f32>,
    /// The larger of `1/fx`, `1/fy`: a pixel's width in metres per metre of depth.
    pixel_pitch: f32,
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
    fn new(frame: &RgbdFrame, config: &ExtractConfig) -> Option<Self> {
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

    /// Felzenszwalb–Huttenlocher labels of the cells with the eq. 1 weight; sizes, and so
    /// `k/|C|` and `fh_min_component`, count pixels.
    fn segment_graph(&self, config: &ExtractConfig) -> Vec<u32> {
        let grid = Grid {
            width: self.width,
            height: self.height,
            valid: &self.valid,
        };
        let weight = GreyDepthWeight {
            grey: &self.grey_blurred,
            depth: &self.depth_blurred,
            depth_weight: config.fh_depth_weight as f32,
        };
        let params = FhParams {
            k: (config.fh_k * self.size as f64) as f32,
            min_component: u32::try_from(config.fh_min_component).unwrap_or(u32::MAX),
        };
        super::felzenszwalb::segment_cells(&grid, weight, &params, &self.count).labels
    }

    /// Side in cells of the majority filter: `label_filter_size` pixels, odd, at least 1.
    fn label_filter_size(&self, config: &ExtractConfig) -> usize {
        (config.label_filter_size / self.size) | 1
    }

    /// Whether the surface around cell `i` runs along a plane of normal `normal`: the
    /// horizontal and vertical tangents over ±[`NORMAL_RADIUS_PX`] pixels (rounded down to
    /// whole cells, at least one) of the blurred depth both lie within [`MAX_NORMAL_DEVIATION_DEG`] of the
    /// plane. Tangents with an end outside the image or on invalid depth are not tested.
    fn runs_along(&self, i: usize, normal: &[f32; 3], max_sin: f32) -> bool {
        let (x, r) = (i % self.width, (NORMAL_RADIUS_PX / self.size).max(1));
        let tangent_ok = |a: usize, b: usize| {
            let (a, b) = (self.smooth[a], self.smooth[b]);
            if a[2] <= 0.0 || b[2] <= 0.0 {
                return true;
            }
            let t = sub(&b, &a);
            let along = dot(normal, &t);
            along * along <= max_sin * max_sin * dot(&t, &t)
        };
        let horizontal = x < r || x + r >= self.width || tangent_ok(i - r, i + r);
        let up = r * self.width;
        horizontal && (i < up || i + up >= self.smooth.len() || tangent_ok(i - up, i + up))
    }

    /// Moments of the given cells' valid pixels, added in order.
    fn moments_of(&self, cells: impl Iterator<Item = usize>) -> Moments {
        let mut moments = Moments::default();
        cells.for_each(|c| moments.add_cell(self.count[c], &self.points[c], &self.scatter[c]));
        moments
    }

    /// Valid pixels of the given cells.
    fn pixel_count(&self, cells: &[u32]) -> usize {
        cells.iter().map(|&c| self.count[c as usize] as usize).sum()
    }

    /// The points cell `c` adds to its segment's cloud before the voxel filter (`voxel`
    /// m): its centroid where the cell is at most about 1.5 voxels wide, else the raw
    /// points of `m × m` of its pixels, evenly spread, `m` the cell's width in voxels
    /// (rounded, at most `cell_size`). Centroids alone would sample a surface farther than
    /// that (cells of 3 at 1 cm: 2.6 m) more sparsely than the voxel grid, so far surfaces
    /// would weigh less in the point-based checks than with every pixel (see the module
    /// doc). For cells of one pixel it is the pixel's point.
    fn push_samples(&self, c: usize, depth: &[f32], voxel: f32, out: &mut Vec<Point3<f64>>) {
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

    /// The RANSAC inlier cells (indices into `cells`) whose local surface agrees with their
    /// least-squares plane ([`Self::runs_along`]): drops the strip of a neighbouring surface
    /// that falls inside the RANSAC band at a crease. Returns the kept inliers and their
    /// moments; `known` are the moments of `inliers` when the caller has them (they are
    /// reused, as are these when nothing is dropped: the same cells added in the same order
    /// give the same moments, bit for bit).
    fn normal_consistent(
        &self,
        cells: &[u32],
        inliers: Vec<usize>,
        known: Option<Moments>,
    ) -> (Vec<usize>, Moments) {
        let moments =
            known.unwrap_or_else(|| self.moments_of(inliers.iter().map(|&k| cells[k] as usize)));
        let Some(fit) = moments.stats().fit() else {
            return (inliers, moments);
        };
        let normal = fit.plane.normal.map(|c| c as f32);
        let normal = [normal.x, normal.y, normal.z];
        let max_sin = MAX_NORMAL_DEVIATION_DEG.to_radians().sin();
        let count = inliers.len();
        let kept: Vec<usize> = inliers
            .into_iter()
            .filter(|&k| self.runs_along(cells[k] as usize, &normal, max_sin))
            .collect();
        if kept.len() == count {
            return (kept, moments);
        }
        let moments = self.moments_of(kept.iter().map(|&k| cells[k] as usize));
        (kept, moments)
    }

    /// Pixel coordinates `(u, v)` of cell coordinates `(cu, cv)` (cell centres at integers;
    /// a cell's outer edge, half a cell from its centre, maps to its outer pixels' edge).
    fn cell_to_pixel(&self, (cu, cv): (f64, f64)) -> (f64, f64) {
        let s = self.size as f64;
        (s * cu + 0.5 * (s - 1.0), s * cv + 0.5 * (s - 1.0))
    }

    /// The ray (`z = 1`) through image point `(u, v)` (pixel centres at integers), by
    /// linear interpolation of the per-column and per-row rays.
    fn ray_at(&self, u: f64, v: f64) -> Vector3<f64> {
        let lerp = |rays: &[f32], t: f64| {
            let first = rays.first().map_or(0.0, |&r| f64::from(r));
            let step = rays.get(1).map_or(0.0, |&r| f64::from(r) - first);
            first + step * t
        };
        Vector3::new(lerp(&self.ray_x, u), lerp(&self.ray_y, v), 1.0)
    }
}

/// The [RAS19] eq. 1 edge weight `0.5 |I_i − I_j| + c |D_i − D_j| / (D_i + D_j)` on the
/// blurred grey and depth images (`c |ΔD| / D̄` with `D̄` the mean depth and `c/2` the paper's
/// depth factor).
struct GreyDepthWeight<'a> {
    grey: &'a [f32],
    depth: &'a [f32],
    depth_weight: f32,
}

impl EdgeWeights for GreyDepthWeight<'_> {
    fn row(&self, here: usize, there: usize, out: &mut [f32]) {
        let n = out.len();
        let (Some(gi), Some(gj), Some(di), Some(dj)) = (
            self.grey.get(here..here + n),
            self.grey.get(there..there + n),
            self.depth.get(here..here + n),
            self.depth.get(there..there + n),
        ) else {
            out.fill(f32::INFINITY);
            return;
        };
        let c = self.depth_weight;
        for ((((o, &gi), &gj), &di), &dj) in out.iter_mut().zip(gi).zip(gj).zip(di).zip(dj) {
            *o = 0.5 * (gi - gj).abs() + c * (di - dj).abs() / (di + dj);
        }
    }
}

fn dot(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Moments of a point set, accumulated in `f64` about its first point (so large
/// coordinates do not cancel): count, sum and outer-product sum of the offsets.
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    origin: [f64; 3],
    n: f64,
    sum: [f64; 3],
    /// `xx, xy, xz, yy, yz, zz` of the offsets.
    outer: [f64; 6],
}

impl Moments {
    /// Moments of the given points, added in order.
    #[cfg(test)]
    fn of<'a>(points: impl Iterator<Item = &'a [f32; 3]>) -> Self {
        let mut moments = Self::default();
        points.for_each(|p| moments.add(p));
        moments
    }

    #[cfg(test)]
    fn add(&mut self, p: &[f32; 3]) {
        self.add_cell(1, p, &[0.0; 6]);
    }

    /// Adds `n` points of centroid `centroid` and scatter `scatter` about it (parallel
    /// axes: the offset of the centroid weighs `n`); one point when `n = 1`, `scatter = 0`.
    fn add_cell(&mut self, n: u32, centroid: &[f32; 3], scatter: &[f32; 6]) {
        if n == 0 {
            return;
        }
        if self.n == 0.0 {
            self.origin = centroid.map(f64::from);
        }
        let w = f64::from(n);
        let e = [
            f64::from(centroid[0]) - self.origin[0],
            f64::from(centroid[1]) - self.origin[1],
            f64::from(centroid[2]) - self.origin[2],
        ];
        self.n += w;
        for (s, v) in self.sum.iter_mut().zip(e) {
            *s += w * v;
        }
        let o = &mut self.outer;
        let c = scatter.map(f64::from);
        o[0] += c[0] + w * e[0] * e[0];
        o[1] += c[1] + w * e[0] * e[1];
        o[2] += c[2] + w * e[0] * e[2];
        o[3] += c[3] + w * e[1] * e[1];
        o[4] += c[4] + w * e[1] * e[2];
        o[5] += c[5] + w * e[2] * e[2];
    }

    /// `(N, μ, S)` of the points added.
    fn stats(&self) -> PointStats {
        if self.n == 0.0 {
            return PointStats::empty();
        }
        let m = Vector3::from(self.sum) / self.n;
        let o = &self.outer;
        let outer = Matrix3::new(o[0], o[1], o[2], o[1], o[3], o[4], o[2], o[4], o[5]);
        PointStats {
            n: self.n,
            mean: Point3::from(Vector3::from(self.origin) + m),
            scatter: outer - m * m.transpose() * self.n,
        }
    }
}

/// A planar patch that passed the filter.
struct Patch {
    /// Inlier statistics with the sum of the points' depth-noise covariances.
    stats: UncertainStats,
    plane: Plane,
    /// Range of its inlier cells in [`Patches::inlier_cells`].
    inliers: std::ops::Range<usize>,
}

impl Patch {
    /// Valid pixels of its inlier cells.
    fn pixels(&self) -> f64 {
        self.stats.n()
    }
}

/// The filtered patches of a frame.
struct Patches {
    patches: Vec<Patch>,
    /// Patch index per label (`None`: rejected).
    patch_of_label: Vec<Option<u32>>,
    /// Inlier cell indices of all patches, patch after patch.
    inlier_cells: Vec<u32>,
}

/// SplitMix64: a tiny deterministic generator for RANSAC samples.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        ((self.next() >> 11) % n.max(1) as u64) as usize
    }
}

/// A plane `n·q = d` in `f32` for scoring many points.
#[derive(Clone, Copy)]
struct PlaneF32 {
    normal: [f32; 3],
    d: f32,
}

impl PlaneF32 {
    fn of(plane: &Plane) -> Self {
        let n = plane.normal.map(|c| c as f32);
        Self {
            normal: [n.x, n.y, n.z],
            d: plane.d as f32,
        }
    }

    /// Plane through three points, `None` if they are (nearly) collinear.
    fn through(a: &[f32; 3], b: &[f32; 3], c: &[f32; 3]) -> Option<Self> {
        let (u, v) = (sub(b, a), sub(c, a));
        let n = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let norm = dot(&n, &n).sqrt();
        (norm > 1e-12).then(|| {
            let normal = n.map(|c| c / norm);
            Self {
                normal,
                d: dot(&normal, a),
            }
        })
    }

    fn is_inlier(&self, p: &[f32; 3], threshold: f32) -> bool {
        (dot(&self.normal, p) - self.d).abs() < threshold
    }
}

fn sub(a: &[f32; 3], b: &[f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// RANSAC plane of `points` ([RAS19] reference code, 0.025 m), each standing for
/// `weights[k]` pixels (a cell's centroid; 1 for single pixels): the indices of the inliers
/// of the best hypothesis. `initial` (the least-squares plane) is the first hypothesis;
/// hypotheses score the pixels of their inliers.
fn ransac_inliers(
    points: &[[f32; 3]],
    weights: &[u32],
    initial: Option<PlaneF32>,
    threshold: f32,
    seed: u64,
) -> Vec<usize> {
    let stride = points.len().div_ceil(RANSAC_SAMPLE).max(1);
    let sample: Vec<(&[f32; 3], u32)> = points
        .iter()
        .zip(weights)
        .step_by(stride)
        .map(|(p, &w)| (p, w))
        .collect();
    let total: u64 = sample.iter().map(|s| u64::from(s.1)).sum();
    let score = |plane: &PlaneF32| -> u64 {
        sample
            .iter()
            .filter(|(p, _)| plane.is_inlier(p, threshold))
            .map(|s| u64::from(s.1))
            .sum()
    };
    let ratio = |s: u64| s as f64 / total.max(1) as f64;
    let mut best = initial;
    let mut best_score = best.as_ref().map_or(0, score);
    let mut needed = adaptive_iterations(ratio(best_score));
    let mut rng = SplitMix64(seed);
    let mut iteration = 0;
    while iteration < needed.min(RANSAC_MAX_ITERATIONS) && points.len() >= 3 {
        iteration += 1;
        let pick = |rng: &mut SplitMix64| points.get(rng.below(points.len()));
        let (Some(a), Some(b), Some(c)) = (pick(&mut rng), pick(&mut rng), pick(&mut rng)) else {
            continue;
        };
        let Some(plane) = PlaneF32::through(a, b, c) else {
            continue;
        };
        let s = score(&plane);
        if s > best_score {
            best_score = s;
            best = Some(plane);
            needed = adaptive_iterations(ratio(s));
        }
    }
    match best {
        Some(plane) => (0..points.len())
            .filter(|&k| plane.is_inlier(&points[k], threshold))
            .collect(),
        None => Vec::new(),
    }
}

/// Iterations for 99 % confidence of drawing an all-inlier triple at inlier ratio `w`.
fn adaptive_iterations(w: f64) -> usize {
    let p_good = w.powi(3);
    if p_good >= 1.0 - 1e-12 {
        return 1;
    }
    if p_good <= 1e-12 {
        return RANSAC_MAX_ITERATIONS;
    }
    ((0.01f64).ln() / (1.0 - p_good).ln()).ceil().max(1.0) as usize
}

impl Patches {
    fn new(cells: &Cells, labels: &[u32], config: &ExtractConfig) -> Self {
        let (order, starts) = group_by_label(labels);
        let mut patches = Vec::new();
        let mut patch_of_label = vec![None; starts.len().saturating_sub(1)];
        let mut inlier_cells: Vec<u32> = Vec::new();
        let (mut points, mut weights) = (Vec::new(), Vec::new());
        let threshold = config.patch_ransac_threshold as f32;
        let min_points = config.patch_min_points;
        for (label, window) in starts.windows(2).enumerate() {
            let members = order.get(window[0]..window[1]).unwrap_or(&[]);
            if cells.pixel_count(members) <= min_points {
                continue;
            }
            points.clear();
            points.extend(members.iter().map(|&c| cells.points[c as usize]));
            weights.clear();
            weights.extend(members.iter().map(|&c| cells.count[c as usize]));
            let all_moments = cells.moments_of(members.iter().map(|&c| c as usize));
            let initial = all_moments.stats().fit().map(|f| PlaneF32::of(&f.plane));
            let inliers = ransac_inliers(&points, &weights, initial, threshold, label as u64);
            // every cell an inlier: the inliers' moments are those of all cells
            let known = (inliers.len() == points.len()).then_some(all_moments);
            let (inliers, moments) = cells.normal_consistent(members, inliers, known);
            if moments.n <= min_points as f64 {
                continue;
            }
            let stats = UncertainStats {
                points: moments.stats(),
                point_covariance_sum: depth_noise_sum(
                    inliers.iter().map(|&k| {
                        let c = members[k] as usize;
                        (cells.count[c], &cells.points[c])
                    }),
                    config,
                ),
            };
            let Some(fit) = stats.points.fit() else {
                continue;
            };
            if !Flatness::of(&fit, &stats, config).is_flat_patch(config) {
                continue;
            }
            let start = inlier_cells.len();
            inlier_cells.extend(inliers.iter().map(|&k| members[k]));
            patch_of_label[label] = Some(patches.len() as u32);
            patches.push(Patch {
                stats,
                plane: fit.plane.facing(&Point3::origin()),
                inliers: start..inlier_cells.len(),
            });
        }
        Self {
            patches,
            patch_of_label,
            inlier_cells,
        }
    }

    fn patch_index(&self, label: u32) -> Option<u32> {
        self.patch_of_label.get(label as usize).copied().flatten()
    }

    /// Patch adjacency: pixel pairs joining two patches are counted over the four forward
    /// offsets (8-connectivity, as the reference code does); pairs above
    /// `adjacency_min_pixels` make the patches adjacent.
    /// Between cells of `cell_size` pixels, each pair of cells stands for that many pairs of
    /// pixels.
    fn adjacency(&self, labels: &[u32], cells: &Cells, config: &ExtractConfig) -> Adjacency {
        let width = cells.width;
        // (pair key, pixel pairs): consecutive pixels along a boundary mostly repeat the
        // previous pair, so runs are stored, not single pairs
        let mut pairs: Vec<(u64, u32)> = Vec::new();
        let height = labels.len() / width.max(1);
        for offset in FORWARD_OFFSETS {
            for (i0, j0, x_end) in forward_rows(width, height, offset) {
                let (here, there) = (&labels[i0..i0 + x_end], &labels[j0..j0 + x_end]);
                let mut last = (NO_LABEL, NO_LABEL);
                for (&a, &b) in here.iter().zip(there) {
                    if a == b {
                        continue;
                    }
                    if (a, b) == last {
                        if let Some(run) = pairs.last_mut() {
                            run.1 += 1;
                        }
                        continue;
                    }
                    if let (Some(pa), Some(pb)) = (self.patch_index(a), self.patch_index(b)) {
                        let (lo, hi) = (pa.min(pb), pa.max(pb));
                        pairs.push(((u64::from(lo) << 32) | u64::from(hi), 1));
                        last = (a, b);
                    } else {
                        last = (NO_LABEL, NO_LABEL);
                    }
                }
            }
        }
        pairs.sort_unstable_by_key(|p| p.0);
        let mut edges: Vec<(u32, u32)> = Vec::new();
        for run in pairs.chunk_by(|a, b| a.0 == b.0) {
            let count: usize = run.iter().map(|p| p.1 as usize).sum();
            if count * cells.size > config.adjacency_min_pixels {
                let key = run[0].0;
                let (a, b) = ((key >> 32) as u32, key as u32);
                edges.push((a, b));
                edges.push((b, a));
            }
        }
        Adjacency::from_edges(self.patches.len(), edges)
    }

    /// Flood-fill merge ([RAS19] §3.1): groups of patch indices.
    fn merge(&self, labels: &[u32], cells: &Cells, config: &ExtractConfig) -> Vec<Vec<u32>> {
        let adjacency = self.adjacency(labels, cells, config);
        let mut seeds: Vec<u32> = (0..self.patches.len() as u32).collect();
        let pixels = |p: u32| self.patches[p as usize].pixels() as u64;
        seeds.sort_by_key(|&p| (std::cmp::Reverse(pixels(p)), p));
        let mut assigned = vec![false; self.patches.len()];
        let mut groups = Vec::new();
        for seed in seeds {
            if assigned[seed as usize] {
                continue;
            }
            assigned[seed as usize] = true;
            let first = &self.patches[seed as usize];
            let mut group = Grower {
                members: vec![seed],
                stats: first.stats,
                plane: first.plane,
            };
            let mut queue = vec![seed];
            while let Some(p) = queue.pop() {
                for &q in adjacency.neighbours(p) {
                    if assigned[q as usize] {
                        continue;
                    }
                    if group.try_add(q, &self.patches[q as usize], config) {
                        assigned[q as usize] = true;
                        queue.push(q);
                    }
                }
            }
            groups.push(group.members);
        }
        groups
    }

    /// Number of inlier pixels of a group of patches.
    fn pixel_count(&self, group: &[u32]) -> usize {
        group
            .iter()
            .map(|&p| self.patches[p as usize].pixels() as usize)
            .sum()
    }
}

/// Largest curvature of a merged segment: the reference code's `curvThresh`, half of the
/// patch limit (`patch_max_curvature` = 2 × `curvThresh`, SPEC §10).
fn segment_max_curvature(config: &ExtractConfig) -> f64 {
    0.5 * config.patch_max_curvature
}

/// A segment growing by flood fill.
struct Grower {
    members: Vec<u32>,
    stats: UncertainStats,
    plane: Plane,
}

impl Grower {
    /// Adds `patch` if it is coplanar with the segment: parallel normals, no step, and the
    /// union stays flat.
    fn try_add(&mut self, index: u32, patch: &Patch, config: &ExtractConfig) -> bool {
        if self.plane.normal.dot(&patch.plane.normal) <= config.merge_normal_dot {
            return false;
        }
        let step_here = self.plane.signed_distance(&patch.stats.mean()).abs();
        let step_there = patch.plane.signed_distance(&self.stats.mean()).abs();
        if step_here >= config.merge_max_step || step_there >= config.merge_max_step {
            return false;
        }
        let merged = self.stats.merged(&patch.stats);
        let Some(fit) = merged.points.fit() else {
            return false;
        };
        if !Flatness::of(&fit, &merged, config).is_flat_segment(config) {
            return false;
        }
        self.members.push(index);
        self.stats = merged;
        self.plane = fit.plane.facing(&Point3::origin());
        true
    }
}

/// Compressed adjacency lists.
struct Adjacency {
    offsets: Vec<usize>,
    targets: Vec<u32>,
}

impl Adjacency {
    fn from_edges(nodes: usize, mut edges: Vec<(u32, u32)>) -> Self {
        edges.sort_unstable();
        let mut offsets = vec![0usize; nodes + 1];
        for &(a, _) in &edges {
            if let Some(o) = offsets.get_mut(a as usize + 1) {
                *o += 1;
            }
        }
        for k in 1..offsets.len() {
            offsets[k] += offsets[k - 1];
        }
        Self {
            offsets,
            targets: edges.into_iter().map(|(_, b)| b).collect(),
        }
    }

    fn neighbours(&self, node: u32) -> &[u32] {
        let lo = self.offsets.get(node as usize).copied().unwrap_or(0);
        let hi = self.offsets.get(node as usize + 1).copied().unwrap_or(lo);
        self.targets.get(lo..hi).unwrap_or(&[])
    }
}

/// Pixel indices grouped by label (counting sort): pixels of label `l` are
/// `order[starts[l]..starts[l+1]]`, in raster order. Unlabelled pixels are left out.
fn group_by_label(labels: &[u32]) -> (Vec<u32>, Vec<usize>) {
    let count = labels
        .iter()
        .filter(|&&l| l != NO_LABEL)
        .max()
        .map_or(0, |&m| m as usize + 1);
    let mut starts = vec![0usize; count + 1];
    for &l in labels.iter().filter(|&&l| l != NO_LABEL) {
        starts[l as usize + 1] += 1;
    }
    for k in 1..starts.len() {
        starts[k] += starts[k - 1];
    }
    let mut next = starts.clone();
    let mut order = vec![0u32; starts.last().copied().unwrap_or(0)];
    for (i, &l) in labels.iter().enumerate() {
        if l != NO_LABEL {
            let slot = &mut next[l as usize];
            order[*slot] = i as u32;
            *slot += 1;
        }
    }
    (order, starts)
}

/// `Σ_i S_i` of the points' axial depth noise: a depth error `δz` moves `p = z r`
/// (`r = (x/z, y/z, 1)`) by `r δz`, so `S_i = σ_z² r rᵀ = c² z² p pᵀ` with
/// `σ_z = c z²` (`c = depth_noise_coefficient`). Points come as `(n, p)`: `n` pixels at
/// `p` (a cell's pixels are taken at its centroid, a second-order difference).
fn depth_noise_sum<'a>(
    points: impl Iterator<Item = (u32, &'a [f32; 3])>,
    config: &ExtractConfig,
) -> Matrix3<f64> {
    let mut o = [0.0f64; 6];
    for (n, p) in points {
        let p = p.map(f64::from);
        let w = f64::from(n) * p[2] * p[2];
        o[0] += w * p[0] * p[0];
        o[1] += w * p[0] * p[1];
        o[2] += w * p[0] * p[2];
        o[3] += w * p[1] * p[1];
        o[4] += w * p[1] * p[2];
        o[5] += w * p[2] * p[2];
    }
    let c2 = config.depth_noise_coefficient * config.depth_noise_coefficient;
    Matrix3::new(o[0], o[1], o[2], o[1], o[3], o[4], o[2], o[4], o[5]) * c2
}

/// Variance of a zero-mean Gaussian of variance `variance` truncated to `[−t, t]`:
/// `σ² (1 − 2a φ(a) / erf(a/√2))` with `a = t/σ` (`t²/3`, the uniform band, as `a → 0`,
/// where a series replaces the cancelling closed form).
fn truncated_variance(variance: f64, t: f64) -> f64 {
    if variance <= 0.0 {
        return 0.0;
    }
    let a = t / variance.sqrt();
    if a < 0.2 {
        // the series about the uniform band, t²/3 (1 − 2a²/15 + O(a⁴))
        return t * t / 3.0 * (1.0 - 2.0 * a * a / 15.0);
    }
    let density = (-0.5 * a * a).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let mass = erf(a / std::f64::consts::SQRT_2);
    (variance * (1.0 - 2.0 * a * density / mass)).max(0.0)
}

/// Noise variance along the normal of points kept by the RANSAC band: RANSAC keeps whole
/// cells of `m = cell_size²` pixels by their centroid, so of a pixel's offset `σ²` only the
/// centroid's share `σ²/m` is truncated to the band, the spread inside the cell,
/// `σ² (1 − 1/m)`, is kept whole (for single pixels, `m = 1`, the truncated variance).
fn band_limited_noise(variance: f64, config: &ExtractConfig) -> f64 {
    let m = (config.cell_size.max(1) as f64).powi(2);
    variance * (1.0 - 1.0 / m) + truncated_variance(variance / m, config.patch_ransac_threshold)
}

/// The error function (Abramowitz & Stegun 7.1.26, absolute error below 1.5e-7).
fn erf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    (1.0 - poly * (-x * x).exp()).copysign(x)
}

/// The [RAS19] §3.1 shape measures of a point set with its smallest eigenvalue `λ3`
/// replaced by its excess over `flatness_noise_allowance` times the depth-noise variance
/// expected along the fitted normal: `σ̄_n² = nᵀ (Σ_i S_i) n / N`, truncated to the RANSAC
/// band `±patch_ransac_threshold` that the inliers were kept in (ours; see the module doc).
#[derive(Debug, Clone, Copy)]
struct Flatness {
    curvature: f64,
    ratio_3_2: f64,
    ratio_3_1: f64,
}

impl Flatness {
    fn of(fit: &PlaneFit, stats: &UncertainStats, config: &ExtractConfig) -> Self {
        let n = fit.plane.normal.into_inner();
        let noise = if stats.n() > 0.0 {
            let along_normal = n.dot(&(stats.point_covariance_sum * n)) / stats.n();
            band_limited_noise(along_normal, config)
        } else {
            0.0
        };
        let l = &fit.eigenvalues;
        let excess = (l.z - config.flatness_noise_allowance * noise).max(0.0);
        let sum = l.sum();
        Self {
            curvature: if sum > 0.0 { excess / sum } else { 0.0 },
            ratio_3_2: excess / l.y,
            ratio_3_1: excess / l.x,
        }
    }

    /// The patch criteria (point count is checked by the caller).
    fn is_flat_patch(&self, config: &ExtractConfig) -> bool {
        self.curvature < config.patch_max_curvature
            && self.ratio_3_2 < config.patch_max_eigen_ratio
            && self.ratio_3_1 < config.patch_max_eigen_ratio
    }

    /// The criterion of a merged segment: curvature below [`segment_max_curvature`].
    fn is_flat_segment(&self, config: &ExtractConfig) -> bool {
        self.curvature < segment_max_curvature(config)
    }
}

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
fn build_drafts(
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
struct Draft {
    /// Its index in the owner image.
    index: u32,
    stats: PointStats,
    plane: Plane,
    points: Vec<Point3<f64>>,
    histogram: ColorHistogram,
    mask: PixelMask,
    /// Its cells, as a mask on the cell grid.
    cells: PixelMask,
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

    /// Adds the hull; `None` without one or when it is smaller than `hull_min_area`.
    fn into_segment(self, cells: &Cells, owner: &[u32], config: &ExtractConfig) -> Option<Segment> {
        let (start, count) = largest_component(&self.cells.runs)?;
        let hull = if count as f64 >= MIN_TRACED_SHARE * self.cells.pixel_count() as f64 {
            let ring = outer_boundary(owner, cells.width, cells.height, start, self.index);
            let ring = largest_simple_loop(&ring, cells.width);
            let outline: Vec<Point3<f64>> = pixel_edge_outline(&ring, cells.width)
                .into_iter()
                .zip(&ring)
                .map(|(uv, &c)| self.on_plane(cells, cells.cell_to_pixel(uv), c as usize))
                .collect();
            SegmentHull::from_outline(&self.plane, &outline, config.hull_simplify_stop.sqrt())?
        } else {
            self.alpha_shape(cells, owner, config)?
        };
        if hull.area() < config.hull_min_area {
            return None;
        }
        Some(Segment {
            stats: self.stats,
            plane: self.plane,
            hull,
            points: self.points,
            histogram: self.histogram,
            image_area_px: self.mask.pixel_count() as u32,
            mask: self.mask,
        })
    }

    /// The alpha-shape hull ([`SegmentHull::from_points`] with `hull_voxel`, `hull_alpha`)
    /// of the centroids of the mask's boundary cells plus a grid subsample of its interior
    /// (spacing ≤ α/2 at the farthest depth, so the outline is unchanged while the
    /// triangulation shrinks tenfold): for fragmented masks, whose parts the alpha shape
    /// bridges.
    fn alpha_shape(
        &self,
        cells: &Cells,
        owner: &[u32],
        config: &ExtractConfig,
    ) -> Option<SegmentHull> {
        let metres_per_cell = (f64::from(cells.ray_x.get(1).copied().unwrap_or(0.0))
            - f64::from(cells.ray_x.first().copied().unwrap_or(0.0)))
            * cells.size as f64;
        let stride = if metres_per_cell > 0.0 {
            ((0.5 * config.hull_alpha / (metres_per_cell * config.depth_max)).floor() as usize)
                .max(1)
        } else {
            1
        };
        let (w, h) = (cells.width, cells.height);
        let boundary = |i: usize| {
            let (x, y) = (i % w, i / w);
            x == 0
                || y == 0
                || x + 1 == w
                || y + 1 == h
                || [i - 1, i + 1, i - w, i + w]
                    .iter()
                    .any(|&j| owner[j] != self.index)
        };
        let points: Vec<Point3<f64>> = self
            .cells
            .indices()
            .map(|i| i as usize)
            .filter(|&i| ((i % w) % stride == 0 && (i / w) % stride == 0) || boundary(i))
            .map(|i| Point3::from(cells.points[i].map(f64::from)))
            .collect();
        SegmentHull::from_points(
            &self.plane,
            &points,
            config.hull_voxel,
            config.hull_alpha,
            config.hull_simplify_stop.sqrt(),
        )
    }

    /// Where the ray through image point `(u, v)` meets the segment plane; the measured
    /// centroid of cell `c` projected on the plane where the ray runs (nearly) along it.
    fn on_plane(&self, cells: &Cells, (u, v): (f64, f64), c: usize) -> Point3<f64> {
        let ray = cells.ray_at(u, v);
        let along = self.plane.normal.dot(&ray);
        let t = self.plane.d / along;
        if along.abs() >= MIN_RAY_COS * ray.norm() && t > 0.0 {
            Point3::from(ray * t)
        } else {
            self.plane
                .project(&Point3::from(cells.points[c].map(f64::from)))
        }
    }
}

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
fn largest_component(runs: &[PixelRun]) -> Option<((u32, u32), u64)> {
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
fn outer_boundary(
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
fn pixel_edge_outline(ring: &[u32], width: usize) -> Vec<(f64, f64)> {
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
fn largest_simple_loop(ring: &[u32], width: usize) -> Vec<u32> {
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
    use crate::camera::PinholeCamera;
    use crate::frame::{DepthImage, Image, RgbImage};
    use nalgebra::{Unit, Vector3};

    /// A corner of a room seen from the origin: floor (y = 1), back wall (z = 3) and left
    /// wall (x = −1.2), each with its own colour and a light grain, plus small
    /// deterministic depth noise.
    fn room_corner() -> (RgbdFrame, Vec<Plane>) {
        let camera = PinholeCamera::kinect_like();
        let planes = vec![
            Plane::new(Unit::new_normalize(Vector3::new(0.0, -1.0, 0.0)), -1.0),
            Plane::new(Unit::new_normalize(Vector3::new(0.0, 0.0, -1.0)), -3.0),
            Plane::new(Unit::new_normalize(Vector3::new(1.0, 0.0, 0.0)), -1.2),
        ];
        let colors = [[180u8, 40, 40], [40, 160, 60], [50, 60, 200]];
        let (w, h) = (camera.width, camera.height);
        let mut rgb: RgbImage = Image::filled(w, h, [0, 0, 0]);
        let mut depth: DepthImage = Image::filled(w, h, 0.0);
        let mut rng = SplitMix64(7);
        for v in 0..h {
            for u in 0..w {
                let ray = camera.ray(u as f64, v as f64);
                let hit = planes
                    .iter()
                    .enumerate()
                    .filter_map(|(k, p)| {
                        let denom = p.normal.dot(&ray);
                        (denom.abs() > 1e-9).then(|| (k, p.d / denom))
                    })
                    .filter(|&(_, z)| z > 0.0)
                    .min_by(|a, b| a.1.total_cmp(&b.1));
                let Some((k, z)) = hit else { continue };
                let i = rgb.index(u, v);
                let noise = (rng.below(1001) as f64 / 1000.0 - 0.5) * 0.004 * z * z;
                depth.data[i] = (z + noise) as f32;
                let grain = rng.below(7) as u8;
                rgb.data[i] = colors[k].map(|c| c.saturating_add(grain));
            }
        }
        let frame = RgbdFrame {
            timestamp: 1.0,
            camera,
            rgb,
            depth,
        };
        (frame, planes)
    }

    fn best_match<'a>(segments: &'a [Segment], plane: &Plane) -> Option<&'a Segment> {
        segments
            .iter()
            .min_by(|a, b| a.plane.angle_to(plane).total_cmp(&b.plane.angle_to(plane)))
    }

    #[test]
    fn finds_the_three_planes_of_a_room_corner() {
        let (frame, planes) = room_corner();
        let out = extract_rgbd(&frame, &ExtractConfig::default()).unwrap();
        assert_eq!(
            out.segments.len(),
            3,
            "{:?}",
            out.segments.iter().map(|s| s.stats.n).collect::<Vec<_>>()
        );
        for plane in &planes {
            let seg = best_match(&out.segments, plane).unwrap();
            assert!(seg.plane.angle_to(plane).to_degrees() < 1.0);
            assert!(
                (seg.plane.d - plane.d).abs() < 0.02,
                "{} vs {}",
                seg.plane.d,
                plane.d
            );
            // oriented toward the camera
            assert!(seg.plane.signed_distance(&Point3::origin()) > 0.0);
            assert_eq!(seg.image_area_px as u64, seg.mask.pixel_count());
            assert_eq!(seg.stats.n as u32, seg.image_area_px);
            assert!(seg.area_m2() > 0.5);
            assert!(!seg.points.is_empty() && (seg.points.len() as f64) < seg.stats.n);
        }
        let total = out.segments.iter().map(|s| s.image_area_px).sum::<u32>();
        assert!(total > 250_000, "{total} of 307200 pixels in segments");
        assert!(out.timings.total() >= out.timings.graph);
    }

    #[test]
    fn segments_are_deterministic() {
        let (frame, _) = room_corner();
        let a = extract_rgbd(&frame, &ExtractConfig::default()).unwrap();
        let b = extract_rgbd(&frame, &ExtractConfig::default()).unwrap();
        assert_eq!(a.segments, b.segments);
    }

    #[test]
    fn transformed_segment_moves_all_geometry() {
        let (frame, _) = room_corner();
        let out = extract_rgbd(&frame, &ExtractConfig::default()).unwrap();
        let seg = &out.segments[0];
        let t =
            crate::geometry::Pose::new(Vector3::new(1.0, -2.0, 0.5), Vector3::new(0.1, 0.4, -0.2));
        let moved = seg.transformed(&t);
        assert!((moved.stats.mean - t * seg.stats.mean).norm() < 1e-9);
        assert!(moved.plane.signed_distance(&moved.stats.mean).abs() < 1e-9);
        assert!((moved.area_m2() - seg.area_m2()).abs() < 1e-6);
        assert_eq!(moved.mask, seg.mask);
        assert!(
            moved
                .points
                .iter()
                .all(|p| moved.plane.signed_distance(p).abs() < 0.05)
        );
    }

    #[test]
    fn mismatched_image_sizes_are_an_error() {
        let (mut frame, _) = room_corner();
        frame.depth = Image::filled(320, 240, 1.0);
        let err = extract_rgbd(&frame, &ExtractConfig::default()).unwrap_err();
        assert!(matches!(
            err,
            ExtractError::SizeMismatch {
                depth_width: 320,
                ..
            }
        ));
        assert!(err.to_string().contains("640x480"), "{err}");
    }

    #[test]
    fn camera_size_mismatch_and_short_buffers_are_errors() {
        let (mut frame, _) = room_corner();
        frame.camera.width = 320;
        let err = extract_rgbd(&frame, &ExtractConfig::default()).unwrap_err();
        assert!(matches!(
            err,
            ExtractError::CameraMismatch {
                camera_width: 320,
                ..
            }
        ));
        let (mut frame, _) = room_corner();
        frame.rgb.data.pop();
        let err = extract_rgbd(&frame, &ExtractConfig::default()).unwrap_err();
        assert!(matches!(
            err,
            ExtractError::BufferLength { image: "rgb", .. }
        ));
    }

    #[test]
    fn all_invalid_depth_gives_no_segments() {
        let (mut frame, _) = room_corner();
        for (k, value) in [0.0f32, f32::NAN, 9.0].into_iter().enumerate() {
            frame.depth.data.iter_mut().for_each(|z| *z = value);
            let out = extract_rgbd(&frame, &ExtractConfig::default()).unwrap();
            assert!(out.segments.is_empty(), "case {k}");
        }
    }

    #[test]
    fn nan_and_zero_holes_are_excluded_from_segments() {
        let (mut frame, planes) = room_corner();
        let w = frame.depth.width as usize;
        for (i, z) in frame.depth.data.iter_mut().enumerate() {
            let (u, v) = (i % w, i / w);
            if (200..260).contains(&u) && v > 300 {
                *z = f32::NAN;
            } else if (400..420).contains(&v) {
                *z = 0.0;
            } else if (u * 7 + v * 13) % 97 == 0 {
                *z = f32::INFINITY;
            }
        }
        let out = extract_rgbd(&frame, &ExtractConfig::default()).unwrap();
        let floor = best_match(&out.segments, &planes[0]).unwrap();
        assert!(floor.plane.angle_to(&planes[0]).to_degrees() < 1.0);
        for seg in &out.segments {
            for i in seg.mask.indices() {
                assert!(
                    frame.depth.data[i as usize].is_finite() && frame.depth.data[i as usize] > 0.0
                );
            }
            assert!(
                seg.points
                    .iter()
                    .all(|p| p.coords.iter().all(|c| c.is_finite()))
            );
        }
    }

    /// Standard normal sample (Box–Muller).
    fn gaussian(rng: &mut SplitMix64) -> f64 {
        let u1 = (rng.below(1 << 20) as f64 + 0.5) / f64::from(1u32 << 20);
        let u2 = rng.below(1 << 20) as f64 / f64::from(1u32 << 20);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// A wall facing the camera at `z` metres, tiled with 30 × 8 pixel bricks of distinct
    /// grey levels (so that the graph cuts it into 240-pixel components, adjacent along
    /// their long sides), with Gaussian depth noise `σ_z = 1.425e-3·z²`.
    fn tiled_far_wall(z: f64) -> RgbdFrame {
        let camera = PinholeCamera::kinect_like();
        let (w, h) = (camera.width, camera.height);
        let mut rgb: RgbImage = Image::filled(w, h, [0, 0, 0]);
        let mut depth: DepthImage = Image::filled(w, h, 0.0);
        let mut rng = SplitMix64(11);
        let sigma = 1.425e-3 * z * z;
        for v in 0..h {
            for u in 0..w {
                let i = rgb.index(u, v);
                let tile = (u / 20 + 3 * (v / 12)) % 5;
                rgb.data[i] = [40 + 40 * tile as u8; 3];
                depth.data[i] = (z + sigma * gaussian(&mut rng)) as f32;
            }
        }
        RgbdFrame {
            timestamp: 2.0,
            camera,
            rgb,
            depth,
        }
    }

    #[test]
    fn far_noisy_wall_is_found_only_with_the_noise_aware_patch_test() {
        let frame = tiled_far_wall(3.3);
        // every pixel, as the paper (cells merge fewer of these bricks: see `cell_size`)
        let aware = ExtractConfig {
            cell_size: 1,
            ..ExtractConfig::default()
        };
        let paper = ExtractConfig {
            flatness_noise_allowance: 0.0,
            ..aware.clone()
        };
        let without = extract_rgbd(&frame, &paper).unwrap();
        let with = extract_rgbd(&frame, &aware).unwrap();
        let total = |e: &Extraction| e.segments.iter().map(|s| s.image_area_px).sum::<u32>();
        // the paper's fixed thresholds reject most of the 12 × 7 cm patches (σ_z = 1.6 cm,
        // curvature ≈ 0.055–0.075 against τ_ecurv = 0.06); RANSAC and the local surface test
        // keep about 55 % of each patch's pixels either way
        assert!(total(&without) < 60_000, "{} px", total(&without));
        assert!(
            total(&with) > 100_000 && total(&with) > 2 * total(&without),
            "{} px against {} px",
            total(&with),
            total(&without)
        );
        let wall = Plane::new(Unit::new_normalize(Vector3::new(0.0, 0.0, -1.0)), -3.3);
        for seg in &with.segments {
            assert!(
                seg.plane.angle_to(&wall).to_degrees() < 2.0,
                "{:?}",
                seg.plane
            );
            assert!(
                wall.signed_distance(&seg.stats.mean).abs() < 0.01,
                "{:?}",
                seg.stats
            );
        }
    }

    #[test]
    fn noise_discount_keeps_curved_near_patches_out() {
        let config = ExtractConfig::default();
        // a 20 × 20 grid on a cylinder of radius 0.1 m at 1 m, ±69° of arc (sagitta 6 cm)
        let points: Vec<[f32; 3]> = (0..400)
            .map(|k| {
                let (a, y) = ((k % 20) as f32 * 0.126 - 1.2, (k / 20) as f32 * 0.005);
                [0.1 * a.sin(), y, 1.0 - 0.1 * a.cos()]
            })
            .collect();
        let flatness = |config: &ExtractConfig| {
            let stats = UncertainStats {
                points: Moments::of(points.iter()).stats(),
                point_covariance_sum: depth_noise_sum(points.iter().map(|p| (1, p)), config),
            };
            let fit = stats.points.fit().unwrap();
            Flatness::of(&fit, &stats, config)
        };
        let paper = ExtractConfig {
            depth_noise_coefficient: 0.0,
            ..config.clone()
        };
        let (aware, fixed) = (flatness(&config), flatness(&paper));
        assert!(aware.curvature > 0.5 * fixed.curvature && aware.curvature <= fixed.curvature);
        assert!(!aware.is_flat_patch(&config), "{aware:?}");
    }

    #[test]
    fn truncated_variance_matches_the_gaussian_limits() {
        assert!((erf(1.0) - 0.842_700_79).abs() < 2e-7);
        assert!((erf(-0.5) + 0.520_499_88).abs() < 2e-7);
        // a wide band keeps the variance, a narrow one gives the uniform t²/3
        assert!((truncated_variance(1e-4, 1.0) - 1e-4).abs() < 1e-12);
        assert!((truncated_variance(1.0, 0.01) - 1e-4 / 3.0).abs() < 1e-7);
        // ±1σ keeps 29.1 % of the variance
        assert!((truncated_variance(4.0, 2.0) / 4.0 - 0.291).abs() < 1e-3);
        assert_eq!(truncated_variance(0.0, 0.025), 0.0);
    }

    #[test]
    fn ransac_rejects_outliers() {
        let mut points: Vec<[f32; 3]> = (0..400)
            .map(|k| [(k % 20) as f32 * 0.05, (k / 20) as f32 * 0.05, 2.0])
            .collect();
        points.extend((0..40).map(|k| [k as f32 * 0.02, 0.3, 2.5]));
        let weights = vec![1; points.len()];
        let initial = Moments::of(points.iter()).stats().fit();
        let initial = initial.map(|f| PlaneF32::of(&f.plane));
        let inliers = ransac_inliers(&points, &weights, initial, 0.025, 3);
        assert_eq!(inliers.len(), 400);
        assert!(inliers.iter().all(|&k| k < 400));
    }

    #[test]
    fn adaptive_iterations_shrink_with_inlier_ratio() {
        assert_eq!(adaptive_iterations(1.0), 1);
        assert!(adaptive_iterations(0.9) < adaptive_iterations(0.5));
        assert_eq!(adaptive_iterations(0.0), RANSAC_MAX_ITERATIONS);
    }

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
