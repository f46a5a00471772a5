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

use phaserl_export::{Activation, F32s};
use wide::f32x8;

use crate::phase::ControlPoints;

#[inline(always)]
fn le(b: &[u8]) -> f32 {
    f32::from_le_bytes([b[0], b[1], b[2], b[3]])
}

/// Eight little-endian f32s.
#[inline(always)]
fn load8(w: &[u8; 32]) -> f32x8 {
    let mut v = [0.0f32; 8];
    for (v, b) in v.iter_mut().zip(w.chunks_exact(4)) {
        *v = le(b);
    }
    f32x8::from(v)
}

/// `sum_i w[i] x[i]` in the fixed order above for each of `R` rows `w` (little-endian f32
/// bytes) with the same `x`, in one pass over `x`. The eight accumulators of a row are the eight
/// lanes of one `f32x8` (lane-wise IEEE multiplies and adds, never fused: the same bits as
/// eight scalars); every row's vector is updated beside the others' at each block of `x`, then
/// each row's lanes are combined and its tail added, so the bits are those of one row at a
/// time. Every row is exactly `4 x.len()` bytes, as [`Set`] cuts them; another length
/// (impossible for a checked file) gives a wrong sum, never a panic.
#[inline(always)]
pub(crate) fn dot_rows<const R: usize>(rows: [&[u8]; R], x: &[f32]) -> [f32; R] {
    let (xb, x_tail) = x.as_chunks::<8>();
    let blocks = xb.len();
    // Every row cut to exactly `blocks` blocks, so that indexing them by a block below `blocks`
    // needs no check.
    let wb: [&[[u8; 32]]; R] = rows.map(|r| {
        let (b, _) = r.as_chunks::<32>();
        &b[..blocks.min(b.len())]
    });
    let mut acc = [f32x8::ZERO; R];
    if wb.iter().all(|w| w.len() == blocks) {
        for (b, x8) in xb.iter().enumerate() {
            let xv = f32x8::from(*x8);
            for (a, w) in acc.iter_mut().zip(&wb) {
                *a += load8(&w[b]) * xv;
            }
        }
    }
    let tail = 8 * blocks;
    let mut out = [0.0f32; R];
    for ((s, a), row) in out.iter_mut().zip(&acc).zip(&rows) {
        let a = a.to_array();
        *s = ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]));
        for (w1, &x1) in row
            .get(4 * tail..)
            .unwrap_or(&[])
            .chunks_exact(4)
            .zip(x_tail)
        {
            *s += le(w1) * x1;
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

/// `activation(z)`, clearing `finite` if `z` is NaN or infinite: an activation can hide one
/// (`relu(NaN)` is 0, `tanh(inf)` is 1), and a network that met one must say so.
#[inline(always)]
fn output(activation: Activation, z: f32, finite: &mut bool) -> f32 {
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
    /// `weights[control point][output][input]`.
    pub(crate) weights: F32s<'a>,
    /// `bias[control point][output]`.
    pub(crate) bias: F32s<'a>,
    /// Input width.
    pub(crate) inputs: usize,
    /// Output width.
    pub(crate) outputs: usize,
    /// Applied to every output.
    pub(crate) activation: Activation,
}

/// One weight set of a layer, cut exactly: `outputs` rows of `inputs` little-endian f32s, and
/// `outputs` biases.
#[derive(Debug, Clone, Copy)]
struct Set<'a> {
    rows: &'a [u8],
    bias: &'a [u8],
}

impl<'a> Set<'a> {
    /// Groups of `G` consecutive rows, each cut to `n` inputs (`row_bytes` apart), with their
    /// biases; the rows past the last whole group are left to [`Set::rest`].
    fn groups<const G: usize>(
        self,
        row_bytes: usize,
        n: usize,
    ) -> impl Iterator<Item = ([&'a [u8]; G], [f32; G])> {
        self.rows
            .chunks_exact(G * row_bytes)
            .zip(self.bias.chunks_exact(4 * G))
            .map(move |(w, b)| {
                (
                    core::array::from_fn(|k| &w[k * row_bytes..k * row_bytes + 4 * n]),
                    core::array::from_fn(|k| le(&b[4 * k..4 * k + 4])),
                )
            })
    }

    /// The rows from `first` on, one at a time, with their biases.
    fn rest(
        self,
        first: usize,
        row_bytes: usize,
        n: usize,
    ) -> impl Iterator<Item = (&'a [u8], f32)> {
        let rows = self.rows.get(first * row_bytes..).unwrap_or(&[]);
        let bias = self.bias.get(4 * first..).unwrap_or(&[]);
        rows.chunks_exact(row_bytes)
            .zip(bias.chunks_exact(4))
            .map(move |(w, b)| (&w[..4 * n], le(b)))
    }
}

impl<'a> DenseWeights<'a> {
    /// Weight set `s` (a control point, or a table sample), if the file holds it (a checked
    /// file always does).
    fn set(&self, s: usize) -> Option<Set<'a>> {
        let row_bytes = self.inputs.checked_mul(4)?;
        let len = self.outputs.checked_mul(row_bytes)?;
        let start = s.checked_mul(len)?;
        let b = s.checked_mul(4 * self.outputs)?;
        Some(Set {
            rows: self
                .weights
                .as_bytes()
                .get(start..start.checked_add(len)?)?,
            bias: self
                .bias
                .as_bytes()
                .get(b..b.checked_add(4 * self.outputs)?)?,
        })
    }

