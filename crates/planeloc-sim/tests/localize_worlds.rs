//! World-level localization (issue 6): PlaneLoc on the simulated worlds.
//!
//! The global map of each world is built with ground-truth poses from every
//! [`Plan::map_stride`]-th frame of its `map` trajectory. Each local map is built from a window
//! of the `query` trajectory ([`LOCAL_FRAMES`] frames, every [`LOCAL_STRIDE`]-th: 1.6 s of
//! motion, the span of [RAS19] §5's 50 consecutive Kinect frames) with relative motion only
//! (poses relative to the window's last camera, as the reference exporter's `T_vo = T_gt`), so
//! it lies in the query camera's frame; the localizer must return that camera's pose in the
//! world or "unknown". Frames are rendered and segmented in parallel, a chunk or one window at
//! a time; nothing is cached on disk. Query windows sit every [`Plan::query_spacing`] frames
//! (workshop and office: every 2 s; the other worlds sparser, they only have to stay
//! unknown).
//!
//! Every map also carries gravity from the simulated accelerometer
//! ([`AccelerometerNoise::TYPICAL`]: 1° white noise, 0.5° bias, the camera's own motion; the
//! mean over the map's or the window's frames, σ 1°), and every segment the shipped learned
//! descriptor (`models/descriptor.pldesc`, trained on other seeds of these worlds). Every query
//! runs three times: with `localize.gravity.enabled` off and on (issue 21), and with the
//! learned candidates of `models/learned.toml` (issue 25).
//!
//! Correct means `‖log(T_est⁻¹ T_gt)‖² ≤ 0.16` ([RAS19]); the 0.5 m / 10° and 5 cm / 5° rates
//! and mean errors of the full poses are printed too. A partial pose
//! (`planeloc::localize::partial`) is correct when it is in the degrees of freedom it fixes
//! (`planeloc::eval`). What is asserted, without and with gravity:
//! - no incorrect pose, full or partial, in any world, nor any answer for a local map in
//!   another world's map;
//! - workshop and office: at least 80 % correct, and with gravity at least as many as
//!   without;
//! - corridor: at least 80 % partial and correct (issue 21): its local maps fix everything
//!   but the position along it;
//! - with learned candidates the same, with at least as many correct answers as the preset's
//!   colour histograms and no more triplets per query (issue 25).
//!
//! Office (rooms of different sizes and layouts with the same furniture models, every wall
//! face its own paint; `planeloc_sim::presets`): floor, ceiling and walls are 60–80 % of a
//! short local map's area and fit at many places, so a look-alike place (the view shifted
//! 4.2 m from the middle room's door wall onto the last room's, or turned 180° in the first
//! room) reaches 0.50–0.85 of the best score where the rest of the local map does not fit at
//! all. With the second-maximum ratio test alone that gave 19/25; a second maximum now counts
//! as a rival only if it passes the distinct-plane and fitness checks itself
//! (`planeloc::localize::decision`, check 3), which those places do not. The symmetric world
//! is the counter-test: there the 180° twin fits as well as the truth, and every query stays
//! unknown.
//!
//! Workshop recall depends on which frames are sampled; the misses see too few planes or
//! give no acceptable triplet.
//!
//! Figures at this spacing (seed 7), default preset (cells of 3 pixels, refined poses):
//! workshop 14/15 correct (93 %; 0.5 m/10° and 5 cm/5° 93 %, mean error 12.1 mm 0.12°),
//! office 24/25 (96 %; both rates 96 %, mean error 1.5 mm 0.04°), corridor 4/5 partial and
//! correct (the fifth window sees 3 planes) and no full pose, symmetric 0/7 answered, no
//! cross-world answer; with gravity every answer the same (the tilt test removes 29–42 % of
//! the triplets, see the README). Learned candidates (5 nearest within the colour gate,
//! `models/learned.toml`): workshop 14/15 with 1423 triplets per query against 2522, office
//! 24/25 with 3520 against 10553, corridor 4/5 partial with 42 against 42, symmetric 0/7
//! answered with 192 against 220. Without the colour gate: workshop 13/15 (3433 triplets),
//! office 18/25 (5074): the descriptor alone confuses rooms of one layout and other paints,
//! and the density's second maximum at the look-alike place makes the query ambiguous; more
//! neighbours lowered it further (10 nearest: 17/25).
//!
//! Run with output: `cargo test -p planeloc-sim --test localize_worlds -- --nocapture`
//! (test profile, 2 cores: 130 s with both arms).

