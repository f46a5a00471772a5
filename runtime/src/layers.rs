//! Dense layers read straight from little-endian weight bytes.
//!
//! Every sum has one fixed order: eight independent accumulators over the input, each taking
//! every eighth term, combined as `((a0 + a1) + (a2 + a3)) + ((a4 + a5) + (a6 + a7))`, then the
//! remaining terms one by one. Rust neither reorders float additions nor fuses multiply-adds,
//! so this order, and with it every output bit, is the same at every optimisation level and on
//! every target; eight lanes still let the compiler use SIMD registers.
//!
//! The kernels take several rows in one pass over the input ([`dot_rows`]): four outputs of a
//! plain layer, or the four control points of one output of a phase layer. Each input block is
//! loaded once for all of them and their accumulators are independent, so the adds no longer
//! wait on one another and the pass runs at the speed the weights stream in; every row's sum is
//! still taken in the order above, so the bits are those of one row at a time.

use phaserl_export::{Activation, F32s, WeightEncoding, Weights};
use wide::f32x8;

use crate::phase::ControlPoints;

#[inline(always)]
pub(crate) fn le(b: &[u8]) -> f32 {
    f32::from_le_bytes([b[0], b[1], b[2], b[3]])
}

/// How the kernels read one stored weight encoding: eight weights at a time, or one. Every
/// weight widens to f32 exactly, so the sums below are the same f32 arithmetic whatever the
/// encoding; `i8` rows are scaled once, after their sum.
pub(crate) trait Stored {
    /// Eight weights' bytes.
    type Block: 'static + AsRef<[u8]>;
    /// Bytes one weight takes.
    const BYTES: usize;
    /// Whether a row's sum is multiplied by the row's scale.
    const SCALED: bool;
    /// A row's whole blocks.
    fn blocks(row: &[u8]) -> &[Self::Block];
    /// Eight weights as f32.
    fn load8(b: &Self::Block) -> f32x8;
    /// One weight from its `BYTES` bytes.
    fn one(b: &[u8]) -> f32;
    /// Weight `l` (below 8) of a block.
    #[inline(always)]
    fn at(b: &Self::Block, l: usize) -> f32 {
        Self::one(&b.as_ref()[Self::BYTES * l..])
    }
}

/// Whether this build's kernels serve `encoding` (each has a cargo feature, all on by default,
/// so that firmware short of flash can leave out the kernels it does not need).
pub(crate) fn serves(encoding: WeightEncoding) -> bool {
    match encoding {
        WeightEncoding::F32 => cfg!(feature = "f32"),
        WeightEncoding::F16 => cfg!(feature = "f16"),
        WeightEncoding::I8 => cfg!(feature = "i8"),
    }
}

/// IEEE binary32 weights.
#[cfg(feature = "f32")]
pub(crate) struct F32;
/// IEEE binary16 weights.
#[cfg(feature = "f16")]
pub(crate) struct F16;
/// Signed bytes with a scale per row.
#[cfg(feature = "i8")]
pub(crate) struct I8;

#[cfg(feature = "f32")]
impl Stored for F32 {
    type Block = [u8; 32];
    const BYTES: usize = 4;
    const SCALED: bool = false;
    #[inline(always)]
    fn blocks(row: &[u8]) -> &[[u8; 32]] {
        row.as_chunks::<32>().0
    }
    #[inline(always)]
    fn load8(w: &[u8; 32]) -> f32x8 {
        let mut v = [0.0f32; 8];
        for (v, b) in v.iter_mut().zip(w.chunks_exact(4)) {
            *v = le(b);
        }
        f32x8::from(v)
    }
    #[inline(always)]
    fn one(b: &[u8]) -> f32 {
        le(b)
    }
}

