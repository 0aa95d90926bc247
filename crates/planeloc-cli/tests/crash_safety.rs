//! Crash safety of `planeloc map build` (issue 23): the process is killed with SIGKILL at
//! random moments while it replaces an existing map (real cabinet keyframes). After every
//! kill the map file must be the old map or the complete new one, byte for byte; after the
//! next successful run no temporary file may be left beside it.
//!
//! Kill times are drawn (fixed seed) from 30 % to 110 % of a measured uninterrupted run, so
//! most land in extraction and some during or after the write; the counts are printed.

mod support;

use std::process::Command;
use std::time::{Duration, Instant};

use planeloc_testdata::{CABINET, shared_data};

use support::{BIN, Lcg, planeloc_ok, s, scratch};

/// Kills per run of the test.
const KILLS: usize = 24;

#[test]
fn a_killed_map_build_leaves_the_old_map_or_the_new_one() {
    let Some(data) = shared_data(CABINET) else {
        return;
    };
    let dir = scratch("crash");
    let map = dir.join("global.map");
    let build = |frames: &str, out: &std::path::Path| {
        vec![
            "map".to_owned(),
            "build".to_owned(),
            s(&data).to_owned(),
            "--frames".to_owned(),
            frames.to_owned(),
            "--out".to_owned(),
            s(out).to_owned(),
        ]
    };
    planeloc_ok(&as_str(&build("0..8", &map)));
    let old = std::fs::read(&map).expect("old map");
    let new_path = dir.join("new.map");
    let clock = Instant::now();
    planeloc_ok(&as_str(&build("0..12", &new_path)));
    let run_time = clock.elapsed();
    let new = std::fs::read(&new_path).expect("new map");
    assert_ne!(old, new);

    let mut draws = Lcg(7);
    let (mut killed, mut finished, mut left_temp) = (0, 0, 0);
    for _ in 0..KILLS {
        let share = 0.3 + 0.8 * draws.uniform();
        let mut child = Command::new(BIN)
            .args(build("0..12", &map))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("planeloc runs");
        std::thread::sleep(Duration::from_secs_f64(run_time.as_secs_f64() * share));
        match child.try_wait().expect("status") {
            Some(_) => finished += 1,
            None => {
                child.kill().expect("SIGKILL");
                child.wait().expect("reaped");
                killed += 1;
            }
        }
        let now = std::fs::read(&map).expect("the map is always there");
        assert!(
            now == old || now == new,
            "the map is neither the old nor the new one"
        );
        left_temp += usize::from(temp_files(&dir) > 0);
        std::fs::write(&map, &old).expect("restore the old map");
    }
    println!(
        "{killed} killed, {finished} finished before the kill, {left_temp} left a temporary \
         file; 0 damaged maps"
    );
    assert!(killed >= KILLS / 2, "too few kills landed: {killed}");
    planeloc_ok(&as_str(&build("0..12", &map)));
    assert_eq!(std::fs::read(&map).expect("map"), new);
    assert_eq!(
        temp_files(&dir),
        0,
        "temporary files left after a successful run"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The arguments as `&str`s.
fn as_str(args: &[String]) -> Vec<&str> {
    args.iter().map(String::as_str).collect()
}

/// Temporary siblings of the map in `dir`.
fn temp_files(dir: &std::path::Path) -> usize {
    std::fs::read_dir(dir)
        .expect("listing")
        .flatten()
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(".global.map.tmp-")
        })
        .count()
}
