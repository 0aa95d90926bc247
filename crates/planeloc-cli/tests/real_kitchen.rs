//! Real Kinect data end to end with the default preset: the 7-Scenes redkitchen sequence in
//! `../shared/data` (1000 frames, ground truth from KinectFusion).
//!
//! - Recognition: the global map from frames 0–499, local maps of 15 frames from frames
//!   500–999, one every 15 and one every 5 frames. The PlaneLoc criterion must accept at least
//!   70 % of the queries with no incorrect pose, and the recognized poses (refined against the
//!   map) must have median errors within 5 cm and 2°. These windows are the test half; the
//!   preset's thresholds were chosen on the other half (map 0–249, windows 250–499) and on
//!   the simulated worlds of seed 3 (`planeloc::localize::decision`).
//! - A recording as it comes off a robot: a copy of frames 0–299 whose ground truth drops
//!   samples (a 0.07 s gap, bridged by interpolation, and a 0.37 s gap, whose frames leave
//!   their windows) and one of whose colour images is corrupt; `map build`, `localize` and
//!   `eval` all run through, warn about the image and count what they left out.
//!
//! Skipped when the data is absent (a failure when `CI` is set: `planeloc_testdata`).

mod support;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use planeloc_testdata::{REDKITCHEN, shared_data};
use support::{evaluate, planeloc, planeloc_ok, s, scratch};

/// The recognition figures of one run under one criterion, from `eval.json`.
struct Figures {
    queries: u64,
    correct: u64,
    incorrect: u64,
    median_translation_m: f64,
    median_rotation_deg: f64,
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values.get(values.len() / 2).copied().unwrap_or(f64::NAN)
}

fn figures(eval: &serde_json::Value) -> Figures {
    let summary = &eval["summary"];
    let count = |key: &str| summary[key].as_u64().expect("a count");
    let errors = |key: &str| -> Vec<f64> {
        eval["queries"]
            .as_array()
            .expect("queries")
            .iter()
            .filter(|q| q["outcome"] == "correct")
            .filter_map(|q| q["error"][key].as_f64())
            .collect()
    };
    Figures {
        queries: count("queries"),
        correct: count("correct"),
        incorrect: count("incorrect"),
        median_translation_m: median(errors("translation_m")),
        median_rotation_deg: median(errors("rotation_deg")),
    }
}

