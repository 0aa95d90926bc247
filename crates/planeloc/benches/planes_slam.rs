//! Optimisation time of the [JAM16] pose–plane graph against the number of keyframes and
//! planes, for both plane parametrisations (graph building + Gauss–Newton to convergence
//! with the envelope Cholesky). Every keyframe sees every plane (the experiment's model), so
//! a graph has `keyframes × planes` plane factors.
//!
//! Grid: 25/50/100/200 keyframes × 10/40 planes. Run briefly:
//! `cargo bench -p planeloc --bench planes_slam -- --warm-up-time 1 --measurement-time 3`.

// `criterion_group!` generates an undocumented public function.
#![allow(missing_docs)]

use std::f64::consts::PI;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::{Unit, Vector3};
use planeloc::geometry::Plane;
use planeloc::slam::experiment::{Scenario, room, run_model, trajectory};
use planeloc::slam::{PlaneModel, PlanesSlamConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The room's floor and two walls, then planes with normals spread over the sphere
/// (Fibonacci lattice) at distances 1–4 m from the origin, `count` in all.
fn planes(count: usize, config: &PlanesSlamConfig) -> Vec<Plane> {
    let mut planes = room(0.0, config.wall_distance);
    let golden = PI * (3.0 - 5f64.sqrt());
    let extra = count.saturating_sub(planes.len());
    planes.extend((0..extra).map(|k| {
        let z = 1.0 - 2.0 * (k as f64 + 0.5) / extra as f64;
        let r = (1.0 - z * z).sqrt();
        let phi = golden * k as f64;
        let normal = Unit::new_normalize(Vector3::new(r * phi.cos(), r * phi.sin(), z));
        Plane::new(normal, 1.0 + 3.0 * ((k * 7) % 11) as f64 / 10.0)
    }));
    planes.truncate(count);
    planes
}

fn bench_planes_slam(c: &mut Criterion) {
    let mut group = c.benchmark_group("planes_slam");
    group.sample_size(10);
    for keyframes in [25, 50, 100, 200] {
        for plane_count in [10, 40] {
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
