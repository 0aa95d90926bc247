//! The ROS 2 messages a bag's camera and poses arrive in, decoded from CDR
//! ([`super::cdr`]), and the one message [`super::PoseWriter`] writes.
//!
//! Images become this crate's types: colour `rgb8`, `bgr8`, `rgba8`, `bgra8`, `mono8`; depth
//! `16UC1` / `mono16` in millimetres or `32FC1` in metres, as ROS drivers publish;
//! `CompressedImage` as JPEG or PNG, and `compressedDepth` (a 12-byte header, then a 16-bit
//! PNG in millimetres, the `compressed_depth_image_transport` layout).

use nalgebra::{Quaternion, Translation3, UnitQuaternion};
use planeloc::{DepthImage, Image, Pose, RgbImage};

use super::cdr::{CdrReader, CdrResult, CdrWriter};

/// ROS message type names, as MCAP schemas name them (`pkg/msg/Type`).
pub(crate) mod names {
    pub(crate) const IMAGE: &str = "sensor_msgs/msg/Image";
    pub(crate) const COMPRESSED_IMAGE: &str = "sensor_msgs/msg/CompressedImage";
    pub(crate) const CAMERA_INFO: &str = "sensor_msgs/msg/CameraInfo";
    pub(crate) const POSE_STAMPED: &str = "geometry_msgs/msg/PoseStamped";
    pub(crate) const TF: &str = "tf2_msgs/msg/TFMessage";
    pub(crate) const POSE_WITH_COVARIANCE_STAMPED: &str =
        "geometry_msgs/msg/PoseWithCovarianceStamped";
}

/// `pkg/msg/Type` for both spellings ROS tools use (`pkg/Type` is ROS 1's and older bags').
pub(crate) fn canonical_type(name: &str) -> String {
    match name.split('/').collect::<Vec<_>>()[..] {
        [package, kind] => format!("{package}/msg/{kind}"),
        _ => name.to_string(),
    }
}

/// `std_msgs/Header`: the sensor time stamp and the frame the data is in.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Header {
    /// Seconds since the epoch (`stamp.sec + stamp.nanosec · 1e-9`).
    pub(crate) stamp: f64,
    pub(crate) frame_id: String,
}

fn header(r: &mut CdrReader<'_>) -> CdrResult<Header> {
    let sec = r.i32("header.stamp.sec")?;
    let nanosec = r.u32("header.stamp.nanosec")?;
    Ok(Header {
        stamp: f64::from(sec) + f64::from(nanosec) * 1e-9,
        frame_id: r.string("header.frame_id")?,
    })
}

/// The header alone, which every message this module reads starts with.
pub(crate) fn read_header(bytes: &[u8]) -> CdrResult<Header> {
    header(&mut CdrReader::new(bytes)?)
}

fn pose(r: &mut CdrReader<'_>) -> CdrResult<Pose> {
    let [x, y, z] = r.f64_array::<3>("position")?;
    let [qx, qy, qz, qw] = r.f64_array::<4>("orientation")?;
    transform(x, y, z, Quaternion::new(qw, qx, qy, qz))
}

/// A rigid transform from a translation and a quaternion that must be unit within 1e-3 (as
/// the TUM trajectory reader demands) and finite.
fn transform(x: f64, y: f64, z: f64, q: Quaternion<f64>) -> CdrResult<Pose> {
    let norm = q.norm();
    if ![x, y, z, norm].iter().all(|v| v.is_finite()) || (norm - 1.0).abs() > 1e-3 {
        return Err(format!(
            "pose ({x}, {y}, {z}) with quaternion norm {norm}, expected finite values and a unit quaternion"
        ));
    }
    Ok(Pose::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_quaternion(q),
    ))
}

/// `geometry_msgs/PoseStamped`.
pub(crate) fn read_pose_stamped(bytes: &[u8]) -> CdrResult<(Header, Pose)> {
    let mut r = CdrReader::new(bytes)?;
    Ok((header(&mut r)?, pose(&mut r)?))
}

/// One `geometry_msgs/TransformStamped`: `t_parent_child` at a time.
#[derive(Debug, Clone)]
pub(crate) struct Transform {
    pub(crate) header: Header,
    pub(crate) child_frame_id: String,
    pub(crate) t_parent_child: Pose,
}

