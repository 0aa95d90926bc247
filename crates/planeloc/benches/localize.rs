//! Localization speed on synthetic segment maps (issue 6): one localization of a 10-segment
//! local map, PlaneLoc preset, single-threaded and on all cores, against global maps of
//! about 100, 1 000 and 10 000 segments. A map tiles independent random scenes of 100
//! rectangles (each ~1 m², random colours) on a 12 m grid; the local map is cut from the
//! first tile and moved into the query camera frame.
//!
//! Run: `cargo bench -p planeloc --bench localize -- --warm-up-time 1 --measurement-time 3`.
//! Peak memory of the largest case: `/usr/bin/time -v` on the bench binary filtered to
//! `10000` (it includes building the synthetic map and the localizer's indexes).

// `criterion_group!` generates an undocumented public function.
#![allow(missing_docs)]

#[path = "../tests/support/synthetic_maps.rs"]
mod synthetic_maps;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::{Point3, Vector3};
use planeloc::config::Config;
use planeloc::geometry::Pose;
use planeloc::localize::Localizer;
use planeloc::map::LocalizationMap;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use synthetic_maps::{local_map, map_of, random_pose, random_scene};

/// Rectangles per tile.
const TILE_SEGMENTS: usize = 100;
/// Distance between tile centres, metres.
const TILE_SPACING: f64 = 12.0;

/// A global map of `tiles` tiles and the true query camera pose (in tile 0).
fn tiled_map(tiles: usize) -> (LocalizationMap, Pose) {
    let side = (tiles as f64).sqrt().ceil() as usize;
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let t_world_cam = random_pose(&mut rng, 0.5);
    let mut segments = Vec::with_capacity(tiles * TILE_SEGMENTS);
    for tile in 0..tiles {
        let offset = Vector3::new(
            (tile % side) as f64 * TILE_SPACING,
            (tile / side) as f64 * TILE_SPACING,
            0.0,
        );
        let eye = Point3::from(offset);
        segments.extend(random_scene(&mut rng, TILE_SEGMENTS, &eye));
    }
    (map_of(segments), t_world_cam)
}

fn bench_localize(c: &mut Criterion) {
    let config = Config::planeloc();
    let mut group = c.benchmark_group("localize_planeloc");
    group.sample_size(10);
    for tiles in [1usize, 10, 100] {
        let (global, t_world_cam) = tiled_map(tiles);
        let local = local_map(&global, &(0..10).collect::<Vec<_>>(), &t_world_cam);
        let segments = global.len();
        // first, so that the peak holds one localizer's indexes, not two
        group.bench_with_input(BenchmarkId::new("prepare", segments), &global, |b, g| {
            b.iter(|| Localizer::new(&config, g))
        });
        let localizer = Localizer::new(&config, &global);
        let single = rayon::ThreadPoolBuilder::new().num_threads(1).build();
        if let Ok(pool) = single {
            group.bench_with_input(BenchmarkId::new("1_thread", segments), &local, |b, l| {
                b.iter(|| pool.install(|| localizer.localize(l)))
            });
        }
        group.bench_with_input(BenchmarkId::new("all_cores", segments), &local, |b, l| {
            b.iter(|| localizer.localize(l))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_localize);
criterion_main!(benches);
