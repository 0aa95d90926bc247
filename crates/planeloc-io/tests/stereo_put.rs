//! StereoWriter → StereoDataset round trip, and the PUT RGB-D/Workshop reader on a small
//! index-paired folder written here.
#![allow(clippy::unwrap_used)] // helpers outside #[test] fns panic on setup failure by design

mod common;

use std::path::Path;

use common::{pose, scratch, tiny_camera, tiny_frame};
use planeloc::{Image, StereoFrame, StereoRig};
use planeloc_io::atomic::write_atomic;
use planeloc_io::images::{depth_to_u16, encode_rgb_png, encode_u16_png};
use planeloc_io::{PutDataset, StereoDataset, StereoWriter};

fn rig() -> StereoRig {
    StereoRig {
        camera: tiny_camera(),
        baseline: 0.12,
    }
}

fn stereo_frame(timestamp: f64, k: u8) -> StereoFrame {
    let rgbd = tiny_frame(timestamp, k);
    let mut right = rgbd.rgb.clone();
    right.data.reverse();
    StereoFrame {
        timestamp,
        rig: rig(),
        left: rgbd.rgb,
        right,
    }
}

#[test]
fn stereo_sequence_round_trips() {
    let root = scratch("stereo");
    let dir = root.join("seq");
    let mut writer = StereoWriter::create(&dir, &rig()).unwrap();
    for k in 0..2u8 {
        writer
            .add_frame(&stereo_frame(5.0 + f64::from(k), k), &pose(f64::from(k)))
            .unwrap();
    }
    let mut wrong = stereo_frame(9.0, 0);
    wrong.right = Image::filled(2, 2, [0, 0, 0]);
    let err = writer
        .add_frame(&wrong, &pose(0.0))
        .unwrap_err()
        .to_string();
    assert!(err.contains("right") && err.contains("2x2"), "{err}");
    let (w, h) = (rig().camera.width, rig().camera.height);
    let labels = Image::filled(w, h, 7u16);
    writer.add_labels(6.0, &labels).unwrap();
    let err = writer.add_labels(7.5, &labels).unwrap_err().to_string();
    assert!(err.contains("no frame was added"), "{err}");
    writer.finish().unwrap();
    let listed = std::fs::read_to_string(dir.join("labels.txt")).unwrap();
    assert!(listed.contains("labels/6.000000.png"), "{listed}");
    let read_back = planeloc_io::images::read_u16(&dir.join("labels/6.000000.png")).unwrap();
    assert_eq!(read_back, labels);

    let dataset = StereoDataset::open(&dir).unwrap();
    assert_eq!(dataset.len(), 2);
    assert_eq!(*dataset.rig(), rig());
    let frame = dataset.frame(1).unwrap();
    assert_eq!(frame, stereo_frame(6.0, 1));
    assert!(
        dataset
            .groundtruth(1)
            .unwrap()
            .rotation
            .angle_to(&pose(1.0).rotation)
            < 1e-8
    );
    let yaml = std::fs::read_to_string(dir.join("stereo.yaml")).unwrap();
    assert!(yaml.contains("baseline: 0.12\n"), "{yaml}");
    std::fs::remove_dir_all(&root).unwrap();
}

/// Writes a PUT-layout folder of `n` frames (depth scale 1000) with ground truth and VO.
fn write_put(dir: &Path, n: usize) {
    std::fs::create_dir_all(dir.join("rgb")).unwrap();
    std::fs::create_dir_all(dir.join("depth")).unwrap();
    let mut groundtruth = String::new();
    let mut vo = String::new();
    for i in 0..n {
        let frame = tiny_frame(0.0, i as u8);
        let rgb = dir.join(format!("rgb/rgb_{i:05}.png"));
        write_atomic(&rgb, &encode_rgb_png(&frame.rgb, &rgb).unwrap()).unwrap();
        let depth = dir.join(format!("depth/depth_{i:05}.png"));
        write_atomic(
            &depth,
            &encode_u16_png(&depth_to_u16(&frame.depth, 1000.0), &depth).unwrap(),
        )
        .unwrap();
        let t = pose(i as f64);
        let (v, q) = (t.translation.vector, t.rotation.quaternion());
        let values = format!("{} {} {} {} {} {} {}", v.x, v.y, v.z, q.i, q.j, q.k, q.w);
        groundtruth.push_str(&format!("{i} {values}\n"));
        let stamp = if i == 1 { -1.0 } else { i as f64 * 0.033 };
        vo.push_str(&format!("{stamp} {values}\n"));
    }
    write_atomic(&dir.join("groundtruth.txt"), groundtruth.as_bytes()).unwrap();
    write_atomic(&dir.join("vo.txt"), vo.as_bytes()).unwrap();
    let yaml = "fx: 10.0\nfy: 10.5\ncx: 3.5\ncy: 2.5\nwidth: 8\nheight: 6\ndepth_scale: 1000\n";
    write_atomic(&dir.join("camera.yaml"), yaml.as_bytes()).unwrap();
}

#[test]
fn put_folder_pairs_by_index_with_ground_truth_and_odometry() {
    let root = scratch("put");
    let dir = root.join("seq1");
    write_put(&dir, 3);
    let dataset = PutDataset::open(&dir).unwrap();
    assert_eq!(dataset.len(), 3);
    assert_eq!(dataset.depth_scale(), 1000.0);
    let frame = dataset.frame(2).unwrap();
    let expected = tiny_frame(0.0, 2);
    assert_eq!(frame.rgb, expected.rgb);
    for (a, b) in frame.depth.data.iter().zip(&expected.depth.data) {
        assert!((a - b).abs() <= 0.5 / 1000.0 + 1e-6);
    }
    assert!((dataset.timestamp(2).unwrap() - 2.0 / 30.0).abs() < 1e-12);
    let gt = dataset.groundtruth(2).unwrap();
    assert!((gt.translation.vector - pose(2.0).translation.vector).norm() < 1e-12);
    assert!(dataset.odometry(0).is_some());
    assert_eq!(
        dataset.odometry(1),
        None,
        "negative VO timestamp marks a failure"
    );
    assert_eq!(dataset.require_groundtruth().unwrap().len(), 3);

    // Bad inputs: unequal counts, a ground truth line too few, no ground truth.
    std::fs::remove_file(dir.join("depth/depth_00002.png")).unwrap();
    let err = PutDataset::open(&dir).unwrap_err().to_string();
    assert!(err.contains("rgb/ holds 3 images and depth/ 2"), "{err}");
    std::fs::remove_file(dir.join("rgb/rgb_00002.png")).unwrap();
    let err = PutDataset::open(&dir).unwrap_err().to_string();
    assert!(
        err.contains("groundtruth.txt")
            && err.contains("holds 3 poses, expected one per frame (2)"),
        "{err}"
    );
    std::fs::remove_file(dir.join("groundtruth.txt")).unwrap();
    std::fs::remove_file(dir.join("vo.txt")).unwrap();
    let dataset = PutDataset::open(&dir).unwrap();
    assert_eq!(dataset.groundtruth(0), None);
    assert!(
        dataset
            .require_groundtruth()
            .unwrap_err()
            .to_string()
            .contains("required")
    );
    std::fs::remove_dir_all(&root).unwrap();
}
