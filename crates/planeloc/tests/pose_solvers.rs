//! Pose solvers on noise-free synthetic segments (SPEC.md §6 b): both the infinite-planes
//! solver ([RAS19] eq. 8–15) and the virtual-points solver ([ACC22] eq. 9–15) recover a
//! random `t_global_local` exactly from 3–6 random rectangular segments, and reject
//! degenerate sets with the right reason.
//!
//! Segments are grids of points on random rectangles in the local frame; the global side is
//! the same points mapped by the true pose, with statistics recomputed from the points.

use nalgebra::{Point3, SymmetricEigen, Unit, UnitQuaternion, Vector3};
use planeloc::config::SolverConfig;
use planeloc::localize::pose::SolveFailure;
use planeloc::localize::pose::planes::{PlanePair, solve_planes};
use planeloc::localize::pose::virtual_points::{
    GaussianPair, fit_virtual_points, solve_virtual_points,
};
use planeloc::{Plane, PointStats, Pose};
use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, RngAlgorithm, TestRng, TestRunner};

/// A rectangle in the local frame: centre, unit normal, spin of its edges about the normal,
/// and edge lengths.
#[derive(Debug, Clone, Copy)]
struct Rectangle {
    center: Point3<f64>,
    normal: Unit<Vector3<f64>>,
    spin: f64,
    width: f64,
    height: f64,
}

impl Rectangle {
    /// A 9 × 7 grid of points covering the rectangle.
    fn points(&self) -> Vec<Point3<f64>> {
        let (u0, v0) = Plane::new(self.normal, 0.0).basis();
        let (s, c) = self.spin.sin_cos();
        let u = (u0 * c + v0 * s) * self.width;
        let v = (v0 * c - u0 * s) * self.height;
        (0..9)
            .flat_map(|i| (0..7).map(move |j| (i as f64 / 8.0 - 0.5, j as f64 / 6.0 - 0.5)))
            .map(|(a, b)| self.center + u * a + v * b)
            .collect()
    }
}

/// The matched pair of a rectangle for both solvers, given the true pose.
fn pairs_of(rect: &Rectangle, t_global_local: &Pose) -> (PlanePair, GaussianPair) {
    let local_points = rect.points();
    let global_points: Vec<Point3<f64>> = local_points.iter().map(|q| t_global_local * q).collect();
    let local = PointStats::from_points(&local_points);
    let global = PointStats::from_points(&global_points);
    let plane = |stats: &PointStats, viewpoint: Point3<f64>| {
        stats
            .fit()
            .expect("a rectangle has a plane")
            .plane
            .facing(&viewpoint)
    };
    let planes = PlanePair {
        local: plane(&local, Point3::origin()),
        global: plane(&global, t_global_local * Point3::origin()),
    };
    (planes, GaussianPair { local, global })
}

fn all_pairs(rects: &[Rectangle], t_global_local: &Pose) -> (Vec<PlanePair>, Vec<GaussianPair>) {
    rects.iter().map(|r| pairs_of(r, t_global_local)).unzip()
}

/// Translation (m) and rotation (rad) errors of `estimate` against `truth`.
fn errors(estimate: &Pose, truth: &Pose) -> (f64, f64) {
    let delta = truth.inverse() * estimate;
    (delta.translation.vector.norm(), delta.rotation.angle())
}

fn pose_strategy() -> impl Strategy<Value = Pose> {
    (
        prop::array::uniform3(-5.0..5.0f64),
        prop::array::uniform3(-1.0..1.0f64),
        0.0..3.1f64,
    )
        .prop_filter_map("rotation axis too short", |(t, axis, angle)| {
            let axis = Vector3::from(axis);
            (axis.norm() > 0.1).then(|| {
                Pose::from_parts(
                    Vector3::from(t).into(),
                    UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), angle),
                )
            })
        })
}

fn rectangle_strategy(extent: std::ops::Range<f64>) -> impl Strategy<Value = Rectangle> {
    (
        prop::array::uniform3(-3.0..3.0f64),
        prop::array::uniform3(-1.0..1.0f64),
        0.0..std::f64::consts::PI,
        extent.clone(),
        extent,
    )
        .prop_filter_map("normal too short", |(c, n, spin, width, height)| {
            let n = Vector3::from(n);
            (n.norm() > 0.2).then(|| Rectangle {
                center: Point3::from(c),
                normal: Unit::new_normalize(n),
                spin,
                width,
                height,
            })
        })
        .prop_filter("plane through the viewpoint", |r| {
            r.normal.dot(&r.center.coords).abs() > 0.3
        })
}

/// Smallest singular value of the stacked normals.
fn normal_spread(rects: &[Rectangle]) -> f64 {
    let ata = rects
        .iter()
        .map(|r| r.normal.into_inner() * r.normal.transpose())
        .sum::<nalgebra::Matrix3<f64>>();
    SymmetricEigen::new(ata).eigenvalues.min().max(0.0).sqrt()
}

