//! `cabinet`: one box on a floor, like TUM fr3/cabinet.
//!
//! What it tests: the smallest world — a patterned 8×8 m floor and one cuboid (0.8–1.0 ×
//! 0.45–0.55 × 0.7–0.8 m, turned by up to ±0.3 rad, sizes and yaw from the seed) — for quick
//! rendering and noise checks (`tests/render_truth.rs`) and the command-line tests.
//!
//! Trajectories, circles looking at the box: `map` of 1.8 m radius at 1.3 m, `query` reversed,
//! of 1.4 m radius at 1.0 m.

use nalgebra::{Point3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::common::{random_material, spec};
use crate::texture::{Lighting, Material, Pattern};
use crate::trajectory::orbit_looking_at;
use crate::world::{HiddenFaces, World, WorldBuilder};

/// The cabinet preset.
pub(super) fn cabinet(rng: &mut ChaCha8Rng) -> World {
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
