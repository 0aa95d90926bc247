//! PlaneLoc2 end to end with stereo input (issue 8): on the simulated workshop, a global view
//! map ([ACC22], `Config::planeloc2()`) is built from stereo segments
//! ([`extract_stereo`], [RAL22] §III-C, [ACC22] eq. 5–6) of the `map` trajectory with
//! ground-truth poses; each local view map is built from a window of stereo pairs of the
//! `query` trajectory with poses relative to the window's last left camera (as
//! `tests/localize_worlds.rs` does for RGB-D), so it lies in the query camera frame, and the
//! localizer must return that camera's pose in the world or "unknown".
//!
//! Printed: correct (`‖log(T_est⁻¹ T_gt)‖² ≤ 0.16`, [RAS19]) and 0.5 m / 10° ([ACC22]) rates
//! and mean errors, for the preset and (printed only) for a lower `min_score`
//! ([`EXPLORED_MIN_SCORE`]). Asserted: no incorrect pose under either criterion with the
//! preset.
//!
//! The test is `#[ignore]`d: the stereo matching of ~300 640×480 pairs (120 map frames, 7
//! windows of 25) took 581 s on a loaded 2-core VM. Run:
//! `cargo test -p planeloc-sim --test stereo_localize -- --ignored --nocapture`.
//! Measured there (Dec 2026): preset 0 correct / 0 incorrect / 7 unknown (every rejection is
//! `min_score`, yet all 7 density maxima lie within 0.15 m / 2.4° of the truth);
//! `min_score` 1e6: 3 correct / 0 incorrect / 4 unknown (43 %, 0.5 m/10° also 43 %).

use planeloc::camera::PinholeCamera;
use planeloc::config::Config;
use planeloc::eval::{Criterion, EvaluatedQuery, Outcome, Summary};
use planeloc::extract::stereo_segments::extract_stereo;
use planeloc::geometry::Pose;
use planeloc::localize::{Localization, Localizer};
use planeloc::map::visibility::VisibilityParams;
use planeloc::map::{LocalizationMap, MapBuilder, MapMethod};
use planeloc::segment::Segment;
use planeloc_sim::{SensorConfig, Simulator, StampedPose, WorldKind};
use rayon::prelude::*;

const SEED: u64 = 7;
/// Rate of the simulated stereo camera in Hz.
const RATE_HZ: f64 = 30.0;
/// Every `MAP_STRIDE`-th frame of the mapping trajectory goes into the global map.
const MAP_STRIDE: usize = 10;
/// Frames of one local map and the stride inside its window.
const LOCAL_FRAMES: usize = 25;
const LOCAL_STRIDE: usize = 4;
/// Queries are spaced this many frames apart.
const QUERY_SPACING: usize = 120;
/// A lower `localize.checks.min_score` than the preset's 1.27e7, tried and printed only: the
/// density of these stereo local maps peaks at 1e6–1e7 even where the maximum is right.
const EXPLORED_MIN_SCORE: f64 = 1e6;

/// Stereo segments of every listed frame, in parallel, in frame order (a pair that cannot be
/// matched gives no segments).
fn extract_frames(sim: &Simulator, config: &Config, frames: &[StampedPose]) -> Vec<Vec<Segment>> {
    frames
        .par_iter()
        .map(|pose| {
            let pair = sim.stereo(pose);
            extract_stereo(&pair.frame, &config.extract, &config.stereo).map_or_else(
                |_| Vec::new(),
                |e| e.segments.into_iter().map(|s| s.segment).collect(),
            )
        })
        .collect()
}

/// A PlaneLoc2 view map of `frames` with the poses `pose_of` gives.
fn view_map(
    camera: &PinholeCamera,
    config: &Config,
    frames: &[(f64, Pose, &[Segment])],
    local: bool,
) -> LocalizationMap {
    let mut builder = if local {
        MapBuilder::local(MapMethod::PlaneLoc2, config)
    } else {
        MapBuilder::global(MapMethod::PlaneLoc2, config)
    };
    for (timestamp, pose, segments) in frames {
        builder.update(segments, pose, *timestamp, camera);
    }
    builder.to_localization_map(if local {
        i32::MIN
    } else {
        config.view_map.global_min_eol
    })
}

