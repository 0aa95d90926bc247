//! The network's input for one segment: its colour crop with context and its mask ([ACC22]
//! §IV feeds the detector's region features; ours is a standalone crop, as [IROS21] §III
//! feeds the segment's image with its surroundings).
//!
//! Two steps, shared by training and inference so that both see the same pixels:
//! 1. [`Patch::of_segment`]: the square around the mask's bounding box, grown by
//!    [`PATCH_MARGIN`] of the box's larger side on every side, averaged down (or sampled up) to
//!    `PATCH_SIDE²` pixels of colour and mask coverage. Parts outside the image are black and
//!    unmasked.
//! 2. [`Patch::input`]: a square [`View`] of the patch resampled bilinearly to the network's
//!    input side: channels `r, g, b` in `[−0.5, 0.5]` and the mask in `{0, 1}` (coverage).
//!    Inference takes [`View::CENTRE`] (margin [`INFERENCE_MARGIN`]); training draws margins
//!    and shifts around it, and jitters colours ([`augment`]).

use rand::Rng;
use rand_distr::{Distribution, Normal};

use crate::frame::RgbImage;
use crate::segment::{PixelMask, PixelRun};

/// Side of a patch in pixels.
pub const PATCH_SIDE: usize = 96;
/// Context around the mask's box kept in a patch, as a share of the box's larger side.
pub const PATCH_MARGIN: f32 = 0.5;
/// Context the network sees at inference, as a share of the box's larger side.
pub const INFERENCE_MARGIN: f32 = 0.3;

/// A square patch of colour and mask coverage around one segment.
#[derive(Debug, Clone, PartialEq)]
pub struct Patch {
    /// `PATCH_SIDE²` pixels, row-major: `r, g, b` and the mask coverage (0–255).
    pub rgba: Vec<[u8; 4]>,
}

/// Which square of a patch becomes the input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Context margin as a share of the box's larger side (at most [`PATCH_MARGIN`]).
    pub margin: f32,
    /// Shift of the square's centre, in shares of the box's larger side.
    pub shift: (f32, f32),
}

impl View {
    /// The inference view: margin [`INFERENCE_MARGIN`], centred.
    pub const CENTRE: View = View {
        margin: INFERENCE_MARGIN,
        shift: (0.0, 0.0),
    };
}

impl Patch {
    /// The patch of the segment with pixels `mask` in `image`; `None` for a mask without a
    /// pixel in the image, a mask of another image size or an image whose pixel count is not
    /// its width × height. Runs that leave the image are ignored.
    pub fn of_segment(image: &RgbImage, mask: &PixelMask) -> Option<Patch> {
        let pixels = image.width as usize * image.height as usize;
        if (mask.width, mask.height) != (image.width, image.height) || image.data.len() != pixels {
            return None;
        }
        let (mut x0, mut x1, mut y0, mut y1) = (u32::MAX, 0, u32::MAX, 0);
        for (run, end) in runs_inside(mask) {
            x0 = x0.min(run.x_start);
            x1 = x1.max(end);
            y0 = y0.min(run.y);
            y1 = y1.max(run.y + 1);
        }
        if x0 >= x1 {
            return None;
        }
        let box_side = (x1 - x0).max(y1 - y0) as f32;
        let side = box_side * (1.0 + 2.0 * PATCH_MARGIN);
        let centre = ((x0 + x1) as f32 / 2.0, (y0 + y1) as f32 / 2.0);
        let origin = (centre.0 - side / 2.0, centre.1 - side / 2.0);
        let step = side / PATCH_SIDE as f32;
        // sub-samples per patch pixel and axis: enough to average a footprint of `step` pixels
        let taps = (step.ceil() as usize).clamp(1, 4);
        // the image column (row) of every sub-sample along x (y), `None` outside the image
        let samples = |start: f32, limit: u32| -> Vec<Option<u32>> {
            (0..PATCH_SIDE * taps)
                .map(|k| {
                    let (p, f) = ((k / taps) as f32, (k % taps) as f32 + 0.5);
                    let v = start + (p + f / taps as f32) * step;
                    (v >= 0.0 && (v as u32) < limit).then_some(v as u32)
                })
                .collect()
        };
        let (xs, ys) = (
            samples(origin.0, image.width),
            samples(origin.1, image.height),
        );
        let covered = MaskBox::new(mask, (x0, x1), (y0, y1));
        let n = (taps * taps) as u32;
        let mut rgba = Vec::with_capacity(PATCH_SIDE * PATCH_SIDE);
        for py in 0..PATCH_SIDE {
            for px in 0..PATCH_SIDE {
                let mut sum = [0u32; 4];
                for &y in ys[py * taps..(py + 1) * taps].iter().flatten() {
                    let row = &image.data[(y * image.width) as usize..][..image.width as usize];
                    for &x in xs[px * taps..(px + 1) * taps].iter().flatten() {
                        let rgb = row[x as usize];
                        sum[0] += u32::from(rgb[0]);
                        sum[1] += u32::from(rgb[1]);
                        sum[2] += u32::from(rgb[2]);
                        sum[3] += u32::from(covered.contains(x, y)) * 255;
                    }
                }
                rgba.push(sum.map(|s| ((s + n / 2) / n) as u8));
            }
        }
        Some(Patch { rgba })
    }

