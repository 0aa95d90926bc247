//! Named procedural worlds and their trajectories, generated from a seed.
//!
//! | preset | what | why |
//! |---|---|---|
//! | `workshop` | 8×8×3 m room with cabinets, tables, shelves, boxes, pillars, a barrel, a pipe, balls | like the PUT workshop of \[ECMR17\] §5 / \[RAS19\] §5 |
//! | `office` | three rooms in a row joined by doors (5.0×4.0, 4.2×4.9, 5.6×4.5 m), the same desk, cabinet and bin models in each but arranged differently, a shelf in one | repeated furniture: parts look alike, the whole fits one place |
//! | `corridor` | 40×2×2.6 m corridor, nothing in it | the pose along its axis is unobservable |
//! | `symmetric` | 6×6 m room; layout, appearance and lighting invariant under a 180° turn about z | two equally good poses |
//! | `cabinet` | one box on a floor | like TUM fr3/cabinet |
//!
//! Every world has the trajectories `map` (covers the world) and `query` (another height,
//! heading offset, radius or direction); `office` adds `walk` (a single pass at another
//! height). The seed moves and resizes furniture and picks colours and textures; the layout
//! (rooms, camera paths) is fixed per preset, so the paths always stay clear of furniture
//! (more than 0.3 m from every surface, checked by a test).
//!
//! The office repeats its furniture models and materials in every room, as real offices do,
//! but no two rooms share a layout, a north or south wall plane or a door position, and each
//! of the twelve wall faces has its own paint (every palette colour once). An earlier office
//! of three identical 5×4 m rooms was never localizable: floor, ceiling and walls make up
//! most of a 1.6 s local map and count at every place where they fit (\[RAS19\] eq. 19–21
//! credits a segment's area once per pose), so the same view one room along or the building
//! turned by 180° scored 0.69–0.98 of the best. A first layout of rooms of different sizes
//! with one paint on all walls still answered 0 of 13 queries (second maxima at 0.5–0.97,
//! any corner of the building fitting any other); the distinct wall paints, the broken
//! symmetries and boxes in corners make most views fit one place only (77 % correct in
//! `tests/localize_worlds.rs`).

use std::f64::consts::{FRAC_PI_2, PI};
use std::fmt;
use std::str::FromStr;

use nalgebra::{Point3, Vector3};
use rand::Rng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use crate::SimError;
use crate::texture::{Lighting, Material, Pattern};
use crate::trajectory::{HandShake, Keyframe, TrajectorySpec, orbit, orbit_looking_at};
use crate::world::{HiddenFaces, World, WorldBuilder};

/// The named world presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WorldKind {
    /// PUT-workshop-like cluttered room.
    Workshop,
    /// Three rooms with doors and repeated furniture.
    Office,
    /// A long featureless corridor.
    Corridor,
    /// A room symmetric under a 180° rotation.
    Symmetric,
    /// One box on a floor.
    Cabinet,
}

impl WorldKind {
    /// All presets, in documentation order.
    pub const ALL: [WorldKind; 5] = [
        WorldKind::Workshop,
        WorldKind::Office,
        WorldKind::Corridor,
        WorldKind::Symmetric,
        WorldKind::Cabinet,
    ];

    /// The preset's name as used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            WorldKind::Workshop => "workshop",
            WorldKind::Office => "office",
            WorldKind::Corridor => "corridor",
            WorldKind::Symmetric => "symmetric",
            WorldKind::Cabinet => "cabinet",
        }
    }

    /// Builds the world; `rng` should be a fresh stream from the seed.
    pub fn build(self, rng: &mut ChaCha8Rng) -> World {
        match self {
            WorldKind::Workshop => workshop(rng),
            WorldKind::Office => office(rng),
            WorldKind::Corridor => corridor(rng),
            WorldKind::Symmetric => symmetric(rng),
            WorldKind::Cabinet => cabinet(rng),
        }
    }
}

impl fmt::Display for WorldKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for WorldKind {
    type Err = SimError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| SimError::UnknownWorld {
                name: s.to_owned(),
                valid: Self::ALL.map(WorldKind::name).join(", "),
            })
    }
}

/// Colours to pick from (linear RGB).
const PALETTE: [[f32; 3]; 12] = [
    [0.80, 0.78, 0.72],
    [0.62, 0.68, 0.75],
    [0.75, 0.55, 0.35],
    [0.45, 0.55, 0.40],
    [0.70, 0.30, 0.25],
    [0.30, 0.40, 0.65],
    [0.85, 0.75, 0.35],
    [0.55, 0.45, 0.60],
    [0.40, 0.40, 0.42],
    [0.90, 0.88, 0.85],
    [0.35, 0.60, 0.60],
    [0.65, 0.50, 0.45],
];