    /// `y = act(W x + b)` with the single weight set (plain layers: `np`, `ip`, `ip-sincos`).
    /// `y` holds `outputs` values. Returns whether every pre-activation was finite.
    #[must_use]
    pub(crate) fn forward(&self, x: &[f32], y: &mut [f32]) -> bool {
        self.forward_set(0, x, y)
    }

    /// The inputs the kernels read (`x` is the layer's input width in a checked network), the
    /// row stride in bytes, and the outputs written.
    fn shape<'x>(&self, x: &'x [f32], y: &[f32]) -> (&'x [f32], usize, usize) {
        let n = x.len().min(self.inputs);
        (&x[..n], 4 * self.inputs, self.outputs.min(y.len()))
    }

    /// `y = act(W_s x + b_s)` with weight set `s`: [`ROWS`] outputs at a time, then one by one.
    fn forward_set(&self, s: usize, x: &[f32], y: &mut [f32]) -> bool {
        let (act, mut finite) = (self.activation, true);
        let (x, rb, outputs) = self.shape(x, y);
        let Some(set) = self.set(s) else {
            return false;
        };
        let mut y = y[..outputs].chunks_exact_mut(ROWS);
        for (yg, (rows, bias)) in (&mut y).zip(set.groups::<ROWS>(rb, x.len())) {
            for ((yo, z), b) in yg.iter_mut().zip(dot_rows(rows, x)).zip(bias) {
                *yo = output(act, z + b, &mut finite);
            }
        }
        let done = outputs - outputs % ROWS;
        for (yo, (row, b)) in y
            .into_remainder()
            .iter_mut()
            .zip(set.rest(done, rb, x.len()))
        {
            let [z] = dot_rows([row], x);
            *yo = output(act, z + b, &mut finite);
        }
        finite
    }

    /// `y = act(sum_n c_n (W_n x + b_n))` over the control points of `cps` (four for the
    /// spline; two for a linear table, one for a nearest one).
    ///
    /// Mixing the four layers' outputs rather than blending the weights first reads each weight
    /// byte once and is exactly what the trainer's batched layer computes. Returns whether every
    /// pre-activation was finite.
    #[must_use]
    pub(crate) fn forward_phase(&self, cps: &ControlPoints, x: &[f32], y: &mut [f32]) -> bool {
        let (act, mut finite) = (self.activation, true);
        let [i0, i1, i2, i3] = cps.indices.map(usize::from);
        let [c0, c1, c2, c3] = cps.weights;
        let (x, rb, outputs) = self.shape(x, y);
        let n = x.len();
        let y = &mut y[..outputs];
        match cps.used {
            // A nearest-sample table: one weight set, exactly a plain layer's work.
            1 => self.forward_set(i0, x, y),
            // A linearly interpolated table: two weight sets, two outputs (four rows) a pass.
            2 => {
                let (Some(s0), Some(s1)) = (self.set(i0), self.set(i1)) else {
                    return false;
                };
                let mut pairs = y.chunks_exact_mut(2);
                let groups = s0.groups::<2>(rb, n).zip(s1.groups::<2>(rb, n));
                for (p, (([a, b], [ba, bb]), ([c, d], [bc, bd]))) in (&mut pairs).zip(groups) {
                    let [za, zc, zb, zd] = dot_rows([a, c, b, d], x);
                    let mixed = [
                        c0 * (za + ba) + c1 * (zc + bc),
                        c0 * (zb + bb) + c1 * (zd + bd),
                    ];
                    for (yo, z) in p.iter_mut().zip(mixed) {
                        *yo = output(act, z, &mut finite);
                    }
                }
                let done = outputs - outputs % 2;
                let rest = s0.rest(done, rb, n).zip(s1.rest(done, rb, n));
                for (yo, ((a, ba), (c, bc))) in pairs.into_remainder().iter_mut().zip(rest) {
                    let [za, zc] = dot_rows([a, c], x);
                    *yo = output(act, c0 * (za + ba) + c1 * (zc + bc), &mut finite);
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
                    .rest(0, rb, n)
                    .zip(s1.rest(0, rb, n))
                    .zip(s2.rest(0, rb, n))
                    .zip(s3.rest(0, rb, n));
                for (yo, ((((w0, b0), (w1, b1)), (w2, b2)), (w3, b3))) in y.iter_mut().zip(rows) {
                    let [z0, z1, z2, z3] = dot_rows([w0, w1, w2, w3], x);
                    let [z0, z1, z2, z3] = [z0 + b0, z1 + b1, z2 + b2, z3 + b3];
                    *yo = output(act, ((c0 * z0 + c1 * z1) + c2 * z2) + c3 * z3, &mut finite);
                }
                finite
            }
        }
    }
}
