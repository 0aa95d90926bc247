//! `planeloc localize`: local maps from windows of a dataset's frames, localized in a global
//! map file ([RAS19] §5, [ACC22] §VI experiments).
//!
//! For every query frame (every `--every`-th frame of `--frames`, once a full `--window` of
//! frames precedes it) the frames of its window are extracted (RGB-D, stereo or detections:
//! [`FrameSource`], each frame once: windows overlap), accumulated with the odometry poses
//! into a local map ([`MapBuilder::local`], the same pipeline as the global map) and the map
//! is expressed in the query camera's frame (`t_cam_world` of the query's odometry pose), so
//! that only motion *within* the window reaches the localizer, never where the query really
//! is. The [`Localizer`] then returns `t_map_cam` of the query frame or "unknown". With
//! `--window-policy planes` a window instead starts every `--every`-th frame and grows until
//! its local map holds `--window-planes` distinct planes whose normals fix the translation,
//! or `--window` frames; its last frame is the query, and `window_end` in the results says
//! which ended it.
//!
//! Odometry: `gt` (the dataset's ground truth, interpolated across gaps of at most 0.1 s),
//! `drift` (ground truth with per-frame noise of the simulator's model, [JAM16] eq. 44,
//! seeded), or a TUM trajectory file (e.g. ORB-SLAM3's `CameraTrajectory.txt`) looked up by
//! time stamp the same way ([`pose_at`]); frames without an odometry pose are left out of the
//! windows. A frame whose images cannot be read is left out with a warning naming the file,
//! and counted; the run goes on.
//!
//! Gravity (`--gravity`, [`super::gravity`]): the window's frames' readings, averaged in the
//! odometry frame and turned with the local map into the query camera's frame; used when the
//! map stores gravity too (a warning says when it does not).
//!
//! Outputs (`--out DIR`, which must not exist or be empty; written into a staging folder and
//! renamed into place, so a failed run leaves nothing): with `--ply`, `scene.ply` (the map and
//! every recognized local map placed at its pose, coloured points); `results.jsonl` (every query,
//! [`planeloc_io::results`], partial poses with their free axis) and `poses.tum`
//! (recognized queries with a full pose only, TUM format).
//!
//! Choices: the local merged map keeps segments with `merged_map.local_min_eol` (the
//! reference code's filter, observed at least twice with the default counters); the local
//! view map keeps every segment within its time horizon.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use nalgebra::Matrix6;
use planeloc::config::CandidateKind;
use planeloc::gravity::GravityMean;
use planeloc::localize::checks::plane_structure;
use planeloc::localize::{Localization, Localizer};
use planeloc::map::{LocalizationMap, MapBuilder, MapMethod};
use planeloc::segment::Segment;
use planeloc::{Config, Pose};
use planeloc_io::atomic::StagedDir;
use planeloc_io::map_file::{MapFile, MapKind, read_map};
use planeloc_io::ply::{ColoredPoint, ply_bytes};
use planeloc_io::results::{
    POSES_FILE, QueryRecord, RESULTS_FILE, RecordDiagnostics, RecordOutcome, StageTimings,
    WindowEnd, format_results,
};
use planeloc_io::rosbag::PoseWriter;
use planeloc_io::trajectory::{format_tum, pose_at};
use planeloc_io::{StampedPose, read_tum};
use planeloc_sim::drifting_odometry;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

use super::args::{FrameRange, Method, parse_frame_range};
use super::gravity::{FrameGravity, GravityArgs};
use super::progress::{progress_bar, warn_above};
use super::sim::drift_from;
use super::source::{DatasetArgs, FrameSource};

