//! ROS 2 recordings in MCAP (`ros2 bag record -s mcap`): an RGB-D camera's colour and depth
//! image topics, its `CameraInfo`, and the camera's poses, read as a dataset
//! ([`BagDataset`], the same accessors as [`crate::TumDataset`]); localization answers
//! written back as `geometry_msgs/PoseWithCovarianceStamped` ([`PoseWriter`]).
//!
//! Reading:
//! - Messages must be CDR-encoded ROS 2 messages (see [`msgs`] for the image encodings).
//!   Chunks may be uncompressed, zstd or lz4 (the `mcap` crate's readers).
//! - [`BagDataset::open`] reads the file once: every topic's type and message count, image
//!   time stamps (`header.stamp`, the sensor's time, not the recording's `log_time`), camera
//!   infos, poses and transforms. Topics not given in [`BagTopics`] are found when the bag has
//!   exactly one of the kind: one colour image topic, one depth image topic (told apart by
//!   the first message's encoding), one `CameraInfo` (or the one in the colour topic's
//!   namespace), one `PoseStamped`. Poses can instead come from TF: the `PARENT → CHILD`
//!   transforms of `/tf`, followed down `/tf_static` from `CHILD` to the colour images'
//!   `frame_id`, so a robot's `map → base_link` gives the optical frame's pose.
//! - Frames are colour images associated with depth images by nearest stamp within 0.02 s,
//!   as the TUM reader does; ground truth is interpolated at the colour stamp by
//!   [`pose_at`](crate::trajectory::pose_at). Depth must be registered to the colour camera
//!   (same size; ROS drivers publish it as `aligned_depth_to_color` or `depth_registered`).
//! - [`BagDataset::frame`] decodes images on demand with a forward cursor over the file, so
//!   memory holds a few messages, not the recording: frames read in increasing order (map
//!   building, localization windows) cost one more pass over the file; going back restarts
//!   the cursor.
//!
//! Deliberate difference from a ROS node: the `CameraInfo` distortion is not applied (the
//! images are used as rectified); [`BagDataset::warnings`] says so when it is not zero.

mod cdr;
mod msgs;

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use planeloc::{PinholeCamera, Pose, RgbdFrame};

use self::msgs::{Pixels, names};
use crate::IoError;
use crate::associate::{MAX_TIME_DIFFERENCE, associate};
use crate::trajectory::{StampedPose, pose_at};

pub use self::writer::PoseWriter;

mod writer;

/// The topics a dataset is read from; `None` fields are found in the bag (module doc).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct BagTopics {
    /// Colour images (`sensor_msgs/Image` or `CompressedImage`).
    pub colour: Option<String>,
    /// Depth images registered to the colour camera.
    pub depth: Option<String>,
    /// The colour camera's `sensor_msgs/CameraInfo`.
    pub camera_info: Option<String>,
    /// Camera poses as `geometry_msgs/PoseStamped`.
    pub pose: Option<String>,
    /// Camera poses from TF: the `(parent, child)` frames of `/tf` transforms.
    pub pose_tf: Option<(String, String)>,
}

/// One topic of a bag, as [`list_topics`] and `planeloc inspect` show it.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicInfo {
    /// Topic name.
    pub topic: String,
    /// Message type (`pkg/msg/Type`).
    pub type_name: String,
    /// Number of messages.
    pub messages: u64,
    /// The first image's encoding (`Image`) or format (`CompressedImage`).
    pub image_encoding: Option<String>,
    /// The first message's `header.frame_id`, for message types this reader decodes.
    pub frame_id: Option<String>,
}

/// Every topic and TF edge of the bag at `path`.
pub fn list_topics(path: &Path) -> Result<(Vec<TopicInfo>, Vec<TfEdge>), IoError> {
    let scan = Scan::read(path)?;
    Ok((scan.topic_infos(), scan.tf_edges()))
}

/// A `parent → child` transform of `/tf` or `/tf_static`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TfEdge {
    /// Parent frame.
    pub parent: String,
    /// Child frame.
    pub child: String,
    /// Number of transforms (1 for a static one).
    pub transforms: usize,
    /// Whether it came from `/tf_static`.
    pub is_static: bool,
}