    /// The network input of `view` (4 channel planes of `side × side`).
    pub fn input(&self, view: View, side: usize) -> Vec<f32> {
        let half_box = PATCH_SIDE as f32 / (2.0 * (1.0 + 2.0 * PATCH_MARGIN));
        // in patch pixels: the box's larger side is 2·half_box
        let half = half_box * (1.0 + 2.0 * view.margin.min(PATCH_MARGIN));
        let centre = PATCH_SIDE as f32 / 2.0;
        let (cx, cy) = (
            centre + 2.0 * half_box * view.shift.0,
            centre + 2.0 * half_box * view.shift.1,
        );
        let step = 2.0 * half / side as f32;
        let mut out = vec![0.0; 4 * side * side];
        for oy in 0..side {
            for ox in 0..side {
                let x = cx - half + (ox as f32 + 0.5) * step - 0.5;
                let y = cy - half + (oy as f32 + 0.5) * step - 0.5;
                let value = self.bilinear(x, y);
                for (c, v) in value.iter().enumerate() {
                    let v = v / 255.0;
                    out[c * side * side + oy * side + ox] = if c < 3 { v - 0.5 } else { v };
                }
            }
        }
        out
    }

    /// Bilinear sample at patch coordinates `(x, y)` (pixel centres at integers), clamped at
    /// the border.
    fn bilinear(&self, x: f32, y: f32) -> [f32; 4] {
        let limit = (PATCH_SIDE - 1) as f32;
        let (x, y) = (x.clamp(0.0, limit), y.clamp(0.0, limit));
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(PATCH_SIDE - 1), (y0 + 1).min(PATCH_SIDE - 1));
        let (wx, wy) = (x - x0 as f32, y - y0 as f32);
        let at = |x: usize, y: usize| self.rgba[y * PATCH_SIDE + x].map(f32::from);
        let (a, b, c, d) = (at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1));
        std::array::from_fn(|k| {
            (a[k] * (1.0 - wx) + b[k] * wx) * (1.0 - wy) + (c[k] * (1.0 - wx) + d[k] * wx) * wy
        })
    }
}

/// The non-empty runs of `mask` that lie inside its image, with the column after each.
fn runs_inside(mask: &PixelMask) -> impl Iterator<Item = (&PixelRun, u32)> {
    mask.runs.iter().filter_map(|run| {
        let end = run.x_start.checked_add(run.len)?;
        (run.len > 0 && end <= mask.width && run.y < mask.height).then_some((run, end))
    })
}

/// Membership of a mask's pixels within its bounding box.
struct MaskBox {
    x0: u32,
    y0: u32,
    width: u32,
    height: u32,
    inside: Vec<bool>,
}

impl MaskBox {
    /// The pixels of `mask`, whose bounding box is `[x0, x1) × [y0, y1)`.
    fn new(mask: &PixelMask, (x0, x1): (u32, u32), (y0, y1): (u32, u32)) -> Self {
        let (width, height) = (x1 - x0, y1 - y0);
        let mut inside = vec![false; width as usize * height as usize];
        for (run, end) in runs_inside(mask) {
            let start = ((run.y - y0) * width + run.x_start - x0) as usize;
            inside[start..start + (end - run.x_start) as usize].fill(true);
        }
        Self {
            x0,
            y0,
            width,
            height,
            inside,
        }
    }

    fn contains(&self, x: u32, y: u32) -> bool {
        let (dx, dy) = (x.wrapping_sub(self.x0), y.wrapping_sub(self.y0));
        dx < self.width && dy < self.height && self.inside[(dy * self.width + dx) as usize]
    }
}

/// A random training view: margin in `[0.15, 0.45]`, centre shifted up to 10 % of the box.
pub fn random_view(rng: &mut impl Rng) -> View {
    View {
        margin: rng.random_range(0.15..0.45),
        shift: (rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1)),
    }
}

/// Colour augmentation of an input of `side × side` in place: brightness ×[0.6, 1.4],
/// per-channel gain ×[0.85, 1.15], contrast about the mean ×[0.7, 1.3], a 3×3 box blur with
/// probability ½ and Gaussian noise of σ up to 0.04. The mask channel is left alone.
pub fn augment(input: &mut [f32], side: usize, rng: &mut impl Rng) {
    let plane = side * side;
    let brightness: f32 = rng.random_range(0.6..1.4);
    let contrast: f32 = rng.random_range(0.7..1.3);
    let blur = rng.random_bool(0.5);
    let sigma: f32 = rng.random_range(0.0..0.04);
    let noise = Normal::new(0.0, sigma.max(1e-6)).unwrap_or_else(|_| unreachable!("σ > 0"));
    for c in 0..3 {
        let gain = brightness * rng.random_range(0.85..1.15);
        let channel = &mut input[c * plane..(c + 1) * plane];
        let mean = channel.iter().map(|v| v + 0.5).sum::<f32>() / plane as f32;
        for v in channel.iter_mut() {
            let value = ((*v + 0.5 - mean) * contrast + mean) * gain;
            *v = value.clamp(0.0, 1.0) - 0.5;
        }
        if blur {
            box_blur(channel, side);
        }
        for v in channel.iter_mut() {
            *v = (*v + noise.sample(rng)).clamp(-0.5, 0.5);
        }
    }
}