fn runner(cases: u32) -> TestRunner {
    TestRunner::new_with_rng(
        ProptestConfig {
            cases,
            ..ProptestConfig::default()
        },
        TestRng::deterministic_rng(RngAlgorithm::ChaCha),
    )
}

#[test]
fn both_solvers_recover_a_random_pose_exactly() {
    let config = SolverConfig::default();
    let strategy = (
        pose_strategy(),
        prop::collection::vec(rectangle_strategy(0.4..2.5), 3..=6),
    )
        .prop_filter("normals must span 3-D", |(_, rects)| {
            normal_spread(rects) > 0.35
        });
    runner(96)
        .run(&strategy, |(truth, rects)| {
            let (planes, gaussians) = all_pairs(&rects, &truth);
            let by_planes = solve_planes(&planes, &config)
                .map_err(|e| TestCaseError::fail(format!("infinite planes: {e}")))?;
            let (dt, dr) = errors(&by_planes, &truth);
            prop_assert!(dt < 1e-6 && dr < 1e-6, "infinite planes: {dt} m, {dr} rad");
            let fit = solve_virtual_points(&gaussians, &config)
                .map_err(|e| TestCaseError::fail(format!("virtual points: {e}")))?;
            let (dt, dr) = errors(&fit.t_global_local, &truth);
            prop_assert!(dt < 1e-6 && dr < 1e-6, "virtual points: {dt} m, {dr} rad");
            // At the exact pose each one-sigma virtual point is one unit off along its own
            // axis and on target in the two others: RMS over residuals = 1/√3.
            let expected_rms = 1.0 / 3f64.sqrt();
            prop_assert!(
                (fit.rms_residual - expected_rms).abs() < 1e-6,
                "rms {}",
                fit.rms_residual
            );
            prop_assert!(fit.iterations <= config.gauss_newton_iterations);
            Ok(())
        })
        .expect("all cases pass");
}

/// Three parallel segments (normal `z`) at different heights, of the given extent.
fn parallel_rectangles(extent: f64) -> Vec<Rectangle> {
    [(0.0, 0.0, 1.0), (2.0, 1.0, 2.5), (-1.0, 3.0, -1.5)]
        .iter()
        .enumerate()
        .map(|(i, &(x, y, z))| Rectangle {
            center: Point3::new(x, y, z),
            normal: Vector3::z_axis(),
            spin: 0.4 * i as f64,
            width: extent,
            height: extent * 0.8,
        })
        .collect()
}

/// Three vertical walls: all normals perpendicular to `z`.
fn walls_sharing_a_direction(height: f64) -> Vec<Rectangle> {
    [(1.0f64, 0.0f64), (0.0, 1.0), (-0.6, 0.8)]
        .iter()
        .enumerate()
        .map(|(i, &(nx, ny))| {
            let normal = Unit::new_normalize(Vector3::new(nx, ny, 0.0));
            Rectangle {
                center: Point3::from(normal.into_inner() * (2.0 + i as f64)),
                normal,
                // Edges along z and horizontal.
                spin: edge_spin_to_vertical(&normal),
                width: height,
                height: 2.0,
            }
        })
        .collect()
}

/// The spin that turns the rectangle's first edge to `z`.
fn edge_spin_to_vertical(normal: &Unit<Vector3<f64>>) -> f64 {
    let (u0, v0) = Plane::new(*normal, 0.0).basis();
    Vector3::z().dot(&v0).atan2(Vector3::z().dot(&u0))
}

#[test]
fn parallel_planes_are_rejected() {
    let config = SolverConfig::default();
    runner(32)
        .run(&pose_strategy(), |truth| {
            let (planes, gaussians) = all_pairs(&parallel_rectangles(4.0), &truth);
            // Rotation about z is free and the translation along x, y too: the triplet
            // shortcut reports the latter when rounding leaves the normals' cross products
            // non-zero, the rotation test otherwise.
            let err = solve_planes(&planes, &config).expect_err("rotation about z is free");
            prop_assert!(
                matches!(
                    err,
                    SolveFailure::AmbiguousRotation { .. }
                        | SolveFailure::RankDeficientTranslation { .. }
                ),
                "got {err}"
            );
            // Bounded segments do constrain the in-plane motion, but four metres wide they
            // do so weakly: the translation singular value falls below τ_svd,t.
            let err = solve_virtual_points(&gaussians, &config).expect_err("weak in-plane");
            prop_assert!(
                matches!(err, SolveFailure::UnderConstrained { translation_singular_value, .. }
                    if translation_singular_value < config.min_translation_singular_value),
                "got {err}"
            );
            Ok(())
        })
        .expect("all cases pass");
}

