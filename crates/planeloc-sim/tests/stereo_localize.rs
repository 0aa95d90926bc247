//! PlaneLoc2 end to end with stereo input (issue 8), with thresholds calibrated on a training
//! scene ([ACC22] §VI-B, [`planeloc::calibrate`]) instead of the preset's hand-tuned ones.
//!
//! Three simulated workshops: the *training* scene (seed [`TRAIN_SEED`]: furniture moved and
//! resized, other colours and textures) and two *test* scenes ([`TEST_SEEDS`]). In each,
//! a global view map ([ACC22], `Config::planeloc2()`) is built from stereo segments
//! ([`extract_stereo`], [RAL22] §III-C, [ACC22] eq. 5–6) of the `map` trajectory with
//! ground-truth poses; each local view map is built from a window of stereo pairs of the
//! `query` trajectory with poses relative to the window's last left camera, so it lies in the
//! query camera frame, and the localizer must return that camera's pose or "unknown".
//! The thresholds (descriptor radius, solver singular values and residual, fail-safe checks)
//! are calibrated on the training scene's queries in its own map and then used, unchanged, on
//! the test scenes. Nothing of the preset was chosen on a test scene (its `cell_size` was
//! chosen on training workshops, see `ExtractConfig`).
//!
//! Printed: the calibrated values, the training outcome, and on each test scene the correct
//! rates under [RAS19]'s `‖log(T_est⁻¹ T_gt)‖² ≤ 0.16` and [ACC22]'s 0.5 m / 10° with mean
//! errors, for the calibrated configuration and (for comparison) the preset. Asserted on the
//! test scenes with the calibrated configuration: no incorrect pose under either criterion,
//! and at least [`MIN_TEST_CORRECT`] correct in all.
//!
//! Sizes chosen to run in the suite: 320×240 (intrinsics scaled by ½ from the 640×480
//! default, `max_disparity` halved with them), every 10th map frame (120), local windows of 11
//! pairs over the local map's 2 s view horizon (older views would be dropped anyway).
//!
//! Measured (Dec 2026, 2-core VM, release build): training (70 queries) has 22 density
//! maxima, 15 correct and 7 incorrect; calibrated in 1 round: τ_d 0.52 → 0.22, τ_svd,r 284 →
//! 1855, τ_svd,t 100 → 289, τ_e 2.0 → 2.19, `min_score` 1.27e7 → off (stereo local maps peak
//! at 1e4–3e5), `max_second_ratio` 0.5, `min_distinct` 4, `min_matched_ratio` 0.44 and
//! `min_score_difference` 0.2 kept; 4 correct, 0 incorrect on the training queries. Test
//! (28 queries each): the preset answers none; calibrated, seed 7 gives 5 correct (6.9 cm /
//! 1.9° mean) and seed 13 none, 0 incorrect under both criteria. Three more held-out seeds,
//! not in the suite, gave 0 (seed 17), 5 (19) and 3 (23) correct, 0 incorrect. Recall is
//! bounded by the stereo local maps (about 20 segments per map; most test queries have no
//! triplet whose pose passes the solver's tests) and by refusing what the data cannot check:
//! before the calibration kept `min_distinct` at 4
//! ([`planeloc::calibrate::MIN_CALIBRATED_DISTINCT`]), it wrote 3, seed 7 gave 8 correct, and
//! seeds 13 and 23 each let a wrong pose through (3 distinct pairs, 0.55 m / 2°; 0.56 m / 11°).

use planeloc::calibrate::{
    CalibrationOptions, SAFETY_FACTOR, ThresholdChoice, TrainingQuery, calibrate,
};
use planeloc::camera::PinholeCamera;
use planeloc::config::Config;
use planeloc::eval::{Criterion, EvaluatedQuery, Summary};
use planeloc::extract::stereo_segments::extract_stereo;
use planeloc::geometry::Pose;
use planeloc::localize::{Localization, Localizer};
use planeloc::map::{LocalizationMap, MapBuilder, MapMethod};
use planeloc::segment::Segment;
use planeloc_sim::{SensorConfig, Simulator, StampedPose, WorldKind};
use rayon::prelude::*;

/// Seeds of the evaluated workshops (7: the scene of the original issue).
const TEST_SEEDS: [u64; 2] = [7, 13];
/// Seed of the training workshop.
const TRAIN_SEED: u64 = 11;
/// Rate of the simulated stereo camera in Hz.
const RATE_HZ: f64 = 30.0;
/// Every `MAP_STRIDE`-th frame of the mapping trajectory goes into the global map.
const MAP_STRIDE: usize = 10;
/// Pairs of one local map and the stride between them (10 × 6 frames = the 2 s horizon).
const LOCAL_FRAMES: usize = 11;
const LOCAL_STRIDE: usize = 6;
/// Queries are spaced this many frames apart in the test scene ...
const TEST_QUERY_SPACING: usize = 30;
/// ... and in the training scene (more training queries, more evidence). Both are multiples
/// of [`LOCAL_STRIDE`], so windows share their frames and each is extracted once.
const TRAIN_QUERY_SPACING: usize = 12;
/// Smallest number of correct test queries over both test scenes (calibrated
/// configuration): 5 of 56 measured, the floor leaves one answer of room for small
/// extraction changes and fails a localizer that never answers.
const MIN_TEST_CORRECT: usize = 4;

