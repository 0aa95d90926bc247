//! `corridor`: a 40×2×2.6 m corridor with nothing in it.
//!
//! What it tests: the pose along the corridor's axis is unobservable — a local map fits at
//! many places along it — so the localizer must answer "unknown" (`tests/localize_worlds.rs`
//! allows no wrong pose). Walls, floor and ceiling are plain, with only a fine grain; the seed
//! picks nothing but the grain's noise seeds (and the hand shake).
//!
//! Trajectories, back-and-forth walks along the axis: `map` 24 m along the corridor and back at
//! 1.5 m, looking at both walls; `query` a shorter stretch at 1.25 m with a smaller swing.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::common::{RoomLook, room, spec, walk};
use crate::texture::{Lighting, Material};
use crate::world::{World, WorldBuilder};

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
