//! TumWriter → TumDataset round trips, deterministic output, and every bad input the reader
//! and writer must reject with an error naming the file.
#![allow(clippy::unwrap_used)] // helpers outside #[test] fns panic on setup failure by design

mod common;

use std::path::{Path, PathBuf};

use common::{pose, scratch, tiny_camera, tiny_frame, tiny_labels};
use planeloc::Image;
use planeloc_io::images::{encode_rgb_png, encode_u16_png};
use planeloc_io::{StampedPose, TumDataset, TumWriter};

const STAMPS: [f64; 3] = [10.0, 10.5, 11.25];

/// Writes the three-frame dataset used by these tests into `dir`.
fn write_dataset(dir: &Path) {
    let mut writer = TumWriter::create(dir, &tiny_camera()).unwrap();
    for (k, &t) in STAMPS.iter().enumerate() {
        writer
            .add_frame(&tiny_frame(t, k as u8), &pose(k as f64))
            .unwrap();
    }
    writer.add_labels(STAMPS[1], &tiny_labels(7)).unwrap();
    let odometry: Vec<StampedPose> = STAMPS
        .iter()
        .enumerate()
        .map(|(k, &timestamp)| StampedPose {
            timestamp,
            t_world_cam: pose(0.9 * k as f64),
        })
        .collect();
    writer.add_odometry(&odometry).unwrap();
    writer.finish().unwrap();
}

fn error_of<T: std::fmt::Debug>(result: Result<T, planeloc_io::IoError>) -> String {
    result.unwrap_err().to_string()
}

/// A dataset in a fresh folder `name` inside a scratch folder.
fn fresh(name: &str) -> PathBuf {
    let dir = scratch(name).join("seq");
    write_dataset(&dir);
    dir
}