/// What one pass over the file found.
#[derive(Debug, Default)]
struct Scan {
    topics: BTreeMap<String, TopicScan>,
    /// `(parent, child)` → dynamic transforms, by time.
    tf: BTreeMap<(String, String), Vec<StampedPose>>,
    /// child → (parent, `t_parent_child`).
    tf_static: BTreeMap<String, (String, Pose)>,
}

#[derive(Debug, Default)]
struct TopicScan {
    type_name: String,
    messages: u64,
    image_encoding: Option<String>,
    frame_id: Option<String>,
    /// Image stamps with each message's ordinal on the topic.
    stamps: Vec<(f64, u64)>,
    camera_info: Option<msgs::CameraInfo>,
    poses: Vec<StampedPose>,
}

/// An MCAP error as this crate's error.
fn mcap_error(path: &Path, e: mcap::McapError) -> IoError {
    IoError::invalid(path, format!("not a readable MCAP file: {e}"))
}

/// Opens the file and streams its messages in file order.
fn messages(path: &Path) -> Result<mcap::io::MessageReader<BufReader<File>>, IoError> {
    let file = File::open(path).map_err(|e| IoError::os(path, "open", e))?;
    Ok(mcap::io::MessageReader::new(BufReader::new(file)))
}

impl Scan {
    fn read(path: &Path) -> Result<Self, IoError> {
        let mut scan = Self::default();
        for message in messages(path)? {
            let message = message.map_err(|e| mcap_error(path, e))?;
            let channel = &message.channel;
            let type_name = channel
                .schema
                .as_ref()
                .map(|s| msgs::canonical_type(&s.name))
                .unwrap_or_default();
            let topic = scan.topics.entry(channel.topic.clone()).or_default();
            let ordinal = topic.messages;
            topic.messages += 1;
            topic.type_name.clone_from(&type_name);
            if channel.message_encoding != "cdr" {
                continue;
            }
            let bad = |e: String| {
                IoError::invalid(
                    path,
                    format!(
                        "message {ordinal} of topic {} ({type_name}): {e}",
                        channel.topic
                    ),
                )
            };
            let data = &message.data;
            match type_name.as_str() {
                names::IMAGE | names::COMPRESSED_IMAGE => {
                    let (header, encoding) =
                        msgs::read_image_header(&type_name, data).map_err(bad)?;
                    topic.image_encoding.get_or_insert(encoding);
                    topic.frame_id.get_or_insert(header.frame_id);
                    topic.stamps.push((header.stamp, ordinal));
                }
                names::CAMERA_INFO if topic.camera_info.is_none() => {
                    let header = msgs::read_header(data).map_err(bad)?;
                    topic.frame_id = Some(header.frame_id);
                    topic.camera_info = Some(msgs::read_camera_info(data).map_err(bad)?);
                }
                names::POSE_STAMPED => {
                    let (header, t_world_cam) = msgs::read_pose_stamped(data).map_err(bad)?;
                    topic.frame_id.get_or_insert(header.frame_id);
                    topic.poses.push(StampedPose {
                        timestamp: header.stamp,
                        t_world_cam,
                    });
                }
                names::TF => {
                    let is_static = channel.topic == "/tf_static";
                    for t in msgs::read_tf(data).map_err(bad)? {
                        let parent = t.header.frame_id;
                        if is_static {
                            scan.tf_static
                                .insert(t.child_frame_id, (parent, t.t_parent_child));
                        } else {
                            scan.tf.entry((parent, t.child_frame_id)).or_default().push(
                                StampedPose {
                                    timestamp: t.header.stamp,
                                    t_world_cam: t.t_parent_child,
                                },
                            );
                        }
                    }
                }
                _ => {}
            }
        }
        for poses in scan
            .tf
            .values_mut()
            .chain(scan.topics.values_mut().map(|t| &mut t.poses))
        {
            poses.sort_by(|a, b| a.timestamp.total_cmp(&b.timestamp));
        }
        Ok(scan)
    }

    fn topic_infos(&self) -> Vec<TopicInfo> {
        self.topics
            .iter()
            .map(|(topic, t)| TopicInfo {
                topic: topic.clone(),
                type_name: t.type_name.clone(),
                messages: t.messages,
                image_encoding: t.image_encoding.clone(),
                frame_id: t.frame_id.clone(),
            })
            .collect()
    }

