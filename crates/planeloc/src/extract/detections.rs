//! Segments from the planar detections of a learned detector (Stereo Plane R-CNN, [ACC22]
//! §IV; SPEC §5).
//!
//! The detector's exporter gives per image a label image (detection id per pixel), one plane
//! `π = (n, −d)` and one 64-D appearance descriptor per detection, a depth image and a
//! per-pixel depth standard deviation `σ_z`. [`segments_from_detections`] turns every
//! detection with at least `stereo.min_detection_pixels` pixels (the exporter's 500) into a
//! [`Segment`]: its pixels with valid depth are back-projected, each point gets the
//! covariance `diag(σ_xy², σ_xy², σ_z²)` ([ACC22] eq. 5, `σ_xy = stereo.point_sigma_xy`), and
//! the points are aggregated with [`UncertainStats`] (eq. 6). The segment's statistics are
//! [`UncertainStats::total`], so plane fits and `f_(i,j)` see the point uncertainty.
//!
//! Deliberate choices:
//! - The plane is the exported one (oriented toward the camera), not a refit of the points:
//!   the network's plane branch is what [ACC22] uses.
//! - The 64-D descriptor becomes the segment's learned descriptor ([`Segment::descriptor`])
//!   as exported.
//! - The colour histogram is computed from the left image when one is given (the exporter
//!   writes none; the reader may add the dataset's image), and is empty otherwise.
//! - The hull is built from the points projected on the exported plane with the RGB-D
//!   extractor's hull parameters (`extract.hull_*`); detections without a hull are dropped.

use nalgebra::{Matrix3, Point3};

use super::descriptor::ColorHistogram;
use crate::camera::PinholeCamera;
use crate::config::Config;
use crate::frame::{DepthImage, Image, RgbImage};
use crate::geometry::{Plane, SegmentHull, UncertainStats};
use crate::segment::{PixelMask, Segment, voxel_downsample};

/// One planar detection of the exporter: plane and descriptor.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// The detected plane in the camera frame (exported as `[n, −d]`).
    pub plane_in_cam: Plane,
    /// The learned appearance descriptor (64 values in [ACC22]).
    pub descriptor: Vec<f32>,
}

/// Everything the exporter gives for one image, in the camera frame.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectionFrame {
    /// Intrinsics of the (left) camera; its size is the images' size.
    pub camera: PinholeCamera,
    /// Detection index per pixel, `None` where no detection covers the pixel.
    pub labels: Image<Option<u32>>,
    /// Depth in metres, `0` or non-finite = no reading.
    pub depth: DepthImage,
    /// Standard deviation of the depth in metres.
    pub depth_sigma: DepthImage,
    /// The detections, indexed by the label values.
    pub detections: Vec<Detection>,
    /// The left colour image, when known (used for the colour histogram only).
    pub rgb: Option<RgbImage>,
}

/// A segment built from one detection, with what the `Segment` type does not hold.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectedSegment {
    /// The segment, in the camera frame.
    pub segment: Segment,
    /// Statistics of the points with their covariances ([ACC22] eq. 6).
    pub uncertain: UncertainStats,
    /// Index of the detection in [`DetectionFrame::detections`].
    pub detection: usize,
}

/// One segment per detection with enough pixels and a hull, in detection order.
pub fn segments_from_detections(frame: &DetectionFrame, config: &Config) -> Vec<DetectedSegment> {
    let pixels = pixels_per_detection(frame);
    frame
        .detections
        .iter()
        .zip(pixels)
        .enumerate()
        .filter(|(_, (_, px))| px.len() >= config.stereo.min_detection_pixels)
        .filter_map(|(index, (detection, px))| build(frame, index, detection, &px, config))
        .collect()
}

/// Pixel indices of every detection (labels out of range are ignored).
fn pixels_per_detection(frame: &DetectionFrame) -> Vec<Vec<u32>> {
    let mut pixels = vec![Vec::new(); frame.detections.len()];
    for (i, label) in frame.labels.data.iter().enumerate() {
        if let Some(list) = label.and_then(|l| pixels.get_mut(l as usize)) {
            list.push(i as u32);
        }
    }
    pixels
}

/// The back-projected point of pixel `i` with its covariance, `None` without valid depth.
fn point_with_covariance(
    frame: &DetectionFrame,
    i: u32,
    sigma_xy: f64,
) -> Option<(Point3<f64>, Matrix3<f64>)> {
    let z = f64::from(*frame.depth.data.get(i as usize)?);
    let sigma_z = f64::from(*frame.depth_sigma.data.get(i as usize)?);
    if !(z.is_finite() && z > 0.0 && sigma_z.is_finite()) {
        return None;
    }
    let width = frame.labels.width.max(1);
    let (u, v) = (f64::from(i % width), f64::from(i / width));
    let point = frame.camera.back_project(u, v, z);
    let covariance = Matrix3::from_diagonal(&nalgebra::Vector3::new(
        sigma_xy * sigma_xy,
        sigma_xy * sigma_xy,
        sigma_z * sigma_z,
    ));
    Some((point, covariance))
}

