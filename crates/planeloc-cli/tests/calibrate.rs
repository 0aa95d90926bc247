//! `planeloc calibrate` ([ACC22] §VI-B): thresholds from a small simulated stereo training
//! dataset (320×240 workshop) are written as a configuration overlay that
//! `planeloc localize --config` reads back exactly: localizing the same windows with it gives
//! the training outcome the command printed, with no incorrect pose. Bad arguments give one
//! clear error and write nothing. (Calibrating on one scene and evaluating on another is
//! `planeloc-sim/tests/stereo_localize.rs`.)

mod support;

use std::path::Path;

use support::{evaluate, planeloc_err, planeloc_ok, s, scratch, simulate_stereo_workshop};

/// A map of the workshop of `seed` and a query sequence in it.
fn scene(dir: &Path, seed: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let (map_seq, query_seq) = (
        dir.join(format!("map-{seed}")),
        dir.join(format!("query-{seed}")),
    );
    simulate_stereo_workshop(&map_seq, "map", "40", "1", seed);
    simulate_stereo_workshop(&query_seq, "query", "30", "1", seed);
    let global = dir.join(format!("global-{seed}.map"));
    planeloc_ok(&["map", "build", s(&map_seq), "--out", s(&global)]);
    (global, query_seq)
}

#[test]
fn calibrated_overlay_reads_back_and_reproduces_the_training_outcome() {
    let dir = scratch("calibrate");
    let (train_map, train_seq) = scene(&dir, "5");
    let overlay = dir.join("calibrated.toml");
    let table = planeloc_ok(&[
        "calibrate",
        s(&train_map),
        s(&train_seq),
        "--window",
        "4",
        "--out",
        s(&overlay),
    ]);
    println!("{table}");
    for key in [
        "localize.candidates.max_relative_descriptor_distance",
        "localize.solver.max_rms_residual",
        "localize.checks.min_score",
        "localize.checks.min_matched_ratio",
    ] {
        assert!(
            table.contains(key),
            "{key} missing from the table:\n{table}"
        );
    }
    let training = table
        .lines()
        .find_map(|l| l.strip_prefix("training queries with the calibrated configuration: "))
        .expect("training line");
    let correct: usize = training
        .split(' ')
        .next()
        .and_then(|n| n.parse().ok())
        .expect("correct count");
    assert!(correct > 0 && training.contains(" 0 incorrect,"), "{table}");
    let text = std::fs::read_to_string(&overlay).expect("overlay written");
    assert!(text.starts_with("preset = \"planeloc2\""), "{text}");
    assert!(text.contains("[localize.checks]"), "{text}");
    // the overlay is what `config` and `localize` read
    let shown = planeloc_ok(&["config", "--file", s(&overlay)]);
    assert!(shown.contains("min_score"), "{shown}");

    let results = dir.join("results");
    planeloc_ok(&[
        "localize",
        s(&train_map),
        s(&train_seq),
        "--window",
        "4",
        "--config",
        s(&overlay),
        "--out",
        s(&results),
    ]);
    // judged by the criterion the calibration used (PlaneLoc2's 0.5 m / 10° for a stereo
    // map): under another one the training outcome is not what the thresholds were set for
    let eval = evaluate(&results, &train_seq.join("groundtruth.txt"), "planeloc2");
    assert_eq!(eval["summary"]["incorrect"], 0, "{}", eval["summary"]);
    assert_eq!(
        eval["summary"]["correct"].as_u64(),
        Some(correct as u64),
        "localize --config gives the calibrated training outcome: {}",
        eval["summary"]
    );

    // bad arguments: one clear error, nothing written
    let refused = dir.join("refused.toml");
    let err = planeloc_err(&[
        "calibrate",
        s(&train_map),
        s(&train_seq),
        "--safety-factor",
        "0.5",
        "--out",
        s(&refused),
    ]);
    assert!(err.contains("--safety-factor must be at least 1"), "{err}");
    let err = planeloc_err(&[
        "calibrate",
        s(&train_map),
        s(&train_seq),
        "--window",
        "100",
        "--out",
        s(&refused),
    ]);
    assert!(err.contains("no query window"), "{err}");
    assert!(!refused.exists());
    std::fs::remove_dir_all(&dir).expect("clean up");
}
