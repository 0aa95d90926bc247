//! Named procedural worlds and their trajectories, generated from a seed.
//!
//! | preset | what | why |
//! |---|---|---|
//! | `workshop` | 8×8×3 m room with cabinets, tables, shelves, boxes, pillars, a barrel, a pipe, balls | like the PUT workshop of \[ECMR17\] §5 / \[RAS19\] §5 |
//! | `office` | three rooms in a row joined by doors (5.0×4.0, 4.2×4.9, 5.6×4.5 m), the same desk, cabinet and bin models in each but arranged differently, a shelf in one | repeated furniture: parts look alike, the whole fits one place |
//! | `corridor` | 40×2.4×2.6 m corridor, a long counter along one wall | the pose along its axis is unobservable: partial poses |
//! | `symmetric` | 6×6 m room; layout, appearance and lighting invariant under a 180° turn about z | two equally good poses |
//! | `cabinet` | one box on a floor | like TUM fr3/cabinet |
//!
//! Every world has the trajectories `map` (covers the world) and `query` (another height,
//! heading offset, radius or direction); `office` adds `walk` (a single pass at another
//! height). The seed moves and resizes furniture and picks colours and textures; the layout
//! (rooms, camera paths) is fixed per preset, so the paths always stay clear of furniture
//! (more than 0.3 m from every surface, checked by a test).
//!
//! Modules, one per world, each a function from the world's random stream to a [`World`]
//! that [`WorldKind::build`] calls:
//! - `workshop`: the cluttered room, built as room shell, cabinets and shelves, tables and
//!   pillars, boxes, round objects, trajectories;
//! - `office`: the three rooms, their fixed layout, the wall paints and the furnishing;
//! - `corridor`: the featureless corridor and its counter;
//! - `symmetric`: the half-turn-symmetric room, built as shell, furniture pairs, trajectories;
//! - `cabinet`: the box on a floor;
//! - `common`: what they share — the palette and random materials, the room shell, the table
//!   and shelf models, floor placement, the hand shake and walk trajectories.

mod cabinet;
mod common;
mod corridor;
mod office;
mod symmetric;
mod workshop;

use std::fmt;
use std::str::FromStr;

use rand_chacha::ChaCha8Rng;

use crate::SimError;
use crate::world::World;

/// The named world presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WorldKind {
    /// PUT-workshop-like cluttered room.
    Workshop,
    /// Three rooms with doors and repeated furniture.
    Office,
    /// A long featureless corridor with a counter along one wall.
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
            WorldKind::Workshop => workshop::workshop(rng),
            WorldKind::Office => office::office(rng),
            WorldKind::Corridor => corridor::corridor(rng),
            WorldKind::Symmetric => symmetric::symmetric(rng),
            WorldKind::Cabinet => cabinet::cabinet(rng),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::Shape;
    use crate::simulator::stream_rng;
    use nalgebra::Point3;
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
