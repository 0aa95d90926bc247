//! Planar segment extraction time per 640×480 RGB-D frame, single-threaded ([RAS19] §3.1
//! reports 736 ms per frame on a Core i5-3230M; CAPE 3.3 ms; our target ≤ 10 ms).
//!
//! Frames: a real TUM fr3/cabinet keyframe from `../shared/data` (skipped when absent) and a
//! synthetic room corner (floor and two walls, Kinect-like noise). Besides criterion's total,
//! the benchmark prints the mean [`ExtractionTimings`] stage breakdown over its own runs and
//! a fingerprint of the segments, which must not change when an optimisation keeps the
//! outputs bit for bit (compare two builds' fingerprints in one run).
//!
//! Run: `cargo bench -p planeloc --bench extract -- --warm-up-time 1 --measurement-time 3`;
//! only some cell sizes: `PLANELOC_BENCH_CELLS=3 cargo bench ...` (comma-separated).

// `criterion_group!` generates an undocumented public function.
#![allow(missing_docs)]

use std::hash::{DefaultHasher, Hash, Hasher};
use std::path::Path;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Unit, Vector3};
use planeloc::camera::PinholeCamera;
use planeloc::config::ExtractConfig;
use planeloc::extract::{ExtractionTimings, extract_rgbd};
use planeloc::frame::{Image, RgbdFrame};
use planeloc::geometry::Plane;
use planeloc::segment::Segment;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const TUM: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../../shared/data/tum-fr3-cabinet-keyframes"
);

/// Keyframe 3 of fr3/cabinet: `rgb/<t>.jpg` and `depth/<t>.png` (scale 5000).
fn tum_frame() -> Option<RgbdFrame> {
    let dir = Path::new(TUM);
    let stamp = "1341841280.8507";
    let rgb = image::open(dir.join(format!("rgb/{stamp}.jpg")))
        .ok()?
        .to_rgb8();
    let depth = image::open(dir.join(format!("depth/{stamp}.png")))
        .ok()?
        .to_luma16();
    let (w, h) = rgb.dimensions();
    Some(RgbdFrame {
        timestamp: 0.0,
        camera: PinholeCamera {
            fx: 535.4,
            fy: 539.2,
            cx: 320.1,
            cy: 247.6,
            width: w,
            height: h,
        },
        rgb: Image {
            width: w,
            height: h,
            data: rgb.pixels().map(|p| p.0).collect(),
        },
        depth: Image {
            width: w,
            height: h,
            data: depth.pixels().map(|p| p.0[0] as f32 / 5000.0).collect(),
        },
    })
}

