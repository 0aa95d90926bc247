//! `planeloc calibrate`: thresholds from a training dataset with ground truth ([ACC22]
//! §VI-B), written as a configuration overlay that `planeloc localize --config` reads.
//!
//! The global map and the training dataset's query windows are handled exactly as by
//! `planeloc localize` ([`QuerySession`]: same flags, same local maps in the query camera's
//! frame); the ground truth of each query frame is its true pose in the map, so the map must
//! have been built in the ground truth's frame (`planeloc map build` with ground-truth poses,
//! the default). [`planeloc::calibrate::calibrate`] then sets the descriptor radius and the
//! solver's singular-value and residual thresholds from the true matches (skipped with
//! `--checks-only` or where the method has no such parameter), localizes every query with
//! permissive checks, and chooses the fail-safe thresholds that reject every incorrect
//! density maximum and keep the most correct ones, stricter by the safety factor. A last
//! pass localizes the training queries with the result; the command fails, writing nothing,
//! if that pass reports an incorrect pose.
//!
//! Output: `--out FILE`, a TOML overlay (`preset = …` and only the keys that differ from the
//! method's preset, written atomically), and on stdout a table of the calibrated values and
//! the training outcome.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use planeloc::calibrate::{CalibrationOptions, SAFETY_FACTOR, ThresholdChoice, TrainingQuery};
use planeloc::config::Preset;
use planeloc::map::{LocalizationMap, MapMethod};
use planeloc_io::atomic::write_atomic;

use super::eval::CriterionArg;
use super::localize::{QueryArgs, QuerySession};
use super::progress::{progress_bar, warn_above};

/// Arguments of `planeloc calibrate`.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// The map, the training dataset (with ground truth) and its query windows.
    #[command(flatten)]
    pub query: QueryArgs,
    /// When a pose counts as correct (default: the method's, `planeloc` or `planeloc2`).
    #[arg(long, value_enum)]
    pub criterion: Option<CriterionArg>,
    /// Calibrate only the fail-safe thresholds, keeping the candidate and solver parameters.
    #[arg(long)]
    pub checks_only: bool,
    /// Safety factor on the fail-safe thresholds ([ACC22] §VI-B: 1.2).
    #[arg(long, default_value_t = SAFETY_FACTOR)]
    pub safety_factor: f64,
    /// The configuration overlay to write (TOML).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `planeloc calibrate`.
pub fn run(args: CalibrateArgs) -> Result<()> {
    if !(args.safety_factor.is_finite() && args.safety_factor >= 1.0) {
        bail!(
            "--safety-factor must be at least 1 (the thresholds only get stricter), got {}",
            args.safety_factor
        );
    }
    let session = QuerySession::open(&args.query)?;
    let truth = session.dataset.require_groundtruth()?;
    let (preset, default_criterion) = match session.method {
        MapMethod::PlaneLoc => (Preset::PlaneLoc, CriterionArg::Planeloc),
        MapMethod::PlaneLoc2 => (Preset::PlaneLoc2, CriterionArg::Planeloc2),
    };
    let options = CalibrationOptions {
        criterion: args.criterion.unwrap_or(default_criterion).criterion(),
        camera: Some(session.dataset.camera()),
        solver: !args.checks_only,
        safety_factor: args.safety_factor,
    };
    let progress = progress_bar(session.queries.len(), "local maps");
    let mut locals: Vec<(usize, LocalizationMap)> = Vec::with_capacity(session.queries.len());
    session.for_each_local_map(|query| {
        query.skipped.iter().for_each(|m| warn_above(&progress, m));
        locals.push((query.frame_index, query.local));
        progress.inc(1);
        Ok(())
    })?;
    progress.finish_and_clear();
    let training: Vec<TrainingQuery<'_>> = locals
        .iter()
        .map(|(frame, local)| TrainingQuery {
            local,
            t_map_cam: truth.get(*frame).map(|p| p.t_world_cam),
        })
        .collect();
    let progress = progress_bar(options.progress_steps(training.len()), "localizations");
    let calibration = planeloc::calibrate::calibrate(
        &session.config,
        &session.global.map,
        &training,
        &options,
        &|| progress.inc(1),
    )?;
    progress.finish_and_clear();
    let summary = calibration.training_summary();
    println!("{:<56} {:>12} {:>12}  rule", "key", "base", "calibrated");
    for choice in calibration
        .solver_choices
        .iter()
        .chain(&calibration.checks.choices)
    {
        println!("{}", table_row(choice));
    }
    println!(
        "density maxima: {} correct, {} incorrect; the thresholds accept {} correct \
         (search and verification rounds: {})",
        calibration.checks.correct,
        calibration.checks.incorrect,
        calibration.checks.accepted,
        calibration.rounds
    );
    println!(
        "training queries with the calibrated configuration: {} correct, {} incorrect, {} unknown of {}",
        summary.correct, summary.incorrect, summary.unknown, summary.queries
    );
    if summary.incorrect > 0 {
        bail!(
            "the calibrated thresholds still give {} incorrect poses on the training queries; \
             nothing written (try a larger --safety-factor or more training queries)",
            summary.incorrect
        );
    }
    write_atomic(
        &args.out,
        calibration.config.to_overlay_toml(preset)?.as_bytes(),
    )?;
    eprintln!(
        "wrote {}; use it with `planeloc localize --config {}`",
        args.out.display(),
        args.out.display()
    );
    Ok(())
}

/// One line of the table: key, base value, calibrated value, how it was chosen.
fn table_row(choice: &ThresholdChoice) -> String {
    format!(
        "{:<56} {:>12.5e} {:>12.5e}  {}",
        choice.key, choice.base, choice.value, choice.rule
    )
}
