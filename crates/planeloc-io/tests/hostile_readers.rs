//! Every reader against damaged input (issue 23): valid files of each format, mutated at
//! random — truncated, bytes flipped, random bytes spliced in, or replaced by random bytes —
//! and random bytes alone. Each reader must return (never panic), and an error must name the
//! file. Map files are also re-sealed after the mutation (payload length and checksum fixed
//! up, as the format documents them) so that the mutations reach the decoder behind the
//! checksum, and a header claiming 10⁹ segments must fail without allocating them.
//!
//! Folders: a small TUM folder (`rgb.txt`, `depth.txt`, `groundtruth.txt`,
//! `accelerometer.txt`, `camera.yaml`) or stereo folder (`left.txt`, `right.txt`,
//! `groundtruth.txt`, `stereo.yaml`) with one of its files mutated is opened (and the TUM
//! accelerometer read); an error must name the folder. SceneNet scenes and detection exports
//! are damaged the same way in `scenenet.rs` and `detections.rs`.
//!
//! Cases per reader: `PLANELOC_FUZZ_CASES` (default 256; `scripts/fuzz_readers.sh` runs a
//! longer round).

use std::path::{Path, PathBuf};

use nalgebra::{Point3, Vector3};
use planeloc::config::Config;
use planeloc::extract::descriptor::ColorHistogram;
use planeloc::geometry::polygon::SegmentHull;
use planeloc::gravity::Gravity;
use planeloc::map::{LocalizationMap, MapSegment};
use planeloc::segment::{PixelMask, Segment};
use planeloc::{Image, Plane, PointStats, RgbImage};
use planeloc_io::IoError;
use planeloc_io::accelerometer::parse_accelerometer;
use planeloc_io::calib::parse_middlebury_calib;
use planeloc_io::images::{encode_rgb_png, encode_u16_png, read_rgb, read_u16};
use planeloc_io::map_file::{HEADER_BYTES, MapFile, MapKind, decode_map, encode_map};
use planeloc_io::npy::parse_npy;
use planeloc_io::pfm::{decode_pfm, encode_pfm};
use planeloc_io::results::parse_results;
use planeloc_io::stereo::read_stereo_yaml;
use planeloc_io::trajectory::parse_tum;
use planeloc_io::tum::DepthCamera;
use planeloc_io::{StereoDataset, TumDataset};
use proptest::prelude::*;
use proptest::sample::Index;

/// Cases per reader.
fn cases() -> u32 {
    std::env::var("PLANELOC_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(256)
}

/// One edit of a file's bytes.
#[derive(Debug, Clone)]
enum Mutation {
    Truncate(Index),
    Flip(Index, u8),
    Splice(Index, Vec<u8>),
    Replace(Vec<u8>),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<Index>().prop_map(Mutation::Truncate),
        (any::<Index>(), 1..=255u8).prop_map(|(i, b)| Mutation::Flip(i, b)),
        (any::<Index>(), prop::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(i, b)| Mutation::Splice(i, b)),
        prop::collection::vec(any::<u8>(), 0..64).prop_map(Mutation::Replace),
    ]
}

fn mutations() -> impl Strategy<Value = Vec<Mutation>> {
    prop::collection::vec(mutation(), 1..4)
}

/// `seed` with `edits` applied in order.
fn apply(seed: &[u8], edits: &[Mutation]) -> Vec<u8> {
    let mut bytes = seed.to_vec();
    for edit in edits {
        match edit {
            Mutation::Truncate(at) => bytes.truncate(at.index(bytes.len() + 1)),
            Mutation::Flip(at, mask) if !bytes.is_empty() => {
                let i = at.index(bytes.len());
                bytes[i] ^= mask;
            }
            Mutation::Flip(..) => {}
            Mutation::Splice(at, insert) => {
                let i = at.index(bytes.len() + 1);
                bytes.splice(i..i, insert.iter().copied());
            }
            Mutation::Replace(random) => bytes.clone_from(random),
        }
    }
    bytes
}

/// An error must name `path`.
fn names_the_file<T>(result: Result<T, IoError>, path: &Path) -> Result<(), TestCaseError> {
    if let Err(e) = result {
        let text = e.to_string();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        prop_assert!(text.contains(name), "{text}");
    }
    Ok(())
}

