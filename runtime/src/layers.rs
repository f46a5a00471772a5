//! Dense layers read straight from little-endian weight bytes.
//!
//! Every sum has one fixed order: eight independent accumulators over the input, each taking
//! every eighth term, combined as `((a0 + a1) + (a2 + a3)) + ((a4 + a5) + (a6 + a7))`, then the
//! remaining terms one by one. Rust neither reorders float additions nor fuses multiply-adds,
//! so this order, and with it every output bit, is the same at every optimisation level and on
//! every target; eight lanes still let the compiler use SIMD registers.

use phaserl_export::{Activation, F32s};

use crate::phase::ControlPoints;

#[inline(always)]
fn le(b: &[u8]) -> f32 {
    f32::from_le_bytes([b[0], b[1], b[2], b[3]])
}

/// `sum_i w[i] x[i]` in the fixed order above, `w` being little-endian f32 bytes.
/// Terms past the shorter of the two are ignored.
#[inline]
pub fn dot(w: &[u8], x: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let mut wb = w.chunks_exact(32);
    let mut xb = x.chunks_exact(8);
    for (w8, x8) in (&mut wb).zip(&mut xb) {
        for j in 0..8 {
            acc[j] += le(&w8[4 * j..4 * j + 4]) * x8[j];
        }
    }
    let mut s = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
    for (w1, &x1) in wb.remainder().chunks_exact(4).zip(xb.remainder()) {
        s += le(w1) * x1;
    }
    s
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

/// One dense layer's weights for all its control points, as stored in a policy file.
#[derive(Debug, Clone, Copy)]
pub struct DenseWeights<'a> {
    /// `weights[control point][output][input]`.
    pub weights: F32s<'a>,
    /// `bias[control point][output]`.
    pub bias: F32s<'a>,
    /// Input width.
    pub inputs: usize,
    /// Output width.
    pub outputs: usize,
    /// Applied to every output.
    pub activation: Activation,
}

impl DenseWeights<'_> {
    fn row(&self, control_point: usize, output: usize) -> &[u8] {
        let start = (control_point * self.outputs + output) * self.inputs * 4;
        self.weights
            .as_bytes()
            .get(start..start + self.inputs * 4)
            .unwrap_or(&[])
    }

    fn bias(&self, control_point: usize, output: usize) -> f32 {
        self.bias
            .get(control_point * self.outputs + output)
            .unwrap_or(0.0)
    }

    /// `y = act(W x + b)` with the single weight set (plain layers: `np`, `ip`, `ip-sincos`).
    pub fn forward(&self, x: &[f32], y: &mut [f32]) {
        for (o, yo) in y.iter_mut().enumerate().take(self.outputs) {
            *yo = activate(self.activation, dot(self.row(0, o), x) + self.bias(0, o));
        }
    }

    /// `y = act(sum_n c_n (W_n x + b_n))` over the four control points of `cps`.
    ///
    /// Mixing the four layers' outputs rather than blending the weights first reads each weight
    /// byte once and is exactly what the trainer's batched layer computes.
    pub fn forward_phase(&self, cps: &ControlPoints, x: &[f32], y: &mut [f32]) {
        let [i0, i1, i2, i3] = cps.indices.map(usize::from);
        let [c0, c1, c2, c3] = cps.weights;
        match cps.used {
            // A nearest-sample table: one weight set, exactly a plain layer's work.
            1 => {
                for (o, yo) in y.iter_mut().enumerate().take(self.outputs) {
                    *yo = activate(self.activation, dot(self.row(i0, o), x) + self.bias(i0, o));
                }
                return;
            }
            // A linearly interpolated table: two weight sets.
            2 => {
                for (o, yo) in y.iter_mut().enumerate().take(self.outputs) {
                    let z0 = dot(self.row(i0, o), x) + self.bias(i0, o);
                    let z1 = dot(self.row(i1, o), x) + self.bias(i1, o);
                    *yo = activate(self.activation, c0 * z0 + c1 * z1);
                }
                return;
            }
            _ => {}
        }
        for (o, yo) in y.iter_mut().enumerate().take(self.outputs) {
            let z0 = dot(self.row(i0, o), x) + self.bias(i0, o);
            let z1 = dot(self.row(i1, o), x) + self.bias(i1, o);
            let z2 = dot(self.row(i2, o), x) + self.bias(i2, o);
            let z3 = dot(self.row(i3, o), x) + self.bias(i3, o);
            *yo = activate(self.activation, ((c0 * z0 + c1 * z1) + c2 * z2) + c3 * z3);
        }
    }
}