/// The simulated camera: the default intrinsics scaled by ½.
fn small_camera() -> PinholeCamera {
    let full = PinholeCamera::kinect_like();
    PinholeCamera {
        fx: full.fx / 2.0,
        fy: full.fy / 2.0,
        cx: (full.cx + 0.5) / 2.0 - 0.5,
        cy: (full.cy + 0.5) / 2.0 - 0.5,
        width: full.width / 2,
        height: full.height / 2,
    }
}

/// PlaneLoc2 with the stereo disparity range halved for the halved image.
fn base_config() -> Config {
    let mut config = Config::planeloc2();
    config.stereo.max_disparity /= 2;
    config
}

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

/// A PlaneLoc2 view map of `frames` (time stamp, pose, segments).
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

/// Poses of a whole trajectory at [`RATE_HZ`].
fn poses(sim: &Simulator, name: &str) -> Vec<StampedPose> {
    let period = sim.world().trajectory(name).map_or(0.0, |t| t.period);
    sim.trajectory(name, (period * RATE_HZ) as usize)
        .expect("the workshop has the trajectory")
}

/// One query: its local view map in the query camera frame and the true camera pose.
struct Query {
    t_world_cam: Pose,
    local: LocalizationMap,
}

/// A workshop: its seed, global view map and query local maps.
struct Scene {
    seed: u64,
    global: LocalizationMap,
    queries: Vec<Query>,
}

impl Scene {
    /// Simulates, extracts and maps the workshop of `seed` with queries `spacing` frames
    /// apart.
    fn build(seed: u64, spacing: usize, config: &Config) -> Self {
        let sensor = SensorConfig {
            rate_hz: RATE_HZ,
            camera: small_camera(),
            ..SensorConfig::default()
        };
        let sim = Simulator::preset(WorldKind::Workshop, sensor, seed).expect("workshop preset");
        let camera = sim.config().camera;
        let map_poses: Vec<StampedPose> =
            poses(&sim, "map").into_iter().step_by(MAP_STRIDE).collect();
        let map_segments = extract_frames(&sim, config, &map_poses);
        let map_frames: Vec<(f64, Pose, &[Segment])> = map_poses
            .iter()
            .zip(&map_segments)
            .map(|(p, s)| (p.timestamp, p.t_world_cam, s.as_slice()))
            .collect();
        let global = view_map(&camera, config, &map_frames, false);
        let query_poses = poses(&sim, "query");
        let span = (LOCAL_FRAMES - 1) * LOCAL_STRIDE;
        let windows: Vec<Vec<usize>> = (span..query_poses.len())
            .step_by(spacing)
            .map(|last| (last - span..=last).step_by(LOCAL_STRIDE).collect())
            .collect();
        let mut needed: Vec<usize> = windows.iter().flatten().copied().collect();
        needed.sort_unstable();
        needed.dedup();
        let needed_poses: Vec<StampedPose> = needed
            .iter()
            .filter_map(|&i| query_poses.get(i).copied())
            .collect();
        let extracted = extract_frames(&sim, config, &needed_poses);
        let frame = |i: &usize| {
            let k = needed.binary_search(i).ok()?;
            Some((needed_poses.get(k)?, extracted.get(k)?.as_slice()))
        };
        let queries: Vec<Query> = windows
            .iter()
            .filter_map(|window| {
                let frames: Vec<(&StampedPose, &[Segment])> =
                    window.iter().map(frame).collect::<Option<_>>()?;
                let t_world_cam = frames.last()?.0.t_world_cam;
                let t_query_world = t_world_cam.inverse();
                let frames: Vec<(f64, Pose, &[Segment])> = frames
                    .iter()
                    .map(|(p, s)| (p.timestamp, t_query_world * p.t_world_cam, *s))
                    .collect();
                Some(Query {
                    t_world_cam,
                    local: view_map(&camera, config, &frames, true),
                })
            })
            .collect();
        println!(
            "workshop seed {seed}: stereo view map of {} segments from {} frames, {} queries \
             from {} query frames",
            global.len(),
            map_poses.len(),
            queries.len(),
            needed.len()
        );
        Self {
            seed,
            global,
            queries,
        }
    }

