//! Borrowed little-endian arrays: the weights stay where the bytes are (flash, a mapped file)
//! and are decoded one value at a time, whatever the alignment.

use crate::WeightEncoding;

/// A borrowed array of little-endian f32s.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct F32s<'a> {
    bytes: &'a [u8],
}

impl<'a> F32s<'a> {
    /// Views `bytes` as f32s; a trailing partial value is ignored.
    pub fn new(bytes: &'a [u8]) -> Self {
        let whole = bytes.len() / 4 * 4;
        F32s {
            bytes: &bytes[..whole],
        }
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        self.bytes.len() / 4
    }

    /// Whether there are no values.
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    /// The value at `i`, or `None` past the end.
    pub fn get(&self, i: usize) -> Option<f32> {
        let start = i.checked_mul(4)?;
        let b = self.bytes.get(start..start.checked_add(4)?)?;
        Some(f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    /// The values `range` (in f32 units), or `None` if it reaches past the end.
    pub fn slice(&self, range: core::ops::Range<usize>) -> Option<F32s<'a>> {
        let bytes = self
            .bytes
            .get(range.start.checked_mul(4)?..range.end.checked_mul(4)?)?;
        Some(F32s { bytes })
    }

    /// The raw little-endian bytes.
    pub fn as_bytes(&self) -> &'a [u8] {
        self.bytes
    }

    /// The values in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = f32> + use<'a> {
        self.bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
}

/// A borrowed weight array in its stored encoding, decoded one value at a time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Weights<'a> {
    encoding: WeightEncoding,
    bytes: &'a [u8],
    scales: F32s<'a>,
    row_len: usize,
}

/// The f32 an IEEE binary16 widens to (exactly: every binary16 is a binary32). Integer code
/// and one exact conversion, no branch, so that eight of them vectorise: the exponent is
/// rebiased for a normal number; a subnormal's mantissa `m` is `m * 2^-24`, exact in f32.
/// Infinities and NaNs (refused in policy files) come out as large finite values.
#[inline(always)]
pub fn f16_to_f32(bits: u16) -> f32 {
    let magnitude = u32::from(bits & 0x7fff);
    let normal = f32::from_bits((magnitude << 13) + (112 << 23));
    let subnormal = magnitude as f32 * (1.0 / 16_777_216.0);
    let value = if magnitude < 0x400 { subnormal } else { normal };
    f32::from_bits(value.to_bits() | (u32::from(bits & 0x8000) << 16))
}

impl<'a> Weights<'a> {
    /// Rows of `row_len` weights in `encoding`; `scales` holds one f32 per row for `i8`. A
    /// trailing partial weight is ignored.
    pub fn new(
        encoding: WeightEncoding,
        bytes: &'a [u8],
        scales: F32s<'a>,
        row_len: usize,
    ) -> Self {
        let whole = bytes.len() / encoding.bytes() * encoding.bytes();
        Weights {
            encoding,
            bytes: &bytes[..whole],
            scales,
            row_len,
        }
    }

    /// f32 weights, as every file before version 4 stores them.
    pub fn f32(values: F32s<'a>, row_len: usize) -> Self {
        Weights::new(
            WeightEncoding::F32,
            values.as_bytes(),
            F32s::new(&[]),
            row_len,
        )
    }

    /// How the weights are stored.
    pub fn encoding(&self) -> WeightEncoding {
        self.encoding
    }

    /// Number of weights.
    pub fn len(&self) -> usize {
        self.bytes.len() / self.encoding.bytes()
    }

    /// Whether there are no weights.
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    /// Weights per row (a layer's input width).
    pub fn row_len(&self) -> usize {
        self.row_len
    }

    /// The stored bytes of the weights.
    pub fn as_bytes(&self) -> &'a [u8] {
        self.bytes
    }

    /// The per-row scales of `i8` weights (empty otherwise).
    pub fn scales(&self) -> F32s<'a> {
        self.scales
    }

    /// Weight `i` as f32 (`q * scale` for `i8`), or `None` past the end.
    pub fn get(&self, i: usize) -> Option<f32> {
        let n = self.encoding.bytes();
        let b = self
            .bytes
            .get(i.checked_mul(n)?..i.checked_mul(n)?.checked_add(n)?)?;
        Some(match self.encoding {
            WeightEncoding::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
            WeightEncoding::F16 => f16_to_f32(u16::from_le_bytes([b[0], b[1]])),
            WeightEncoding::I8 => {
                let scale = self.scales.get(i.checked_div(self.row_len)?)?;
                f32::from(b[0] as i8) * scale
            }
        })
    }

    /// The weights in order, as f32.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = f32> + '_ {
        (0..self.len()).map(|i| self.get(i).unwrap_or(f32::NAN))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Out-of-range indices, however large, are `None`, never an overflow.
    #[test]
    fn get_never_overflows() {
        let bytes = 1.5f32.to_le_bytes();
        let v = F32s::new(&bytes);
        assert_eq!(v.get(0), Some(1.5));
        for i in [
            1,
            usize::MAX / 4,
            usize::MAX / 4 + 1,
            usize::MAX - 3,
            usize::MAX,
        ] {
            assert_eq!(v.get(i), None, "{i}");
        }
    }
}

#[cfg(test)]
mod weight_tests {
    extern crate std;
    use super::*;
    use std::vec::Vec;

    /// Every finite binary16 widens to the f32 with the same value (signed zeros included);
    /// `i8` is `q * scale` per row.
    #[test]
    fn decodes_each_encoding() {
        for bits in 0..=u16::MAX {
            let h = half::f16::from_bits(bits);
            if h.is_finite() {
                assert_eq!(
                    f16_to_f32(bits).to_bits(),
                    h.to_f32().to_bits(),
                    "{bits:#06x}"
                );
                assert_eq!(f64::from(f16_to_f32(bits)), h.to_f64(), "{bits:#06x}");
            }
        }
        let q = [1u8, 255, 127, 0x81];
        let scales = [0.5f32.to_le_bytes(), 2.0f32.to_le_bytes()].concat();
        let w = Weights::new(WeightEncoding::I8, &q, F32s::new(&scales), 2);
        assert_eq!(w.iter().collect::<Vec<_>>(), [0.5, -0.5, 254.0, -254.0]);
        assert_eq!(w.get(4), None);
        assert_eq!(
            Weights::new(WeightEncoding::I8, &q, F32s::new(&[]), 0).get(0),
            None
        );
    }
}
