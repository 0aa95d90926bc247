//! Training the descriptor network as an instance classifier ([ACC22] §IV, [IROS21] §III):
//! every planar surface is a class, and each observation of it is classified as that class
//! through a dropout and linear head over the descriptor, with the softmax cross entropy.
//! [ACC22] trains with Adam (learning rate 10⁻⁵ from pretrained weights, weight decay 10⁻⁴);
//! ours starts from random weights, so its rate is larger ([`TrainOptions::default`]), and
//! the weight decay is decoupled (AdamW).
//!
//! Each sample is a [`Patch`] and a class. Every epoch, the samples are shuffled, and every
//! sample gets a random view and colour augmentation ([`random_view`], [`augment`]) and a
//! dropout mask, all drawn from streams of the seed fixed by (epoch, batch, chunk). The
//! gradient of a batch is summed per chunk of [`CHUNK`] samples in parallel and the chunks
//! are added in order, so a seed gives the same network for any thread count.
//! [`Trainer::to_bytes`] saves everything needed to resume after any epoch.

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::crop::{Patch, augment, random_view};
use super::net::{DescriptorNet, HEAD_DROPOUT, NetShape};

/// Samples per parallel gradient chunk.
pub const CHUNK: usize = 8;

/// One training observation.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingSample {
    /// Its patch.
    pub patch: Patch,
    /// Its surface instance, `0 .. classes`.
    pub class: u32,
}

/// Optimiser settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainOptions {
    /// Passes over the samples.
    pub epochs: u32,
    /// Samples per step.
    pub batch: usize,
    /// Adam step size.
    pub learning_rate: f32,
    /// Decoupled weight decay per step, relative to the step size.
    pub weight_decay: f32,
    /// Seed of the initial weights, the shuffles, the views, augmentation and dropout.
    pub seed: u64,
}

impl Default for TrainOptions {
    fn default() -> Self {
        Self {
            epochs: 20,
            batch: 64,
            learning_rate: 2e-3,
            weight_decay: 1e-4,
            seed: 0,
        }
    }
}

/// The network being trained, with the optimiser's state.
#[derive(Debug, Clone, PartialEq)]
pub struct Trainer {
    /// The network with its head.
    pub net: DescriptorNet,
    /// Settings.
    pub options: TrainOptions,
    /// Epochs done.
    pub epochs_done: u32,
    /// Adam steps done.
    steps: u64,
    first_moment: Vec<f32>,
    second_moment: Vec<f32>,
}

/// What one epoch measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpochReport {
    /// The epoch (1-based).
    pub epoch: u32,
    /// Mean cross entropy.
    pub loss: f32,
}

const BETA1: f32 = 0.9;
const BETA2: f32 = 0.999;
const EPSILON: f32 = 1e-8;
/// Magic and version of [`Trainer::to_bytes`].
const CHECKPOINT_MAGIC: &[u8; 8] = b"PLDTRN01";

