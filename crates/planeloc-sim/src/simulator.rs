//! The simulator: a world, a sensor configuration and a seed; renders RGB-D frames, stereo
//! pairs, trajectories and odometry for it.
//!
//! An RGB-D frame is the rendered colour with depth from the noise model; a stereo pair
//! renders the same world from the left camera and from the right camera at `+baseline`
//! along the left camera's x axis (rectified by construction: identical intrinsics and
//! orientation). Both carry the noise-free depth and plane labels of the (left) camera as
//! ground truth.

use nalgebra::Translation3;
use planeloc::config::ExtractConfig;
use planeloc::extract::rgbd::extract_rgbd;
use planeloc::gravity::AccelerometerSample;
use planeloc::learned::model::DescriptorModel;
use planeloc::segment::Segment;
use planeloc::{DepthImage, Image, PinholeCamera, Pose, RgbdFrame, StereoFrame, StereoRig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::SimError;
use crate::accelerometer::{AccelerometerNoise, accelerometer_samples};
use crate::noise::DepthNoise;
use crate::presets::WorldKind;
use crate::render::render;
use crate::world::World;
use planeloc::trajectory::StampedPose;
use planeloc::trajectory::{Drift, drifting_odometry};

/// ChaCha stream of the odometry noise.
const ODOMETRY_STREAM: u64 = 1;
/// The accelerometer's bias and noise.
const ACCELEROMETER_STREAM: u64 = 2;
/// Frame `i` uses stream `FRAME_STREAM + i` for its depth noise.
const FRAME_STREAM: u64 = 16;

/// What the simulated sensor is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorConfig {
    /// Intrinsics; default [`PinholeCamera::kinect_like`].
    pub camera: PinholeCamera,
    /// Depth model; default Kinect-like.
    pub noise: DepthNoise,
    /// Stereo baseline in metres; default 0.12.
    pub baseline: f64,
    /// Frame rate in Hz; default 30.
    pub rate_hz: f64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            camera: PinholeCamera::kinect_like(),
            noise: DepthNoise::Kinect,
            baseline: 0.12,
            rate_hz: 30.0,
        }
    }
}

impl SensorConfig {
    /// Checks that the configuration can be simulated.
    pub fn validate(&self) -> Result<(), SimError> {
        let c = &self.camera;
        let positive = [c.fx, c.fy, self.baseline, self.rate_hz];
        if c.width == 0 || c.height == 0 || positive.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(SimError::InvalidSensor(format!(
                "need a non-empty image and positive finite fx, fy, baseline and rate; got {c:?}, baseline {}, rate {} Hz",
                self.baseline, self.rate_hz
            )));
        }
        Ok(())
    }
}

/// One simulated RGB-D frame with its ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct SimRgbdFrame {
    /// What the sensor returns (depth with the configured noise).
    pub frame: RgbdFrame,
    /// Noise-free depth (0 where nothing is hit).
    pub depth_truth: DepthImage,
    /// Ground-truth plane ids.
    pub labels: Image<u16>,
    /// Ground-truth camera pose.
    pub t_world_cam: Pose,
}

/// One simulated stereo pair with the left camera's ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct SimStereoFrame {
    /// The rectified pair.
    pub frame: StereoFrame,
    /// Noise-free depth of the left camera.
    pub depth_truth: DepthImage,
    /// Ground-truth plane ids of the left camera.
    pub labels: Image<u16>,
    /// Ground-truth pose of the left camera.
    pub t_world_left: Pose,
}

/// A world, a sensor and a seed.
#[derive(Debug, Clone)]
pub struct Simulator {
    world: World,
    config: SensorConfig,
    seed: u64,
}

/// A ChaCha8 generator for one stream of `seed`.
pub fn stream_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

impl Simulator {
    /// A simulator of the preset `kind` generated from `seed`.
    pub fn preset(kind: WorldKind, config: SensorConfig, seed: u64) -> Result<Self, SimError> {
        Self::new(kind.build(&mut stream_rng(seed, 0)), config, seed)
    }

