//! Planar segments from one RGB-D frame ([RAS19] §3.1, Fig. 4; SPEC §1 and §10).
//!
//! Stages (each timed in [`ExtractionTimings`]):
//! 1. *preprocess*: depth valid in `[depth_min, depth_max]`; grey image
//!    `0.299 R + 0.587 G + 0.114 B`; Gaussian blur (σ = `blur_sigma`) of grey and of depth,
//!    the latter over valid pixels only.
//! 2. *graph*: Felzenszwalb–Huttenlocher on the valid pixels with the [RAS19] eq. 1 weight
//!    `ω = 0.5 |ΔI| + 0.5 c |ΔD| / D` (`c = fh_depth_weight`, `D` the mean depth of the two
//!    pixels, as the reference code divides by depth), `k = fh_k`, `fh_min_component`.
//! 3. *label filter*: `label_filter_size`² majority filter of the labels.
//! 4. *patches*: per label, the points (back-projected from the *raw* depth, so the blur
//!    never bends geometry); a RANSAC plane with `patch_ransac_threshold` keeps the inliers;
//!    inliers whose local surface (tangents over ±3 px of the blurred depth) leaves the
//!    inliers' plane by more than 20° are dropped — not in the paper: it removes the strip of
//!    a neighbouring surface that lies inside the RANSAC band at a crease;
//!    a patch is kept with more than `patch_min_points` inliers, curvature below
//!    `patch_max_curvature` and both `λ3/λ2`, `λ3/λ1` below `patch_max_eigen_ratio`.
//! 5. *merge*: patches are adjacent when more than `adjacency_min_pixels` 8-neighbour pixel
//!    pairs join them (counted over the four forward offsets, like the reference code). Flood fill from the largest unassigned patch: a neighbour joins when
//!    its normal and the growing segment's normal have a dot product above
//!    `merge_normal_dot`, neither centroid lies more than `merge_max_step` off the other's
//!    plane, and the merged statistics stay flatter than the reference code's `curvThresh`,
//!    half of `patch_max_curvature` (patches may reach twice the segment limit, SPEC §10).
//! 6. *segments*: merged sets with at least `segment_min_points` points and a curvature
//!    below that limit become segments:
//!    exact `(N, μ, S)`, plane facing the camera, points voxel-filtered (`points_voxel`),
//!    hue/saturation histogram, pixel mask.
//! 7. *hulls*: alpha-shape hull ([`SegmentHull`]) of the segment's boundary pixels plus a
//!    grid subsample of its interior (spacing ≤ α/2 at the farthest depth, so the outline
//!    is unchanged while the triangulation shrinks tenfold), with
//!    `hull_voxel`, `hull_alpha` and the Ramer–Douglas–Peucker tolerance `√hull_simplify_stop`
//!    (the reference stops on an area change of 0.05²; RDP needs a distance, 0.05 m);
//!    segments without a hull or with a hull under `hull_min_area` are dropped.
//!
//! Deliberate differences from the reference code: the graph uses grey + depth as the paper
//! says (the reference code segments RGB only); the growing segment's plane (not the
//! neighbouring patch's) is the reference of the merge tests, which stops drift along gently
//! curved surfaces; RANSAC scores its hypotheses on an evenly strided subsample of at most
//! [`RANSAC_SAMPLE`] points, starts from the least-squares plane, stops adaptively (99 %
//! confidence) and is seeded per patch, so the result is deterministic; normals are oriented
//! toward the camera centre instead of by per-pixel integral-image normals (the same sign for
//! any surface the camera sees).

use std::time::{Duration, Instant};

use nalgebra::{Point3, Vector3};

use super::ExtractError;
use super::descriptor::ColorHistogram;
use super::felzenszwalb::{
    FORWARD_OFFSETS, FhParams, Grid, NO_LABEL, majority_filter, masked_gaussian_blur,
};
use crate::config::ExtractConfig;
use crate::frame::RgbdFrame;
use crate::geometry::polygon::SegmentHull;
use crate::geometry::{Plane, PointStats};
use crate::segment::{PixelMask, Segment, voxel_downsample};

/// RANSAC scores hypotheses on at most this many evenly spaced points of a patch.
pub const RANSAC_SAMPLE: usize = 256;

/// Half-length in pixels of the tangents that give a pixel's local surface direction.
const NORMAL_RADIUS_PX: usize = 3;