    fn tf_edges(&self) -> Vec<TfEdge> {
        let dynamic = self.tf.iter().map(|((parent, child), poses)| TfEdge {
            parent: parent.clone(),
            child: child.clone(),
            transforms: poses.len(),
            is_static: false,
        });
        let fixed = self.tf_static.iter().map(|(child, (parent, _))| TfEdge {
            parent: parent.clone(),
            child: child.clone(),
            transforms: 1,
            is_static: true,
        });
        dynamic.chain(fixed).collect()
    }

    /// Topics of the image types whose first image is (or is not) depth.
    fn image_topics(&self, depth: bool) -> Vec<&str> {
        self.topics
            .iter()
            .filter(|(_, t)| {
                t.image_encoding
                    .as_deref()
                    .is_some_and(|e| msgs::is_depth_encoding(e) == depth)
            })
            .map(|(name, _)| name.as_str())
            .collect()
    }

    fn topics_of(&self, type_name: &str) -> Vec<&str> {
        self.topics
            .iter()
            .filter(|(_, t)| t.type_name == type_name)
            .map(|(name, _)| name.as_str())
            .collect()
    }

    /// `t_child_frame` following `/tf_static` from `frame` up to `child`.
    fn static_chain(&self, child: &str, frame: &str) -> Option<Pose> {
        let mut t_up_frame = Pose::identity();
        let mut at = frame;
        for _ in 0..=self.tf_static.len() {
            if at == child {
                return Some(t_up_frame);
            }
            let (parent, t_parent_at) = self.tf_static.get(at)?;
            t_up_frame = t_parent_at * t_up_frame;
            at = parent;
        }
        None
    }
}

/// The topic the user named (checked to be among `candidates`) or the only candidate.
fn choose<'a>(
    path: &Path,
    scan: &'a Scan,
    named: Option<&'a str>,
    candidates: &[&'a str],
    what: &str,
    flag: &str,
) -> Result<&'a str, IoError> {
    if let Some(topic) = named {
        return if candidates.contains(&topic) {
            Ok(topic)
        } else {
            let found = scan
                .topics
                .get(topic)
                .map_or("is not in the bag".to_string(), |t| {
                    format!("holds {} messages", t.type_name)
                });
            Err(IoError::invalid(
                path,
                format!(
                    "{flag} {topic}: the topic {found}; expected {what} (candidates: {})",
                    list(candidates)
                ),
            ))
        };
    }
    match candidates {
        [one] => Ok(one),
        [] => Err(IoError::invalid(
            path,
            format!("the bag has no {what} topic (see `planeloc inspect`)"),
        )),
        many => Err(IoError::invalid(
            path,
            format!(
                "the bag has {} {what} topics ({}); choose one with {flag}",
                many.len(),
                list(many)
            ),
        )),
    }
}

fn list(topics: &[&str]) -> String {
    if topics.is_empty() {
        "none".to_string()
    } else {
        topics.join(", ")
    }
}

/// One associated frame: the ordinals of its colour and depth messages on their topics.
#[derive(Debug, Clone)]
struct BagFrame {
    timestamp: f64,
    colour: u64,
    depth: u64,
    groundtruth: Option<Pose>,
}

/// The chosen topics of an opened bag.
#[derive(Debug, Clone)]
struct Streams {
    colour: String,
    colour_type: String,
    depth: String,
    depth_type: String,
}

/// An MCAP recording opened as an RGB-D dataset (module doc).
#[derive(Debug)]
pub struct BagDataset {
    path: PathBuf,
    camera: PinholeCamera,
    frames: Vec<BagFrame>,
    streams: Streams,
    pose_source: Option<String>,
    warnings: Vec<String>,
    cursor: Mutex<Option<Box<Cursor>>>,
}

