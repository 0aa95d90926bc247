//! Where the tests and benchmarks find the real sensor data, and what they do when it is
//! absent.
//!
//! The data lives beside the repository, in `../shared/data/<folder>` relative to its root
//! (7-Scenes redkitchen, TUM fr3/cabinet keyframes, Middlebury Motorcycle; each folder has a
//! README). A developer's checkout may lack it: a test then skips with a message. In CI it
//! must not silently pass, so when the `CI` environment variable is set a missing folder is a
//! failure.

use std::path::{Path, PathBuf};

/// The 7-Scenes redkitchen sequence (1000 Kinect frames, TUM layout).
pub const REDKITCHEN: &str = "7scenes-redkitchen";
/// The TUM fr3/cabinet keyframes (58 Kinect keyframes, TUM layout).
pub const CABINET: &str = "tum-fr3-cabinet-keyframes";
/// The Middlebury Motorcycle pair (quarter size, with ground-truth disparity).
pub const MIDDLEBURY: &str = "middlebury-motorcycle-quarter";

/// `../shared/data` relative to the repository root.
pub fn shared_data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")
}

/// The folder `name` of the shared data, or `None` (after printing why the caller skips)
/// when it is absent.
///
/// # Panics
/// When the folder is absent and the `CI` environment variable is set: CI has the data, and
/// a real-data test that skipped there would pass without testing anything.
pub fn shared_data(name: &str) -> Option<PathBuf> {
    let dir = shared_data_dir().join(name);
    if dir.is_dir() {
        return Some(dir);
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "{} is absent but CI is set: real-data tests must not skip in CI",
        dir.display()
    );
    println!("skipping: {} is absent", dir.display());
    None
}
