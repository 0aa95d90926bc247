//! The frame source of `planeloc map build` and `planeloc localize`: a dataset opened in its
//! layout ([`Dataset`], which tells the layouts apart), and the planar segments of each of its
//! frames:
//! - RGB-D (TUM, PUT, ROS 2 bags): segments from [`extract_rgbd`] ([RAS19] §3.1);
//! - stereo (`stereo.yaml`, SceneNet Stereo / TERRINet): segments from [`extract_stereo`]
//!   ([RAL22] §III-C, [ACC22] eq. 5–6);
//! - detections: a Stereo Plane R-CNN export ([`DetectionDataset`], `--detections DIR`, one
//!   sub-folder per frame) next to the image dataset that gives the camera, the time stamps,
//!   the poses and the left image for the colour histogram: segments from
//!   [`segments_from_detections`] ([ACC22] §IV).
//!
//! Choices: the export holds neither intrinsics nor poses, so it is never a dataset on its own;
//! its sub-folders (in name order) pair with the image dataset's frames by index, and the two
//! counts must agree. Stereo and detection sources default to the PlaneLoc2 view map
//! ([ACC22]), RGB-D to PlaneLoc ([RAS19]).
//!
//! With a learned descriptor model (`--descriptor-model` or `extract.descriptor_model`), every
//! segment of any source gets the model's descriptor of its mask in the frame's colour (left)
//! image ([`planeloc::learned`]).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use planeloc::extract::detections::segments_from_detections;
use planeloc::extract::extract_rgbd;
use planeloc::extract::stereo_segments::extract_stereo;
use planeloc::learned::model::DescriptorModel;
use planeloc::segment::Segment;
use planeloc::{Config, PinholeCamera, Pose};
use planeloc_io::StampedPose;
use planeloc_io::dataset::{Dataset, Frame, Layout};
use planeloc_io::detections::DetectionDataset;
use planeloc_io::rosbag::{BagDataset, BagTopics};

use super::args::Method;

/// The dataset argument of `map build`, `localize` and `calibrate`, and how to read it.
#[derive(Debug, Args)]
pub(crate) struct DatasetArgs {
    /// Dataset: a folder (TUM RGB-D rgb.txt, PUT rgb/ + depth/, stereo.yaml, SceneNet Stereo /
    /// TERRINet frames/color_left/) or a ROS 2 bag (.mcap).
    pub(crate) dataset: PathBuf,
    /// What the segments come from (default: the dataset's layout; `detections` with
    /// `--detections`).
    #[arg(long, value_enum)]
    pub(crate) source: Option<SourceKind>,
    /// Stereo Plane R-CNN export of the dataset's frames (one sub-folder per frame).
    #[arg(long)]
    pub(crate) detections: Option<PathBuf>,
    /// Learned descriptor model (`planeloc descriptor train`) that describes every segment
    /// (default: `extract.descriptor_model` of the configuration).
    #[arg(long)]
    pub(crate) descriptor_model: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) bag: BagArgs,
}

/// The topics of a ROS 2 bag; each is found in the bag when it has only one of its kind
/// (`planeloc inspect BAG` lists them).
#[derive(Debug, Clone, Default, Args)]
#[command(next_help_heading = "ROS 2 bags (.mcap)")]
pub(crate) struct BagArgs {
    /// Colour image topic (sensor_msgs/Image or CompressedImage).
    #[arg(long)]
    colour_topic: Option<String>,
    /// Depth image topic registered to the colour camera (16UC1 mm, 32FC1 m, compressedDepth).
    #[arg(long)]
    depth_topic: Option<String>,
    /// The colour camera's sensor_msgs/CameraInfo topic.
    #[arg(long)]
    camera_info_topic: Option<String>,
    /// Camera poses as geometry_msgs/PoseStamped (the colour optical frame in the world).
    #[arg(long, conflicts_with = "pose_tf")]
    pose_topic: Option<String>,
    /// Camera poses from the /tf transforms PARENT → CHILD, followed down /tf_static to the
    /// colour images' frame.
    #[arg(long, num_args = 2, value_names = ["PARENT", "CHILD"])]
    pose_tf: Option<Vec<String>>,
}

