//! `planeloc map build`, `planeloc map inspect` and `planeloc map draw`: global segment maps
//! from RGB-D, stereo or detection datasets ([`FrameSource`]), what a map file holds, and the
//! map seen from above ([`super::topview`]).
//!
//! `build` runs extraction and the chosen mapping pipeline ([`MapBuilder`]; default PlaneLoc
//! for RGB-D, PlaneLoc2 for stereo and detections) over the dataset's frames with reference
//! poses (ground truth by default, or the dataset's
//! `odometry.txt`), then writes the map file atomically, optionally with JSON and PLY exports.
//! Odometry poses come from `odometry.txt`, a TUM file (`--odometry FILE`) or the ground
//! truth with simulated drift (`--drift SIGMA_T [SIGMA_R] --seed S`, [JAM16] eq. 44 per
//! ground-truth sample). `--optimize` refines them with the [JAM16] pose–plane graph over the
//! extracted segments ([`refine_poses`]) before the map is built, and writes the refined
//! trajectory as `<MAP>.trajectory.tum`. `--gravity` ([`super::gravity`]) stores the mean
//! of the mapping frames' gravity readings in the map frame (using the frames' final poses).
//! `inspect` prints the [`MapSummary`] (the same summary the JSON export writes). `draw`
//! writes an SVG of the map from above.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use nalgebra::Vector3;
use planeloc::gravity::GravityMean;
use planeloc::map::{LocalizationMap, MapBuilder, MapMethod};
use planeloc::segment::Segment;
use planeloc::slam::{Keyframe, RefineConfig, refine_poses};
use planeloc::trajectory::drifting_odometry;
use planeloc::{Config, Pose};
use planeloc_io::export::{MapSummary, write_map_json, write_map_ply};
use planeloc_io::map_file::{MapFile, MapKind, encode_map, read_map, write_map};
use planeloc_io::{StampedPose, read_tum, write_tum};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

use super::args::{FrameRange, Method, parse_frame_range};
use super::gravity::{FrameGravity, GravityArgs};
use super::progress::{progress_bar, warn_above};
use super::sim::drift_from;
use super::source::{DatasetArgs, FrameSource};
use super::topview::{
    TopView, map_extent, map_layer, map_legend, map_up, upward_area, write_picture,
};

/// Arguments of `planeloc map`.
#[derive(Debug, Args)]
pub struct MapArgs {
    #[command(subcommand)]
    command: MapCommand,
}

#[derive(Debug, Subcommand)]
enum MapCommand {
    /// Build a global map from an RGB-D, stereo or detection dataset with reference poses.
    Build(Box<BuildArgs>),
    /// Print what a map file holds.
    Inspect(InspectArgs),
    /// Draw a map from above as SVG: segments coloured by their normal, a scale bar.
    Draw(DrawArgs),
}

#[derive(Debug, Args)]
struct DrawArgs {
    /// Map file.
    map: PathBuf,
    /// Output SVG file.
    #[arg(long)]
    out: PathBuf,
    /// Also render it as a PNG beside the SVG (same name, `.png`).
    #[arg(long)]
    png: bool,
    /// The map's up direction (default: against its stored gravity, else the segment normal
    /// that most segments face along: floors and table tops are seen from above, walls from
    /// both sides).
    #[arg(long, num_args = 3, value_names = ["X", "Y", "Z"], allow_negative_numbers = true)]
    up: Option<Vec<f64>>,
}

/// Where the frame poses come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum PoseSource {
    /// `groundtruth.txt`, associated by time stamp.
    Groundtruth,
    /// `odometry.txt` (written by `planeloc sim`), matched by time stamp within 0.02 s.
    Odometry,
}

