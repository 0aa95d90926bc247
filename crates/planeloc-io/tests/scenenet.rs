//! The SceneNet Stereo / TERRINet scene reader on tiny synthetic scene folders written in that
//! layout: intrinsics, numeric frame order, left/right pairing, camera-to-world pose matrices,
//! millimetre depth, colour resizing, and bad input naming the file (and line).
#![allow(clippy::unwrap_used)] // helpers outside #[test] fns panic on setup failure by design

mod common;

use std::path::Path;

use common::scratch;
use nalgebra::{Translation3, UnitQuaternion};
use planeloc::{Image, Pose, RgbImage};
use planeloc_io::atomic::write_atomic;
use planeloc_io::images::{encode_rgb_png, encode_u16_png};
use planeloc_io::{ScenenetDataset, StereoSequence};

const SCENE_FILE: &str = "colorWidth = 8\ncolorHeight = 6\nfx_depth = 10.0\nfy_depth = 10.5\n\
mx_depth = 3.5\nmy_depth = 2.5\ndepthWidth = 8\ndepthHeight = 6\nnumDepthFrames = 4\n\
baseline = 0.12\nsceneType = synthetic\n";

fn colour(width: u32, height: u32, k: u8) -> RgbImage {
    Image {
        width,
        height,
        data: (0..width * height)
            .map(|i| [i as u8, k, 200 - i as u8])
            .collect(),
    }
}

fn pose(k: f64) -> Pose {
    Pose::from_parts(
        Translation3::new(0.5 * k, -1.0, 2.0 + k),
        UnitQuaternion::from_euler_angles(0.1 * k, -0.2, 0.3 + k),
    )
}

/// The 4×4 row-major text of a pose.
fn matrix_text(pose: &Pose) -> String {
    let m = pose.to_homogeneous();
    (0..4)
        .map(|r| {
            let row: Vec<String> = (0..4).map(|c| format!("{:.12}", m[(r, c)])).collect();
            row.join(" ") + "\n"
        })
        .collect()
}

fn write(path: &Path, bytes: &[u8]) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    write_atomic(path, bytes).unwrap();
}

fn write_png(path: &Path, image: &RgbImage) {
    write(path, &encode_rgb_png(image, path).unwrap());
}

/// A scene folder `<root>/<name>` with frames numbered `numbers`; frame 25 has no depth.
fn write_scene(root: &Path, name: &str, numbers: &[u64]) -> std::path::PathBuf {
    let dir = root.join(name);
    write(&dir.join(format!("{name}.txt")), SCENE_FILE.as_bytes());
    for &n in numbers {
        let k = n as u8;
        write_png(
            &dir.join(format!("frames/color_left/{n}.png")),
            &colour(8, 6, k),
        );
        write_png(
            &dir.join(format!("frames/color_right/{n}.png")),
            &colour(8, 6, k + 1),
        );
        write(
            &dir.join(format!("frames/pose_left/{n}.txt")),
            matrix_text(&pose(n as f64 / 25.0)).as_bytes(),
        );
        if n != 25 {
            let depth = Image {
                width: 8,
                height: 6,
                data: vec![1500u16 + n as u16; 48],
            };
            let path = dir.join(format!("frames/depth_left/{n}.png"));
            write(&path, &encode_u16_png(&depth, &path).unwrap());
        }
    }
    dir
}

