//! `workshop`: an 8×8×3 m room with cabinets, tables, shelves, boxes, pillars, a barrel, a
//! pipe and balls, like the PUT workshop of \[ECMR17\] §5 / \[RAS19\] §5.
//!
//! What it tests: it is the world most tests and the benches run on — segment maps against
//! the ground-truth rectangles (`tests/map_workshop.rs`, `tests/optimized_map.rs`), stereo
//! (`tests/stereo_*.rs`), rendering (`tests/render_truth.rs`) and localization
//! (`tests/localize_worlds.rs`, at least 80 % of the queries correct). It holds many planar
//! surfaces of different sizes and orientations (walls, cabinets, table tops and legs, shelf
//! boards, boxes, pillars) and a few non-planar shapes (label 0).
//!
//! Layout: cabinets against the south and east walls, two shelf units against the north
//! wall, two tables, two pillars, a pipe in the north-west corner, a box and a small ball on
//! the first table. The seed shifts the cabinets and shelves along their walls, sets the
//! cabinet heights, turns the second table, places 5–8 boxes, a barrel and a ball where the
//! floor is free (each left out if 64 tries find no spot; a 2.3 m circle round the centre,
//! where the camera loops, stays clear) and picks the colours and textures.
//!
//! Trajectories: `map` loops around the room centre at 1.5 m looking outwards, `query` is a
//! smaller reversed loop at 1.15 m with the heading turned 35°.
//!
//! [`workshop`] adds the parts in this order, which fixes the random draws and the plane ids:
//! [`room_shell`], [`cabinets_and_shelves`], [`tables_and_pillars`], [`boxes`],
//! [`round_objects`], [`trajectories`].

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Point3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::common::{Footprints, RoomLook, random_material, room, shelf, spec, table};
use crate::texture::{Lighting, Material, Pattern};
use crate::trajectory::{TrajectorySpec, orbit};
use crate::world::{HiddenFaces, World, WorldBuilder};

/// The workshop preset.
pub(super) fn workshop(rng: &mut ChaCha8Rng) -> World {
    let mut b = WorldBuilder::new("workshop");
    room_shell(&mut b, rng);
    let mut taken = Footprints(vec![(4.0, 4.0, 2.3)]);
    cabinets_and_shelves(&mut b, &mut taken, rng);
    tables_and_pillars(&mut b, &mut taken, rng);
    boxes(&mut b, &mut taken, rng);
    round_objects(&mut b, &mut taken, rng);
    let trajectories = trajectories(rng);
    b.build(Lighting::default(), trajectories)
}

/// The 8 × 8 × 3 m room: four randomly painted walls, a checkered floor, a plain ceiling.
fn room_shell(b: &mut WorldBuilder, rng: &mut ChaCha8Rng) {
    let walls = std::array::from_fn(|_| random_material(rng));
    let floor = Material::plain([0.45, 0.45, 0.47], rng.random())
        .with_pattern(Pattern::Checker { size: 0.5 }, [0.35, 0.36, 0.38]);
    let ceiling = Material::plain([0.88, 0.88, 0.86], rng.random());
    let look = RoomLook {
        walls,
        floor,
        ceiling,
    };
    room(b, ((0.0, 8.0), (0.0, 8.0), 3.0), [&[]; 4], &look);
}

/// Cabinets against the south and east walls, two shelf units against the north wall.
fn cabinets_and_shelves(b: &mut WorldBuilder, taken: &mut Footprints, rng: &mut ChaCha8Rng) {
    // Cabinets against the south and east walls.
    for k in 0..3 {
        let x = 1.2 + 2.4 * k as f64 + rng.random_range(-0.3..0.3);
        let h = rng.random_range(1.4..2.0);
        b.cuboid(
            Point3::new(x, 0.26, 0.0),
            Vector3::new(1.0, 0.5, h),
            0.0,
            random_material(rng),
            HiddenFaces::ON_FLOOR,
        );
        taken.0.push((x, 0.26, 0.6));
    }
    for k in 0..2 {
        let y = 2.0 + 3.5 * k as f64 + rng.random_range(-0.3..0.3);
        let h = rng.random_range(1.0..1.9);
        b.cuboid(
            Point3::new(7.74, y, 0.0),
            Vector3::new(1.2, 0.5, h),
            FRAC_PI_2,
            random_material(rng),
            HiddenFaces::ON_FLOOR,
        );
        taken.0.push((7.74, y, 0.7));
    }
    // Two shelf units against the north wall.
    for x in [2.0, 5.6] {
        let x = x + rng.random_range(-0.2..0.2);
        shelf(
            b,
            Point3::new(x, 7.78, 0.0),
            PI,
            Vector3::new(1.4, 0.4, 2.0),
            4,
            random_material(rng),
        );
        taken.0.push((x, 7.78, 0.75));
    }
}

