//! Optimisation time of the [JAM16] pose–plane graph against the number of keyframes and
//! planes, for both plane parametrisations (graph building + Gauss–Newton to convergence).
//!
//! Run briefly: `cargo bench -p planeloc --bench planes_slam -- --warm-up-time 1 --measurement-time 3`.

// `criterion_group!` generates an undocumented public function.
#![allow(missing_docs)]

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::{Unit, Vector3};
use planeloc::geometry::Plane;
use planeloc::slam::experiment::{Scenario, room, run_model, trajectory};
use planeloc::slam::{PlaneModel, PlanesSlamConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The room's floor and two walls, plus (for 6 planes) a ceiling and the two opposite walls.
fn planes(count: usize, config: &PlanesSlamConfig) -> Vec<Plane> {
    let mut planes = room(0.0, config.wall_distance);
    let extra = [
        Plane::new(Unit::new_normalize(Vector3::new(0.0, 0.0, -1.0)), -3.0),
        Plane::new(Vector3::x_axis(), -1.0),
        Plane::new(Vector3::y_axis(), -1.0),
    ];
    planes.extend(extra.into_iter().take(count.saturating_sub(planes.len())));
    planes
}

fn bench_planes_slam(c: &mut Criterion) {
    let mut group = c.benchmark_group("planes_slam");
    group.sample_size(10);
    for keyframes in [50, 100, 200, 400] {
        for plane_count in [3, 6] {
            let config = PlanesSlamConfig {
                keyframes,
                ..PlanesSlamConfig::default()
            };
            let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
            let scenario = Scenario::simulate(
                &config,
                trajectory(keyframes),
                planes(plane_count, &config),
                &mut rng,
            );
            for model in [PlaneModel::Se3, PlaneModel::Minimal] {
                let id = BenchmarkId::new(model.name(), format!("{keyframes}kf_{plane_count}pl"));
                group.bench_with_input(id, &scenario, |b, s| {
                    b.iter(|| run_model(s, model, &config).map(|r| r.report.iterations))
                });
            }
        }
    }
    group.finish();
}

criterion_group!(benches, bench_planes_slam);
criterion_main!(benches);