    /// The queries as training input.
    fn training(&self) -> Vec<TrainingQuery<'_>> {
        self.queries
            .iter()
            .map(|q| TrainingQuery {
                local: &q.local,
                t_map_cam: Some(q.t_world_cam),
            })
            .collect()
    }

    /// Localizes every query with `config` and prints the summary under both criteria (with
    /// `verbose`, each query's diagnostics and the error of its pose or rejected maximum);
    /// returns them ([RAS19], 0.5 m / 10°).
    fn evaluate(&self, label: &str, config: &Config, verbose: bool) -> (Summary, Summary) {
        let localizer = Localizer::new(config, &self.global).with_camera(small_camera());
        let results: Vec<_> = self
            .queries
            .iter()
            .map(|q| (localizer.localize(&q.local), q.t_world_cam))
            .collect();
        for (k, (r, gt)) in results.iter().enumerate().filter(|_| verbose) {
            let d = r.diagnostics();
            let error = r
                .pose()
                .or(d.best_pose.as_ref())
                .map(|p| planeloc::eval::PoseError::between(p, gt));
            let outcome = match r {
                Localization::Recognized { .. } => "pose".to_owned(),
                Localization::Partial { .. } => "partial pose".to_owned(),
                Localization::Unknown { reason, .. } => format!("unknown ({reason})"),
            };
            println!(
                "  {label} query {k}: {outcome}, score {:.3e} ratio {:.3} distinct {} matched \
                 {:?} translation constraint {:?} error {:?}",
                d.score,
                d.second_score.unwrap_or(0.0) / d.score,
                d.distinct,
                d.matched_ratio,
                d.translation_constraint,
                error.map(|e| (e.translation_m, e.rotation_deg))
            );
        }
        let summary = |criterion: Criterion| {
            let evaluated: Vec<EvaluatedQuery> = results
                .iter()
                .enumerate()
                .map(|(k, (r, gt))| EvaluatedQuery::classify_answer(k, r.answer(), gt, &criterion))
                .collect();
            Summary::of(&evaluated)
        };
        let (ras19, acc22) = (
            summary(Criterion::planeloc()),
            summary(Criterion::planeloc2()),
        );
        println!(
            "workshop seed {} stereo PlaneLoc2 ({label}): {} queries, correct {} \
             incorrect {} unknown {} ({:.0} %), 0.5 m/10° {:.0} % (incorrect {}), mean error \
             {:?} m {:?}°",
            self.seed,
            ras19.queries,
            ras19.correct,
            ras19.incorrect,
            ras19.unknown,
            100.0 * ras19.correct_rate(),
            100.0 * acc22.correct_rate(),
            acc22.incorrect,
            ras19.mean_translation_m,
            ras19.mean_rotation_deg,
        );
        (ras19, acc22)
    }
}

fn print_choices(choices: &[ThresholdChoice]) {
    for c in choices {
        println!(
            "  {:<55} {:>12.4e} -> {:>12.4e}  {}",
            c.key, c.base, c.value, c.rule
        );
    }
}

#[test]
fn planeloc2_localizes_stereo_local_maps_with_calibrated_thresholds() {
    let base = base_config();
    let train = Scene::build(TRAIN_SEED, TRAIN_QUERY_SPACING, &base);
    let options = CalibrationOptions {
        criterion: Criterion::planeloc2(),
        camera: Some(small_camera()),
        solver: true,
        safety_factor: SAFETY_FACTOR,
    };
    let calibration = calibrate(&base, &train.global, &train.training(), &options, &|| {})
        .expect("the training workshop calibrates");
    print_choices(&calibration.solver_choices);
    print_choices(&calibration.checks.choices);
    let trained = calibration.training_summary();
    println!(
        "training (seed {TRAIN_SEED}): {} maxima correct, {} incorrect, {} rounds; calibrated: \
         correct {} incorrect {} unknown {}",
        calibration.checks.correct,
        calibration.checks.incorrect,
        calibration.rounds,
        trained.correct,
        trained.incorrect,
        trained.unknown
    );
    assert_eq!(trained.incorrect, 0, "training: {trained:?}");

    let mut correct = 0;
    for seed in TEST_SEEDS {
        let test = Scene::build(seed, TEST_QUERY_SPACING, &base);
        test.evaluate("preset", &base, false);
        let (ras19, acc22) = test.evaluate("calibrated", &calibration.config, true);
        assert!(ras19.queries > 0, "seed {seed}: no query window");
        assert_eq!(
            ras19.incorrect, 0,
            "seed {seed}: incorrect poses: {ras19:?}"
        );
        assert_eq!(
            acc22.incorrect, 0,
            "seed {seed}: incorrect at 0.5 m/10°: {acc22:?}"
        );
        correct += ras19.correct;
    }
    assert!(
        correct >= MIN_TEST_CORRECT,
        "{correct} correct over the test seeds, below the floor {MIN_TEST_CORRECT}"
    );
}
