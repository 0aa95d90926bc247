//! Round trip of a tiny synthetic Stereo Plane R-CNN export (SPEC §5) through
//! `DetectionDataset` and `segments_from_detections`, and one clear error per kind of bad
//! input (truncated `.npy`, unsupported dtype, count mismatch, mask id out of range).

#![allow(clippy::unwrap_used)] // helpers outside #[test] fns panic on setup failure by design

use std::path::{Path, PathBuf};

use planeloc::extract::detections::segments_from_detections;
use planeloc::{Config, Image, PinholeCamera};
use planeloc_io::detections::DetectionDataset;
use planeloc_io::images::{encode_rgb_png, encode_u16_png};
use planeloc_io::npy::{parse_npy, read_npy};

const W: u32 = 40;
const H: u32 = 30;

fn camera() -> PinholeCamera {
    PinholeCamera {
        fx: 30.0,
        fy: 30.0,
        cx: 20.0,
        cy: 15.0,
        width: W,
        height: H,
    }
}

/// A fresh, empty folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("planeloc-det-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A version-1 `.npy` file with the given dtype code, shape and raw little-endian data.
fn npy_bytes(descr: &str, shape: &[usize], data: &[u8]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|s| s.to_string()).collect();
    let shape_text = match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    };
    let mut header =
        format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_text}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

fn f4_npy(rows: &[Vec<f32>]) -> Vec<u8> {
    let cols = rows.first().map_or(0, Vec::len);
    let data: Vec<u8> = rows
        .iter()
        .flatten()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    npy_bytes("<f4", &[rows.len(), cols], &data)
}

/// Label colour of detection `id` (`None` = background): `(id + 1)·100` as `R·65536+G·256+B`.
fn label_rgb(id: Option<u32>) -> [u8; 3] {
    let v = id.map_or(0, |i| (i + 1) * 100);
    [(v >> 16) as u8, (v >> 8) as u8, v as u8]
}

/// Writes one frame: detection 0 = left half (600 px), detection 1 = a 5×5 square, wall at
/// 2 m with σ_z = 5 cm. `label_of` maps pixels to label ids.
fn write_frame(
    dir: &Path,
    planes: &[Vec<f32>],
    descs: &[Vec<f32>],
    label_of: fn(u32, u32) -> Option<u32>,
) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("planes.npy"), f4_npy(planes)).unwrap();
    std::fs::write(dir.join("descs.npy"), f4_npy(descs)).unwrap();
    let mut seg = Image::filled(W, H, [0u8; 3]);
    for y in 0..H {
        for x in 0..W {
            let i = seg.index(x, y);
            seg.data[i] = label_rgb(label_of(x, y));
        }
    }
    let path = dir.join("segmentation.png");
    std::fs::write(&path, encode_rgb_png(&seg, &path).unwrap()).unwrap();
    for (name, mm) in [("depth.png", 2000u16), ("depth_std.png", 50)] {
        let path = dir.join(name);
        std::fs::write(
            &path,
            encode_u16_png(&Image::filled(W, H, mm), &path).unwrap(),
        )
        .unwrap();
    }
}

fn two_labels(x: u32, y: u32) -> Option<u32> {
    if x < 20 {
        Some(0)
    } else if (30..35).contains(&x) && y < 5 {
        Some(1)
    } else {
        None
    }
}

/// `[n, −d]` of the wall `z = 2` with the normal toward the camera.
fn wall() -> Vec<f32> {
    vec![0.0, 0.0, -1.0, 2.0]
}

fn good_frame(dir: &Path) {
    write_frame(
        dir,
        &[wall(), wall()],
        &[vec![0.25; 64], vec![0.5; 64]],
        two_labels,
    );
}

