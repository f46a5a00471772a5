//! Dense layers in int8 arithmetic (format version 5), after TFLite's int8 specification:
//! symmetric int8 weights with one scale per output, asymmetric int8 activations with a scale
//! and zero point per layer, i32 biases and accumulators, and requantization by a fixed-point
//! multiplier and shift as CMSIS-NN's `arm_nn_requantize` does it. Every step is integer
//! arithmetic except where `FORMAT.md` says otherwise (quantizing an f32 input, the four spline
//! coefficients, and dequantizing a last layer), so the results are the same bits everywhere.
//!
//! An integer layer reads its input *staged*: each value as `q - zero_point`, a 16-bit integer,
//! two to a 32-bit word of the workspace (the word's bits, never read as a float). Inputs come
//! in blocks of four; block `b`'s first word holds inputs `4b` (low half) and `4b + 2` (high
//! half), its second `4b + 1` and `4b + 3`, so that the two halves of the words line up with
//! a weight word's bytes 0, 2 and 1, 3 (the order the M4's `SXTB16` unpacks them in). The
//! inputs past the last whole block follow, one per word (low half).

use phaserl_export::Activation;
use phaserl_export::Quantizer;
use phaserl_export::integer::{IntegerDense, i32_at};

use crate::phase::ControlPoints;

/// Words a staged vector of `n` values takes.
pub(crate) const fn staged_words(n: usize) -> usize {
    n / 4 * 2 + n % 4
}

/// The word and half (`false` low, `true` high) of staged value `j` of `n`.
#[inline(always)]
fn slot(j: usize, n: usize) -> (usize, bool) {
    let whole = n / 4 * 4;
    if j < whole {
        (j / 4 * 2 + (j & 1), j & 2 != 0)
    } else {
        (whole / 2 + (j - whole), false)
    }
}

/// Staged value `j` of `n` (`q - zero_point`).
#[inline]
pub(crate) fn get(words: &[f32], j: usize, n: usize) -> i32 {
    let (w, high) = slot(j, n);
    let bits = words.get(w).map_or(0, |w| w.to_bits());
    i32::from(if high {
        (bits >> 16) as i16
    } else {
        bits as i16
    })
}

/// Writes staged value `j` of `n`.
#[inline(always)]
fn put(words: &mut [f32], j: usize, n: usize, v: i32) {
    let (w, high) = slot(j, n);
    if let Some(word) = words.get_mut(w) {
        let bits = word.to_bits();
        let half = u32::from(v as i16 as u16);
        let bits = if high {
            (bits & 0x0000_ffff) | (half << 16)
        } else {
            (bits & 0xffff_0000) | half
        };
        *word = f32::from_bits(bits);
    }
}

/// Quantizes one f32 to int8: `clamp(zero_point + round(x / scale), -128, 127)`, the division
/// in f32 and the rounding to nearest with halves away from zero (`roundf`).
#[inline]
pub fn quantize(x: f32, scale: f32, zero_point: i8) -> i32 {
    // `as` saturates (and sends NaN, refused before, to 0).
    let q = libm::roundf(x / scale) as i32;
    q.saturating_add(i32::from(zero_point)).clamp(-128, 127)
}

/// `round(x / 2^exponent)`, halves away from zero, for `exponent` in `0..=31`: CMSIS-NN's
/// `arm_nn_divide_by_power_of_two` (gemmlowp's `RoundingDivideByPOT`).
#[inline(always)]
pub fn divide_by_power_of_two(x: i32, exponent: u32) -> i32 {
    let exponent = exponent.min(31);
    let mask = ((1u32 << exponent) - 1) as i32;
    let remainder = x & mask;
    let threshold = (mask >> 1) + i32::from(x < 0);
    (x >> exponent) + i32::from(remainder > threshold)
}

/// `acc * multiplier * 2^(shift - 31)`, rounded as CMSIS-NN's `arm_nn_requantize` rounds it by
/// default: `(acc * multiplier + 2^30) >> 31` (64-bit product, a floor shift), then
/// [`divide_by_power_of_two`] by `-shift`. `shift` is in `-31..=0`.
#[inline(always)]
pub fn requantize(acc: i32, multiplier: i32, shift: i32) -> i32 {
    let high = ((i64::from(acc) * i64::from(multiplier) + (1 << 30)) >> 31) as i32;
    divide_by_power_of_two(high, shift.unsigned_abs())
}

