//! `planeloc stereo LEFT RIGHT --calib FILE --out DIR`: dense disparity with per-pixel
//! uncertainty ([ACC22] §IV-A) from a rectified pair, by `planeloc::extract::stereo`.
//!
//! Writes into `DIR`: `disparity.pfm` (left image, Middlebury PFM layout), `sigma.pfm`
//! (σ_d in pixels, same layout), `valid.pfm` (1 where the pixel passed the matcher's checks,
//! 0 where it was filled) and `disparity.png` (disparity colour-mapped from blue = 0 to
//! red = the largest searched disparity). `--calib` takes a Middlebury `calib.txt` (its
//! `ndisp` sets the disparity range) or our `stereo.yaml`. Prints the matching time (with
//! `--repeat N`, the median of N matches of the pair).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use planeloc::extract::stereo::match_stereo;
use planeloc::{Config, Image, RgbImage};
use planeloc_io::atomic::write_atomic;
use planeloc_io::calib::read_middlebury_calib;
use planeloc_io::images::{encode_rgb_png, read_rgb};
use planeloc_io::pfm::write_pfm;
use planeloc_io::stereo::read_stereo_yaml;

/// Arguments of `planeloc stereo`.
#[derive(Debug, Args)]
pub struct StereoArgs {
    /// Left (reference) rectified image.
    left: PathBuf,
    /// Right rectified image.
    right: PathBuf,
    /// Calibration: Middlebury `calib.txt` or `stereo.yaml`.
    #[arg(long)]
    calib: PathBuf,
    /// Output folder (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Number of disparities searched (default: the calibration's `ndisp`, else the
    /// configuration's `stereo.max_disparity`).
    #[arg(long)]
    max_disparity: Option<usize>,
    /// Worker threads (default: all cores); the output does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Match the pair this many times and print the median matching time (for timing: the
    /// first match allocates the scratch volumes that a sequence's later pairs reuse).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    repeat: u32,
    /// Configuration TOML (only its `[stereo]` section is used).
    #[arg(long)]
    config: Option<PathBuf>,
}

/// Runs `planeloc stereo`.
pub fn run(args: StereoArgs) -> Result<()> {
    let mut config = match &args.config {
        Some(path) => Config::from_toml_file(path)
            .with_context(|| format!("reading the configuration {}", path.display()))?,
        None => Config::default(),
    }
    .stereo;
    let (rig, ndisp) = read_calib(&args.calib)?;
    if let Some(d) = args.max_disparity.or(ndisp) {
        config.max_disparity = d;
    }
    let left = read_rgb(&args.left)?;
    let right = read_rgb(&args.right)?;
    if (left.width, left.height) != (rig.camera.width, rig.camera.height) {
        bail!(
            "{} is {}x{} but the calibration {} is for {}x{}",
            args.left.display(),
            left.width,
            left.height,
            args.calib.display(),
            rig.camera.width,
            rig.camera.height
        );
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()
        .context("starting the worker threads")?;
    let mut times = Vec::new();
    let mut map = None;
    for _ in 0..args.repeat {
        let start = Instant::now();
        map = Some(pool.install(|| match_stereo(&left, &right, &config))?);
        times.push(start.elapsed().as_secs_f64() * 1e3);
    }
    let map = map.context("no match ran")?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating the output folder {}", args.out.display()))?;
    write_pfm(&map.disparity, &args.out.join("disparity.pfm"))?;
    write_pfm(&map.sigma, &args.out.join("sigma.pfm"))?;
    let valid = Image {
        width: map.consistent.width,
        height: map.consistent.height,
        data: map
            .consistent
            .data
            .iter()
            .map(|&ok| f32::from(u8::from(ok)))
            .collect(),
    };
    write_pfm(&valid, &args.out.join("valid.pfm"))?;
    let png_path = args.out.join("disparity.png");
    let colours = colour_map(&map.disparity, config.max_disparity as f32);
    write_atomic(&png_path, &encode_rgb_png(&colours, &png_path)?)?;
    let first = times[0];
    times.sort_by(f64::total_cmp);
    let timing = match times.len() {
        1 => format!("in {first:.1} ms"),
        n => format!(
            "in {:.1} ms (median of {n}; first {first:.1} ms)",
            times[n / 2]
        ),
    };
    println!(
        "matched {}x{} with {} disparities {timing}; wrote disparity.pfm, sigma.pfm, \
         valid.pfm, disparity.png in {}",
        left.width,
        left.height,
        config.max_disparity,
        args.out.display()
    );
    Ok(())
}

/// The rig and, for a Middlebury file, its `ndisp`.
fn read_calib(path: &Path) -> Result<(planeloc::StereoRig, Option<usize>)> {
    let is_yaml = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("yaml") || e.eq_ignore_ascii_case("yml"));
    if is_yaml {
        Ok((read_stereo_yaml(path)?, None))
    } else {
        let calib = read_middlebury_calib(path)?;
        Ok((calib.rig, calib.ndisp))
    }
}

/// Disparity as colours: blue (0) through cyan, yellow to red (`max`).
fn colour_map(disparity: &Image<f32>, max: f32) -> RgbImage {
    let colour = |d: f32| {
        let t = (d / max.max(f32::MIN_POSITIVE)).clamp(0.0, 1.0) * 4.0;
        let channel = |centre: f32| ((1.5 - (t - centre).abs()).clamp(0.0, 1.0) * 255.0) as u8;
        [channel(3.0), channel(2.0), channel(1.0)]
    };
    Image {
        width: disparity.width,
        height: disparity.height,
        data: disparity.data.iter().map(|&d| colour(d)).collect(),
    }
}