/// Largest angle between a pixel's local tangents and its patch plane (degrees).
const MAX_NORMAL_DEVIATION_DEG: f64 = 20.0;

/// Most RANSAC hypotheses per patch (the adaptive stop usually comes far earlier).
const RANSAC_MAX_ITERATIONS: usize = 64;

/// Wall-clock time of each stage of [`extract_rgbd`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ExtractionTimings {
    /// Validity mask, grey image, blurs.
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
    /// Alpha-shape hulls.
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

/// The segments of one frame, in the camera frame, largest first, and the stage timings.
#[derive(Debug, Clone, PartialEq)]
pub struct Extraction {
    /// Extracted segments, ordered by decreasing point count.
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

    let Some(pre) = Preprocessed::new(frame, config) else {
        lap(&mut timings.preprocess);
        return Ok(Extraction {
            segments: Vec::new(),
            timings,
        });
    };
    lap(&mut timings.preprocess);
    let labels = pre.segment_graph(config);
    lap(&mut timings.graph);
    let labels = majority_filter(&labels, pre.width, pre.height, config.label_filter_size);
    lap(&mut timings.label_filter);
    let patches = Patches::new(&pre, &labels, config);
    lap(&mut timings.patches);
    let groups = patches.merge(&labels, pre.width, config);
    lap(&mut timings.merge);
    let owner = patches.owner_image(&groups, labels.len());
    let drafts: Vec<Draft> = groups
        .iter()
        .enumerate()
        .filter_map(|(k, g)| Draft::new(&pre, frame, &patches, (k as u32, g), &owner, config))
        .collect();
    lap(&mut timings.segments);
    let segments = drafts
        .into_iter()
        .filter_map(|d| d.into_segment(config))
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

/// Per-frame flat arrays shared by the stages.
struct Preprocessed {
    width: usize,
    height: usize,
    /// Raw depth valid and within range.
    valid: Vec<bool>,
    /// Raw depth (metres, f64 for back-projection).
    depth: Vec<f32>,
    /// Blurred grey and depth, inputs of the graph.
    grey_blurred: Vec<f32>,
    depth_blurred: Vec<f32>,
    /// `(u − cx)/fx` per column and `(v − cy)/fy` per row.
    ray_x: Vec<f64>,
    ray_y: Vec<f64>,
}

impl Preprocessed {
    /// `None` when no pixel has valid depth.
    fn new(frame: &RgbdFrame, config: &ExtractConfig) -> Option<Self> {
        let (width, height) = (frame.depth.width as usize, frame.depth.height as usize);
        let (lo, hi) = (config.depth_min as f32, config.depth_max as f32);
        let valid: Vec<bool> = frame
            .depth
            .data
            .iter()
            .map(|&z| z.is_finite() && z >= lo && z <= hi && z > 0.0)
            .collect();
        if !valid.contains(&true) {
            return None;
        }
        let grey: Vec<f32> = frame
            .rgb
            .data
            .iter()
            .map(|&[r, g, b]| 0.299 * r as f32 + 0.587 * g as f32 + 0.114 * b as f32)
            .collect();
        let everywhere = vec![true; grey.len()];
        let sigma = config.blur_sigma as f32;
        let grey_blurred = masked_gaussian_blur(
            &Grid {
                width,
                height,
                valid: &everywhere,
            },
            &grey,
            sigma,
        );
        let grid = Grid {
            width,
            height,
            valid: &valid,
        };
        let depth_blurred = masked_gaussian_blur(&grid, &frame.depth.data, sigma);
        let cam = &frame.camera;
        Some(Self {
            width,
            height,
            depth: frame.depth.data.clone(),
            grey_blurred,
            depth_blurred,
            ray_x: (0..width).map(|u| (u as f64 - cam.cx) / cam.fx).collect(),
            ray_y: (0..height).map(|v| (v as f64 - cam.cy) / cam.fy).collect(),
            valid,
        })
    }

    /// Felzenszwalb–Huttenlocher labels with the eq. 1 weight.
    fn segment_graph(&self, config: &ExtractConfig) -> Vec<u32> {
        let grid = Grid {
            width: self.width,
            height: self.height,
            valid: &self.valid,
        };
        let (grey, depth) = (&self.grey_blurred, &self.depth_blurred);
        let c = config.fh_depth_weight as f32;
        let weight = |i: usize, j: usize| {
            let (di, dj) = (depth[i], depth[j]);
            0.5 * (grey[i] - grey[j]).abs() + c * (di - dj).abs() / (di + dj)
        };
        let params = FhParams {
            k: config.fh_k as f32,
            min_component: u32::try_from(config.fh_min_component).unwrap_or(u32::MAX),
        };
        super::felzenszwalb::segment_grid(&grid, weight, &params).labels
    }

