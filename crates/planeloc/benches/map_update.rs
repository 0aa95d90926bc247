//! Map update time per frame (issue 5) for the PlaneLoc merged map and the PlaneLoc2 view map
//! ([ACC22] reports 11 ms per frame on an i5-8250U).
//!
//! Scene: a 6 m × 6 m × 3 m room (floor, four walls) with four boxes (their four side faces
//! and top), observed from a camera walking a 1.5 m-radius circle at 1.4 m height, looking
//! outward and slightly down, 30 frames over one turn. Each frame's segments are the parts of
//! the surfaces' 1 cm point grids the 640 × 480 camera sees within 0.2–4 m (at least 1500
//! points), with 3 mm depth noise, built beforehand; the benchmark times only
//! `update` over the 30 frames (the printed figure divides by 30).
//!
//! Run: `cargo bench -p planeloc --bench map_update -- --warm-up-time 1 --measurement-time 3`.

// `criterion_group!` generates an undocumented public function.
#![allow(missing_docs)]

use std::f64::consts::PI;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Matrix3, Point3, Translation3, UnitQuaternion, Vector3};
use planeloc::camera::PinholeCamera;
use planeloc::config::Config;
use planeloc::extract::descriptor::ColorHistogram;
use planeloc::geometry::polygon::SegmentHull;
use planeloc::geometry::{PointStats, Pose};
use planeloc::map::{MapBuilder, MapMethod};
use planeloc::segment::{PixelMask, Segment, voxel_downsample};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const FRAMES: usize = 30;

/// A world rectangle: a 1 cm point grid with a colour (hue bin).
struct Surface {
    points: Vec<Point3<f64>>,
    hue_bin: usize,
}

fn rect(origin: Point3<f64>, u: Vector3<f64>, v: Vector3<f64>, hue_bin: usize) -> Surface {
    let (nu, nv) = ((u.norm() / 0.01) as usize, (v.norm() / 0.01) as usize);
    let points = (0..=nu)
        .flat_map(|i| {
            (0..=nv).map(move |j| origin + u * (i as f64 / nu as f64) + v * (j as f64 / nv as f64))
        })
        .collect();
    Surface { points, hue_bin }
}

fn scene() -> Vec<Surface> {
    let (x, y, z) = (Vector3::x() * 6.0, Vector3::y() * 6.0, Vector3::z() * 3.0);
    let o = Point3::new(-3.0, -3.0, 0.0);
    let mut surfaces = vec![
        rect(o, x, y, 0),
        rect(o, x, z, 4),
        rect(o, y, z, 8),
        rect(o + x, y, z, 12),
        rect(o + y, x, z, 16),
    ];
    for (k, (cx, cy)) in [(-2.0, -2.0), (2.0, -1.5), (1.5, 2.0), (-2.0, 1.0)]
        .iter()
        .enumerate()
    {
        let base = Point3::new(cx - 0.3, cy - 0.25, 0.0);
        let (w, d, h) = (Vector3::x() * 0.6, Vector3::y() * 0.5, Vector3::z() * 0.8);
        let hue = 20 + k;
        surfaces.extend([
            rect(base, w, h, hue),
            rect(base, d, h, hue),
            rect(base + d, w, h, hue),
            rect(base + w, d, h, hue),
            rect(base + h, w, d, hue),
        ]);
    }
    surfaces
}

/// Camera `k` of the circle: at 1.4 m, looking outward and 15° down.
fn pose(k: usize) -> Pose {
    let a = 2.0 * PI * k as f64 / FRAMES as f64;
    let eye = Point3::new(1.5 * a.cos(), 1.5 * a.sin(), 1.4);
    let forward = Vector3::new(a.cos(), a.sin(), -0.27).normalize();
    let right = forward.cross(&Vector3::z()).normalize();
    let down = forward.cross(&right);
    let r = Matrix3::from_columns(&[right, down, forward]);
    Pose::from_parts(
        Translation3::from(eye.coords),
        UnitQuaternion::from_matrix(&r),
    )
}

/// What the camera at `t_world_cam` sees of `surface`, as a camera-frame segment.
fn observe(
    surface: &Surface,
    t_world_cam: &Pose,
    camera: &PinholeCamera,
    rng: &mut ChaCha8Rng,
) -> Option<Segment> {
    let t_cam_world = t_world_cam.inverse();
    let points: Vec<Point3<f64>> = surface
        .points
        .iter()
        .map(|p| t_cam_world * p)
        .filter(|p| {
            p.z > 0.2 && p.z < 4.0 && camera.project(p).is_some_and(|uv| camera.contains(&uv))
        })
        .map(|p| p * (1.0 + rng.random_range(-0.003..0.003) / p.z))
        .collect();
    if points.len() < 1500 {
        return None;
    }
    let stats = PointStats::from_points(&points);
    let plane = stats.fit()?.plane.facing(&Point3::origin());
    let hull = SegmentHull::from_points(&plane, &points, 0.01, 0.05, 0.0025)?;
    let mut values = vec![0.0; 64];
    values[surface.hue_bin.min(31)] = 1.0;
    values[40] = 1.0;
    Some(Segment {
        stats,
        plane,
        hull,
        points: voxel_downsample(&points, 0.01),
        histogram: ColorHistogram {
            hue_bins: 32,
            values,
        },
        image_area_px: points.len() as u32,
        mask: PixelMask::from_indices(camera.width, camera.height, &[]),
        descriptor: None,
    })
}

fn frames(camera: &PinholeCamera) -> Vec<(Pose, Vec<Segment>)> {
    let surfaces = scene();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    (0..FRAMES)
        .map(|k| {
            let t = pose(k);
            let segs = surfaces
                .iter()
                .filter_map(|s| observe(s, &t, camera, &mut rng))
                .collect();
            (t, segs)
        })
        .collect()
}

fn run(
    method: MapMethod,
    config: &Config,
    camera: &PinholeCamera,
    data: &[(Pose, Vec<Segment>)],
) -> MapBuilder {
    let mut map = MapBuilder::global(method, config);
    for (k, (t, segs)) in data.iter().enumerate() {
        map.update(segs, t, k as f64 * 0.7, camera);
    }
    map
}

fn bench_map_update(c: &mut Criterion) {
    let camera = PinholeCamera::kinect_like();
    let data = frames(&camera);
    let observed: usize = data.iter().map(|(_, s)| s.len()).sum();
    for (name, method, config) in [
        (
            "merged_map_30_frames",
            MapMethod::PlaneLoc,
            Config::planeloc(),
        ),
        (
            "view_map_30_frames",
            MapMethod::PlaneLoc2,
            Config::planeloc2(),
        ),
    ] {
        let clock = Instant::now();
        let map = run(method, &config, &camera, &data);
        let per_frame = clock.elapsed().as_secs_f64() * 1e3 / FRAMES as f64;
        println!(
            "{name}: {observed} observed segments -> {} map segments; one pass {per_frame:.2} ms/frame",
            map.len()
        );
        c.bench_function(name, |b| b.iter(|| run(method, &config, &camera, &data)));
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench_map_update
}
criterion_main!(benches);