/// Arguments of `planeloc localize`.
#[derive(Debug, Args)]
pub struct LocalizeArgs {
    /// The map, the dataset and its query windows.
    #[command(flatten)]
    pub query: QueryArgs,
    /// Output folder (must not exist or be empty).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write `scene.ply`: the map's points in grey and every recognized local map's
    /// points placed at its pose (green; partial poses blue), for MeshLab, Open3D or Rerun.
    #[arg(long)]
    pub ply: bool,
    /// Also write `poses.mcap`: every answer (full or partial) as a ROS 2
    /// `geometry_msgs/PoseWithCovarianceStamped` on `/planeloc/pose` in frame `map`.
    #[arg(long)]
    pub mcap: bool,
}

/// File name of the 3-D scene written with `--ply`.
pub const SCENE_FILE: &str = "scene.ply";
/// File name of the ROS 2 bag of answers written with `--mcap`.
pub const MCAP_FILE: &str = "poses.mcap";
/// Colours of the scene: the map, recognized local maps, partial ones.
const SCENE_COLOURS: [[u8; 3]; 3] = [[170, 170, 170], [26, 152, 80], [69, 117, 180]];

/// A global map and the query windows of a dataset: what `localize` and `calibrate` share.
#[derive(Debug, Args)]
pub struct QueryArgs {
    /// Global map file (from `planeloc map build`).
    pub map: PathBuf,
    #[command(flatten)]
    pub input: DatasetArgs,
    /// Odometry inside a window: `gt`, `drift`, or a TUM trajectory file.
    #[arg(long, default_value = "gt")]
    pub odometry: String,
    /// Frames per local map (default: `merged_map.local_map_frames` of the configuration); the
    /// largest window with `--window-policy planes`.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub window: Option<u32>,
    /// How a window ends: after `--window` frames (`fixed`), or as soon as its local map holds
    /// `--window-planes` distinct planes that fix the translation (`planes`, at most
    /// `--window` frames).
    #[arg(long, value_enum, default_value_t = WindowPolicy::Fixed)]
    pub window_policy: WindowPolicy,
    /// Distinct planes a local map needs to end its window under `--window-policy planes`.
    #[arg(long, default_value_t = 6, value_parser = clap::value_parser!(u32).range(1..))]
    pub window_planes: u32,
    /// Localize every K-th frame.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pub every: u32,
    /// Frame indices `START..END` of the dataset to use (END exclusive; either may be omitted).
    #[arg(long, value_parser = parse_frame_range)]
    pub frames: Option<FrameRange>,
    /// Localization method (default: the map's).
    #[arg(long, value_enum)]
    pub method: Option<Method>,
    /// Configuration TOML (default: the method's preset).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Per-frame drift σ of `--odometry drift`: SIGMA_T metres [SIGMA_R radians, default
    /// SIGMA_T / 2].
    #[arg(long, num_args = 1..=2, value_names = ["SIGMA_T", "SIGMA_R"], default_values_t = [0.005])]
    pub drift: Vec<f64>,
    /// Seed of the drift noise and of `--gravity-noise-deg`.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Gravity of the query frames; used when the map stores gravity too.
    #[command(flatten)]
    pub gravity: GravityArgs,
}

/// How a query window ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum WindowPolicy {
    /// After a fixed number of frames; a window every `--every` frames, ending there.
    Fixed,
    /// A window starts every `--every` frames and grows until its local map holds enough
    /// distinct planes, with normals that fix the translation
    /// (`localize.checks.min_translation_constraint`), or reaches `--window` frames.
    Planes,
}

/// What one run produced, for callers that go on (the demo).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunCounts {
    /// Frames left out of the windows because their images could not be read.
    pub skipped_frames: usize,
    /// Queries localized.
    pub queries: usize,
    /// Queries recognized (full poses).
    pub recognized: usize,
    /// Queries with a partial pose.
    pub partial: usize,
}