impl Trainer {
    /// A fresh network of `shape` for `classes` classes.
    pub fn new(shape: NetShape, classes: usize, options: TrainOptions) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
        let net = DescriptorNet::new(shape, classes, &mut rng);
        let len = net.params.len();
        Self {
            net,
            options,
            epochs_done: 0,
            steps: 0,
            first_moment: vec![0.0; len],
            second_moment: vec![0.0; len],
        }
    }

    /// Runs one epoch over `samples`; `on_batch` is called after each step.
    pub fn epoch(
        &mut self,
        samples: &[TrainingSample],
        on_batch: &(dyn Fn() + Sync),
    ) -> EpochReport {
        let epoch = self.epochs_done;
        let mut order: Vec<usize> = (0..samples.len()).collect();
        order.shuffle(&mut self.stream(epoch, u64::MAX));
        let batch = self.options.batch.max(1);
        let mut total_loss = 0.0f64;
        for (b, indices) in order.chunks(batch).enumerate() {
            let (grad, loss) = self.batch_gradient(samples, indices, epoch, b as u64);
            total_loss += f64::from(loss);
            self.step(&grad, indices.len());
            on_batch();
        }
        self.epochs_done += 1;
        EpochReport {
            epoch: self.epochs_done,
            loss: (total_loss / samples.len().max(1) as f64) as f32,
        }
    }

    /// Steps per epoch for `samples` samples.
    pub fn batches(&self, samples: usize) -> usize {
        samples.div_ceil(self.options.batch.max(1))
    }

    /// The generator of (epoch, stream) of this seed.
    fn stream(&self, epoch: u32, stream: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(self.options.seed ^ (u64::from(epoch) << 32));
        rng.set_stream(stream);
        rng
    }

    /// The summed gradient and loss of one batch.
    fn batch_gradient(
        &self,
        samples: &[TrainingSample],
        indices: &[usize],
        epoch: u32,
        batch: u64,
    ) -> (Vec<f32>, f32) {
        let side = self.net.shape.input_side;
        let len = self.net.params.len();
        let chunks: Vec<(Vec<f32>, f32)> = indices
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(c, chunk)| {
                let mut rng = self.stream(epoch, batch * 1024 + c as u64);
                let mut grad = vec![0.0; len];
                let mut loss = 0.0;
                for &i in chunk {
                    let sample = &samples[i];
                    let mut input = sample.patch.input(random_view(&mut rng), side);
                    augment(&mut input, side, &mut rng);
                    let keep: Vec<bool> = (0..self.net.shape.descriptor_len)
                        .map(|_| !rng.random_bool(f64::from(HEAD_DROPOUT)))
                        .collect();
                    loss +=
                        self.net
                            .gradient(&input, sample.class as usize, Some(&keep), &mut grad);
                }
                (grad, loss)
            })
            .collect();
        let mut total = vec![0.0; len];
        let mut loss = 0.0;
        for (grad, l) in chunks {
            total.iter_mut().zip(&grad).for_each(|(t, g)| *t += g);
            loss += l;
        }
        (total, loss)
    }

    /// One AdamW step with the mean gradient of `count` samples.
    fn step(&mut self, grad: &[f32], count: usize) {
        self.steps += 1;
        let t = self.steps as i32;
        let (lr, decay) = (self.options.learning_rate, self.options.weight_decay);
        let correction1 = 1.0 - BETA1.powi(t);
        let correction2 = 1.0 - BETA2.powi(t);
        let scale = 1.0 / count.max(1) as f32;
        for (((p, g), m), v) in self
            .net
            .params
            .iter_mut()
            .zip(grad)
            .zip(&mut self.first_moment)
            .zip(&mut self.second_moment)
        {
            let g = g * scale;
            *m = BETA1 * *m + (1.0 - BETA1) * g;
            *v = BETA2 * *v + (1.0 - BETA2) * g * g;
            let update = (*m / correction1) / ((*v / correction2).sqrt() + EPSILON);
            *p -= lr * (update + decay * *p);
        }
    }

    /// The checkpoint: magic, shape, options, counters, parameters and moments.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = CHECKPOINT_MAGIC.to_vec();
        let s = self.net.shape;
        let header: [u64; 12] = [
            s.input_side as u64,
            s.input_channels as u64,
            s.conv_channels[0] as u64,
            s.conv_channels[1] as u64,
            s.conv_channels[2] as u64,
            s.conv_channels[3] as u64,
            s.descriptor_len as u64,
            self.net.classes as u64,
            u64::from(self.options.epochs),
            self.options.batch as u64,
            self.options.seed,
            self.steps,
        ];
        header.iter().for_each(|v| out.extend(v.to_le_bytes()));
        out.extend(self.epochs_done.to_le_bytes());
        out.extend(self.options.learning_rate.to_le_bytes());
        out.extend(self.options.weight_decay.to_le_bytes());
        for values in [&self.net.params, &self.first_moment, &self.second_moment] {
            values.iter().for_each(|v| out.extend(v.to_le_bytes()));
        }
        out
    }

    /// The trainer saved by [`Self::to_bytes`]; `None` when the bytes are not one.
    pub fn from_bytes(bytes: &[u8]) -> Option<Self> {
        let rest = bytes.strip_prefix(CHECKPOINT_MAGIC)?;
        let (header, rest) = rest.split_at_checked(12 * 8)?;
        let h: Vec<u64> = header
            .chunks_exact(8)
            .map(|c| u64::from_le_bytes(c.try_into().unwrap_or_default()))
            .collect();
        let (counters, rest) = rest.split_at_checked(12)?;
        let word =
            |i: usize| -> [u8; 4] { counters[i * 4..i * 4 + 4].try_into().unwrap_or_default() };
        let small = |v: u64| usize::try_from(v).ok().filter(|&v| v > 0 && v < 1 << 20);
        let shape = NetShape {
            input_side: small(h[0]).filter(|s| s.is_multiple_of(16))?,
            input_channels: small(h[1])?,
            conv_channels: [small(h[2])?, small(h[3])?, small(h[4])?, small(h[5])?],
            descriptor_len: small(h[6])?,
        };
        let classes = small(h[7])?;
        let floats: Vec<f32> = rest
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap_or_default()))
            .collect();
        if !rest.len().is_multiple_of(4) || !floats.len().is_multiple_of(3) {
            return None;
        }
        let n = floats.len() / 3;
        let net = DescriptorNet::from_params(shape, classes, floats[..n].to_vec())?;
        Some(Self {
            net,
            options: TrainOptions {
                epochs: u32::try_from(h[8]).ok()?,
                batch: small(h[9])?,
                learning_rate: f32::from_le_bytes(word(1)),
                weight_decay: f32::from_le_bytes(word(2)),
                seed: h[10],
            },
            epochs_done: u32::from_le_bytes(word(0)),
            steps: h[11],
            first_moment: floats[n..2 * n].to_vec(),
            second_moment: floats[2 * n..].to_vec(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::RgbImage;
    use crate::segment::PixelMask;

    const SMALL: NetShape = NetShape {
        input_side: 16,
        input_channels: 4,
        conv_channels: [4, 8, 8, 8],
        descriptor_len: 8,
    };

    /// Patches of a square on a plain background: class 0 red, class 1 green, class 2 blue,
    /// four of each with different backgrounds.
    fn samples() -> Vec<TrainingSample> {
        let indices: Vec<u32> = (8..24)
            .flat_map(|y| (8..24).map(move |x| y * 32 + x))
            .collect();
        let mask = PixelMask::from_indices(32, 32, &indices);
        (0..12)
            .map(|i| {
                let class = i % 3;
                let grey = 40 + 40 * (i / 3) as u8;
                let mut image = RgbImage::filled(32, 32, [grey; 3]);
                let mut colour = [30u8; 3];
                colour[class] = 220;
                for &p in &indices {
                    image.data[p as usize] = colour;
                }
                TrainingSample {
                    patch: Patch::of_segment(&image, &mask).expect("patch"),
                    class: class as u32,
                }
            })
            .collect()
    }

    #[test]
    fn training_separates_three_colours_deterministically_and_resumes() {
        let samples = samples();
        let options = TrainOptions {
            epochs: 30,
            batch: 6,
            learning_rate: 1e-2,
            ..TrainOptions::default()
        };
        let mut trainer = Trainer::new(SMALL, 3, options);
        let first = trainer.epoch(&samples, &|| ());
        let mut resumed = Trainer::from_bytes(&trainer.to_bytes()).expect("checkpoint");
        assert_eq!(resumed, trainer);
        let mut last = first;
        for _ in 1..options.epochs {
            last = trainer.epoch(&samples, &|| ());
            resumed.epoch(&samples, &|| ());
        }
        assert_eq!(
            resumed.net, trainer.net,
            "a resumed run trains the same network"
        );
        assert!(
            last.loss < 0.3 * first.loss,
            "loss {} → {}",
            first.loss,
            last.loss
        );
        // descriptors: each sample's nearest other sample is of its own class
        let net = trainer.net.without_head();
        let d: Vec<Vec<f32>> = samples
            .iter()
            .map(|s| net.describe(&s.patch.input(crate::learned::crop::View::CENTRE, 16)))
            .collect();
        for (i, a) in d.iter().enumerate() {
            let nearest = (0..d.len())
                .filter(|&j| j != i)
                .min_by(|&j, &k| {
                    let dist =
                        |b: &Vec<f32>| a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f32>();
                    dist(&d[j]).total_cmp(&dist(&d[k]))
                })
                .expect("others");
            assert_eq!(samples[nearest].class, samples[i].class, "sample {i}");
        }
        assert!(Trainer::from_bytes(b"PLDTRN01").is_none());
        assert!(Trainer::from_bytes(&trainer.to_bytes()[..100]).is_none());
    }
}
