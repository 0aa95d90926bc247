//! The localizer on noise-free synthetic segment maps (issue 6): random planar rectangles with
//! random colours, a local map cut from the global one and moved into a random query camera
//! frame. The pose must be recovered; symmetric layouts, too few distinct planes and a
//! foreign map must come back unknown; the result must not depend on the thread count.

#[path = "support/synthetic_maps.rs"]
mod synthetic_maps;

use nalgebra::{Point3, UnitQuaternion, Vector3};
use planeloc::config::{CandidateKind, Config};
use planeloc::eval::Answer;
use planeloc::geometry::{Pose, PoseDifference};
use planeloc::localize::{Localization, Localizer, UnknownReason};
use planeloc::map::LocalizationMap;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use synthetic_maps::{BINS, local_map, map_of, random_pose, random_scene, rectangle};

/// A random world of `count` rectangles around a random camera pose.
fn world(seed: u64, count: usize) -> (LocalizationMap, Pose) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let t_world_cam = random_pose(&mut rng, 3.0);
    let eye = Point3::from(t_world_cam.translation.vector);
    (map_of(random_scene(&mut rng, count, &eye)), t_world_cam)
}

fn assert_recognized(result: &Localization, t_world_cam: &Pose) {
    let Localization::Recognized {
        pose, diagnostics, ..
    } = result
    else {
        panic!("expected a pose, got {result:?}");
    };
    let error = PoseDifference::between(pose, t_world_cam).norm_squared();
    assert!(error < 1e-8, "pose error ‖log‖² = {error}");
    assert!(diagnostics.distinct >= 6, "{diagnostics:?}");
}

#[test]
fn planeloc_recovers_random_poses() {
    let config = Config::planeloc();
    for seed in 0..4 {
        let (global, t_world_cam) = world(seed, 16);
        let ids: Vec<usize> = (0..10).collect();
        let local = local_map(&global, &ids, &t_world_cam);
        let result = Localizer::new(&config, &global).localize(&local);
        assert_recognized(&result, &t_world_cam);
        let fitness = result.diagnostics().fitness.expect("fitness computed");
        assert!(fitness < 1e-6, "seed {seed}: fitness {fitness}");
    }
}

#[test]
fn planeloc2_preset_recovers_random_poses() {
    let mut config = Config::planeloc2();
    // The preset's τ_p = 1.27e7 is tuned for real image areas in pixels; the synthetic
    // segments carry small made-up areas.
    config.localize.checks.min_score = 1.0;
    for seed in 10..13 {
        let (global, t_world_cam) = world(seed, 16);
        let ids: Vec<usize> = (0..10).collect();
        let local = local_map(&global, &ids, &t_world_cam);
        let result = Localizer::new(&config, &global).localize(&local);
        let Localization::Recognized { pose, .. } = &result else {
            panic!("seed {seed}: expected a pose, got {result:?}");
        };
        let error = PoseDifference::between(pose, &t_world_cam).norm_squared();
        assert!(error < 1e-6, "seed {seed}: pose error {error}");
        assert!(
            result
                .diagnostics()
                .matched_ratio
                .is_some_and(|r| r >= 0.44)
        );
    }
}

/// The turn by 180° about the vertical through the camera at `t_world_cam`.
fn half_turn_about(t_world_cam: &Pose) -> Pose {
    let eye = t_world_cam.translation.vector;
    let rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
    Pose::from_parts((eye - rotation * eye).into(), rotation)
}

#[test]
fn symmetric_layout_is_unknown() {
    let config = Config::planeloc();
    for seed in 20..23 {
        let (half, t_world_cam) = world(seed, 10);
        // The same layout turned by 180° about the vertical through the camera: every local
        // map fits both halves equally well.
        let turn = half_turn_about(&t_world_cam);
        let mut segments: Vec<_> = half.segments.iter().map(|s| s.segment.clone()).collect();
        segments.extend(half.segments.iter().map(|s| s.segment.transformed(&turn)));
        let global = map_of(segments);
        let local = local_map(&global, &(0..10).collect::<Vec<_>>(), &t_world_cam);
        let result = Localizer::new(&config, &global).localize(&local);
        assert!(
            matches!(
                result,
                Localization::Unknown {
                    reason: UnknownReason::Ambiguous { .. } | UnknownReason::SecondTooClose { .. },
                    ..
                }
            ),
            "seed {seed}: {result:?}"
        );
    }
}