#[cfg(feature = "f16")]
impl Stored for F16 {
    type Block = [u8; 16];
    const BYTES: usize = 2;
    const SCALED: bool = false;
    #[inline(always)]
    fn blocks(row: &[u8]) -> &[[u8; 16]] {
        row.as_chunks::<16>().0
    }
    #[inline(always)]
    fn load8(w: &[u8; 16]) -> f32x8 {
        // `f16_to_f32` on eight lanes: the exponent rebiased for normal numbers; a subnormal's
        // mantissa `m` as `(2^23 + m) - 2^23`, times `2^-24` (all exact); the sign put back.
        use wide::u32x8;
        let h = u32x8::from(core::array::from_fn::<u32, 8, _>(|k| {
            u32::from(u16::from_le_bytes([w[2 * k], w[2 * k + 1]]))
        }));
        let magnitude = h & u32x8::splat(0x7fff);
        let normal = (magnitude << 13) + u32x8::splat(112 << 23);
        let integer = f32x8::from_bits(magnitude | u32x8::splat(0x4b00_0000));
        let subnormal = (integer - f32x8::splat(8_388_608.0)) * f32x8::splat(1.0 / 16_777_216.0);
        let small = magnitude.simd_lt(u32x8::splat(0x400));
        let sign = (h & u32x8::splat(0x8000)) << 16;
        f32x8::from_bits(small.select(subnormal.to_bits(), normal) | sign)
    }
    #[inline(always)]
    fn one(b: &[u8]) -> f32 {
        phaserl_export::f16_to_f32(u16::from_le_bytes([b[0], b[1]]))
    }
}

#[cfg(feature = "i8")]
impl Stored for I8 {
    type Block = [u8; 8];
    const BYTES: usize = 1;
    const SCALED: bool = true;
    #[inline(always)]
    fn blocks(row: &[u8]) -> &[[u8; 8]] {
        row.as_chunks::<8>().0
    }
    #[inline(always)]
    fn load8(w: &[u8; 8]) -> f32x8 {
        // Sign-extended to i32 lanes and converted together (exact: |q| <= 128).
        let q: [i32; 8] = core::array::from_fn(|k| i32::from(w[k] as i8));
        wide::i32x8::from(q).round_float()
    }
    #[inline(always)]
    fn one(b: &[u8]) -> f32 {
        f32::from(b[0] as i8)
    }
}

/// `sum_i w[i] x[i]` in the fixed order above for each of `R` rows `w` (weights stored as `S`)
/// with the same `x`, in one pass over `x`. The eight accumulators of a row are the eight lanes
/// of one `f32x8` (lane-wise IEEE multiplies and adds, never fused: the same bits as eight
/// scalars); every row's vector is updated beside the others' at each block of `x`, then each
/// row's lanes are combined and its tail added, so the bits are those of one row at a time.
/// Every row is exactly `S::BYTES x.len()` bytes, as [`Set`] cuts them; another length
/// (impossible for a checked file) gives a wrong sum, never a panic.
#[inline(always)]
pub(crate) fn dot_rows<const R: usize, S: Stored>(rows: [&[u8]; R], x: &[f32]) -> [f32; R] {
    let (xb, x_tail) = x.as_chunks::<8>();
    let blocks = xb.len();
    // Every row cut to exactly `blocks` blocks, so that indexing them by a block below `blocks`
    // needs no check.
    let wb: [&[S::Block]; R] = rows.map(|r| {
        let b = S::blocks(r);
        &b[..blocks.min(b.len())]
    });
    let mut acc = [f32x8::ZERO; R];
    if wb.iter().all(|w| w.len() == blocks) {
        for (b, x8) in xb.iter().enumerate() {
            let xv = f32x8::from(*x8);
            for (a, w) in acc.iter_mut().zip(&wb) {
                *a += S::load8(&w[b]) * xv;
            }
        }
    }
    let tail = 8 * blocks;
    let mut out = [0.0f32; R];
    for ((s, a), row) in out.iter_mut().zip(&acc).zip(&rows) {
        let a = a.to_array();
        *s = ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]));
        for (w1, &x1) in row
            .get(S::BYTES * tail..)
            .unwrap_or(&[])
            .chunks_exact(S::BYTES)
            .zip(x_tail)
        {
            *s += S::one(w1) * x1;
        }
    }
    out
}

/// The activation function; `tanh` is libm's, so it is the same on every target.
#[inline]
pub fn activate(activation: Activation, x: f32) -> f32 {
    match activation {
        Activation::Linear => x,
        Activation::Relu => {
            if x > 0.0 {
                x
            } else {
                0.0
            }
        }
        Activation::Tanh => libm::tanhf(x),
        Activation::Sigmoid => (1.0 + libm::tanhf(x * 0.5)) * 0.5,
    }
}

/// A linear phase table's mix of its two sets' pre-activations `a`, in its one order.
#[inline(always)]
pub(crate) fn mix2(c: [f32; 2], a: [f32; 2]) -> f32 {
    c[0] * a[0] + c[1] * a[1]
}