/// Runs `planeloc localize`.
pub fn run(args: LocalizeArgs) -> Result<()> {
    let counts = localize(&args)?;
    let skipped = match counts.skipped_frames {
        0 => String::new(),
        n => format!(" ({n} unreadable frames left out of their windows)"),
    };
    let partial = match counts.partial {
        0 => String::new(),
        n => format!(", {n} partial (free along one axis)"),
    };
    let scene: String = [(args.ply, SCENE_FILE), (args.mcap, MCAP_FILE)]
        .iter()
        .filter(|(wanted, _)| *wanted)
        .map(|(_, file)| format!(", {file}"))
        .collect();
    eprintln!(
        "{} of {} queries recognized{partial}{skipped}; wrote {}, {}{scene} in {}",
        counts.recognized,
        counts.queries,
        RESULTS_FILE,
        POSES_FILE,
        args.out.display()
    );
    Ok(())
}

/// Localizes the dataset's query windows and writes the results folder.
pub fn localize(args: &LocalizeArgs) -> Result<RunCounts> {
    let staged = StagedDir::create(&args.out)?;
    let session = QuerySession::open(&args.query)?;
    let localizer = session.localizer(&session.config);
    let progress = progress_bar(session.queries.len(), "queries");
    let mut records = Vec::with_capacity(session.queries.len());
    let mut scene: Vec<ColoredPoint> = Vec::new();
    if args.ply {
        scene.extend(points_of(
            &session.global.map,
            &Pose::identity(),
            SCENE_COLOURS[0],
        ));
    }
    let mut skipped_frames = 0;
    session.for_each_local_map(|query| {
        skipped_frames += query.skipped.len();
        query.skipped.iter().for_each(|m| warn_above(&progress, m));
        let clock = Instant::now();
        let result = localizer.localize(&query.local);
        let timings = StageTimings {
            localize_ms: ms(clock),
            ..query.timings
        };
        records.push(record(&query, &result, timings));
        let placed = match &result {
            Localization::Recognized { pose, .. } => Some((pose, SCENE_COLOURS[1])),
            Localization::Partial { pose, .. } => Some((pose, SCENE_COLOURS[2])),
            Localization::Unknown { .. } => None,
        };
        if let Some((pose, colour)) = placed.filter(|_| args.ply) {
            scene.extend(points_of(&query.local, pose, colour));
        }
        progress.inc(1);
        Ok(())
    })?;
    progress.finish_and_clear();
    write_outputs(&staged, &records)?;
    if args.mcap {
        staged.write_file(MCAP_FILE, &answers_mcap(&staged, &records)?)?;
    }
    if args.ply {
        staged.write_file(SCENE_FILE, &ply_bytes(&scene))?;
    }
    staged.commit()?;
    let count = |outcome| records.iter().filter(|r| r.outcome == outcome).count();
    Ok(RunCounts {
        skipped_frames,
        queries: records.len(),
        recognized: count(RecordOutcome::Recognized),
        partial: count(RecordOutcome::Partial),
    })
}

/// A global map, its configuration and a dataset's query windows, ready to localize.
pub struct QuerySession {
    /// The global map file.
    pub global: MapFile,
    /// The localization method.
    pub method: MapMethod,
    /// The configuration (`--config` or the method's preset).
    pub config: Config,
    /// The query dataset.
    pub dataset: FrameSource,
    /// Odometry pose of every dataset frame.
    odometry: Vec<Option<Pose>>,
    /// The frame indices of every query window (fixed policy: the query is the last; planes
    /// policy: the frames the window may grow over).
    pub queries: Vec<Vec<usize>>,
    /// How windows end, and the distinct planes the planes policy needs.
    policy: (WindowPolicy, usize),
    /// Every frame's gravity reading (`--gravity`).
    gravity: Option<FrameGravity>,
}

/// One query's local map, as [`QuerySession::for_each_local_map`] hands it out.
pub struct LocalQuery {
    /// Dataset index of the query (last) frame.
    pub frame_index: usize,
    /// Its time stamp.
    pub timestamp: f64,
    /// Frames in the window whose images could be read.
    pub window_frames: usize,
    /// What ended the window.
    pub window_end: WindowEnd,
    /// The local map in the query camera's frame.
    pub local: LocalizationMap,
    /// Extraction and local-map times (`localize_ms` is 0).
    pub timings: StageTimings,
    /// Warnings for the frames of this window that could not be read (each named once, when
    /// first met); they are left out of the local map.
    pub skipped: Vec<String>,
}