/// 3×3 box blur of one plane (borders average what lies inside).
fn box_blur(plane: &mut [f32], side: usize) {
    let source = plane.to_vec();
    for y in 0..side {
        for x in 0..side {
            let (mut sum, mut n) = (0.0, 0.0);
            for yy in y.saturating_sub(1)..(y + 2).min(side) {
                for xx in x.saturating_sub(1)..(x + 2).min(side) {
                    sum += source[yy * side + xx];
                    n += 1.0;
                }
            }
            plane[y * side + x] = sum / n;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// A 200 × 100 image, red left of x = 100 and blue right of it, and the mask of the
    /// square x, y ∈ [20, 60).
    fn scene() -> (RgbImage, PixelMask) {
        let mut image = RgbImage::filled(200, 100, [0, 0, 255]);
        for y in 0..100 {
            for x in 0..100 {
                image.data[y * 200 + x] = [255, 0, 0];
            }
        }
        let indices: Vec<u32> = (20..60)
            .flat_map(|y| (20..60).map(move |x| y * 200 + x))
            .collect();
        (image, PixelMask::from_indices(200, 100, &indices))
    }

    #[test]
    fn the_centre_view_shows_the_mask_in_the_middle_with_its_context() {
        let (image, mask) = scene();
        let patch = Patch::of_segment(&image, &mask).expect("patch");
        let side = 48;
        let input = patch.input(View::CENTRE, side);
        let at = |c: usize, x: usize, y: usize| input[c * side * side + y * side + x];
        // box 40 px, margin 0.3 → the input spans 64 px, the mask the middle 40 (30 input px)
        assert_eq!(at(3, 24, 24), 1.0);
        assert_eq!(at(3, 2, 24), 0.0);
        let covered = (0..side).filter(|&x| at(3, x, 24) > 0.5).count();
        assert!((29..=31).contains(&covered), "{covered} mask pixels across");
        // red inside, and red context to the left (x from 8 px): the blue half starts at x=100
        assert_eq!((at(0, 24, 24), at(2, 24, 24)), (0.5, -0.5));
        assert_eq!(at(0, 1, 24), 0.5);
        // a 20 px box on the top edge: its input reaches 16 px above the image, which is black
        let strip: Vec<u32> = (0..10)
            .flat_map(|y| (140..160).map(move |x| y * 200 + x))
            .collect();
        let top =
            Patch::of_segment(&image, &PixelMask::from_indices(200, 100, &strip)).expect("patch");
        let input = top.input(View::CENTRE, side);
        assert_eq!(input[2 * side * side], -0.5, "outside the image is black");
        assert_eq!(
            input[2 * side * side + 24 * side + 24],
            0.5,
            "the blue pixel"
        );
    }

    #[test]
    fn wrong_masks_give_no_patch_and_augmentation_keeps_the_mask() {
        let (image, _) = scene();
        assert!(Patch::of_segment(&image, &PixelMask::from_indices(200, 100, &[])).is_none());
        assert!(Patch::of_segment(&image, &PixelMask::from_indices(10, 10, &[3])).is_none());
        // runs outside the image are ignored, never indexed
        let hostile = PixelMask {
            width: 200,
            height: 100,
            runs: vec![
                PixelRun {
                    y: 500,
                    x_start: 0,
                    len: 5,
                },
                PixelRun {
                    y: 5,
                    x_start: 190,
                    len: 50,
                },
                PixelRun {
                    y: 5,
                    x_start: u32::MAX,
                    len: 2,
                },
                PixelRun {
                    y: 6,
                    x_start: 3,
                    len: 0,
                },
            ],
        };
        assert!(Patch::of_segment(&image, &hostile).is_none());
        let mut short = image.clone();
        short.data.pop();
        assert!(Patch::of_segment(&short, &PixelMask::from_indices(200, 100, &[7])).is_none());
        let (image, mask) = scene();
        let patch = Patch::of_segment(&image, &mask).expect("patch");
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let view = random_view(&mut rng);
        let clean = patch.input(view, 48);
        let mut jittered = clean.clone();
        augment(&mut jittered, 48, &mut rng);
        let plane = 48 * 48;
        assert_eq!(clean[3 * plane..], jittered[3 * plane..]);
        assert_ne!(clean[..3 * plane], jittered[..3 * plane]);
        assert!(jittered.iter().all(|v| (-0.5..=1.0).contains(v)));
    }
}