/// The spline's mix of its four sets' pre-activations `a`, in its one order.
#[inline(always)]
pub(crate) fn mix4(c: [f32; 4], a: [f32; 4]) -> f32 {
    ((c[0] * a[0] + c[1] * a[1]) + c[2] * a[2]) + c[3] * a[3]
}

/// `activation(z)`, clearing `finite` if `z` is NaN or infinite: an activation can hide one
/// (`relu(NaN)` is 0, `tanh(inf)` is 1), and a network that met one must say so.
#[inline(always)]
pub(crate) fn output(activation: Activation, z: f32, finite: &mut bool) -> f32 {
    *finite &= z.is_finite();
    activate(activation, z)
}

/// Rows a kernel pass takes: four on targets with 16 vector registers of 128 bits (SSE2, NEON),
/// whose eight accumulators per row then fill eight registers; eight where AVX gives 256-bit
/// registers (one per row). Either way each row's sum keeps its order.
const ROWS: usize = if cfg!(target_feature = "avx") { 8 } else { 4 };

/// One dense layer's weights for all its control points, as stored in a policy file.
#[derive(Debug, Clone, Copy)]
pub(crate) struct DenseWeights<'a> {
    /// `weights[control point][output][input]`, in the file's encoding.
    pub(crate) weights: Weights<'a>,
    /// `bias[control point][output]`.
    pub(crate) bias: F32s<'a>,
    /// Input width.
    pub(crate) inputs: usize,
    /// Output width.
    pub(crate) outputs: usize,
    /// Applied to every output.
    pub(crate) activation: Activation,
}

/// One weight set of a layer, cut exactly: `outputs` rows of `inputs` stored weights,
/// `outputs` biases, and for `i8` weights `outputs` scales.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Set<'a> {
    pub(crate) rows: &'a [u8],
    pub(crate) bias: &'a [u8],
    scales: &'a [u8],
}

/// A row's pre-activation from its sum: `scale * z + b` for scaled (`i8`) rows, `z + b`
/// otherwise.
#[inline(always)]
pub(crate) fn affine<S: Stored>(z: f32, scale: f32, b: f32) -> f32 {
    if S::SCALED { scale * z + b } else { z + b }
}

impl<'a> Set<'a> {
    /// Row `k`'s scale (`i8` only; 1 where the set has none).
    #[inline(always)]
    pub(crate) fn scale<S: Stored>(&self, k: usize) -> f32 {
        if !S::SCALED {
            return 1.0;
        }
        self.scales.get(4 * k..4 * k + 4).map_or(0.0, le)
    }

    /// Groups of `G` consecutive rows, each cut to `n` inputs (`row_bytes` apart), with their
    /// biases and scales; the rows past the last whole group are left to
    /// [`Set::rest`].
    fn groups<const G: usize, S: Stored>(
        self,
        row_bytes: usize,
        n: usize,
    ) -> impl Iterator<Item = ([&'a [u8]; G], [f32; G], [f32; G])> {
        self.rows
            .chunks_exact(G * row_bytes)
            .zip(self.bias.chunks_exact(4 * G))
            .enumerate()
            .map(move |(g, (w, b))| {
                (
                    core::array::from_fn(|k| &w[k * row_bytes..k * row_bytes + S::BYTES * n]),
                    core::array::from_fn(|k| le(&b[4 * k..4 * k + 4])),
                    core::array::from_fn(|k| self.scale::<S>(g * G + k)),
                )
            })
    }

    /// The rows from `first` on, one at a time, with their biases and scales.
    fn rest<S: Stored>(
        self,
        first: usize,
        row_bytes: usize,
        n: usize,
    ) -> impl Iterator<Item = (&'a [u8], f32, f32)> {
        let rows = self.rows.get(first * row_bytes..).unwrap_or(&[]);
        let bias = self.bias.get(4 * first..).unwrap_or(&[]);
        rows.chunks_exact(row_bytes)
            .zip(bias.chunks_exact(4))
            .enumerate()
            .map(move |(k, (w, b))| (&w[..S::BYTES * n], le(b), self.scale::<S>(first + k)))
    }
}

impl<'a> DenseWeights<'a> {
    /// Weight set `s` (a control point, or a table sample), if the file holds it (a checked
    /// file always does).
    pub(crate) fn set(&self, s: usize) -> Option<Set<'a>> {
        let row_bytes = self.inputs.checked_mul(self.weights.encoding().bytes())?;
        let len = self.outputs.checked_mul(row_bytes)?;
        let start = s.checked_mul(len)?;
        let b = s.checked_mul(4 * self.outputs)?;
        let part = |bytes: &'a [u8]| bytes.get(b..b.checked_add(4 * self.outputs)?);
        Some(Set {
            rows: self
                .weights
                .as_bytes()
                .get(start..start.checked_add(len)?)?,
            bias: part(self.bias.as_bytes())?,
            scales: match self.weights.encoding() {
                WeightEncoding::I8 => part(self.weights.scales().as_bytes())?,
                WeightEncoding::F32 | WeightEncoding::F16 => &[],
            },
        })
    }