impl QuerySession {
    /// Reads the map and the configuration, opens the dataset and lays out the windows.
    pub fn open(args: &QueryArgs) -> Result<Self> {
        let global = read_map(&args.map)?;
        let method = match (args.method, global.kind) {
            (Some(Method::Planeloc), _) | (None, MapKind::Merged) => MapMethod::PlaneLoc,
            (Some(Method::Planeloc2), _) | (None, MapKind::Views) => MapMethod::PlaneLoc2,
        };
        let config = load_config(args.config.as_deref(), method)?;
        let dataset =
            FrameSource::open(&args.input)?.with_descriptor_model(&args.input, &config)?;
        require_descriptors(&config, &global.map, &args.map)?;
        let odometry = odometry_poses(&dataset, &args.odometry, &args.drift, args.seed)?;
        let gravity = FrameGravity::open(&args.gravity, &dataset, args.seed)?;
        if gravity.is_some() && global.map.gravity.is_none() {
            eprintln!(
                "warning: {} stores no gravity (build it with --gravity); --gravity {} has no effect",
                args.map.display(),
                args.gravity.gravity.name()
            );
        }
        let range = args
            .frames
            .map_or(0..dataset.len(), |r| r.resolve(dataset.len()));
        let usable: Vec<usize> = range
            .filter(|&i| odometry.get(i).is_some_and(Option::is_some))
            .collect();
        let window = args
            .window
            .map_or(config.merged_map.local_map_frames, |w| w as usize);
        let queries = match args.window_policy {
            WindowPolicy::Fixed => query_windows(&usable, window, args.every as usize),
            WindowPolicy::Planes => growing_windows(&usable, window, args.every as usize),
        };
        if queries.is_empty() {
            bail!(
                "{}: no query window: {} frames with an odometry pose in the range, the window needs {window}",
                args.input.dataset.display(),
                usable.len()
            );
        }
        Ok(Self {
            global,
            method,
            config,
            dataset,
            odometry,
            queries,
            policy: (args.window_policy, args.window_planes as usize),
            gravity,
        })
    }

    /// A localizer in the global map for `config`, rendering visibility with the dataset's
    /// camera.
    pub fn localizer(&self, config: &Config) -> Localizer<'_> {
        Localizer::new(config, &self.global.map).with_camera(self.dataset.camera())
    }

    /// Builds every query's local map in order (each frame extracted once: windows overlap)
    /// and hands it to `visit`.
    pub fn for_each_local_map(
        &self,
        mut visit: impl FnMut(LocalQuery) -> Result<()>,
    ) -> Result<()> {
        let context = QueryContext {
            dataset: &self.dataset,
            odometry: &self.odometry,
            config: &self.config,
            method: self.method,
            policy: self.policy,
            gravity: self.gravity.as_ref(),
        };
        let mut cache: BTreeMap<usize, Option<Vec<Segment>>> = BTreeMap::new();
        for frames in &self.queries {
            visit(context.query(frames, &mut cache)?)?;
        }
        Ok(())
    }
}

/// Refuses `learned` candidates with a global map that holds no learned descriptor: every
/// query would silently find no candidate.
fn require_descriptors(config: &Config, global: &LocalizationMap, path: &Path) -> Result<()> {
    let described = global.segments.iter().any(|s| {
        s.segment.descriptor.is_some() || s.views.iter().any(|v| v.segment.descriptor.is_some())
    });
    if config.localize.candidates.kind == CandidateKind::Learned && !described {
        bail!(
            "{}: localize.candidates.kind = \"learned\" needs a map with learned descriptors; \
             build it with `planeloc map build … --descriptor-model FILE`",
            path.display()
        );
    }
    Ok(())
}