#[test]
fn a_scene_reads_as_a_stereo_sequence() {
    let root = scratch("scenenet-good");
    let dir = write_scene(&root, "0_123", &[100, 0, 50, 25]);
    let dataset = ScenenetDataset::open(&dir).unwrap();
    assert_eq!(dataset.len(), 4);
    let rig = dataset.rig();
    assert_eq!(
        (rig.camera.fx, rig.camera.fy, rig.camera.cx, rig.camera.cy),
        (10.0, 10.5, 3.5, 2.5)
    );
    assert_eq!(
        (rig.camera.width, rig.camera.height, rig.baseline),
        (8, 6, 0.12)
    );
    let numbers: Vec<u64> = (0..4).filter_map(|i| dataset.frame_number(i)).collect();
    assert_eq!(
        numbers,
        vec![0, 25, 50, 100],
        "numeric, not lexicographic order"
    );
    assert_eq!(dataset.timestamp(3), Some(4.0));
    let frame = dataset.frame(2).unwrap();
    assert_eq!(frame.timestamp, 2.0);
    assert_eq!(frame.left, colour(8, 6, 50));
    assert_eq!(frame.right, colour(8, 6, 51));
    let t_world_left = dataset.groundtruth(2).unwrap();
    assert!((t_world_left.to_homogeneous() - pose(2.0).to_homogeneous()).amax() < 1e-9);
    assert_eq!(dataset.require_groundtruth().unwrap().len(), 4);
    let depth = dataset.depth(3).unwrap().expect("depth of frame 100");
    assert!((depth.data[0] - 1.6).abs() < 1e-6, "millimetres to metres");
    assert!(dataset.depth(1).unwrap().is_none(), "frame 25 has no depth");
    assert!(dataset.odometry().unwrap().is_none());
    let err = dataset.frame(4).unwrap_err().to_string();
    assert!(err.contains("out of range"), "{err}");
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn colour_of_another_size_is_resized_and_baseline_defaults() {
    let root = scratch("scenenet-resize");
    let dir = write_scene(&root, "s", &[0]);
    write(
        &dir.join("s.txt"),
        SCENE_FILE.replace("baseline = 0.12\n", "").as_bytes(),
    );
    let big = Image {
        width: 16,
        height: 12,
        data: vec![[40, 80, 120]; 192],
    };
    write_png(&dir.join("frames/color_left/0.png"), &big);
    let dataset = ScenenetDataset::open(&dir).unwrap();
    assert_eq!(dataset.rig().baseline, 0.2);
    let frame = dataset.frame(0).unwrap();
    assert_eq!((frame.left.width, frame.left.height), (8, 6));
    assert!(frame.left.data.iter().all(|p| *p == [40, 80, 120]));
    std::fs::remove_dir_all(&root).unwrap();
}

/// Opens a good scene after `spoil` and returns the error text.
fn open_error(name: &str, spoil: impl FnOnce(&Path)) -> String {
    let root = scratch(&format!("scenenet-{name}"));
    let dir = write_scene(&root, "s", &[0, 25]);
    spoil(&dir);
    let err = ScenenetDataset::open(&dir).unwrap_err().to_string();
    std::fs::remove_dir_all(&root).unwrap();
    err
}

#[test]
fn bad_scenes_name_the_file_and_what_was_expected() {
    let err = open_error("no-scene-file", |d| {
        std::fs::remove_file(d.join("s.txt")).unwrap()
    });
    assert!(err.contains("s.txt") && err.contains("fx_depth"), "{err}");

    let err = open_error("bad-number", |d| {
        write(
            &d.join("s.txt"),
            SCENE_FILE.replace("10.5", "ten").as_bytes(),
        );
    });
    assert!(
        err.contains("s.txt:4:") && err.contains("fy_depth"),
        "{err}"
    );

    let err = open_error("missing-key", |d| {
        write(
            &d.join("s.txt"),
            SCENE_FILE.replace("depthHeight = 6\n", "").as_bytes(),
        );
    });
    assert!(err.contains("depthHeight"), "{err}");

    let err = open_error("fractional-size", |d| {
        write(
            &d.join("s.txt"),
            SCENE_FILE
                .replace("depthWidth = 8", "depthWidth = 8.5")
                .as_bytes(),
        );
    });
    assert!(
        err.contains("s.txt:7:") && err.contains("whole number"),
        "{err}"
    );

    let err = open_error("huge-size", |d| {
        write(
            &d.join("s.txt"),
            SCENE_FILE
                .replace("depthWidth = 8", "depthWidth = 4294967295")
                .as_bytes(),
        );
    });
    assert!(
        err.contains("s.txt:7:") && err.contains("up to 32768"),
        "{err}"
    );

    let err = open_error("no-right", |d| {
        std::fs::remove_file(d.join("frames/color_right/25.png")).unwrap();
    });
    assert!(
        err.contains("color_right/25.png") && err.contains("right image"),
        "{err}"
    );

    let err = open_error("short-pose", |d| {
        write(
            &d.join("frames/pose_left/25.txt"),
            b"1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0\n",
        );
    });
    assert!(
        err.contains("pose_left/25.txt") && err.contains("found 15 numbers"),
        "{err}"
    );

    let err = open_error("text-in-pose", |d| {
        write(
            &d.join("frames/pose_left/0.txt"),
            b"1 0 0 0\n0 1 0 nan\n0 0 1 0\n0 0 0 1\n",
        );
    });
    assert!(err.contains("pose_left/0.txt:2:"), "{err}");

    let err = open_error("scaled-pose", |d| {
        write(
            &d.join("frames/pose_left/0.txt"),
            b"2 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n",
        );
    });
    assert!(
        err.contains("pose_left/0.txt") && err.contains("not a rotation"),
        "{err}"
    );

    let err = open_error("missing-pose", |d| {
        std::fs::remove_file(d.join("frames/pose_left/0.txt")).unwrap();
    });
    assert!(err.contains("pose_left/0.txt"), "{err}");

    let err = open_error("bad-name", |d| {
        write_png(&d.join("frames/color_left/left_3.png"), &colour(8, 6, 3));
    });
    assert!(
        err.contains("left_3.png") && err.contains("frame number"),
        "{err}"
    );

    let err = open_error("no-frames", |d| {
        std::fs::remove_dir_all(d.join("frames/color_left")).unwrap();
        std::fs::create_dir_all(d.join("frames/color_left")).unwrap();
    });
    assert!(
        err.contains("color_left") && err.contains("no frames"),
        "{err}"
    );
}

#[test]
fn roots_and_wrong_image_sizes_are_refused() {
    let root = scratch("scenenet-root");
    write_scene(&root.join("scenes"), "s", &[0]);
    let err = ScenenetDataset::open(&root).unwrap_err().to_string();
    assert!(err.contains("scenes/<id>"), "{err}");

    let dir = root.join("scenes/s");
    let path = dir.join("frames/depth_left/0.png");
    let small = Image {
        width: 4,
        height: 3,
        data: vec![1000u16; 12],
    };
    write(&path, &encode_u16_png(&small, &path).unwrap());
    let dataset = ScenenetDataset::open(&dir).unwrap();
    let err = dataset.depth(0).unwrap_err().to_string();
    assert!(
        err.contains("depth_left/0.png") && err.contains("4x3"),
        "{err}"
    );
    std::fs::remove_dir_all(&root).unwrap();
}

/// A scene with one of its files replaced by damaged bytes (issue 23): opening it and
/// reading every frame, depth and pose either works or fails naming the scene folder;
/// nothing panics.
mod damaged {
    use super::*;
    use proptest::prelude::*;

    /// The files of a two-frame scene that a damaged copy may replace.
    const FILES: [&str; 4] = [
        "s.txt",
        "frames/pose_left/0.txt",
        "frames/color_left/1.png",
        "frames/depth_left/1.png",
    ];

    fn read_all(dir: &Path) -> Result<(), planeloc_io::IoError> {
        let dataset = ScenenetDataset::open(dir)?;
        for i in 0..dataset.len() {
            dataset.frame(i)?;
            dataset.depth(i)?;
            let _ = dataset.groundtruth(i);
        }
        dataset.require_groundtruth().map(|_| ())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn damaged_scene_files_are_errors_naming_the_scene(
            which in 0..FILES.len(),
            cut in any::<prop::sample::Index>(),
            noise in prop::collection::vec(any::<u8>(), 0..24),
        ) {
            let root = scratch("scenenet-damaged");
            let dir = write_scene(&root, "s", &[0, 1]);
            let path = dir.join(FILES[which]);
            let mut bytes = std::fs::read(&path).unwrap();
            bytes.truncate(cut.index(bytes.len() + 1));
            bytes.extend(&noise);
            std::fs::write(&path, &bytes).unwrap();
            if let Err(e) = read_all(&dir) {
                let text = e.to_string();
                prop_assert!(text.contains("scenenet-damaged"), "{text}");
            }
            std::fs::remove_dir_all(&root).unwrap();
        }
    }
}