/// A spline or table coefficient in Q15: `round(c * 32768)`, halves away from zero.
#[inline]
pub fn coefficient(c: f32) -> i32 {
    libm::roundf(c * 32768.0) as i32
}

/// `sum_n c_n acc_n` with Q15 coefficients, back to accumulator units:
/// `(sum c_n * acc_n + 2^14) >> 15` (64-bit sum, a floor shift).
#[inline(always)]
pub fn blend<const R: usize>(c: [i32; R], acc: [i32; R]) -> i32 {
    let sum = c
        .iter()
        .zip(&acc)
        .fold(0i64, |s, (&c, &a)| s + i64::from(c) * i64::from(a));
    ((sum + (1 << 14)) >> 15) as i32
}

/// `acc + w0 x0 + w1 x1 + w2 x2 + w3 x3` for the four signed bytes of `w` (byte 0 lowest) and
/// the staged words `xa = (x0, x2)` and `xb = (x1, x3)`, wrapping as `SMLAD` does.
#[inline(always)]
fn mac4(acc: i32, w: u32, xa: u32, xb: u32) -> i32 {
    let w = w as i32;
    let (x0, x2) = (i32::from(xa as i16), (xa as i32) >> 16);
    let (x1, x3) = (i32::from(xb as i16), (xb as i32) >> 16);
    let (w0, w1, w2, w3) = ((w << 24) >> 24, (w << 16) >> 24, (w << 8) >> 24, w >> 24);
    acc.wrapping_add(w0 * x0 + w1 * x1 + w2 * x2 + w3 * x3)
}

/// `sum_i w[i] x[i]` for two rows `r0` and `r1` of `n` signed bytes over the staged vector
/// `xs` of `n` values, in one pass over `xs`; wrapping i32 (the order of the adds does not
/// matter). Two rows, not four: the loop then fits the Cortex-M's registers (two staged words,
/// two accumulators, three pointers, a counter, the unpacked weights) without spilling. On a
/// core with the DSP extension and the `dsp` feature, [`dsp::dot2`](crate::dsp) computes the
/// same sums.
#[cfg(not(all(feature = "dsp", target_arch = "arm", target_feature = "dsp")))]
#[inline(always)]
pub(crate) fn dot2(r0: &[u8], r1: &[u8], xs: &[f32], n: usize) -> [i32; 2] {
    portable_dot2(r0, r1, xs, n)
}

/// [`dot2`] in portable code: what every target without the `dsp` path runs, and what
/// [`check_dsp`] compares that path with.
#[inline(always)]
fn portable_dot2(r0: &[u8], r1: &[u8], xs: &[f32], n: usize) -> [i32; 2] {
    let blocks = n / 4;
    let (xw, xt) = xs.split_at((2 * blocks).min(xs.len()));
    let (w0, w1) = (
        r0.get(..4 * blocks).unwrap_or(&[]).as_chunks::<4>().0,
        r1.get(..4 * blocks).unwrap_or(&[]).as_chunks::<4>().0,
    );
    let (mut a0, mut a1) = (0i32, 0i32);
    for ((x, w0), w1) in xw.as_chunks::<2>().0.iter().zip(w0).zip(w1) {
        let (xa, xb) = (x[0].to_bits(), x[1].to_bits());
        a0 = mac4(a0, u32::from_le_bytes(*w0), xa, xb);
        a1 = mac4(a1, u32::from_le_bytes(*w1), xa, xb);
    }
    for (t, x) in xt.iter().take(n % 4).enumerate() {
        let x = i32::from(x.to_bits() as i16);
        let w = |r: &[u8]| r.get(4 * blocks + t).map_or(0, |&w| i32::from(w as i8));
        a0 = a0.wrapping_add(w(r0) * x);
        a1 = a1.wrapping_add(w(r1) * x);
    }
    [a0, a1]
}

/// [`dot2`] for rows `r[0], r[1]` and then `r[2], r[3]`.
#[cfg(not(all(feature = "dsp", target_arch = "arm", target_feature = "dsp")))]
#[inline(always)]
fn dot4(r: [&[u8]; 4], xs: &[f32], n: usize) -> [i32; 4] {
    let [a0, a1] = dot2(r[0], r[1], xs, n);
    let [a2, a3] = dot2(r[2], r[3], xs, n);
    [a0, a1, a2, a3]
}