/// The configuration file, or the method's preset.
fn load_config(path: Option<&Path>, method: MapMethod) -> Result<Config> {
    Ok(match (path, method) {
        (Some(path), _) => Config::from_toml_file(path)?,
        (None, MapMethod::PlaneLoc) => Config::planeloc(),
        (None, MapMethod::PlaneLoc2) => Config::planeloc2(),
    })
}

/// The odometry pose of every dataset frame (`None` where the source has none).
fn odometry_poses(
    dataset: &FrameSource,
    source: &str,
    drift_sigmas: &[f64],
    seed: u64,
) -> Result<Vec<Option<Pose>>> {
    let truth: Vec<Option<Pose>> = (0..dataset.len()).map(|i| dataset.groundtruth(i)).collect();
    match source {
        "gt" | "drift" if truth.iter().all(Option::is_none) => {
            // the dataset's own error: no groundtruth.txt, or no frame within its samples
            dataset.require_groundtruth()?;
            bail!(
                "{}: no frame has a ground-truth pose",
                dataset.dir().display()
            )
        }
        "gt" => Ok(truth),
        "drift" => {
            // drift accumulates over the frames that have ground truth, in order
            let stamped: Vec<(usize, StampedPose)> = truth
                .iter()
                .enumerate()
                .filter_map(|(i, p)| {
                    Some((
                        i,
                        StampedPose {
                            timestamp: dataset.timestamp(i)?,
                            t_world_cam: (*p)?,
                        },
                    ))
                })
                .collect();
            let poses: Vec<StampedPose> = stamped.iter().map(|(_, p)| *p).collect();
            let drift = drift_from(drift_sigmas)?;
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut odometry = vec![None; dataset.len()];
            for ((i, _), p) in stamped
                .iter()
                .zip(drifting_odometry(&poses, &drift, &mut rng))
            {
                odometry[*i] = Some(p.t_world_cam);
            }
            Ok(odometry)
        }
        file => {
            let path = Path::new(file);
            if !path.is_file() {
                bail!(
                    "--odometry {file}: expected `gt`, `drift` or an existing TUM trajectory file"
                );
            }
            let poses = read_tum(path)?;
            Ok((0..dataset.len())
                .map(|i| dataset.timestamp(i).and_then(|t| pose_at(&poses, t)))
                .collect())
        }
    }
}

/// The frames that windows starting at every `every`-th frame of `frames` may grow over (at
/// most `window`; fewer at the end of the data).
pub fn growing_windows(frames: &[usize], window: usize, every: usize) -> Vec<Vec<usize>> {
    (0..frames.len())
        .step_by(every.max(1))
        .filter_map(|start| {
            let end = (start + window.max(1)).min(frames.len());
            frames.get(start..end).map(<[usize]>::to_vec)
        })
        .collect()
}

/// The windows of frame indices, one per query (its last frame): every `every`-th frame
/// of `frames` that has `window - 1` frames before it.
pub fn query_windows(frames: &[usize], window: usize, every: usize) -> Vec<Vec<usize>> {
    let window = window.max(1);
    (window - 1..frames.len())
        .step_by(every.max(1))
        .filter_map(|end| frames.get(end + 1 - window..=end).map(<[usize]>::to_vec))
        .collect()
}

/// What every query needs.
struct QueryContext<'a> {
    dataset: &'a FrameSource,
    odometry: &'a [Option<Pose>],
    config: &'a Config,
    method: MapMethod,
    policy: (WindowPolicy, usize),
    gravity: Option<&'a FrameGravity>,
}

