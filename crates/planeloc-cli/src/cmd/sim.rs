//! `planeloc sim`: render a synthetic world along a trajectory and write it as a TUM RGB-D
//! sequence (with `labels/` and, on request, `odometry.txt`) or, with `--stereo`, as a
//! rectified stereo sequence. RGB-D sequences also get `accelerometer.txt`, the camera's
//! simulated accelerometer (camera axes, bias and noise of `--accelerometer-noise-deg` and
//! `--accelerometer-bias-deg`, [`planeloc_sim::accelerometer`]). Generation is
//! `planeloc-sim`'s, writing is `planeloc-io`'s.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, ValueEnum};
use planeloc::PinholeCamera;
use planeloc_io::{StereoWriter, TumWriter};
use planeloc_sim::{AccelerometerNoise, DepthNoise, Drift, SensorConfig, Simulator, WorldKind};

use super::progress::progress_bar;

/// Arguments of `planeloc sim`.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// World preset: workshop, office, corridor, symmetric or cabinet.
    #[arg(long)]
    world: String,
    /// Trajectory of the world (every world has `map` and `query`).
    #[arg(long, default_value = "map")]
    trajectory: String,
    /// Number of frames.
    #[arg(long, default_value_t = 300)]
    frames: usize,
    /// Seed of the world, the hand shake and all sensor noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder (must not exist or be empty).
    #[arg(long)]
    out: PathBuf,
    /// Write rectified stereo pairs instead of RGB-D.
    #[arg(long)]
    stereo: bool,
    /// Depth sensor model.
    #[arg(long, value_enum, default_value_t = NoiseArg::Kinect)]
    noise: NoiseArg,
    /// Write `odometry.txt` drifting with per-frame noise: SIGMA_T metres [SIGMA_R radians,
    /// default SIGMA_T / 2] ([JAM16] eq. 44).
    #[arg(long, num_args = 1..=2, value_names = ["SIGMA_T", "SIGMA_R"])]
    drift: Option<Vec<f64>>,
    /// Stereo baseline in metres.
    #[arg(long, default_value_t = 0.12)]
    baseline: f64,
    /// Image width in pixels.
    #[arg(long, default_value_t = 640)]
    width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 480)]
    height: u32,
    /// Focal length in pixels (principal point at the image centre).
    #[arg(long, default_value_t = 525.0)]
    focal: f64,
    /// Frame rate in Hz.
    #[arg(long, default_value_t = 30.0)]
    rate: f64,
    /// RMS angle in degrees of the accelerometer's white noise.
    #[arg(long, default_value_t = AccelerometerNoise::TYPICAL.sigma_deg)]
    accelerometer_noise_deg: f64,
    /// Angle in degrees of the accelerometer's constant bias.
    #[arg(long, default_value_t = AccelerometerNoise::TYPICAL.bias_deg)]
    accelerometer_bias_deg: f64,
}

/// Depth model choices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum NoiseArg {
    /// Exact depth.
    None,
    /// Kinect-like noise, quantisation and dropouts.
    Kinect,
}

/// Runs `planeloc sim`.
pub fn run(args: SimArgs) -> Result<()> {
    let kind: WorldKind = args.world.parse()?;
    let config = SensorConfig {
        camera: PinholeCamera {
            fx: args.focal,
            fy: args.focal,
            cx: (f64::from(args.width) - 1.0) / 2.0,
            cy: (f64::from(args.height) - 1.0) / 2.0,
            width: args.width,
            height: args.height,
        },
        noise: match args.noise {
            NoiseArg::None => DepthNoise::None,
            NoiseArg::Kinect => DepthNoise::Kinect,
        },
        baseline: args.baseline,
        rate_hz: args.rate,
    };
    let sim = Simulator::preset(kind, config, args.seed)?;
    let truth = sim.trajectory(&args.trajectory, args.frames)?;
    let odometry = args
        .drift
        .as_deref()
        .map(|sigmas| drift_from(sigmas).map(|d| sim.odometry(&truth, &d)))
        .transpose()?;
    let progress = progress_bar(truth.len(), "frames rendered");
    if args.stereo {
        let mut writer = StereoWriter::create(&args.out, &sim.rig())?;
        for pose in &truth {
            let pair = sim.stereo(pose);
            writer.add_frame(&pair.frame, &pair.t_world_left)?;
            writer.add_labels(pose.timestamp, &pair.labels)?;
            progress.inc(1);
        }
        if let Some(odometry) = &odometry {
            writer.add_odometry(odometry)?;
        }
        writer.finish()?;
    } else {
        let mut writer = TumWriter::create(&args.out, &config.camera)?;
        for (i, pose) in truth.iter().enumerate() {
            let frame = sim.rgbd(i, pose);
            writer.add_frame(&frame.frame, &frame.t_world_cam)?;
            writer.add_labels(pose.timestamp, &frame.labels)?;
            progress.inc(1);
        }
        if let Some(odometry) = &odometry {
            writer.add_odometry(odometry)?;
        }
        writer.add_accelerometer(&sim.accelerometer(&truth, &accelerometer_noise(&args)?));
        writer.finish()?;
    }
    progress.finish_and_clear();
    eprintln!(
        "wrote {} {} frames of {}/{} (seed {}) to {}",
        truth.len(),
        if args.stereo { "stereo" } else { "RGB-D" },
        kind,
        args.trajectory,
        args.seed,
        args.out.display()
    );
    Ok(())
}

