//! `planeloc descriptor`: the learned segment descriptor ([`planeloc::learned`]).
//!
//! `planeloc descriptor train --out MODEL` trains it on simulated worlds only, as [ACC22] §IV
//! trains on synthetic data: the labelled observations of every world preset and seed asked
//! for ([`planeloc_sim::descriptor_data`]), each surface of each world a class, those seen
//! at least twice kept. It is deterministic for a seed and resumable: after every epoch the
//! optimiser's state is written atomically to the checkpoint (`MODEL.ckpt` unless given), and
//! a run that finds a checkpoint of the same settings goes on from it, up to its `--epochs`
//! (which may be more than the first run's). The model file is written at the end with a card
//! (data, seed, epochs, time, losses) that `eval` prints.
//!
//! `planeloc descriptor eval`: how well appearance descriptors retrieve the same surface, as
//! the rank of [ACC22] §VI-A ([`planeloc::eval::rank`]), per `√A` bin.
//!
//! For each dataset (with ground truth), the frames are split in time: the first
//! `--map-share` of them (every `--every`-th) give the database of segment observations, the
//! rest (every `--every`-th) the queries, so no query is ranked against its own frame or its
//! neighbours. A query's correct observations are those the evaluation's pair test matches
//! under the two frames' ground-truth poses. The colour histogram ([RAS19] eq. 7, L1
//! distance) is ranked for every dataset, and with `--model` the learned descriptor
//! (Euclidean distance of the unit descriptors, computed from each frame's colour image and
//! the segment's mask).
//!
//! Output: one table per dataset on stdout (count, quartiles and median rank per bin), and with
//! `--json FILE` the same figures as JSON, written atomically.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use planeloc::Config;
use planeloc::eval::rank::{ObservationDatabase, RankBin, RankSample, rank_bins, rank_of_correct};
use planeloc::learned::model::DescriptorModel;
use planeloc::learned::net::NetShape;
use planeloc::learned::train::{TrainOptions, Trainer, TrainingSample};
use planeloc::segment::Segment;
use planeloc_io::atomic::write_atomic;
use planeloc_sim::WorldKind;
use planeloc_sim::descriptor_data::observations;
use rayon::prelude::*;
use serde::Serialize;

use super::progress::{progress_bar, warn_above};
use super::source::{BagArgs, DatasetArgs, FrameSource, read_descriptor_model};

/// Arguments of `planeloc descriptor`.
#[derive(Debug, Args)]
pub struct DescriptorArgs {
    #[command(subcommand)]
    command: DescriptorCommand,
}

#[derive(Debug, Subcommand)]
enum DescriptorCommand {
    /// Train the descriptor network on simulated worlds ([ACC22] §IV); resumable.
    Train(TrainArgs),
    /// Rank of the correct match per segment size ([ACC22] §VI-A) on datasets with ground truth.
    Eval(EvalArgs),
}

/// Arguments of `planeloc descriptor train`.
#[derive(Debug, Args)]
struct TrainArgs {
    /// The model file to write (`.pldesc`).
    #[arg(long)]
    out: PathBuf,
    /// World presets to train on.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "workshop,office,corridor,symmetric,cabinet"
    )]
    worlds: Vec<String>,
    /// World seeds `START..END` (each seed draws other materials, layouts and lights).
    #[arg(long, default_value = "100..110", value_parser = parse_seeds)]
    world_seeds: std::ops::Range<u64>,
    /// Views rendered around each trajectory of each world.
    #[arg(long, default_value_t = 30)]
    frames: usize,
    /// Passes over the observations.
    #[arg(long, default_value_t = TrainOptions::default().epochs)]
    epochs: u32,
    /// Observations per optimiser step.
    #[arg(long, default_value_t = TrainOptions::default().batch)]
    batch: usize,
    /// Adam step size.
    #[arg(long, default_value_t = TrainOptions::default().learning_rate)]
    learning_rate: f32,
    /// Seed of the weights, shuffles, augmentation and dropout.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Checkpoint file (default: the model path with `.ckpt` appended).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
}

fn parse_seeds(text: &str) -> Result<std::ops::Range<u64>, String> {
    let (a, b) = text
        .split_once("..")
        .ok_or_else(|| format!("expected START..END (e.g. 0..6), got {text:?}"))?;
    let parse = |s: &str| {
        s.parse::<u64>()
            .map_err(|_| format!("{s:?} is not a seed in {text:?}"))
    };
    let (a, b) = (parse(a)?, parse(b)?);
    if a >= b {
        return Err(format!(
            "empty seed range {text:?}: START must be below END"
        ));
    }
    Ok(a..b)
}