#[test]
fn redkitchen_is_recognized_without_incorrect_poses() {
    let Some(data) = shared_data(REDKITCHEN) else {
        return;
    };
    let dir = scratch("redkitchen");
    let map = dir.join("global.map");
    planeloc_ok(&[
        "map",
        "build",
        s(&data),
        "--frames",
        "0..500",
        "--out",
        s(&map),
    ]);
    let groundtruth = data.join("groundtruth.txt");
    let mut failures = String::new();
    for every in ["15", "5"] {
        let results = dir.join(format!("every-{every}"));
        planeloc_ok(&[
            "localize",
            s(&map),
            s(&data),
            "--frames",
            "500..1000",
            "--window",
            "15",
            "--every",
            every,
            "--out",
            s(&results),
        ]);
        for criterion in ["planeloc2", "5cm5deg"] {
            evaluate(&results, &groundtruth, criterion);
        }
        let f = figures(&evaluate(&results, &groundtruth, "planeloc"));
        println!(
            "every {every}: {} of {} correct, {} incorrect, median error {:.3} m {:.2}°",
            f.correct, f.queries, f.incorrect, f.median_translation_m, f.median_rotation_deg
        );
        if f.incorrect > 0 {
            let _ = writeln!(failures, "every {every}: {} incorrect", f.incorrect);
        }
        if (f.correct as f64) < 0.7 * f.queries as f64 {
            let _ = writeln!(
                failures,
                "every {every}: {} of {} correct, at least 70 % expected",
                f.correct, f.queries
            );
        }
        if !(f.median_translation_m <= 0.05 && f.median_rotation_deg <= 2.0) {
            let _ = writeln!(
                failures,
                "every {every}: median error {:.3} m {:.2}°, at most 0.05 m and 2° expected",
                f.median_translation_m, f.median_rotation_deg
            );
        }
    }
    assert!(failures.is_empty(), "{failures}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A copy of the first `frames` frames of `data` in `dir`: lists and camera copied, images
/// linked, ground truth without the lines of `drop_frames`, and the colour image of frame
/// `corrupt` replaced by bytes that are no JPEG. Returns the corrupted image's path.
fn recording_with_faults(
    data: &Path,
    dir: &Path,
    frames: usize,
    drop_frames: &[std::ops::Range<usize>],
    corrupt: usize,
) -> PathBuf {
    let read = |name: &str| std::fs::read_to_string(data.join(name)).expect("dataset file");
    let data_lines = |text: &str| -> Vec<String> {
        text.lines()
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
            .take(frames)
            .map(str::to_owned)
            .collect()
    };
    for folder in ["rgb", "depth"] {
        std::fs::create_dir_all(dir.join(folder)).expect("image folder");
    }
    let mut corrupted = PathBuf::new();
    for list in ["rgb.txt", "depth.txt"] {
        let lines = data_lines(&read(list));
        for (i, line) in lines.iter().enumerate() {
            let file = line.split_whitespace().nth(1).expect("an image path");
            let target = dir.join(file);
            if list == "rgb.txt" && i == corrupt {
                std::fs::write(&target, b"not a JPEG: the write was cut short").expect("write");
                corrupted = target;
            } else {
                std::os::unix::fs::symlink(data.join(file), &target).expect("link");
            }
        }
        std::fs::write(dir.join(list), lines.join("\n") + "\n").expect("list");
    }
    std::fs::copy(data.join("camera.yaml"), dir.join("camera.yaml")).expect("camera.yaml");
    let kept: Vec<String> = data_lines(&read("groundtruth.txt"))
        .into_iter()
        .enumerate()
        .filter(|(i, _)| !drop_frames.iter().any(|r| r.contains(i)))
        .map(|(_, l)| l)
        .collect();
    std::fs::write(dir.join("groundtruth.txt"), kept.join("\n") + "\n").expect("groundtruth");
    corrupted
}

#[test]
fn a_recording_with_ground_truth_gaps_and_a_corrupt_image_runs_through() {
    let Some(data) = shared_data(REDKITCHEN) else {
        return;
    };
    let dir = scratch("faulty-recording");
    let recording = dir.join("recording");
    // frame 60 (0.07 s between samples: interpolated), 200–209 (0.37 s: no truth)
    let corrupt_frame = 230;
    let corrupted =
        recording_with_faults(&data, &recording, 300, &[60..61, 200..210], corrupt_frame);
    let map = dir.join("global.map");
    let built = planeloc_ok(&[
        "map",
        "build",
        s(&recording),
        "--frames",
        "0..150",
        "--out",
        s(&map),
    ]);
    assert!(
        built.contains("150 frames (0 without a pose, 0 unreadable skipped)"),
        "frame 60 gets an interpolated pose: {built}"
    );
    let results = dir.join("results");
    let run = planeloc(&[
        "localize",
        s(&map),
        s(&recording),
        "--frames",
        "150..300",
        "--window",
        "15",
        "--every",
        "15",
        "--out",
        s(&results),
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "localize failed: {stderr}");
    assert!(
        stderr.contains(&format!("frame {corrupt_frame} skipped"))
            && stderr.contains(s(&corrupted)),
        "the warning names the frame and the file: {stderr}"
    );
    assert!(stderr.contains("1 unreadable frames left out"), "{stderr}");
    // 140 frames with truth in 150..300: windows of 15 every 15 give 9 queries
    let eval = evaluate(&results, &recording.join("groundtruth.txt"), "planeloc");
    assert_eq!(eval["summary"]["queries"], 9, "{}", eval["summary"]);
    assert_eq!(eval["summary"]["incorrect"], 0, "{}", eval["summary"]);
    assert_eq!(eval["without_groundtruth"], 0);
    // the full trajectory as odometry puts queries into the gap: eval counts them apart
    let results_odometry = dir.join("results-odometry");
    planeloc_ok(&[
        "localize",
        s(&map),
        s(&recording),
        "--odometry",
        s(&data.join("groundtruth.txt")),
        "--frames",
        "150..300",
        "--window",
        "15",
        "--every",
        "5",
        "--out",
        s(&results_odometry),
    ]);
    let eval = evaluate(
        &results_odometry,
        &recording.join("groundtruth.txt"),
        "planeloc",
    );
    let without = eval["without_groundtruth"].as_u64().expect("a count");
    assert!(
        without >= 2,
        "queries at frames 200-209 have no truth: {without}"
    );
    assert_eq!(eval["summary"]["incorrect"], 0, "{}", eval["summary"]);
    let _ = std::fs::remove_dir_all(&dir);
}