    /// `y = act(W x + b)` with the single weight set (plain layers: `np`, `ip`, `ip-sincos`).
    /// `y` holds `outputs` values. Returns whether every pre-activation was finite.
    #[must_use]
    pub(crate) fn forward(&self, x: &[f32], y: &mut [f32]) -> bool {
        match self.weights.encoding() {
            #[cfg(feature = "f32")]
            WeightEncoding::F32 => self.forward_set::<F32>(0, x, y),
            #[cfg(feature = "f16")]
            WeightEncoding::F16 => self.forward_set::<F16>(0, x, y),
            #[cfg(feature = "i8")]
            WeightEncoding::I8 => self.forward_set::<I8>(0, x, y),
            // Refused when the network is made ([`serves`]).
            #[allow(unreachable_patterns)]
            _ => false,
        }
    }

    /// `y = act(sum_n c_n (W_n x + b_n))` over the control points of `cps` (four for the
    /// spline; two for a linear table, one for a nearest one).
    ///
    /// Mixing the four layers' outputs rather than blending the weights first reads each weight
    /// byte once and is exactly what the trainer's batched layer computes. Returns whether every
    /// pre-activation was finite.
    #[must_use]
    pub(crate) fn forward_phase(&self, cps: &ControlPoints, x: &[f32], y: &mut [f32]) -> bool {
        match self.weights.encoding() {
            #[cfg(feature = "f32")]
            WeightEncoding::F32 => self.forward_mixed::<F32>(cps, x, y),
            #[cfg(feature = "f16")]
            WeightEncoding::F16 => self.forward_mixed::<F16>(cps, x, y),
            #[cfg(feature = "i8")]
            WeightEncoding::I8 => self.forward_mixed::<I8>(cps, x, y),
            // Refused when the network is made ([`serves`]).
            #[allow(unreachable_patterns)]
            _ => false,
        }
    }