/// Arguments of `planeloc descriptor eval`.
#[derive(Debug, Args)]
struct EvalArgs {
    /// Datasets with ground truth (RGB-D or stereo folders, as `map build` reads them).
    #[arg(required = true)]
    datasets: Vec<PathBuf>,
    /// Share of each dataset's frames, from its start, that gives the database; the rest gives
    /// the queries.
    #[arg(long, default_value_t = 0.5)]
    map_share: f64,
    /// Use every K-th frame on both sides.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..))]
    every: u32,
    /// Configuration TOML for extraction and the pair test (default: the PlaneLoc preset).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Also write the figures as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// A learned descriptor model (`planeloc descriptor train`) to rank beside the histogram.
    #[arg(long)]
    model: Option<PathBuf>,
}

/// Runs `planeloc descriptor`.
pub fn run(args: DescriptorArgs) -> Result<()> {
    match args.command {
        DescriptorCommand::Train(args) => train(args),
        DescriptorCommand::Eval(args) => eval(args),
    }
}

/// The training observations of every world and seed, numbered by class (see the module doc).
fn training_samples(args: &TrainArgs, config: &Config) -> Result<(Vec<TrainingSample>, usize)> {
    let worlds: Vec<WorldKind> = args
        .worlds
        .iter()
        .map(|w| w.parse())
        .collect::<Result<_, _>>()?;
    let jobs: Vec<(WorldKind, u64)> = worlds
        .iter()
        .flat_map(|&w| args.world_seeds.clone().map(move |s| (w, s)))
        .collect();
    let progress = progress_bar(jobs.len(), "worlds rendered");
    let mut by_surface: BTreeMap<(usize, u64, u16), Vec<_>> = BTreeMap::new();
    for &(world, seed) in &jobs {
        let observed = observations(world, seed, args.frames, &config.extract)?;
        for o in observed {
            by_surface
                .entry((world as usize, seed, o.plane))
                .or_default()
                .push(o.patch);
        }
        progress.inc(1);
    }
    progress.finish_and_clear();
    let mut samples = Vec::new();
    let mut classes = 0;
    for patches in by_surface.into_values().filter(|p| p.len() >= 2) {
        samples.extend(patches.into_iter().map(|patch| TrainingSample {
            patch,
            class: classes as u32,
        }));
        classes += 1;
    }
    if classes < 2 {
        bail!("the worlds gave {classes} surfaces seen twice; training needs at least 2");
    }
    Ok((samples, classes))
}