impl QueryContext<'_> {
    /// Odometry pose of frame `i` (windows only hold frames that have one).
    fn pose(&self, i: usize) -> Result<Pose> {
        self.odometry
            .get(i)
            .copied()
            .flatten()
            .with_context(|| format!("frame {i} has no odometry pose"))
    }

    /// Builds the window's local map in the query camera's frame, frame by frame (the planes
    /// policy stops as soon as the map holds enough planes); a frame whose images cannot be
    /// read is left out with a warning.
    fn query(
        &self,
        frames: &[usize],
        cache: &mut BTreeMap<usize, Option<Vec<Segment>>>,
    ) -> Result<LocalQuery> {
        let Some(&first) = frames.first() else {
            bail!("empty query window");
        };
        cache.retain(|&i, _| i >= first);
        let (mut extract, mut build) = (Duration::ZERO, Duration::ZERO);
        let mut skipped = Vec::new();
        let mut builder = MapBuilder::local(self.method, self.config);
        let mut gravity = GravityMean::default();
        let camera = self.dataset.camera();
        let (mut last, mut t_odom_query, mut used) = (first, Pose::identity(), 0);
        let mut window_end = match self.policy.0 {
            WindowPolicy::Fixed => WindowEnd::Frames,
            WindowPolicy::Planes => WindowEnd::Limit,
        };
        for &i in frames {
            let clock = Instant::now();
            let segments = cache.entry(i).or_insert_with(|| {
                self.dataset
                    .segments_or_skip(i, self.config, |m| skipped.push(m))
            });
            extract += clock.elapsed();
            let clock = Instant::now();
            (last, t_odom_query) = (i, self.pose(i)?);
            if let Some(segments) = segments {
                let timestamp = self.dataset.timestamp(i).unwrap_or_default();
                builder.update(segments, &t_odom_query, timestamp, &camera);
                used += 1;
            }
            if let Some(readings) = self.gravity {
                readings.add(&mut gravity, i, &t_odom_query);
            }
            let enough = self.policy.0 == WindowPolicy::Planes && self.enough_planes(&builder);
            build += clock.elapsed();
            if enough {
                window_end = WindowEnd::Planes;
                break;
            }
        }
        let clock = Instant::now();
        let mut local_in_odom = builder.to_localization_map(self.min_eol());
        local_in_odom.gravity = gravity.mean();
        let local = local_in_odom.transformed(&t_odom_query.inverse());
        build += clock.elapsed();
        let timestamp = self
            .dataset
            .timestamp(last)
            .with_context(|| format!("frame {last} has no time stamp"))?;
        Ok(LocalQuery {
            frame_index: last,
            timestamp,
            window_frames: used,
            window_end,
            local,
            timings: StageTimings {
                extract_ms: extract.as_secs_f64() * 1e3,
                local_map_ms: build.as_secs_f64() * 1e3,
                localize_ms: 0.0,
            },
            skipped,
        })
    }

    /// The local map's filter ([`MapBuilder::default_min_eol`]).
    fn min_eol(&self) -> i32 {
        MapBuilder::default_min_eol(self.method, self.config, true)
    }

    /// Whether the local map so far holds the planes policy's distinct planes, with normals
    /// that fix the translation (`localize.checks.min_translation_constraint`).
    fn enough_planes(&self, builder: &MapBuilder) -> bool {
        let map = builder.to_localization_map(self.min_eol());
        let segments: Vec<_> = map
            .segments
            .iter()
            .map(|s| (s.segment.stats, s.segment.plane))
            .collect();
        let checks = &self.config.localize.checks;
        let (planes, constraint) = plane_structure(&segments, checks.coplanar_max_plane_metric);
        planes >= self.policy.1 && constraint >= checks.min_translation_constraint
    }
}

/// Milliseconds since `clock`.
fn ms(clock: Instant) -> f64 {
    clock.elapsed().as_secs_f64() * 1e3
}

