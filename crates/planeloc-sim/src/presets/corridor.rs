//! `corridor`: a 40×2.4×2.6 m corridor with a long counter along one wall.
//!
//! What it tests: the pose along the corridor's axis is unobservable — every surface runs
//! the length of it (walls, floor, and a 34 m counter 0.9 m high and 0.5 m deep against the
//! far wall), so a local map fits at many places along it. No full pose may be reported
//! (`tests/localize_worlds.rs` allows no wrong one); the other five degrees of freedom are
//! fixed, and the localizer must report them as a partial pose
//! (`planeloc::localize::partial`). The counter makes the two sides different: turned by
//! 180° the local map's counter would stand where the map has a bare wall (the symmetric
//! twin of a plain corridor is the `symmetric` world's subject). Walls, floor, ceiling and
//! counter are plain, with only a fine grain; the seed picks nothing but the grain's noise
//! seeds (and the hand shake).
//!
//! Trajectories, back-and-forth walks along the axis: `map` 24 m along the corridor and back at
//! 1.5 m, looking at both walls; `query` a shorter stretch at 1.25 m with a smaller swing.

use nalgebra::{Point3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::common::{RoomLook, room, spec, walk};
use crate::texture::{Lighting, Material};
use crate::world::{HiddenFaces, World, WorldBuilder};

/// The corridor preset.
pub(super) fn corridor(rng: &mut ChaCha8Rng) -> World {
    let mut b = WorldBuilder::new("corridor");
    let featureless = |rng: &mut ChaCha8Rng, c: [f32; 3]| Material {
        grain: 0.012,
        grain_contrast: 0.35,
        ..Material::plain(c, rng.random())
    };
    let wall = featureless(rng, [0.78, 0.76, 0.7]);
    let floor = featureless(rng, [0.4, 0.4, 0.42]);
    let ceiling = featureless(rng, [0.9, 0.9, 0.9]);
    let counter = featureless(rng, [0.55, 0.4, 0.28]);
    let look = RoomLook {
        walls: [wall; 4],
        floor,
        ceiling,
    };
    room(&mut b, ((0.0, 40.0), (0.0, 2.4), 2.6), [&[]; 4], &look);
    b.cuboid(
        Point3::new(20.0, 2.15, 0.0),
        Vector3::new(34.0, 0.5, 0.9),
        0.0,
        counter,
        HiddenFaces::ON_FLOOR,
    );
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