/// [`dot4`] with the M4's `SXTB16` and `SMLAD` ([`crate::dsp`]).
#[cfg(all(feature = "dsp", target_arch = "arm", target_feature = "dsp"))]
#[inline(always)]
fn dot4(r: [&[u8]; 4], xs: &[f32], n: usize) -> [i32; 4] {
    crate::dsp::dot4(r, xs, n).unwrap_or([0; 4])
}

/// [`dot2`] with the M4's `SXTB16` and `SMLAD` ([`crate::dsp`]).
#[cfg(all(feature = "dsp", target_arch = "arm", target_feature = "dsp"))]
#[inline(always)]
pub(crate) fn dot2(r0: &[u8], r1: &[u8], xs: &[f32], n: usize) -> [i32; 2] {
    crate::dsp::dot2(r0, r1, xs, n).unwrap_or([0, 0])
}

/// Whether this build's integer kernel gives the portable code's sums on `rounds` rounds of
/// pseudo-random rows (extreme bytes included) and staged inputs (8- and 16-bit) of every length
/// from 1 to 64
/// (every tail, odd and even block counts), through the two- and four-row kernels. Always true without
/// the `dsp` path, which it exists to check on the core itself (the firmware runs it).
pub fn check_dsp(rounds: u32) -> bool {
    let mut seed = 0x9e37_79b9u32;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 17;
        seed ^= seed << 5;
        seed
    };
    let mut ok = true;
    for round in 0..rounds {
        for n in 1..=64usize {
            let mut rows = [[0u8; 64]; 4];
            for (k, row) in rows.iter_mut().enumerate() {
                for b in row.iter_mut() {
                    *b = match (round + k as u32) % 3 {
                        0 => next() as u8,
                        1 => [0x80, 0x7f, 0x81][next() as usize % 3],
                        _ => (next() % 5) as u8,
                    };
                }
            }
            let mut xs = [0.0f32; 64];
            for j in 0..n {
                // int8 inputs less their zero point, their extremes, and 16-bit inputs.
                let v = match round % 3 {
                    0 => (next() % 511) as i32 - 255,
                    1 => [-255, 255][next() as usize % 2],
                    _ => (next() % 65535) as i32 - 32767,
                };
                put(&mut xs, j, n, v);
            }
            let xs = &xs[..staged_words(n)];
            let [r0, r1, r2, r3] = rows.each_ref().map(|r| &r[..n]);
            let want = [portable_dot2(r0, r1, xs, n), portable_dot2(r2, r3, xs, n)];
            ok &= dot2(r0, r1, xs, n) == want[0];
            ok &= dot4([r0, r1, r2, r3], xs, n) == [want[0][0], want[0][1], want[1][0], want[1][1]];
        }
    }
    ok
}

/// Stages an f32 vector for an integer layer, into `staged` (at least [`staged_words`] of
/// `x.len()` words): with 8 bits, each value quantized ([`quantize`]) and offset by the zero
/// point; with 16, as [`quantize_wide`].
pub(crate) fn stage(x: &[f32], q: Quantizer, bits: u8, staged: &mut [f32]) {
    let n = x.len();
    for (j, &v) in x.iter().enumerate() {
        let value = if bits == 16 {
            quantize_wide(v, q.scale)
        } else {
            quantize(v, q.scale, q.zero_point) - i32::from(q.zero_point)
        };
        put(staged, j, n, value);
    }
}

/// Quantizes one f32 to a symmetric 16-bit integer: `clamp(round(x / scale), -32767, 32767)`,
/// the division in f32 and the rounding to nearest with halves away from zero.
#[inline]
pub fn quantize_wide(x: f32, scale: f32) -> i32 {
    (libm::roundf(x / scale) as i32).clamp(-32767, 32767)
}

/// One integer dense layer over the file's arrays.
#[derive(Debug, Clone, Copy)]
pub(crate) struct IntegerLayer<'a> {
    pub(crate) arrays: IntegerDense<'a>,
    pub(crate) inputs: usize,
    pub(crate) outputs: usize,
    pub(crate) activation: Activation,
}

/// Where a layer's outputs go: staged int8 for the next integer layer, or f32.
pub(crate) enum Output<'y> {
    /// Requantized and staged (`outputs` values, [`staged_words`] words).
    Staged(&'y mut [f32]),
    /// Dequantized and activated.
    Values(&'y mut [f32]),
}

/// One weight set's rows and biases, cut once per layer.
#[derive(Clone, Copy)]
struct Set<'a> {
    rows: &'a [u8],
    bias: &'a [u8],
}

