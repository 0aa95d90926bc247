//! Planar segment extraction on the real TUM RGB-D fr3/cabinet keyframes ([RAS19] §3.1):
//! the floor and the visible cabinet faces are found in every keyframe, and, moved to the
//! world frame with the ground-truth poses, they agree across keyframes.
//!
//! The surfaces are not given by the dataset, so the test derives them: all segments of all
//! keyframes, in the world frame, are clustered greedily by plane (largest first; normal
//! within 10°, distance within 0.08 m). The floor is the lowest horizontal cluster, the
//! cabinet top the other large horizontal one, the faces the four vertical clusters seen in
//! the most keyframes. A face counts as visible in a keyframe when the camera is in front of
//! it and the face's mean centroid projects inside the image; it must then be found.
//!
//! The test lives in planeloc-io because it reads the dataset with `TumDataset`
//! (planeloc-io depends on planeloc, so the other way round would be a cycle). It skips with
//! a message when `/work/shared/data` is absent.
#![allow(clippy::unwrap_used)] // helpers outside #[test] fns panic on setup failure by design

use planeloc_testdata::{CABINET, shared_data};

use nalgebra::{Point3, Unit, Vector3};
use planeloc::config::ExtractConfig;
use planeloc::extract::{ColorHistogram, extract_rgbd};
use planeloc::geometry::{Plane, Pose};
use planeloc_io::TumDataset;

/// Largest mean and largest single L1 distance `h` between a segment's sampled colour
/// histogram and the histogram of every pixel of its mask (measured on the 58 keyframes
/// with cells of 3: mean 0.039, max 0.251 over 269 segments).
const MAX_MEAN_SAMPLING_DISTANCE: f64 = 0.08;
const MAX_SAMPLING_DISTANCE: f64 = 0.4;

/// Segments of one keyframe in the world frame: plane, centroid, area.
struct Seen {
    plane: Plane,
    centroid: Point3<f64>,
    area: f64,
}

/// A surface: the planes of the segments assigned to it, with the keyframes they came from.
struct Cluster {
    plane: Plane,
    members: Vec<(usize, Plane, Point3<f64>)>,
}

impl Cluster {
    fn accepts(&self, plane: &Plane) -> bool {
        self.plane.angle_to(plane).to_degrees() < 10.0 && (self.plane.d - plane.d).abs() < 0.08
    }

    fn frames(&self) -> Vec<usize> {
        let mut f: Vec<usize> = self.members.iter().map(|m| m.0).collect();
        f.sort_unstable();
        f.dedup();
        f
    }

    fn mean_centroid(&self) -> Point3<f64> {
        let sum: Vector3<f64> = self.members.iter().map(|m| m.2.coords).sum();
        Point3::from(sum / self.members.len() as f64)
    }
}

fn visible(face: &Cluster, t_world_cam: &Pose, camera: &planeloc::PinholeCamera) -> bool {
    let centre = t_world_cam.translation.vector.into();
    if face.plane.signed_distance(&centre) < 0.3 {
        return false;
    }
    let in_cam = t_world_cam.inverse() * face.mean_centroid();
    camera.project(&in_cam).is_some_and(|uv| {
        uv.x > 40.0
            && uv.y > 40.0
            && uv.x < camera.width as f64 - 40.0
            && uv.y < camera.height as f64 - 40.0
    })
}

/// Every pixel (the paper's pipeline, the PlaneLoc2 preset's) and cells of 3 pixels (the
/// default, `extract.cell_size`).
#[test]
fn floor_and_cabinet_faces_are_found_and_consistent() {
    for cell_size in [1, 3] {
        faces_are_found_and_consistent(&ExtractConfig {
            cell_size,
            ..ExtractConfig::default()
        });
    }
}

