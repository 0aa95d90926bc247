//! Localization speed on a real-sized map (issue 6): one PlaneLoc localization of a local
//! map from the simulated `workshop` world in its global map, on one thread and on all
//! cores.
//!
//! Setup (not timed; one to two minutes in the bench profile on 2 cores): the global map
//! merges every 10th frame of the `map` trajectory with ground-truth poses (50–70 segments,
//! about a million points); each query merges a 13-frame window (every 4th frame) of the
//! `query` trajectory with poses relative to the window's last camera, so it lies in that
//! camera's frame, as in `tests/localize_worlds.rs`. Two queries, the windows ending at
//! frames 408 and 768 (the latter with the most triplets when this was written). The setup
//! prints each query's outcome and stage counts, which change with the mapping pipeline.
//! The `gravity` runs give both maps the down direction of the simulated accelerometer
//! ([`AccelerometerNoise::TYPICAL`], mean over the map's or the window's frames, σ 1°).
//!
//! Run: `cargo bench -p planeloc-sim --bench localize_workshop -- --warm-up-time 1
//! --measurement-time 3`.

// criterion's macros generate undocumented items.
#![allow(missing_docs)]

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use planeloc::camera::PinholeCamera;
use planeloc::config::Config;
use planeloc::geometry::Pose;
use planeloc::gravity::{Gravity, GravityMean};
use planeloc::localize::{Localization, Localizer};
use planeloc::map::merged::MergedMap;
use planeloc::map::visibility::VisibilityParams;
use planeloc::map::{LocalizationMap, RebuildParams};
use planeloc_sim::{AccelerometerNoise, SensorConfig, Simulator, StampedPose, WorldKind};

/// Simulator seed, as in the world test.
const SEED: u64 = 7;
/// Every `MAP_STRIDE`-th frame of the mapping trajectory goes into the global map.
const MAP_STRIDE: usize = 10;
/// Frames of one local map and the stride inside its window.
const LOCAL_FRAMES: usize = 13;
const LOCAL_STRIDE: usize = 4;
/// Last frames of the benchmarked query windows.
const QUERY_LAST_FRAMES: [usize; 2] = [408, 768];

/// A merged map over `frames` whose poses are given by `pose_of`.
fn build_map(
    sim: &Simulator,
    config: &Config,
    frames: &[(usize, StampedPose)],
    pose_of: impl Fn(&StampedPose) -> Pose,
    min_eol: i32,
) -> LocalizationMap {
    let camera: PinholeCamera = sim.config().camera;
    let visibility = VisibilityParams {
        depth_min: config.extract.depth_min,
        depth_max: config.extract.depth_max,
        ..VisibilityParams::default()
    };
    let rebuild = RebuildParams::from_extract(&config.extract, config.extract.points_voxel);
    let mut map = MergedMap::new(config.merged_map.clone(), rebuild, visibility);
    for ((_, pose), segments) in frames
        .iter()
        .zip(sim.rgbd_segments(frames, &config.extract))
    {
        map.update(&segments, &pose_of(pose), &camera);
    }
    map.to_localization_map(min_eol)
}

/// All poses of trajectory `name` at the sensor rate.
fn trajectory(sim: &Simulator, name: &str) -> Option<Vec<StampedPose>> {
    let period = sim.world().trajectory(name)?.period;
    let count = (period * sim.config().rate_hz) as usize;
    sim.trajectory(name, count).ok()
}

/// The accelerometer's gravity over `frames` (indices into `trajectory`), in the frame
/// `t_common_world` maps the world to.
fn gravity(
    sim: &Simulator,
    trajectory: &[StampedPose],
    frames: impl Iterator<Item = usize>,
    t_common_world: &Pose,
) -> Option<Gravity> {
    let samples = sim.accelerometer(trajectory, &AccelerometerNoise::TYPICAL);
    let mut mean = GravityMean::default();
    for i in frames {
        let t_common_cam = t_common_world * trajectory.get(i)?.t_world_cam;
        mean.add_specific_force(
            &samples.get(i)?.specific_force,
            1f64.to_radians(),
            &t_common_cam,
        );
    }
    mean.mean()
}

