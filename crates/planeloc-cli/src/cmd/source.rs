//! The frame source of `planeloc map build` and `planeloc localize`: a dataset folder opened in
//! its layout, and the planar segments of each of its frames.
//!
//! Layouts, detected from the folder (or forced with `--source`):
//! - TUM RGB-D (`rgb.txt`): segments from [`extract_rgbd`] ([RAS19] §3.1);
//! - PUT RGB-D (`rgb/` and `depth/` paired by index, no `rgb.txt`; [`PutDataset`], its
//!   `vo.txt` is the dataset's odometry): segments from [`extract_rgbd`];
//! - stereo: this project's `stereo.yaml` layout ([`StereoDataset`], written by
//!   `planeloc sim --stereo`) or a SceneNet Stereo / TERRINet scene (`frames/color_left/`,
//!   [`ScenenetDataset`]): segments from [`extract_stereo`] ([RAL22] §III-C, [ACC22] eq. 5–6);
//! - detections: a Stereo Plane R-CNN export ([`DetectionDataset`], `--detections DIR`, one
//!   sub-folder per frame) next to the image dataset that gives the camera, the time stamps,
//!   the poses and the left image for the colour histogram: segments from
//!   [`segments_from_detections`] ([ACC22] §IV).
//!
//! Choices: the export holds neither intrinsics nor poses, so it is never a dataset on its own;
//! its sub-folders (in name order) pair with the image dataset's frames by index, and the two
//! counts must agree. Stereo and detection sources default to the PlaneLoc2 view map
//! ([ACC22]), RGB-D to PlaneLoc ([RAS19]).

use std::path::Path;

use anyhow::{Context, Result, bail};
use clap::ValueEnum;
use planeloc::extract::detections::segments_from_detections;
use planeloc::extract::extract_rgbd;
use planeloc::extract::stereo_segments::extract_stereo;
use planeloc::segment::Segment;
use planeloc::{Config, PinholeCamera, Pose, RgbImage};
use planeloc_io::detections::DetectionDataset;
use planeloc_io::{
    PutDataset, ScenenetDataset, StampedPose, StereoDataset, StereoSequence, TumDataset,
};

use super::args::Method;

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

/// The folder layouts this module recognises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Layout {
    Tum,
    Put,
    Stereo,
    Scenenet,
    DetectionExport,
}

/// Recognises the layout of `dir` from the files it holds.
fn detect_layout(dir: &Path) -> Result<Layout> {
    if !dir.is_dir() {
        bail!("{}: not a dataset folder", dir.display());
    }
    let layout = if dir.join("rgb.txt").is_file() {
        Layout::Tum
    } else if dir.join("rgb").is_dir() && dir.join("depth").is_dir() {
        Layout::Put
    } else if dir.join("stereo.yaml").is_file() {
        Layout::Stereo
    } else if dir.join("frames/color_left").is_dir() || dir.join("scenes").is_dir() {
        Layout::Scenenet
    } else if first_subfolder_has(dir, "planes.npy") {
        Layout::DetectionExport
    } else {
        bail!(
            "{}: unknown dataset layout: expected rgb.txt (TUM RGB-D), rgb/ and depth/ (PUT \
             RGB-D), stereo.yaml (stereo sequence from `planeloc sim --stereo`) or \
             frames/color_left/ (SceneNet Stereo / TERRINet scene)",
            dir.display()
        );
    };
    Ok(layout)
}

/// Whether the first sub-folder (by name) of `dir` holds `file`.
fn first_subfolder_has(dir: &Path, file: &str) -> bool {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return false;
    };
    let mut folders: Vec<_> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    folders.sort();
    folders.first().is_some_and(|f| f.join(file).is_file())
}

/// The images of a dataset.
#[derive(Debug)]
enum Images {
    Rgbd(TumDataset),
    Put(PutDataset),
    Stereo(Box<dyn StereoSequence>),
}

