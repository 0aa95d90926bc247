//! `map build --poses odometry --optimize` on the synthetic workshop ([JAM16] pose–plane
//! graph over extracted keyframes, then the [RAS19] merged map): keyframes of the `map` loop
//! with drifting odometry (eq. 44) are segmented, their poses refined with
//! [`planeloc::slam::refine_poses`], and the merged map rebuilt with the refined poses.
//!
//! Reported (run with `--nocapture`): the trajectory ATE of the odometry and of the refined
//! poses, and the plane errors of the maps built with each against the ground-truth surfaces
//! (every map segment larger than 0.1 m² against the surface with the nearest plane among
//! those within 10°). Checked: the refinement lowers the ATE and the map's plane errors.
//!
//! Lives in planeloc-sim for the reason given in `tests/extraction.rs` (no dev-dependency
//! cycle).

use planeloc::extract::extract_rgbd;
use planeloc::map::{LocalizationMap, MapBuilder, MapMethod};
use planeloc::segment::Segment;
use planeloc::slam::{
    Algorithm, Keyframe, RefineConfig, SolverOptions, TrajectoryErrors, refine_poses,
};
use planeloc::trajectory::{Drift, StampedPose, drifting_odometry};
use planeloc::{Config, PinholeCamera, Pose};
use planeloc_sim::{PlanarSurface, SensorConfig, Simulator, WorldKind};
use rand::SeedableRng;

/// Keyframes over the 36 s `map` loop (one per second).
const KEYFRAMES: usize = 36;
/// Segments smaller than this (m²) are not evaluated.
const MIN_AREA: f64 = 0.1;

/// Mean normal error (°) and mean centroid-to-plane distance (m) of the map's large segments
/// against their nearest ground-truth planes.
fn plane_errors(map: &LocalizationMap, surfaces: &[PlanarSurface]) -> (f64, f64, usize) {
    let errors: Vec<(f64, f64)> = map
        .segments
        .iter()
        .filter(|s| s.segment.area_m2() > MIN_AREA)
        .filter_map(|s| {
            let seg = &s.segment;
            surfaces
                .iter()
                .map(|g| {
                    let cos = seg.plane.normal.dot(&g.plane.normal).clamp(-1.0, 1.0);
                    let distance = g.plane.signed_distance(&seg.stats.mean).abs();
                    (cos.acos().to_degrees(), distance)
                })
                .filter(|(angle, _)| *angle < 10.0)
                .min_by(|a, b| a.1.total_cmp(&b.1))
        })
        .collect();
    let n = errors.len().max(1) as f64;
    (
        errors.iter().map(|e| e.0).sum::<f64>() / n,
        errors.iter().map(|e| e.1).sum::<f64>() / n,
        errors.len(),
    )
}

fn build(
    frames: &[(f64, Vec<Segment>)],
    poses: &[Pose],
    config: &Config,
    camera: &PinholeCamera,
) -> LocalizationMap {
    let mut builder = MapBuilder::global(MapMethod::PlaneLoc, config);
    for ((timestamp, segments), pose) in frames.iter().zip(poses) {
        builder.update(segments, pose, *timestamp, camera);
    }
    builder.to_localization_map(i32::MIN)
}

#[test]
fn refined_poses_improve_trajectory_and_map() {
    let sim = Simulator::preset(WorldKind::Workshop, SensorConfig::default(), 7).unwrap();
    let poses = sim.trajectory("map", KEYFRAMES * 30).unwrap();
    let config = Config::planeloc();
    let camera = sim.config().camera;
    let mut truth = Vec::new();
    let mut frames = Vec::new();
    for k in 0..KEYFRAMES {
        let index = k * poses.len() / KEYFRAMES;
        let sim_frame = sim.rgbd(index, &poses[index]);
        let segments = extract_rgbd(&sim_frame.frame, &config.extract)
            .unwrap()
            .segments;
        truth.push(StampedPose {
            timestamp: sim_frame.frame.timestamp,
            t_world_cam: sim_frame.t_world_cam,
        });
        frames.push((sim_frame.frame.timestamp, segments));
    }
    let drift = Drift {
        sigma_translation: 0.01,
        sigma_rotation: 0.005,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let odometry: Vec<Pose> = drifting_odometry(&truth, &drift, &mut rng)
        .iter()
        .map(|s| s.t_world_cam)
        .collect();
    let truth: Vec<Pose> = truth.iter().map(|s| s.t_world_cam).collect();
    let keyframes: Vec<Keyframe<'_>> = odometry
        .iter()
        .zip(&frames)
        .map(|(t_world_cam, (_, segments))| Keyframe {
            t_world_cam: *t_world_cam,
            segments,
        })
        .collect();
    let refine = RefineConfig {
        odometry_sigma_translation: drift.sigma_translation,
        odometry_sigma_rotation: drift.sigma_rotation,
        solver: SolverOptions {
            algorithm: Algorithm::LevenbergMarquardt,
            ..SolverOptions::default()
        },
        ..RefineConfig::default()
    };
    let refined = refine_poses(&keyframes, &refine).unwrap();
    let before = TrajectoryErrors::between(&odometry, &truth);
    let after = TrajectoryErrors::between(&refined.poses, &truth);
    let surfaces = sim.world().surfaces();
    let map_before = plane_errors(&build(&frames, &odometry, &config, &camera), &surfaces);
    let map_after = plane_errors(&build(&frames, &refined.poses, &config, &camera), &surfaces);
    println!(
        "{KEYFRAMES} keyframes, {} landmarks, {} plane observations, {} iterations, {:.1} ms; \
         ATE rmse {:.1} mm -> {:.1} mm (max {:.1} -> {:.1}); map plane errors \
         (normal °, distance mm, segments) {:.2}/{:.1}/{} -> {:.2}/{:.1}/{}",
        refined.landmarks,
        refined.observations,
        refined.report.iterations,
        refined.report.elapsed.as_secs_f64() * 1e3,
        1e3 * before.ate.rmse,
        1e3 * after.ate.rmse,
        1e3 * before.ate.max,
        1e3 * after.ate.max,
        map_before.0,
        1e3 * map_before.1,
        map_before.2,
        map_after.0,
        1e3 * map_after.1,
        map_after.2,
    );
    assert!(refined.landmarks >= 5, "{} landmarks", refined.landmarks);
    assert!(
        after.ate.rmse < 0.9 * before.ate.rmse,
        "ATE {} -> {}",
        before.ate.rmse,
        after.ate.rmse
    );
    assert!(
        map_after.1 < map_before.1,
        "{map_before:?} -> {map_after:?}"
    );
}