/// Poses of a whole trajectory of the workshop at [`RATE_HZ`].
fn poses(sim: &Simulator, name: &str) -> Vec<StampedPose> {
    let period = sim.world().trajectory(name).map_or(0.0, |t| t.period);
    sim.trajectory(name, (period * RATE_HZ) as usize)
        .expect("the workshop has the trajectory")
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

/// One query: its local view map in the query camera frame and the true camera pose.
struct Query {
    timestamp: f64,
    t_world_cam: Pose,
    local: LocalizationMap,
}

/// Localizes every query with `config`, prints each outcome (for an unknown, how far the
/// rejected density maximum was from the truth) and the summary; returns the summaries under
/// the [RAS19] and the 0.5 m / 10° criteria.
fn evaluate(
    label: &str,
    camera: &PinholeCamera,
    config: &Config,
    global: &LocalizationMap,
    queries: &[Query],
) -> (Summary, Summary) {
    let localizer = Localizer::new(config, global).with_camera(
        *camera,
        VisibilityParams {
            depth_min: config.extract.depth_min,
            depth_max: config.extract.depth_max,
            ..VisibilityParams::default()
        },
    );
    let criterion = Criterion::planeloc();
    let mut evaluated = Vec::new();
    for (k, q) in queries.iter().enumerate() {
        let result = localizer.localize(&q.local);
        let query = EvaluatedQuery::classify(k, result.pose(), &q.t_world_cam, &criterion);
        match (&result, &query.error) {
            (
                Localization::Unknown {
                    reason,
                    diagnostics,
                },
                _,
            ) => {
                let best = diagnostics.best_pose.and_then(|pose| {
                    EvaluatedQuery::classify(k, Some(&pose), &q.t_world_cam, &criterion).error
                });
                println!(
                    "  query at {:.1} s: unknown, {reason} (best maximum off by {:?} m, °)",
                    q.timestamp,
                    best.map(|e| (e.translation_m, e.rotation_deg))
                );
            }
            (Localization::Recognized { .. }, Some(error)) => println!(
                "  query at {:.1} s: {:?}, error {:.3} m {:.1}°",
                q.timestamp, query.outcome, error.translation_m, error.rotation_deg
            ),
            (Localization::Recognized { .. }, None) => {}
        }
        evaluated.push(query);
    }
    let summary = Summary::of(&evaluated);
    let strict: Vec<EvaluatedQuery> = evaluated
        .iter()
        .map(|q| reclassify(q, &Criterion::planeloc2()))
        .collect();
    let strict_summary = Summary::of(&strict);
    println!(
        "workshop stereo PlaneLoc2 ({label}): {} queries ({:.1} local segments), correct {} \
         incorrect {} unknown {} ({:.0} %), 0.5 m/10° {:.0} % (incorrect {}), mean error {:?} m \
         {:?}°",
        summary.queries,
        queries.iter().map(|q| q.local.len()).sum::<usize>() as f64 / queries.len().max(1) as f64,
        summary.correct,
        summary.incorrect,
        summary.unknown,
        100.0 * summary.correct_rate(),
        100.0 * strict_summary.correct_rate(),
        strict_summary.incorrect,
        summary.mean_translation_m,
        summary.mean_rotation_deg,
    );
    (summary, strict_summary)
}

#[test]
#[ignore = "stereo matching of ~300 640x480 pairs: ~10 min on 2 loaded cores; run with --ignored"]
fn planeloc2_localizes_stereo_local_maps_without_wrong_poses() {
    let sensor = SensorConfig {
        rate_hz: RATE_HZ,
        ..SensorConfig::default()
    };
    let sim = Simulator::preset(WorldKind::Workshop, sensor, SEED).expect("workshop preset");
    let camera = sim.config().camera;
    let config = Config::planeloc2();

    let map_poses: Vec<StampedPose> = poses(&sim, "map").into_iter().step_by(MAP_STRIDE).collect();
    let map_segments = extract_frames(&sim, &config, &map_poses);
    let map_frames: Vec<(f64, Pose, &[Segment])> = map_poses
        .iter()
        .zip(&map_segments)
        .map(|(p, s)| (p.timestamp, p.t_world_cam, s.as_slice()))
        .collect();
    let global = view_map(&camera, &config, &map_frames, false);
    println!(
        "workshop stereo view map: {} segments from {} frames",
        global.len(),
        map_poses.len()
    );

    let query_poses = poses(&sim, "query");
    let span = (LOCAL_FRAMES - 1) * LOCAL_STRIDE;
    let windows: Vec<Vec<StampedPose>> = (span..query_poses.len())
        .step_by(QUERY_SPACING)
        .filter_map(|last| {
            query_poses
                .get(last - span..=last)
                .map(|w| w.iter().step_by(LOCAL_STRIDE).copied().collect())
        })
        .collect();
    let mut queries: Vec<Query> = Vec::new();
    for window in &windows {
        let Some(last) = window.last() else {
            continue;
        };
        let t_query_world = last.t_world_cam.inverse();
        let segments = extract_frames(&sim, &config, window);
        let frames: Vec<(f64, Pose, &[Segment])> = window
            .iter()
            .zip(&segments)
            .map(|(p, s)| (p.timestamp, t_query_world * p.t_world_cam, s.as_slice()))
            .collect();
        queries.push(Query {
            timestamp: last.timestamp,
            t_world_cam: last.t_world_cam,
            local: view_map(&camera, &config, &frames, true),
        });
    }
    let (summary, strict_summary) = evaluate("preset", &camera, &config, &global, &queries);
    let mut lowered = config.clone();
    lowered.localize.checks.min_score = EXPLORED_MIN_SCORE;
    evaluate("min_score 1e6", &camera, &lowered, &global, &queries);
    assert!(summary.queries > 0, "no query window");
    assert_eq!(summary.incorrect, 0, "incorrect poses: {summary:?}");
    assert_eq!(
        strict_summary.incorrect, 0,
        "incorrect at 0.5 m/10°: {strict_summary:?}"
    );
}
