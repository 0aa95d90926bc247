//! The writer core shared by the TUM RGB-D and stereo layouts: a staged output folder,
//! per-stream image lists (`rgb.txt`, `left.txt`, …: `timestamp path` lines), ground truth and
//! odometry trajectories, committed all at once.
//!
//! Timestamps are rounded to [`TIMESTAMP_DECIMALS`](crate::trajectory::TIMESTAMP_DECIMALS)
//! decimals for file names and lists; frames must come in strictly increasing order after
//! that rounding, so that no two frames share a file name.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use planeloc::Image;

use crate::IoError;
use crate::atomic::StagedDir;
use crate::images::{check_size, encode_u16_png};
use crate::trajectory::{StampedPose, format_timestamp, format_tum, read_tum};

/// The odometry trajectory `odometry.txt` of a dataset folder, `None` if there is none.
pub(crate) fn read_odometry(dir: &Path) -> Result<Option<Vec<StampedPose>>, IoError> {
    let path = dir.join("odometry.txt");
    if path.exists() {
        read_tum(&path).map(Some)
    } else {
        Ok(None)
    }
}

/// A timestamp in whole microseconds, the key of every written file.
pub(crate) type Micros = i64;

/// One image stream: a subfolder and the list file naming its images.
#[derive(Debug)]
struct Stream {
    name: &'static str,
    entries: BTreeMap<Micros, String>,
}

/// A dataset folder being written.
#[derive(Debug)]
pub(crate) struct SequenceWriter {
    staged: StagedDir,
    streams: Vec<Stream>,
    frames: BTreeSet<Micros>,
    groundtruth: Vec<StampedPose>,
    odometry: Option<String>,
}

impl SequenceWriter {
    /// Starts a folder whose image streams are `streams` (e.g. `["rgb", "depth"]`).
    pub(crate) fn create(dir: &Path, streams: &[&'static str]) -> Result<Self, IoError> {
        let staged = StagedDir::create(dir)?;
        Ok(Self {
            staged,
            streams: streams
                .iter()
                .map(|&name| Stream {
                    name,
                    entries: BTreeMap::new(),
                })
                .collect(),
            frames: BTreeSet::new(),
            groundtruth: Vec::new(),
            odometry: None,
        })
    }

    /// An error about the output folder.
    pub(crate) fn invalid(&self, message: impl Into<String>) -> IoError {
        IoError::invalid(self.staged.destination(), message)
    }

    /// The timestamp in microseconds, checked to be finite and non-negative.
    fn micros(&self, timestamp: f64) -> Result<Micros, IoError> {
        if timestamp.is_finite() && timestamp >= 0.0 {
            Ok((timestamp * 1e6).round() as Micros)
        } else {
            Err(self.invalid(format!(
                "timestamp {timestamp} is not a finite, non-negative number"
            )))
        }
    }

    /// Registers a new frame with its ground-truth pose; its timestamp must come after the
    /// previous frame's. Returns the key for [`add_image`](Self::add_image).
    pub(crate) fn begin_frame(
        &mut self,
        timestamp: f64,
        t_world_cam: &planeloc::Pose,
    ) -> Result<Micros, IoError> {
        let key = self.micros(timestamp)?;
        if let Some(&last) = self.frames.last()
            && key <= last
        {
            return Err(self.invalid(format!(
                "frame at {} does not come after the previous frame at {}; expected strictly increasing timestamps (at 1 µs resolution)",
                format_timestamp(timestamp),
                format_timestamp(last as f64 * 1e-6)
            )));
        }
        self.frames.insert(key);
        self.groundtruth.push(StampedPose {
            timestamp: key as f64 * 1e-6,
            t_world_cam: *t_world_cam,
        });
        Ok(key)
    }

    /// The key of an already added frame at `timestamp`, for per-frame extras like labels.
    pub(crate) fn existing_frame(&self, timestamp: f64) -> Result<Micros, IoError> {
        let key = self.micros(timestamp)?;
        if self.frames.contains(&key) {
            Ok(key)
        } else {
            Err(self.invalid(format!(
                "no frame was added at {}; add the frame before its labels",
                format_timestamp(timestamp)
            )))
        }
    }

    /// Writes `<stream>/<timestamp>.png` and lists it in `<stream>.txt`.
    pub(crate) fn add_image(
        &mut self,
        stream: &'static str,
        key: Micros,
        png: &[u8],
    ) -> Result<(), IoError> {
        let stamp = format_timestamp(key as f64 * 1e-6);
        let relative = format!("{stream}/{stamp}.png");
        let destination = self.staged.destination().to_path_buf();
        let entry = self
            .streams
            .iter_mut()
            .find(|s| s.name == stream)
            .ok_or_else(|| {
                IoError::invalid(&destination, format!("unknown image stream `{stream}`"))
            })?;
        if entry.entries.contains_key(&key) {
            return Err(IoError::invalid(
                &destination,
                format!("{relative} was already written"),
            ));
        }
        if entry.entries.is_empty() {
            self.staged.create_subdir(stream)?;
        }
        self.staged.write_file(&relative, png)?;
        entry.entries.insert(key, format!("{stamp} {relative}\n"));
        Ok(())
    }

    /// Writes the ground-truth plane labels of the already added frame at `timestamp` as
    /// `labels/<ts>.png` (16-bit; 0 = no planar surface, else the plane id), listed in
    /// `labels.txt`; the image must be `width`×`height`. The stream `labels` must have been
    /// declared at [`create`](Self::create).
    pub(crate) fn add_labels(
        &mut self,
        timestamp: f64,
        labels: &Image<u16>,
        (width, height): (u32, u32),
    ) -> Result<(), IoError> {
        let path = self.final_path("labels");
        check_size(labels, width, height, &path, "the writer's camera")?;
        let png = encode_u16_png(labels, &path)?;
        let key = self.existing_frame(timestamp)?;
        self.add_image("labels", key, &png)
    }

    /// Destination path of `relative` once committed, for error messages.
    pub(crate) fn final_path(&self, relative: &str) -> std::path::PathBuf {
        self.staged.destination().join(relative)
    }

    /// Records the odometry trajectory (`odometry.txt`).
    pub(crate) fn set_odometry(&mut self, poses: &[StampedPose]) -> Result<(), IoError> {
        self.odometry = Some(format_tum(poses, &self.final_path("odometry.txt"))?);
        Ok(())
    }

    /// Writes lists, trajectories and `extra` files, then publishes the folder.
    pub(crate) fn finish(self, extra: &[(&str, String)]) -> Result<(), IoError> {
        if self.frames.is_empty() {
            return Err(self.invalid("no frames were added; a dataset needs at least one"));
        }
        for stream in self.streams.iter().filter(|s| !s.entries.is_empty()) {
            let mut text = format!("# timestamp filename ({} images)\n", stream.name);
            text.extend(stream.entries.values().map(String::as_str));
            self.staged
                .write_file(&format!("{}.txt", stream.name), text.as_bytes())?;
        }
        let groundtruth = format_tum(&self.groundtruth, &self.final_path("groundtruth.txt"))?;
        self.staged
            .write_file("groundtruth.txt", groundtruth.as_bytes())?;
        if let Some(odometry) = &self.odometry {
            self.staged
                .write_file("odometry.txt", odometry.as_bytes())?;
        }
        for (name, text) in extra {
            self.staged.write_file(name, text.as_bytes())?;
        }
        self.staged.commit()
    }
}
