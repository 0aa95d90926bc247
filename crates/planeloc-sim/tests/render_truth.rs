//! Integration tests of the simulator against independent analytic ground truth: rendered
//! depth vs. a world-frame brute-force ray cast, back-projected noisy depth vs. the labelled
//! planes, determinism, and the trajectories' viewing conditions.

use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};
use planeloc::{PinholeCamera, Pose};
use planeloc_sim::shape::Shape;
use planeloc_sim::{DepthNoise, KinectNoise, SensorConfig, Simulator, World, WorldKind, render};

/// A small camera with the default field of view (keeps tests fast).
fn small_camera() -> PinholeCamera {
    PinholeCamera {
        fx: 131.25,
        fy: 131.25,
        cx: 79.5,
        cy: 59.5,
        width: 160,
        height: 120,
    }
}

fn config(noise: DepthNoise) -> SensorConfig {
    SensorConfig {
        camera: small_camera(),
        noise,
        ..SensorConfig::default()
    }
}

/// Nearest hit `(ray parameter, label)` of the world-frame ray `origin + t·dir`, computed
/// from the planar surfaces' planes and corners and the curved shapes' equations, without
/// the renderer's camera-frame code.
fn reference_hit(world: &World, origin: &Point3<f64>, dir: &Vector3<f64>) -> Option<(f64, u16)> {
    let mut best: Option<(f64, u16)> = None;
    let mut offer = |t: f64, label: u16| {
        if t > 1e-9 && best.is_none_or(|(b, _)| t < b) {
            best = Some((t, label));
        }
    };
    for surface in world.surfaces() {
        let n = surface.plane.normal.into_inner();
        if surface.plane.signed_distance(origin) <= 0.0 || n.dot(dir) >= 0.0 {
            continue;
        }
        let t = -surface.plane.signed_distance(origin) / n.dot(dir);
        let p = origin + dir * t;
        let c = surface.corners;
        let inside = (0..4).all(|i| (c[(i + 1) % 4] - c[i]).cross(&(p - c[i])).dot(&n) >= -1e-9);
        if inside {
            offer(t, surface.id);
        }
    }
    for primitive in &world.primitives {
        match primitive.shape {
            Shape::Sphere(s) => {
                let oc = origin - s.centre;
                let (a, b) = (dir.norm_squared(), oc.dot(dir));
                let disc = b * b - a * (oc.norm_squared() - s.radius * s.radius);
                if disc >= 0.0 {
                    offer((-b - disc.sqrt()) / a, 0);
                }
            }
            Shape::Cylinder(cyl) => {
                // Upright cylinders only (the presets use no others).
                let (ox, oy) = (origin.x - cyl.base.x, origin.y - cyl.base.y);
                let a = dir.x * dir.x + dir.y * dir.y;
                let b = ox * dir.x + oy * dir.y;
                let disc = b * b - a * (ox * ox + oy * oy - cyl.radius * cyl.radius);
                if a > 0.0 && disc >= 0.0 {
                    let t = (-b - disc.sqrt()) / a;
                    let z = origin.z + t * dir.z - cyl.base.z;
                    if (0.0..=cyl.height).contains(&z) {
                        offer(t, 0);
                    }
                }
                if dir.z < 0.0 {
                    let t = (cyl.base.z + cyl.height - origin.z) / dir.z;
                    let p = origin + dir * t;
                    if (p.x - cyl.base.x).hypot(p.y - cyl.base.y) <= cyl.radius {
                        offer(t, 0);
                    }
                }
            }
            Shape::Rect(_) => {}
        }
    }
    best
}

fn poses(sim: &Simulator, name: &str, count: usize) -> Vec<planeloc_sim::StampedPose> {
    let all = sim.trajectory(name, 1800).expect("trajectory exists");
    let step = all.len() / count;
    all.into_iter().step_by(step).take(count).collect()
}

