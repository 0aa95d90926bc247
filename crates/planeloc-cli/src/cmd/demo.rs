//! `planeloc demo`: the whole chain on a synthetic world, with no downloaded data.
//!
//! In a fresh folder (a new one under the system temporary folder, or `--out`), it runs the
//! same subcommands a user would, with the same arguments:
//!
//! ```text
//! planeloc sim --world W --trajectory map   --rate R --out DIR/map-sequence
//! planeloc sim --world W --trajectory query --rate R --out DIR/query-sequence
//! planeloc map build DIR/map-sequence --out DIR/global.map
//! planeloc localize DIR/global.map DIR/query-sequence --odometry drift --window N --every K --out DIR/results
//! planeloc eval DIR/results --groundtruth DIR/query-sequence/groundtruth.txt
//! ```
//!
//! so that the demo exercises the file formats and error paths of the real workflow, and
//! prints the [RAS19] Table 1 figures and where every output is. The sizes (frames, window,
//! query spacing) are chosen to finish well within two minutes on two cores in a release
//! build; a different world or seed can be asked for.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result, bail};
use clap::{Args, FromArgMatches};

use super::eval::{EVAL_FILE, EvalArgs, SVG_FILE};
use super::localize::LocalizeArgs;
use super::map::MapArgs;
use super::sim::SimArgs;

/// Arguments of `planeloc demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// World preset: workshop, office, corridor, symmetric or cabinet.
    #[arg(long, default_value = "office")]
    pub world: String,
    /// Seed of the world, the sensor noise and the odometry drift.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder (must not exist or be empty; default: a new folder in the system's
    /// temporary folder).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Frames of each of the two trajectories.
    #[arg(long, default_value_t = 100)]
    pub frames: u32,
    /// Frame rate of the simulated sensor in Hz (lower: the same frames cover more ground).
    #[arg(long, default_value_t = 10.0)]
    pub rate: f64,
    /// Frames per local map.
    #[arg(long, default_value_t = 45)]
    pub window: u32,
    /// Localize every K-th frame.
    #[arg(long, default_value_t = 6)]
    pub every: u32,
}

/// Runs `planeloc demo`.
pub fn run(args: DemoArgs) -> Result<()> {
    let out = match &args.out {
        Some(dir) => dir.clone(),
        None => fresh_temp_dir()?,
    };
    std::fs::create_dir_all(&out)
        .with_context(|| format!("{}: cannot create the demo folder", out.display()))?;
    if std::fs::read_dir(&out)
        .with_context(|| format!("{}: cannot list the demo folder", out.display()))?
        .next()
        .is_some()
    {
        bail!("{}: the demo folder must be empty", out.display());
    }
    let clock = Instant::now();
    let map_seq = out.join("map-sequence");
    let query_seq = out.join("query-sequence");
    let global = out.join("global.map");
    let results = out.join("results");
    let frames = args.frames.to_string();
    let seed = args.seed.to_string();
    let rate = args.rate.to_string();
    for (trajectory, dir) in [("map", &map_seq), ("query", &query_seq)] {
        step(&format!(
            "simulating the {trajectory} trajectory of `{}`",
            args.world
        ));
        super::sim::run(parse::<SimArgs>(
            "sim",
            &[
                "--world",
                &args.world,
                "--trajectory",
                trajectory,
                "--frames",
                &frames,
                "--seed",
                &seed,
                "--rate",
                &rate,
                "--out",
                &path(dir),
            ],
        )?)?;
    }
    step("building the global map from the mapping sequence (ground-truth poses)");
    super::map::run(parse::<MapArgs>(
        "map",
        &[
            "build",
            &path(&map_seq),
            "--gravity",
            "accelerometer",
            "--out",
            &path(&global),
        ],
    )?)?;
    let map_svg = out.join("map.svg");
    super::map::run(parse::<MapArgs>(
        "map",
        &["draw", &path(&global), "--out", &path(&map_svg)],
    )?)?;
    step("localizing local maps of the query sequence (drifting odometry)");
    super::localize::run(parse::<LocalizeArgs>(
        "localize",
        &[
            &path(&global),
            &path(&query_seq),
            "--odometry",
            "drift",
            "--seed",
            &seed,
            "--window",
            &args.window.to_string(),
            "--every",
            &args.every.to_string(),
            "--out",
            &path(&results),
        ],
    )?)?;
    step("evaluating against the query sequence's ground truth");
    let groundtruth = query_seq.join("groundtruth.txt");
    super::eval::run(parse::<EvalArgs>(
        "eval",
        &[
            &path(&results),
            "--groundtruth",
            &path(&groundtruth),
            "--map",
            &path(&global),
        ],
    )?)?;
    println!(
        "\ndemo finished in {:.1} s; outputs in {}:",
        clock.elapsed().as_secs_f64(),
        out.display()
    );
    for (what, p) in [
        ("mapping sequence (TUM layout)", map_seq.clone()),
        ("query sequence (TUM layout)", query_seq.clone()),
        ("global map", global.clone()),
        ("the map from above", map_svg.clone()),
        ("per-query results", results.join("results.jsonl")),
        ("recognized poses (TUM)", results.join("poses.tum")),
        ("evaluation", results.join(EVAL_FILE)),
        ("top view of the queries", results.join(SVG_FILE)),
    ] {
        println!("  {what:<32} {}", p.display());
    }
    Ok(())
}

/// Announces a step on stderr.
fn step(what: &str) {
    eprintln!("== {what}");
}

/// A path as a command-line argument.
fn path(p: &Path) -> String {
    p.display().to_string()
}

/// Parses a subcommand's arguments exactly as the command line would.
fn parse<A: Args + FromArgMatches>(name: &'static str, arguments: &[&str]) -> Result<A> {
    let command = A::augment_args(clap::Command::new(name));
    let argv = std::iter::once(OsString::from(name)).chain(arguments.iter().map(OsString::from));
    let matches = command
        .try_get_matches_from(argv)
        .with_context(|| format!("demo: invalid arguments for `planeloc {name}`"))?;
    Ok(A::from_arg_matches(&matches)?)
}

/// A new, empty folder under the system temporary folder.
fn fresh_temp_dir() -> Result<PathBuf> {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let dir = std::env::temp_dir().join(format!("planeloc-demo-{}-{nanos}", std::process::id()));
    std::fs::create_dir(&dir)
        .with_context(|| format!("{}: cannot create the demo folder", dir.display()))?;
    Ok(dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subcommand_arguments_parse_like_the_command_line() {
        let args: DemoArgs =
            parse("demo", &["--world", "workshop", "--every", "3"]).expect("valid");
        assert_eq!(args.world, "workshop");
        assert_eq!(args.every, 3);
        assert_eq!(args.window, 45);
        let error = parse::<DemoArgs>("demo", &["--every", "x"]).expect_err("invalid");
        assert!(format!("{error:#}").contains("planeloc demo"), "{error:#}");
    }
}