/// Floor (y = 1), back wall (z = 3), left wall (x = −1.2) seen from the origin, with
/// σ = 1.425e-3·z² depth noise and a light colour grain.
fn room_corner() -> RgbdFrame {
    let camera = PinholeCamera::kinect_like();
    let planes = [
        (
            Plane::new(Unit::new_normalize(Vector3::new(0.0, -1.0, 0.0)), -1.0),
            [180u8, 40, 40],
        ),
        (
            Plane::new(Unit::new_normalize(Vector3::new(0.0, 0.0, -1.0)), -3.0),
            [40, 160, 60],
        ),
        (
            Plane::new(Unit::new_normalize(Vector3::new(1.0, 0.0, 0.0)), -1.2),
            [50, 60, 200],
        ),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (w, h) = (camera.width, camera.height);
    let mut rgb = Image::filled(w, h, [0u8; 3]);
    let mut depth = Image::filled(w, h, 0.0f32);
    for v in 0..h {
        for u in 0..w {
            let ray = camera.ray(u as f64, v as f64);
            let hit = planes
                .iter()
                .filter_map(|(p, c)| {
                    let denom = p.normal.dot(&ray);
                    (denom.abs() > 1e-9).then(|| (p.d / denom, *c))
                })
                .filter(|(z, _)| *z > 0.0)
                .min_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((z, color)) = hit {
                let i = rgb.index(u, v);
                let noise: f64 = rng.random_range(-1.0..1.0) * 1.425e-3 * z * z * 1.7;
                depth.data[i] = (z + noise) as f32;
                let grain: u8 = rng.random_range(0..7);
                rgb.data[i] = color.map(|c| c.saturating_add(grain));
            }
        }
    }
    RgbdFrame {
        timestamp: 0.0,
        camera,
        rgb,
        depth,
    }
}

/// Hash of the segments' `Debug` text (floats print exactly): equal before and after an
/// optimisation when the outputs are bit for bit the same (within one toolchain).
fn fingerprint(segments: &[Segment]) -> u64 {
    let mut hasher = DefaultHasher::new();
    format!("{segments:?}").hash(&mut hasher);
    hasher.finish()
}

fn mean_timings(
    frame: &RgbdFrame,
    config: &ExtractConfig,
    runs: u32,
) -> (ExtractionTimings, usize, u64) {
    let mut sum = ExtractionTimings::default();
    let mut count = 0;
    let mut digest = 0;
    for _ in 0..runs {
        let out = extract_rgbd(frame, config).expect("consistent frame");
        digest = fingerprint(&out.segments);
        let t = out.timings;
        sum.preprocess += t.preprocess;
        sum.graph += t.graph;
        sum.label_filter += t.label_filter;
        sum.patches += t.patches;
        sum.merge += t.merge;
        sum.segments += t.segments;
        sum.hulls += t.hulls;
        count = out.segments.len();
    }
    let div = |d: Duration| d / runs;
    (
        ExtractionTimings {
            preprocess: div(sum.preprocess),
            graph: div(sum.graph),
            label_filter: div(sum.label_filter),
            patches: div(sum.patches),
            merge: div(sum.merge),
            segments: div(sum.segments),
            hulls: div(sum.hulls),
        },
        count,
        digest,
    )
}

/// The cell sizes to measure, in order: `PLANELOC_BENCH_CELLS` (comma-separated), else cells
/// of 3 (the default), 2 and the paper's every pixel.
fn cell_sizes() -> Vec<usize> {
    let Ok(list) = std::env::var("PLANELOC_BENCH_CELLS") else {
        return vec![3, 2, 1];
    };
    list.split(',')
        .map(|s| match s.trim().parse() {
            Ok(size) if size >= 1 => size,
            _ => panic!("PLANELOC_BENCH_CELLS={list:?}: {s:?} is not a cell size (1, 2, 3, ...)"),
        })
        .collect()
}

fn bench_extract(c: &mut Criterion) {
    let mut frames = vec![("room_corner", room_corner())];
    match tum_frame() {
        Some(f) => frames.push(("tum_fr3_cabinet", f)),
        None => {
            eprintln!("TUM keyframe not found under {TUM}; benchmarking the synthetic frame only")
        }
    }
    let default = ExtractConfig::default();
    let cell_sizes = cell_sizes();
    for (name, frame) in &frames {
        for &cell_size in &cell_sizes {
            let config = ExtractConfig {
                cell_size,
                ..default.clone()
            };
            let (t, segments, digest) = mean_timings(frame, &config, 10);
            let ms = |d: Duration| d.as_secs_f64() * 1e3;
            eprintln!(
                "{name}, cell {cell_size}: {segments} segments (fingerprint {digest:016x}); mean stage ms: preprocess {:.2}, graph {:.2}, label filter {:.2}, patches {:.2}, merge {:.2}, segments {:.2}, hulls {:.2}; total {:.2}",
                ms(t.preprocess),
                ms(t.graph),
                ms(t.label_filter),
                ms(t.patches),
                ms(t.merge),
                ms(t.segments),
                ms(t.hulls),
                ms(t.total())
            );
            c.bench_function(&format!("extract_rgbd/{name}/cell_{cell_size}"), |b| {
                b.iter(|| extract_rgbd(frame, &config).expect("consistent frame"))
            });
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench_extract
}
criterion_main!(benches);
