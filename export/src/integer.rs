//! Integer execution (format version 5): what a file says about running its dense layers in
//! int8 arithmetic, and the writer's quantization rules. `FORMAT.md` gives every step's
//! rounding; the runtime's `integer` module does the arithmetic.

use serde::{Deserialize, Serialize};

use crate::{Error, F32s, Header, LayerSpec, MAX_LAYERS, Result};

/// How an int8 activation vector maps to real values: `x = scale * (q - zero_point)`,
/// `q` in `-128..=127` (TFLite's asymmetric per-tensor int8).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quantizer {
    /// The real value of one step (finite, positive).
    pub scale: f32,
    /// The integer that stands for the real 0.
    pub zero_point: i8,
}

/// Which layers run in integers and how their inputs are quantized: one entry per layer,
/// `Some` for a dense layer run in int8 (the quantizer of its input), `None` for a layer that
/// keeps f32 activations (every GRU layer in this version).
///
/// A dense integer layer *requantizes* (writes int8 for the next layer, with the next layer's
/// quantizer) when the next layer is an integer layer too; otherwise (the last layer, or one
/// before a GRU) it *dequantizes* its accumulators to f32.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IntegerMode {
    /// Per layer, input to output.
    pub inputs: heapless::Vec<Option<Quantizer>, MAX_LAYERS>,
    /// Bits of the integers that f32 values are quantized to where an integer layer reads
    /// them (the network's input, or a GRU's output): 8 (int8 with the quantizer's zero point),
    /// or 16 (symmetric int16: zero point 0, `q` in `-32767..=32767`), for layers of at most
    /// [`MAX_WIDE_INPUTS`] inputs so that their int32 sums cannot overflow.
    pub input_bits: u8,
}

/// Most inputs a layer may read as 16-bit integers: `512 * 127 * 32767 < 2^31`.
pub const MAX_WIDE_INPUTS: usize = 512;

impl IntegerMode {
    /// The quantizer of layer `layer`'s input, if that layer runs in integers.
    pub fn input(&self, layer: usize) -> Option<Quantizer> {
        self.inputs.get(layer).copied().flatten()
    }

    /// The quantizer of layer `layer`'s output: the next layer's input quantizer, when both
    /// run in integers (the layer then requantizes).
    pub fn output(&self, layer: usize) -> Option<Quantizer> {
        self.input(layer)?;
        self.input(layer + 1)
    }

    /// One entry per layer; integers only in dense layers; every scale finite and positive.
    pub(crate) fn validate(&self, header: &Header<'_>) -> Result<()> {
        if self.inputs.len() != header.layers.len() {
            return Err(Error::Shape("integer mode has not one entry per layer"));
        }
        for (q, layer) in self.inputs.iter().zip(&header.layers) {
            match (q, layer) {
                (Some(_), LayerSpec::Gru(_)) => {
                    return Err(Error::Shape("a GRU layer cannot run in integers"));
                }
                (Some(q), _) if !(q.scale.is_finite() && q.scale > 0.0) => {
                    return Err(Error::Value(
                        "an activation scale must be finite and positive",
                    ));
                }
                _ => {}
            }
        }
        if self.inputs.iter().all(Option::is_none) {
            return Err(Error::Shape("integer mode with no integer layer"));
        }
        match self.input_bits {
            8 => {}
            16 => {
                for (l, layer) in header.layers.iter().enumerate() {
                    let Some(q) = self.input(l) else { continue };
                    let from_f32 = l == 0 || self.input(l - 1).is_none();
                    if from_f32 && q.zero_point != 0 {
                        return Err(Error::Value("a 16-bit input has zero point 0"));
                    }
                    if from_f32 && layer.inputs() > MAX_WIDE_INPUTS {
                        return Err(Error::Shape("a 16-bit input layer has at most 512 inputs"));
                    }
                }
            }
            _ => return Err(Error::Value("input bits must be 8 or 16")),
        }
        Ok(())
    }
}

/// One integer dense layer's arrays as stored, borrowed from the file.
#[derive(Debug, Clone, Copy)]
pub struct IntegerDense<'a> {
    /// `q[set][output][input]`, signed bytes.
    pub weights: &'a [u8],
    /// One scale per output, shared by every set: weight `= q * scales[output]`.
    pub scales: F32s<'a>,
    /// `bias[set][output]`, little-endian i32, in units of `input scale * scales[output]`.
    pub bias: &'a [u8],
    /// Per output, little-endian i32 multipliers (0 or in `2^30..2^31`), when the layer
    /// requantizes; empty otherwise.
    pub multipliers: &'a [u8],
    /// Per output, little-endian i32 shifts in `-31..=0` (a right shift by `-shift`), when the
    /// layer requantizes; empty otherwise.
    pub shifts: &'a [u8],
    /// The quantizer of the layer's input.
    pub input: Quantizer,
    /// Bits an f32 input is quantized to ([`IntegerMode::input_bits`]); an input that is the
    /// previous integer layer's output is always 8-bit.
    pub input_bits: u8,
    /// The quantizer of its output, when it requantizes.
    pub output: Option<Quantizer>,
}