/// `tf2_msgs/TFMessage`.
pub(crate) fn read_tf(bytes: &[u8]) -> CdrResult<Vec<Transform>> {
    let mut r = CdrReader::new(bytes)?;
    let n = r.u32("transforms")?;
    (0..n)
        .map(|_| {
            let header = header(&mut r)?;
            let child_frame_id = r.string("child_frame_id")?;
            Ok(Transform {
                header,
                child_frame_id,
                t_parent_child: pose(&mut r)?,
            })
        })
        .collect()
}

/// The intrinsics of `sensor_msgs/CameraInfo`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CameraInfo {
    pub(crate) width: u32,
    pub(crate) height: u32,
    pub(crate) distortion_model: String,
    pub(crate) d: Vec<f64>,
    /// Row-major 3×3 camera matrix.
    pub(crate) k: [f64; 9],
}

pub(crate) fn read_camera_info(bytes: &[u8]) -> CdrResult<CameraInfo> {
    let mut r = CdrReader::new(bytes)?;
    header(&mut r)?;
    let height = r.u32("height")?;
    let width = r.u32("width")?;
    let distortion_model = r.string("distortion_model")?;
    let d = r.f64_seq("d")?;
    let k = r.f64_array::<9>("k")?;
    Ok(CameraInfo {
        width,
        height,
        distortion_model,
        d,
        k,
    })
}

/// A decoded image message of either kind.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Pixels {
    Colour(RgbImage),
    /// Depth in metres.
    Depth(DepthImage),
}

/// Whether `encoding` (of `sensor_msgs/Image`) or `format` (of `CompressedImage`) is depth.
pub(crate) fn is_depth_encoding(encoding: &str) -> bool {
    let e = encoding.to_ascii_lowercase();
    e.starts_with("16uc1")
        || e.starts_with("32fc1")
        || e.starts_with("mono16")
        || e.contains("compresseddepth")
}

/// The header and the encoding (`Image`) or format (`CompressedImage`) of an image message,
/// without decoding its pixels.
pub(crate) fn read_image_header(type_name: &str, bytes: &[u8]) -> CdrResult<(Header, String)> {
    let mut r = CdrReader::new(bytes)?;
    let header = header(&mut r)?;
    if type_name != names::COMPRESSED_IMAGE {
        r.u32("height")?;
        r.u32("width")?;
    }
    Ok((header, r.string("encoding")?))
}

/// `sensor_msgs/Image` or `sensor_msgs/CompressedImage` (by `type_name`), decoded.
pub(crate) fn read_image(type_name: &str, bytes: &[u8]) -> CdrResult<(Header, Pixels)> {
    let mut r = CdrReader::new(bytes)?;
    let header = header(&mut r)?;
    let pixels = if type_name == names::COMPRESSED_IMAGE {
        let format = r.string("format")?;
        decode_compressed(&format, r.bytes("data")?)?
    } else {
        let height = r.u32("height")?;
        let width = r.u32("width")?;
        let encoding = r.string("encoding")?;
        let big_endian = r.u8("is_bigendian")? != 0;
        let step = r.u32("step")? as usize;
        let data = r.bytes("data")?;
        let raw = Raw {
            width,
            height,
            step,
            big_endian,
            data,
        };
        decode_raw(&encoding, &raw)?
    };
    Ok((header, pixels))
}

/// The pixel rows of a `sensor_msgs/Image`.
struct Raw<'a> {
    width: u32,
    height: u32,
    step: usize,
    big_endian: bool,
    data: &'a [u8],
}

impl Raw<'_> {
    /// Each pixel's `n` bytes, row by row, after checking that the rows fit in `data`.
    fn pixels<T>(&self, n: usize, f: impl Fn(&[u8]) -> T) -> CdrResult<Image<T>> {
        let (w, h) = (self.width as usize, self.height as usize);
        if self.width > crate::MAX_IMAGE_SIDE || self.height > crate::MAX_IMAGE_SIDE {
            return Err(format!("image of {w}×{h} pixels, larger than any camera"));
        }
        let row = w * n;
        let needed = (h.max(1) - 1) * self.step + row;
        if self.step < row || (h > 0 && self.data.len() < needed) {
            return Err(format!(
                "{w}×{h} pixels of {n} bytes with a row step of {} need {needed} bytes, the message holds {}",
                self.step,
                self.data.len()
            ));
        }
        let data = (0..h)
            .flat_map(|y| self.data[y * self.step..y * self.step + row].chunks_exact(n))
            .map(f)
            .collect();
        Ok(Image {
            width: self.width,
            height: self.height,
            data,
        })
    }

    fn bytes<const N: usize>(&self, b: &[u8]) -> [u8; N] {
        let mut v = [0; N];
        v.copy_from_slice(b);
        if self.big_endian {
            v.reverse();
        }
        v
    }
}