/// A dataset opened for mapping or localization.
#[derive(Debug)]
pub(crate) struct FrameSource {
    images: Images,
    detections: Option<DetectionDataset>,
}

impl FrameSource {
    /// Opens `dataset` as `source` (default: by its layout, detections when `detections` is
    /// given).
    pub(crate) fn open(
        dataset: &Path,
        source: Option<SourceKind>,
        detections: Option<&Path>,
    ) -> Result<Self> {
        let layout = detect_layout(dataset)?;
        if layout == Layout::DetectionExport {
            bail!(
                "{}: this is a detection export, which holds neither camera intrinsics nor \
                 poses; pass the image dataset it was computed from and the export as \
                 --detections {}",
                dataset.display(),
                dataset.display()
            );
        }
        let kind = source.unwrap_or(match (detections, layout) {
            (Some(_), _) => SourceKind::Detections,
            (None, Layout::Tum | Layout::Put) => SourceKind::Rgbd,
            (None, _) => SourceKind::Stereo,
        });
        let images = open_images(dataset, layout, kind)?;
        let detections = match (kind, detections) {
            (SourceKind::Detections, Some(dir)) => Some(open_detections(dir, &images)?),
            (SourceKind::Detections, None) => {
                bail!("--source detections needs the export folder: --detections DIR")
            }
            (_, Some(_)) => bail!("--detections is only read with --source detections"),
            (_, None) => None,
        };
        Ok(Self { images, detections })
    }

    /// The mapping pipeline of this kind of input when none is asked for.
    pub(crate) fn default_method(&self) -> Method {
        match (&self.images, &self.detections) {
            (Images::Rgbd(_) | Images::Put(_), None) => Method::Planeloc,
            _ => Method::Planeloc2,
        }
    }

    /// The dataset folder.
    pub(crate) fn dir(&self) -> &Path {
        match &self.images {
            Images::Rgbd(d) => d.dir(),
            Images::Put(d) => d.dir(),
            Images::Stereo(d) => d.dir(),
        }
    }

    /// Number of frames.
    pub(crate) fn len(&self) -> usize {
        match &self.images {
            Images::Rgbd(d) => d.len(),
            Images::Put(d) => d.len(),
            Images::Stereo(d) => d.len(),
        }
    }

    /// The (left) camera the segments are expressed in.
    pub(crate) fn camera(&self) -> PinholeCamera {
        match &self.images {
            Images::Rgbd(d) => *d.camera(),
            Images::Put(d) => *d.camera(),
            Images::Stereo(d) => d.rig().camera,
        }
    }

    /// Time stamp of frame `i`.
    pub(crate) fn timestamp(&self, i: usize) -> Option<f64> {
        match &self.images {
            Images::Rgbd(d) => d.timestamp(i),
            Images::Put(d) => d.timestamp(i),
            Images::Stereo(d) => d.timestamp(i),
        }
    }

    /// Ground-truth pose of frame `i` (of the left camera for stereo).
    pub(crate) fn groundtruth(&self, i: usize) -> Option<Pose> {
        match &self.images {
            Images::Rgbd(d) => d.groundtruth(i),
            Images::Put(d) => d.groundtruth(i),
            Images::Stereo(d) => d.groundtruth(i),
        }
    }

    /// Ground truth of every frame, or an error naming the first frame without one.
    pub(crate) fn require_groundtruth(&self) -> Result<Vec<StampedPose>> {
        Ok(match &self.images {
            Images::Rgbd(d) => d.require_groundtruth()?,
            Images::Put(d) => d.require_groundtruth()?,
            Images::Stereo(d) => d.require_groundtruth()?,
        })
    }