/// Two tables and two pillars.
fn tables_and_pillars(b: &mut WorldBuilder, taken: &mut Footprints, rng: &mut ChaCha8Rng) {
    // Two tables.
    let tables = [
        (1.8, 4.0, FRAC_PI_2),
        (5.9, 6.2, rng.random_range(-0.3..0.3)),
    ];
    for &(x, y, yaw) in &tables {
        table(
            b,
            Point3::new(x, y, 0.0),
            yaw,
            Vector3::new(1.6, 0.8, 0.76),
            random_material(rng),
        );
        taken.0.push((x, y, 0.9));
    }
    // Pillars.
    for (x, y) in [(1.6, 6.4), (6.4, 1.6)] {
        b.cuboid(
            Point3::new(x, y, 0.0),
            Vector3::new(0.4, 0.4, 3.0),
            0.0,
            random_material(rng),
            HiddenFaces::FLOOR_TO_CEILING,
        );
        taken.0.push((x, y, 0.3));
    }
}

/// 5–8 boxes on free floor and one on the first table.
fn boxes(b: &mut WorldBuilder, taken: &mut Footprints, rng: &mut ChaCha8Rng) {
    for _ in 0..rng.random_range(5..9) {
        let size: Vector3<f64> = Vector3::new(
            rng.random_range(0.2..0.6),
            rng.random_range(0.2..0.6),
            rng.random_range(0.15..0.6),
        );
        if let Some((x, y)) = taken.place(rng, (0.6, 7.4), (0.6, 7.4), 0.5 * size.x.hypot(size.y)) {
            b.cuboid(
                Point3::new(x, y, 0.0),
                size,
                rng.random_range(0.0..PI),
                random_material(rng),
                HiddenFaces::ON_FLOOR,
            );
        }
    }
    let box_on_table = Vector3::new(0.3, 0.25, 0.2);
    b.cuboid(
        Point3::new(1.8, 3.5, 0.76),
        box_on_table,
        0.2,
        random_material(rng),
        HiddenFaces::ON_FLOOR,
    );
}

/// Non-planar objects: a barrel, a pipe, two balls.
fn round_objects(b: &mut WorldBuilder, taken: &mut Footprints, rng: &mut ChaCha8Rng) {
    if let Some((x, y)) = taken.place(rng, (0.8, 7.2), (0.8, 7.2), 0.35) {
        b.cylinder(Point3::new(x, y, 0.0), 0.3, 0.9, random_material(rng));
    }
    b.cylinder(
        Point3::new(0.15, 7.85, 0.0),
        0.08,
        3.0,
        random_material(rng),
    );
    if let Some((x, y)) = taken.place(rng, (0.8, 7.2), (0.8, 7.2), 0.3) {
        b.sphere(Point3::new(x, y, 0.25), 0.25, random_material(rng));
    }
    b.sphere(Point3::new(1.8, 4.5, 0.88), 0.12, random_material(rng));
}

/// `map` and `query`, loops around the room centre.
fn trajectories(rng: &mut ChaCha8Rng) -> Vec<TrajectorySpec> {
    let map = orbit(
        Point3::new(4.0, 4.0, 1.5),
        (1.5, 1.3),
        0.0,
        (3.0, 1.0),
        false,
    );
    let query = orbit(
        Point3::new(4.2, 3.8, 1.15),
        (1.0, 1.1),
        0.6,
        (3.0, 0.6),
        true,
    );
    vec![
        spec(
            "map",
            "loop around the room centre at 1.5 m looking outwards",
            map,
            40.0,
            rng,
        ),
        spec(
            "query",
            "smaller reversed loop at 1.15 m, heading turned 35°",
            query,
            30.0,
            rng,
        ),
    ]
}