fn decode_raw(encoding: &str, raw: &Raw<'_>) -> CdrResult<Pixels> {
    let colour = |n, order: [usize; 3]| {
        raw.pixels(n, |p| [p[order[0]], p[order[1]], p[order[2]]])
            .map(Pixels::Colour)
    };
    match encoding.to_ascii_lowercase().as_str() {
        "rgb8" => colour(3, [0, 1, 2]),
        "bgr8" => colour(3, [2, 1, 0]),
        "rgba8" => colour(4, [0, 1, 2]),
        "bgra8" => colour(4, [2, 1, 0]),
        "mono8" | "8uc1" => colour(1, [0, 0, 0]),
        "16uc1" | "mono16" => raw
            .pixels(2, |p| millimetres(u16::from_le_bytes(raw.bytes(p))))
            .map(Pixels::Depth),
        "32fc1" => raw
            .pixels(4, |p| f32::from_le_bytes(raw.bytes(p)))
            .map(|d| Pixels::Depth(valid_depth(d))),
        other => Err(format!(
            "image encoding `{other}`, expected rgb8, bgr8, rgba8, bgra8 or mono8 (colour), 16UC1/mono16 (depth in mm) or 32FC1 (depth in m)"
        )),
    }
}

/// A 16-bit depth reading in millimetres, in metres (0 = no reading).
fn millimetres(v: u16) -> f32 {
    (f64::from(v) / 1000.0) as f32
}

/// Metres with NaN, infinite and negative readings turned into 0 = no reading.
fn valid_depth(mut depth: DepthImage) -> DepthImage {
    for z in &mut depth.data {
        if !(z.is_finite() && *z > 0.0) {
            *z = 0.0;
        }
    }
    depth
}

/// Bytes before the PNG in a `compressedDepth` message (`ConfigHeader`: format, two floats).
const COMPRESSED_DEPTH_HEADER: usize = 12;

fn decode_compressed(format: &str, data: &[u8]) -> CdrResult<Pixels> {
    let depth = format.to_ascii_lowercase().contains("compresseddepth");
    let payload = if depth {
        if !format.to_ascii_lowercase().starts_with("16uc1") {
            return Err(format!(
                "compressedDepth format `{format}`, only 16UC1 (millimetres) is read; 32FC1 \
                 compressedDepth stores quantized inverse depth"
            ));
        }
        data.get(COMPRESSED_DEPTH_HEADER..)
            .ok_or("compressedDepth message shorter than its 12-byte header")?
    } else {
        data
    };
    let image =
        image::load_from_memory(payload).map_err(|e| format!("cannot decode `{format}`: {e}"))?;
    let (width, height) = (image.width(), image.height());
    if depth {
        let image::DynamicImage::ImageLuma16(buf) = image else {
            return Err(format!(
                "compressedDepth `{format}` holds {:?} pixels, expected 16-bit grey",
                image.color()
            ));
        };
        let data = buf.into_raw().into_iter().map(millimetres).collect();
        return Ok(Pixels::Depth(Image {
            width,
            height,
            data,
        }));
    }
    let data = image.into_rgb8().pixels().map(|p| p.0).collect();
    Ok(Pixels::Colour(Image {
        width,
        height,
        data,
    }))
}

/// `geometry_msgs/PoseWithCovarianceStamped`: `pose` with `covariance` (row-major 6×6 over
/// x, y, z, rotation about X, Y, Z), stamped `stamp` in `frame_id`.
pub(crate) fn write_pose_with_covariance(
    stamp: f64,
    frame_id: &str,
    pose: &Pose,
    covariance: &[f64; 36],
) -> Vec<u8> {
    let mut w = CdrWriter::new();
    let sec = stamp.floor();
    w.i32(sec as i32);
    w.u32((((stamp - sec) * 1e9).round() as u32).min(999_999_999));
    w.string(frame_id);
    let t = pose.translation.vector;
    let q = pose.rotation.quaternion();
    for v in [t.x, t.y, t.z, q.i, q.j, q.k, q.w]
        .into_iter()
        .chain(*covariance)
    {
        w.f64(v);
    }
    w.finish()
}