/// A small map with every field set (two segments, one view-less).
fn sample_map() -> MapFile {
    let square = |z: f64| {
        let points: Vec<Point3<f64>> = (0..=6)
            .flat_map(|i| (0..=6).map(move |j| Point3::new(i as f64 * 0.1, j as f64 * 0.1, z)))
            .collect();
        let plane = Plane::new(Vector3::z_axis(), z);
        Segment {
            stats: PointStats::from_points(&points),
            plane,
            hull: SegmentHull::from_points(&plane, &points, 0.0, 0.6, 0.0).expect("hull"),
            points,
            histogram: ColorHistogram {
                hue_bins: 2,
                values: vec![0.25, 0.75, 1.0, 0.0],
            },
            image_area_px: 321,
            mask: PixelMask::from_indices(4, 4, &[1, 2, 7]),
            descriptor: Some(vec![0.6, 0.8]),
        }
    };
    MapFile {
        kind: MapKind::Merged,
        description: "fuzz seed".into(),
        map: LocalizationMap {
            segments: vec![
                MapSegment {
                    id: 1,
                    segment: square(0.5),
                    views: vec![],
                },
                MapSegment {
                    id: 2,
                    segment: square(-1.0),
                    views: vec![],
                },
            ],
            gravity: Gravity::new(Vector3::new(0.0, 0.1, -1.0), 0.02),
        },
    }
}

/// FNV-1a 64 of the payload, as `planeloc_io::map_file` documents it.
fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// A map file of format `version` holding `payload`, with its length and checksum.
fn seal(version: u32, payload: &[u8]) -> Vec<u8> {
    let mut bytes = b"PLNLCMAP".to_vec();
    bytes.extend(version.to_le_bytes());
    bytes.extend((payload.len() as u64).to_le_bytes());
    bytes.extend(fnv1a64(payload).to_le_bytes());
    bytes.extend(payload);
    bytes
}

/// A scratch file path for path-based readers, unique per test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("planeloc-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir.join(name)
}

const TUM: &str = "# ground truth\n1.0 0.1 0.2 0.3 0 0 0 1\n1.5 0.2 0.2 0.3 0 0 0.6 0.8\n";
const ACCELEROMETER: &str = "# a\n1.0 0.1 -9.8 0.2\n1.01 0.0 -9.81 0.3\n";
const CAMERA_YAML: &str = "fx: 525\nfy: 525\ncx: 319.5\ncy: 239.5\nwidth: 640\nheight: 480\n\
    depth_scale: 5000\naccelerometer_to_camera: -1 0 0 0 -1 0 0 0 1\n";
const STEREO_YAML: &str = "fx: 525\nfy: 525\ncx: 319.5\ncy: 239.5\nwidth: 640\nheight: 480\n\
    baseline: 0.12\n";
const CALIB: &str = "cam0=[994.978 0 311.193; 0 994.978 254.877; 0 0 1]\n\
    cam1=[994.978 0 311.193; 0 994.978 254.877; 0 0 1]\ndoffs=0\nbaseline=193.001\n\
    width=741\nheight=500\nndisp=64\n";
const RESULTS: &str = "{\"timestamp\":1.5,\"frame_index\":3,\"outcome\":\"unknown\",\"score\":0.5,\
    \"reason\":\"no candidate segment pairs\",\"window_frames\":4,\"local_segments\":2,\
    \"timings_ms\":{\"extract_ms\":1.0,\"local_map_ms\":2.0,\"localize_ms\":3.0}}\n";
/// The text files of a small TUM folder (the images are not read by `open`).
const TUM_FOLDER: [(&str, &str); 5] = [
    ("rgb.txt", "# rgb\n1.0 rgb/1.0.png\n1.5 rgb/1.5.png\n"),
    (
        "depth.txt",
        "# depth\n1.001 depth/1.0.png\n1.499 depth/1.5.png\n",
    ),
    ("groundtruth.txt", TUM),
    ("accelerometer.txt", ACCELEROMETER),
    ("camera.yaml", CAMERA_YAML),
];

/// The text files of a small stereo folder.
const STEREO_FOLDER: [(&str, &str); 4] = [
    ("left.txt", "# left\n1.0 left/1.0.png\n1.5 left/1.5.png\n"),
    (
        "right.txt",
        "# right\n1.0 right/1.0.png\n1.5 right/1.5.png\n",
    ),
    ("groundtruth.txt", TUM),
    ("stereo.yaml", STEREO_YAML),
];

const NPY_HEADER: &str = "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }";

