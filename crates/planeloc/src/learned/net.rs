//! The descriptor network: four strided 3×3 convolutions, global average pooling and a
//! linear layer, L2-normalised ([`DescriptorNet::describe`]); for training, a dropout and
//! linear classification head over the descriptor with a softmax cross entropy
//! ([`DescriptorNet::gradient`]), as [ACC22] §IV and [IROS21] §III train theirs.
//!
//! Tensors are `f32` channel planes (`channels × height × width`, row-major planes), which
//! nalgebra sees as column-major `pixels × channels` matrices. A convolution is `im2col`
//! followed by one matrix product (nalgebra's, which runs `matrixmultiply` for these sizes):
//! `out (P × C_out) = cols (P × 9·C_in) · W (9·C_in × C_out) + b`, where column
//! `k = 9·c + 3·dy + dx` of `cols` holds channel `c` shifted by `(dy − 1, dx − 1)`, sampled
//! every second pixel (stride 2, zero padding 1). The backward pass is the same products
//! transposed: `∂W = colsᵀ · ∂out`, `∂cols = ∂out · Wᵀ`, then `col2im`.
//!
//! The parameters live in one flat vector ([`DescriptorNet::params`]) with a fixed layout
//! (per layer: weights, then biases), so that the optimiser, the model file and the gradient
//! are all one slice of `f32`.

use nalgebra::{DMatrix, DMatrixView, DMatrixViewMut};
use rand::Rng;
use rand_distr::{Distribution, Normal};

/// The network's shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NetShape {
    /// Input side in pixels (square input); a multiple of 16.
    pub input_side: usize,
    /// Input channels (colour and mask).
    pub input_channels: usize,
    /// Output channels of the four convolutions.
    pub conv_channels: [usize; 4],
    /// Descriptor length.
    pub descriptor_len: usize,
}

impl NetShape {
    /// The shape of the shipped model: 48×48 inputs of 4 channels (RGB and mask), 16, 32, 64
    /// and 64 channels, 64-D descriptors.
    pub const DEFAULT: NetShape = NetShape {
        input_side: 48,
        input_channels: 4,
        conv_channels: [16, 32, 64, 64],
        descriptor_len: 64,
    };

    /// Input channels of every convolution.
    fn conv_inputs(&self) -> [usize; 4] {
        let c = self.conv_channels;
        [self.input_channels, c[0], c[1], c[2]]
    }

    /// Side of the input of convolution `layer`.
    fn side(&self, layer: usize) -> usize {
        self.input_side >> layer
    }

    /// Number of backbone parameters (convolutions and the descriptor layer).
    pub fn backbone_len(&self) -> usize {
        let convs: usize = self
            .conv_inputs()
            .iter()
            .zip(self.conv_channels)
            .map(|(&i, o)| 9 * i * o + o)
            .sum();
        convs + self.conv_channels[3] * self.descriptor_len + self.descriptor_len
    }

    /// Number of input values.
    pub fn input_len(&self) -> usize {
        self.input_channels * self.input_side * self.input_side
    }
}

/// Where a layer's weights and biases start in the flat parameter vector.
#[derive(Debug, Clone, Copy)]
struct Slot {
    weights: usize,
    biases: usize,
    rows: usize,
    cols: usize,
}

/// The descriptor network with an optional classification head of `classes` outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct DescriptorNet {
    /// Its shape.
    pub shape: NetShape,
    /// Classes of the training head (0: no head, inference only).
    pub classes: usize,
    /// Every parameter, in the layout of the module doc.
    pub params: Vec<f32>,
}

/// What the backward pass needs of one forward pass.
struct Trace {
    /// `im2col` of each convolution's input.
    cols: Vec<DMatrix<f32>>,
    /// Each convolution's output after the ReLU.
    activations: Vec<DMatrix<f32>>,
    /// The pooled features.
    pooled: Vec<f32>,
    /// The descriptor before normalisation, and its norm.
    raw: Vec<f32>,
    norm: f32,
}

/// Dropout probability of the training head ([ACC22] Fig. 4 places a dropout there).
pub const HEAD_DROPOUT: f32 = 0.3;
/// The head sees the unit descriptor times this scale. Ours, as in normalised-softmax
/// classifiers: with unit descriptors and small initial head weights, the logits stay near
/// 0 and Adam's bounded steps would need thousands of steps to grow the head far enough for
/// confident classes; the fixed scale lets the logits span ±16 from the start.
pub const HEAD_SCALE: f32 = 16.0;