impl BagDataset {
    /// Reads the bag's topics and associates its frames (module doc); images are decoded only
    /// by [`frame`](Self::frame).
    pub fn open(path: &Path, topics: &BagTopics) -> Result<Self, IoError> {
        let scan = Scan::read(path)?;
        let colour = choose(
            path,
            &scan,
            topics.colour.as_deref(),
            &scan.image_topics(false),
            "colour image",
            "--colour-topic",
        )?;
        let depth = choose(
            path,
            &scan,
            topics.depth.as_deref(),
            &scan.image_topics(true),
            "depth image",
            "--depth-topic",
        )?;
        let (camera, mut warnings) = camera_of(path, &scan, topics, colour)?;
        let (poses, pose_source) = poses_of(path, &scan, topics, colour)?;
        let stamps = |topic: &str| {
            let mut s = scan.topics[topic].stamps.clone();
            s.sort_by(|a, b| a.0.total_cmp(&b.0));
            s
        };
        let (colour_stamps, depth_stamps) = (stamps(colour), stamps(depth));
        let times = |s: &[(f64, u64)]| s.iter().map(|p| p.0).collect::<Vec<_>>();
        let pairs = associate(
            &times(&colour_stamps),
            &times(&depth_stamps),
            MAX_TIME_DIFFERENCE,
        );
        if pairs.is_empty() {
            return Err(IoError::invalid(
                path,
                format!(
                    "none of the {} images of {colour} has a depth image on {depth} ({} images) within {MAX_TIME_DIFFERENCE} s",
                    colour_stamps.len(),
                    depth_stamps.len()
                ),
            ));
        }
        let frames: Vec<BagFrame> = pairs
            .iter()
            .map(|&(i, j)| BagFrame {
                timestamp: colour_stamps[i].0,
                colour: colour_stamps[i].1,
                depth: depth_stamps[j].1,
                groundtruth: poses.as_ref().and_then(|p| pose_at(p, colour_stamps[i].0)),
            })
            .collect();
        if poses.is_some() && frames.iter().all(|f| f.groundtruth.is_none()) {
            warnings.push(format!(
                "no frame has a pose from {}: its stamps do not overlap the images'",
                pose_source.as_deref().unwrap_or_default()
            ));
        }
        let type_of = |topic: &str| scan.topics[topic].type_name.clone();
        Ok(Self {
            path: path.to_path_buf(),
            camera,
            frames,
            streams: Streams {
                colour: colour.to_string(),
                colour_type: type_of(colour),
                depth: depth.to_string(),
                depth_type: type_of(depth),
            },
            pose_source,
            warnings,
            cursor: Mutex::new(None),
        })
    }

    /// The bag file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Number of associated frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether there are no frames (never true for an opened bag).
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// The colour camera's intrinsics from its `CameraInfo`.
    pub fn camera(&self) -> &PinholeCamera {
        &self.camera
    }

    /// The colour and depth topics read.
    pub fn image_topics(&self) -> (&str, &str) {
        (&self.streams.colour, &self.streams.depth)
    }

    /// Where the poses come from (a topic or a TF edge), `None` without poses.
    pub fn pose_source(&self) -> Option<&str> {
        self.pose_source.as_deref()
    }

    /// What the user should know about how the bag is read (ignored distortion, poses that
    /// cover no frame).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Time stamp of frame `i` (its colour image's `header.stamp`), `None` past the end.
    pub fn timestamp(&self, i: usize) -> Option<f64> {
        self.frames.get(i).map(|f| f.timestamp)
    }

    /// Ground-truth camera-to-world pose of frame `i`, if the bag's poses cover it.
    pub fn groundtruth(&self, i: usize) -> Option<Pose> {
        self.frames.get(i).and_then(|f| f.groundtruth)
    }

    /// Ground truth of every frame, or an error naming the first frame without one.
    pub fn require_groundtruth(&self) -> Result<Vec<StampedPose>, IoError> {
        let source = self.pose_source.as_deref().ok_or_else(|| {
            IoError::invalid(
                &self.path,
                "ground truth is required for this task, but the bag has no pose topic; \
                 name one with --pose-topic or --pose-tf PARENT CHILD",
            )
        })?;
        self.frames
            .iter()
            .map(|f| {
                f.groundtruth
                    .map(|t_world_cam| StampedPose {
                        timestamp: f.timestamp,
                        t_world_cam,
                    })
                    .ok_or_else(|| {
                        IoError::invalid(
                            &self.path,
                            format!(
                                "ground truth is required, but frame {} has no pose on {source}",
                                f.timestamp
                            ),
                        )
                    })
            })
            .collect()
    }