fn npy_seed() -> Vec<u8> {
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend((NPY_HEADER.len() as u16).to_le_bytes());
    bytes.extend(NPY_HEADER.as_bytes());
    bytes.extend((0..6).flat_map(|i| (i as f32).to_le_bytes()));
    bytes
}

fn pfm_seed() -> Vec<u8> {
    let image = Image {
        width: 3,
        height: 2,
        data: vec![1.0, 2.0, f32::INFINITY, 0.5, -1.0, 3.0],
    };
    encode_pfm(&image, Path::new("seed.pfm")).expect("encodes")
}

/// A small JPEG colour image.
fn jpeg_seed() -> Vec<u8> {
    let image = image::RgbImage::from_fn(8, 6, |x, y| image::Rgb([x as u8 * 30, y as u8 * 40, 90]));
    let mut bytes = std::io::Cursor::new(Vec::new());
    image
        .write_to(&mut bytes, image::ImageFormat::Jpeg)
        .expect("encodes");
    bytes.into_inner()
}

fn png_seeds() -> (Vec<u8>, Vec<u8>) {
    let rgb = RgbImage {
        width: 4,
        height: 3,
        data: (0..12).map(|i| [i as u8 * 20, 7, 200]).collect(),
    };
    let depth = Image {
        width: 4,
        height: 3,
        data: (0..12).map(|i| i as u16 * 1000).collect(),
    };
    (
        encode_rgb_png(&rgb, Path::new("seed.png")).expect("encodes"),
        encode_u16_png(&depth, Path::new("seed.png")).expect("encodes"),
    )
}

/// A text reader against mutations of `seed` (bytes read as lossy UTF-8, as the readers'
/// `read_text` would refuse invalid UTF-8 before parsing).
fn fuzz_text<T>(
    seed: &str,
    edits: &[Mutation],
    name: &str,
    parse: impl Fn(&str, &Path) -> Result<T, IoError>,
) -> Result<(), TestCaseError> {
    let bytes = apply(seed.as_bytes(), edits);
    let text = String::from_utf8_lossy(&bytes);
    let path = Path::new(name);
    names_the_file(parse(&text, path), path)
}