#[derive(Debug, Args)]
struct BuildArgs {
    #[command(flatten)]
    input: DatasetArgs,
    /// Mapping pipeline (default: planeloc for RGB-D, planeloc2 for stereo and detections).
    #[arg(long, value_enum)]
    method: Option<Method>,
    /// Frame indices `START..END` (END exclusive; either may be omitted).
    #[arg(long, value_parser = parse_frame_range)]
    frames: Option<FrameRange>,
    /// Use every N-th frame of the range.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    every: u32,
    /// Output map file.
    #[arg(long)]
    out: PathBuf,
    /// Configuration TOML overriding the method's preset.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Pose source.
    #[arg(long, value_enum, default_value_t = PoseSource::Groundtruth)]
    poses: PoseSource,
    /// Odometry poses from this TUM trajectory file instead of `odometry.txt` (implies
    /// `--poses odometry`).
    #[arg(long, conflicts_with = "drift")]
    odometry: Option<PathBuf>,
    /// Odometry as the ground truth with simulated drift per ground-truth sample: SIGMA_T
    /// metres [SIGMA_R radians, default SIGMA_T / 2] (implies `--poses odometry`).
    #[arg(long, num_args = 1..=2, value_names = ["SIGMA_T", "SIGMA_R"])]
    drift: Option<Vec<f64>>,
    /// Seed of the `--drift` noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Refine the poses with the pose–plane graph ([JAM16]) before building the map, and
    /// write them to `<MAP>.trajectory.tum`.
    #[arg(long)]
    optimize: bool,
    /// Odometry noise per keyframe step that `--optimize` assumes: SIGMA_T metres [SIGMA_R
    /// radians, default SIGMA_T / 2] (default: the `--drift` values, else 0.005 0.005).
    #[arg(long, num_args = 1..=2, value_names = ["SIGMA_T", "SIGMA_R"], requires = "optimize")]
    odometry_sigma: Option<Vec<f64>>,
    /// Gravity of the mapping frames, stored in the map as its mean in the map frame.
    #[command(flatten)]
    gravity: GravityArgs,
    /// Also write the JSON segment list here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Also write the points coloured by segment as PLY here.
    #[arg(long)]
    ply: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct InspectArgs {
    /// Map file.
    map: PathBuf,
    /// Print the full summary as JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// Runs `planeloc map`.
pub fn run(args: MapArgs) -> Result<()> {
    match args.command {
        MapCommand::Build(args) => build(&args),
        MapCommand::Inspect(args) => inspect(&args),
        MapCommand::Draw(args) => draw(&args),
    }
}

fn load_config(args: &BuildArgs, method: Method) -> Result<Config> {
    match &args.config {
        Some(path) => Config::from_toml_file(path)
            .with_context(|| format!("reading the configuration {}", path.display())),
        None => Ok(match method {
            Method::Planeloc => Config::planeloc(),
            Method::Planeloc2 => Config::planeloc2(),
        }),
    }
}

/// The pose of frame `i` from the chosen source.
fn frame_pose(dataset: &FrameSource, odometry: Option<&[StampedPose]>, i: usize) -> Option<Pose> {
    match odometry {
        None => dataset.groundtruth(i),
        Some(poses) => {
            let t = dataset.timestamp(i)?;
            let at = poses.partition_point(|p| p.timestamp < t);
            [at.checked_sub(1), Some(at)]
                .into_iter()
                .flatten()
                .filter_map(|k| poses.get(k))
                .filter(|p| (p.timestamp - t).abs() <= 0.02)
                .min_by(|a, b| (a.timestamp - t).abs().total_cmp(&(b.timestamp - t).abs()))
                .map(|p| p.t_world_cam)
        }
    }
}

/// `planeloc map draw`: the map from above ([`super::topview`]).
fn draw(args: &DrawArgs) -> Result<()> {
    let file = read_map(&args.map)?;
    let (up, source) = match (&args.up, map_up(&file.map)) {
        (Some(v), _) => (Vector3::new(v[0], v[1], v[2]), "--up"),
        (None, Some(up)) => (up, "the map's gravity"),
        (None, None) => (upward_normals(&file.map)?, "guessed from the segments"),
    };
    let up = up
        .try_normalize(1e-12)
        .filter(|u| u.iter().all(|v| v.is_finite()))
        .with_context(|| format!("--up {up:?}: expected a non-zero finite direction"))?;
    let view = TopView::looking_down(&up, map_extent(&file.map));
    let mut svg = view.open();
    svg.push_str(&map_layer(&view, &file.map, &up));
    svg.push_str(&view.scale_bar());
    svg.push_str(&map_legend(24.0));
    svg.push_str("</svg>\n");
    let written = write_picture(&args.out, &svg, args.png)?;
    let written: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
    println!(
        "{}: {} segments seen along -[{:.3} {:.3} {:.3}] ({source}); wrote {}",
        args.map.display(),
        file.map.len(),
        up.x,
        up.y,
        up.z,
        written.join(", ")
    );
    Ok(())
}

/// The map's up direction guessed from its segments: the segment normal with the largest
/// [`upward_area`].
fn upward_normals(map: &LocalizationMap) -> Result<Vector3<f64>> {
    map.segments
        .iter()
        .map(|s| s.segment.plane.normal.into_inner())
        .max_by(|a, b| upward_area(map, a).total_cmp(&upward_area(map, b)))
        .context("the map has no segments to draw")
}

fn build(args: &BuildArgs) -> Result<()> {
    let dataset = FrameSource::open(&args.input)?;
    let method = args.method.unwrap_or_else(|| dataset.default_method());
    let config = load_config(args, method)?;
    let dataset = dataset.with_descriptor_model(&args.input, &config)?;
    let odometry = odometry(args, &dataset)?;
    let gravity = FrameGravity::open(&args.gravity, &dataset, args.seed)?;
    let range = args
        .frames
        .map_or(0..dataset.len(), |r| r.resolve(dataset.len()));
    let indices: Vec<usize> = range.step_by(args.every as usize).collect();
    if indices.is_empty() {
        bail!(
            "no frames selected: the dataset has {} frames",
            dataset.len()
        );
    }
    let (method, kind) = match method {
        Method::Planeloc => (MapMethod::PlaneLoc, MapKind::Merged),
        Method::Planeloc2 => (MapMethod::PlaneLoc2, MapKind::Views),
    };
    let mut extracted = extract_keyframes(&dataset, odometry.as_deref(), &indices, &config)?;
    if args.optimize {
        refine_keyframes(&mut extracted.keyframes, &args.out, &refine_config(args)?)?;
    }
    let clock = Instant::now();
    let camera = dataset.camera();
    let mut builder = MapBuilder::global(method, &config);
    for (timestamp, t_world_cam, segments) in &extracted.keyframes {
        builder.update(segments, t_world_cam, *timestamp, &camera);
    }
    let update_time = clock.elapsed();
    let min_eol = MapBuilder::default_min_eol(method, &config, false);
    let mut file = MapFile {
        kind,
        description: format!(
            "{} frames {:?} every {} of {}",
            kind.method_name(),
            args.frames
                .map_or(0..dataset.len(), |r| r.resolve(dataset.len())),
            args.every,
            args.input.dataset.display()
        ),
        map: builder.to_localization_map(min_eol),
    };
    let gravity_note = gravity.map(|g| {
        let mut mean = GravityMean::default();
        for (&i, (_, t_world_cam, _)) in extracted.indices.iter().zip(&extracted.keyframes) {
            g.add(&mut mean, i, t_world_cam);
        }
        file.map.gravity = mean.mean();
        format!(
            "; gravity from {} frames ({} dropped as accelerating)",
            mean.used(),
            mean.dropped()
        )
    });
    write_map(&args.out, &file)?;
    if let Some(path) = &args.json {
        write_map_json(path, &file)?;
    }
    if let Some(path) = &args.ply {
        write_map_ply(path, &file.map)?;
    }
    let mapped = extracted.keyframes.len();
    let bytes = encode_map(&file).map(|b| b.len()).unwrap_or(0);
    let per_frame = |d: Duration| d.as_secs_f64() * 1e3 / mapped.max(1) as f64;
    println!(
        "{}: {} segments from {mapped} frames ({} without a pose, {} unreadable skipped); \
         extraction {:.1} ms/frame, map update {:.1} ms/frame; {bytes} bytes ({:.0} per segment){}",
        args.out.display(),
        file.map.len(),
        extracted.without_pose,
        extracted.unreadable,
        per_frame(extracted.extraction_time),
        per_frame(update_time),
        bytes as f64 / file.map.len().max(1) as f64,
        gravity_note.unwrap_or_default(),
    );
    Ok(())
}

/// The odometry poses `build` uses instead of the ground truth, if any.
fn odometry(args: &BuildArgs, dataset: &FrameSource) -> Result<Option<Vec<StampedPose>>> {
    Ok(match (&args.odometry, &args.drift, args.poses) {
        (Some(path), _, _) => Some(
            read_tum(path).with_context(|| format!("reading the odometry {}", path.display()))?,
        ),
        (None, Some(sigmas), _) => {
            let drift = drift_from(sigmas)?;
            let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
            Some(drifting_odometry(
                &dataset.require_groundtruth()?,
                &drift,
                &mut rng,
            ))
        }
        (None, None, PoseSource::Groundtruth) => None,
        (None, None, PoseSource::Odometry) => Some(dataset.odometry()?.with_context(|| {
            format!(
                "{} has no odometry.txt; use --poses groundtruth",
                args.input.dataset.display()
            )
        })?),
    })
}

/// The selected frames that have a pose and could be read: `(timestamp, pose, segments)`,
/// and their dataset indices.
struct Extracted {
    keyframes: Vec<(f64, Pose, Vec<Segment>)>,
    indices: Vec<usize>,
    without_pose: usize,
    unreadable: usize,
    extraction_time: Duration,
}

/// Extracts the segments of the frames `indices` that have a pose, with a progress bar;
/// frames that cannot be read are skipped with a warning. Fails when no frame is left.
fn extract_keyframes(
    dataset: &FrameSource,
    odometry: Option<&[StampedPose]>,
    indices: &[usize],
    config: &Config,
) -> Result<Extracted> {
    let progress = progress_bar(indices.len(), "frames");
    let mut out = Extracted {
        keyframes: Vec::new(),
        indices: Vec::new(),
        without_pose: 0,
        unreadable: 0,
        extraction_time: Duration::ZERO,
    };
    for &i in indices {
        progress.inc(1);
        let Some(t_world_cam) = frame_pose(dataset, odometry, i) else {
            out.without_pose += 1;
            continue;
        };
        let clock = Instant::now();
        let Some(segments) = dataset.segments_or_skip(i, config, |m| warn_above(&progress, &m))
        else {
            out.unreadable += 1;
            continue;
        };
        out.extraction_time += clock.elapsed();
        progress.set_message(format!("({} segments)", segments.len()));
        let timestamp = dataset.timestamp(i).unwrap_or_default();
        out.keyframes.push((timestamp, t_world_cam, segments));
        out.indices.push(i);
    }
    progress.finish_and_clear();
    if out.keyframes.is_empty() {
        bail!(
            "none of the {} selected frames has a pose and readable images ({} without a pose, {} unreadable)",
            indices.len(),
            out.without_pose,
            out.unreadable
        );
    }
    Ok(out)
}

/// The refinement settings: the defaults, with the odometry noise of `--odometry-sigma` or
/// else `--drift` when given (positive), as the per-keyframe-step σ.
fn refine_config(args: &BuildArgs) -> Result<RefineConfig> {
    let mut refine = RefineConfig::default();
    if let Some(sigmas) = args.odometry_sigma.as_ref().or(args.drift.as_ref()) {
        let drift = drift_from(sigmas)?;
        if drift.sigma_translation > 0.0 && drift.sigma_rotation > 0.0 {
            refine.odometry_sigma_translation = drift.sigma_translation;
            refine.odometry_sigma_rotation = drift.sigma_rotation;
        }
    }
    Ok(refine)
}

/// Replaces the keyframe poses by the pose–plane graph's refinement and writes them to
/// `<map>.trajectory.tum`.
fn refine_keyframes(
    keyframes: &mut [(f64, Pose, Vec<Segment>)],
    map: &Path,
    refine: &RefineConfig,
) -> Result<()> {
    let input: Vec<Keyframe<'_>> = keyframes
        .iter()
        .map(|(_, t_world_cam, segments)| Keyframe {
            t_world_cam: *t_world_cam,
            segments,
        })
        .collect();
    let refined = refine_poses(&input, refine)
        .context("refining the odometry poses with the pose–plane graph")?;
    for (keyframe, pose) in keyframes.iter_mut().zip(&refined.poses) {
        keyframe.1 = *pose;
    }
    let trajectory: Vec<StampedPose> = keyframes
        .iter()
        .map(|(timestamp, t_world_cam, _)| StampedPose {
            timestamp: *timestamp,
            t_world_cam: *t_world_cam,
        })
        .collect();
    let mut path = map.as_os_str().to_owned();
    path.push(".trajectory.tum");
    let path = PathBuf::from(path);
    write_tum(&path, &trajectory)?;
    println!(
        "pose–plane graph: {} keyframes, {} plane landmarks ({} before re-association, \
         {} passes), {} observations, {} iterations, cost {:.3e} -> {:.3e} in {:.1} ms; \
         refined trajectory {}",
        keyframes.len(),
        refined.landmarks,
        refined.first_pass_landmarks,
        refined.passes,
        refined.observations,
        refined.report.iterations,
        refined.report.initial_cost,
        refined.report.final_cost,
        refined.report.elapsed.as_secs_f64() * 1e3,
        path.display()
    );
    Ok(())
}

fn inspect(args: &InspectArgs) -> Result<()> {
    let file = read_map(&args.map)?;
    let summary = MapSummary::of(&file);
    let text = if args.json {
        serde_json::to_string_pretty(&summary)? + "\n"
    } else {
        summary_table(&args.map, &summary)
    };
    // A closed pipe (`| head`) is not an error of ours.
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}

/// The human-readable listing of `planeloc map inspect`.
fn summary_table(path: &Path, summary: &MapSummary) -> String {
    let mut text = format!(
        "{}: {} map\nsource: {}\n{} segments, {} views, {} stored points\ngravity: {}\n{:>5}  {:>23}  {:>8}  {:>9}  {:>7}  {:>8}\n",
        path.display(),
        summary.method,
        summary.description,
        summary.n_segments,
        summary.n_views,
        summary.n_stored_points,
        summary
            .gravity
            .as_ref()
            .map_or("not measured".to_owned(), |g| format!(
                "down ({:.4}, {:.4}, {:.4}), σ {:.2}°",
                g.down[0], g.down[1], g.down[2], g.sigma_deg
            )),
        "id",
        "normal",
        "d",
        "n_points",
        "n_views",
        "area_m2"
    );
    for s in &summary.segments {
        text += &format!(
            "{:>5}  {:>7.3} {:>7.3} {:>7.3}  {:>8.3}  {:>9.0}  {:>7}  {:>8.3}\n",
            s.id, s.normal[0], s.normal[1], s.normal[2], s.d, s.n_points, s.n_views, s.area_m2
        );
    }
    text
}
