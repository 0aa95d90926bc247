//! Planar segments from a rectified stereo pair ([RAL22] §III-C eq. 1–6; [ACC22] §IV-A
//! eq. 5–6; SPEC §5).
//!
//! Pipeline:
//! 1. dense disparity with `σ_d` from [`match_stereo`];
//! 2. segmentation of the left image: the RGB-D extractor ([`extract_rgbd`], Felzenszwalb on
//!    grey + depth, patch RANSAC, merging, hulls) runs on the depth `z = f_x b/d` of the pixels
//!    that passed the left–right check (filled pixels carry no measurement);
//! 3. per segment, the pixels become points `(ũ, ṽ, d̃)` of the disparity-normalised space
//!    ([`UvdSpace`], origin at the principal point, `a = normalized_space_scale`); the normal
//!    is the least-squares normal there, and the distance `δ` is re-estimated by a 1-point
//!    RANSAC whose inliers satisfy `|n·p − δ| ≤ τ |δ|` (`τ` =
//!    `plane_distance_ransac_threshold`), then averaged over the inliers; the plane goes back
//!    to the camera frame with `π = Gᵀ π_D̃` ([RAL22] eq. 6), facing the camera;
//! 4. the segment statistics are [`UncertainStats`] of the inlier points with the per-point
//!    covariances `diag(σ_xy², σ_xy², σ_z²)` ([ACC22] eq. 5–6);
//! 5. the segment's view points are its inliers on a [`VIEW_VOXEL`] grid, keeping in each
//!    cell the point with the smallest covariance trace.
//!
//! Deliberate differences from the papers: [RAL22] takes segment masks and normals from a
//! network (PlaneRCNN-style); we segment with the classical RGB-D pipeline on stereo depth,
//! whose hull, histogram and mask we keep (the hull is built with the RGB-D plane, which the
//! UVD refit moves by a few millimetres only). RANSAC candidates are an evenly strided
//! subsample of at most [`RANSAC_CANDIDATES`] inlier offsets, so the result is deterministic.

use std::collections::HashMap;

use nalgebra::{Matrix3, Point3};

use super::ExtractError;
use super::rgbd::extract_rgbd;
use super::stereo::{DisparityMap, StereoError, match_stereo};
use crate::config::{ExtractConfig, StereoConfig};
use crate::frame::{RgbdFrame, StereoFrame};
use crate::geometry::uvd::{UvdError, UvdSpace};
use crate::geometry::{Plane, PointStats, UncertainStats};
use crate::segment::Segment;

/// Edge of the voxel grid of a segment's view points in metres ([ACC22] §IV-A).
pub const VIEW_VOXEL: f64 = 0.05;

/// Most distance hypotheses of the RANSAC per segment.
pub const RANSAC_CANDIDATES: usize = 256;