    /// Decodes frame `i`: its colour and depth messages, checked against the camera's size.
    pub fn frame(&self, i: usize) -> Result<RgbdFrame, IoError> {
        let frame = self.frames.get(i).ok_or_else(|| IoError::FrameIndex {
            path: self.path.clone(),
            index: i,
            len: self.frames.len(),
        })?;
        let (colour, depth) = {
            let mut cursor = self
                .cursor
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            let wanted = [frame.colour, frame.depth];
            if cursor.as_ref().is_none_or(|c| c.has_passed(wanted)) {
                *cursor = Some(Box::new(Cursor::start(self)?));
            }
            let Some(cursor) = cursor.as_mut() else {
                unreachable!("the cursor was just started");
            };
            cursor.fetch(self, i, wanted)?
        };
        let decode = |stream: usize, bytes: &[u8]| {
            let (topic, type_name, ordinal) = match stream {
                COLOUR => (
                    &self.streams.colour,
                    &self.streams.colour_type,
                    frame.colour,
                ),
                _ => (&self.streams.depth, &self.streams.depth_type, frame.depth),
            };
            msgs::read_image(type_name, bytes)
                .map(|(_, p)| p)
                .map_err(|e| {
                    IoError::invalid(&self.path, format!("message {ordinal} of {topic}: {e}"))
                })
        };
        let (Pixels::Colour(rgb), Pixels::Depth(depth)) =
            (decode(COLOUR, &colour)?, decode(DEPTH, &depth)?)
        else {
            return Err(IoError::invalid(
                &self.path,
                format!(
                    "frame {i}: expected colour on {} and depth on {}, but the messages' encodings say otherwise",
                    self.streams.colour, self.streams.depth
                ),
            ));
        };
        let (w, h) = (self.camera.width, self.camera.height);
        for (size, topic) in [
            ((rgb.width, rgb.height), &self.streams.colour),
            ((depth.width, depth.height), &self.streams.depth),
        ] {
            if size != (w, h) {
                return Err(IoError::invalid(
                    &self.path,
                    format!(
                        "frame {i}: {topic} image is {}×{}, but the camera info says {w}×{h}; \
                         expected depth registered to the colour camera",
                        size.0, size.1
                    ),
                ));
            }
        }
        Ok(RgbdFrame {
            timestamp: frame.timestamp,
            camera: self.camera,
            rgb,
            depth,
        })
    }
}

const COLOUR: usize = 0;
const DEPTH: usize = 1;

/// The camera of `colour` from the named `CameraInfo`, the only one, or the one in the colour
/// topic's namespace; with warnings about what is ignored.
fn camera_of(
    path: &Path,
    scan: &Scan,
    topics: &BagTopics,
    colour: &str,
) -> Result<(PinholeCamera, Vec<String>), IoError> {
    let infos = scan.topics_of(names::CAMERA_INFO);
    let namespace = colour.rsplit_once('/').map_or("", |(ns, _)| ns);
    let beside: Vec<&str> = infos
        .iter()
        .copied()
        .filter(|t| t.rsplit_once('/').is_some_and(|(ns, _)| ns == namespace))
        .collect();
    let candidates = if topics.camera_info.is_none() && beside.len() == 1 {
        &beside
    } else {
        &infos
    };
    let topic = choose(
        path,
        scan,
        topics.camera_info.as_deref(),
        candidates,
        "camera info",
        "--camera-info-topic",
    )?;
    let Some(info) = &scan.topics[topic].camera_info else {
        return Err(IoError::invalid(path, format!("{topic} has no messages")));
    };
    let [fx, _, cx, _, fy, cy, ..] = info.k;
    let camera = PinholeCamera {
        fx,
        fy,
        cx,
        cy,
        width: info.width,
        height: info.height,
    };
    if ![fx, fy, cx, cy].iter().all(|v| v.is_finite()) || fx <= 0.0 || fy <= 0.0 {
        return Err(IoError::invalid(
            path,
            format!(
                "{topic}: camera matrix K = {:?}, expected positive focal lengths",
                info.k
            ),
        ));
    }
    if info.width == 0
        || info.height == 0
        || info.width > crate::MAX_IMAGE_SIDE
        || info.height > crate::MAX_IMAGE_SIDE
    {
        return Err(IoError::invalid(
            path,
            format!(
                "{topic}: image size {}×{} is not a camera's",
                info.width, info.height
            ),
        ));
    }
    let mut warnings = Vec::new();
    if info.d.iter().any(|&c| c != 0.0) {
        warnings.push(format!(
            "{topic}: {} distortion {:?} is ignored; the images are used as if rectified",
            info.distortion_model, info.d
        ));
    }
    Ok((camera, warnings))
}

