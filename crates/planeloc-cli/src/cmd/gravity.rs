//! `--gravity`: where a frame's down direction comes from, for `map build` and `localize`
//! ([`planeloc::gravity`]).
//!
//! - `accelerometer`: the dataset's `accelerometer.txt` (TUM format), turned into the camera
//!   frame by `camera.yaml`'s `accelerometer_to_camera` ([`planeloc_io::accelerometer`]); a
//!   frame's reading is the mean of the samples within 0.02 s of its time stamp. Default σ of
//!   one frame: 3.5°, the median error measured for single samples of a hand-held Kinect
//!   against motion capture.
//! - `groundtruth`: `R_world_camᵀ · down_world` from the frame's ground-truth pose and
//!   `--world-down X Y Z` (for datasets without an IMU; redkitchen ships its down direction),
//!   turned by a random rotation of RMS angle `--gravity-noise-deg` (drawn from `--seed`, one
//!   draw per dataset frame in order). Default σ: the noise, at least 1°.
//!
//! Motion: a window's or a map's gravity is the mean of its frames' readings in one frame
//! ([`GravityMean`]), and a reading further than 1 m/s² from `g` is dropped as the camera's
//! own acceleration; its σ stays that of one frame (see [`planeloc::gravity`]).

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use nalgebra::{UnitQuaternion, Vector3};
use planeloc::Pose;
use planeloc::gravity::{GravityMean, STANDARD_GRAVITY};
use planeloc_io::accelerometer::Accelerometer;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::source::FrameSource;

/// The random stream of the ground-truth gravity noise (the drift uses the seed's first).
const GRAVITY_STREAM: u64 = 7;

/// Default σ in degrees of one accelerometer reading.
const ACCELEROMETER_SIGMA_DEG: f64 = 3.5;

/// Smallest default σ in degrees of ground-truth gravity (ground-truth poses carry their own
/// error).
const GROUNDTRUTH_MIN_SIGMA_DEG: f64 = 1.0;

/// Where gravity comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum GravityKind {
    /// No gravity.
    None,
    /// The dataset's `accelerometer.txt`.
    Accelerometer,
    /// The ground truth and `--world-down`.
    Groundtruth,
}

impl GravityKind {
    /// The value as written on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Accelerometer => "accelerometer",
            Self::Groundtruth => "groundtruth",
        }
    }
}

/// The gravity options of `map build` and `localize`.
#[derive(Debug, Clone, Args)]
pub struct GravityArgs {
    /// Gravity of each frame: none, the dataset's accelerometer.txt, or the ground truth with
    /// --world-down.
    #[arg(long, value_enum, default_value_t = GravityKind::None)]
    pub gravity: GravityKind,
    /// Down in the ground-truth world frame (`--gravity groundtruth`), any length.
    #[arg(long, num_args = 3, value_names = ["X", "Y", "Z"], allow_negative_numbers = true)]
    pub world_down: Option<Vec<f64>>,
    /// RMS angle in degrees of the noise added to ground-truth gravity (drawn from --seed).
    #[arg(long, default_value_t = 0.0)]
    pub gravity_noise_deg: f64,
    /// σ in degrees of one frame's gravity (default: 3.5 for the accelerometer, the noise but
    /// at least 1 for the ground truth).
    #[arg(long)]
    pub gravity_sigma_deg: Option<f64>,
}

/// Every dataset frame's specific force in its camera frame (m/s², `None` without a
/// reading) and the σ of one reading.
#[derive(Debug, Clone)]
pub struct FrameGravity {
    forces: Vec<Option<Vector3<f64>>>,
    sigma_rad: f64,
}

impl FrameGravity {
    /// The readings `args` ask for, `None` for `--gravity none`; `seed` draws the
    /// ground-truth noise.
    pub fn open(args: &GravityArgs, dataset: &FrameSource, seed: u64) -> Result<Option<Self>> {
        let sigma_deg = match args.gravity {
            GravityKind::None => return Ok(None),
            GravityKind::Accelerometer => ACCELEROMETER_SIGMA_DEG,
            GravityKind::Groundtruth => args.gravity_noise_deg.max(GROUNDTRUTH_MIN_SIGMA_DEG),
        };
        let sigma_deg = args.gravity_sigma_deg.unwrap_or(sigma_deg);
        if !(sigma_deg.is_finite() && sigma_deg > 0.0) {
            bail!("--gravity-sigma-deg is {sigma_deg}, expected a positive number of degrees");
        }
        let forces = match args.gravity {
            GravityKind::Accelerometer => accelerometer_forces(dataset)?,
            _ => groundtruth_forces(args, dataset, seed)?,
        };
        if forces.iter().all(Option::is_none) {
            bail!(
                "{}: --gravity {} gives no frame a gravity reading",
                dataset.dir().display(),
                args.gravity.name()
            );
        }
        Ok(Some(Self {
            forces,
            sigma_rad: sigma_deg.to_radians(),
        }))
    }

    /// Adds frame `i`'s reading, taken at `t_common_cam`, to `mean`.
    pub fn add(&self, mean: &mut GravityMean, i: usize, t_common_cam: &Pose) {
        if let Some(force) = self.forces.get(i).copied().flatten() {
            mean.add_specific_force(&force, self.sigma_rad, t_common_cam);
        }
    }
}

/// The accelerometer reading of every frame.
fn accelerometer_forces(dataset: &FrameSource) -> Result<Vec<Option<Vector3<f64>>>> {
    let accelerometer = Accelerometer::read_dir(dataset.dir())?.with_context(|| {
        format!(
            "{}: --gravity accelerometer needs accelerometer.txt (TUM format: timestamp ax ay az)",
            dataset.dir().display()
        )
    })?;
    Ok((0..dataset.len())
        .map(|i| {
            dataset
                .timestamp(i)
                .and_then(|t| accelerometer.specific_force_at(t))
        })
        .collect())
}

/// The ground-truth specific force (`−g · down`) of every frame, with the noise of `args`.
fn groundtruth_forces(
    args: &GravityArgs,
    dataset: &FrameSource,
    seed: u64,
) -> Result<Vec<Option<Vector3<f64>>>> {
    let down = match args.world_down.as_deref() {
        Some(&[x, y, z]) => Vector3::new(x, y, z),
        _ => bail!("--gravity groundtruth needs --world-down X Y Z (down in the world frame)"),
    };
    let Some(down) = down
        .try_normalize(1e-12)
        .filter(|d| d.iter().all(|v| v.is_finite()))
    else {
        bail!("--world-down {down:?} is not a direction");
    };
    let noise_deg = args.gravity_noise_deg;
    if !(noise_deg.is_finite() && noise_deg >= 0.0) {
        bail!("--gravity-noise-deg is {noise_deg}, expected a number of degrees ≥ 0");
    }
    // a rotation vector with per-axis σ/√2 across the direction has an RMS angle of σ
    let per_axis = Normal::new(0.0, noise_deg.to_radians() / std::f64::consts::SQRT_2)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(GRAVITY_STREAM);
    Ok((0..dataset.len())
        .map(|i| {
            let turn = Vector3::from_fn(|_, _| per_axis.sample(&mut rng));
            let t_world_cam = dataset.groundtruth(i)?;
            let down_cam = t_world_cam.rotation.inverse() * down;
            Some(-(UnitQuaternion::from_scaled_axis(turn) * down_cam) * STANDARD_GRAVITY)
        })
        .collect())
}