#[test]
fn written_dataset_reads_back() {
    let dir = fresh("roundtrip");
    let dataset = TumDataset::open(&dir).unwrap();
    assert_eq!(dataset.len(), 3);
    assert_eq!(*dataset.camera(), tiny_camera());
    for (k, &t) in STAMPS.iter().enumerate() {
        let expected = tiny_frame(t, k as u8);
        let frame = dataset.frame(k).unwrap();
        assert_eq!(frame.timestamp, t);
        assert_eq!(frame.rgb, expected.rgb);
        for (a, b) in frame.depth.data.iter().zip(&expected.depth.data) {
            assert!((a - b).abs() <= 0.5 / 5000.0 + 1e-6, "{a} vs {b}");
        }
        assert_eq!(frame.depth.data[0], 0.0);
        let gt = dataset.groundtruth(k).unwrap();
        assert!((gt.translation.vector - pose(k as f64).translation.vector).norm() < 1e-8);
        assert!(gt.rotation.angle_to(&pose(k as f64).rotation) < 1e-8);
    }
    assert_eq!(dataset.labels(0).unwrap(), None);
    assert_eq!(dataset.labels(1).unwrap(), Some(tiny_labels(7)));
    assert_eq!(dataset.odometry().unwrap().unwrap().len(), 3);
    assert_eq!(dataset.require_groundtruth().unwrap().len(), 3);
    let camera_yaml = std::fs::read_to_string(dir.join("camera.yaml")).unwrap();
    assert!(camera_yaml.contains("fx: 10.0\n") && camera_yaml.contains("depth_scale: 5000.0\n"));
    std::fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

/// All files of a folder tree with their bytes, sorted by relative path.
fn tree(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                out.push((
                    path.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&path).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn output_is_byte_identical_and_abandoned_writers_leave_nothing() {
    let root = scratch("deterministic");
    write_dataset(&root.join("a"));
    write_dataset(&root.join("b"));
    assert_eq!(tree(&root.join("a")), tree(&root.join("b")));

    let mut writer = TumWriter::create(&root.join("c"), &tiny_camera()).unwrap();
    writer.add_frame(&tiny_frame(1.0, 0), &pose(0.0)).unwrap();
    drop(writer);
    let names: Vec<_> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 2, "abandoned writer left {names:?}");
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn writer_rejects_bad_frames() {
    let root = scratch("writer-errors");
    let mut writer = TumWriter::create(&root.join("seq"), &tiny_camera()).unwrap();
    writer.add_frame(&tiny_frame(2.0, 0), &pose(0.0)).unwrap();
    assert!(
        error_of(writer.add_frame(&tiny_frame(2.0, 1), &pose(0.0))).contains("strictly increasing")
    );
    let mut small = tiny_frame(3.0, 0);
    small.depth = Image::filled(4, 3, 1.0);
    assert!(error_of(writer.add_frame(&small, &pose(0.0))).contains("expected 8x6"));
    let mut other_camera = tiny_frame(3.0, 0);
    other_camera.camera.fx = 11.0;
    assert!(error_of(writer.add_frame(&other_camera, &pose(0.0))).contains("camera"));
    assert!(error_of(writer.add_labels(5.0, &tiny_labels(1))).contains("no frame was added"));
    assert!(error_of(TumWriter::create(&root, &tiny_camera())).contains("not empty"));
    let empty = TumWriter::create(&root.join("empty"), &tiny_camera()).unwrap();
    assert!(error_of(empty.finish()).contains("no frames"));
    std::fs::remove_dir_all(&root).unwrap();
}

/// Replaces a line of a text file.
fn edit(path: &Path, from: &str, to: &str) {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.contains(from), "{from:?} not in {}", path.display());
    std::fs::write(path, text.replacen(from, to, 1)).unwrap();
}

#[test]
fn bad_images_are_errors_naming_the_file() {
    let dir = fresh("bad-images");
    std::fs::remove_file(dir.join("rgb/10.000000.png")).unwrap();
    let depth8 = dir.join("depth/10.500000.png");
    let rgb = Image::filled(8, 6, [1u8, 2, 3]);
    std::fs::write(&depth8, encode_rgb_png(&rgb, &depth8).unwrap()).unwrap();
    let wrong_size = dir.join("depth/11.250000.png");
    let small = Image::filled(4, 3, 100u16);
    std::fs::write(&wrong_size, encode_u16_png(&small, &wrong_size).unwrap()).unwrap();
    let dataset = TumDataset::open(&dir).unwrap();

    let missing = error_of(dataset.frame(0));
    assert!(
        missing.contains("rgb/10.000000.png") && missing.contains("cannot read"),
        "{missing}"
    );
    let eight_bit = error_of(dataset.frame(1));
    assert!(
        eight_bit.contains("depth/10.500000.png") && eight_bit.contains("16-bit"),
        "{eight_bit}"
    );
    let size = error_of(dataset.frame(2));
    assert!(
        size.contains("depth/11.250000.png") && size.contains("4x3") && size.contains("8x6"),
        "{size}"
    );
    assert!(error_of(dataset.frame(3)).contains("out of range"));

    std::fs::write(dir.join("rgb/10.500000.png"), b"not a png").unwrap();
    let corrupt = error_of(dataset.frame(1));
    assert!(
        corrupt.contains("rgb/10.500000.png") && corrupt.contains("decode"),
        "{corrupt}"
    );
    std::fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

#[test]
fn unequal_counts_are_tolerated_but_no_association_is_an_error() {
    let dir = fresh("counts");
    let rgb_txt = dir.join("rgb.txt");
    // An RGB image without depth (and without a file: it is never loaded) is dropped.
    let mut text = std::fs::read_to_string(&rgb_txt).unwrap();
    text.push_str("12.0 rgb/12.000000.png\n");
    std::fs::write(&rgb_txt, &text).unwrap();
    let dataset = TumDataset::open(&dir).unwrap();
    assert_eq!(dataset.len(), 3);
    // Depth stamps 0.015 s late still associate.
    edit(&dir.join("depth.txt"), "10.000000 ", "10.015000 ");
    assert_eq!(TumDataset::open(&dir).unwrap().len(), 3);
    // Shift every depth stamp by a second: nothing associates.
    let depth = "# none\n20.0 depth/a.png\n21.0 depth/b.png\n";
    std::fs::write(dir.join("depth.txt"), depth).unwrap();
    let err = error_of(TumDataset::open(&dir));
    assert!(err.contains("none of the 4 images of rgb.txt"), "{err}");
    std::fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

#[test]
fn bad_lists_and_poses_are_errors_naming_file_and_line() {
    let dir = fresh("bad-lists");
    edit(&dir.join("rgb.txt"), "10.500000 ", "9.500000 ");
    let err = error_of(TumDataset::open(&dir));
    assert!(
        err.contains("rgb.txt:3:") && err.contains("strictly increasing"),
        "{err}"
    );
    edit(&dir.join("rgb.txt"), "9.500000 ", "10.500000 ");

    let gt = dir.join("groundtruth.txt");
    let original = std::fs::read_to_string(&gt).unwrap();
    let second = original.lines().nth(2).unwrap().to_string();
    let fields: Vec<&str> = second.split(' ').collect();
    let with_nan = format!("{} NaN {}", fields[0], fields[2..].join(" "));
    std::fs::write(&gt, original.replace(&second, &with_nan)).unwrap();
    let err = error_of(TumDataset::open(&dir));
    assert!(
        err.contains("groundtruth.txt:3:") && err.contains("finite"),
        "{err}"
    );
    let not_unit = format!("{} 0.5 0.5 0.5 0.5", fields[..4].join(" "));
    std::fs::write(&gt, original.replace(&second, &not_unit)).unwrap();
    assert_eq!(
        TumDataset::open(&dir).unwrap().len(),
        3,
        "unit quaternion (0.5, 0.5, 0.5, 0.5) is fine"
    );
    let not_unit = format!("{} 0.5 0.5 0.5 0.6", fields[..4].join(" "));
    std::fs::write(&gt, original.replace(&second, &not_unit)).unwrap();
    let err = error_of(TumDataset::open(&dir));
    assert!(
        err.contains("groundtruth.txt:3:") && err.contains("quaternion norm"),
        "{err}"
    );

    std::fs::remove_file(&gt).unwrap();
    let dataset = TumDataset::open(&dir).unwrap();
    assert_eq!(dataset.groundtruth(0), None);
    let err = error_of(dataset.require_groundtruth());
    assert!(
        err.contains("groundtruth.txt") && err.contains("required"),
        "{err}"
    );
    std::fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

#[test]
fn intrinsics_come_from_camera_yaml_or_the_tum_folder_name() {
    let root = scratch("intrinsics");
    let dir = root.join("seq");
    write_dataset(&dir);
    std::fs::remove_file(dir.join("camera.yaml")).unwrap();
    let err = error_of(TumDataset::open(&dir));
    assert!(
        err.contains("camera.yaml") && err.contains("freiburgN"),
        "{err}"
    );
    let named = root.join("rgbd_dataset_freiburg2_desk");
    std::fs::rename(&dir, &named).unwrap();
    let dataset = TumDataset::open(&named).unwrap();
    assert_eq!(
        (
            dataset.camera().fx,
            dataset.camera().cy,
            dataset.camera().width
        ),
        (520.9, 249.7, 640)
    );
    // The 8×6 test images do not match the 640×480 TUM sensor: the error names the image.
    let err = error_of(dataset.frame(0));
    assert!(
        err.contains("rgb/10.000000.png") && err.contains("640x480"),
        "{err}"
    );
    std::fs::write(named.join("camera.yaml"), "fx: 10\nfy: 10\ncx: 3\ncy: 2\n").unwrap();
    assert!(error_of(TumDataset::open(&named)).contains("missing required key `width`"));
    std::fs::remove_dir_all(&root).unwrap();
}