#[test]
fn synthetic_export_round_trips_into_segments() {
    let root = scratch("good");
    good_frame(&root.join("000000"));
    good_frame(&root.join("000001"));
    let dataset = DetectionDataset::open(&root, camera()).unwrap();
    assert_eq!(dataset.len(), 2);
    let frame = dataset.frame(1).unwrap();
    assert_eq!(frame.detections.len(), 2);
    assert_eq!(frame.detections[1].descriptor, vec![0.5f32; 64]);
    assert_eq!(frame.labels.get(0, 0), Some(&Some(0)));
    assert_eq!(frame.labels.get(31, 1), Some(&Some(1)));
    assert_eq!(frame.labels.get(25, 20), Some(&None));
    assert!((frame.depth_sigma.data[0] - 0.05).abs() < 1e-6);
    let segments = segments_from_detections(&frame, &Config::default());
    assert_eq!(segments.len(), 1, "the 25-pixel detection is below 500 px");
    let s = &segments[0];
    assert_eq!(s.segment.image_area_px, 600);
    assert!((s.segment.plane.d + 2.0).abs() < 1e-6 && s.segment.plane.normal.z < -0.999);
    assert!((s.uncertain.covariance()[(2, 2)] - 0.0025).abs() < 1e-6);
    assert!(dataset.frame(2).is_err());
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn npy_reader_handles_dtypes_and_versions() {
    let ints: Vec<u8> = [1i64, -2, 3].iter().flat_map(|v| v.to_le_bytes()).collect();
    let a = parse_npy(&npy_bytes("<i8", &[3], &ints), Path::new("a.npy")).unwrap();
    assert_eq!(a.shape, vec![3]);
    assert_eq!(a.data, vec![1.0, -2.0, 3.0]);
    let mut v2 = npy_bytes("<f8", &[1, 1], &0.5f64.to_le_bytes());
    // Rewrite as version 2: 4-byte header length.
    let len = u16::from_le_bytes([v2[8], v2[9]]) as u32;
    v2[6] = 2;
    v2.splice(8..10, len.to_le_bytes());
    let b = parse_npy(&v2, Path::new("b.npy")).unwrap();
    assert_eq!(b.data, vec![0.5]);
}

fn error_of(result: Result<impl std::fmt::Debug, planeloc_io::IoError>) -> String {
    result.unwrap_err().to_string()
}

#[test]
fn truncated_npy_is_a_clear_error() {
    let root = scratch("trunc");
    let path = root.join("planes.npy");
    let mut bytes = f4_npy(&[wall()]);
    bytes.truncate(bytes.len() - 3);
    std::fs::write(&path, &bytes).unwrap();
    let message = error_of(read_npy(&path));
    assert!(
        message.contains("planes.npy") && message.contains("needs 16 bytes"),
        "{message}"
    );
    std::fs::write(&path, &bytes[..20]).unwrap();
    assert!(error_of(read_npy(&path)).contains("truncated .npy header"));
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn wrong_dtype_is_a_clear_error() {
    let message = error_of(parse_npy(
        &npy_bytes("<f2", &[1], &[0, 0]),
        Path::new("x.npy"),
    ));
    assert!(message.contains("unsupported dtype '<f2'"), "{message}");
    let message = error_of(parse_npy(
        &npy_bytes(">f4", &[1], &[0; 4]),
        Path::new("x.npy"),
    ));
    assert!(message.contains("unsupported dtype '>f4'"), "{message}");
}

#[test]
fn count_mismatch_is_a_clear_error() {
    let root = scratch("count");
    write_frame(
        &root.join("0"),
        &[wall(), wall()],
        &vec![vec![0.0; 64]; 3],
        two_labels,
    );
    let dataset = DetectionDataset::open(&root, camera()).unwrap();
    let message = error_of(dataset.frame(0));
    assert!(
        message.contains("descs.npy") && message.contains("3 descriptors"),
        "{message}"
    );
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn mask_id_out_of_range_is_a_clear_error() {
    let root = scratch("range");
    write_frame(&root.join("0"), &[wall()], &[vec![0.0; 64]], two_labels);
    let dataset = DetectionDataset::open(&root, camera()).unwrap();
    let message = error_of(dataset.frame(0));
    assert!(
        message.contains("segmentation.png") && message.contains("detection id 1"),
        "{message}"
    );
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn image_size_mismatch_is_a_clear_error() {
    let root = scratch("size");
    good_frame(&root.join("0"));
    let small = PinholeCamera {
        width: 20,
        ..camera()
    };
    let message = error_of(DetectionDataset::open(&root, small).unwrap().frame(0));
    assert!(message.contains("expected the camera's 20x30"), "{message}");
    std::fs::remove_dir_all(&root).unwrap();
}

/// An export frame with one of its files damaged (issue 23): reading it and turning it into
/// segments either works or fails naming the export folder; nothing panics.
mod damaged {
    use super::*;
    use proptest::prelude::*;

    const FILES: [&str; 5] = [
        "planes.npy",
        "descs.npy",
        "segmentation.png",
        "depth.png",
        "depth_std.png",
    ];

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn damaged_export_files_are_errors_naming_the_export(
            which in 0..FILES.len(),
            cut in any::<prop::sample::Index>(),
            noise in prop::collection::vec(any::<u8>(), 0..24),
        ) {
            let root = scratch("damaged");
            good_frame(&root.join("000000"));
            let path = root.join("000000").join(FILES[which]);
            let mut bytes = std::fs::read(&path).unwrap();
            bytes.truncate(cut.index(bytes.len() + 1));
            bytes.extend(&noise);
            std::fs::write(&path, &bytes).unwrap();
            let read = DetectionDataset::open(&root, camera()).and_then(|d| d.frame(0));
            match read {
                Err(e) => prop_assert!(e.to_string().contains("damaged"), "{e}"),
                Ok(frame) => {
                    let _ = segments_from_detections(&frame, &Config::planeloc2());
                }
            }
            std::fs::remove_dir_all(&root).unwrap();
        }
    }
}