fn train(args: TrainArgs) -> Result<()> {
    let config = Config::planeloc();
    let started = Instant::now();
    let (samples, classes) = training_samples(&args, &config)?;
    eprintln!(
        "{} observations of {} surfaces from {} worlds × seeds {}..{}",
        samples.len(),
        classes,
        args.worlds.len(),
        args.world_seeds.start,
        args.world_seeds.end
    );
    let options = TrainOptions {
        epochs: args.epochs,
        batch: args.batch.max(1),
        learning_rate: args.learning_rate,
        seed: args.seed,
        ..TrainOptions::default()
    };
    let checkpoint = args.checkpoint.clone().unwrap_or_else(|| {
        let mut path = args.out.clone().into_os_string();
        path.push(".ckpt");
        PathBuf::from(path)
    });
    let mut trainer = Trainer::new(NetShape::DEFAULT, classes, options);
    if let Ok(bytes) = std::fs::read(&checkpoint) {
        let resumed = Trainer::from_bytes(&bytes).with_context(|| {
            format!(
                "{}: not a descriptor training checkpoint",
                checkpoint.display()
            )
        })?;
        let same_run = TrainOptions {
            epochs: options.epochs,
            ..resumed.options
        } == options;
        if !same_run || resumed.net.classes != classes {
            bail!(
                "{}: a checkpoint of other settings ({:?}, {} classes); remove it or pass \
                 another --checkpoint",
                checkpoint.display(),
                resumed.options,
                resumed.net.classes
            );
        }
        eprintln!(
            "resuming after epoch {} from {}",
            resumed.epochs_done,
            checkpoint.display()
        );
        trainer = resumed;
    }
    let remaining = options.epochs.saturating_sub(trainer.epochs_done) as usize;
    let progress = progress_bar(remaining * trainer.batches(samples.len()), "steps");
    let mut losses = Vec::new();
    while trainer.epochs_done < options.epochs {
        let report = trainer.epoch(&samples, &|| progress.inc(1));
        progress.set_message(format!("epoch {} loss {:.3}", report.epoch, report.loss));
        warn_above(
            &progress,
            &format!("epoch {}: loss {:.4}", report.epoch, report.loss),
        );
        losses.push(format!("{:.4}", report.loss));
        write_atomic(&checkpoint, &trainer.to_bytes())?;
    }
    progress.finish_and_clear();
    let card = format!(
        "planeloc descriptor train --worlds {} --world-seeds {}..{} --frames {} --epochs {} \
         --batch {} --learning-rate {} --seed {}\n{} observations of {} surfaces; this run's \
         epoch losses {}; {:.0} s on {} threads",
        args.worlds.join(","),
        args.world_seeds.start,
        args.world_seeds.end,
        args.frames,
        options.epochs,
        options.batch,
        options.learning_rate,
        options.seed,
        samples.len(),
        classes,
        losses.join(", "),
        started.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    let model = DescriptorModel::new(&trainer.net, card);
    write_atomic(&args.out, &model.to_bytes())?;
    eprintln!(
        "wrote {} ({} parameters)",
        args.out.display(),
        model.net.params.len()
    );
    Ok(())
}

/// The figures of one dataset.
#[derive(Debug, Serialize)]
struct DatasetRanks {
    dataset: PathBuf,
    database_frames: usize,
    observations: usize,
    query_frames: usize,
    queries: usize,
    ranked: usize,
    descriptors: Vec<DescriptorRanks>,
}

/// The bins of one descriptor.
#[derive(Debug, Serialize)]
struct DescriptorRanks {
    descriptor: &'static str,
    bins: Vec<BinJson>,
}

/// One `√A` bin as written to JSON.
#[derive(Debug, Serialize)]
struct BinJson {
    sqrt_area_from: f64,
    sqrt_area_to: Option<f64>,
    count: usize,
    quartiles: Option<[usize; 3]>,
}

impl From<&RankBin> for BinJson {
    fn from(bin: &RankBin) -> Self {
        Self {
            sqrt_area_from: bin.lower,
            sqrt_area_to: bin.upper,
            count: bin.count,
            quartiles: bin.quartiles,
        }
    }
}

fn eval(args: EvalArgs) -> Result<()> {
    if !(args.map_share > 0.0 && args.map_share < 1.0) {
        bail!(
            "--map-share must lie strictly between 0 and 1, got {}",
            args.map_share
        );
    }
    let config = match &args.config {
        Some(path) => Config::from_toml_file(path)?,
        None => Config::planeloc(),
    };
    let model_path = args
        .model
        .clone()
        .or_else(|| config.extract.descriptor_model.as_ref().map(PathBuf::from));
    let model = model_path
        .as_deref()
        .map(read_descriptor_model)
        .transpose()?;
    if let Some(model) = &model {
        println!("model: {}", model.card);
    }
    let mut all = Vec::new();
    for dataset in &args.datasets {
        let ranks = dataset_ranks(dataset, &args, &config, model.is_some())?;
        print_table(&ranks);
        all.push(ranks);
    }
    if let Some(path) = &args.json {
        write_atomic(path, serde_json::to_string_pretty(&all)?.as_bytes())?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// One frame's segments with its true pose.
struct ObservedFrame {
    index: usize,
    t_world_cam: planeloc::Pose,
    segments: Vec<Segment>,
}

/// The frames `frames` of `source`, in parallel; frames that cannot be read or segmented are
/// skipped with a warning.
fn observed_frames(
    source: &FrameSource,
    frames: &[usize],
    config: &Config,
    unit: &str,
) -> Result<Vec<ObservedFrame>> {
    let truth = source.require_groundtruth()?;
    let progress = progress_bar(frames.len(), unit);
    let observed = frames
        .par_iter()
        .filter_map(|&index| {
            let segments = source.segments_or_skip(index, config, |m| warn_above(&progress, &m));
            progress.inc(1);
            Some(ObservedFrame {
                index,
                t_world_cam: truth.get(index)?.t_world_cam,
                segments: segments?,
            })
        })
        .collect();
    progress.finish_and_clear();
    Ok(observed)
}

/// Squared Euclidean distance of two descriptors; `+∞` when either is missing.
fn learned_distance(a: Option<&[f32]>, b: Option<&[f32]>) -> f64 {
    match (a, b) {
        (Some(a), Some(b)) if a.len() == b.len() => {
            a.iter().zip(b).map(|(x, y)| f64::from(x - y).powi(2)).sum()
        }
        _ => f64::INFINITY,
    }
}

/// The rank samples of the queries under `distance(query frame, segment, observation)`.
fn ranks(
    queries: &[ObservedFrame],
    correct: &[Vec<Vec<bool>>],
    observations: usize,
    distance: impl Fn(&ObservedFrame, usize, usize) -> f64 + Sync,
) -> Vec<RankSample> {
    queries
        .par_iter()
        .zip(correct)
        .flat_map_iter(|(frame, correct)| {
            let distance = &distance;
            frame.segments.iter().zip(correct).enumerate().filter_map(
                move |(s, (segment, correct))| {
                    let distances: Vec<f64> =
                        (0..observations).map(|o| distance(frame, s, o)).collect();
                    Some(RankSample {
                        sqrt_area_px: f64::from(segment.image_area_px).sqrt(),
                        rank: rank_of_correct(&distances, correct)?,
                    })
                },
            )
        })
        .collect()
}

fn dataset_ranks(
    dataset: &Path,
    args: &EvalArgs,
    config: &Config,
    learned: bool,
) -> Result<DatasetRanks> {
    let input = DatasetArgs {
        dataset: dataset.to_path_buf(),
        source: None,
        detections: None,
        descriptor_model: args.model.clone(),
        bag: BagArgs::default(),
    };
    let source = FrameSource::open(&input)?.with_descriptor_model(&input, config)?;
    let split = (source.len() as f64 * args.map_share).round() as usize;
    let step = args.every as usize;
    let map_frames: Vec<usize> = (0..split).step_by(step).collect();
    let query_frames: Vec<usize> = (split..source.len()).step_by(step).collect();
    if map_frames.is_empty() || query_frames.is_empty() {
        bail!(
            "{}: {} frames leave no database or no query frames at --map-share {}",
            dataset.display(),
            source.len(),
            args.map_share
        );
    }
    let database_frames = observed_frames(&source, &map_frames, config, "database frames")?;
    let queries = observed_frames(&source, &query_frames, config, "query frames")?;
    let database = ObservationDatabase::new(
        database_frames
            .into_iter()
            .map(|f| (f.index, f.t_world_cam, f.segments))
            .collect(),
        config,
    );
    let progress = progress_bar(queries.len(), "matched frames");
    let correct: Vec<Vec<Vec<bool>>> = queries
        .par_iter()
        .map(|q| {
            let c = database.correct(&q.segments, &q.t_world_cam);
            progress.inc(1);
            c
        })
        .collect();
    progress.finish_and_clear();
    let observations: Vec<&Segment> = database.observations().collect();
    let n = database.len();
    let mut descriptors = vec![DescriptorRanks {
        descriptor: "histogram",
        bins: rank_bins(&ranks(&queries, &correct, n, |f, s, o| {
            f.segments[s]
                .histogram
                .l1_distance(&observations[o].histogram)
        }))
        .iter()
        .map(BinJson::from)
        .collect(),
    }];
    if learned {
        let samples = ranks(&queries, &correct, n, |f, s, o| {
            learned_distance(
                f.segments[s].descriptor.as_deref(),
                observations[o].descriptor.as_deref(),
            )
        });
        descriptors.push(DescriptorRanks {
            descriptor: "learned",
            bins: rank_bins(&samples).iter().map(BinJson::from).collect(),
        });
    }
    let ranked = correct
        .iter()
        .flatten()
        .filter(|c| c.contains(&true))
        .count();
    Ok(DatasetRanks {
        dataset: dataset.to_path_buf(),
        database_frames: map_frames.len(),
        observations: n,
        query_frames: queries.len(),
        queries: queries.iter().map(|q| q.segments.len()).sum(),
        ranked,
        descriptors,
    })
}

fn print_table(ranks: &DatasetRanks) {
    println!(
        "{}: {} observations from {} database frames; {} of {} query segments ({} frames) have a \
         correct observation",
        ranks.dataset.display(),
        ranks.observations,
        ranks.database_frames,
        ranks.ranked,
        ranks.queries,
        ranks.query_frames
    );
    println!(
        "{:<12} {:<10} {:>7}  rank q1 / median / q3",
        "√A px", "descriptor", "count"
    );
    for d in &ranks.descriptors {
        for bin in &d.bins {
            let range = match bin.sqrt_area_to {
                Some(to) => format!("{}–{}", bin.sqrt_area_from, to),
                None => format!("≥ {}", bin.sqrt_area_from),
            };
            let quartiles = bin
                .quartiles
                .map_or("–".to_string(), |[a, b, c]| format!("{a} / {b} / {c}"));
            println!(
                "{range:<12} {:<10} {:>7}  {quartiles}",
                d.descriptor, bin.count
            );
        }
    }
}