fn faces_are_found_and_consistent(config: &ExtractConfig) {
    let Some(dir) = shared_data(CABINET) else {
        return;
    };
    let data = TumDataset::open(&dir).unwrap();
    let (frames, poses) = world_segments(&data, config);
    let clusters = clusters_by_plane(&frames);
    let (floor, top, faces) = floor_top_and_faces(&clusters);
    let height = top.plane.d - floor.plane.d;
    assert!((height - 0.55).abs() < 0.1, "cabinet height {height}");

    let n = frames.len();
    let mut surfaces = vec![("floor", floor, (0..n).collect::<Vec<_>>())];
    for (name, c) in [("top", top)]
        .into_iter()
        .chain(faces.iter().map(|&c| ("face", c)))
    {
        let expected = (0..n)
            .filter(|&i| visible(c, &poses[i], data.camera()))
            .collect();
        surfaces.push((name, c, expected));
    }
    for (name, surface, expected) in &surfaces {
        check_surface(name, surface, expected, &frames);
    }
}

/// Every keyframe's segments in the world frame (ground-truth poses), with the poses.
fn world_segments(data: &TumDataset, config: &ExtractConfig) -> (Vec<Vec<Seen>>, Vec<Pose>) {
    let mut frames: Vec<Vec<Seen>> = Vec::new();
    let mut poses = Vec::new();
    let mut total_ms = 0.0;
    for i in 0..data.len() {
        let frame = data.frame(i).unwrap();
        let t_world_cam = data.groundtruth(i).unwrap();
        let out = extract_rgbd(&frame, config).unwrap();
        total_ms += out.timings.total().as_secs_f64() * 1e3;
        frames.push(
            out.segments
                .iter()
                .map(|s| Seen {
                    plane: s.plane.transformed(&t_world_cam),
                    centroid: t_world_cam * s.stats.mean,
                    area: s.area_m2(),
                })
                .collect(),
        );
        poses.push(t_world_cam);
    }
    eprintln!(
        "cell {}: {} keyframes, {:.1} ms per frame (test profile)",
        config.cell_size,
        frames.len(),
        total_ms / frames.len() as f64
    );
    (frames, poses)
}

/// All segments of all keyframes clustered greedily by plane, largest first.
fn clusters_by_plane(frames: &[Vec<Seen>]) -> Vec<Cluster> {
    let mut all: Vec<(usize, &Seen)> = frames
        .iter()
        .enumerate()
        .flat_map(|(i, f)| f.iter().map(move |s| (i, s)))
        .collect();
    all.sort_by(|a, b| b.1.area.total_cmp(&a.1.area));
    let mut clusters: Vec<Cluster> = Vec::new();
    for (i, s) in all {
        match clusters.iter_mut().find(|c| c.accepts(&s.plane)) {
            Some(c) => c.members.push((i, s.plane, s.centroid)),
            None => clusters.push(Cluster {
                plane: s.plane,
                members: vec![(i, s.plane, s.centroid)],
            }),
        }
    }
    clusters
}

/// The floor (lower) and cabinet top among the two horizontal clusters seen in the most
/// keyframes, and the four vertical clusters seen in the most keyframes.
fn floor_top_and_faces(clusters: &[Cluster]) -> (&Cluster, &Cluster, Vec<&Cluster>) {
    let up = Vector3::z();
    let mut horizontal: Vec<&Cluster> = clusters
        .iter()
        .filter(|c| c.plane.normal.dot(&up) > 0.95)
        .collect();
    horizontal.sort_by_key(|c| std::cmp::Reverse(c.frames().len()));
    let mut vertical: Vec<&Cluster> = clusters
        .iter()
        .filter(|c| c.plane.normal.dot(&up).abs() < 0.2)
        .collect();
    vertical.sort_by_key(|c| std::cmp::Reverse(c.frames().len()));
    vertical.truncate(4);
    assert!(
        horizontal.len() >= 2 && vertical.len() == 4,
        "floor, cabinet top and four faces"
    );
    if horizontal[0].plane.d < horizontal[1].plane.d {
        (horizontal[0], horizontal[1], vertical)
    } else {
        (horizontal[1], horizontal[0], vertical)
    }
}