    /// The inputs the kernels read (`x` is the layer's input width in a checked network), the
    /// row stride in bytes, and the outputs written.
    fn shape<'x, S: Stored>(&self, x: &'x [f32], y: &[f32]) -> (&'x [f32], usize, usize) {
        let n = x.len().min(self.inputs);
        (&x[..n], S::BYTES * self.inputs, self.outputs.min(y.len()))
    }

    /// `y = act(W_s x + b_s)` with weight set `s`: [`ROWS`] outputs at a time, then one by one.
    /// Not inlined into the encoding dispatch, so that one encoding's frame is on the stack at
    /// a time, not all three side by side.
    #[inline(never)]
    fn forward_set<S: Stored>(&self, s: usize, x: &[f32], y: &mut [f32]) -> bool {
        let (act, mut finite) = (self.activation, true);
        let (x, rb, outputs) = self.shape::<S>(x, y);
        let Some(set) = self.set(s) else {
            return false;
        };
        let mut y = y[..outputs].chunks_exact_mut(ROWS);
        for (yg, (rows, bias, scale)) in (&mut y).zip(set.groups::<ROWS, S>(rb, x.len())) {
            let z = dot_rows::<ROWS, S>(rows, x);
            for (k, yo) in yg.iter_mut().enumerate() {
                *yo = output(act, affine::<S>(z[k], scale[k], bias[k]), &mut finite);
            }
        }
        let done = outputs - outputs % ROWS;
        for (yo, (row, b, scale)) in
            y.into_remainder()
                .iter_mut()
                .zip(set.rest::<S>(done, rb, x.len()))
        {
            let [z] = dot_rows::<1, S>([row], x);
            *yo = output(act, affine::<S>(z, scale, b), &mut finite);
        }
        finite
    }

    /// [`forward_phase`](Self::forward_phase) over weights stored as `S` (not inlined, as
    /// [`forward_set`](Self::forward_set)).
    #[inline(never)]
    fn forward_mixed<S: Stored>(&self, cps: &ControlPoints, x: &[f32], y: &mut [f32]) -> bool {
        let (act, mut finite) = (self.activation, true);
        let [i0, i1, i2, i3] = cps.indices.map(usize::from);
        let [c0, c1, ..] = cps.weights;
        let (x, rb, outputs) = self.shape::<S>(x, y);
        let n = x.len();
        let y = &mut y[..outputs];
        match cps.used {
            // A nearest-sample table: one weight set, exactly a plain layer's work.
            1 => self.forward_set::<S>(i0, x, y),
            // A linearly interpolated table: two weight sets, two outputs (four rows) a pass.
            2 => {
                let (Some(s0), Some(s1)) = (self.set(i0), self.set(i1)) else {
                    return false;
                };
                let mut pairs = y.chunks_exact_mut(2);
                let groups = s0.groups::<2, S>(rb, n).zip(s1.groups::<2, S>(rb, n));
                for (p, (([a, b], [ba, bb], [sa, sb]), ([c, d], [bc, bd], [sc, sd]))) in
                    (&mut pairs).zip(groups)
                {
                    let [za, zc, zb, zd] = dot_rows::<4, S>([a, c, b, d], x);
                    let mixed = [
                        mix2([c0, c1], [affine::<S>(za, sa, ba), affine::<S>(zc, sc, bc)]),
                        mix2([c0, c1], [affine::<S>(zb, sb, bb), affine::<S>(zd, sd, bd)]),
                    ];
                    for (yo, z) in p.iter_mut().zip(mixed) {
                        *yo = output(act, z, &mut finite);
                    }
                }
                let done = outputs - outputs % 2;
                let rest = s0.rest::<S>(done, rb, n).zip(s1.rest::<S>(done, rb, n));
                for (yo, ((a, ba, sa), (c, bc, sc))) in pairs.into_remainder().iter_mut().zip(rest)
                {
                    let [za, zc] = dot_rows::<2, S>([a, c], x);
                    let z = mix2([c0, c1], [affine::<S>(za, sa, ba), affine::<S>(zc, sc, bc)]);
                    *yo = output(act, z, &mut finite);
                }
                finite
            }
            // The spline: the four control points of one output in one pass.
            _ => {
                let sets = [self.set(i0), self.set(i1), self.set(i2), self.set(i3)];
                let [Some(s0), Some(s1), Some(s2), Some(s3)] = sets else {
                    return false;
                };
                let rows = s0
                    .rest::<S>(0, rb, n)
                    .zip(s1.rest::<S>(0, rb, n))
                    .zip(s2.rest::<S>(0, rb, n))
                    .zip(s3.rest::<S>(0, rb, n));
                for (yo, ((((w0, b0, t0), (w1, b1, t1)), (w2, b2, t2)), (w3, b3, t3))) in
                    y.iter_mut().zip(rows)
                {
                    let [z0, z1, z2, z3] = dot_rows::<4, S>([w0, w1, w2, w3], x);
                    let [z0, z1, z2, z3] = [
                        affine::<S>(z0, t0, b0),
                        affine::<S>(z1, t1, b1),
                        affine::<S>(z2, t2, b2),
                        affine::<S>(z3, t3, b3),
                    ];
                    *yo = output(act, mix4(cps.weights, [z0, z1, z2, z3]), &mut finite);
                }
                finite
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Eight lanes at a time give every finite binary16 exactly the scalar widening's bits.
    #[cfg(feature = "f16")]
    #[test]
    fn f16_lanes_widen_like_the_scalar_code() {
        let finite = (0..=u16::MAX).filter(|h| h & 0x7c00 != 0x7c00);
        let all: [u16; 63488] = core::array::from_fn({
            let mut it = finite;
            move |_| it.next().unwrap_or(0)
        });
        for block in all.as_chunks::<8>().0 {
            let mut bytes = [0u8; 16];
            for (b, h) in bytes.as_chunks_mut::<2>().0.iter_mut().zip(block) {
                *b = h.to_le_bytes();
            }
            let lanes = F16::load8(&bytes).to_array();
            for (lane, &h) in lanes.iter().zip(block) {
                let scalar = phaserl_export::f16_to_f32(h);
                assert_eq!(lane.to_bits(), scalar.to_bits(), "{h:#06x}");
            }
        }
    }
}