    /// The point at pixel `(x, y)` back-projected from the *blurred* depth, `None` outside
    /// the image or where the depth is invalid.
    fn smooth_point(&self, x: usize, y: usize) -> Option<Vector3<f64>> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = y * self.width + x;
        if !self.valid.get(i).copied().unwrap_or(false) {
            return None;
        }
        let z = f64::from(*self.depth_blurred.get(i)?);
        Some(Vector3::new(self.ray_x[x] * z, self.ray_y[y] * z, z))
    }

    /// Whether the surface around pixel `i` runs along a plane of normal `normal`: the
    /// horizontal and vertical tangents over ±[`NORMAL_RADIUS_PX`] of the blurred depth
    /// both lie within [`MAX_NORMAL_DEVIATION_DEG`] of the plane. Tangents with an invalid
    /// end are not tested.
    fn runs_along(&self, i: usize, normal: &Vector3<f64>, max_sin: f64) -> bool {
        let (x, y) = (i % self.width, i / self.width);
        let r = NORMAL_RADIUS_PX;
        let tangent_ok = |a: Option<Vector3<f64>>, b: Option<Vector3<f64>>| match (a, b) {
            (Some(a), Some(b)) => {
                let t = b - a;
                normal.dot(&t).abs() <= max_sin * t.norm()
            }
            _ => true,
        };
        let horizontal = tangent_ok(
            x.checked_sub(r).and_then(|xl| self.smooth_point(xl, y)),
            self.smooth_point(x + r, y),
        );
        horizontal
            && tangent_ok(
                y.checked_sub(r).and_then(|yu| self.smooth_point(x, yu)),
                self.smooth_point(x, y + r),
            )
    }

    /// The RANSAC inliers (indices into `points`, the points of `pixels`) whose local
    /// surface agrees with their least-squares plane ([`Self::runs_along`]): drops the strip
    /// of a neighbouring surface that falls inside the RANSAC band at a crease.
    fn normal_consistent(
        &self,
        pixels: &[u32],
        points: &[Point3<f64>],
        inliers: &[usize],
    ) -> Vec<usize> {
        let Some(fit) =
            PointStats::from_points(inliers.iter().filter_map(|&k| points.get(k))).fit()
        else {
            return inliers.to_vec();
        };
        let normal = fit.plane.normal.into_inner();
        let max_sin = MAX_NORMAL_DEVIATION_DEG.to_radians().sin();
        inliers
            .iter()
            .copied()
            .filter(|&k| {
                pixels
                    .get(k)
                    .is_some_and(|&i| self.runs_along(i as usize, &normal, max_sin))
            })
            .collect()
    }

    /// The point seen at pixel `i` (must be valid).
    fn point(&self, i: usize) -> Point3<f64> {
        let z = self.depth[i] as f64;
        Point3::new(
            self.ray_x[i % self.width] * z,
            self.ray_y[i / self.width] * z,
            z,
        )
    }
}

/// A planar patch that passed the filter.
struct Patch {
    stats: PointStats,
    plane: Plane,
    /// Range of its inlier pixels in [`Patches::inlier_pixels`].
    inliers: std::ops::Range<usize>,
}