impl BagArgs {
    /// The topics to read.
    pub(crate) fn topics(&self) -> BagTopics {
        BagTopics {
            colour: self.colour_topic.clone(),
            depth: self.depth_topic.clone(),
            camera_info: self.camera_info_topic.clone(),
            pose: self.pose_topic.clone(),
            pose_tf: match self.pose_tf.as_deref() {
                Some([parent, child]) => Some((parent.clone(), child.clone())),
                _ => None,
            },
        }
    }
}

/// What the segments are built from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum SourceKind {
    /// RGB-D frames (TUM or PUT layout).
    Rgbd,
    /// Rectified stereo pairs (`stereo.yaml` or SceneNet Stereo / TERRINet layout).
    Stereo,
    /// Exported planar detections (`--detections DIR`) of the dataset's frames.
    Detections,
}

/// A dataset opened for mapping or localization.
#[derive(Debug)]
pub(crate) struct FrameSource {
    images: Dataset,
    detections: Option<DetectionDataset>,
    model: Option<DescriptorModel>,
}

impl FrameSource {
    /// Opens `dataset` as `source` (default: by its layout, detections when `detections` is
    /// given).
    pub(crate) fn open(args: &DatasetArgs) -> Result<Self> {
        let (dataset, detections) = (args.dataset.as_path(), args.detections.as_deref());
        let layout = Layout::detect(dataset)?;
        let kind = args
            .source
            .unwrap_or(match (detections, layout.is_stereo()) {
                (Some(_), _) => SourceKind::Detections,
                (None, false) => SourceKind::Rgbd,
                (None, true) => SourceKind::Stereo,
            });
        check_kind(dataset, layout, kind)?;
        let images = Dataset::open(dataset, &args.bag.topics())
            .with_context(|| format!("opening the dataset {}", dataset.display()))?;
        if let Dataset::Bag(bag) = &images {
            for warning in bag.warnings() {
                eprintln!("warning: {warning}");
            }
        }
        let detections = match (kind, detections) {
            (SourceKind::Detections, Some(dir)) => Some(open_detections(dir, &images)?),
            (SourceKind::Detections, None) => {
                bail!("--source detections needs the export folder: --detections DIR")
            }
            (_, Some(_)) => bail!("--detections is only read with --source detections"),
            (_, None) => None,
        };
        Ok(Self {
            images,
            detections,
            model: None,
        })
    }

    /// This source with the learned descriptor model of `args` or, without one, of
    /// `config.extract.descriptor_model`; every segment it extracts then carries the model's
    /// descriptor (replacing an exported detection's).
    pub(crate) fn with_descriptor_model(
        mut self,
        args: &DatasetArgs,
        config: &Config,
    ) -> Result<Self> {
        let path = args
            .descriptor_model
            .clone()
            .or_else(|| config.extract.descriptor_model.as_ref().map(PathBuf::from));
        self.model = path.as_deref().map(read_descriptor_model).transpose()?;
        Ok(self)
    }

    /// The mapping pipeline of this kind of input when none is asked for.
    pub(crate) fn default_method(&self) -> Method {
        if self.images.is_stereo() || self.detections.is_some() {
            Method::Planeloc2
        } else {
            Method::Planeloc
        }
    }

    /// The ROS 2 bag, if the dataset is one.
    pub(crate) fn bag(&self) -> Option<&BagDataset> {
        match &self.images {
            Dataset::Bag(d) => Some(d),
            _ => None,
        }
    }

    /// The dataset folder (or bag file).
    pub(crate) fn dir(&self) -> &Path {
        self.images.path()
    }

    /// Number of frames.
    pub(crate) fn len(&self) -> usize {
        self.images.len()
    }

    /// The (left) camera the segments are expressed in.
    pub(crate) fn camera(&self) -> PinholeCamera {
        self.images.camera()
    }

    /// Time stamp of frame `i`.
    pub(crate) fn timestamp(&self, i: usize) -> Option<f64> {
        self.images.timestamp(i)
    }

    /// Ground-truth pose of frame `i` (of the left camera for stereo).
    pub(crate) fn groundtruth(&self, i: usize) -> Option<Pose> {
        self.images.groundtruth(i)
    }

