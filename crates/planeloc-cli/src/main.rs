//! The `planeloc` command-line tool: simulate, segment, map, localize, evaluate.
//!
//! Each subcommand lives in its own module under `cmd/`; errors become one message on stderr
//! and a non-zero exit status.

mod cmd;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Global localization with planar segments (PlaneLoc, PlaneLoc2).
#[derive(Debug, Parser)]
#[command(name = "planeloc", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Calibrate thresholds on a training dataset with ground truth ([ACC22] §VI-B); writes a
    /// configuration overlay for `localize --config`.
    Calibrate(cmd::calibrate::CalibrateArgs),
    /// Evaluate appearance descriptors: rank of the correct match per segment size ([ACC22]
    /// §VI-A).
    Descriptor(cmd::descriptor::DescriptorArgs),
    /// Print a configuration preset or file as TOML, or the Markdown reference of every key.
    Config(cmd::config::ConfigArgs),
    /// Run the whole chain (simulate, map, localize, evaluate) on a synthetic world.
    Demo(cmd::demo::DemoArgs),
    /// Evaluate a localization run against ground truth ([RAS19] Table 1) and draw it.
    Eval(cmd::eval::EvalArgs),
    /// Reproducible paper experiments (e.g. `planes-slam`, [JAM16] Table 1 and Fig. 7).
    Experiment(cmd::experiment::ExperimentArgs),
    /// List what a dataset folder or ROS 2 bag (.mcap) holds and what would be read from it.
    Inspect(cmd::inspect::InspectArgs),
    /// Localize local maps built from windows of a dataset's frames in a global map file.
    Localize(cmd::localize::LocalizeArgs),
    /// Build segment maps from datasets, inspect map files.
    Map(cmd::map::MapArgs),
    /// Extract planar segments from RGB-D frames: JSON lines, overlay PNGs, PLY clouds.
    Segment(cmd::segment::SegmentArgs),
    /// Render a synthetic world into a TUM RGB-D or stereo sequence.
    Sim(cmd::sim::SimArgs),
    /// Dense disparity with per-pixel σ_d from a rectified stereo pair.
    Stereo(cmd::stereo::StereoArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Calibrate(args) => cmd::calibrate::run(args),
        Command::Config(args) => cmd::config::run(args),
        Command::Descriptor(args) => cmd::descriptor::run(args),
        Command::Demo(args) => cmd::demo::run(args),
        Command::Eval(args) => cmd::eval::run(args),
        Command::Experiment(args) => cmd::experiment::run(args),
        Command::Inspect(args) => cmd::inspect::run(args),
        Command::Localize(args) => cmd::localize::run(args),
        Command::Map(args) => cmd::map::run(args),
        Command::Segment(args) => cmd::segment::run(args),
        Command::Sim(args) => cmd::sim::run(args),
        Command::Stereo(args) => cmd::stereo::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
