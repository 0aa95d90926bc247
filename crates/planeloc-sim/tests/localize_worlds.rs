//! World-level localization (issue 6): PlaneLoc on the simulated worlds. The global map is
//! built with ground-truth poses from the `map` trajectory; each local map is built from a
//! short window of the `query` trajectory with relative motion only (poses relative to the
//! window's last camera, as the reference exporter's `T_vo = T_gt`), so it lies in the query
//! camera frame; the localizer must return that camera's pose in the world or "unknown".
//!
//! Correct means `‖log(T_est⁻¹ T_gt)‖² ≤ 0.16` ([RAS19]); the 0.5 m / 10° and 5 cm / 5° rates
//! and mean errors are printed too. Workshop and office must reach 80 % correct; no world,
//! and no local map against another world's map, may give an incorrect pose.
//!
//! The test is `#[ignore]`d because building the maps (rendering and segmenting about a
//! thousand 640×480 frames) takes minutes on a 2-core machine:
//! `cargo test -p planeloc-sim --test localize_worlds -- --ignored --nocapture`.

use planeloc::camera::PinholeCamera;
use planeloc::config::Config;
use planeloc::eval::{Criterion, EvaluatedQuery, Outcome, Summary};
use planeloc::extract::rgbd::extract_rgbd;
use planeloc::geometry::Pose;
use planeloc::localize::{Localization, Localizer};
use planeloc::map::merged::MergedMap;
use planeloc::map::visibility::VisibilityParams;
use planeloc::map::{LocalizationMap, RebuildParams};
use std::time::Instant;

use planeloc_sim::{SensorConfig, Simulator, StampedPose, WorldKind};

/// Every `MAP_STRIDE`-th frame of the mapping trajectory goes into the global map.
const MAP_STRIDE: usize = 10;
/// Frames of one local map and the stride inside the window.
const LOCAL_FRAMES: usize = 13;
const LOCAL_STRIDE: usize = 4;
/// Queries are spaced this many frames apart.
const QUERY_SPACING: usize = 60;
const SEED: u64 = 7;

struct World {
    sim: Simulator,
    config: Config,
    global: LocalizationMap,
}

fn rebuild(config: &Config) -> RebuildParams {
    RebuildParams::from_extract(&config.extract, config.extract.points_voxel)
}

fn visibility(config: &Config) -> VisibilityParams {
    VisibilityParams {
        depth_min: config.extract.depth_min,
        depth_max: config.extract.depth_max,
        ..VisibilityParams::default()
    }
}

/// A merged map over `frames` whose poses are given by `pose_of`.
fn build_map(
    sim: &Simulator,
    config: &Config,
    frames: &[(usize, StampedPose)],
    pose_of: impl Fn(&StampedPose) -> Pose,
    min_eol: i32,
) -> LocalizationMap {
    let camera: PinholeCamera = sim.config().camera;
    let mut map = MergedMap::new(
        config.merged_map.clone(),
        rebuild(config),
        visibility(config),
    );
    for (index, pose) in frames {
        let frame = sim.rgbd(*index, pose);
        let Ok(extraction) = extract_rgbd(&frame.frame, &config.extract) else {
            continue;
        };
        map.update(&extraction.segments, &pose_of(pose), &camera);
    }
    map.to_localization_map(min_eol)
}

fn world(kind: WorldKind) -> Option<World> {
    let sim = Simulator::preset(kind, SensorConfig::default(), SEED).ok()?;
    let config = Config::planeloc();
    let period = sim.world().trajectory("map")?.period;
    let count = (period * sim.config().rate_hz) as usize;
    let poses = sim.trajectory("map", count).ok()?;
    let frames: Vec<(usize, StampedPose)> =
        poses.into_iter().enumerate().step_by(MAP_STRIDE).collect();
    let global = build_map(&sim, &config, &frames, |p| p.t_world_cam, i32::MIN);
    Some(World {
        sim,
        config,
        global,
    })
}

/// Local maps of the `query` trajectory, each with the ground-truth pose of its last camera.
fn local_maps(world: &World) -> Vec<(usize, LocalizationMap, Pose)> {
    let Some(spec) = world.sim.world().trajectory("query") else {
        return Vec::new();
    };
    let count = (spec.period * world.sim.config().rate_hz) as usize;
    let Ok(poses) = world.sim.trajectory("query", count) else {
        return Vec::new();
    };
    let span = (LOCAL_FRAMES - 1) * LOCAL_STRIDE;
    (span..poses.len())
        .step_by(QUERY_SPACING)
        .filter_map(|last| {
            let t_world_last = poses.get(last)?.t_world_cam;
            let t_last_world = t_world_last.inverse();
            let frames: Vec<(usize, StampedPose)> = (last - span..=last)
                .step_by(LOCAL_STRIDE)
                .filter_map(|i| Some((i + 100_000, *poses.get(i)?)))
                .collect();
            let local = build_map(
                &world.sim,
                &world.config,
                &frames,
                |p| t_last_world * p.t_world_cam,
                world.config.merged_map.local_min_eol,
            );
            Some((last, local, t_world_last))
        })
        .collect()
}