/// The `results.jsonl` record of one localization.
fn record(query: &LocalQuery, result: &Localization, timings_ms: StageTimings) -> QueryRecord {
    let base = QueryRecord {
        timestamp: query.timestamp,
        frame_index: query.frame_index,
        outcome: RecordOutcome::Unknown,
        pose: None,
        covariance: None,
        free_translation_axes: None,
        free_rotation_axes: None,
        score: result.diagnostics().score,
        reason: None,
        window_frames: query.window_frames,
        local_segments: query.local.len(),
        timings_ms,
        window_end: Some(query.window_end),
        diagnostics: Some(RecordDiagnostics::of(result.diagnostics())),
    };
    let rows = |covariance: &Matrix6<f64>| {
        Some(std::array::from_fn(|r| {
            std::array::from_fn(|c| covariance[(r, c)])
        }))
    };
    match result {
        Localization::Recognized {
            pose, covariance, ..
        } => QueryRecord {
            outcome: RecordOutcome::Recognized,
            pose: Some(QueryRecord::pose_values(pose)),
            covariance: rows(covariance),
            free_translation_axes: Some(Vec::new()),
            free_rotation_axes: Some(Vec::new()),
            ..base
        },
        Localization::Partial {
            pose,
            covariance,
            free_translation_axis: axis,
            ..
        } => QueryRecord {
            outcome: RecordOutcome::Partial,
            pose: Some(QueryRecord::pose_values(pose)),
            covariance: rows(covariance),
            free_translation_axes: Some(vec![[axis.x, axis.y, axis.z]]),
            free_rotation_axes: Some(Vec::new()),
            ..base
        },
        Localization::Unknown { reason, .. } => QueryRecord {
            reason: Some(reason.to_string()),
            ..base
        },
    }
}

/// The points of `map` moved by `pose`, in `colour`.
fn points_of<'a>(
    map: &'a LocalizationMap,
    pose: &'a Pose,
    colour: [u8; 3],
) -> impl Iterator<Item = ColoredPoint> + 'a {
    map.segments
        .iter()
        .flat_map(|s| &s.segment.points)
        .map(move |p| ColoredPoint {
            position: pose * p,
            color: colour,
        })
}

/// Writes `results.jsonl` and `poses.tum` into the staging folder.
fn write_outputs(staged: &StagedDir, records: &[QueryRecord]) -> Result<()> {
    let results_path = staged.destination().join(RESULTS_FILE);
    let poses_path = staged.destination().join(POSES_FILE);
    let mut poses: Vec<StampedPose> = Vec::new();
    for (i, record) in records.iter().enumerate() {
        if record.outcome != RecordOutcome::Recognized {
            continue;
        }
        if let Some(pose) = record.stamped_pose(&results_path, i + 1)? {
            poses.push(pose);
        }
    }
    staged.write_file(
        RESULTS_FILE,
        format_results(records, &results_path)?.as_bytes(),
    )?;
    staged.write_file(POSES_FILE, format_tum(&poses, &poses_path)?.as_bytes())?;
    Ok(())
}

/// Every answer with its covariance as a ROS 2 bag ([`PoseWriter`]).
fn answers_mcap(staged: &StagedDir, records: &[QueryRecord]) -> Result<Vec<u8>> {
    let path = staged.destination().join(MCAP_FILE);
    let mut writer = PoseWriter::create(&path, "/planeloc/pose", "map")?;
    for (i, record) in records.iter().enumerate() {
        let (Some(pose), Some(rows)) = (record.stamped_pose(&path, i + 1)?, record.covariance)
        else {
            continue;
        };
        let covariance = Matrix6::from_fn(|r, c| rows[r][c]);
        writer.add(pose.timestamp, &pose.t_world_cam, &covariance)?;
    }
    Ok(writer.into_bytes()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_end_at_every_kth_frame_with_full_history() {
        let frames: Vec<usize> = (10..20).collect();
        let windows = query_windows(&frames, 3, 4);
        assert_eq!(windows, vec![vec![10, 11, 12], vec![14, 15, 16]]);
        assert_eq!(query_windows(&frames, 11, 1), Vec::<Vec<usize>>::new());
        assert_eq!(query_windows(&frames, 1, 5), vec![vec![10], vec![15]]);
    }
}