impl DescriptorNet {
    /// A network with He-normal weights and zero biases drawn from `rng`.
    pub fn new(shape: NetShape, classes: usize, rng: &mut impl Rng) -> Self {
        let mut net = Self {
            shape,
            classes,
            params: Vec::new(),
        };
        let slots = net.slots();
        let total = slots.last().map_or(0, |s| s.biases + s.cols);
        net.params = vec![0.0; total];
        for slot in slots {
            let std = (2.0 / slot.rows as f32).sqrt();
            let normal = Normal::new(0.0, std).unwrap_or_else(|_| unreachable_normal());
            for w in &mut net.params[slot.weights..slot.weights + slot.rows * slot.cols] {
                *w = normal.sample(rng);
            }
        }
        net
    }

    /// The network of `shape` with `params` (length checked: `None` when it does not fit).
    pub fn from_params(shape: NetShape, classes: usize, params: Vec<f32>) -> Option<Self> {
        let net = Self {
            shape,
            classes,
            params,
        };
        let expected = net.slots().last().map_or(0, |s| s.biases + s.cols);
        (net.params.len() == expected).then_some(net)
    }

    /// This network without its training head.
    pub fn without_head(&self) -> Self {
        Self {
            shape: self.shape,
            classes: 0,
            params: self.params[..self.shape.backbone_len()].to_vec(),
        }
    }

    /// Weight matrices (`rows × cols`, column-major) and biases of every layer in order: four
    /// convolutions, the descriptor layer, the head when `classes > 0`.
    fn slots(&self) -> Vec<Slot> {
        let s = &self.shape;
        let mut dims: Vec<(usize, usize)> = s
            .conv_inputs()
            .iter()
            .zip(s.conv_channels)
            .map(|(&i, o)| (9 * i, o))
            .collect();
        dims.push((s.conv_channels[3], s.descriptor_len));
        if self.classes > 0 {
            dims.push((s.descriptor_len, self.classes));
        }
        let mut at = 0;
        dims.into_iter()
            .map(|(rows, cols)| {
                let slot = Slot {
                    weights: at,
                    biases: at + rows * cols,
                    rows,
                    cols,
                };
                at += rows * cols + cols;
                slot
            })
            .collect()
    }