use std::time::Instant;

use planeloc::config::{CandidateKind, Config};
use planeloc::eval::{Criterion, EvaluatedQuery, Outcome, PoseError, Summary, nearest_along_axis};
use planeloc::geometry::Pose;
use planeloc::gravity::{Gravity, GravityMean};
use planeloc::learned::model::DescriptorModel;
use planeloc::localize::{Localization, Localizer};
use planeloc::map::{LocalizationMap, MapBuilder, MapMethod};
use planeloc::segment::Segment;

use planeloc_sim::{AccelerometerNoise, SensorConfig, Simulator, StampedPose, WorldKind};

/// Frames of one local map and the stride inside the window.
const LOCAL_FRAMES: usize = 13;
const LOCAL_STRIDE: usize = 4;
/// Global-map frames segmented at a time.
const MAP_CHUNK: usize = 16;
/// Local maps of each world localized in every other world's map.
const CROSS_QUERIES: usize = 3;
/// Noise streams of query frames start here (map frames use their index).
const QUERY_STREAM: usize = 100_000;
const SEED: u64 = 7;
/// σ of one accelerometer reading given to the localizer: the simulated white noise.
const GRAVITY_SIGMA_DEG: f64 = 1.0;
/// The shipped descriptor model and its configuration.
const MODEL: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../models/descriptor.pldesc"
);
const LEARNED_CONFIG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/learned.toml");

/// The ways every query is localized.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Arm {
    /// The preset.
    Plain,
    /// With `localize.gravity.enabled`.
    Gravity,
    /// With the learned candidates of `models/learned.toml`.
    Learned,
}

impl Arm {
    const ALL: [Arm; 3] = [Arm::Plain, Arm::Gravity, Arm::Learned];

    fn suffix(self) -> &'static str {
        match self {
            Arm::Plain => "",
            Arm::Gravity => " with gravity",
            Arm::Learned => " learned",
        }
    }

    /// `base` changed for this arm.
    fn config(self, base: &Config) -> Config {
        let mut config = base.clone();
        match self {
            Arm::Plain => {}
            Arm::Gravity => config.localize.gravity.enabled = true,
            Arm::Learned => {
                let learned = Config::from_toml_file(LEARNED_CONFIG).expect("models/learned.toml");
                assert_eq!(learned.localize.candidates.kind, CandidateKind::Learned);
                config.localize.candidates = learned.localize.candidates;
            }
        }
        config
    }
}

/// The shipped descriptor model.
fn model() -> DescriptorModel {
    let bytes = std::fs::read(MODEL).expect("models/descriptor.pldesc");
    DescriptorModel::from_bytes(&bytes).expect("a descriptor model")
}

/// What is run in one world.
struct Plan {
    kind: WorldKind,
    /// Every `map_stride`-th frame of the `map` trajectory goes into the global map.
    map_stride: usize,
    /// Frames of the `query` trajectory between two queries (60: one query every 2 s).
    query_spacing: usize,
    /// Smallest share of correct answers (0 where the world must only stay unknown).
    min_correct_rate: f64,
    /// Smallest share of correct partial answers.
    min_partial_rate: f64,
}

const PLANS: [Plan; 4] = [
    Plan {
        kind: WorldKind::Workshop,
        map_stride: 10,
        query_spacing: 60,
        min_correct_rate: 0.8,
        min_partial_rate: 0.0,
    },
    Plan {
        kind: WorldKind::Office,
        map_stride: 15,
        query_spacing: 60,
        min_correct_rate: 0.8,
        min_partial_rate: 0.0,
    },
    Plan {
        kind: WorldKind::Corridor,
        map_stride: 30,
        query_spacing: 300,
        min_correct_rate: 0.0,
        min_partial_rate: 0.8,
    },
    Plan {
        kind: WorldKind::Symmetric,
        map_stride: 20,
        query_spacing: 120,
        min_correct_rate: 0.0,
        min_partial_rate: 0.0,
    },
];