fn evaluate(
    global: &World,
    queries: &[(usize, LocalizationMap, Pose)],
    criterion: &Criterion,
) -> Vec<EvaluatedQuery> {
    let localizer = Localizer::new(&global.config, &global.global);
    queries
        .iter()
        .map(|(frame, local, t_world_cam)| {
            let result = localizer.localize(local);
            if let Localization::Unknown {
                reason,
                diagnostics,
            } = &result
            {
                println!(
                    "  frame {frame}: unknown, {reason:?} (pairs {}, triplets {}, hypotheses {}, \
                     score {:.2}, second {:?})",
                    diagnostics.candidate_pairs,
                    diagnostics.triplets,
                    diagnostics.hypotheses,
                    diagnostics.score,
                    diagnostics.second_score
                );
            }
            let query = EvaluatedQuery::classify(*frame, result.pose(), t_world_cam, criterion);
            if let (Localization::Recognized { diagnostics, .. }, Some(error)) = (&result, &query.error) {
                println!(
                    "  frame {frame}: {:?}, error {:.3} m {:.1}° (score {:.2}, second {:?}, distinct {}, \
                     fitness {:?})",
                    query.outcome,
                    error.translation_m,
                    error.rotation_deg,
                    diagnostics.score,
                    diagnostics.second_score,
                    diagnostics.distinct,
                    diagnostics.fitness
                );
            }
            query
        })
        .collect()
}

fn report(name: &str, evaluated: &[EvaluatedQuery], queries: &[(usize, LocalizationMap, Pose)]) {
    let summary = Summary::of(evaluated);
    let strict: Vec<EvaluatedQuery> = evaluated
        .iter()
        .map(|q| reclassify(q, &Criterion::planeloc2()))
        .collect();
    let five: Vec<EvaluatedQuery> = evaluated
        .iter()
        .map(|q| reclassify(q, &Criterion::five_cm_five_deg()))
        .collect();
    let mean_segments =
        queries.iter().map(|q| q.1.len()).sum::<usize>() as f64 / queries.len().max(1) as f64;
    println!(
        "{name}: {} queries ({mean_segments:.1} local segments), correct {} incorrect {} unknown {} \
         ({:.0} %), 0.5 m/10° {:.0} %, 5 cm/5° {:.0} %, mean error {:?} m {:?}°",
        summary.queries,
        summary.correct,
        summary.incorrect,
        summary.unknown,
        100.0 * summary.correct_rate(),
        100.0 * Summary::of(&strict).correct_rate(),
        100.0 * Summary::of(&five).correct_rate(),
        summary.mean_translation_m,
        summary.mean_rotation_deg,
    );
}

/// Mean wall time of one localization on this machine, one thread and all threads.
fn print_timings(world: &World, queries: &[(usize, LocalizationMap, Pose)]) {
    let localizer = Localizer::new(&world.config, &world.global);
    let mean_ms = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .ok()?;
        let start = Instant::now();
        for (_, local, _) in queries {
            pool.install(|| localizer.localize(local));
        }
        Some(start.elapsed().as_secs_f64() * 1e3 / queries.len().max(1) as f64)
    };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!(
        "  mean localization time: {:?} ms on 1 thread, {:?} ms on {cores} threads",
        mean_ms(1),
        mean_ms(cores)
    );
}

/// The same query under another criterion.
fn reclassify(q: &EvaluatedQuery, criterion: &Criterion) -> EvaluatedQuery {
    let outcome = match &q.error {
        None => Outcome::Unknown,
        Some(e) if criterion.accepts(e) => Outcome::Correct,
        Some(_) => Outcome::Incorrect,
    };
    EvaluatedQuery { outcome, ..*q }
}

#[test]
#[ignore = "renders and segments ~1 000 RGB-D frames: about 8–10 min on 2 cores; run with --ignored"]
fn planeloc_localizes_in_simulated_worlds_without_wrong_poses() {
    let criterion = Criterion::planeloc();
    let mut worlds = Vec::new();
    let mut failures: Vec<String> = Vec::new();
    for kind in [
        WorldKind::Workshop,
        WorldKind::Office,
        WorldKind::Corridor,
        WorldKind::Symmetric,
    ] {
        let Some(w) = world(kind) else {
            panic!("world {} could not be simulated", kind.name());
        };
        println!("{}: global map of {} segments", kind.name(), w.global.len());
        let queries = local_maps(&w);
        let evaluated = evaluate(&w, &queries, &criterion);
        print_timings(&w, &queries);
        report(kind.name(), &evaluated, &queries);
        let summary = Summary::of(&evaluated);
        if summary.incorrect > 0 {
            failures.push(format!("{}: {} incorrect", kind.name(), summary.incorrect));
        }
        if matches!(kind, WorldKind::Workshop | WorldKind::Office) && summary.correct_rate() < 0.8 {
            failures.push(format!(
                "{}: only {:.0} % correct",
                kind.name(),
                100.0 * summary.correct_rate()
            ));
        }
        worlds.push((kind, w, queries));
    }
    // Local maps of one world against another world's map: all unknown.
    for (a, _, queries) in &worlds {
        for (b, other, _) in &worlds {
            if a == b {
                continue;
            }
            let evaluated = evaluate(other, queries, &criterion);
            let answered = evaluated
                .iter()
                .filter(|q| q.outcome != Outcome::Unknown)
                .count();
            if answered > 0 {
                failures.push(format!(
                    "{} local maps in the {} map: {answered} answered",
                    a.name(),
                    b.name()
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
