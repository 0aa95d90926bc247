//! Helpers shared by the integration tests: scratch folders and small synthetic frames.
#![allow(dead_code, missing_docs, clippy::unwrap_used)]

use std::path::PathBuf;

use planeloc::{Image, PinholeCamera, Pose, RgbdFrame};

/// A fresh, empty scratch folder unique to this test process and `name`.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("planeloc-io-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// An 8×6 camera, so that tests write tiny images.
pub fn tiny_camera() -> PinholeCamera {
    PinholeCamera {
        fx: 10.0,
        fy: 10.5,
        cx: 3.5,
        cy: 2.5,
        width: 8,
        height: 6,
    }
}

/// A frame whose pixels depend on `k`, with a hole (depth 0) at (0, 0).
pub fn tiny_frame(timestamp: f64, k: u8) -> RgbdFrame {
    let camera = tiny_camera();
    let n = camera.pixel_count();
    let rgb = Image {
        width: camera.width,
        height: camera.height,
        data: (0..n)
            .map(|i| [i as u8, k, (i as u8).wrapping_mul(7)])
            .collect(),
    };
    let depth = Image {
        width: camera.width,
        height: camera.height,
        data: (0..n)
            .map(|i| {
                if i == 0 {
                    0.0
                } else {
                    0.5 + 0.0371 * i as f32 + 0.01 * f32::from(k)
                }
            })
            .collect(),
    };
    RgbdFrame {
        timestamp,
        camera,
        rgb,
        depth,
    }
}

/// A pose that depends on `k`.
pub fn pose(k: f64) -> Pose {
    Pose::new(
        nalgebra::Vector3::new(k, -0.5 * k, 1.0),
        nalgebra::Vector3::new(0.1 * k, 0.2, -0.3 * k),
    )
}

/// Labels that depend on `k`.
pub fn tiny_labels(k: u16) -> Image<u16> {
    let camera = tiny_camera();
    Image {
        width: camera.width,
        height: camera.height,
        data: (0..camera.pixel_count() as u16)
            .map(|i| (i % 3) * k)
            .collect(),
    }
}
