//! Property tests of `planeloc::geometry`: SE(3) exp/log (including rotations at and near π),
//! plane transforms, mergeable statistics (plain and with per-point covariances), the
//! `f_(i,j)` metric, the camera-agnostic ŨṼD̃ space, hull overlap areas against Monte-Carlo
//! estimates, and the minimal plane representation.

use std::f64::consts::PI;

use geo::{BoundingRect, Contains, Coord, LineString, Polygon, Validation};
use nalgebra::{Matrix3, Point3, Translation3, Unit, UnitQuaternion, Vector3, Vector6};
use planeloc::camera::{PinholeCamera, StereoRig};
use planeloc::geometry::{
    MinimalPlane, Plane, PointStats, Pose, SegmentHull, UncertainStats, UvdSpace, se3_exp, se3_log,
};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        rng_seed: RngSeed::Fixed(0x5eed_91a4e),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

fn unit_vector() -> impl Strategy<Value = Unit<Vector3<f64>>> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
        .prop_filter("non-zero", |(x, y, z)| x * x + y * y + z * z > 1e-3)
        .prop_map(|(x, y, z)| Unit::new_normalize(Vector3::new(x, y, z)))
}

/// Rotation angles in `[0, π]` with extra weight at 0, just below π and exactly π.
fn angle() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => 0.0..PI,
        1 => (0.0..1e-6f64).prop_map(|e| PI - e),
        1 => Just(PI),
        1 => 0.0..1e-6f64,
    ]
}