struct World {
    sim: Simulator,
    config: Config,
    global: LocalizationMap,
    model: DescriptorModel,
}

/// One query: its local map and where its camera really is.
struct Query {
    frame: usize,
    local: LocalizationMap,
    t_world_cam: Pose,
}

/// A PlaneLoc map of `frames` (segments in the camera frame, camera pose in the map frame).
fn build_map(
    sim: &Simulator,
    config: &Config,
    frames: impl Iterator<Item = (Vec<Segment>, Pose)>,
    local: bool,
) -> LocalizationMap {
    let camera = sim.config().camera;
    let (mut map, min_eol) = if local {
        (
            MapBuilder::local(MapMethod::PlaneLoc, config),
            config.merged_map.local_min_eol,
        )
    } else {
        (MapBuilder::global(MapMethod::PlaneLoc, config), i32::MIN)
    };
    for (segments, t_map_cam) in frames {
        map.update(&segments, &t_map_cam, 0.0, &camera);
    }
    map.to_localization_map(min_eol)
}

/// The accelerometer's gravity over `frames` (`(index into trajectory, pose in the common
/// frame)`).
fn gravity(
    sim: &Simulator,
    trajectory: &[StampedPose],
    frames: impl Iterator<Item = (usize, Pose)>,
) -> Option<Gravity> {
    let samples = sim.accelerometer(trajectory, &AccelerometerNoise::TYPICAL);
    let mut mean = GravityMean::default();
    for (i, t_common_cam) in frames {
        let sigma = GRAVITY_SIGMA_DEG.to_radians();
        mean.add_specific_force(&samples.get(i)?.specific_force, sigma, &t_common_cam);
    }
    mean.mean()
}

/// The poses of a whole trajectory at the sensor rate.
fn trajectory(sim: &Simulator, name: &str) -> Vec<StampedPose> {
    let Some(spec) = sim.world().trajectory(name) else {
        panic!("{} has no `{name}` trajectory", sim.world().name);
    };
    let count = (spec.period * sim.config().rate_hz) as usize;
    sim.trajectory(name, count)
        .unwrap_or_else(|e| panic!("{}: {e}", sim.world().name))
}

fn world(plan: &Plan) -> World {
    let sim = Simulator::preset(plan.kind, SensorConfig::default(), SEED)
        .unwrap_or_else(|e| panic!("world {}: {e}", plan.kind.name()));
    let config = Config::planeloc();
    let model = model();
    let mapping = trajectory(&sim, "map");
    let frames: Vec<(usize, StampedPose)> = mapping
        .iter()
        .copied()
        .enumerate()
        .step_by(plan.map_stride)
        .collect();
    // Chunks keep only a few frames' segments in memory at a time.
    let segmented = frames.chunks(MAP_CHUNK).flat_map(|chunk| {
        sim.described_rgbd_segments(chunk, &config.extract, Some(&model))
            .into_iter()
            .zip(chunk)
            .map(|(segments, (_, p))| (segments, p.t_world_cam))
    });
    let mut global = build_map(&sim, &config, segmented, false);
    global.gravity = gravity(
        &sim,
        &mapping,
        frames.iter().map(|(i, p)| (*i, p.t_world_cam)),
    );
    World {
        sim,
        config,
        global,
        model,
    }
}

/// Local maps every `plan.query_spacing` frames of the `query` trajectory; each window is
/// rendered and segmented in parallel (windows do not overlap).
fn queries(world: &World, plan: &Plan) -> Vec<Query> {
    let poses = trajectory(&world.sim, "query");
    let span = (LOCAL_FRAMES - 1) * LOCAL_STRIDE;
    (span..poses.len())
        .step_by(plan.query_spacing)
        .filter_map(|last| {
            let t_world_cam = poses.get(last)?.t_world_cam;
            let t_cam_world = t_world_cam.inverse();
            let frames: Vec<(usize, StampedPose)> = (last - span..=last)
                .step_by(LOCAL_STRIDE)
                .filter_map(|i| Some((i + QUERY_STREAM, *poses.get(i)?)))
                .collect();
            let in_window = world
                .sim
                .described_rgbd_segments(&frames, &world.config.extract, Some(&world.model))
                .into_iter()
                .zip(&frames)
                .map(|(segments, (_, p))| (segments, t_cam_world * p.t_world_cam));
            let mut local = build_map(&world.sim, &world.config, in_window, true);
            let window = frames
                .iter()
                .map(|(i, p)| (i - QUERY_STREAM, t_cam_world * p.t_world_cam));
            local.gravity = gravity(&world.sim, &poses, window);
            Some(Query {
                frame: last,
                local,
                t_world_cam,
            })
        })
        .collect()
}

