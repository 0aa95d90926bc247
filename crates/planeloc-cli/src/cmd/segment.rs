//! `planeloc segment DATASET [--frame I | --all] --out DIR`: planar segment extraction
//! ([RAS19] §3.1) on a TUM-layout RGB-D dataset, with files to look at.
//!
//! Writes into `DIR`: `segments.jsonl` (one line per frame: `timestamp` and `segments`, each
//! with `normal`, `d`, `centroid`, `n_points`, `area_m2`, `image_area_px`, all in the camera
//! frame), `overlay_<timestamp>.png` (segments coloured over the image) and
//! `segments_<timestamp>.ply` (segment points coloured by segment). Every file is written
//! atomically; `segments.jsonl` is written last, once all frames are done.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use indicatif::ProgressBar;
use planeloc::extract::{Extraction, extract_rgbd};
use planeloc::segment::Segment;
use planeloc::{Config, RgbImage, RgbdFrame};
use planeloc_io::TumDataset;
use planeloc_io::atomic::write_atomic;
use planeloc_io::images::encode_rgb_png;
use planeloc_io::ply::{ColoredPoint, write_ply};
use serde_json::json;

use super::progress::progress_bar;

/// Arguments of `planeloc segment`.
#[derive(Debug, Args)]
pub struct SegmentArgs {
    /// Dataset folder (TUM RGB-D layout: rgb.txt, depth.txt).
    dataset: PathBuf,
    /// Index of the frame to segment (default 0).
    #[arg(long, conflicts_with = "all")]
    frame: Option<usize>,
    /// Segment every frame of the dataset.
    #[arg(long)]
    all: bool,
    /// Output folder (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Configuration TOML (only its `[extract]` section is used).
    #[arg(long)]
    config: Option<PathBuf>,
}

/// Distinct colours for segments, cycled.
const PALETTE: [[u8; 3]; 12] = [
    [230, 25, 75],
    [60, 180, 75],
    [255, 225, 25],
    [0, 130, 200],
    [245, 130, 48],
    [145, 30, 180],
    [70, 240, 240],
    [240, 50, 230],
    [210, 245, 60],
    [250, 190, 212],
    [0, 128, 128],
    [170, 110, 40],
];

fn color_of(index: usize) -> [u8; 3] {
    PALETTE[index % PALETTE.len()]
}

/// Runs `planeloc segment`.
pub fn run(args: SegmentArgs) -> Result<()> {
    let config = match &args.config {
        Some(path) => Config::from_toml_file(path)
            .with_context(|| format!("reading the configuration {}", path.display()))?,
        None => Config::default(),
    };
    let dataset = TumDataset::open(&args.dataset)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating the output folder {}", args.out.display()))?;
    let indices: Vec<usize> = if args.all {
        (0..dataset.len()).collect()
    } else {
        vec![args.frame.unwrap_or(0)]
    };
    let progress = if args.all {
        progress_bar(indices.len(), "frames")
    } else {
        ProgressBar::hidden()
    };
    let mut lines = String::new();
    for &i in &indices {
        let frame = dataset.frame(i)?;
        let extraction = extract_rgbd(&frame, &config.extract)
            .with_context(|| format!("segmenting frame {i} of {}", args.dataset.display()))?;
        write_frame_files(&args.out, &frame, &extraction)?;
        lines.push_str(&frame_json(frame.timestamp, &extraction.segments).to_string());
        lines.push('\n');
        progress.inc(1);
    }
    progress.finish_and_clear();
    write_atomic(&args.out.join("segments.jsonl"), lines.as_bytes())?;
    eprintln!(
        "segmented {} frame(s) into {}",
        indices.len(),
        args.out.display()
    );
    Ok(())
}

/// The `segments.jsonl` line of one frame.
fn frame_json(timestamp: f64, segments: &[Segment]) -> serde_json::Value {
    let list: Vec<serde_json::Value> = segments
        .iter()
        .map(|s| {
            json!({
                "normal": [s.plane.normal.x, s.plane.normal.y, s.plane.normal.z],
                "d": s.plane.d,
                "centroid": [s.stats.mean.x, s.stats.mean.y, s.stats.mean.z],
                "n_points": s.stats.n as u64,
                "area_m2": s.area_m2(),
                "image_area_px": s.image_area_px,
            })
        })
        .collect();
    json!({ "timestamp": timestamp, "segments": list })
}

/// Writes the overlay PNG and the PLY cloud of one frame.
fn write_frame_files(out: &Path, frame: &RgbdFrame, extraction: &Extraction) -> Result<()> {
    let stamp = format!("{:.6}", frame.timestamp);
    let overlay_path = out.join(format!("overlay_{stamp}.png"));
    let overlay = overlay(&frame.rgb, &extraction.segments);
    write_atomic(&overlay_path, &encode_rgb_png(&overlay, &overlay_path)?)?;
    let points: Vec<ColoredPoint> = extraction
        .segments
        .iter()
        .enumerate()
        .flat_map(|(k, s)| {
            s.points.iter().map(move |&position| ColoredPoint {
                position,
                color: color_of(k),
            })
        })
        .collect();
    write_ply(&out.join(format!("segments_{stamp}.ply")), &points)?;
    Ok(())
}

/// The image, darkened, with each segment's pixels blended with its colour.
fn overlay(rgb: &RgbImage, segments: &[Segment]) -> RgbImage {
    let mut image = rgb.clone();
    image.data.iter_mut().for_each(|p| *p = p.map(|c| c / 2));
    for (k, segment) in segments.iter().enumerate() {
        let color = color_of(k);
        for i in segment.mask.indices() {
            if let (Some(dst), Some(src)) =
                (image.data.get_mut(i as usize), rgb.data.get(i as usize))
            {
                *dst = [0, 1, 2].map(|c| ((src[c] as u16 + 3 * color[c] as u16) / 4) as u8);
            }
        }
    }
    image
}
