//! `planeloc map build --optimize` end to end: a small simulated workshop sequence with
//! drifting odometry (written by `planeloc sim --drift`: 36 frames at 30 Hz, 1 cm and
//! 0.005 rad of noise per frame) is mapped from `odometry.txt` with
//! the pose–plane graph ([JAM16]); the refined trajectory `<MAP>.trajectory.tum` must be
//! written, parse as a TUM trajectory with one strictly time-ordered pose per mapped frame,
//! and have an ATE against `groundtruth.txt` below 0.8 of the odometry it started from
//! (measured: 51.6 -> 17.8 mm and 31.0 mm with two versions of the segment extraction).

mod support;

use std::path::PathBuf;

use support::{planeloc_ok, s};

use planeloc::Pose;
use planeloc::slam::TrajectoryErrors;
use planeloc_io::{StampedPose, read_tum};

/// Frames of the sequence (the first 1.2 s of the workshop's `map` loop).
const FRAMES: usize = 36;

/// The ground-truth pose at each time stamp of `estimate` (within 1 ms), paired.
fn paired(estimate: &[StampedPose], truth: &[StampedPose]) -> (Vec<Pose>, Vec<Pose>) {
    estimate
        .iter()
        .filter_map(|e| {
            let t = truth
                .iter()
                .find(|t| (t.timestamp - e.timestamp).abs() < 1e-3)?;
            Some((e.t_world_cam, t.t_world_cam))
        })
        .unzip()
}

#[test]
fn optimize_writes_a_tum_trajectory_better_than_the_odometry() {
    let dir: PathBuf =
        std::env::temp_dir().join(format!("planeloc-map-optimize-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    let seq = dir.join("seq");
    planeloc_ok(&[
        "sim",
        "--world",
        "workshop",
        "--frames",
        "36",
        "--seed",
        "7",
        "--drift",
        "0.01",
        "0.005",
        "--out",
        s(&seq),
    ]);
    let map = dir.join("workshop.map");
    let stdout = planeloc_ok(&[
        "map",
        "build",
        s(&seq),
        "--poses",
        "odometry",
        "--optimize",
        "--odometry-sigma",
        "0.01",
        "0.005",
        "--out",
        s(&map),
    ]);
    println!("{stdout}");
    assert!(stdout.contains("pose–plane graph"), "{stdout}");
    assert!(map.exists(), "no map written");

    let refined_path = dir.join("workshop.map.trajectory.tum");
    let refined = read_tum(&refined_path).expect("the refined trajectory is TUM-valid");
    assert_eq!(refined.len(), FRAMES, "one pose per mapped frame");
    assert!(refined.windows(2).all(|w| w[0].timestamp < w[1].timestamp));
    assert!(refined.iter().all(|p| {
        p.t_world_cam
            .translation
            .vector
            .iter()
            .all(|v| v.is_finite())
    }));

    let truth = read_tum(&seq.join("groundtruth.txt")).expect("ground truth");
    let odometry = read_tum(&seq.join("odometry.txt")).expect("odometry");
    let (refined_poses, truth_r) = paired(&refined, &truth);
    let (odometry_poses, truth_o) = paired(&odometry, &truth);
    assert_eq!(refined_poses.len(), FRAMES);
    let before = TrajectoryErrors::between(&odometry_poses, &truth_o).ate;
    let after = TrajectoryErrors::between(&refined_poses, &truth_r).ate;
    println!(
        "ATE rmse odometry {:.1} mm -> refined {:.1} mm",
        1e3 * before.rmse,
        1e3 * after.rmse
    );
    assert!(
        after.rmse < 0.8 * before.rmse,
        "refined ATE {} not below the odometry's {}",
        after.rmse,
        before.rmse
    );
    let _ = std::fs::remove_dir_all(&dir);
}