/// The segment of one detection; `None` when too few pixels have depth or there is no hull.
fn build(
    frame: &DetectionFrame,
    index: usize,
    detection: &Detection,
    pixels: &[u32],
    config: &Config,
) -> Option<DetectedSegment> {
    let sigma_xy = config.stereo.point_sigma_xy;
    let measured: Vec<(Point3<f64>, Matrix3<f64>)> = pixels
        .iter()
        .filter_map(|&i| point_with_covariance(frame, i, sigma_xy))
        .collect();
    if measured.len() < 3 {
        return None;
    }
    let uncertain = UncertainStats::from_points(&measured);
    let points: Vec<Point3<f64>> = measured.iter().map(|(p, _)| *p).collect();
    let plane = detection.plane_in_cam.facing(&Point3::origin());
    let extract = &config.extract;
    let hull = SegmentHull::from_points(
        &plane,
        &points,
        extract.hull_voxel,
        extract.hull_alpha,
        extract.hull_simplify_stop.sqrt(),
    )?;
    let histogram = ColorHistogram::from_colors(
        frame.rgb.iter().flat_map(|rgb| {
            pixels
                .iter()
                .filter_map(|&i| rgb.data.get(i as usize).copied())
        }),
        extract.hist_hue_bins as u32,
        extract.hist_sat_bins as u32,
    );
    let mask = PixelMask::from_indices(frame.labels.width, frame.labels.height, pixels);
    Some(DetectedSegment {
        segment: Segment {
            stats: uncertain.total(),
            plane,
            hull,
            points: voxel_downsample(&points, extract.points_voxel),
            histogram,
            image_area_px: pixels.len() as u32,
            mask,
            descriptor: Some(detection.descriptor.clone()),
        },
        uncertain,
        detection: index,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Unit, Vector3};

    /// A 64×48 frame looking at the wall `z = 2`: detection 0 covers the left half,
    /// detection 1 a 10×10 square, the rest unlabelled.
    fn wall_frame() -> DetectionFrame {
        let camera = PinholeCamera {
            fx: 50.0,
            fy: 50.0,
            cx: 32.0,
            cy: 24.0,
            width: 64,
            height: 48,
        };
        let mut labels = Image::filled(64, 48, None);
        for y in 0..48 {
            for x in 0..64 {
                let i = labels.index(x, y);
                labels.data[i] = if x < 32 {
                    Some(0)
                } else if (40..50).contains(&x) && y < 10 {
                    Some(1)
                } else {
                    None
                };
            }
        }
        // Normal pointing away from the camera: the builder must flip it.
        let away = Plane::new(Unit::new_normalize(Vector3::z()), 2.0);
        DetectionFrame {
            camera,
            labels,
            depth: Image::filled(64, 48, 2.0),
            depth_sigma: Image::filled(64, 48, 0.1),
            detections: vec![
                Detection {
                    plane_in_cam: away,
                    descriptor: vec![0.5; 64],
                },
                Detection {
                    plane_in_cam: away,
                    descriptor: vec![1.0; 64],
                },
            ],
            rgb: Some(Image::filled(64, 48, [200, 10, 10])),
        }
    }

    #[test]
    fn builds_large_detections_with_uncertainty() {
        let frame = wall_frame();
        let config = Config::default();
        let segments = segments_from_detections(&frame, &config);
        // Detection 1 has 100 < 500 pixels.
        assert_eq!(segments.len(), 1);
        let s = &segments[0];
        assert_eq!(s.detection, 0);
        assert_eq!(s.segment.image_area_px, 32 * 48);
        assert_eq!(s.segment.descriptor, Some(vec![0.5; 64]));
        assert!(
            s.segment.plane.normal.z < -0.99,
            "normal must face the camera"
        );
        assert!((s.segment.plane.d + 2.0).abs() < 1e-9);
        assert!((s.uncertain.mean().z - 2.0).abs() < 1e-6);
        let cov = s.uncertain.covariance();
        // Depth spread of the points is zero: the z variance is σ_z² = 0.01 (eq. 6).
        assert!((cov[(2, 2)] - 0.01).abs() < 1e-5, "{cov}");
        assert!(s.segment.area_m2() > 0.5 * (32.0 * 48.0) * (2.0f64 / 50.0).powi(2));
        assert!(s.segment.histogram.values.iter().sum::<f64>() > 0.0);
    }

    #[test]
    fn pixels_without_depth_are_skipped_and_threshold_applies() {
        let mut frame = wall_frame();
        frame.depth = Image::filled(64, 48, 0.0);
        assert!(segments_from_detections(&frame, &Config::default()).is_empty());
        let mut config = Config::default();
        config.stereo.min_detection_pixels = 50;
        let frame = wall_frame();
        assert_eq!(segments_from_detections(&frame, &config).len(), 2);
    }
}