    fn weights(&self, slot: &Slot) -> DMatrixView<'_, f32> {
        DMatrixView::from_slice(
            &self.params[slot.weights..slot.weights + slot.rows * slot.cols],
            slot.rows,
            slot.cols,
        )
    }

    /// The L2-normalised descriptor of `input` (`shape.input_len()` values).
    pub fn describe(&self, input: &[f32]) -> Vec<f32> {
        let trace = self.forward(input);
        trace.raw.iter().map(|v| v / trace.norm).collect()
    }

    fn forward(&self, input: &[f32]) -> Trace {
        let slots = self.slots();
        let s = self.shape;
        let mut cols = Vec::with_capacity(4);
        let mut activations: Vec<DMatrix<f32>> = Vec::with_capacity(4);
        for (layer, slot) in slots.iter().take(4).enumerate() {
            let x: &[f32] = match activations.last() {
                Some(a) => a.as_slice(),
                None => input,
            };
            let side = s.side(layer);
            let c = im2col(x, s.conv_inputs()[layer], side);
            let mut out = DMatrix::<f32>::zeros(c.nrows(), slot.cols);
            out.gemm(1.0, &c, &self.weights(slot), 0.0);
            let biases = &self.params[slot.biases..slot.biases + slot.cols];
            for (mut column, b) in out.column_iter_mut().zip(biases) {
                column.apply(|v| *v = (*v + b).max(0.0));
            }
            cols.push(c);
            activations.push(out);
        }
        let last = &activations[3];
        let pooled: Vec<f32> = last.column_iter().map(|c| c.mean()).collect();
        let slot = &slots[4];
        let raw = affine(
            self.weights(slot),
            &self.params[slot.biases..][..slot.cols],
            &pooled,
        );
        let norm = raw.iter().map(|v| v * v).sum::<f32>().sqrt().max(1e-12);
        Trace {
            cols,
            activations,
            pooled,
            raw,
            norm,
        }
    }

    /// Cross-entropy loss of `input` labelled `class` and its gradient, added to `grad`
    /// (same layout as `params`). `dropout` holds one keep flag per descriptor value (`None`:
    /// no dropout); the head sees the descriptor scaled by [`HEAD_SCALE`], and kept values
    /// also by `1 / (1 − HEAD_DROPOUT)`.
    pub fn gradient(
        &self,
        input: &[f32],
        class: usize,
        dropout: Option<&[bool]>,
        grad: &mut [f32],
    ) -> f32 {
        let slots = self.slots();
        let s = self.shape;
        let trace = self.forward(input);
        let descriptor: Vec<f32> = trace.raw.iter().map(|v| v / trace.norm).collect();
        let keep_scale = HEAD_SCALE / (1.0 - HEAD_DROPOUT);
        let mask: Vec<f32> = (0..s.descriptor_len)
            .map(|i| match dropout {
                Some(keep) if !keep.get(i).copied().unwrap_or(true) => 0.0,
                Some(_) => keep_scale,
                None => HEAD_SCALE,
            })
            .collect();
        let dropped: Vec<f32> = descriptor.iter().zip(&mask).map(|(d, m)| d * m).collect();
        let head = &slots[5];
        let logits = affine(
            self.weights(head),
            &self.params[head.biases..][..head.cols],
            &dropped,
        );
        let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let exp: Vec<f32> = logits.iter().map(|l| (l - max).exp()).collect();
        let total: f32 = exp.iter().sum();
        let loss = total.ln() + max - logits[class];
        let mut d_logits: Vec<f32> = exp.iter().map(|e| e / total).collect();
        d_logits[class] -= 1.0;
        let d_dropped = affine_backward(head, &self.params, &dropped, &d_logits, grad);
        // through the dropout and the normalisation: ∂x = (∂z − z (z·∂z)) / ‖x‖
        let d_desc: Vec<f32> = d_dropped.iter().zip(&mask).map(|(d, m)| d * m).collect();
        let dot: f32 = descriptor.iter().zip(&d_desc).map(|(z, d)| z * d).sum();
        let d_raw: Vec<f32> = descriptor
            .iter()
            .zip(&d_desc)
            .map(|(z, d)| (d - z * dot) / trace.norm)
            .collect();
        let d_pooled = affine_backward(&slots[4], &self.params, &trace.pooled, &d_raw, grad);
        let last = &trace.activations[3];
        let mut d_out = DMatrix::<f32>::from_fn(last.nrows(), last.ncols(), |_, c| {
            d_pooled[c] / last.nrows() as f32
        });
        for layer in (0..4).rev() {
            let slot = &slots[layer];
            let activation = &trace.activations[layer];
            d_out.zip_apply(activation, |d, a| {
                if a <= 0.0 {
                    *d = 0.0;
                }
            });
            let (w_grad, rest) = grad[slot.weights..].split_at_mut(slot.rows * slot.cols);
            let mut d_w = DMatrixViewMut::from_slice(w_grad, slot.rows, slot.cols);
            d_w.gemm_tr(1.0, &trace.cols[layer], &d_out, 1.0);
            for (b, column) in rest[..slot.cols].iter_mut().zip(d_out.column_iter()) {
                *b += column.sum();
            }
            if layer == 0 {
                break;
            }
            let w_t = self.weights(slot).transpose();
            let mut d_cols = DMatrix::<f32>::zeros(d_out.nrows(), slot.rows);
            d_cols.gemm(1.0, &d_out, &w_t, 0.0);
            let channels = s.conv_inputs()[layer];
            let side = s.side(layer);
            d_out = DMatrix::from_vec(side * side, channels, col2im(&d_cols, channels, side));
        }
        loss
    }
}

/// `W ᵀ x + b` for a `rows × cols` weight matrix (`x` has `rows` values).
fn affine(weights: DMatrixView<'_, f32>, biases: &[f32], x: &[f32]) -> Vec<f32> {
    weights
        .column_iter()
        .zip(biases)
        .map(|(w, b)| w.iter().zip(x).map(|(w, x)| w * x).sum::<f32>() + b)
        .collect()
}

/// Adds the gradient of `y = Wᵀ x + b` to `grad` and returns `∂x`.
fn affine_backward(
    slot: &Slot,
    params: &[f32],
    x: &[f32],
    d_y: &[f32],
    grad: &mut [f32],
) -> Vec<f32> {
    let mut d_x = vec![0.0; slot.rows];
    for (col, &d) in d_y.iter().enumerate() {
        let w = &params[slot.weights + col * slot.rows..][..slot.rows];
        let g = &mut grad[slot.weights + col * slot.rows..][..slot.rows];
        for ((g, dx), (w, x)) in g.iter_mut().zip(&mut d_x).zip(w.iter().zip(x)) {
            *g += d * x;
            *dx += d * w;
        }
        grad[slot.biases + col] += d;
    }
    d_x
}

/// `im2col` of `channels` planes of `side × side` for a 3×3 convolution of stride 2 and zero
/// padding 1: a `(side/2)² × 9·channels` matrix.
fn im2col(x: &[f32], channels: usize, side: usize) -> DMatrix<f32> {
    let out = side / 2;
    let mut cols = DMatrix::<f32>::zeros(out * out, 9 * channels);
    for c in 0..channels {
        let plane = &x[c * side * side..][..side * side];
        for tap in 0..9 {
            let (dy, dx) = (tap / 3, tap % 3);
            let mut column = cols.column_mut(9 * c + tap);
            for oy in 0..out {
                let Some(y) = (2 * oy + dy).checked_sub(1).filter(|&y| y < side) else {
                    continue;
                };
                for ox in 0..out {
                    if let Some(x) = (2 * ox + dx).checked_sub(1).filter(|&x| x < side) {
                        column[oy * out + ox] = plane[y * side + x];
                    }
                }
            }
        }
    }
    cols
}

