//! Rendering speed of the simulator: 640×480 RGB-D frames of the `workshop` world on one
//! thread (the renderer is single-threaded), noise-free and with the Kinect-like model.
//! Throughput is reported as elements (frames) per second.

// criterion's macros generate undocumented items.
#![allow(missing_docs)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use planeloc_sim::{DepthNoise, SensorConfig, Simulator, WorldKind};

fn bench_render(c: &mut Criterion) {
    let mut group = c.benchmark_group("render_workshop_640x480");
    group.throughput(Throughput::Elements(1));
    group.sample_size(20);
    for (name, noise) in [("exact", DepthNoise::None), ("kinect", DepthNoise::Kinect)] {
        let config = SensorConfig {
            noise,
            ..SensorConfig::default()
        };
        let Ok(sim) = Simulator::preset(WorldKind::Workshop, config, 7) else {
            return;
        };
        let Ok(poses) = sim.trajectory("map", 1200) else {
            return;
        };
        let mut i = 0;
        group.bench_function(name, |b| {
            b.iter(|| {
                i = (i + 37) % poses.len();
                sim.rgbd(i, &poses[i])
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_render);
criterion_main!(benches);
