//! `planeloc descriptor eval`: how well appearance descriptors retrieve the same surface, as
//! the rank of [ACC22] §VI-A ([`planeloc::eval::rank`]), per `√A` bin.
//!
//! For each dataset (with ground truth), the frames are split in time: the first
//! `--map-share` of them (every `--every`-th) give the database of segment observations, the
//! rest (every `--every`-th) the queries, so no query is ranked against its own frame or its
//! neighbours. A query's correct observations are those the evaluation's pair test matches
//! under the two frames' ground-truth poses. The colour histogram ([RAS19] eq. 7, L1
//! distance) is ranked for every dataset.
//!
//! Output: one table per dataset on stdout (count, quartiles and median rank per bin), and with
//! `--json FILE` the same figures as JSON, written atomically.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use clap::{Args, Subcommand};
use planeloc::Config;
use planeloc::eval::rank::{ObservationDatabase, RankBin, RankSample, rank_bins, rank_of_correct};
use planeloc::segment::Segment;
use planeloc_io::atomic::write_atomic;
use rayon::prelude::*;
use serde::Serialize;

use super::progress::{progress_bar, warn_above};
use super::source::{BagArgs, DatasetArgs, FrameSource};

/// Arguments of `planeloc descriptor`.
#[derive(Debug, Args)]
pub struct DescriptorArgs {
    #[command(subcommand)]
    command: DescriptorCommand,
}

#[derive(Debug, Subcommand)]
enum DescriptorCommand {
    /// Rank of the correct match per segment size ([ACC22] §VI-A) on datasets with ground truth.
    Eval(EvalArgs),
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
}

/// Runs `planeloc descriptor`.
pub fn run(args: DescriptorArgs) -> Result<()> {
    match args.command {
        DescriptorCommand::Eval(args) => eval(args),
    }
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
    let mut all = Vec::new();
    for dataset in &args.datasets {
        let ranks = dataset_ranks(dataset, &args, &config)?;
        print_table(&ranks);
        all.push(ranks);
    }
    if let Some(path) = &args.json {
        write_atomic(path, serde_json::to_string_pretty(&all)?.as_bytes())?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// Segments of the frames `frames` of `source`, in parallel, with each frame's true pose;
/// frames that cannot be read or segmented are skipped with a warning.
fn observed_frames(
    source: &FrameSource,
    frames: &[usize],
    config: &Config,
    unit: &str,
) -> Result<Vec<(usize, planeloc::Pose, Vec<Segment>)>> {
    let truth = source.require_groundtruth()?;
    let progress = progress_bar(frames.len(), unit);
    let observed = frames
        .par_iter()
        .filter_map(|&i| {
            let segments = source.segments_or_skip(i, config, |m| warn_above(&progress, &m));
            progress.inc(1);
            Some((i, truth.get(i)?.t_world_cam, segments?))
        })
        .collect();
    progress.finish_and_clear();
    Ok(observed)
}

fn dataset_ranks(dataset: &Path, args: &EvalArgs, config: &Config) -> Result<DatasetRanks> {
    let source = FrameSource::open(&DatasetArgs {
        dataset: dataset.to_path_buf(),
        source: None,
        detections: None,
        bag: BagArgs::default(),
    })?;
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
    let database = ObservationDatabase::new(
        observed_frames(&source, &map_frames, config, "database frames")?,
        config,
    );
    let queries = observed_frames(&source, &query_frames, config, "query frames")?;
    let histograms: Vec<_> = database.observations().map(|s| &s.histogram).collect();
    let progress = progress_bar(queries.len(), "ranked frames");
    let samples: Vec<RankSample> = queries
        .par_iter()
        .flat_map_iter(|(_, t_world_cam, segments)| {
            let correct = database.correct(segments, t_world_cam);
            progress.inc(1);
            segments
                .iter()
                .zip(correct)
                .filter_map(|(query, correct)| {
                    let distances: Vec<f64> = histograms
                        .iter()
                        .map(|h| query.histogram.l1_distance(h))
                        .collect();
                    Some(RankSample {
                        sqrt_area_px: f64::from(query.image_area_px).sqrt(),
                        rank: rank_of_correct(&distances, &correct)?,
                    })
                })
                .collect::<Vec<_>>()
        })
        .collect();
    progress.finish_and_clear();
    Ok(DatasetRanks {
        dataset: dataset.to_path_buf(),
        database_frames: map_frames.len(),
        observations: database.len(),
        query_frames: queries.len(),
        queries: queries.iter().map(|(_, _, s)| s.len()).sum(),
        ranked: samples.len(),
        descriptors: vec![DescriptorRanks {
            descriptor: "histogram",
            bins: rank_bins(&samples).iter().map(BinJson::from).collect(),
        }],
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