    /// The dataset's own odometry (`odometry.txt`), `None` if it has none.
    pub(crate) fn odometry(&self) -> Result<Option<Vec<StampedPose>>> {
        Ok(match &self.images {
            Images::Rgbd(d) => d.odometry()?,
            Images::Put(d) => d.odometry_trajectory(),
            Images::Stereo(d) => d.odometry()?,
        })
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
        match (&self.images, &self.detections) {
            (images, Some(detections)) => {
                let mut frame = detections.frame(i)?;
                frame.rgb = Some(left_image(images, i)?);
                Ok(segments_from_detections(&frame, config)
                    .into_iter()
                    .map(|d| d.segment)
                    .collect())
            }
            (Images::Rgbd(d), None) => Ok(extract_rgbd(&d.frame(i)?, &config.extract)
                .with_context(context)?
                .segments),
            (Images::Put(d), None) => Ok(extract_rgbd(&d.frame(i)?, &config.extract)
                .with_context(context)?
                .segments),
            (Images::Stereo(d), None) => {
                let frame = d.frame(i)?;
                Ok(extract_stereo(&frame, &config.extract, &config.stereo)
                    .with_context(context)?
                    .segments
                    .into_iter()
                    .map(|s| s.segment)
                    .collect())
            }
        }
    }
}

/// Opens the image dataset of `layout` for `kind`, refusing layouts that cannot give it.
fn open_images(dataset: &Path, layout: Layout, kind: SourceKind) -> Result<Images> {
    let context = || format!("opening the dataset {}", dataset.display());
    Ok(match (kind, layout) {
        (SourceKind::Rgbd | SourceKind::Detections, Layout::Tum) => {
            Images::Rgbd(TumDataset::open(dataset).with_context(context)?)
        }
        (SourceKind::Rgbd | SourceKind::Detections, Layout::Put) => {
            Images::Put(PutDataset::open(dataset).with_context(context)?)
        }
        (SourceKind::Stereo | SourceKind::Detections, Layout::Stereo) => Images::Stereo(Box::new(
            StereoDataset::open(dataset).with_context(context)?,
        )),
        (SourceKind::Stereo | SourceKind::Detections, Layout::Scenenet) => Images::Stereo(
            Box::new(ScenenetDataset::open(dataset).with_context(context)?),
        ),
        (SourceKind::Rgbd, _) => bail!(
            "{}: --source rgbd expects the TUM RGB-D layout (rgb.txt, depth.txt) or the PUT \
             layout (rgb/, depth/), but this folder is a stereo dataset; use --source stereo",
            dataset.display()
        ),
        (SourceKind::Stereo, _) => bail!(
            "{}: --source stereo expects stereo.yaml or frames/color_left/, but this folder is \
             a {} RGB-D dataset; use --source rgbd",
            dataset.display(),
            if layout == Layout::Put { "PUT" } else { "TUM" }
        ),
        (SourceKind::Detections, Layout::DetectionExport) => {
            bail!(
                "{}: a detection export is not an image dataset",
                dataset.display()
            )
        }
    })
}

/// Opens the detection export for `images`' camera and checks that it pairs frame by frame.
fn open_detections(dir: &Path, images: &Images) -> Result<DetectionDataset> {
    let (camera, frames) = match images {
        Images::Rgbd(d) => (*d.camera(), d.len()),
        Images::Put(d) => (*d.camera(), d.len()),
        Images::Stereo(d) => (d.rig().camera, d.len()),
    };
    let detections = DetectionDataset::open(dir, camera)
        .with_context(|| format!("opening the detection export {}", dir.display()))?;
    if detections.len() != frames {
        bail!(
            "{}: {} frame folders, but the image dataset has {frames} frames; expected one \
             export folder per frame, in frame order",
            dir.display(),
            detections.len()
        );
    }
    Ok(detections)
}

/// The (left) colour image of frame `i`.
fn left_image(images: &Images, i: usize) -> Result<RgbImage> {
    Ok(match images {
        Images::Rgbd(d) => d.frame(i)?.rgb,
        Images::Put(d) => d.frame(i)?.rgb,
        Images::Stereo(d) => d.frame(i)?.left,
    })
}
