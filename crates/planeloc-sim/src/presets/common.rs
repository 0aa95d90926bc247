//! Building blocks every world shares: the palette and random materials, the room shell
//! (four walls with door openings, floor, ceiling), the table and shelf models, floor
//! placement that keeps objects apart, and the trajectory helpers (the hand shake, a named
//! [`TrajectorySpec`], a back-and-forth walk along x).
//!
//! Everything random here draws from the world's stream (stream 0 of the seed, see the crate
//! doc) in the order the calls are made, so a world is fixed by its seed and by the order in
//! which it calls these helpers.

use std::f64::consts::PI;

use nalgebra::{Point3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::texture::{Material, Pattern};
use crate::trajectory::{HandShake, Keyframe, TrajectorySpec};
use crate::world::{HiddenFaces, WorldBuilder};

/// Colours to pick from (linear RGB).
pub(super) const PALETTE: [[f32; 3]; 12] = [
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
pub(super) fn random_material(rng: &mut ChaCha8Rng) -> Material {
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

/// The hand shake of every preset trajectory.
fn shake(rng: &mut ChaCha8Rng) -> HandShake {
    HandShake::random(rng, 0.015, 0.012)
}

/// A named closed trajectory through `keyframes`, `period` seconds per loop, with the preset
/// hand shake.
pub(super) fn spec(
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
pub(super) struct RoomLook {
    pub(super) walls: [Material; 4],
    pub(super) floor: Material,
    pub(super) ceiling: Material,
}

/// Four walls, floor and ceiling of the box `[x0, x1] × [y0, y1] × [0, height]`, seen from
/// inside; `doors[i]` are the openings of wall `i` (south, east, north, west).
pub(super) fn room(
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
pub(super) fn table(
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
pub(super) fn shelf(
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
pub(super) struct Footprints(pub(super) Vec<(f64, f64, f64)>);

impl Footprints {
    /// A free spot of radius `r` in the box `x × y` after at most 64 tries.
    pub(super) fn place(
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

/// Keyframes of a back-and-forth walk along x: forward at `y_out`, back at `y_back`,
/// through `xs`, at height `z`, looking `look` metres ahead turned alternately by ±`swing`.
pub(super) fn walk(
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