    /// A simulator of an explicit world.
    pub fn new(world: World, config: SensorConfig, seed: u64) -> Result<Self, SimError> {
        config.validate()?;
        Ok(Self {
            world,
            config,
            seed,
        })
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The sensor configuration.
    pub fn config(&self) -> &SensorConfig {
        &self.config
    }

    /// The stereo rig of this sensor.
    pub fn rig(&self) -> StereoRig {
        StereoRig {
            camera: self.config.camera,
            baseline: self.config.baseline,
        }
    }

    /// `frames` ground-truth poses of trajectory `name` at the configured rate.
    pub fn trajectory(&self, name: &str, frames: usize) -> Result<Vec<StampedPose>, SimError> {
        let spec = self
            .world
            .trajectory(name)
            .ok_or_else(|| SimError::UnknownTrajectory {
                world: self.world.name.clone(),
                name: name.to_owned(),
                valid: self.world.trajectory_names().join(", "),
            })?;
        Ok(spec.sample(frames, self.config.rate_hz))
    }

    /// Drifting odometry for a ground-truth trajectory (\[JAM16\] eq. 44).
    pub fn odometry(&self, truth: &[StampedPose], drift: &Drift) -> Vec<StampedPose> {
        drifting_odometry(truth, drift, &mut stream_rng(self.seed, ODOMETRY_STREAM))
    }

    /// The camera's accelerometer along a ground-truth trajectory, one sample per pose
    /// ([`crate::accelerometer`]).
    pub fn accelerometer(
        &self,
        truth: &[StampedPose],
        noise: &AccelerometerNoise,
    ) -> Vec<AccelerometerSample> {
        let mut rng = stream_rng(self.seed, ACCELEROMETER_STREAM);
        accelerometer_samples(truth, noise, &mut rng)
    }

    /// RGB-D frame number `index` (which selects its noise stream) at `pose`.
    pub fn rgbd(&self, index: usize, pose: &StampedPose) -> SimRgbdFrame {
        let camera = self.config.camera;
        let view = render(&self.world, &camera, &pose.t_world_cam);
        let mut rng = stream_rng(self.seed, FRAME_STREAM + index as u64);
        let depth = self.config.noise.apply(&view, &mut rng);
        SimRgbdFrame {
            frame: RgbdFrame {
                timestamp: pose.timestamp,
                camera,
                rgb: view.rgb,
                depth,
            },
            depth_truth: view.depth,
            labels: view.labels,
            t_world_cam: pose.t_world_cam,
        }
    }

    /// The planar segments ([`extract_rgbd`]) of the RGB-D frames `(index, pose)`, rendered
    /// and segmented in parallel, in the order listed; a frame that cannot be segmented gives
    /// none.
    pub fn rgbd_segments(
        &self,
        frames: &[(usize, StampedPose)],
        config: &ExtractConfig,
    ) -> Vec<Vec<Segment>> {
        self.described_rgbd_segments(frames, config, None)
    }

    /// [`Self::rgbd_segments`], each segment given `model`'s learned descriptor of its mask in
    /// the frame's colour image when a model is given.
    pub fn described_rgbd_segments(
        &self,
        frames: &[(usize, StampedPose)],
        config: &ExtractConfig,
        model: Option<&DescriptorModel>,
    ) -> Vec<Vec<Segment>> {
        frames
            .par_iter()
            .map(|(index, pose)| {
                let frame = self.rgbd(*index, pose).frame;
                let mut segments =
                    extract_rgbd(&frame, config).map_or_else(|_| Vec::new(), |e| e.segments);
                if let Some(model) = model {
                    for s in &mut segments {
                        s.descriptor = model.describe_segment(&frame.rgb, s);
                    }
                }
                segments
            })
            .collect()
    }

    /// Stereo pair at `pose` of the left camera.
    pub fn stereo(&self, pose: &StampedPose) -> SimStereoFrame {
        let camera = self.config.camera;
        let left = render(&self.world, &camera, &pose.t_world_cam);
        let t_world_right = pose.t_world_cam * Translation3::new(self.config.baseline, 0.0, 0.0);
        let right = render(&self.world, &camera, &t_world_right);
        SimStereoFrame {
            frame: StereoFrame {
                timestamp: pose.timestamp,
                rig: self.rig(),
                left: left.rgb,
                right: right.rgb,
            },
            depth_truth: left.depth,
            labels: left.labels,
            t_world_left: pose.t_world_cam,
        }
    }
}