/// A random material: palette colour with a little variation and a random pattern.
fn random_material(rng: &mut ChaCha8Rng) -> Material {
    let pick = |rng: &mut ChaCha8Rng| {
        let c = PALETTE[rng.random_range(0..PALETTE.len())];
        c.map(|v| (v * rng.random_range(0.85..1.1)).min(1.0))
    };
    let base = pick(rng);
    let accent = pick(rng);
    let pattern = match rng.random_range(0..4) {
        0 => Pattern::Plain,
        1 => Pattern::Stripes {
            period: rng.random_range(0.08..0.3),
        },
        2 => Pattern::Checker {
            size: rng.random_range(0.1..0.4),
        },
        _ => Pattern::Blotches {
            size: rng.random_range(0.15..0.5),
        },
    };
    Material {
        grain: rng.random_range(0.008..0.025),
        grain_contrast: rng.random_range(0.3..0.6),
        ..Material::plain(base, rng.random())
    }
    .with_pattern(pattern, accent)
}

fn shake(rng: &mut ChaCha8Rng) -> HandShake {
    HandShake::random(rng, 0.015, 0.012)
}

fn spec(
    name: &str,
    description: &str,
    keyframes: Vec<Keyframe>,
    period: f64,
    rng: &mut ChaCha8Rng,
) -> TrajectorySpec {
    TrajectorySpec {
        name: name.to_owned(),
        description: description.to_owned(),
        keyframes,
        period,
        shake: shake(rng),
    }
}

/// Materials of a room: walls (south, east, north, west), floor, ceiling.
struct RoomLook {
    walls: [Material; 4],
    floor: Material,
    ceiling: Material,
}

/// Four walls, floor and ceiling of the box `[x0, x1] × [y0, y1] × [0, height]`, seen from
/// inside; `doors[i]` are the openings of wall `i` (south, east, north, west).
fn room(
    b: &mut WorldBuilder,
    (x, y, height): ((f64, f64), (f64, f64), f64),
    doors: [&[(f64, f64, f64)]; 4],
    look: &RoomLook,
) {
    let RoomLook {
        walls,
        floor,
        ceiling,
    } = *look;
    let corners = [
        Point3::new(x.0, y.0, 0.0),
        Point3::new(x.1, y.0, 0.0),
        Point3::new(x.1, y.1, 0.0),
        Point3::new(x.0, y.1, 0.0),
    ];
    for i in 0..4 {
        b.wall(corners[i], corners[(i + 1) % 4], height, doors[i], walls[i]);
    }
    b.horizontal(x, y, 0.0, true, floor);
    b.horizontal(x, y, height, false, ceiling);
}

/// A table: top slab and two side panels as legs.
fn table(
    b: &mut WorldBuilder,
    centre: Point3<f64>,
    yaw: f64,
    size: Vector3<f64>,
    material: Material,
) {
    const TOP: f64 = 0.04;
    const LEG: f64 = 0.04;
    b.cuboid(
        centre + Vector3::z() * (size.z - TOP),
        Vector3::new(size.x, size.y, TOP),
        yaw,
        material,
        HiddenFaces::default(),
    );
    let along = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    for side in [-1.0, 1.0] {
        b.cuboid(
            centre + along * side * (0.5 * size.x - 0.1),
            Vector3::new(LEG, size.y - 0.1, size.z - TOP),
            yaw,
            material,
            HiddenFaces::ON_FLOOR,
        );
    }
}

/// A shelf unit: two side panels and `boards` boards, standing on `centre`.
fn shelf(
    b: &mut WorldBuilder,
    centre: Point3<f64>,
    yaw: f64,
    size: Vector3<f64>,
    boards: usize,
    material: Material,
) {
    const PANEL: f64 = 0.03;
    let along = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    for side in [-1.0, 1.0] {
        b.cuboid(
            centre + along * side * (0.5 * size.x - 0.5 * PANEL),
            Vector3::new(PANEL, size.y, size.z),
            yaw,
            material,
            HiddenFaces::ON_FLOOR,
        );
    }
    for k in 0..boards {
        let z = 0.1 + (size.z - 0.2) * k as f64 / (boards.max(2) - 1) as f64;
        b.cuboid(
            centre + Vector3::z() * z,
            Vector3::new(size.x - 2.0 * PANEL, size.y, PANEL),
            yaw,
            material,
            HiddenFaces::default(),
        );
    }
}

/// Footprints (centre, radius) already taken on the floor.
struct Footprints(Vec<(f64, f64, f64)>);

