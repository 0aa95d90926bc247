//! The descriptor model file (`.pldesc`): the trained network without its head, and a card
//! saying how it was made.
//!
//! Layout, little-endian: the magic `PLDESC` and a format version (`u16`, now 1); seven
//! `u32` of the [`NetShape`] (input side, input channels, four convolution widths, descriptor
//! length); the card's length (`u32`) and UTF-8 text; the parameter count (`u32`) and the
//! `f32` parameters. Reading checks each part and says which one is wrong.

use super::crop::{Patch, View};
use super::net::{DescriptorNet, NetShape};
use crate::frame::RgbImage;
use crate::segment::Segment;

/// The file's magic.
const MAGIC: &[u8; 6] = b"PLDESC";
/// The format version written.
pub const FORMAT_VERSION: u16 = 1;

/// Why a model file could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ModelError {
    /// Not a descriptor model at all.
    #[error("not a planeloc descriptor model (expected the magic `PLDESC`)")]
    Magic,
    /// A version this build cannot read.
    #[error("descriptor model format version {0}; this build reads version {FORMAT_VERSION}")]
    Version(u16),
    /// The file ends inside `part`.
    #[error("the file ends inside the {0}")]
    Truncated(&'static str),
    /// A shape that no network has.
    #[error("invalid network shape {0}")]
    Shape(String),
    /// The card is not UTF-8.
    #[error("the model card is not UTF-8")]
    Card,
    /// The parameters do not fit the shape.
    #[error("{found} parameters for a network of {expected}")]
    Parameters {
        /// Parameters in the file.
        found: usize,
        /// Parameters of the shape.
        expected: usize,
    },
    /// Bytes after the parameters.
    #[error("{0} unexpected bytes after the parameters")]
    Trailing(usize),
}

/// A trained descriptor network, ready for inference.
#[derive(Debug, Clone, PartialEq)]
pub struct DescriptorModel {
    /// The network (no classification head).
    pub net: DescriptorNet,
    /// How it was made (data, seed, training time, figures), free text.
    pub card: String,
}

impl DescriptorModel {
    /// The model of `net`'s backbone with `card`.
    pub fn new(net: &DescriptorNet, card: String) -> Self {
        Self {
            net: net.without_head(),
            card,
        }
    }

    /// The descriptor of `segment`, extracted from `image` (the image its mask refers to);
    /// `None` for an empty mask or one of another size.
    pub fn describe_segment(&self, image: &RgbImage, segment: &Segment) -> Option<Vec<f32>> {
        let patch = Patch::of_segment(image, &segment.mask)?;
        Some(self.describe_patch(&patch))
    }

    /// The descriptor of a patch, seen through [`View::CENTRE`].
    pub fn describe_patch(&self, patch: &Patch) -> Vec<f32> {
        self.net
            .describe(&patch.input(View::CENTRE, self.net.shape.input_side))
    }

    /// The file's bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let s = self.net.shape;
        let mut out = MAGIC.to_vec();
        out.extend(FORMAT_VERSION.to_le_bytes());
        let dims = [
            s.input_side,
            s.input_channels,
            s.conv_channels[0],
            s.conv_channels[1],
            s.conv_channels[2],
            s.conv_channels[3],
            s.descriptor_len,
        ];
        dims.iter()
            .for_each(|&d| out.extend((d as u32).to_le_bytes()));
        out.extend((self.card.len() as u32).to_le_bytes());
        out.extend(self.card.as_bytes());
        out.extend((self.net.params.len() as u32).to_le_bytes());
        self.net
            .params
            .iter()
            .for_each(|p| out.extend(p.to_le_bytes()));
        out
    }

    /// The model in `bytes` (see the module doc for the checks).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ModelError> {
        let mut reader = Reader { bytes, at: 0 };
        if reader.take(MAGIC.len(), "magic").ok() != Some(MAGIC.as_slice()) {
            return Err(ModelError::Magic);
        }
        let version = u16::from_le_bytes([reader.byte("version")?, reader.byte("version")?]);
        if version != FORMAT_VERSION {
            return Err(ModelError::Version(version));
        }
        let mut dims = [0usize; 7];
        for d in &mut dims {
            *d = reader.u32("network shape")? as usize;
        }
        let shape = NetShape {
            input_side: dims[0],
            input_channels: dims[1],
            conv_channels: [dims[2], dims[3], dims[4], dims[5]],
            descriptor_len: dims[6],
        };
        let plausible = |d: usize| (1..=4096).contains(&d);
        if !(dims.iter().all(|&d| plausible(d))
            && shape.input_side.is_multiple_of(16)
            && shape.input_channels == 4)
        {
            return Err(ModelError::Shape(format!("{shape:?}")));
        }
        let card_len = reader.u32("card length")? as usize;
        let card = std::str::from_utf8(reader.take(card_len, "card")?)
            .map_err(|_| ModelError::Card)?
            .to_owned();
        let count = reader.u32("parameter count")? as usize;
        let expected = shape.backbone_len();
        if count != expected {
            return Err(ModelError::Parameters {
                found: count,
                expected,
            });
        }
        let raw = reader.take(4 * count, "parameters")?;
        let params: Vec<f32> = raw
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        let trailing = bytes.len() - reader.at;
        if trailing > 0 {
            return Err(ModelError::Trailing(trailing));
        }
        let net = DescriptorNet::from_params(shape, 0, params).ok_or(ModelError::Parameters {
            found: count,
            expected,
        })?;
        Ok(Self { net, card })
    }
}

/// A cursor over the file's bytes.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, part: &'static str) -> Result<&'a [u8], ModelError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let end = end.ok_or(ModelError::Truncated(part))?;
        let slice = &self.bytes[self.at..end];
        self.at = end;
        Ok(slice)
    }

    fn byte(&mut self, part: &'static str) -> Result<u8, ModelError> {
        Ok(self.take(1, part)?[0])
    }

    fn u32(&mut self, part: &'static str) -> Result<u32, ModelError> {
        let b = self.take(4, part)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn model_files_round_trip_and_bad_ones_say_what_is_wrong() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let net = DescriptorNet::new(NetShape::DEFAULT, 5, &mut rng);
        let model = DescriptorModel::new(&net, "seed 9, test".into());
        let bytes = model.to_bytes();
        assert_eq!(DescriptorModel::from_bytes(&bytes), Ok(model.clone()));
        assert_eq!(model.net.params.len(), NetShape::DEFAULT.backbone_len());
        assert_eq!(
            DescriptorModel::from_bytes(b"PNG..."),
            Err(ModelError::Magic)
        );
        let mut newer = bytes.clone();
        newer[6] = 2;
        assert_eq!(
            DescriptorModel::from_bytes(&newer),
            Err(ModelError::Version(2))
        );
        assert_eq!(
            DescriptorModel::from_bytes(&bytes[..bytes.len() - 3]),
            Err(ModelError::Truncated("parameters"))
        );
        let mut longer = bytes.clone();
        longer.push(0);
        assert_eq!(
            DescriptorModel::from_bytes(&longer),
            Err(ModelError::Trailing(1))
        );
        let mut odd = bytes.clone();
        odd[8] = 17; // input side 17
        assert!(matches!(
            DescriptorModel::from_bytes(&odd),
            Err(ModelError::Shape(_))
        ));
        // every prefix is an error, never a panic
        for n in 0..80 {
            assert!(DescriptorModel::from_bytes(&bytes[..n]).is_err());
        }
    }
}