/// `--accelerometer-noise-deg` and `--accelerometer-bias-deg`, checked.
fn accelerometer_noise(args: &SimArgs) -> Result<AccelerometerNoise> {
    let noise = AccelerometerNoise {
        sigma_deg: args.accelerometer_noise_deg,
        bias_deg: args.accelerometer_bias_deg,
    };
    let sigma_ok = noise.sigma_deg.is_finite() && noise.sigma_deg >= 0.0;
    if !(sigma_ok && (0.0..90.0).contains(&noise.bias_deg)) {
        anyhow::bail!(
            "accelerometer noise {}° and bias {}°: expected angles ≥ 0, the bias below 90°",
            noise.sigma_deg,
            noise.bias_deg
        );
    }
    Ok(noise)
}

/// `--drift SIGMA_T [SIGMA_R]`.
pub(crate) fn drift_from(sigmas: &[f64]) -> Result<Drift> {
    let (sigma_translation, sigma_rotation) = match sigmas {
        [t] => (*t, 0.5 * t),
        [t, r] => (*t, *r),
        _ => anyhow::bail!("--drift takes one or two values, got {}", sigmas.len()),
    };
    anyhow::ensure!(
        sigma_translation >= 0.0
            && sigma_rotation >= 0.0
            && sigma_translation.is_finite()
            && sigma_rotation.is_finite(),
        "--drift sigmas must be finite and non-negative, got {sigma_translation} {sigma_rotation}"
    );
    Ok(Drift {
        sigma_translation,
        sigma_rotation,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Wrapper {
        #[command(flatten)]
        args: SimArgs,
    }

    fn files(dir: &std::path::Path) -> Vec<(String, Vec<u8>)> {
        let mut out = Vec::new();
        let mut stack = vec![dir.to_path_buf()];
        while let Some(d) = stack.pop() {
            for entry in std::fs::read_dir(&d).expect("readable dir").flatten() {
                let path = entry.path();
                if path.is_dir() {
                    stack.push(path);
                } else {
                    let name = path
                        .strip_prefix(dir)
                        .expect("inside")
                        .display()
                        .to_string();
                    out.push((name, std::fs::read(&path).expect("readable file")));
                }
            }
        }
        out.sort();
        out
    }

    #[test]
    fn same_seed_writes_byte_identical_sequences() {
        let base = std::env::temp_dir().join(format!("planeloc-sim-cli-{}", std::process::id()));
        let run_into = |name: &str, seed: &str| {
            let out = base.join(name);
            let argv = [
                "sim", "--world", "cabinet", "--frames", "3", "--seed", seed, "--width", "80",
                "--height", "60", "--focal", "65.625", "--drift", "0.01", "--out",
            ];
            let wrapper =
                Wrapper::try_parse_from(argv.iter().copied().chain([out.to_str().expect("utf-8")]))
                    .expect("valid arguments");
            run(wrapper.args).expect("simulation runs");
            files(&out)
        };
        let (a, b, c) = (run_into("a", "4"), run_into("b", "4"), run_into("c", "5"));
        let _ = std::fs::remove_dir_all(&base);
        let names: Vec<&str> = a.iter().map(|(n, _)| n.as_str()).collect();
        assert!(
            names.contains(&"odometry.txt") && names.contains(&"labels.txt"),
            "{names:?}"
        );
        assert_eq!(names.iter().filter(|n| n.starts_with("depth/")).count(), 3);
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn drift_takes_one_or_two_sigmas() {
        let d = drift_from(&[0.01]).expect("one value");
        assert_eq!((d.sigma_translation, d.sigma_rotation), (0.01, 0.005));
        let d = drift_from(&[0.01, 0.002]).expect("two values");
        assert_eq!(d.sigma_rotation, 0.002);
        assert!(drift_from(&[-1.0]).is_err());
    }
}
