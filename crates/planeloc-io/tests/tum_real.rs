//! The TUM fr3/cabinet keyframes in `../shared/data`: association, intrinsics and depth scale.
#![allow(clippy::unwrap_used)] // helpers outside #[test] fns panic on setup failure by design

use planeloc_testdata::{CABINET, shared_data};

use planeloc_io::TumDataset;
use planeloc_io::images::read_u16;

#[test]
fn all_58_keyframes_associate_with_ground_truth_and_depth_is_value_over_5000() {
    let Some(dir) = shared_data(CABINET) else {
        return;
    };
    let dataset = TumDataset::open(&dir).unwrap();
    assert_eq!(dataset.len(), 58);
    let camera = dataset.camera();
    assert_eq!(
        (camera.fx, camera.fy, camera.cx, camera.cy),
        (535.4, 539.2, 320.1, 247.6)
    );
    assert_eq!((camera.width, camera.height), (640, 480));
    let groundtruth = dataset.require_groundtruth().unwrap();
    assert_eq!(groundtruth.len(), 58);
    assert_eq!(dataset.timestamp(0), Some(1341841278.8427));
    let first = groundtruth[0].t_world_cam.translation.vector;
    assert!((first - nalgebra::Vector3::new(-2.5508, 0.9872, 1.1019)).norm() < 1e-12);

    let frame = dataset.frame(0).unwrap();
    assert_eq!((frame.rgb.width, frame.rgb.height), (640, 480));
    let raw = read_u16(&dir.join("depth/1341841278.8427.png")).unwrap();
    let mut valid = 0;
    for (&z, &v) in frame.depth.data.iter().zip(&raw.data) {
        assert_eq!(z, (f64::from(v) / 5000.0) as f32);
        if v > 0 {
            valid += 1;
        }
    }
    assert!(
        valid > raw.data.len() / 2,
        "only {valid} valid depth pixels"
    );
    let last = dataset.frame(57).unwrap();
    assert_eq!(last.timestamp, dataset.timestamp(57).unwrap());
    assert!(dataset.frame(58).is_err());
}