/// The camera's poses and a description of their source, `None` when the bag has none.
fn poses_of(
    path: &Path,
    scan: &Scan,
    topics: &BagTopics,
    colour: &str,
) -> Result<(Option<Vec<StampedPose>>, Option<String>), IoError> {
    if let Some((parent, child)) = &topics.pose_tf {
        let Some(poses) = scan.tf.get(&(parent.clone(), child.clone())) else {
            let edges: Vec<String> = scan.tf.keys().map(|(p, c)| format!("{p} → {c}")).collect();
            return Err(IoError::invalid(
                path,
                format!(
                    "--pose-tf {parent} {child}: /tf has no such transform (it has: {})",
                    if edges.is_empty() {
                        "none".to_string()
                    } else {
                        edges.join(", ")
                    }
                ),
            ));
        };
        let image_frame = scan.topics[colour].frame_id.clone().unwrap_or_default();
        let t_child_cam = scan.static_chain(child, &image_frame).ok_or_else(|| {
            IoError::invalid(
                path,
                format!(
                    "--pose-tf {parent} {child}: the colour images are in frame `{image_frame}`, \
                     which /tf_static does not connect to `{child}`"
                ),
            )
        })?;
        let poses = poses
            .iter()
            .map(|p| StampedPose {
                timestamp: p.timestamp,
                t_world_cam: p.t_world_cam * t_child_cam,
            })
            .collect();
        return Ok((Some(poses), Some(format!("TF {parent} → {child}"))));
    }
    let candidates = scan.topics_of(names::POSE_STAMPED);
    if topics.pose.is_none() && candidates.is_empty() {
        return Ok((None, None));
    }
    let topic = choose(
        path,
        scan,
        topics.pose.as_deref(),
        &candidates,
        "geometry_msgs/PoseStamped",
        "--pose-topic",
    )?;
    Ok((
        Some(scan.topics[topic].poses.clone()),
        Some(topic.to_string()),
    ))
}

/// A forward pass over the file that hands out the colour and depth messages of frames read
/// in increasing order, keeping the few messages read ahead of the frame being asked.
struct Cursor {
    messages: mcap::io::MessageReader<BufReader<File>>,
    /// Messages seen so far on the colour and depth topics.
    seen: [u64; 2],
    /// Read-ahead messages by (stream, ordinal).
    pending: BTreeMap<(usize, u64), Vec<u8>>,
    /// The last frame each message of a stream is used by.
    last_use: [HashMap<u64, usize>; 2],
}

impl std::fmt::Debug for Cursor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Cursor")
            .field("seen", &self.seen)
            .field("pending", &self.pending.len())
            .finish()
    }
}

impl Cursor {
    fn start(bag: &BagDataset) -> Result<Self, IoError> {
        let mut last_use = [HashMap::new(), HashMap::new()];
        for (i, f) in bag.frames.iter().enumerate() {
            last_use[COLOUR].insert(f.colour, i);
            last_use[DEPTH].insert(f.depth, i);
        }
        Ok(Self {
            messages: messages(&bag.path)?,
            seen: [0; 2],
            pending: BTreeMap::new(),
            last_use,
        })
    }

    /// Whether a wanted message was read and dropped already (the cursor must restart).
    fn has_passed(&self, wanted: [u64; 2]) -> bool {
        (0..2).any(|s| wanted[s] < self.seen[s] && !self.pending.contains_key(&(s, wanted[s])))
    }

