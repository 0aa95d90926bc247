//! Training observations for the learned descriptor (`planeloc::learned`), with exact
//! instance labels: [ACC22] §IV trains on synthetic data only, labelling each detection with
//! the mesh surface it shows; here each extracted segment is labelled with the world surface
//! most of its pixels show.
//!
//! For one world preset and seed, [`observations`] renders `frames_per_trajectory` views
//! spread evenly around every trajectory of the world, under a lighting drawn from the seed
//! (light direction, ambient, directional and head-light weights), extracts the segments
//! exactly as localization does ([`extract_rgbd`]) and keeps each segment whose mask is at
//! least [`MIN_LABEL_PURITY`] one ground-truth plane, as its [`Patch`]. The worlds' materials
//! are already drawn from the seed, so many seeds give many paints and patterns.

use std::collections::HashMap;

use planeloc::config::ExtractConfig;
use planeloc::extract::extract_rgbd;
use planeloc::learned::crop::Patch;
use planeloc::trajectory::StampedPose;
use rand::Rng;
use rayon::prelude::*;

use crate::SimError;
use crate::presets::WorldKind;
use crate::simulator::{SensorConfig, Simulator, stream_rng};
use crate::texture::Lighting;

/// Least share of a segment's pixels that must show its plane for it to be labelled.
pub const MIN_LABEL_PURITY: f64 = 0.8;
/// The seed stream of the training lighting.
const LIGHTING_STREAM: u64 = 3;

/// One labelled observation.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// The segment's patch.
    pub patch: Patch,
    /// The ground-truth plane id (unique within the world).
    pub plane: u16,
    /// Pixels of the segment.
    pub area_px: u32,
}

/// A lighting drawn from `rng`: light from above in any azimuth, ambient 0.1–0.4,
/// directional 0.2–0.7, head light 0.1–0.5.
fn random_lighting(rng: &mut impl Rng) -> Lighting {
    let azimuth: f64 = rng.random_range(0.0..std::f64::consts::TAU);
    let elevation: f64 = rng.random_range(0.3..1.4);
    Lighting {
        to_light_in_world: nalgebra::Vector3::new(
            elevation.cos() * azimuth.cos(),
            elevation.cos() * azimuth.sin(),
            elevation.sin(),
        ),
        ambient: rng.random_range(0.1..0.4),
        directional: rng.random_range(0.2..0.7),
        head: rng.random_range(0.1..0.5),
    }
}

/// The labelled observations of world `kind` of `seed` (see the module doc), in trajectory
/// and frame order.
pub fn observations(
    kind: WorldKind,
    seed: u64,
    frames_per_trajectory: usize,
    extract: &ExtractConfig,
) -> Result<Vec<Observation>, SimError> {
    let base = Simulator::preset(kind, SensorConfig::default(), seed)?;
    let mut world = base.world().clone();
    world.lighting = random_lighting(&mut stream_rng(seed, LIGHTING_STREAM));
    let sim = Simulator::new(world, SensorConfig::default(), seed)?;
    let poses: Vec<StampedPose> = sim
        .world()
        .trajectories
        .iter()
        .flat_map(|spec| {
            (0..frames_per_trajectory).map(move |k| {
                let t = spec.period * k as f64 / frames_per_trajectory.max(1) as f64;
                StampedPose {
                    timestamp: t,
                    t_world_cam: spec.pose_at(t),
                }
            })
        })
        .collect();
    Ok(poses
        .par_iter()
        .enumerate()
        .flat_map_iter(|(index, pose)| {
            let frame = sim.rgbd(index, pose);
            let segments = extract_rgbd(&frame.frame, extract)
                .map(|e| e.segments)
                .unwrap_or_default();
            segments
                .into_iter()
                .filter_map(|segment| {
                    let plane = majority_label(&frame.labels.data, segment.mask.indices())?;
                    Some(Observation {
                        patch: Patch::of_segment(&frame.frame.rgb, &segment.mask)?,
                        plane,
                        area_px: segment.image_area_px,
                    })
                })
                .collect::<Vec<_>>()
        })
        .collect())
}

/// The plane id that at least [`MIN_LABEL_PURITY`] of `pixels` show (0, non-planar, never).
fn majority_label(labels: &[u16], pixels: impl Iterator<Item = u32>) -> Option<u16> {
    let mut counts: HashMap<u16, usize> = HashMap::new();
    let mut total = 0usize;
    for p in pixels {
        *counts
            .entry(labels.get(p as usize).copied().unwrap_or(0))
            .or_default() += 1;
        total += 1;
    }
    let (&label, &count) = counts
        .iter()
        .max_by_key(|&(l, c)| (*c, std::cmp::Reverse(*l)))?;
    (label != 0 && count as f64 >= MIN_LABEL_PURITY * total as f64).then_some(label)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn majority_needs_purity_and_a_plane() {
        assert_eq!(majority_label(&[3, 3, 3, 3, 0], 0..5), Some(3));
        assert_eq!(majority_label(&[3, 3, 3, 2, 0], 0..5), None);
        assert_eq!(majority_label(&[0, 0, 0, 0, 0], 0..5), None);
        assert_eq!(majority_label(&[1], std::iter::empty()), None);
    }

    #[test]
    fn cabinet_observations_repeat_the_same_planes() {
        let extract = planeloc::Config::planeloc().extract;
        let obs = observations(WorldKind::Cabinet, 5, 6, &extract).expect("cabinet");
        assert!(obs.len() >= 6, "{} observations", obs.len());
        let mut planes: Vec<u16> = obs.iter().map(|o| o.plane).collect();
        planes.sort_unstable();
        planes.dedup();
        // a few surfaces, each seen from several of the views
        assert!(
            planes.len() >= 2 && planes.len() * 2 <= obs.len(),
            "{planes:?} of {}",
            obs.len()
        );
        assert_eq!(
            obs,
            observations(WorldKind::Cabinet, 5, 6, &extract).expect("again")
        );
    }
}
