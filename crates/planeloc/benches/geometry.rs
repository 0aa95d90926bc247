//! Speed of the geometry primitives (issue 2): building an alpha-shape hull of a noisy 1 m ×
//! 0.8 m planar patch (≈ 32 000 points at 5 mm, 1 cm voxels, α = 0.05 m, the [RAS19] values),
//! the overlap area of two such hulls on tilted planes, the minimal-plane difference and
//! the SE(3) logarithm.
//!
//! Run: `cargo bench -p planeloc --bench geometry -- --warm-up-time 1 --measurement-time 3`.

// `criterion_group!` generates an undocumented public function.
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Point3, Unit, UnitQuaternion, Vector3};
use planeloc::geometry::{MinimalPlane, Plane, Pose, SegmentHull, se3_log};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Points on a 1 m × 0.8 m patch of `plane` every 5 mm, jittered by ±2 mm in-plane and
/// ±3 mm off-plane, with a 0.3 m × 0.3 m notch cut out of one corner.
fn patch(plane: &Plane, rng: &mut ChaCha8Rng) -> Vec<Point3<f64>> {
    let (u, v) = plane.basis();
    let n = plane.normal.into_inner();
    let mut points = Vec::new();
    for i in 0..200 {
        for j in 0..160 {
            let (a, b) = (i as f64 * 0.005, j as f64 * 0.005);
            if a > 0.7 && b > 0.5 {
                continue;
            }
            let jitter = |r: &mut ChaCha8Rng, s: f64| r.random_range(-s..s);
            points.push(
                plane.origin_point()
                    + u * (a + jitter(rng, 0.002))
                    + v * (b + jitter(rng, 0.002))
                    + n * jitter(rng, 0.003),
            );
        }
    }
    points
}

fn bench_geometry(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let plane = Plane::new(Unit::new_normalize(Vector3::new(0.2, -0.1, 1.0)), 1.5);
    let points = patch(&plane, &mut rng);
    c.bench_function("hull_from_points_32k", |b| {
        b.iter(|| SegmentHull::from_points(&plane, black_box(&points), 0.01, 0.05, 0.0025))
    });

    let Some(hull_a) = SegmentHull::from_points(&plane, &points, 0.01, 0.05, 0.0025) else {
        return;
    };
    let tilt = Pose::from_parts(
        Vector3::new(0.1, 0.05, 0.02).into(),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.2),
    );
    let hull_b = hull_a.transformed(&tilt);
    c.bench_function("hull_intersection_area", |b| {
        b.iter(|| black_box(&hull_a).intersection_area(black_box(&hull_b)))
    });

    let (p, q) = (
        MinimalPlane::from_plane(&plane),
        MinimalPlane::from_plane(&plane.transformed(&tilt)),
    );
    c.bench_function("minimal_plane_difference", |b| {
        b.iter(|| black_box(&p).difference(black_box(&q)))
    });
    c.bench_function("se3_log", |b| b.iter(|| se3_log(black_box(&tilt))));
}

criterion_group!(benches, bench_geometry);
criterion_main!(benches);