/// The workshop global map and the benchmarked local maps with their frame numbers, all
/// with the accelerometer's gravity.
fn workshop(config: &Config) -> Option<(LocalizationMap, Vec<(usize, LocalizationMap)>)> {
    let sim = Simulator::preset(WorldKind::Workshop, SensorConfig::default(), SEED).ok()?;
    let map_frames: Vec<(usize, StampedPose)> = trajectory(&sim, "map")?
        .into_iter()
        .enumerate()
        .step_by(MAP_STRIDE)
        .collect();
    let mut global = build_map(&sim, config, &map_frames, |p| p.t_world_cam, i32::MIN);
    let mapping = trajectory(&sim, "map")?;
    let indices = map_frames.iter().map(|(i, _)| *i);
    global.gravity = gravity(&sim, &mapping, indices, &Pose::identity());
    let query = trajectory(&sim, "query")?;
    let span = (LOCAL_FRAMES - 1) * LOCAL_STRIDE;
    let locals = QUERY_LAST_FRAMES
        .iter()
        .filter_map(|&last| {
            let t_last_world = query.get(last)?.t_world_cam.inverse();
            let frames: Vec<(usize, StampedPose)> = (last.checked_sub(span)?..=last)
                .step_by(LOCAL_STRIDE)
                .filter_map(|i| Some((i + 100_000, *query.get(i)?)))
                .collect();
            let mut local = build_map(
                &sim,
                config,
                &frames,
                |p| t_last_world * p.t_world_cam,
                config.merged_map.local_min_eol,
            );
            let window = (last - span..=last).step_by(LOCAL_STRIDE);
            local.gravity = gravity(&sim, &query, window, &t_last_world);
            Some((last, local))
        })
        .collect();
    Some((global, locals))
}

/// One line per query: outcome and stage counts (what the timed runs do).
fn describe(localizer: &Localizer<'_>, frame: usize, local: &LocalizationMap) {
    let result = localizer.localize(local);
    let d = result.diagnostics();
    let outcome = match &result {
        Localization::Recognized { .. } => "recognized".to_owned(),
        Localization::Partial { .. } => "partial".to_owned(),
        Localization::Unknown { reason, .. } => format!("unknown ({reason})"),
    };
    println!(
        "query ending at frame {frame}: {} local segments, {} pairs, {} triplets, {} hypotheses: \
         {outcome}",
        local.len(),
        d.candidate_pairs,
        d.triplets,
        d.hypotheses
    );
}

fn bench_workshop(c: &mut Criterion) {
    let config = Config::planeloc();
    let Some((global, locals)) = workshop(&config) else {
        println!("workshop world could not be simulated; skipping");
        return;
    };
    println!("workshop global map: {} segments", global.len());
    let mut no_gravity = config.clone();
    no_gravity.localize.gravity.enabled = false;
    let localizer = Localizer::new(&no_gravity, &global);
    let with_gravity = Localizer::new(&config, &global);
    let mut group = c.benchmark_group("localize_workshop_planeloc");
    group.sample_size(10);
    let single = rayon::ThreadPoolBuilder::new().num_threads(1).build().ok();
    for (frame, local) in &locals {
        describe(&localizer, *frame, local);
        describe(&with_gravity, *frame, local);
        group.bench_with_input(
            BenchmarkId::new("all_cores_gravity", frame),
            local,
            |b, l| b.iter(|| with_gravity.localize(l)),
        );
        if let Some(pool) = &single {
            group.bench_with_input(BenchmarkId::new("1_thread", frame), local, |b, l| {
                b.iter(|| pool.install(|| localizer.localize(l)))
            });
        }
        group.bench_with_input(BenchmarkId::new("all_cores", frame), local, |b, l| {
            b.iter(|| localizer.localize(l))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_workshop);
criterion_main!(benches);