#[test]
fn histogram_gate_tells_apart_a_layout_repeated_in_other_colours() {
    let mut config = Config::planeloc();
    let candidates = &mut config.localize.candidates;
    candidates.kind = CandidateKind::Learned;
    candidates.max_relative_descriptor_distance = 2.0;
    for seed in 40..43 {
        let (half, t_world_cam) = world(seed, 10);
        // Every rectangle has a learned descriptor of its own, and its turned copy (as in
        // `symmetric_layout_is_unknown`) the same descriptor in another hue and saturation.
        let turn = half_turn_about(&t_world_cam);
        let mut segments = Vec::new();
        for (k, s) in half.segments.iter().enumerate() {
            let mut original = s.segment.clone();
            let mut descriptor = vec![0.0; half.len()];
            descriptor[k] = 1.0;
            original.descriptor = Some(descriptor);
            let mut copy = original.transformed(&turn);
            for part in copy.histogram.values.chunks_mut(BINS as usize) {
                part.rotate_left(BINS as usize / 2);
            }
            segments.push(original);
            segments.push(copy);
        }
        let global = map_of(segments);
        let ids: Vec<usize> = (0..10).map(|k| 2 * k).collect();
        let local = local_map(&global, &ids, &t_world_cam);
        config.localize.candidates.histogram_gate = false;
        let blind = Localizer::new(&config, &global).localize(&local);
        assert_eq!(blind.answer(), Answer::Unknown, "seed {seed}: {blind:?}");
        config.localize.candidates.histogram_gate = true;
        let gated = Localizer::new(&config, &global).localize(&local);
        assert_recognized(&gated, &t_world_cam);
        assert!(
            gated.diagnostics().candidate_pairs < blind.diagnostics().candidate_pairs,
            "seed {seed}"
        );
    }
}

#[test]
fn too_few_distinct_planes_is_unknown() {
    let config = Config::planeloc();
    let t_world_cam = Pose::from_parts(
        Vector3::new(0.3, -0.2, 0.1).into(),
        UnitQuaternion::from_euler_angles(0.2, -0.4, 1.1),
    );
    let eye = Point3::from(t_world_cam.translation.vector);
    // Three planes (floor and two walls: the pose is fixed, but by the fewest planes that
    // can), three differently coloured pieces on each.
    let planes = [
        (Point3::new(0.0, 0.0, -1.0), Vector3::x(), Vector3::y()),
        (Point3::new(2.0, 0.0, 0.0), Vector3::y(), Vector3::z()),
        (Point3::new(0.0, 2.0, 0.0), Vector3::x(), Vector3::z()),
    ];
    let mut segments = Vec::new();
    for (p, (origin, u, v)) in planes.iter().enumerate() {
        for piece in 0..3 {
            let center = origin + u * (piece as f64 * 1.2 - 1.2);
            segments.push(rectangle(
                center,
                *u,
                *v,
                1.0,
                0.8,
                0.05,
                &eye,
                (p * 3 + piece, p),
            ));
        }
    }
    let global = map_of(segments);
    let local = local_map(&global, &(0..9).collect::<Vec<_>>(), &t_world_cam);
    let result = Localizer::new(&config, &global).localize(&local);
    assert!(
        matches!(
            result,
            Localization::Unknown {
                reason: UnknownReason::TooFewDistinct { distinct: 3, .. },
                ..
            }
        ),
        "{result:?}"
    );
}

#[test]
fn local_map_of_another_world_is_unknown() {
    let config = Config::planeloc();
    for seed in 30..34 {
        let (global, _) = world(seed, 16);
        let (other, t_world_cam) = world(seed + 100, 16);
        let local = local_map(&other, &(0..10).collect::<Vec<_>>(), &t_world_cam);
        let result = Localizer::new(&config, &global).localize(&local);
        assert_eq!(result.answer(), Answer::Unknown, "seed {seed}: {result:?}");
    }
}

#[test]
fn result_does_not_depend_on_thread_count() {
    let config = Config::planeloc();
    let (global, t_world_cam) = world(3, 24);
    let local = local_map(&global, &(0..14).collect::<Vec<_>>(), &t_world_cam);
    let localizer = Localizer::new(&config, &global);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool")
            .install(|| localizer.localize(&local))
    };
    let one = run(1);
    let two = run(2);
    assert!(one.diagnostics().hypotheses > 1, "{one:?}");
    assert_eq!(one, two);
    assert_recognized(&one, &t_world_cam);
}

#[test]
fn gravity_keeps_the_pose_and_a_contradicting_one_refuses_it() {
    use planeloc::gravity::Gravity;
    let config = Config::planeloc();
    let (mut global, t_world_cam) = world(2, 16);
    let ids: Vec<usize> = (0..10).collect();
    let mut local = local_map(&global, &ids, &t_world_cam);
    let without = Localizer::new(&config, &global).localize(&local);
    let sigma = 1f64.to_radians();
    global.gravity = Gravity::new(-Vector3::z(), sigma);
    let down_cam = t_world_cam.rotation.inverse() * -Vector3::z();
    local.gravity = Gravity::new(down_cam, sigma);
    let with = Localizer::new(&config, &global).localize(&local);
    assert_recognized(&with, &t_world_cam);
    let (d_without, d_with) = (without.diagnostics(), with.diagnostics());
    assert!(d_with.candidate_pairs <= d_without.candidate_pairs);
    assert!(
        d_with.gravity_error_deg.is_some_and(|e| e < 1e-6),
        "{d_with:?}"
    );
    // the local down tilted by 30°: no pose the planes support agrees with it
    let tilt = UnitQuaternion::from_scaled_axis(Vector3::new(30f64.to_radians(), 0.0, 0.0));
    local.gravity = Gravity::new(tilt * down_cam, sigma);
    let contradicted = Localizer::new(&config, &global).localize(&local);
    assert_eq!(contradicted.answer(), Answer::Unknown, "{contradicted:?}");
}
