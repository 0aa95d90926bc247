//! # planeloc-sim — synthetic indoor worlds and RGB-D / stereo sensor simulation
//!
//! Deterministic test data for every stage of the pipeline: procedural worlds made of
//! analytic primitives ([`world`], [`presets`]), smooth hand-held-like camera trajectories
//! ([`trajectory`]), ray-cast rendering of colour, depth and ground-truth plane labels
//! ([`render`](mod@render)), a Kinect-like depth model ([`noise`]), rectified stereo pairs and drifting
//! odometry (`planeloc::trajectory::drifting_odometry`, \[JAM16\] eq. 44). [`Simulator`] ties them together.
//!
//! The crate is pure: it produces frames, labels and poses in memory; `planeloc-io` writes
//! them to disk and the `planeloc sim` command wires the two.
//!
//! Determinism: all randomness comes from ChaCha8 streams of one seed — stream 0 builds the
//! world (and the trajectories' hand shake), stream 1 the odometry noise, stream `16 + i` the
//! depth noise of frame `i` — so a seed gives byte-identical output, independent of the order
//! or the thread frames are rendered in.
//!
//! Where this differs from the papers: \[ECMR17\]/\[RAS19\] use recorded data (PUT workshop,
//! TUM, ICL-NUIM); the worlds here only imitate their layout, and the sensor model is the
//! one of Khoshelham & Elberink that \[RAS19\] §3.1 cites for the depth covariance.

pub mod accelerometer;
pub mod descriptor_data;
pub mod noise;
pub mod presets;
pub mod render;
pub mod shape;
pub mod simulator;
pub mod texture;
pub mod trajectory;
pub mod world;

pub use accelerometer::{AccelerometerNoise, accelerometer_samples};
pub use noise::{DepthNoise, KinectNoise};
pub use planeloc::trajectory::{Drift, StampedPose, drifting_odometry};
pub use presets::WorldKind;
pub use render::{RenderedView, render};
pub use simulator::{SensorConfig, SimRgbdFrame, SimStereoFrame, Simulator};
pub use trajectory::TrajectorySpec;
pub use world::{PlanarSurface, World};

/// Errors of the simulator: unknown names, with the valid choices.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SimError {
    /// A world preset name that does not exist.
    #[error("unknown world `{name}`; valid worlds: {valid}")]
    UnknownWorld {
        /// The name asked for.
        name: String,
        /// Comma-separated valid names.
        valid: String,
    },
    /// A trajectory name the world does not have.
    #[error("world `{world}` has no trajectory `{name}`; valid trajectories: {valid}")]
    UnknownTrajectory {
        /// The world.
        world: String,
        /// The name asked for.
        name: String,
        /// Comma-separated valid names.
        valid: String,
    },
    /// A sensor setting that cannot be simulated.
    #[error("invalid sensor configuration: {0}")]
    InvalidSensor(String),
}
