//! `symmetric`: a 6×6×2.8 m room whose layout, appearance and lighting are invariant under a
//! 180° turn about z (the vertical axis through the room centre, the origin).
//!
//! What it tests: two equally good poses. Every local map fits its true place and the
//! half-turned one equally well, so the localizer must answer "unknown"
//! (`tests/localize_worlds.rs` allows no wrong pose); `tests/render_truth.rs` checks that a
//! view and its half-turned twin render the same.
//!
//! How the symmetry is kept: opposite walls share a material; floor and ceiling are each two
//! halves that are rotated copies of each other, sharing one plane id; furniture comes in
//! pairs at (p, yaw) and (−p, yaw + π) with the same material (a tall and a long cabinet
//! against the walls, two boxes, a barrel and a ball); the light comes from straight above.
//! The seed shifts the furniture pairs a little and picks the colours and textures.
//!
//! Trajectories, loops around the centre: `map` at 1.5 m looking outwards, `query` smaller
//! and reversed at 1.2 m with the heading turned 30°.
//!
//! [`symmetric`] adds the parts in this order, which fixes the random draws and the plane ids:
//! [`walls_floor_and_ceiling`], [`furniture_pairs`], [`trajectories`].

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Point3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::common::{random_material, spec};
use crate::texture::{Lighting, Material};
use crate::trajectory::{TrajectorySpec, orbit};
use crate::world::{HiddenFaces, World, WorldBuilder};

/// Half the room's side: the walls stand at x, y = ±`S`.
const S: f64 = 3.0;
/// Height of the room.
const H: f64 = 2.8;

/// The symmetric preset.
pub(super) fn symmetric(rng: &mut ChaCha8Rng) -> World {
    let mut b = WorldBuilder::new("symmetric");
    walls_floor_and_ceiling(&mut b, rng);
    furniture_pairs(&mut b, rng);
    let trajectories = trajectories(rng);
    // Light from straight above keeps the shading symmetric too.
    let lighting = Lighting {
        to_light_in_world: Vector3::z(),
        ..Lighting::default()
    };
    b.build(lighting, trajectories)
}

/// Opposite walls with the same material; floor and ceiling in two halves that are rotated
/// copies of each other.
fn walls_floor_and_ceiling(b: &mut WorldBuilder, rng: &mut ChaCha8Rng) {
    let (south_north, east_west) = (random_material(rng), random_material(rng));
    let c = [(-S, -S), (S, -S), (S, S), (-S, S)].map(|(x, y)| Point3::new(x, y, 0.0));
    for (i, m) in [south_north, east_west, south_north, east_west]
        .into_iter()
        .enumerate()
    {
        b.wall(c[i], c[(i + 1) % 4], H, &[], m);
    }
    // Floor and ceiling in two halves that are rotated copies of each other.
    let floor = random_material(rng);
    let ceiling = Material::plain([0.88, 0.88, 0.86], rng.random());
    let (floor_id, ceiling_id) = (b.new_id(), b.new_id());
    for sign in [1.0, -1.0] {
        let (ex, ey) = (Vector3::x() * sign, Vector3::y() * sign);
        let corner = Point3::new(-S * sign, -S * sign, 0.0);
        b.rect_with_id(corner, ex * 2.0 * S, ey * S, floor, floor_id);
        b.rect_with_id(
            corner + Vector3::z() * H,
            ey * S,
            ex * 2.0 * S,
            ceiling,
            ceiling_id,
        );
    }
}

/// Furniture in pairs (p, yaw) and (−p, yaw + π) with the same material: two cabinets, two
/// boxes, a barrel and a ball.
fn furniture_pairs(b: &mut WorldBuilder, rng: &mut ChaCha8Rng) {
    let jitter = |rng: &mut ChaCha8Rng| rng.random_range(-0.15..0.15_f64);
    let objects: [(f64, f64, f64, Vector3<f64>); 4] = [
        (
            -1.5 + jitter(rng),
            -S + 0.26,
            0.0,
            Vector3::new(1.0, 0.5, 1.8),
        ),
        (
            S - 0.31,
            -1.2 + jitter(rng),
            FRAC_PI_2,
            Vector3::new(1.4, 0.6, 0.9),
        ),
        (
            -2.2 + jitter(rng),
            1.4 + jitter(rng),
            0.5,
            Vector3::new(0.5, 0.4, 0.5),
        ),
        (1.9, -2.0 + jitter(rng), 0.2, Vector3::new(0.35, 0.35, 0.3)),
    ];
    for (x, y, yaw, size) in objects {
        let m = random_material(rng);
        for sign in [1.0, -1.0] {
            let yaw = if sign > 0.0 { yaw } else { yaw + PI };
            b.cuboid(
                Point3::new(sign * x, sign * y, 0.0),
                size,
                yaw,
                m,
                HiddenFaces::ON_FLOOR,
            );
        }
    }
    let (barrel, ball) = (random_material(rng), random_material(rng));
    for sign in [1.0, -1.0] {
        b.cylinder(Point3::new(-2.5 * sign, 2.5 * sign, 0.0), 0.25, 1.0, barrel);
        b.sphere(Point3::new(0.9 * sign, -2.3 * sign, 0.25), 0.25, ball);
    }
}

/// `map` and `query`, loops around the centre.
fn trajectories(rng: &mut ChaCha8Rng) -> Vec<TrajectorySpec> {
    let map = orbit(
        Point3::new(0.0, 0.0, 1.5),
        (1.0, 1.0),
        0.0,
        (3.0, 1.0),
        false,
    );
    let query = orbit(
        Point3::new(0.2, -0.1, 1.2),
        (0.7, 0.8),
        0.5,
        (3.0, 0.7),
        true,
    );
    vec![
        spec(
            "map",
            "loop around the centre at 1.5 m looking outwards",
            map,
            36.0,
            rng,
        ),
        spec(
            "query",
            "smaller reversed loop at 1.2 m, heading turned 30°",
            query,
            28.0,
            rng,
        ),
    ]
}