    /// The colour and depth messages of frame `i` (ordinals `wanted`).
    fn fetch(
        &mut self,
        bag: &BagDataset,
        i: usize,
        wanted: [u64; 2],
    ) -> Result<(Vec<u8>, Vec<u8>), IoError> {
        let last_use = &self.last_use;
        self.pending
            .retain(|&(s, ordinal), _| last_use[s].get(&ordinal).is_some_and(|&f| f >= i));
        while (0..2).any(|s| !self.pending.contains_key(&(s, wanted[s]))) {
            let Some(message) = self.messages.next() else {
                return Err(IoError::invalid(
                    &bag.path,
                    format!(
                        "frame {i}: the file ended before its images (was it changed while read?)"
                    ),
                ));
            };
            let message = message.map_err(|e| mcap_error(&bag.path, e))?;
            let topic = &message.channel.topic;
            let stream = if *topic == bag.streams.colour {
                COLOUR
            } else if *topic == bag.streams.depth {
                DEPTH
            } else {
                continue;
            };
            let ordinal = self.seen[stream];
            self.seen[stream] += 1;
            if self.last_use[stream].get(&ordinal).is_some_and(|&f| f >= i) {
                self.pending
                    .insert((stream, ordinal), message.data.into_owned());
            }
        }
        let mut take = |s: usize| {
            let key = (s, wanted[s]);
            let last = self.last_use[s].get(&wanted[s]).copied().unwrap_or(i);
            let data = if last > i {
                self.pending.get(&key).cloned()
            } else {
                self.pending.remove(&key)
            };
            data.unwrap_or_default()
        };
        Ok((take(COLOUR), take(DEPTH)))
    }
}

#[cfg(test)]
mod tests {
    use super::cdr::CdrWriter;
    use super::*;
    use std::io::Cursor as Bytes;

    fn header(w: &mut CdrWriter, stamp: f64, frame: &str) {
        w.i32(stamp.floor() as i32);
        w.u32(((stamp - stamp.floor()) * 1e9).round() as u32);
        w.string(frame);
    }

    /// A `w`×1 image message whose pixels are `value`.
    fn image(stamp: f64, encoding: &str, width: u32, pixel: &[u8]) -> Vec<u8> {
        let mut w = CdrWriter::new();
        header(&mut w, stamp, "cam");
        w.u32(1);
        w.u32(width);
        w.string(encoding);
        w.u8(0);
        w.u32(width * pixel.len() as u32);
        w.bytes(&pixel.repeat(width as usize));
        w.finish()
    }

    fn camera_info(width: u32) -> Vec<u8> {
        let mut w = CdrWriter::new();
        header(&mut w, 0.0, "cam");
        w.u32(1);
        w.u32(width);
        w.string("plumb_bob");
        w.u32(1);
        w.f64(0.1);
        for v in [500.0, 0.0, 2.0, 0.0, 500.0, 0.5, 0.0, 0.0, 1.0] {
            w.f64(v);
        }
        w.finish()
    }

    fn pose(stamp: f64, x: f64) -> Vec<u8> {
        let mut w = CdrWriter::new();
        header(&mut w, stamp, "world");
        for v in [x, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0] {
            w.f64(v);
        }
        w.finish()
    }

    /// A bag of `frames` colour/depth pairs 0.1 s apart (depth 1 ms later, 1000 + frame mm),
    /// a camera info and poses, written with the `mcap` crate, plus `extra` messages.
    fn bag(frames: u32, extra: &[(&str, &str, Vec<u8>)]) -> Vec<u8> {
        let mut writer = mcap::Writer::new(Bytes::new(Vec::new())).expect("writer");
        let mut channels = HashMap::new();
        let mut write = |topic: &str, type_name: &str, t: f64, data: &[u8]| {
            let id = *channels.entry(topic.to_string()).or_insert_with(|| {
                let schema = writer
                    .add_schema(type_name, "ros2msg", b"")
                    .expect("schema");
                writer
                    .add_channel(schema, topic, "cdr", &BTreeMap::new())
                    .expect("channel")
            });
            let nanos = (t * 1e9) as u64;
            let header = mcap::records::MessageHeader {
                channel_id: id,
                sequence: 0,
                log_time: nanos,
                publish_time: nanos,
            };
            writer.write_to_known_channel(&header, data).expect("write");
        };
        write("/info", names::CAMERA_INFO, 0.0, &camera_info(4));
        for i in 0..frames {
            let t = 1.0 + 0.1 * f64::from(i);
            write(
                "/rgb",
                names::IMAGE,
                t,
                &image(t, "rgb8", 4, &[i as u8, 0, 0]),
            );
            let mm = (1000 + i as u16).to_le_bytes();
            write(
                "/depth",
                names::IMAGE,
                t + 0.001,
                &image(t + 0.001, "16UC1", 4, &mm),
            );
            write("/pose", names::POSE_STAMPED, t, &pose(t, f64::from(i)));
        }
        for (topic, type_name, data) in extra {
            write(topic, type_name, 9.0, data);
        }
        writer.finish().expect("finish");
        writer.into_inner().into_inner()
    }