    /// Ground truth of every frame, or an error naming the first frame without one.
    pub(crate) fn require_groundtruth(&self) -> Result<Vec<StampedPose>> {
        Ok(self.images.require_groundtruth()?)
    }

    /// The dataset's own odometry (`odometry.txt`), `None` if it has none.
    pub(crate) fn odometry(&self) -> Result<Option<Vec<StampedPose>>> {
        Ok(self.images.odometry()?)
    }

    /// The planar segments of frame `i`, or `None` after `warn` was told why the frame is
    /// skipped (a missing or unreadable image, a frame of another size, a frame the extractor
    /// rejects): one bad frame of a real recording never stops a run.
    pub(crate) fn segments_or_skip(
        &self,
        i: usize,
        config: &Config,
        warn: impl FnOnce(String),
    ) -> Option<Vec<Segment>> {
        match self.segments(i, config) {
            Ok(segments) => Some(segments),
            Err(e) => {
                warn(format!("warning: frame {i} skipped: {e:#}"));
                None
            }
        }
    }

    /// The planar segments of frame `i` in its camera's frame.
    pub(crate) fn segments(&self, i: usize, config: &Config) -> Result<Vec<Segment>> {
        let context = || format!("{}: extracting segments of frame {i}", self.dir().display());
        let (mut segments, colour) = if let Some(detections) = &self.detections {
            let mut frame = detections.frame(i)?;
            let colour = self.images.frame(i)?.colour();
            frame.rgb = Some(colour);
            let segments = segments_from_detections(&frame, config)
                .into_iter()
                .map(|d| d.segment)
                .collect();
            (segments, frame.rgb)
        } else {
            match self.images.frame(i)? {
                Frame::Rgbd(frame) => {
                    let segments = extract_rgbd(&frame, &config.extract)
                        .with_context(context)?
                        .segments;
                    (segments, Some(frame.rgb))
                }
                Frame::Stereo(frame) => {
                    let segments = extract_stereo(&frame, &config.extract, &config.stereo)
                        .with_context(context)?
                        .segments
                        .into_iter()
                        .map(|s| s.segment)
                        .collect();
                    (segments, Some(frame.left))
                }
            }
        };
        if let (Some(model), Some(colour)) = (&self.model, &colour) {
            for segment in &mut segments {
                segment.descriptor = model.describe_segment(colour, segment);
            }
        }
        Ok(segments)
    }
}

/// The descriptor model file at `path`.
pub(crate) fn read_descriptor_model(path: &Path) -> Result<DescriptorModel> {
    let bytes = std::fs::read(path)
        .with_context(|| format!("reading the descriptor model {}", path.display()))?;
    DescriptorModel::from_bytes(&bytes)
        .with_context(|| format!("{}: not a usable descriptor model", path.display()))
}

/// Refuses a `--source` that the layout cannot give.
fn check_kind(dataset: &Path, layout: Layout, kind: SourceKind) -> Result<()> {
    match (kind, layout.is_stereo()) {
        (SourceKind::Rgbd, true) => bail!(
            "{}: --source rgbd expects an RGB-D dataset (TUM rgb.txt, PUT rgb/ + depth/, or a \
             ROS 2 bag), but this is a {} dataset; use --source stereo",
            dataset.display(),
            layout.name()
        ),
        (SourceKind::Stereo, false) if layout != Layout::DetectionExport => bail!(
            "{}: --source stereo expects stereo.yaml or frames/color_left/, but this is a {} \
             dataset; use --source rgbd",
            dataset.display(),
            layout.name()
        ),
        _ => Ok(()),
    }
}

/// Opens the detection export for `images`' camera and checks that it pairs frame by frame.
fn open_detections(dir: &Path, images: &Dataset) -> Result<DetectionDataset> {
    let detections = DetectionDataset::open(dir, images.camera())
        .with_context(|| format!("opening the detection export {}", dir.display()))?;
    if detections.len() != images.len() {
        bail!(
            "{}: {} frame folders, but the image dataset has {} frames; expected one \
             export folder per frame, in frame order",
            dir.display(),
            detections.len(),
            images.len()
        );
    }
    Ok(detections)
}
