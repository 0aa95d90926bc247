//! Named procedural worlds and their trajectories, generated from a seed.
//!
//! | preset | what | why |
//! |---|---|---|
//! | `workshop` | 8×8×3 m room with cabinets, tables, shelves, boxes, pillars, a barrel, a pipe, balls | like the PUT workshop of \[ECMR17\] §5 / \[RAS19\] §5 |
//! | `office` | three 5×4 m rooms in a row joined by doors, identical furniture in each | repeated structure: ambiguous matches |
//! | `corridor` | 40×2×2.6 m corridor, nothing in it | the pose along its axis is unobservable |
//! | `symmetric` | 6×6 m room; layout, appearance and lighting invariant under a 180° turn about z | two equally good poses |
//! | `cabinet` | one box on a floor | like TUM fr3/cabinet |
//!
//! Every world has the trajectories `map` (covers the world) and `query` (another height,
//! heading offset, radius or direction); `office` adds `walk` (a single pass at another
//! height). The seed moves and resizes furniture and picks colours and textures; the layout
//! (rooms, camera paths) is fixed per preset, so the paths always stay clear of furniture.

use std::f64::consts::{FRAC_PI_2, PI};
use std::fmt;
use std::str::FromStr;

use nalgebra::{Point3, Vector3};
use rand::Rng;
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

fn office(rng: &mut ChaCha8Rng) -> World {
    let mut b = WorldBuilder::new("office");
    const W: f64 = 5.0;
    const D: f64 = 4.0;
    const H: f64 = 2.7;
    let door: &[(f64, f64, f64)] = &[(1.4, 1.2, 2.05)];
    let wall = random_material(rng);
    let end_wall = random_material(rng);
    let floor = Material::plain([0.5, 0.42, 0.35], rng.random())
        .with_pattern(Pattern::Stripes { period: 0.2 }, [0.45, 0.37, 0.3]);
    let ceiling = Material::plain([0.9, 0.9, 0.9], rng.random());
    let desk = random_material(rng);
    let cabinet = random_material(rng);
    let bin = random_material(rng);
    let desk_length = rng.random_range(1.2..1.6);
    for k in 0..3 {
        let x0 = W * k as f64;
        let east: &[(f64, f64, f64)] = if k < 2 { door } else { &[] };
        let west: &[(f64, f64, f64)] = if k > 0 { door } else { &[] };
        let walls = [
            wall,
            if k < 2 { wall } else { end_wall },
            wall,
            if k > 0 { wall } else { end_wall },
        ];
        let look = RoomLook {
            walls,
            floor,
            ceiling,
        };
        room(
            &mut b,
            ((x0, x0 + W), (0.0, D), H),
            [&[], east, &[], west],
            &look,
        );
        for x in [1.3, 3.7] {
            table(
                &mut b,
                Point3::new(x0 + x, D - 0.36, 0.0),
                0.0,
                Vector3::new(desk_length, 0.7, 0.75),
                desk,
            );
        }
        b.cuboid(
            Point3::new(x0 + 2.5, 0.26, 0.0),
            Vector3::new(1.2, 0.5, 1.6),
            0.0,
            cabinet,
            HiddenFaces::ON_FLOOR,
        );
        b.cylinder(Point3::new(x0 + 0.4, D - 0.3, 0.0), 0.15, 0.4, bin);
        let size = Vector3::new(
            rng.random_range(0.2..0.4),
            rng.random_range(0.2..0.3),
            rng.random_range(0.1..0.3),
        );
        let x = x0 + rng.random_range(0.8..4.2);
        b.cuboid(
            Point3::new(x, D - 0.36, 0.75),
            size,
            rng.random_range(0.0..PI),
            random_material(rng),
            HiddenFaces::ON_FLOOR,
        );
    }
    let xs = [1.2, 2.6, 3.9, 5.0, 6.1, 7.5, 8.9, 10.0, 11.1, 12.4, 13.8];
    let map = walk(&xs, 2.2, 1.8, 1.5, 0.8, 2.5, 1.1);
    let query = walk(&xs, 1.9, 2.1, 1.2, -0.6, 2.5, 0.8);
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
            "the same rooms at 1.2 m with the opposite swing",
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
    use crate::simulator::stream_rng;
    use std::collections::BTreeMap;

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