#[test]
fn small_parallel_segments_still_fix_the_pose_by_virtual_points() {
    // The point of [ACC22]: bounded segments carry in-plane constraints that infinite
    // planes lack. Small, differently shaped parallel segments fix all six DoF.
    let truth = Pose::new(Vector3::new(0.4, -0.3, 1.2), Vector3::new(0.2, 0.5, -0.1));
    let mut rects = parallel_rectangles(0.5);
    rects[1].width = 0.3;
    let (_, gaussians) = all_pairs(&rects, &truth);
    let fit = fit_virtual_points(&gaussians, &SolverConfig::default()).expect("fits");
    let (dt, dr) = errors(&fit.t_global_local, &truth);
    assert!(dt < 1e-6 && dr < 1e-6, "{dt} m, {dr} rad");
}

#[test]
fn two_planes_are_too_few() {
    let config = SolverConfig::default();
    let truth = Pose::new(Vector3::new(1.0, 2.0, 3.0), Vector3::new(0.1, 0.2, 0.3));
    let rects = &walls_sharing_a_direction(2.0)[..2];
    let (planes, gaussians) = all_pairs(rects, &truth);
    let expected = SolveFailure::TooFewPairs { got: 2, need: 3 };
    assert_eq!(solve_planes(&planes, &config), Err(expected));
    assert_eq!(solve_virtual_points(&gaussians, &config), Err(expected));
}

#[test]
fn walls_sharing_a_direction_leave_translation_along_it_weak() {
    let config = SolverConfig::default();
    let truth = Pose::new(Vector3::new(-0.5, 1.5, 0.2), Vector3::new(0.3, -0.1, 0.8));
    let (planes, gaussians) = all_pairs(&walls_sharing_a_direction(5.0), &truth);
    // Three normals in one plane: the triplet shortcut of the infinite-planes solver proves
    // the translation rank deficient (σ_3 bound 0) before the rotation eigen-problem; with a
    // fourth pair (no shortcut) the rotation test rejects the set first, since one-sided
    // normals perpendicular to z can all be flipped by a half turn about z.
    let err = solve_planes(&planes, &config).expect_err("normals span two dimensions");
    assert!(
        matches!(err, SolveFailure::RankDeficientTranslation { smallest_singular_value, .. }
            if smallest_singular_value < 1e-9),
        "got {err}"
    );
    let four: Vec<_> = planes.iter().chain(planes.first()).copied().collect();
    let err = solve_planes(&four, &config).expect_err("normals span two dimensions");
    assert!(
        matches!(err, SolveFailure::AmbiguousRotation { .. }),
        "got {err}"
    );
    let err = solve_virtual_points(&gaussians, &config).expect_err("z only weakly fixed");
    assert!(
        matches!(err, SolveFailure::UnderConstrained { translation_singular_value, .. }
            if translation_singular_value < config.min_translation_singular_value),
        "got {err}"
    );
    // The fit itself is still exact: the walls' extents pin z, only weakly.
    let fit = fit_virtual_points(&gaussians, &config).expect("fits");
    let (dt, dr) = errors(&fit.t_global_local, &truth);
    assert!(dt < 1e-6 && dr < 1e-6, "{dt} m, {dr} rad");
}

#[test]
fn mismatched_segments_are_rejected_by_the_residual() {
    let config = SolverConfig::default();
    let truth = Pose::new(Vector3::new(0.3, 0.2, -0.4), Vector3::new(-0.2, 0.4, 0.1));
    let rects = [
        Rectangle {
            center: Point3::new(1.5, 0.2, 0.1),
            normal: Vector3::x_axis(),
            spin: 0.0,
            width: 1.0,
            height: 0.6,
        },
        Rectangle {
            center: Point3::new(0.1, 1.8, 0.3),
            normal: Vector3::y_axis(),
            spin: 0.3,
            width: 0.8,
            height: 1.2,
        },
        Rectangle {
            center: Point3::new(-0.2, 0.4, 2.2),
            normal: Vector3::z_axis(),
            spin: 0.7,
            width: 1.5,
            height: 0.5,
        },
    ];
    let (_, mut gaussians) = all_pairs(&rects, &truth);
    // Tilt the third global segment by 0.3 rad about its centroid: no rigid motion fits
    // all three.
    let mu = gaussians[2].global.mean.coords;
    let tilt = Pose::translation(mu.x, mu.y, mu.z)
        * Pose::rotation(Vector3::new(0.3, 0.0, 0.0))
        * Pose::translation(-mu.x, -mu.y, -mu.z);
    gaussians[2].global = gaussians[2].global.transformed(&tilt);
    let err = solve_virtual_points(&gaussians, &config).expect_err("inconsistent");
    assert!(
        matches!(err, SolveFailure::ResidualTooLarge { rms, .. } if rms > config.max_rms_residual),
        "got {err}"
    );
}