/// Error of `pose` as text, empty without one.
fn error_text(pose: Option<&Pose>, t_world_cam: &Pose) -> String {
    pose.map(|p| {
        let e = PoseError::between(p, t_world_cam);
        format!("{:.2} m {:.1}°", e.translation_m, e.rotation_deg)
    })
    .unwrap_or_else(|| "-".to_owned())
}

/// Localizes every query in `global`'s map as `arm` does, printing one line per query when
/// `verbose`; with each query's triplet count.
fn evaluate(
    global: &World,
    queries: &[Query],
    arm: Arm,
    verbose: bool,
) -> Vec<(EvaluatedQuery, usize)> {
    let config = arm.config(&global.config);
    let localizer = Localizer::new(&config, &global.global);
    let criterion = Criterion::planeloc();
    queries
        .iter()
        .map(|q| {
            let result = localizer.localize(&q.local);
            let triplets = result.diagnostics().triplets;
            let evaluated = EvaluatedQuery::classify_answer(
                q.frame,
                result.answer(),
                &q.t_world_cam,
                &criterion,
            );
            if verbose {
                let d = result.diagnostics();
                let outcome = match &result {
                    Localization::Unknown { reason, .. } => format!("unknown: {reason}"),
                    Localization::Recognized { pose, .. } => format!(
                        "{:?}, error {}",
                        evaluated.outcome,
                        error_text(Some(pose), &q.t_world_cam)
                    ),
                    Localization::Partial {
                        pose,
                        free_translation_axis: axis,
                        ..
                    } => format!(
                        "{:?} (free along [{:.2} {:.2} {:.2}]), error {}",
                        evaluated.outcome,
                        axis.x,
                        axis.y,
                        axis.z,
                        error_text(
                            Some(&nearest_along_axis(pose, axis, &q.t_world_cam)),
                            &q.t_world_cam
                        )
                    ),
                };
                println!(
                    "  frame {} ({} segments): {outcome}; x* {}, x2 {}, p̃ {:.2} / {:.2}, \
                     distinct {}, fitness {:.3}",
                    q.frame,
                    q.local.len(),
                    error_text(d.best_pose.as_ref(), &q.t_world_cam),
                    error_text(d.second_pose.as_ref(), &q.t_world_cam),
                    d.score,
                    d.second_score.unwrap_or(0.0),
                    d.distinct,
                    d.fitness.unwrap_or(f64::NAN),
                );
            }
            (evaluated, triplets)
        })
        .collect()
}

/// Share of `evaluated` whose full pose's error passes `criterion`, in %.
fn rate(evaluated: &[EvaluatedQuery], criterion: Criterion) -> f64 {
    let passed = evaluated
        .iter()
        .filter(|q| q.outcome != Outcome::Partial)
        .filter(|q| q.error.as_ref().is_some_and(|e| criterion.accepts(e)))
        .count();
    100.0 * passed as f64 / evaluated.len().max(1) as f64
}

fn report(name: &str, evaluated: &[EvaluatedQuery], seconds: f64) {
    let s = Summary::of(evaluated);
    let mm = |v: Option<f64>| v.map_or_else(|| "-".to_owned(), |v| format!("{:.1}", v * 1e3));
    let deg = |v: Option<f64>| v.map_or_else(|| "-".to_owned(), |v| format!("{v:.2}"));
    println!(
        "{name}: {} queries, correct {} partial {} incorrect {} unknown {} ({:.0} %), 0.5 m/10° \
         {:.0} %, 5 cm/5° {:.0} %, mean error {} mm {}° ({seconds:.0} s)",
        s.queries,
        s.correct,
        s.partial,
        s.incorrect,
        s.unknown,
        100.0 * s.correct_rate(),
        rate(evaluated, Criterion::planeloc2()),
        rate(evaluated, Criterion::five_cm_five_deg()),
        mm(s.mean_translation_m),
        deg(s.mean_rotation_deg),
    );
}