/// The filtered patches of a frame.
struct Patches {
    patches: Vec<Patch>,
    /// Patch index per label (`None`: rejected).
    patch_of_label: Vec<Option<u32>>,
    /// Inlier pixel indices of all patches, patch after patch.
    inlier_pixels: Vec<u32>,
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

/// Plane through three points, `None` if they are (nearly) collinear.
fn plane_through(a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) -> Option<Plane> {
    let n = (b - a).cross(&(c - a));
    let norm = n.norm();
    (norm > 1e-12).then(|| Plane::from_normal_and_point(nalgebra::Unit::new_unchecked(n / norm), a))
}

/// RANSAC plane of `points` ([RAS19] reference code, 0.025 m): the indices of the inliers of
/// the best hypothesis.
fn ransac_inliers(points: &[Point3<f64>], threshold: f64, seed: u64) -> Vec<usize> {
    let stride = points.len().div_ceil(RANSAC_SAMPLE).max(1);
    let sample: Vec<&Point3<f64>> = points.iter().step_by(stride).collect();
    let score = |plane: &Plane| {
        sample
            .iter()
            .filter(|p| plane.signed_distance(p).abs() < threshold)
            .count()
    };
    let mut best = PointStats::from_points(points).fit().map(|f| f.plane);
    let mut best_score = best.as_ref().map_or(0, score);
    let mut rng = SplitMix64(seed);
    let mut needed = RANSAC_MAX_ITERATIONS;
    let mut iteration = 0;
    while iteration < needed.min(RANSAC_MAX_ITERATIONS) && points.len() >= 3 {
        iteration += 1;
        let pick = |rng: &mut SplitMix64| points.get(rng.below(points.len()));
        let (Some(a), Some(b), Some(c)) = (pick(&mut rng), pick(&mut rng), pick(&mut rng)) else {
            continue;
        };
        let Some(plane) = plane_through(a, b, c) else {
            continue;
        };
        let s = score(&plane);
        if s > best_score {
            best_score = s;
            best = Some(plane);
            let ratio = s as f64 / sample.len().max(1) as f64;
            needed = adaptive_iterations(ratio);
        }
    }
    match best {
        Some(plane) => (0..points.len())
            .filter(|&k| {
                points
                    .get(k)
                    .is_some_and(|p| plane.signed_distance(p).abs() < threshold)
            })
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
    fn new(pre: &Preprocessed, labels: &[u32], config: &ExtractConfig) -> Self {
        let (order, starts) = group_by_label(labels);
        let mut patches = Vec::new();
        let mut patch_of_label = vec![None; starts.len().saturating_sub(1)];
        let mut inlier_pixels: Vec<u32> = Vec::new();
        let mut points: Vec<Point3<f64>> = Vec::new();
        for (label, window) in starts.windows(2).enumerate() {
            let pixels = order.get(window[0]..window[1]).unwrap_or(&[]);
            if pixels.len() <= config.patch_min_points {
                continue;
            }
            points.clear();
            points.extend(pixels.iter().map(|&i| pre.point(i as usize)));
            let inliers = ransac_inliers(&points, config.patch_ransac_threshold, label as u64);
            if inliers.len() <= config.patch_min_points {
                continue;
            }
            let inliers = pre.normal_consistent(pixels, &points, &inliers);
            if inliers.len() <= config.patch_min_points {
                continue;
            }
            let stats = PointStats::from_points(inliers.iter().filter_map(|&k| points.get(k)));
            if !passes_patch_filter(&stats, config) {
                continue;
            }
            let Some(fit) = stats.fit() else { continue };
            let start = inlier_pixels.len();
            inlier_pixels.extend(inliers.iter().filter_map(|&k| pixels.get(k)));
            if let Some(slot) = patch_of_label.get_mut(label) {
                *slot = Some(patches.len() as u32);
            }
            patches.push(Patch {
                stats,
                plane: fit.plane.facing(&Point3::origin()),
                inliers: start..inlier_pixels.len(),
            });
        }
        Self {
            patches,
            patch_of_label,
            inlier_pixels,
        }
    }

    /// Per pixel, the index of the group whose inliers contain it ([`NO_LABEL`]: none).
    fn owner_image(&self, groups: &[Vec<u32>], pixels: usize) -> Vec<u32> {
        let mut owner = vec![NO_LABEL; pixels];
        for (k, group) in groups.iter().enumerate() {
            for patch in group.iter().filter_map(|&p| self.patches.get(p as usize)) {
                for &i in self.inlier_pixels.get(patch.inliers.clone()).unwrap_or(&[]) {
                    owner[i as usize] = k as u32;
                }
            }
        }
        owner
    }

    fn patch_index(&self, label: u32) -> Option<u32> {
        self.patch_of_label.get(label as usize).copied().flatten()
    }

    /// Patch adjacency: pixel pairs joining two patches are counted over the four forward
    /// offsets (8-connectivity, as the reference code does); pairs above
    /// `adjacency_min_pixels` make the patches adjacent.
    fn adjacency(&self, labels: &[u32], width: usize, config: &ExtractConfig) -> Adjacency {
        let mut pairs: Vec<u64> = Vec::new();
        let mut push = |a: u32, b: u32| {
            if a == b || a == NO_LABEL || b == NO_LABEL {
                return;
            }
            if let (Some(pa), Some(pb)) = (self.patch_index(a), self.patch_index(b)) {
                let (lo, hi) = (pa.min(pb), pa.max(pb));
                pairs.push(((lo as u64) << 32) | hi as u64);
            }
        };
        let height = labels.len() / width.max(1);
        for y in 0..height {
            for x in 0..width {
                let a = labels[y * width + x];
                for (dx, dy) in FORWARD_OFFSETS {
                    let (nx, ny) = (x as i64 + dx as i64, y as i64 + dy as i64);
                    if nx >= 0 && ny >= 0 && (nx as usize) < width && (ny as usize) < height {
                        push(a, labels[ny as usize * width + nx as usize]);
                    }
                }
            }
        }
        pairs.sort_unstable();
        let mut edges: Vec<(u32, u32)> = Vec::new();
        let mut start = 0;
        while let Some(&key) = pairs.get(start) {
            let run = pairs[start..].iter().take_while(|&&k| k == key).count();
            if run > config.adjacency_min_pixels {
                let (a, b) = ((key >> 32) as u32, key as u32);
                edges.push((a, b));
                edges.push((b, a));
            }
            start += run;
        }
        Adjacency::from_edges(self.patches.len(), edges)
    }

    /// Flood-fill merge ([RAS19] §3.1): groups of patch indices.
    fn merge(&self, labels: &[u32], width: usize, config: &ExtractConfig) -> Vec<Vec<u32>> {
        let adjacency = self.adjacency(labels, width, config);
        let mut seeds: Vec<u32> = (0..self.patches.len() as u32).collect();
        seeds.sort_by_key(|&p| {
            let n = self.patches.get(p as usize).map_or(0, |q| q.inliers.len());
            (std::cmp::Reverse(n), p)
        });
        let mut assigned = vec![false; self.patches.len()];
        let mut groups = Vec::new();
        for seed in seeds {
            let (Some(first), Some(false)) = (
                self.patches.get(seed as usize),
                assigned.get(seed as usize).copied(),
            ) else {
                continue;
            };
            assigned[seed as usize] = true;
            let mut group = Grower {
                members: vec![seed],
                stats: first.stats,
                plane: first.plane,
            };
            let mut queue = vec![seed];
            while let Some(p) = queue.pop() {
                for &q in adjacency.neighbours(p) {
                    let Some(candidate) = self.patches.get(q as usize) else {
                        continue;
                    };
                    if assigned.get(q as usize).copied().unwrap_or(true) {
                        continue;
                    }
                    if group.try_add(q, candidate, config) {
                        assigned[q as usize] = true;
                        queue.push(q);
                    }
                }
            }
            groups.push(group.members);
        }
        groups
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
    stats: PointStats,
    plane: Plane,
}

impl Grower {
    /// Adds `patch` if it is coplanar with the segment: parallel normals, no step, and the
    /// union stays flat.
    fn try_add(&mut self, index: u32, patch: &Patch, config: &ExtractConfig) -> bool {
        if self.plane.normal.dot(&patch.plane.normal) <= config.merge_normal_dot {
            return false;
        }
        let step_here = self.plane.signed_distance(&patch.stats.mean).abs();
        let step_there = patch.plane.signed_distance(&self.stats.mean).abs();
        if step_here >= config.merge_max_step || step_there >= config.merge_max_step {
            return false;
        }
        let merged = self.stats.merged(&patch.stats);
        let Some(fit) = merged.fit() else {
            return false;
        };
        if fit.curvature() >= segment_max_curvature(config) {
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

/// The [RAS19] §3.1 patch criteria on eigenvalues (point count is checked by the caller).
fn passes_patch_filter(stats: &PointStats, config: &ExtractConfig) -> bool {
    stats.fit().is_some_and(|fit| {
        fit.curvature() < config.patch_max_curvature
            && fit.ratio_3_2() < config.patch_max_eigen_ratio
            && fit.ratio_3_1() < config.patch_max_eigen_ratio
    })
}

/// Pixel stride of the interior subsample fed to the alpha shape: grid points at the
/// farthest valid depth are at most `hull_alpha / 2` apart, so no interior triangle exceeds
/// the alpha radius and the outline is that of the full point set.
fn hull_stride(pre: &Preprocessed, config: &ExtractConfig) -> usize {
    let metres_per_px = pre
        .ray_x
        .get(1)
        .zip(pre.ray_x.first())
        .map_or(0.0, |(a, b)| a - b)
        * config.depth_max;
    if metres_per_px > 0.0 {
        ((0.5 * config.hull_alpha / metres_per_px).floor() as usize).max(1)
    } else {
        1
    }
}

/// Whether pixel `(x, y)` of group `index` has a 4-neighbour outside the group.
fn is_boundary(owner: &[u32], pre: &Preprocessed, x: usize, y: usize, index: u32) -> bool {
    let i = y * pre.width + x;
    x == 0
        || y == 0
        || x + 1 == pre.width
        || y + 1 == pre.height
        || [i - 1, i + 1, i - pre.width, i + pre.width]
            .iter()
            .any(|&j| owner.get(j) != Some(&index))
}

/// A segment before its hull: everything but the polygon.
struct Draft {
    stats: PointStats,
    plane: Plane,
    points: Vec<Point3<f64>>,
    /// Input of the alpha shape: boundary pixels and a grid subsample of the interior.
    hull_points: Vec<Point3<f64>>,
    histogram: ColorHistogram,
    mask: PixelMask,
}

impl Draft {
    /// `None` when the group has fewer than `segment_min_points` points.
    fn new(
        pre: &Preprocessed,
        frame: &RgbdFrame,
        patches: &Patches,
        (index, group): (u32, &[u32]),
        owner: &[u32],
        config: &ExtractConfig,
    ) -> Option<Self> {
        let mut pixels: Vec<u32> = group
            .iter()
            .filter_map(|&p| patches.patches.get(p as usize))
            .flat_map(|p| patches.inlier_pixels.get(p.inliers.clone()).unwrap_or(&[]))
            .copied()
            .collect();
        if pixels.len() < config.segment_min_points {
            return None;
        }
        pixels.sort_unstable();
        let all_points: Vec<Point3<f64>> = pixels.iter().map(|&i| pre.point(i as usize)).collect();
        let stats = PointStats::from_points(&all_points);
        let fit = stats.fit()?;
        if fit.curvature() >= segment_max_curvature(config) {
            return None;
        }
        let plane = fit.plane.facing(&Point3::origin());
        let histogram = ColorHistogram::from_colors(
            pixels
                .iter()
                .filter_map(|&i| frame.rgb.data.get(i as usize).copied()),
            config.hist_hue_bins as u32,
            config.hist_sat_bins as u32,
        );
        let stride = hull_stride(pre, config);
        let hull_points = pixels
            .iter()
            .zip(&all_points)
            .filter(|&(&i, _)| {
                let (x, y) = (i as usize % pre.width, i as usize / pre.width);
                (x % stride == 0 && y % stride == 0) || is_boundary(owner, pre, x, y, index)
            })
            .map(|(_, p)| *p)
            .collect();
        Some(Self {
            stats,
            plane,
            hull_points,
            points: voxel_downsample(&all_points, config.points_voxel),
            histogram,
            mask: PixelMask::from_indices(pre.width as u32, pre.height as u32, &pixels),
        })
    }

    /// Adds the hull; `None` without one or when it is smaller than `hull_min_area`.
    fn into_segment(self, config: &ExtractConfig) -> Option<Segment> {
        let hull = SegmentHull::from_points(
            &self.plane,
            &self.hull_points,
            config.hull_voxel,
            config.hull_alpha,
            config.hull_simplify_stop.sqrt(),
        )?;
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

    #[test]
    fn ransac_rejects_outliers() {
        let mut points: Vec<Point3<f64>> = (0..400)
            .map(|k| Point3::new((k % 20) as f64 * 0.05, (k / 20) as f64 * 0.05, 2.0))
            .collect();
        points.extend((0..40).map(|k| Point3::new(k as f64 * 0.02, 0.3, 2.5)));
        let inliers = ransac_inliers(&points, 0.025, 3);
        assert_eq!(inliers.len(), 400);
        assert!(inliers.iter().all(|&k| k < 400));
    }

    #[test]
    fn adaptive_iterations_shrink_with_inlier_ratio() {
        assert_eq!(adaptive_iterations(1.0), 1);
        assert!(adaptive_iterations(0.9) < adaptive_iterations(0.5));
        assert_eq!(adaptive_iterations(0.0), RANSAC_MAX_ITERATIONS);
    }
}