/// The adjoint of [`im2col`]: sums each column entry back onto the pixel it was read from.
fn col2im(cols: &DMatrix<f32>, channels: usize, side: usize) -> Vec<f32> {
    let out = side / 2;
    let mut x = vec![0.0; channels * side * side];
    for c in 0..channels {
        let plane = &mut x[c * side * side..][..side * side];
        for tap in 0..9 {
            let (dy, dx) = (tap / 3, tap % 3);
            let column = cols.column(9 * c + tap);
            for oy in 0..out {
                let Some(y) = (2 * oy + dy).checked_sub(1).filter(|&y| y < side) else {
                    continue;
                };
                for ox in 0..out {
                    if let Some(x) = (2 * ox + dx).checked_sub(1).filter(|&x| x < side) {
                        plane[y * side + x] += column[oy * out + ox];
                    }
                }
            }
        }
    }
    x
}

/// Never called: `Normal::new` fails only for a negative or non-finite deviation, and He
/// deviations are positive and finite.
fn unreachable_normal() -> Normal<f32> {
    Normal::new(0.0, 1.0).unwrap_or_else(|_| unreachable!("the unit normal is valid"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    const SMALL: NetShape = NetShape {
        input_side: 16,
        input_channels: 2,
        conv_channels: [3, 4, 4, 5],
        descriptor_len: 6,
    };

    fn input(shape: NetShape, rng: &mut ChaCha8Rng) -> Vec<f32> {
        (0..shape.input_len())
            .map(|_| rng.random_range(-1.0..1.0))
            .collect()
    }

    #[test]
    fn descriptors_have_unit_length_and_the_head_is_separable() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let net = DescriptorNet::new(SMALL, 7, &mut rng);
        let x = input(SMALL, &mut rng);
        let d = net.describe(&x);
        assert_eq!(d.len(), 6);
        assert!((d.iter().map(|v| v * v).sum::<f32>() - 1.0).abs() < 1e-5);
        let bare = net.without_head();
        assert_eq!(bare.params.len(), SMALL.backbone_len());
        assert_eq!(bare.describe(&x), d);
        assert!(DescriptorNet::from_params(SMALL, 7, vec![0.0; 3]).is_none());
    }

    #[test]
    fn col2im_is_the_adjoint_of_im2col() {
        // ⟨im2col(x), c⟩ = ⟨x, col2im(c)⟩ for random x, c
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let (channels, side) = (3, 8);
        let x: Vec<f32> = (0..channels * side * side)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let c = DMatrix::<f32>::from_fn(16, 27, |_, _| rng.random_range(-1.0..1.0));
        let left = im2col(&x, channels, side).dot(&c);
        let right: f32 = x
            .iter()
            .zip(col2im(&c, channels, side))
            .map(|(a, b)| a * b)
            .sum();
        assert!(
            (left - right).abs() < 1e-4 * left.abs().max(1.0),
            "{left} vs {right}"
        );
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let net = DescriptorNet::new(SMALL, 5, &mut rng);
        // biases away from 0 so that few ReLUs sit on their kink
        let mut net = net;
        for slot in net.slots() {
            for b in &mut net.params[slot.biases..slot.biases + slot.cols] {
                *b = rng.random_range(-0.2..0.2);
            }
        }
        let x = input(SMALL, &mut rng);
        let keep: Vec<bool> = (0..SMALL.descriptor_len).map(|i| i != 2).collect();
        let mut grad = vec![0.0; net.params.len()];
        net.gradient(&x, 3, Some(&keep), &mut grad);
        let loss = |params: &[f32]| {
            let n = DescriptorNet::from_params(SMALL, 5, params.to_vec()).expect("fits");
            let mut scratch = vec![0.0; params.len()];
            f64::from(n.gradient(&x, 3, Some(&keep), &mut scratch))
        };
        let step = 1e-2f32;
        let mut worst = 0.0f64;
        // every 7th parameter: all layers are covered
        for i in (0..net.params.len()).step_by(7) {
            let mut plus = net.params.clone();
            plus[i] += step;
            let mut minus = net.params.clone();
            minus[i] -= step;
            let numeric = (loss(&plus) - loss(&minus)) / (2.0 * f64::from(step));
            let analytic = f64::from(grad[i]);
            worst =
                worst.max((numeric - analytic).abs() / (numeric.abs() + analytic.abs()).max(1e-2));
        }
        assert!(worst < 0.05, "largest relative gradient error {worst}");
    }
}