#[test]
fn noise_free_depth_equals_analytic_ray_surface_distance() {
    for kind in [WorldKind::Workshop, WorldKind::Cabinet] {
        let sim = Simulator::preset(kind, config(DepthNoise::None), 11).expect("valid");
        let camera = small_camera();
        for pose in poses(&sim, "map", 3) {
            let frame = sim.rgbd(0, &pose);
            let centre = Point3::from(pose.t_world_cam.translation.vector);
            let (mut checked, mut hits) = (0, 0);
            for v in (0..camera.height).step_by(3) {
                for u in (0..camera.width).step_by(3) {
                    let ray_cam = camera.ray(f64::from(u), f64::from(v));
                    let dir = pose.t_world_cam.rotation * ray_cam;
                    let rendered = f64::from(*frame.frame.depth.get(u, v).expect("in image"));
                    let label = *frame.labels.get(u, v).expect("in image");
                    checked += 1;
                    match reference_hit(sim.world(), &centre, &dir) {
                        // Ray parameter t along (x, y, 1) is the depth.
                        Some((t, expected_label)) => {
                            hits += 1;
                            assert!(
                                (rendered - t).abs() < 1e-5 * t.max(1.0),
                                "{kind} pixel ({u},{v}): rendered {rendered} (label {label}), analytic {t} (label {expected_label}) at {pose:?}"
                            );
                            // Labels agree unless the pixel sits on a seam (equal depths).
                            if label != expected_label {
                                let seam = reference_hit_excluding(
                                    sim.world(),
                                    &centre,
                                    &dir,
                                    expected_label,
                                );
                                assert!(
                                    seam.is_some_and(|s| (s - t).abs() < 1e-6),
                                    "{kind} pixel ({u},{v}): label {label}, expected {expected_label}"
                                );
                            }
                        }
                        None => assert_eq!(rendered, 0.0, "{kind} pixel ({u},{v}) hits nothing"),
                    }
                }
            }
            assert!(
                hits * 2 > checked,
                "{kind}: only {hits} of {checked} rays hit something"
            );
        }
    }
}

/// Nearest planar hit ignoring plane `label` (to recognise seams between two surfaces).
fn reference_hit_excluding(
    world: &World,
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
    label: u16,
) -> Option<f64> {
    let mut reduced = world.clone();
    reduced.primitives.retain(|p| p.label != label);
    reference_hit(&reduced, origin, dir).map(|(t, _)| t)
}

#[test]
fn back_projected_depth_lands_on_the_labelled_surface_within_the_noise_model() {
    let model = KinectNoise::default();
    let sim = Simulator::preset(WorldKind::Workshop, config(DepthNoise::Kinect), 5).expect("valid");
    let camera = small_camera();
    let (mut valid, mut total) = (0usize, 0usize);
    for (i, pose) in poses(&sim, "query", 4).iter().enumerate() {
        let frame = sim.rgbd(i, pose);
        for v in 0..camera.height {
            for u in 0..camera.width {
                let label = *frame.labels.get(u, v).expect("in image");
                let z = f64::from(*frame.frame.depth.get(u, v).expect("in image"));
                total += 1;
                if label == 0 || z <= 0.0 {
                    continue;
                }
                valid += 1;
                let p_world = pose.t_world_cam * camera.back_project(f64::from(u), f64::from(v), z);
                let plane = sim.world().plane(label).expect("labelled plane exists");
                let sigma = model.sigma_coefficient * z * z;
                let quantum = z * z / (model.focal * model.baseline * model.subpixel);
                let ray_len = camera.ray(f64::from(u), f64::from(v)).norm();
                let bound = (5.0 * sigma + quantum) * ray_len;
                let distance = plane.signed_distance(&p_world).abs();
                assert!(
                    distance <= bound,
                    "pixel ({u},{v}) z {z}: {distance} m off plane {label} (bound {bound})"
                );
                let slack = 5.0 * sigma + quantum;
                assert!(
                    z <= model.max_depth + slack && z >= model.min_depth - slack,
                    "depth {z} out of range"
                );
            }
        }
    }
    assert!(
        valid * 2 > total,
        "only {valid} of {total} pixels have a planar reading"
    );
}