/// A folder of `files` with file `which` mutated by `edits`, opened by `open`: an error must
/// name the folder.
fn fuzz_folder(
    tag: &str,
    files: &[(&str, &str)],
    which: usize,
    edits: &[Mutation],
    open: impl Fn(&Path) -> Result<(), IoError>,
) -> Result<(), TestCaseError> {
    let dir = scratch(&format!("{tag}-folder"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("folder");
    for (k, (name, text)) in files.iter().enumerate() {
        let bytes = if k == which {
            apply(text.as_bytes(), edits)
        } else {
            text.as_bytes().to_vec()
        };
        std::fs::write(dir.join(name), bytes).expect("write");
    }
    if let Err(e) = open(&dir) {
        let folder = dir.file_name().and_then(|n| n.to_str()).unwrap_or("");
        prop_assert!(e.to_string().contains(folder), "{e}");
    }
    Ok(())
}

/// A path-based reader against mutations of `seed` written to a scratch file.
fn fuzz_file<T>(
    seed: &[u8],
    edits: &[Mutation],
    name: &str,
    read: impl Fn(&Path) -> Result<T, IoError>,
) -> Result<(), TestCaseError> {
    let path = scratch(name);
    std::fs::write(&path, apply(seed, edits)).expect("scratch write");
    names_the_file(read(&path), &path)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    #[test]
    fn map_files(edits in mutations(), version in 1..=3u32) {
        let seed = encode_map(&sample_map()).expect("encodes");
        let path = Path::new("fuzz.plmap");
        names_the_file(decode_map(&apply(&seed, &edits), path), path)?;
        // behind the checksum: the payload mutated, then sealed as any version this build
        // reads (1: f64 points, 2: f32 points, 3: with gravity)
        let payload = apply(&seed[HEADER_BYTES..], &edits);
        names_the_file(decode_map(&seal(version, &payload), path), path)?;
    }

    #[test]
    fn tum_folders(which in 0..TUM_FOLDER.len(), edits in mutations()) {
        fuzz_folder("tum", &TUM_FOLDER, which, &edits, |dir| {
            TumDataset::open(dir).and_then(|d| d.accelerometer()).map(|_| ())
        })?;
    }

    #[test]
    fn stereo_folders(which in 0..STEREO_FOLDER.len(), edits in mutations()) {
        fuzz_folder("stereo", &STEREO_FOLDER, which, &edits, |dir| {
            StereoDataset::open(dir).map(|_| ())
        })?;
    }

    #[test]
    fn pfm_images(edits in mutations()) {
        let path = Path::new("fuzz.pfm");
        names_the_file(decode_pfm(&apply(&pfm_seed(), &edits), path), path)?;
    }

    #[test]
    fn npy_arrays(edits in mutations()) {
        let path = Path::new("fuzz.npy");
        names_the_file(parse_npy(&apply(&npy_seed(), &edits), path), path)?;
    }

    #[test]
    fn text_formats(edits in mutations()) {
        fuzz_text(TUM, &edits, "groundtruth.txt", parse_tum)?;
        fuzz_text(ACCELEROMETER, &edits, "accelerometer.txt", parse_accelerometer)?;
        fuzz_text(CALIB, &edits, "calib.txt", parse_middlebury_calib)?;
        fuzz_text(RESULTS, &edits, "results.jsonl", parse_results)?;
    }

    #[test]
    fn camera_files(edits in mutations()) {
        fuzz_file(CAMERA_YAML.as_bytes(), &edits, "camera.yaml", DepthCamera::read_yaml)?;
        fuzz_file(STEREO_YAML.as_bytes(), &edits, "stereo.yaml", read_stereo_yaml)?;
    }

    #[test]
    fn png_images(edits in mutations()) {
        let (rgb, depth) = png_seeds();
        fuzz_file(&rgb, &edits, "rgb.png", read_rgb)?;
        fuzz_file(&depth, &edits, "depth.png", read_u16)?;
        fuzz_file(&jpeg_seed(), &edits, "rgb.jpg", read_rgb)?;
    }

    #[test]
    fn configuration_toml(edits in mutations()) {
        let seed = Config::planeloc().to_toml_string().expect("serialises");
        let bytes = apply(seed.as_bytes(), &edits);
        let _ = Config::from_toml_str(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn random_bytes(bytes in prop::collection::vec(any::<u8>(), 0..256)) {
        let text = String::from_utf8_lossy(&bytes);
        names_the_file(decode_map(&bytes, Path::new("r.plmap")), Path::new("r.plmap"))?;
        names_the_file(decode_pfm(&bytes, Path::new("r.pfm")), Path::new("r.pfm"))?;
        names_the_file(parse_npy(&bytes, Path::new("r.npy")), Path::new("r.npy"))?;
        names_the_file(parse_tum(&text, Path::new("r.txt")), Path::new("r.txt"))?;
        names_the_file(parse_results(&text, Path::new("r.jsonl")), Path::new("r.jsonl"))?;
    }
}

#[test]
fn a_map_header_claiming_a_billion_segments_fails_without_allocating_them() {
    // payload: kind (varint 0), description (length 0), then the segment count 10⁹ as a
    // varint and nothing after it
    let mut payload = vec![0u8, 0u8];
    let mut count: u64 = 1_000_000_000;
    while count >= 0x80 {
        payload.push((count as u8) | 0x80);
        count >>= 7;
    }
    payload.push(count as u8);
    let path = Path::new("huge.plmap");
    let err = decode_map(&seal(3, &payload), path).expect_err("must fail");
    assert!(err.to_string().contains("huge.plmap"), "{err}");
}

#[test]
fn colour_images_of_any_pixel_format_read_as_rgb_and_depth_must_be_16_bit() {
    use image::{ImageBuffer, Luma, Rgb, Rgba};
    let rgba = ImageBuffer::from_pixel(3, 2, Rgba([10u8, 20, 30, 128]));
    let path = scratch("rgba.png");
    rgba.save(&path).expect("writes");
    let rgb = read_rgb(&path).expect("RGBA reads as RGB");
    assert_eq!((rgb.width, rgb.height, rgb.data[0]), (3, 2, [10, 20, 30]));
    let deep = ImageBuffer::from_pixel(3, 2, Rgb([65535u16, 0, 32896]));
    let path = scratch("rgb16.png");
    deep.save(&path).expect("writes");
    let rgb = read_rgb(&path).expect("16-bit colour reads as 8-bit RGB");
    assert_eq!(rgb.data[0], [255, 0, 128]);
    let grey = ImageBuffer::from_pixel(3, 2, Luma([7u8]));
    let path = scratch("depth8.png");
    grey.save(&path).expect("writes");
    let err = read_u16(&path)
        .expect_err("8-bit depth is refused")
        .to_string();
    assert!(
        err.contains("depth8.png") && err.contains("16-bit"),
        "{err}"
    );
}
