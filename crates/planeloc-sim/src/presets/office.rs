//! `office`: three rooms in a row joined by doors (5.0×4.0, 4.2×4.9 and 5.6×4.5 m), the same
//! desk, cabinet and bin models in each but arranged differently, a shelf in one.
//!
//! What it tests: repeated furniture — parts look alike, the whole fits one place
//! (`tests/localize_worlds.rs` asks for at least 80 % of the queries correct and none wrong).
//!
//! The office repeats its furniture models and materials in every room, as real offices do,
//! but no two rooms share a layout, a north or south wall plane or a door position, and each
//! of the twelve wall faces has its own paint (every palette colour once). Floor, ceiling and
//! walls make up most of a 1.6 s local map and count at every place where they fit
//! (\[RAS19\] eq. 19–21 credits a segment's area once per pose): with three identical 5×4 m
//! rooms the same view one room along or the building turned by 180° scores 0.69–0.98 of the
//! best and no query is localizable; rooms of different sizes with one paint on all walls
//! still answer 0 of 13 queries (second maxima at 0.5–0.97, any corner of the building
//! fitting any other). The distinct wall paints, the broken symmetries and boxes in corners
//! make most views fit one place only.
//!
//! The layout ([`office_rooms`]) is fixed; the seed picks the desk length, the paints (one
//! per wall face, [`office_wall_materials`]; one per furniture model, shared by all rooms),
//! the size and colour of the boxes, and one box on a desk per room ([`furnish`]).
//!
//! Trajectories, back-and-forth walks along the rooms: `map` through all three rooms and back
//! at 1.5 m looking left and right, `query` the same rooms at 1.2 m with the opposite, wider
//! swing, `walk` the first two rooms only at 1.35 m with a small swing.

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Point3, Vector3};
use rand::Rng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use super::common::{PALETTE, RoomLook, random_material, room, shelf, spec, table, walk};
use crate::texture::{Lighting, Material, Pattern};
use crate::world::{HiddenFaces, World, WorldBuilder};

/// The office preset.
pub(super) fn office(rng: &mut ChaCha8Rng) -> World {
    let mut b = WorldBuilder::new("office");
    const H: f64 = 2.7;
    let wall_faces = office_wall_materials(rng);
    let floor = Material::plain([0.5, 0.42, 0.35], rng.random())
        .with_pattern(Pattern::Stripes { period: 0.2 }, [0.45, 0.37, 0.3]);
    let ceiling = Material::plain([0.9, 0.9, 0.9], rng.random());
    let furniture = OfficeFurniture {
        desk: random_material(rng),
        cabinet: random_material(rng),
        bin: random_material(rng),
        shelf: random_material(rng),
        desk_size: Vector3::new(rng.random_range(1.2..1.6), 0.7, 0.75),
    };
    let rooms = office_rooms(furniture.desk_size.x);
    let mut west_door = None;
    for (k, r) in rooms.iter().enumerate() {
        // The east wall runs north from y0, the west wall south from y1.
        let (y0, y1) = r.y;
        let east: Vec<_> = r
            .east_door
            .map(|(y, width)| (y - y0, width, OFFICE_DOOR_HEIGHT))
            .into_iter()
            .collect();
        let west: Vec<_> = west_door
            .map(|(y, width)| (y1 - y - width, width, OFFICE_DOOR_HEIGHT))
            .into_iter()
            .collect();
        let look = RoomLook {
            walls: std::array::from_fn(|i| wall_faces[(4 * k + i) % wall_faces.len()]),
            floor,
            ceiling,
        };
        room(&mut b, (r.x, r.y, H), [&[], &east, &[], &west], &look);
        furnish(&mut b, r, &furniture, rng);
        west_door = r.east_door;
    }
    let xs = [1.2, 2.5, 3.8, 5.0, 6.1, 7.1, 8.2, 9.4, 10.7, 12.0, 13.3];
    let map = walk(&xs, 2.2, 1.8, 1.5, 0.8, 2.5, 1.1);
    let query = walk(&xs, 1.9, 2.1, 1.2, -0.9, 2.5, 1.0);
    let walk_once = walk(&xs[..7], 2.0, 2.0, 1.35, 0.7, 2.5, 1.0);
    let trajectories = vec![
        spec(
            "map",
            "through all three rooms and back at 1.5 m, looking left and right",
            map,
            60.0,
            rng,
        ),
        spec(
            "query",
            "the same rooms at 1.2 m with the opposite, wider swing, looking nearly level",
            query,
            50.0,
            rng,
        ),
        spec(
            "walk",
            "the first two rooms only, 1.35 m, small swing",
            walk_once,
            30.0,
            rng,
        ),
    ];
    b.build(Lighting::default(), trajectories)
}

/// Where a piece of office furniture stands: the centre of its base and its yaw about z.
#[derive(Debug, Clone, Copy)]
struct Placement {
    x: f64,
    y: f64,
    yaw: f64,
}

const fn at(x: f64, y: f64, yaw: f64) -> Placement {
    Placement { x, y, yaw }
}

/// One office room: its extent along x and y, the door in its east wall (start y, width;
/// `None` for the last room) and where its furniture stands, in building coordinates.
struct OfficeRoom {
    x: (f64, f64),
    y: (f64, f64),
    east_door: Option<(f64, f64)>,
    desks: Vec<Placement>,
    cabinets: Vec<Placement>,
    shelf: Option<Placement>,
    bin: (f64, f64),
    /// Floor spots of boxes (random size and colour).
    boxes: Vec<(f64, f64)>,
}