/// In every keyframe of `expected` the largest segment within 10° and 0.12 m of `surface`
/// exists, and those segments agree: normals within 5°, offsets with a spread below 5 cm.
fn check_surface(name: &str, surface: &Cluster, expected: &[usize], frames: &[Vec<Seen>]) {
    let found: Vec<(usize, Plane)> = expected
        .iter()
        .filter_map(|&i| {
            frames[i]
                .iter()
                .filter(|s| {
                    surface.plane.angle_to(&s.plane).to_degrees() < 10.0
                        && (s.plane.d - surface.plane.d).abs() < 0.12
                })
                .max_by(|a, b| a.area.total_cmp(&b.area))
                .map(|s| (i, s.plane))
        })
        .collect();
    let missed: Vec<usize> = expected
        .iter()
        .copied()
        .filter(|i| !found.iter().any(|f| f.0 == *i))
        .collect();
    let mean = Unit::new_normalize(
        found
            .iter()
            .map(|f| f.1.normal.into_inner())
            .sum::<Vector3<f64>>(),
    );
    let angles: Vec<f64> = found
        .iter()
        .map(|f| f.1.normal.dot(&mean).clamp(-1.0, 1.0).acos().to_degrees())
        .collect();
    let ds: Vec<f64> = found.iter().map(|f| f.1.d).collect();
    let d_mean = ds.iter().sum::<f64>() / ds.len().max(1) as f64;
    let d_std =
        (ds.iter().map(|d| (d - d_mean).powi(2)).sum::<f64>() / ds.len().max(1) as f64).sqrt();
    let max_angle = angles.iter().copied().fold(0.0, f64::max);
    let mean_angle = angles.iter().sum::<f64>() / angles.len().max(1) as f64;
    let d_range =
        ds.iter().copied().fold(f64::MIN, f64::max) - ds.iter().copied().fold(f64::MAX, f64::min);
    eprintln!(
        "{name:5} n=({:+.2},{:+.2},{:+.2}) d={d_mean:+.3}: visible in {:2}, found in {:2}, missed {missed:?}; \
         normal spread mean {mean_angle:.2}° max {max_angle:.2}°, d std {d_std:.3} m range {d_range:.3} m",
        mean.x,
        mean.y,
        mean.z,
        expected.len(),
        found.len(),
    );
    assert!(missed.is_empty(), "{name} missed in keyframes {missed:?}");
    assert!(max_angle < 5.0 && d_std < 0.05, "{name}: spread too large");
}

/// With cells, a segment's colour histogram samples the middle pixel row of each cell row
/// (`extract::rgbd`, for speed); it must stay close to the histogram of all its mask's
/// pixels, far inside the candidate threshold τ_hist = 2.5 of the L1 distance `h` ∈ [0, 4].
#[test]
fn sampled_histograms_match_every_pixel_histograms() {
    let Some(dir) = shared_data(CABINET) else {
        return;
    };
    let data = TumDataset::open(&dir).unwrap();
    let config = ExtractConfig::default();
    let bins = (config.hist_hue_bins as u32, config.hist_sat_bins as u32);
    let mut distances = Vec::new();
    for i in 0..data.len() {
        let frame = data.frame(i).unwrap();
        for s in extract_rgbd(&frame, &config).unwrap().segments {
            let colours = s.mask.indices().map(|p| frame.rgb.data[p as usize]);
            let every_pixel = ColorHistogram::from_colors(colours, bins.0, bins.1);
            distances.push(s.histogram.l1_distance(&every_pixel));
        }
    }
    let mean = distances.iter().sum::<f64>() / distances.len() as f64;
    let max = distances.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "cells of {}: {} segments, L1 distance to the every-pixel histogram \
         mean {mean:.3}, max {max:.3}",
        config.cell_size,
        distances.len()
    );
    assert!(distances.len() >= data.len(), "too few segments");
    assert!(mean <= MAX_MEAN_SAMPLING_DISTANCE, "mean {mean:.3}");
    assert!(max <= MAX_SAMPLING_DISTANCE, "max {max:.3}");
}