/// The `ros2msg` schema of [`write_pose_with_covariance`]: the message definition and those
/// it depends on, separated as `ros2 bag` writes them.
pub(crate) const POSE_WITH_COVARIANCE_STAMPED_SCHEMA: &str = "\
std_msgs/Header header
geometry_msgs/PoseWithCovariance pose
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/PoseWithCovariance
geometry_msgs/Pose pose
float64[36] covariance
================================================================================
MSG: geometry_msgs/Pose
geometry_msgs/Point position
geometry_msgs/Quaternion orientation
================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
";

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    /// A CDR `sensor_msgs/Image` written field by field.
    fn image_message(encoding: &str, width: u32, height: u32, step: u32, data: &[u8]) -> Vec<u8> {
        let mut w = CdrWriter::new();
        w.i32(12);
        w.u32(500_000_000);
        w.string("camera_color_optical_frame");
        w.u32(height);
        w.u32(width);
        w.string(encoding);
        w.u8(0);
        w.u32(step);
        w.bytes(data);
        w.finish()
    }

    #[test]
    fn colour_encodings_give_rgb_and_rows_honour_the_step() {
        // 2×2 bgr8 with a padded step of 8 bytes
        let data = [1, 2, 3, 4, 5, 6, 0, 0, 7, 8, 9, 10, 11, 12, 0, 0];
        let msg = image_message("bgr8", 2, 2, 8, &data);
        let (header, pixels) = read_image(names::IMAGE, &msg).expect("decodes");
        assert_eq!(header.stamp, 12.5);
        assert_eq!(header.frame_id, "camera_color_optical_frame");
        let Pixels::Colour(rgb) = pixels else {
            panic!("colour expected")
        };
        assert_eq!(
            rgb.data,
            vec![[3, 2, 1], [6, 5, 4], [9, 8, 7], [12, 11, 10]]
        );
    }

    #[test]
    fn depth_in_millimetres_and_metres_reads_as_metres() {
        let mm = image_message("16UC1", 2, 1, 4, &[0xe8, 0x03, 0, 0]);
        let Ok((_, Pixels::Depth(d))) = read_image(names::IMAGE, &mm) else {
            panic!("depth expected")
        };
        assert_eq!(d.data, vec![1.0, 0.0]);
        let m: Vec<u8> = [2.5f32, f32::NAN]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let msg = image_message("32FC1", 2, 1, 8, &m);
        let Ok((_, Pixels::Depth(d))) = read_image(names::IMAGE, &msg) else {
            panic!("depth expected")
        };
        assert_eq!(d.data, vec![2.5, 0.0]);
    }

    #[test]
    fn short_data_and_unknown_encodings_are_errors() {
        let short = image_message("rgb8", 4, 4, 12, &[0; 20]);
        let e = read_image(names::IMAGE, &short).expect_err("too short");
        assert!(e.contains("need 48 bytes"), "{e}");
        let yuv = image_message("yuv422", 1, 1, 2, &[0; 2]);
        let e = read_image(names::IMAGE, &yuv).expect_err("unknown");
        assert!(e.contains("`yuv422`"), "{e}");
    }

    #[test]
    fn written_poses_read_back_through_the_pose_layout() {
        let pose = Pose::new(Vector3::new(1.0, -2.0, 0.5), Vector3::new(0.1, 0.2, -0.3));
        let bytes = write_pose_with_covariance(7.25, "map", &pose, &[0.0; 36]);
        // PoseWithCovarianceStamped starts like PoseStamped
        let (header, back) = read_pose_stamped(&bytes).expect("reads");
        assert_eq!(header.frame_id, "map");
        assert!((header.stamp - 7.25).abs() < 1e-9);
        assert!((back.translation.vector - pose.translation.vector).norm() < 1e-12);
        assert!(back.rotation.angle_to(&pose.rotation) < 1e-12);
    }

    #[test]
    fn both_type_spellings_are_one_name() {
        assert_eq!(canonical_type("sensor_msgs/Image"), names::IMAGE);
        assert_eq!(canonical_type(names::IMAGE), names::IMAGE);
    }
}
