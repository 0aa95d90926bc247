//! Localization answers as a ROS 2 bag: one `geometry_msgs/PoseWithCovarianceStamped` per
//! answered query on one topic, stamped with the query's time.
//!
//! Covariance: the localizer's is over the right perturbation `T exp(ξ)`, `ξ = (υ, ω)` in the
//! camera frame (see `planeloc::localize::refine`); ROS reads (x, y, z, rotation about X, Y,
//! Z) in the message's frame, the map's. To first order `δt = R υ` and the map-frame rotation
//! error is `R ω`, so the message holds `J Σ Jᵀ` with `J = diag(R, R)`.

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::{Path, PathBuf};

use nalgebra::Matrix6;
use planeloc::Pose;

use super::msgs::{self, names};
use crate::IoError;

/// Collects answers into an MCAP file's bytes ([`into_bytes`](Self::into_bytes)).
pub struct PoseWriter {
    path: PathBuf,
    topic: String,
    frame_id: String,
    writer: mcap::Writer<Cursor<Vec<u8>>>,
    channel: u16,
    sequence: u32,
}

impl std::fmt::Debug for PoseWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PoseWriter")
            .field("path", &self.path)
            .field("topic", &self.topic)
            .field("messages", &self.sequence)
            .finish()
    }
}

impl PoseWriter {
    /// A writer of `topic` whose poses are in `frame_id` (the map's frame), for the file
    /// `path` (named in errors; the caller writes the bytes).
    pub fn create(path: &Path, topic: &str, frame_id: &str) -> Result<Self, IoError> {
        let error = |e: mcap::McapError| IoError::invalid(path, format!("cannot write MCAP: {e}"));
        let mut writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library("planeloc")
            .create(Cursor::new(Vec::new()))
            .map_err(error)?;
        let schema = writer
            .add_schema(
                names::POSE_WITH_COVARIANCE_STAMPED,
                "ros2msg",
                msgs::POSE_WITH_COVARIANCE_STAMPED_SCHEMA.as_bytes(),
            )
            .map_err(error)?;
        let channel = writer
            .add_channel(schema, topic, "cdr", &BTreeMap::new())
            .map_err(error)?;
        Ok(Self {
            path: path.to_path_buf(),
            topic: topic.to_string(),
            frame_id: frame_id.to_string(),
            writer,
            channel,
            sequence: 0,
        })
    }

    /// Adds the answer `t_map_cam` at `stamp` (seconds) with the localizer's covariance
    /// (module doc).
    pub fn add(
        &mut self,
        stamp: f64,
        t_map_cam: &Pose,
        covariance: &Matrix6<f64>,
    ) -> Result<(), IoError> {
        if !(stamp.is_finite() && stamp >= 0.0 && stamp < f64::from(i32::MAX)) {
            return Err(IoError::invalid(
                &self.path,
                format!("time stamp {stamp} is not a ROS time (non-negative seconds below 2³¹)"),
            ));
        }
        let rotation = t_map_cam.rotation.to_rotation_matrix().into_inner();
        let mut jacobian = Matrix6::zeros();
        jacobian.fixed_view_mut::<3, 3>(0, 0).copy_from(&rotation);
        jacobian.fixed_view_mut::<3, 3>(3, 3).copy_from(&rotation);
        let in_map = jacobian * covariance * jacobian.transpose();
        // nalgebra stores columns; the message wants rows (the matrix is symmetric anyway)
        let mut row_major = [0.0; 36];
        for (k, v) in row_major.iter_mut().enumerate() {
            *v = in_map[(k / 6, k % 6)];
        }
        let data = msgs::write_pose_with_covariance(stamp, &self.frame_id, t_map_cam, &row_major);
        let nanos = (stamp * 1e9).round() as u64;
        let header = mcap::records::MessageHeader {
            channel_id: self.channel,
            sequence: self.sequence,
            log_time: nanos,
            publish_time: nanos,
        };
        self.writer
            .write_to_known_channel(&header, &data)
            .map_err(|e| IoError::invalid(&self.path, format!("cannot write MCAP: {e}")))?;
        self.sequence += 1;
        Ok(())
    }

    /// The finished file.
    pub fn into_bytes(mut self) -> Result<Vec<u8>, IoError> {
        self.writer
            .finish()
            .map_err(|e| IoError::invalid(&self.path, format!("cannot write MCAP: {e}")))?;
        Ok(self.writer.into_inner().into_inner())
    }
}
