//! Speed of the learned descriptor's inference on one core (issue 25: ≤ 1 ms per segment):
//! the patch of a 200 × 150 px segment of a 640 × 480 image ([`Patch::of_segment`]) and the
//! network's descriptor of it ([`DescriptorModel::describe_patch`], the shipped shape), each
//! on the calling thread.
//!
//! Run: `cargo bench -p planeloc --bench learned -- --warm-up-time 1 --measurement-time 3`.

// `criterion_group!` generates an undocumented public function.
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use planeloc::RgbImage;
use planeloc::learned::crop::Patch;
use planeloc::learned::model::DescriptorModel;
use planeloc::learned::net::{DescriptorNet, NetShape};
use planeloc::segment::PixelMask;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn bench(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(25);
    let mut image = RgbImage::filled(640, 480, [0, 0, 0]);
    image.data.iter_mut().for_each(|p| *p = rng.random());
    let indices: Vec<u32> = (100..250)
        .flat_map(|y| (200..400).map(move |x| y * 640 + x))
        .collect();
    let mask = PixelMask::from_indices(640, 480, &indices);
    let net = DescriptorNet::new(NetShape::DEFAULT, 0, &mut rng);
    let model = DescriptorModel::new(&net, String::new());
    let patch = Patch::of_segment(&image, &mask).expect("patch");
    let mut group = c.benchmark_group("learned_descriptor");
    group.bench_function("patch_200x150", |b| {
        b.iter(|| Patch::of_segment(black_box(&image), black_box(&mask)))
    });
    group.bench_function("describe", |b| {
        b.iter(|| model.describe_patch(black_box(&patch)))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