    fn write_temp(name: &str, bytes: &[u8]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("planeloc-rosbag-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join(name);
        std::fs::write(&path, bytes).expect("write");
        path
    }

    #[test]
    fn frames_pair_by_stamp_and_decode_in_any_order() {
        let path = write_temp("pairs.mcap", &bag(5, &[]));
        let bag = BagDataset::open(&path, &BagTopics::default()).expect("opens");
        assert_eq!(bag.len(), 5);
        assert_eq!(bag.image_topics(), ("/rgb", "/depth"));
        assert_eq!(bag.pose_source(), Some("/pose"));
        assert!(
            bag.warnings()[0].contains("distortion"),
            "{:?}",
            bag.warnings()
        );
        let x = |i| bag.groundtruth(i).map(|p| p.translation.x);
        assert_eq!((x(0), x(3)), (Some(0.0), Some(3.0)));
        // forward, then back (the cursor restarts), then the same frame again
        for i in [1, 3, 0, 0, 4] {
            let frame = bag.frame(i).expect("decodes");
            assert_eq!(frame.rgb.data[0], [i as u8, 0, 0]);
            assert_eq!(frame.depth.data[0], (1000.0 + i as f64) as f32 / 1000.0);
        }
    }

    #[test]
    fn ambiguous_topics_ask_for_a_flag_and_named_ones_are_checked() {
        let second_rgb = image(9.0, "bgr8", 4, &[0, 0, 0]);
        let path = write_temp("two.mcap", &bag(2, &[("/rgb2", names::IMAGE, second_rgb)]));
        let e = BagDataset::open(&path, &BagTopics::default()).expect_err("ambiguous");
        assert!(
            e.to_string()
                .contains("2 colour image topics (/rgb, /rgb2); choose one with --colour-topic"),
            "{e}"
        );
        let topics = BagTopics {
            colour: Some("/rgb".into()),
            ..BagTopics::default()
        };
        assert_eq!(BagDataset::open(&path, &topics).expect("named").len(), 2);
        let topics = BagTopics {
            colour: Some("/pose".into()),
            ..BagTopics::default()
        };
        let e = BagDataset::open(&path, &topics).expect_err("wrong type");
        assert!(
            e.to_string()
                .contains("holds geometry_msgs/msg/PoseStamped messages"),
            "{e}"
        );
    }

    #[test]
    fn damaged_bags_are_errors_that_name_the_file() {
        let bytes = bag(3, &[]);
        let truncated = write_temp("cut.mcap", &bytes[..bytes.len() / 2]);
        let e = BagDataset::open(&truncated, &BagTopics::default()).expect_err("truncated");
        assert!(
            e.to_string().contains("cut.mcap: not a readable MCAP file"),
            "{e}"
        );
        // a colour image of 4 pixels with 2 bytes each, paired with a good depth image
        let short = image(9.0, "rgb8", 4, &[1, 2]);
        let depth = image(9.0, "16UC1", 4, &[0, 1]);
        let extra = [
            ("/rgb", names::IMAGE, short),
            ("/depth", names::IMAGE, depth),
        ];
        let bad = write_temp("bad.mcap", &bag(1, &extra));
        let bag = BagDataset::open(&bad, &BagTopics::default()).expect("opens");
        assert_eq!(bag.len(), 2);
        assert!(bag.frame(0).is_ok());
        let e = bag.frame(1).expect_err("short colour data");
        assert!(
            e.to_string()
                .contains("message 1 of /rgb: 4×1 pixels of 3 bytes"),
            "{e}"
        );
        let garbage = write_temp("garbage.mcap", b"not an mcap file at all");
        assert!(BagDataset::open(&garbage, &BagTopics::default()).is_err());
    }
}