/// Height of the office's doors.
const OFFICE_DOOR_HEIGHT: f64 = 2.05;

/// The office's three rooms, 5.0 × 4.0, 4.2 × 4.9 and 5.6 × 4.5 m, none of them sharing a
/// south or north wall plane with another, joined by a 1.3 m and a 1.6 m wide door at
/// different places along y (so that no half-turn or shift maps the building onto itself).
/// Room 1: a desk against the north wall, a desk and a cabinet against the south wall.
/// Room 2: one desk along the west wall, the shelf on the north wall, a cabinet beside the
/// east door. Room 3: desks against the north, south and east walls, a cabinet on the north
/// wall. Boxes stand in corners. Desks are `desk_length` long and 0.7 m deep, the cabinets
/// 1.2 × 0.5 m, the shelf 1.4 × 0.4 m.
fn office_rooms(desk_length: f64) -> [OfficeRoom; 3] {
    const DESK: f64 = 0.36;
    const CABINET: f64 = 0.26;
    [
        OfficeRoom {
            x: (0.0, 5.0),
            y: (0.0, 4.0),
            east_door: Some((1.25, 1.3)),
            desks: vec![at(2.3, 4.0 - DESK, 0.0), at(3.3, DESK, PI)],
            cabinets: vec![at(1.2, CABINET, 0.0)],
            shelf: None,
            bin: (0.45, 3.6),
            boxes: vec![(4.55, 0.5), (4.55, 3.5), (0.5, 0.5)],
        },
        OfficeRoom {
            x: (5.0, 9.2),
            y: (-0.3, 4.6),
            east_door: Some((1.45, 1.6)),
            desks: vec![at(5.0 + DESK, 2.7 + 0.5 * desk_length, FRAC_PI_2)],
            cabinets: vec![at(9.2 - CABINET, 3.75, FRAC_PI_2)],
            shelf: Some(at(7.0, 4.6 - 0.21, PI)),
            bin: (7.95, 4.4),
            boxes: vec![(5.45, 0.2), (8.7, 0.2)],
        },
        OfficeRoom {
            x: (9.2, 14.8),
            y: (-0.6, 3.9),
            east_door: None,
            desks: vec![
                at(11.0, 3.9 - DESK, 0.0),
                at(12.4, -0.6 + DESK, PI),
                at(14.8 - DESK, 2.1, FRAC_PI_2),
            ],
            cabinets: vec![at(13.5, 3.9 - CABINET, 0.0)],
            shelf: None,
            bin: (9.6, -0.3),
            boxes: vec![(9.65, 3.4), (14.35, -0.1)],
        },
    ]
}

/// Materials of the office's twelve wall faces: every palette colour once, in a random
/// order, each with a random pattern.
fn office_wall_materials(rng: &mut ChaCha8Rng) -> [Material; PALETTE.len()] {
    let mut order: [usize; PALETTE.len()] = std::array::from_fn(|i| i);
    order.shuffle(rng);
    order.map(|i| Material {
        base: PALETTE[i],
        ..random_material(rng)
    })
}

/// The same furniture models in every office room.
struct OfficeFurniture {
    desk: Material,
    desk_size: Vector3<f64>,
    cabinet: Material,
    shelf: Material,
    bin: Material,
}

/// Puts `r`'s furniture and boxes into `b`, and one random box on one of its desks.
fn furnish(b: &mut WorldBuilder, r: &OfficeRoom, f: &OfficeFurniture, rng: &mut ChaCha8Rng) {
    for d in &r.desks {
        table(b, Point3::new(d.x, d.y, 0.0), d.yaw, f.desk_size, f.desk);
    }
    for c in &r.cabinets {
        b.cuboid(
            Point3::new(c.x, c.y, 0.0),
            Vector3::new(1.2, 0.5, 1.6),
            c.yaw,
            f.cabinet,
            HiddenFaces::ON_FLOOR,
        );
    }
    if let Some(s) = r.shelf {
        shelf(
            b,
            Point3::new(s.x, s.y, 0.0),
            s.yaw,
            Vector3::new(1.4, 0.4, 1.8),
            4,
            f.shelf,
        );
    }
    b.cylinder(Point3::new(r.bin.0, r.bin.1, 0.0), 0.15, 0.4, f.bin);
    for &(x, y) in &r.boxes {
        let size = Vector3::new(
            rng.random_range(0.45..0.6),
            rng.random_range(0.4..0.5),
            rng.random_range(0.45..0.9),
        );
        b.cuboid(
            Point3::new(x, y, 0.0),
            size,
            rng.random_range(-0.2..0.2),
            random_material(rng),
            HiddenFaces::ON_FLOOR,
        );
    }
    if let Some(d) = r.desks.get(rng.random_range(0..r.desks.len().max(1))) {
        let size = Vector3::new(
            rng.random_range(0.2..0.4),
            rng.random_range(0.2..0.3),
            rng.random_range(0.1..0.3),
        );
        let along = rng.random_range(-1.0..1.0) * (0.5 * f.desk_size.x - 0.25);
        b.cuboid(
            Point3::new(d.x + along * d.yaw.cos(), d.y + along * d.yaw.sin(), 0.75),
            size,
            rng.random_range(0.0..PI),
            random_material(rng),
            HiddenFaces::ON_FLOOR,
        );
    }
}
