//! Sensor glitches reaching the RGB-D extraction (issue 23), each with a defined behaviour:
//! - NaN, ±∞ and negative depth are "no reading", exactly like 0: the segments equal those of
//!   the same frame with those pixels set to 0;
//! - an all-zero depth image gives no segments (not an error: a sensor can see nothing);
//! - a zero-size frame gives no segments;
//! - colour and depth of different sizes, or images of another size than the camera's, are
//!   errors naming the frame's time stamp and both sizes.

use planeloc::camera::PinholeCamera;
use planeloc::config::ExtractConfig;
use planeloc::extract::ExtractError;
use planeloc::extract::rgbd::extract_rgbd;
use planeloc::{Image, RgbdFrame};

/// A 160×120 view of two walls meeting in a corner (left half at 2 m, right half sloping).
fn corner_frame() -> RgbdFrame {
    let camera = PinholeCamera {
        fx: 130.0,
        fy: 130.0,
        cx: 79.5,
        cy: 59.5,
        width: 160,
        height: 120,
    };
    let (w, h) = (160u32, 120u32);
    let depth: Vec<f32> = (0..h)
        .flat_map(|_| {
            (0..w).map(|u| {
                if u < 80 {
                    2.0
                } else {
                    2.0 + (u - 80) as f32 * 0.01
                }
            })
        })
        .collect();
    let rgb = (0..h)
        .flat_map(|_| (0..w).map(|u| if u < 80 { [200, 40, 40] } else { [40, 40, 200] }))
        .collect();
    RgbdFrame {
        timestamp: 7.25,
        camera,
        rgb: Image {
            width: w,
            height: h,
            data: rgb,
        },
        depth: Image {
            width: w,
            height: h,
            data: depth,
        },
    }
}

#[test]
fn non_finite_and_negative_depth_are_no_reading() {
    let config = ExtractConfig::default();
    let clean = corner_frame();
    let baseline = extract_rgbd(&clean, &config).expect("extracts");
    assert!(!baseline.segments.is_empty(), "the corner has planes");
    let mut glitched = clean.clone();
    let mut zeroed = clean;
    let bad = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -1.5];
    for (k, i) in (0..glitched.depth.data.len()).step_by(37).enumerate() {
        glitched.depth.data[i] = bad[k % bad.len()];
        zeroed.depth.data[i] = 0.0;
    }
    let a = extract_rgbd(&glitched, &config).expect("extracts");
    let b = extract_rgbd(&zeroed, &config).expect("extracts");
    assert_eq!(a.segments, b.segments);
}

#[test]
fn empty_depth_and_empty_frames_give_no_segments() {
    let config = ExtractConfig::default();
    let mut blind = corner_frame();
    blind.depth.data.iter_mut().for_each(|d| *d = 0.0);
    assert!(
        extract_rgbd(&blind, &config)
            .expect("no error")
            .segments
            .is_empty()
    );
    let mut empty = corner_frame();
    empty.camera.width = 0;
    empty.camera.height = 0;
    empty.rgb = Image {
        width: 0,
        height: 0,
        data: vec![],
    };
    empty.depth = Image {
        width: 0,
        height: 0,
        data: vec![],
    };
    let result = extract_rgbd(&empty, &config);
    assert!(result.is_ok_and(|e| e.segments.is_empty()));
}

#[test]
fn mismatched_sizes_are_errors_naming_the_frame() {
    let config = ExtractConfig::default();
    let mut frame = corner_frame();
    frame.depth = Image {
        width: 80,
        height: 60,
        data: vec![2.0; 80 * 60],
    };
    let err = extract_rgbd(&frame, &config).expect_err("sizes differ");
    assert!(matches!(err, ExtractError::SizeMismatch { .. }));
    let text = err.to_string();
    assert!(
        text.contains("7.25") && text.contains("160x120") && text.contains("80x60"),
        "{text}"
    );
    let mut other_camera = corner_frame();
    other_camera.camera.width = 640;
    let err = extract_rgbd(&other_camera, &config).expect_err("camera differs");
    assert!(matches!(err, ExtractError::CameraMismatch { .. }), "{err}");
}
