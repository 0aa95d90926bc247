//! Planar segments from one RGB-D frame ([RAS19] §3.1, Fig. 4; SPEC §1 and §10).
//!
//! The graph, patches, merge and hull work on *cells*: squares of `cell_size × cell_size`
//! pixels (ours, for speed; `cell_size = 1` is the paper's every-pixel pipeline, bit for bit
//! the extractor before cells existed). A cell is the exact moments (count, centroid,
//! scatter) of its valid pixels' raw points, so every statistic built from cells is the
//! statistic of those pixels; masks and pixel counts stay per pixel, and a segment's colour
//! histogram samples one pixel row per cell row ([`segments`]). Component sizes, thresholds
//! and point counts are counted in pixels throughout.
//!
//! Stages of [`extract_rgbd`], each a pass over flat buffers and each timed in
//! [`ExtractionTimings`] (the stage's name there in italics):
//! 1. [`cells`] (*preprocess*): valid depth, each cell's grey and the moments of its valid
//!    points, the blurred grey and depth of the cells;
//! 2. [`graph`] (*graph*, *label filter*): Felzenszwalb–Huttenlocher on the cells with the
//!    [RAS19] eq. 1 grey + depth weight, then the majority filter of the labels;
//! 3. [`patches`] (*patches*): per label a RANSAC plane, the local surface test and the
//!    patch filter;
//! 4. [`merge`] (*merge*): patch adjacency and flood-fill merge into coplanar groups;
//! 5. [`segments`] (*segments*): per kept group its exact `(N, μ, S)`, plane, points,
//!    colour histogram and pixel mask;
//! 6. [`hull`] (*hulls*): the hull of each segment, on the outline of its cell mask traced by
//!    [`outline`], or an alpha shape for fragmented masks.
//!
//! Shared by the stages: [`moments`] (a set of cells' exact moments in `f64`) and
//! [`flatness`] (the noise-aware flatness tests of patches, merge and segments); the RANSAC
//! plane fit, its random generator and `erf` are in `crate::numerics`. Each stage's doc says
//! where it departs from the paper and the reference code.
//!
//! Cells (`cell_size > 1`) and what they change, measured (figures in the issue 4 notes):
//! at 2 and 3 pixels every simulated world passes the purity/recall/normal gates and the TUM
//! cabinet test passes; at 4 a 3279 px workshop surface is lost, at 5 two office surfaces.
//! A segment's points are not only its cells' centroids: a cell wider than about 1.5
//! voxels adds `m × m` of its valid pixels' raw points instead, `m` its width in voxels
//! ([`cells::Cells::push_samples`]). With centroids alone a surface beyond 2.6 m (cells of
//! 3, 1 cm voxels) kept up to 5× fewer points than with every pixel, so the near floor
//! outweighed the walls in the fitness check's mean ([RAS19] eq. 25): with cells of 3 as
//! the default the simulated workshop localized 11/15 (73 %), one query failing on fitness
//! 0.075 > 0.07 (0.043 with every pixel); with the samples 12/15 (80 %, the test's bound;
//! office 24/25, corridor, symmetric and cross-world queries all unknown, 0 incorrect), for
//! 3 % more instructions per TUM frame. Cells of 3 are the default, 6–10× faster than every
//! pixel on a TUM frame. The PlaneLoc2 preset keeps every pixel, chosen on training
//! workshops ([`crate::config::ExtractConfig`]'s `cell_size`): a view map of RGB-D cells
//! holds fewer surfaces by a single segment (on the test workshop, seed 7, one surface by 11
//! segments and 26 of 33 by one; every pixel: 29 of 34). Optimised maps
//! (`map build --optimize`) refine slightly worse from cells: over ten odometry draws 86.3
//! → 42.1 mm ATE, worst draw 0.81×, against 35.1 mm and 0.76× from every pixel, with plane
//! errors alike (`tests/optimized_map.rs`). RANSAC keeps or drops whole cells by their
//! centroid, so the band truncates only the centroid's share of the depth noise
//! (`band_limited_noise` in [`flatness`]). On a far (3.3 m) noisy wall of 20 × 12 px bricks
//! each brick stays one component of cells (pixel components sometimes span two), so fewer
//! patches merge past `segment_min_points` (cells of 3: 39 k px in segments against 129 k).
//! There, 7-cell-wide strips at the image's left and right edges came out with normals ≈ 6°
//! off: not an error of cells but the least-squares plane's errors-in-variables bias — depth
//! noise runs along rays 31° off the optical axis, which adds `r_x σ_z²` per point to the
//! x–z scatter, as much as a 13 cm wide strip's own spread can outweigh; the pixel
//! pipeline's wider segments hide it. Fitting `S − Σ_i S_i` instead of `S` would remove it
//! (not done: it changes every plane).
//!
//! Speed (issue 4): every stage is a pass over flat row-major buffers with no per-pixel
//! allocation; each stage's doc says how it gets there. `cargo bench -p planeloc --bench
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
//! points (~0.8 ms each). Tried and measured without gain (not kept), besides what the stages
//! list: keeping every allocation on the heap across frames (glibc tunables), and building
//! for x86-64-v3 (AVX2; ~4 % faster, not worth a less portable binary).

mod cells;
mod flatness;
mod graph;
mod hull;
mod merge;
mod moments;
mod outline;
mod patches;
mod segments;

use std::time::{Duration, Instant};

use super::ExtractError;
use super::felzenszwalb::majority_filter;
use crate::config::ExtractConfig;
use crate::frame::RgbdFrame;
use crate::segment::Segment;
use cells::Cells;
use patches::Patches;
use segments::build_drafts;

pub use crate::numerics::ransac::RANSAC_SAMPLE;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::PinholeCamera;
    use crate::frame::{DepthImage, Image, RgbImage};
    use crate::geometry::Plane;
    use crate::numerics::random::SplitMix64;
    use nalgebra::{Point3, Unit, Vector3};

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
        // every pixel, as the paper (cells merge fewer of these bricks: see `cell_size`); the
        // local surface test without its quantisation allowance, which this wall (Gaussian
        // noise, no disparity steps) does not need, so that only the flatness tests differ
        let aware = ExtractConfig {
            cell_size: 1,
            tangent_noise_allowance: 0.0,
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
}