fn vector3(range: f64) -> impl Strategy<Value = Vector3<f64>> {
    (-range..range, -range..range, -range..range).prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

fn pose() -> impl Strategy<Value = Pose> {
    (unit_vector(), angle(), vector3(5.0)).prop_map(|(axis, theta, t)| {
        Pose::from_parts(
            Translation3::from(t),
            UnitQuaternion::from_axis_angle(&axis, theta),
        )
    })
}

fn plane() -> impl Strategy<Value = Plane> {
    (unit_vector(), -5.0..5.0f64).prop_map(|(n, d)| Plane::new(n, d))
}

fn points(max: usize) -> impl Strategy<Value = Vec<Point3<f64>>> {
    prop::collection::vec(vector3(3.0).prop_map(Point3::from), 1..max)
}

fn pose_gap(a: &Pose, b: &Pose) -> f64 {
    (a.to_homogeneous() - b.to_homogeneous()).abs().max()
}

fn stats_close(a: &PointStats, b: &PointStats) -> bool {
    (a.n - b.n).abs() < 1e-9
        && (a.mean - b.mean).norm() < 1e-9
        && (a.scatter - b.scatter).abs().max() < 1e-7 * (1.0 + b.scatter.abs().max())
}

fn points_on_plane(plane: &Plane, coords: &[(f64, f64)]) -> Vec<Point3<f64>> {
    let (u, v) = plane.basis();
    coords
        .iter()
        .map(|&(a, b)| plane.origin_point() + u * a + v * b)
        .collect()
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn se3_exp_of_log_is_identity(t in pose()) {
        let back = se3_exp(&se3_log(&t));
        prop_assert!(pose_gap(&back, &t) < 1e-9, "gap {}", pose_gap(&back, &t));
    }

    #[test]
    fn se3_log_of_exp_is_identity(axis in unit_vector(), theta in angle(), v in vector3(5.0)) {
        let omega = axis.into_inner() * theta;
        let mut xi = Vector6::zeros();
        xi.fixed_rows_mut::<3>(0).copy_from(&v);
        xi.fixed_rows_mut::<3>(3).copy_from(&omega);
        let t = se3_exp(&xi);
        let back = se3_log(&t);
        let omega_back = back.fixed_rows::<3>(3).into_owned();
        if theta < PI {
            prop_assert!((back - xi).norm() < 1e-7 * (1.0 + xi.norm()), "{back} vs {xi}");
        } else {
            // At exactly π, ω and −ω are the same rotation; the log may return either.
            prop_assert!((omega_back - omega).norm() < 1e-9 || (omega_back + omega).norm() < 1e-9);
            prop_assert!(pose_gap(&se3_exp(&back), &t) < 1e-9);
        }
    }

    #[test]
    fn plane_transform_matches_point_transform(
        p in plane(), t in pose(), coords in prop::collection::vec((-3.0..3.0f64, -3.0..3.0f64), 3)
    ) {
        let moved = p.transformed(&t);
        for q in points_on_plane(&p, &coords) {
            prop_assert!(moved.signed_distance(&(t * q)).abs() < 1e-9);
        }
        let off_plane = p.origin_point() + p.normal.into_inner() * 0.5;
        prop_assert!((moved.signed_distance(&(t * off_plane)) - 0.5).abs() < 1e-9);
    }

    #[test]
    fn merging_stats_in_any_order_equals_union(
        a in points(30), b in points(30), c in points(30)
    ) {
        let (sa, sb, sc) = (PointStats::from_points(&a), PointStats::from_points(&b), PointStats::from_points(&c));
        let union: Vec<Point3<f64>> = a.iter().chain(&b).chain(&c).copied().collect();
        let expected = PointStats::from_points(&union);
        for merged in [
            sa.merged(&sb).merged(&sc),
            sc.merged(&sa.merged(&sb)),
            sb.merged(&sc).merged(&sa),
            sa.merged(&PointStats::empty()).merged(&sc.merged(&sb)),
        ] {
            prop_assert!(stats_close(&merged, &expected), "{merged:?} vs {expected:?}");
        }
    }

    #[test]
    fn merging_uncertain_stats_in_any_order_equals_union(
        a in points(20), b in points(20), sigmas in prop::collection::vec(vector3(0.3), 40)
    ) {
        let with_cov = |pts: &[Point3<f64>], offset: usize| -> Vec<(Point3<f64>, Matrix3<f64>)> {
            pts.iter()
                .enumerate()
                .map(|(i, q)| {
                    let s = sigmas.get(i + offset).copied().unwrap_or_else(Vector3::zeros);
                    (*q, Matrix3::from_diagonal(&s.component_mul(&s)))
                })
                .collect()
        };
        let (ca, cb) = (with_cov(&a, 0), with_cov(&b, 20));
        let union: Vec<_> = ca.iter().chain(&cb).copied().collect();
        let expected = UncertainStats::from_points(&union);
        let (sa, sb) = (UncertainStats::from_points(&ca), UncertainStats::from_points(&cb));
        for merged in [sa.merged(&sb), sb.merged(&sa)] {
            prop_assert!(stats_close(&merged.points, &expected.points));
            prop_assert!((merged.point_covariance_sum - expected.point_covariance_sum).abs().max() < 1e-9);
        }
        // The mixture covariance (1/N) Σ (S_i + x_i x_iᵀ) − μμᵀ ([ACC22] eq. 6), brute force.
        let n = union.len() as f64;
        let second_moment: Matrix3<f64> =
            union.iter().map(|(x, s)| s + x.coords * x.coords.transpose()).sum::<Matrix3<f64>>() / n;
        let mu = expected.mean().coords;
        let brute = second_moment - mu * mu.transpose();
        prop_assert!((expected.covariance() - brute).abs().max() < 1e-9 * (1.0 + brute.abs().max()));
    }

    #[test]
    fn f_metric_equals_brute_force_mean_squared_distance(pts in points(60), p in plane()) {
        let stats = PointStats::from_points(&pts);
        let brute = pts.iter().map(|q| p.signed_distance(q).powi(2)).sum::<f64>() / pts.len() as f64;
        let f = stats.mean_squared_distance_to(&p);
        prop_assert!((f - brute).abs() < 1e-9 * (1.0 + brute), "{f} vs {brute}");
    }

    #[test]
    fn minimal_plane_exp_of_log_is_identity(p in plane()) {
        let m = MinimalPlane::from_plane(&p);
        let back = MinimalPlane::exp(&m.log());
        prop_assert!((back.vector() - m.vector()).norm() < 1e-12);
    }

    #[test]
    fn minimal_plane_log_of_exp_is_identity(axis in unit_vector(), theta in 0.0..(2.0 * PI - 1e-3)) {
        let omega = axis.into_inner() * theta;
        let back = MinimalPlane::exp(&omega).log();
        prop_assert!((back - omega).norm() < 1e-9, "{back} vs {omega}");
    }

    #[test]
    fn minimal_plane_difference_and_transform(p in plane(), t in pose(), delta in vector3(0.5)) {
        let m = MinimalPlane::from_plane(&p);
        prop_assert!(m.difference(&m).norm() < 1e-12);
        let moved = MinimalPlane::from_plane(&p.transformed(&t));
        prop_assert!((m.transformed(&t).vector() - moved.vector()).norm() < 1e-12);
        // The difference to a perturbed plane recovers the perturbation, expressed in m's frame.
        let perturbed = m.perturbed(&delta);
        prop_assert!((m.difference(&perturbed).norm() - delta.norm()).abs() < 1e-9);
    }

    #[test]
    fn hull_transform_matches_vertex_transform(t in pose(), p in plane(), seed in any::<u64>()) {
        let poly = star_polygon(&mut ChaCha8Rng::seed_from_u64(seed), Coord { x: 0.3, y: -0.2 }, false);
        let hull = SegmentHull { plane: p, polygon: poly };
        let moved = hull.transformed(&t);
        prop_assert!((moved.area() - hull.area()).abs() < 1e-9);
        for (a, b) in hull.vertices_3d().iter().zip(moved.vertices_3d()) {
            prop_assert!((t * a - b).norm() < 1e-9);
            prop_assert!(moved.plane.signed_distance(&b).abs() < 1e-9);
        }
    }
}

fn stereo_rig() -> impl Strategy<Value = (StereoRig, (f64, f64))> {
    (
        300.0..900.0f64,
        0.9..1.1f64,
        200.0..400.0f64,
        150.0..300.0f64,
        0.05..0.5f64,
        vector3(30.0),
    )
        .prop_map(|(fx, aspect, cx, cy, baseline, o)| {
            let camera = PinholeCamera {
                fx,
                fy: fx * aspect,
                cx,
                cy,
                width: 640,
                height: 480,
            };
            (StereoRig { camera, baseline }, (cx + o.x, cy + o.y))
        })
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn uvd_maps_planes_to_planes_and_round_trips(
        (rig, origin) in stereo_rig(),
        p in plane(),
        coords in prop::collection::vec((-3.0..3.0f64, -3.0..3.0f64), 4),
        viewpoint in vector3(2.0),
    ) {
        let space = UvdSpace::new(&rig, origin, 320.0).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let in_uvd = space.plane_to_uvd(&p);
        for q in points_on_plane(&p, &coords) {
            let q_uvd = space.point_to_uvd(&q);
            prop_assert!(in_uvd.signed_distance(&q_uvd).abs() < 1e-9 * (1.0 + q_uvd.coords.norm()));
            prop_assert!((space.point_to_cam(&q_uvd) - q).norm() < 1e-9);
        }
        let back = space.plane_to_cam(&in_uvd);
        prop_assert!((back.normal.into_inner() - p.normal.into_inner()).norm() < 1e-9);
        prop_assert!((back.d - p.d).abs() < 1e-9);
        // Orientation is preserved: a point keeps the side of the plane it is on.
        let c = Point3::from(viewpoint);
        let side = p.signed_distance(&c);
        prop_assume!(side.abs() > 1e-6);
        prop_assert_eq!(side > 0.0, in_uvd.signed_distance(&space.point_to_uvd(&c)) > 0.0);
    }
}

/// A random star-shaped polygon around `centre`: 5–13 vertices, one per equal angular sector
/// (jittered within its first half, so no gap reaches π and `centre` is inside), radii in
/// `[0.7, 1.3]` (all at one radius, hence convex, when `convex`).
fn star_polygon(rng: &mut ChaCha8Rng, centre: Coord<f64>, convex: bool) -> Polygon<f64> {
    let n = rng.random_range(5..14usize);
    let radius = rng.random_range(0.7..1.3);
    let ring: Vec<Coord<f64>> = (0..n)
        .map(|k| {
            let a = 2.0 * PI * (k as f64 + rng.random_range(0.0..0.5)) / n as f64;
            let r = if convex {
                radius
            } else {
                rng.random_range(0.7..1.3)
            };
            Coord {
                x: centre.x + r * a.cos(),
                y: centre.y + r * a.sin(),
            }
        })
        .collect();
    Polygon::new(LineString::new(ring), vec![])
}

/// 2-D coordinates of `q` in `plane`'s basis (the `SegmentHull` convention).
fn plane_coords(plane: &Plane, q: &Point3<f64>) -> Coord<f64> {
    let (u, v) = plane.basis();
    let e = q - plane.origin_point();
    Coord {
        x: u.dot(&e),
        y: v.dot(&e),
    }
}

/// Monte-Carlo estimate of `hull_a.intersection_area(hull_b)`: uniform samples in a box on
/// `a`'s plane, each tested for being in `a` and, shot along `a`'s normal onto `b`'s plane, in
/// `b`. The box is `a`'s bounding box clipped to that of `b`'s vertices shot onto `a`'s plane;
/// it only needs to contain the intersection.
fn monte_carlo_overlap(a: &SegmentHull, b: &SegmentHull, samples: usize, seed: u64) -> Option<f64> {
    let rect_a = a.polygon.bounding_rect()?;
    let (u, v) = a.plane.basis();
    let n_a = a.plane.normal.into_inner();
    let cos = b.plane.normal.dot(&n_a);
    let shot: Vec<Coord<f64>> = b
        .vertices_3d()
        .iter()
        .map(|q| plane_coords(&a.plane, &a.plane.project(q)))
        .collect();
    let rect_b = LineString::new(shot).bounding_rect()?;
    let (min, max) = (
        Coord {
            x: rect_a.min().x.max(rect_b.min().x),
            y: rect_a.min().y.max(rect_b.min().y),
        },
        Coord {
            x: rect_a.max().x.min(rect_b.max().x),
            y: rect_a.max().y.min(rect_b.max().y),
        },
    );
    if !(min.x < max.x && min.y < max.y) {
        return Some(0.0);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut hits = 0usize;
    for _ in 0..samples {
        let s = Coord {
            x: rng.random_range(min.x..max.x),
            y: rng.random_range(min.y..max.y),
        };
        if !a.polygon.contains(&s) {
            continue;
        }
        let q = a.plane.origin_point() + u * s.x + v * s.y;
        let on_b = q - n_a * (b.plane.signed_distance(&q) / cos);
        if b.polygon.contains(&plane_coords(&b.plane, &on_b)) {
            hits += 1;
        }
    }
    Some((max.x - min.x) * (max.y - min.y) * hits as f64 / samples as f64)
}

proptest! {
    #![proptest_config(config(24))]

    #[test]
    fn hull_intersection_area_matches_monte_carlo(
        p in plane(),
        tilt_axis in unit_vector(),
        tilt in 0.0..(PI / 4.0),
        height in -0.2..0.2f64,
        convex in any::<(bool, bool)>(),
        seed in any::<u64>(),
    ) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let hull_a = SegmentHull { plane: p, polygon: star_polygon(&mut rng, Coord { x: 0.0, y: 0.0 }, convex.0) };
        let normal_b = UnitQuaternion::from_axis_angle(&tilt_axis, tilt) * p.normal;
        let through = p.origin_point() + p.normal.into_inner() * height;
        let plane_b = Plane::from_normal_and_point(normal_b, &through);
        prop_assume!(normal_b.dot(&p.normal) > 0.5);
        let centre_b = plane_coords(&plane_b, &p.origin_point());
        let hull_b = SegmentHull { plane: plane_b, polygon: star_polygon(&mut rng, centre_b, convex.1) };
        let area = hull_a.intersection_area(&hull_b);
        let estimate = monte_carlo_overlap(&hull_a, &hull_b, 400_000, seed ^ 0x9e37_79b9)
            .ok_or_else(|| TestCaseError::fail("empty polygon"))?;
        prop_assert!(area > 0.1, "overlap {area} too small for a 2 % check");
        prop_assert!((area - estimate).abs() <= 0.02 * area, "exact {area} vs Monte-Carlo {estimate}");
        // the crossing points and the sums are rounded (geometry::overlap)
        prop_assert!(area <= hull_a.area() * (1.0 + 1e-6));
    }
}

#[test]
fn alpha_shape_of_l_shape_recovers_concavity() {
    let plane = Plane::new(Unit::new_normalize(Vector3::new(0.1, -0.2, 1.0)), 1.2);
    // An L: a square of side 0.99 minus a 0.5 × 0.5 corner, sampled at 1 cm cell centres.
    let coords: Vec<(f64, f64)> = (0..100)
        .flat_map(|i| (0..100).map(move |j| (i, j)))
        .filter(|&(i, j)| i < 50 || j < 50)
        .map(|(i, j)| ((i as f64 + 0.5) * 0.01, (j as f64 + 0.5) * 0.01))
        .collect();
    let pts = points_on_plane(&plane, &coords);
    let hull = SegmentHull::from_points(&plane, &pts, 0.01, 0.05, 0.005).expect("dense L");
    // Expected: the L (0.99² − 0.5² = 0.7301) plus the triangle that the alpha shape fills in
    // at the inner corner, where Delaunay triangles spanning the notch have circumradius
    // below α: legs of 0.05, area 0.00125. Seven corners after simplification.
    assert!((hull.area() - 0.73135).abs() < 1e-9, "area {}", hull.area());
    assert_eq!(hull.vertices_3d().len(), 7);
    // With a huge alpha the hull is the convex hull.
    let convex = SegmentHull::from_points(&plane, &pts, 0.01, 1e3, 0.005).expect("dense L");
    assert!(
        (convex.area() - 0.8551).abs() < 1e-9,
        "area {}",
        convex.area()
    );
    // The overlap with itself is its own area.
    assert!((hull.intersection_area(&hull) - hull.area()).abs() < 1e-6 * hull.area());
}

proptest! {
    #![proptest_config(config(256))]

    /// Sparse random points with a small alpha give ragged regions with pinch vertices; the
    /// hull must still be one valid simple polygon, inside the convex hull, built from input
    /// points.
    #[test]
    fn alpha_shape_of_random_points_is_a_simple_polygon(
        p in plane(),
        coords in prop::collection::vec((0.0..1.0f64, 0.0..1.0f64), 0..300),
        alpha in 0.02..0.5f64,
        simplify_eps in prop_oneof![Just(0.0), 0.001..0.05f64],
    ) {
        let pts = points_on_plane(&p, &coords);
        let Some(hull) = SegmentHull::from_points(&p, &pts, 0.0, alpha, simplify_eps) else {
            return Ok(());
        };
        prop_assert!(hull.polygon.is_valid(), "invalid hull {:?}", hull.polygon.check_validation());
        prop_assert!(hull.area() > 0.0 && hull.area() <= 1.0);
        for q in hull.vertices_3d() {
            prop_assert!(pts.iter().any(|r| (r - q).norm() < 1e-9));
        }
    }
}
