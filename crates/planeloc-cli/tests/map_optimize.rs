//! `planeloc map build --optimize` end to end on the full synthetic workshop `map` loop: 36
//! frames at 1 Hz (`planeloc sim --rate 1`, the 36 s loop with one keyframe per second) are
//! mapped from drifting odometry (1 cm and 0.005 rad of noise per keyframe step, [JAM16]
//! eq. 44) with the pose–plane graph. Checked for every odometry: the refined trajectory
//! `<MAP>.trajectory.tum` is written, parses as a TUM trajectory with one strictly
//! time-ordered pose per mapped frame, and has an ATE against `groundtruth.txt` at most 0.8
//! of the odometry it started from.
//!
//! The odometries: the simulator's own `odometry.txt` and three draws written by the test
//! (`--odometry FILE`, ChaCha8 seeds 0–2). Measured (2-core VM, the default extraction on
//! cells of 3 pixels): 49.6 → 37.9 mm (0.76×), 77.0 → 33.8 (0.44×), 77.4 → 43.7 (0.56×),
//! 93.6 → 38.9 mm (0.42×); with every pixel 37.1, 33.5, 43.4 and 31.4 mm; before the refinement
//! kept only segments of ≥ 0.4 m², used the Huber kernel and kept the closest segment as a
//! track's reference, `odometry.txt` went 49.6 → 51.2 mm. What the planes of this loop can
//! fix at all is studied in `crates/planeloc-sim/tests/optimized_map.rs`.

mod support;

use std::path::{Path, PathBuf};

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use support::{planeloc_ok, s};

use planeloc::Pose;
use planeloc::slam::TrajectoryErrors;
use planeloc::trajectory::{Drift, drifting_odometry};
use planeloc_io::{StampedPose, read_tum, write_tum};

/// Frames of the sequence (the workshop's 36 s `map` loop at 1 Hz).
const FRAMES: usize = 36;
/// Per-keyframe odometry noise: metres, radians.
const DRIFT: Drift = Drift {
    sigma_translation: 0.01,
    sigma_rotation: 0.005,
};
/// Largest refined / odometry ATE ratio allowed.
const MAX_RATIO: f64 = 0.8;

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

/// Builds the map of `seq` from the odometry file `odometry` with `--optimize`, checks the
/// refined trajectory it writes, and returns the ATE rmse of the odometry and of the
/// refinement.
fn optimize(seq: &Path, odometry: &Path, map: &Path, truth: &[StampedPose]) -> (f64, f64) {
    let stdout = planeloc_ok(&[
        "map",
        "build",
        s(seq),
        "--odometry",
        s(odometry),
        "--optimize",
        "--odometry-sigma",
        "0.01",
        "0.005",
        "--out",
        s(map),
    ]);
    println!("{stdout}");
    assert!(stdout.contains("pose–plane graph"), "{stdout}");
    assert!(map.exists(), "no map written");

    let mut refined_path = map.as_os_str().to_owned();
    refined_path.push(".trajectory.tum");
    let refined = read_tum(Path::new(&refined_path)).expect("the refined trajectory is TUM-valid");
    assert_eq!(refined.len(), FRAMES, "one pose per mapped frame");
    assert!(refined.windows(2).all(|w| w[0].timestamp < w[1].timestamp));
    assert!(refined.iter().all(|p| {
        p.t_world_cam
            .translation
            .vector
            .iter()
            .all(|v| v.is_finite())
    }));
    let odometry = read_tum(odometry).expect("odometry");
    let (refined_poses, truth_r) = paired(&refined, truth);
    let (odometry_poses, truth_o) = paired(&odometry, truth);
    assert_eq!(refined_poses.len(), FRAMES);
    let before = TrajectoryErrors::between(&odometry_poses, &truth_o)
        .ate
        .rmse;
    let after = TrajectoryErrors::between(&refined_poses, &truth_r).ate.rmse;
    (before, after)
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
        "--rate",
        "1",
        "--seed",
        "7",
        "--drift",
        "0.01",
        "0.005",
        "--out",
        s(&seq),
    ]);
    let truth = read_tum(&seq.join("groundtruth.txt")).expect("ground truth");
    let mut odometries = vec![seq.join("odometry.txt")];
    for seed in 0..3u64 {
        let drawn = drifting_odometry(&truth, &DRIFT, &mut ChaCha8Rng::seed_from_u64(seed));
        let path = dir.join(format!("odometry-{seed}.tum"));
        write_tum(&path, &drawn).expect("odometry written");
        odometries.push(path);
    }
    let mut failures = Vec::new();
    for (i, odometry) in odometries.iter().enumerate() {
        let (before, after) = optimize(&seq, odometry, &dir.join(format!("w{i}.map")), &truth);
        println!(
            "{}: ATE rmse odometry {:.1} mm -> refined {:.1} mm ({:.2}x)",
            odometry.display(),
            1e3 * before,
            1e3 * after,
            after / before
        );
        if after > MAX_RATIO * before {
            failures.push((odometry.clone(), before, after));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        failures.is_empty(),
        "refined ATE above {MAX_RATIO} of the odometry's: {failures:?}"
    );
}