#[test]
fn noise_perturbs_depth_with_the_expected_spread() {
    let sim = Simulator::preset(WorldKind::Cabinet, config(DepthNoise::Kinect), 2).expect("valid");
    let pose = &poses(&sim, "map", 1)[0];
    let frame = sim.rgbd(0, pose);
    let (mut sum_sq, mut n) = (0.0, 0usize);
    for (noisy, exact) in frame.frame.depth.data.iter().zip(&frame.depth_truth.data) {
        if *noisy > 0.0 {
            let z = f64::from(*exact);
            let sigma = 1.425e-3 * z * z;
            sum_sq += ((f64::from(*noisy) - z) / sigma).powi(2);
            n += 1;
        }
    }
    let normalised_rms = (sum_sq / n as f64).sqrt();
    // Gaussian σ plus quantisation (step ≈ 2.2 σ at these depths, adding ≈ 0.6 σ rms).
    assert!(
        (0.8..1.6).contains(&normalised_rms),
        "normalised rms {normalised_rms}"
    );
}

#[test]
fn same_seed_gives_identical_frames_and_another_seed_does_not() {
    let make = |seed| {
        Simulator::preset(WorldKind::Workshop, config(DepthNoise::Kinect), seed).expect("valid")
    };
    let (a, b, c) = (make(9), make(9), make(10));
    let pose_a = &poses(&a, "map", 2)[1];
    let fa = a.rgbd(3, pose_a);
    let fb = b.rgbd(3, &poses(&b, "map", 2)[1]);
    assert_eq!(fa.frame.rgb.data, fb.frame.rgb.data);
    let bits = |d: &[f32]| d.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&fa.frame.depth.data), bits(&fb.frame.depth.data));
    assert_eq!(fa.labels.data, fb.labels.data);
    assert_eq!(
        a.stereo(pose_a).frame.right.data,
        b.stereo(pose_a).frame.right.data
    );
    let fc = c.rgbd(3, &poses(&c, "map", 2)[1]);
    assert_ne!(fa.frame.rgb.data, fc.frame.rgb.data);
}

#[test]
fn trajectories_look_at_structure_from_a_sensible_distance() {
    for kind in WorldKind::ALL {
        let sim = Simulator::preset(kind, config(DepthNoise::None), 1).expect("valid");
        for name in sim.world().trajectory_names() {
            let mut in_range = 0usize;
            let mut total = 0usize;
            for pose in poses(&sim, name, 8) {
                let view = render(sim.world(), &small_camera(), &pose.t_world_cam);
                let closest = view
                    .depth
                    .data
                    .iter()
                    .filter(|z| **z > 0.0)
                    .fold(f32::MAX, |a, b| a.min(*b));
                assert!(
                    closest > 0.3,
                    "{kind}/{name} at t={}: surface {closest} m away",
                    pose.timestamp
                );
                in_range += view
                    .depth
                    .data
                    .iter()
                    .filter(|z| (0.5..=4.0).contains(*z))
                    .count();
                total += view.depth.data.len();
            }
            let fraction = in_range as f64 / total as f64;
            assert!(
                fraction > 0.55,
                "{kind}/{name}: only {:.0} % of depth in 0.5–4 m",
                100.0 * fraction
            );
        }
    }
}

#[test]
fn symmetric_world_looks_the_same_after_a_half_turn() {
    let sim = Simulator::preset(WorldKind::Symmetric, config(DepthNoise::None), 4).expect("valid");
    let t_world_cam = Pose::from_parts(
        Translation3::new(0.7, -0.4, 1.4),
        planeloc_sim::trajectory::look_at(
            &Vector3::new(0.7, -0.4, 1.4),
            &Vector3::new(2.5, 1.5, 0.8),
        ),
    );
    let half_turn = Pose::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::PI),
    );
    let a = render(sim.world(), &small_camera(), &t_world_cam);
    let b = render(sim.world(), &small_camera(), &(half_turn * t_world_cam));
    let depth_diff = a
        .depth
        .data
        .iter()
        .zip(&b.depth.data)
        .filter(|(x, y)| (**x - **y).abs() > 1e-4)
        .count();
    assert!(
        depth_diff * 200 < a.depth.data.len(),
        "{depth_diff} pixels differ in depth"
    );
    let rgb_diff: u64 = a
        .rgb
        .data
        .iter()
        .zip(&b.rgb.data)
        .map(|(x, y)| (0..3).map(|c| u64::from(x[c].abs_diff(y[c]))).sum::<u64>())
        .sum();
    let mean = rgb_diff as f64 / (3 * a.rgb.data.len()) as f64;
    assert!(mean < 0.5, "mean colour difference {mean}");
}
