//! Noise-free synthetic segment maps for the localizer tests and benchmark: random planar
//! rectangles with random colours around a camera, and local maps cut from them in the query
//! camera's frame.

use nalgebra::{Point3, Unit, UnitQuaternion, Vector3};
use planeloc::extract::descriptor::ColorHistogram;
use planeloc::geometry::polygon::SegmentHull;
use planeloc::geometry::{Plane, PointStats, Pose};
use planeloc::map::{LocalizationMap, MapSegment};
use planeloc::segment::{PixelMask, Segment};
use rand::Rng;

/// Hue and saturation bins of the synthetic histograms.
pub const BINS: u32 = 32;

/// A rectangle of `w × h` metres centred at `center`, spanned by the unit vectors `u`, `v`,
/// sampled on a grid of `step`, its normal facing `viewpoint`, with a one-hot histogram of hue
/// bin `hue` and saturation bin `sat`.
#[allow(clippy::too_many_arguments)]
pub fn rectangle(
    center: Point3<f64>,
    u: Vector3<f64>,
    v: Vector3<f64>,
    w: f64,
    h: f64,
    step: f64,
    viewpoint: &Point3<f64>,
    (hue, sat): (usize, usize),
) -> Segment {
    let nu = (w / step).round() as usize + 1;
    let nv = (h / step).round() as usize + 1;
    let corner = center - u * (w / 2.0) - v * (h / 2.0);
    // sized exactly, as a map read from a file is (a collected `flat_map` may hold up to
    // twice its points)
    let mut points: Vec<Point3<f64>> = Vec::with_capacity(nu * nv);
    points.extend((0..nu).flat_map(|i| {
        (0..nv).map(move |j| corner + u * (i as f64 * step) + v * (j as f64 * step))
    }));
    let plane =
        Plane::from_normal_and_point(Unit::new_normalize(u.cross(&v)), &center).facing(viewpoint);
    let hull = SegmentHull::from_points(&plane, &points, 0.0, 2.0 * step, step / 10.0)
        .expect("a sampled rectangle has a hull");
    let mut values = vec![0.0; 2 * BINS as usize];
    values[hue % BINS as usize] = 1.0;
    values[BINS as usize + sat % BINS as usize] = 1.0;
    Segment {
        stats: PointStats::from_points(&points),
        plane,
        hull,
        histogram: ColorHistogram {
            hue_bins: BINS,
            values,
        },
        image_area_px: (nu * nv) as u32 * 20,
        mask: PixelMask::from_indices(1, 1, &[]),
        descriptor: None,
        points,
    }
}

/// A unit vector uniformly on the sphere.
pub fn random_direction(rng: &mut impl Rng) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let n = v.norm();
        if n > 0.1 && n <= 1.0 {
            return v / n;
        }
    }
}

/// `count` random rectangles 1.5–3.5 m from `eye` (world frame), facing it within about
/// 60°, sides 0.6–1.6 m, random colours.
pub fn random_scene(rng: &mut impl Rng, count: usize, eye: &Point3<f64>) -> Vec<Segment> {
    (0..count)
        .map(|_| {
            let direction = random_direction(rng);
            let center = eye + direction * rng.random_range(1.5..3.5);
            let normal = (-direction + random_direction(rng) * 0.8).normalize();
            let helper = random_direction(rng);
            let u = normal.cross(&helper).normalize();
            let v = normal.cross(&u);
            rectangle(
                center,
                u,
                v,
                rng.random_range(0.6..1.6),
                rng.random_range(0.6..1.6),
                0.05,
                eye,
                (
                    rng.random_range(0..BINS as usize),
                    rng.random_range(0..BINS as usize),
                ),
            )
        })
        .collect()
}

/// A random rigid transform: any rotation, translation within `max_translation` per axis.
pub fn random_pose(rng: &mut impl Rng, max_translation: f64) -> Pose {
    let axis = Unit::new_normalize(random_direction(rng));
    let rotation = UnitQuaternion::from_axis_angle(&axis, rng.random_range(-3.1..3.1));
    let t = Vector3::new(
        rng.random_range(-max_translation..max_translation),
        rng.random_range(-max_translation..max_translation),
        rng.random_range(-max_translation..max_translation),
    );
    Pose::from_parts(t.into(), rotation)
}

/// A map of `segments` with ids in order.
pub fn map_of(segments: Vec<Segment>) -> LocalizationMap {
    LocalizationMap {
        segments: segments
            .into_iter()
            .enumerate()
            .map(|(id, segment)| MapSegment {
                id: id as u32,
                segment,
                views: Vec::new(),
            })
            .collect(),
        gravity: None,
    }
}

/// The local map of the global segments `ids`, expressed in the query camera's frame
/// (`t_world_cam` is the camera's pose in the world).
pub fn local_map(global: &LocalizationMap, ids: &[usize], t_world_cam: &Pose) -> LocalizationMap {
    let t_cam_world = t_world_cam.inverse();
    map_of(
        ids.iter()
            .filter_map(|&i| global.segments.get(i))
            .map(|s| s.segment.transformed(&t_cam_world))
            .collect(),
    )
}