/// Why a stereo pair yields no segments.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StereoSegmentError {
    /// Matching failed.
    #[error("stereo matching: {0}")]
    Stereo(#[from] StereoError),
    /// The segmentation of the depth failed.
    #[error("segmentation of stereo depth: {0}")]
    Extract(#[from] ExtractError),
    /// The rig gives no disparity-normalised space.
    #[error("disparity-normalised space: {0}")]
    Uvd(#[from] UvdError),
}

/// A planar segment from stereo with its uncertainty.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoSegment {
    /// The segment like the RGB-D path's: plane from the UVD fit, `stats` of the inlier
    /// positions, `points` the voxel-filtered view points.
    pub segment: Segment,
    /// Inlier statistics with the per-point covariances ([ACC22] eq. 6).
    pub uncertain: UncertainStats,
    /// The plane in the disparity-normalised space.
    pub plane_in_uvd: Plane,
}

/// Result of [`extract_stereo`].
#[derive(Debug, Clone, PartialEq)]
pub struct StereoExtraction {
    /// The disparity of the left image.
    pub disparity: DisparityMap,
    /// The segments, in the RGB-D extractor's order.
    pub segments: Vec<StereoSegment>,
}

/// Planar segments of the left image of `frame` (module doc).
pub fn extract_stereo(
    frame: &StereoFrame,
    extract: &ExtractConfig,
    stereo: &StereoConfig,
) -> Result<StereoExtraction, StereoSegmentError> {
    let rig = &frame.rig;
    let disparity = match_stereo(&frame.left, &frame.right, stereo)?;
    let mut depth = disparity.depth(rig);
    for (z, &ok) in depth.data.iter_mut().zip(&disparity.consistent.data) {
        if !ok {
            *z = 0.0;
        }
    }
    let rgbd = RgbdFrame {
        timestamp: frame.timestamp,
        camera: rig.camera,
        rgb: frame.left.clone(),
        depth,
    };
    let rgbd_segments = extract_rgbd(&rgbd, extract)?.segments;
    let uvd = UvdSpace::new(
        rig,
        (rig.camera.cx, rig.camera.cy),
        stereo.normalized_space_scale,
    )?;
    let segments = rgbd_segments
        .into_iter()
        .filter_map(|s| refit(s, &disparity, frame, &uvd, stereo))
        .collect();
    Ok(StereoExtraction {
        disparity,
        segments,
    })
}

/// One pixel of a segment: its UVD point, camera point and camera covariance.
struct Sample {
    uvd: Point3<f64>,
    cam: Point3<f64>,
    covariance: Matrix3<f64>,
}

/// Steps 3–5 of the module doc for one RGB-D segment; `None` without a plane.
fn refit(
    segment: Segment,
    disparity: &DisparityMap,
    frame: &StereoFrame,
    uvd: &UvdSpace,
    stereo: &StereoConfig,
) -> Option<StereoSegment> {
    let samples = samples(&segment, disparity, frame, uvd, stereo);
    let normal = PointStats::from_points(samples.iter().map(|s| &s.uvd))
        .fit()?
        .plane
        .normal;
    let offsets: Vec<f64> = samples.iter().map(|s| normal.dot(&s.uvd.coords)).collect();
    let (delta, inliers) = ransac_distance(&offsets, stereo.plane_distance_ransac_threshold)?;
    let plane_in_uvd = Plane::new(normal, delta);
    let mut plane = uvd.plane_to_cam(&plane_in_uvd);
    if plane.normal.dot(&segment.plane.normal) < 0.0 {
        plane = plane.flipped();
    }
    let kept: Vec<&Sample> = inliers.iter().filter_map(|&i| samples.get(i)).collect();
    let pairs: Vec<(Point3<f64>, Matrix3<f64>)> =
        kept.iter().map(|s| (s.cam, s.covariance)).collect();
    let uncertain = UncertainStats::from_points(&pairs);
    let points = lowest_variance_voxels(&kept, VIEW_VOXEL);
    Some(StereoSegment {
        segment: Segment {
            stats: uncertain.points,
            plane,
            points,
            ..segment
        },
        uncertain,
        plane_in_uvd,
    })
}

/// The consistent pixels of `segment` as [`Sample`]s.
fn samples(
    segment: &Segment,
    disparity: &DisparityMap,
    frame: &StereoFrame,
    uvd: &UvdSpace,
    stereo: &StereoConfig,
) -> Vec<Sample> {
    let width = disparity.disparity.width;
    segment
        .mask
        .indices()
        .filter_map(|i| {
            let (x, y) = (i % width.max(1), i / width.max(1));
            if !*disparity.consistent.get(x, y)? {
                return None;
            }
            let d = f64::from(*disparity.disparity.get(x, y)?);
            let p_uvd = uvd.pixel_to_uvd(f64::from(x), f64::from(y), d)?;
            let covariance = disparity.point_covariance(&frame.rig, x, y, stereo.point_sigma_xy)?;
            Some(Sample {
                uvd: p_uvd,
                cam: uvd.point_to_cam(&p_uvd),
                covariance,
            })
        })
        .collect()
}

/// 1-point RANSAC on plane offsets `δ_i = n·p_i` (plane `n·p = δ`): the candidate with the most offsets within
/// `threshold·|δ|` wins (first on ties); returns the inliers' mean offset and their indices.
fn ransac_distance(offsets: &[f64], threshold: f64) -> Option<(f64, Vec<usize>)> {
    let stride = offsets.len().div_ceil(RANSAC_CANDIDATES).max(1);
    let inliers_of = |delta: f64| -> Vec<usize> {
        let tolerance = threshold * delta.abs();
        (0..offsets.len())
            .filter(|&i| (offsets[i] - delta).abs() <= tolerance)
            .collect()
    };
    let mut best: Option<Vec<usize>> = None;
    for &candidate in offsets.iter().step_by(stride) {
        let inliers = inliers_of(candidate);
        if best.as_ref().is_none_or(|b| inliers.len() > b.len()) {
            best = Some(inliers);
        }
    }
    let best = best.filter(|b| b.len() >= 3)?;
    let mean = best.iter().map(|&i| offsets[i]).sum::<f64>() / best.len() as f64;
    let inliers = inliers_of(mean);
    (inliers.len() >= 3).then_some((mean, inliers))
}

/// The camera points of `samples` on a `voxel` grid, one per cell: the one with the smallest
/// covariance trace (first on ties), in the order the cells are first met.
fn lowest_variance_voxels(samples: &[&Sample], voxel: f64) -> Vec<Point3<f64>> {
    let mut cells: HashMap<[i64; 3], usize> = HashMap::new();
    let mut order: Vec<usize> = Vec::new();
    for (i, s) in samples.iter().enumerate() {
        let key = s.cam.coords.map(|c| (c / voxel).floor() as i64);
        match cells.get_mut(&[key.x, key.y, key.z]) {
            Some(slot) if samples[*slot].covariance.trace() > s.covariance.trace() => *slot = i,
            Some(_) => {}
            None => {
                cells.insert([key.x, key.y, key.z], i);
                order.push(i);
            }
        }
    }
    order
        .iter()
        .filter_map(|first| {
            let key = samples[*first]
                .cam
                .coords
                .map(|c| (c / voxel).floor() as i64);
            cells.get(&[key.x, key.y, key.z]).map(|&i| samples[i].cam)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ransac_distance_ignores_outlying_offsets() {
        let mut offsets = vec![2.0; 40];
        offsets.extend([2.05, 1.97, 5.0, 9.0, -3.0]);
        let (delta, inliers) = ransac_distance(&offsets, 0.05).expect("a dominant offset");
        assert!((delta - 2.0).abs() < 0.01, "δ = {delta}");
        assert_eq!(inliers.len(), 42);
        assert!(ransac_distance(&[1.0, 7.0], 0.05).is_none());
    }

    #[test]
    fn voxels_keep_the_lowest_variance_point() {
        let sample = |x: f64, var: f64| Sample {
            uvd: Point3::origin(),
            cam: Point3::new(x, 0.0, 1.0),
            covariance: Matrix3::identity() * var,
        };
        let all = [sample(0.01, 3.0), sample(0.02, 1.0), sample(0.3, 2.0)];
        let refs: Vec<&Sample> = all.iter().collect();
        let kept = lowest_variance_voxels(&refs, VIEW_VOXEL);
        assert_eq!(
            kept,
            vec![Point3::new(0.02, 0.0, 1.0), Point3::new(0.3, 0.0, 1.0)]
        );
    }
}
