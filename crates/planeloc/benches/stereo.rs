//! Stereo matcher speed (`planeloc::extract::stereo`): ms per 640×480 pair with 128
//! disparities, single-threaded and on all cores, on a synthetic textured pair (a random
//! texture on a slanted plane, right image resampled from the left).

// `criterion_group!` generates an undocumented public function.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use planeloc::config::StereoConfig;
use planeloc::extract::stereo::match_stereo;
use planeloc::{Image, RgbImage};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const WIDTH: u32 = 640;
const HEIGHT: u32 = 480;

/// Left texture and the right view of a plane whose disparity grows from 20 to 100 px
/// left to right.
fn pair() -> (RgbImage, RgbImage) {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let texture: Vec<u8> = (0..WIDTH * HEIGHT).map(|_| rng.random()).collect();
    let left = Image {
        width: WIDTH,
        height: HEIGHT,
        data: texture.iter().map(|&v| [v, v, v]).collect(),
    };
    let right_data = (0..HEIGHT)
        .flat_map(|y| {
            let texture = &texture;
            (0..WIDTH).map(move |x| {
                let disparity = 20.0 + 80.0 * f64::from(x) / f64::from(WIDTH);
                let source = (f64::from(x) + disparity).round() as u32;
                let v = texture[(y * WIDTH + source.min(WIDTH - 1)) as usize];
                [v, v, v]
            })
        })
        .collect();
    let right = Image {
        width: WIDTH,
        height: HEIGHT,
        data: right_data,
    };
    (left, right)
}

fn bench(c: &mut Criterion) {
    let (left, right) = pair();
    let config = StereoConfig {
        max_disparity: 128,
        ..StereoConfig::default()
    };
    let mut group = c.benchmark_group("stereo_640x480_d128");
    group.sample_size(10);
    for (name, threads) in [("single_thread", 1), ("all_cores", 0)] {
        let Ok(pool) = rayon::ThreadPoolBuilder::new().num_threads(threads).build() else {
            continue;
        };
        group.bench_function(name, |b| {
            b.iter(|| pool.install(|| match_stereo(&left, &right, &config)))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