/// The little-endian i32 at index `i` of `bytes` (0 past the end: a checked file never is).
#[inline(always)]
pub fn i32_at(bytes: &[u8], i: usize) -> i32 {
    match bytes.get(4 * i..4 * i + 4) {
        Some(b) => i32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        None => 0,
    }
}

/// Smallest non-zero multiplier: multipliers are normalised into `[2^30, 2^31)`.
pub const MIN_MULTIPLIER: i32 = 1 << 30;

/// A real multiplier `m` in `[0, 1)` as `(multiplier, shift)` with
/// `m ~ multiplier * 2^(shift - 31)`, TFLite's `QuantizeMultiplier`: `m = f * 2^e` with `f` in
/// `[1/2, 1)`, `multiplier = round(f * 2^31)` (halves away from zero; `2^31` becomes `2^30`
/// with `e + 1`), `shift = e`. Multipliers below `2^-32` become `(0, 0)`. `None` for
/// `m >= 1` or not finite, which would need a left shift this format does not have.
pub fn quantize_multiplier(m: f64) -> Option<(i32, i32)> {
    if !(m.is_finite() && (0.0..1.0).contains(&m)) {
        return None;
    }
    if m == 0.0 {
        return Some((0, 0));
    }
    let (mut f, mut e) = frexp(m);
    if e < -31 {
        return Some((0, 0));
    }
    f = round_away(f * 2_147_483_648.0);
    if f == 2_147_483_648.0 {
        f /= 2.0;
        e += 1;
    }
    if e > 0 {
        return None;
    }
    Some((f as i32, e))
}

/// `(f, e)` with `x = f * 2^e` and `f` in `[1/2, 1)`, for finite positive `x` (exact).
fn frexp(x: f64) -> (f64, i32) {
    let bits = x.to_bits();
    let exponent = ((bits >> 52) & 0x7ff) as i32;
    if exponent == 0 {
        // Subnormal: scale into the normal range first (exact).
        let (f, e) = frexp(x * 18_446_744_073_709_551_616.0);
        return (f, e - 64);
    }
    let f = f64::from_bits((bits & !(0x7ff << 52)) | (1022 << 52));
    (f, exponent - 1022)
}

/// Rounds to the nearest integer, halves away from zero (C's `round`).
pub fn round_away(x: f64) -> f64 {
    // Every f64 of magnitude 2^52 or more is a whole number already.
    const WHOLE: f64 = 4_503_599_627_370_496.0;
    if !(-WHOLE < x && x < WHOLE) {
        return x;
    }
    // `as` truncates toward zero, exactly in this range.
    let t = x as i64 as f64;
    let frac = x - t;
    if frac >= 0.5 {
        t + 1.0
    } else if frac <= -0.5 {
        t - 1.0
    } else {
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn multipliers_follow_tflite() {
        assert_eq!(quantize_multiplier(0.5), Some((1 << 30, 0)));
        assert_eq!(quantize_multiplier(0.25), Some((1 << 30, -1)));
        assert_eq!(quantize_multiplier(0.75), Some((3 << 29, 0)));
        // Just below 1 rounds up to 2^31 and renormalises, which would need a left shift.
        assert_eq!(quantize_multiplier(1.0 - 1e-12), None);
        assert_eq!(quantize_multiplier(1.0), None);
        assert_eq!(quantize_multiplier(f64::NAN), None);
        assert_eq!(quantize_multiplier(1e-12), Some((0, 0)));
        for m in [0.0123, 0.3, 1e-5, 0.999] {
            let (q, s) = quantize_multiplier(m).unwrap();
            assert!(q >= MIN_MULTIPLIER && s <= 0);
            let back = f64::from(q) / 2_147_483_648.0 / f64::from(1u32 << -s);
            assert!((back - m).abs() <= m * 1e-9, "{m} {back}");
        }
        assert_eq!(frexp(f64::MIN_POSITIVE / 4.0), (0.5, -1023));
        assert_eq!(round_away(2.5), 3.0);
        assert_eq!(round_away(-2.5), -3.0);
        assert_eq!(round_away(-2.4), -2.0);
    }
}