impl<'a> Set<'a> {
    /// Row `o` (`n` bytes) and its bias; an empty row and 0 past the end (a checked file never
    /// gets there). One bounds check each, where the four sets of a phase layer are read at
    /// the same row.
    #[inline(always)]
    fn row(self, o: usize, n: usize) -> (&'a [u8], i32) {
        let row = self.rows.get(o * n..o * n + n).unwrap_or(&[]);
        (row, i32_at(self.bias, o))
    }
}

impl<'a> IntegerLayer<'a> {
    /// Weight set `s` (empty past the end: a checked file has every set).
    fn set(&self, s: usize) -> Set<'a> {
        let (n, m) = (self.inputs, self.outputs);
        let rows = s * m * n..(s + 1) * m * n;
        let bias = 4 * s * m..4 * (s + 1) * m;
        Set {
            rows: self.arrays.weights.get(rows).unwrap_or(&[]),
            bias: self.arrays.bias.get(bias).unwrap_or(&[]),
        }
    }

    /// Output `o`'s value from its blended accumulator `t`: requantized and staged, or
    /// dequantized (`t * (input scale * weight scale)` in f32) and activated. Returns whether
    /// the f32 value was finite (always, for a staged one).
    #[inline(always)]
    fn emit(&self, o: usize, t: i32, out: &mut Output<'_>) -> bool {
        match out {
            Output::Staged(words) => {
                let zero = self.arrays.output.map_or(0, |q| q.zero_point);
                let z = i32::from(zero);
                let q = match self.activation {
                    Activation::Linear | Activation::Relu => {
                        let m = i32_at(self.arrays.multipliers, o);
                        let s = i32_at(self.arrays.shifts, o);
                        let lowest = if self.activation == Activation::Relu {
                            z
                        } else {
                            -128
                        };
                        requantize(t, m, s).saturating_add(z).clamp(lowest, 127)
                    }
                    // A smooth activation is taken in f32 and quantized again.
                    Activation::Tanh | Activation::Sigmoid => {
                        let y = crate::layers::activate(self.activation, self.dequantize(o, t));
                        let scale = self.arrays.output.map_or(1.0, |q| q.scale);
                        quantize(y, scale, zero)
                    }
                };
                put(words, o, self.outputs, q - z);
                true
            }
            Output::Values(y) => {
                let v = self.dequantize(o, t);
                if let Some(y) = y.get_mut(o) {
                    *y = crate::layers::activate(self.activation, v);
                }
                v.is_finite()
            }
        }
    }

    /// `t * (input scale * weight scale of o)`, in f32.
    #[inline(always)]
    fn dequantize(&self, o: usize, t: i32) -> f32 {
        let unit = self.arrays.input.scale * self.arrays.scales.get(o).unwrap_or(0.0);
        t as f32 * unit
    }

    /// The layer with the single weight set `s` (plain layers, or a nearest table's sample):
    /// two outputs a pass.
    fn forward_set(&self, s: usize, xs: &[f32], out: &mut Output<'_>) -> bool {
        let (n, mut finite) = (self.inputs, true);
        let set = self.set(s);
        let whole = self.outputs / 2 * 2;
        for o in (0..whole).step_by(2) {
            let ((r0, b0), (r1, b1)) = (set.row(o, n), set.row(o + 1, n));
            let [a0, a1] = dot2(r0, r1, xs, n);
            finite &= self.emit(o, a0.wrapping_add(b0), out);
            finite &= self.emit(o + 1, a1.wrapping_add(b1), out);
        }
        if whole < self.outputs {
            let (r0, b0) = set.row(whole, n);
            let [a0, _] = dot2(r0, r0, xs, n);
            finite &= self.emit(whole, a0.wrapping_add(b0), out);
        }
        finite
    }

    /// The layer at the phase `cps` describes (one, two or four weight sets, blended with Q15
    /// coefficients), or with its single set when `cps` is `None`. Not inlined: the per-output
    /// loop then has the registers to itself, not the caller's live values too.
    #[inline(never)]
    pub(crate) fn forward(
        &self,
        cps: Option<&ControlPoints>,
        xs: &[f32],
        mut out: Output<'_>,
    ) -> bool {
        let Some(cps) = cps else {
            return self.forward_set(0, xs, &mut out);
        };
        let [i0, i1, i2, i3] = cps.indices.map(usize::from);
        let [c0, c1, c2, c3] = cps.weights.map(coefficient);
        let (n, mut finite) = (self.inputs, true);
        match cps.used {
            1 => self.forward_set(i0, xs, &mut out),
            2 => {
                let (s0, s1) = (self.set(i0), self.set(i1));
                for o in 0..self.outputs {
                    let ((r0, b0), (r1, b1)) = (s0.row(o, n), s1.row(o, n));
                    let [a0, a1] = dot2(r0, r1, xs, n);
                    let t = blend([c0, c1], [a0.wrapping_add(b0), a1.wrapping_add(b1)]);
                    finite &= self.emit(o, t, &mut out);
                }
                finite
            }
            _ => {
                let sets = [i0, i1, i2, i3].map(|s| self.set(s));
                for o in 0..self.outputs {
                    let [(r0, b0), (r1, b1), (r2, b2), (r3, b3)] = sets.map(|s| s.row(o, n));
                    let [a0, a1, a2, a3] = dot4([r0, r1, r2, r3], xs, n);
                    let acc = [
                        a0.wrapping_add(b0),
                        a1.wrapping_add(b1),
                        a2.wrapping_add(b2),
                        a3.wrapping_add(b3),
                    ];
                    finite &= self.emit(o, blend([c0, c1, c2, c3], acc), &mut out);
                }
                finite
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounding_follows_cmsis_nn() {
        // Halves away from zero.
        assert_eq!(divide_by_power_of_two(5, 1), 3);
        assert_eq!(divide_by_power_of_two(-5, 1), -3);
        assert_eq!(divide_by_power_of_two(-4, 1), -2);
        assert_eq!(divide_by_power_of_two(7, 0), 7);
        assert_eq!(divide_by_power_of_two(i32::MIN, 31), -1);
        // 0.5 * 100 = 50. 0.25 * 101 = 25.25, but the two roundings give 26: 50.5 rounds up
        // to 51 in the high multiply, and 51 / 2 = 25.5 away from zero. For -101 the floor
        // shift gives -50, and -25. This is CMSIS-NN's default (and TFLite's reference) rule.
        assert_eq!(requantize(100, 1 << 30, 0), 50);
        assert_eq!(requantize(101, 1 << 30, -1), 26);
        assert_eq!(requantize(-101, 1 << 30, -1), -25);
        assert_eq!(requantize(i32::MAX, i32::MAX, 0), i32::MAX - 1);
        assert_eq!(quantize(0.26, 0.1, -3), 0);
        assert_eq!(quantize(0.25, 0.1, 0), 3);
        assert_eq!(quantize(-1e9, 0.1, 5), -128);
        assert_eq!(coefficient(1.0), 32768);
        assert_eq!(blend([16384, 16384], [3, 4]), 4);
    }

    #[test]
    fn portable_kernel_checks_itself() {
        assert!(check_dsp(3));
    }

    #[test]
    fn staged_layout_pairs_with_weight_bytes() {
        let x: [i32; 7] = [1, -2, 3, -4, 5, 6, -7];
        let mut words = [0.0f32; staged_words(7)];
        for (j, &v) in x.iter().enumerate() {
            put(&mut words, j, 7, v);
        }
        let w: [u8; 7] = [1, 2, 3, 4, 0xff, 0x80, 7];
        let expected: i32 = x.iter().zip(w).map(|(&x, w)| x * i32::from(w as i8)).sum();
        assert_eq!(dot2(&w, &w, &words, 7), [expected; 2]);
        // Three whole blocks (an odd one after the pair) and a tail of one.
        let x: [i32; 13] = core::array::from_fn(|j| j as i32 * 37 - 200);
        let w: [u8; 13] = core::array::from_fn(|j| (j as u8).wrapping_mul(59));
        let mut words = [0.0f32; staged_words(13)];
        for (j, &v) in x.iter().enumerate() {
            put(&mut words, j, 13, v);
        }
        let expected: i32 = x.iter().zip(w).map(|(&x, w)| x * i32::from(w as i8)).sum();
        assert_eq!(dot2(&w, &[0; 13], &words, 13), [expected, 0]);
    }
}