impl Footprints {
    /// A free spot of radius `r` in the box `x × y` after at most 64 tries.
    fn place(
        &mut self,
        rng: &mut ChaCha8Rng,
        x: (f64, f64),
        y: (f64, f64),
        r: f64,
    ) -> Option<(f64, f64)> {
        (0..64).find_map(|_| {
            let p = (rng.random_range(x.0..x.1), rng.random_range(y.0..y.1));
            let free = self
                .0
                .iter()
                .all(|&(qx, qy, qr)| (p.0 - qx).hypot(p.1 - qy) > r + qr);
            free.then(|| {
                self.0.push((p.0, p.1, r));
                p
            })
        })
    }
}

fn workshop(rng: &mut ChaCha8Rng) -> World {
    let mut b = WorldBuilder::new("workshop");
    let walls = std::array::from_fn(|_| random_material(rng));
    let floor = Material::plain([0.45, 0.45, 0.47], rng.random())
        .with_pattern(Pattern::Checker { size: 0.5 }, [0.35, 0.36, 0.38]);
    let ceiling = Material::plain([0.88, 0.88, 0.86], rng.random());
    let look = RoomLook {
        walls,
        floor,
        ceiling,
    };
    room(&mut b, ((0.0, 8.0), (0.0, 8.0), 3.0), [&[]; 4], &look);
    let mut taken = Footprints(vec![(4.0, 4.0, 2.3)]);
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
            &mut b,
            Point3::new(x, 7.78, 0.0),
            PI,
            Vector3::new(1.4, 0.4, 2.0),
            4,
            random_material(rng),
        );
        taken.0.push((x, 7.78, 0.75));
    }
    // Two tables.
    let tables = [
        (1.8, 4.0, FRAC_PI_2),
        (5.9, 6.2, rng.random_range(-0.3..0.3)),
    ];
    for &(x, y, yaw) in &tables {
        table(
            &mut b,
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
    // Boxes on the floor and on the first table.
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
    // Non-planar objects: a barrel, a pipe, two balls.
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
    let trajectories = vec![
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
    ];
    b.build(Lighting::default(), trajectories)
}

/// Keyframes of a back-and-forth walk along x: forward at `y_out`, back at `y_back`,
/// through `xs`, at height `z`, looking `look` metres ahead turned alternately by ±`swing`.
fn walk(
    xs: &[f64],
    y_out: f64,
    y_back: f64,
    z: f64,
    swing: f64,
    look: f64,
    look_z: f64,
) -> Vec<Keyframe> {
    let key = |x: f64, y: f64, heading: f64| Keyframe {
        position: Point3::new(x, y, z),
        target: Point3::new(x + look * heading.cos(), y + look * heading.sin(), look_z),
    };
    let alternate = |k: usize| if k.is_multiple_of(2) { swing } else { -swing };
    let out = xs
        .iter()
        .enumerate()
        .map(|(k, &x)| key(x, y_out, alternate(k)));
    let back = xs
        .iter()
        .rev()
        .enumerate()
        .map(|(k, &x)| key(x, y_back, PI + alternate(k)));
    out.chain(back).collect()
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

fn office(rng: &mut ChaCha8Rng) -> World {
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

fn corridor(rng: &mut ChaCha8Rng) -> World {
    let mut b = WorldBuilder::new("corridor");
    let featureless = |rng: &mut ChaCha8Rng, c: [f32; 3]| Material {
        grain: 0.012,
        grain_contrast: 0.35,
        ..Material::plain(c, rng.random())
    };
    let wall = featureless(rng, [0.78, 0.76, 0.7]);
    let floor = featureless(rng, [0.4, 0.4, 0.42]);
    let ceiling = featureless(rng, [0.9, 0.9, 0.9]);
    let look = RoomLook {
        walls: [wall; 4],
        floor,
        ceiling,
    };
    room(&mut b, ((0.0, 40.0), (0.0, 2.0), 2.6), [&[]; 4], &look);
    let xs: Vec<f64> = (0..9).map(|k| 8.0 + 3.0 * k as f64).collect();
    let map = walk(&xs, 1.1, 0.9, 1.5, 0.7, 2.0, 1.0);
    let query = walk(&xs[2..7], 0.95, 1.05, 1.25, -0.45, 2.0, 0.9);
    let trajectories = vec![
        spec(
            "map",
            "24 m along the corridor and back, looking at both walls",
            map,
            80.0,
            rng,
        ),
        spec(
            "query",
            "a shorter stretch at 1.25 m with a smaller swing",
            query,
            45.0,
            rng,
        ),
    ];
    b.build(Lighting::default(), trajectories)
}

fn symmetric(rng: &mut ChaCha8Rng) -> World {
    let mut b = WorldBuilder::new("symmetric");
    const S: f64 = 3.0;
    const H: f64 = 2.8;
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
    // Furniture in pairs (p, yaw) and (−p, yaw + π) with the same material.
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
    let trajectories = vec![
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
    ];
    // Light from straight above keeps the shading symmetric too.
    let lighting = Lighting {
        to_light_in_world: Vector3::z(),
        ..Lighting::default()
    };
    b.build(lighting, trajectories)
}

fn cabinet(rng: &mut ChaCha8Rng) -> World {
    let mut b = WorldBuilder::new("cabinet");
    let floor = Material::plain([0.55, 0.5, 0.45], rng.random())
        .with_pattern(Pattern::Blotches { size: 0.3 }, [0.45, 0.4, 0.38]);
    b.horizontal((-4.0, 4.0), (-4.0, 4.0), 0.0, true, floor);
    let size = Vector3::new(
        rng.random_range(0.8..1.0),
        rng.random_range(0.45..0.55),
        rng.random_range(0.7..0.8),
    );
    b.cuboid(
        Point3::origin(),
        size,
        rng.random_range(-0.3..0.3),
        random_material(rng),
        HiddenFaces::ON_FLOOR,
    );
    let target = Point3::new(0.0, 0.0, 0.35);
    let trajectories = vec![
        spec(
            "map",
            "circle of 1.8 m radius at 1.3 m looking at the box",
            orbit_looking_at(target, 1.8, 1.3, false),
            40.0,
            rng,
        ),
        spec(
            "query",
            "reversed circle of 1.4 m radius at 1.0 m",
            orbit_looking_at(target, 1.4, 1.0, true),
            30.0,
            rng,
        ),
    ];
    b.build(Lighting::default(), trajectories)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::Shape;
    use crate::simulator::stream_rng;
    use std::collections::BTreeMap;

    /// Distance in metres from `p` to the solid `shape` (zero inside).
    fn distance(shape: &Shape, p: &Point3<f64>) -> f64 {
        match shape {
            Shape::Rect(r) => {
                let (a, b) = r.coordinates(p);
                let closest = r.origin
                    + r.axis_u * a.clamp(0.0, r.size_u)
                    + r.axis_v * b.clamp(0.0, r.size_v);
                (p - closest).norm()
            }
            Shape::Cylinder(c) => {
                let q = p - c.base;
                let along = q.dot(&c.axis);
                let radial = ((q - c.axis * along).norm() - c.radius).max(0.0);
                let axial = along - along.clamp(0.0, c.height);
                radial.hypot(axial)
            }
            Shape::Sphere(s) => ((p - s.centre).norm() - s.radius).max(0.0),
        }
    }

    #[test]
    fn camera_paths_keep_clear_of_every_surface() {
        const CLEARANCE: f64 = 0.3;
        for kind in WorldKind::ALL {
            for seed in [3, 7] {
                let world = kind.build(&mut stream_rng(seed, 0));
                for spec in &world.trajectories {
                    let poses = spec.sample((spec.period * 10.0) as usize, 10.0);
                    let closest = poses
                        .iter()
                        .flat_map(|pose| {
                            let eye = Point3::from(pose.t_world_cam.translation.vector);
                            world
                                .primitives
                                .iter()
                                .map(move |q| distance(&q.shape, &eye))
                        })
                        .fold(f64::INFINITY, f64::min);
                    assert!(
                        closest > CLEARANCE,
                        "{kind} seed {seed}: `{}` passes {closest:.2} m from a surface",
                        spec.name
                    );
                }
            }
        }
    }

    #[test]
    fn names_round_trip_and_unknown_names_list_the_valid_ones() {
        for kind in WorldKind::ALL {
            assert_eq!(kind.name().parse::<WorldKind>(), Ok(kind));
        }
        let err = "kitchen".parse::<WorldKind>().expect_err("unknown");
        let message = err.to_string();
        assert!(
            message.contains("kitchen")
                && message.contains("workshop, office, corridor, symmetric, cabinet")
        );
    }

    #[test]
    fn presets_are_deterministic_and_label_every_rectangle() {
        for kind in WorldKind::ALL {
            let world = kind.build(&mut stream_rng(3, 0));
            assert_eq!(
                world,
                kind.build(&mut stream_rng(3, 0)),
                "{kind} not deterministic"
            );
            assert_ne!(
                world,
                kind.build(&mut stream_rng(4, 0)),
                "{kind} ignores the seed"
            );
            assert!(world.trajectory("map").is_some() && world.trajectory("query").is_some());
            // Surfaces sharing an id are coplanar with the same orientation.
            let mut planes: BTreeMap<u16, Vec<planeloc::Plane>> = BTreeMap::new();
            for s in world.surfaces() {
                assert!(s.id >= 1);
                planes.entry(s.id).or_default().push(s.plane);
            }
            for (id, group) in planes {
                for p in &group[1..] {
                    assert!(
                        p.angle_to(&group[0]) < 1e-9 && (p.d - group[0].d).abs() < 1e-9,
                        "{kind}: id {id} not one plane"
                    );
                }
            }
        }
    }
}