/// The failure of any incorrect pose among `evaluated`.
fn incorrect(evaluated: &[EvaluatedQuery], name: &str) -> Option<String> {
    let summary = Summary::of(evaluated);
    (summary.incorrect > 0).then(|| format!("{name}: {} incorrect", summary.incorrect))
}

/// What `plan`'s world must satisfy; failures as text.
fn judge(plan: &Plan, evaluated: &[EvaluatedQuery], name: &str) -> Vec<String> {
    let summary = Summary::of(evaluated);
    let mut failures: Vec<String> = incorrect(evaluated, name).into_iter().collect();
    if summary.correct_rate() < plan.min_correct_rate {
        failures.push(format!(
            "{name}: only {:.0} % correct, at least {:.0} % expected",
            100.0 * summary.correct_rate(),
            100.0 * plan.min_correct_rate
        ));
    }
    let partial_rate = summary.partial as f64 / summary.queries.max(1) as f64;
    if partial_rate < plan.min_partial_rate {
        failures.push(format!(
            "{name}: only {:.0} % partial and correct, at least {:.0} % expected",
            100.0 * partial_rate,
            100.0 * plan.min_partial_rate
        ));
    }
    failures
}

#[test]
fn planeloc_localizes_in_simulated_worlds_without_wrong_poses() {
    let mut worlds = Vec::new();
    let mut failures: Vec<String> = Vec::new();
    for plan in &PLANS {
        let clock = Instant::now();
        let w = world(plan);
        let queries = queries(&w, plan);
        println!(
            "{}: global map of {} segments, {} local maps ({:.0} s)",
            plan.kind.name(),
            w.global.len(),
            queries.len(),
            clock.elapsed().as_secs_f64()
        );
        let mut recognized = Vec::new();
        let mut mean_triplets = Vec::new();
        for arm in Arm::ALL {
            let name = format!("{}{}", plan.kind.name(), arm.suffix());
            let clock = Instant::now();
            let (evaluated, triplets): (Vec<_>, Vec<usize>) =
                evaluate(&w, &queries, arm, true).into_iter().unzip();
            report(&name, &evaluated, clock.elapsed().as_secs_f64());
            let triplets = triplets.iter().sum::<usize>() as f64 / triplets.len().max(1) as f64;
            println!("{name}: {triplets:.0} triplets per query");
            failures.extend(judge(plan, &evaluated, &name));
            let summary = Summary::of(&evaluated);
            recognized.push(summary.correct + summary.partial);
            mean_triplets.push(triplets);
        }
        for (a, arm) in Arm::ALL.iter().enumerate().skip(1) {
            if recognized[a] < recognized[0] {
                failures.push(format!(
                    "{}{}: {} correct, {} with the preset",
                    plan.kind.name(),
                    arm.suffix(),
                    recognized[a],
                    recognized[0]
                ));
            }
        }
        if mean_triplets[2] > mean_triplets[0] {
            failures.push(format!(
                "{} learned: {:.0} triplets per query, {:.0} with the preset",
                plan.kind.name(),
                mean_triplets[2],
                mean_triplets[0]
            ));
        }
        worlds.push((plan.kind, w, queries));
    }
    // Local maps of one world against another world's map: all unknown.
    for (a, _, queries) in &worlds {
        let picked = &queries[..queries.len().min(CROSS_QUERIES)];
        for (b, other, _) in worlds.iter().filter(|(b, _, _)| b != a) {
            for arm in Arm::ALL {
                let answered = evaluate(other, picked, arm, false)
                    .iter()
                    .filter(|(q, _)| q.outcome != Outcome::Unknown)
                    .count();
                let arm = arm.suffix();
                println!(
                    "{a} local maps in the {b} map{arm}: {answered} of {} answered",
                    picked.len()
                );
                if answered > 0 {
                    failures.push(format!(
                        "{a} local maps in the {b} map{arm}: {answered} answered"
                    ));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
