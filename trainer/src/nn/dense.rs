//! The batched dense layer, plain (`k = 1`) or phase-functioned (`k >= 4`).

use faer::Par;
use phaserl_export::Activation;
use phaserl_runtime::{ControlPoints, PhaseFunction};
use rand::{Rng, RngExt};

use super::{Scalar, gemm};

/// The per-sample spline coefficients of one batch, shared by every layer evaluated at those
/// phases. Computed by the runtime's [`PhaseFunction`], so trainer and device mix identically.
#[derive(Debug, Clone, PartialEq)]
pub enum PhaseMix {
    /// Plain layers: one weight set, no mixing.
    Plain,
    /// Phase-functioned layers: each sample's four control points.
    Phase {
        /// `k`.
        control_points: usize,
        /// One entry per sample.
        samples: Vec<ControlPoints>,
    },
}

impl PhaseMix {
    /// The mix for `control_points` sets (1 means plain) at each of `phases`.
    pub fn new(control_points: usize, phases: &[f32]) -> Result<Self, phaserl_runtime::Error> {
        if control_points == 1 {
            return Ok(PhaseMix::Plain);
        }
        let pf = PhaseFunction::new(control_points)?;
        let samples = phases
            .iter()
            .map(|&p| pf.eval(p))
            .collect::<Result<_, _>>()?;
        Ok(PhaseMix::Phase {
            control_points,
            samples,
        })
    }
}

/// One dense layer's shape. Its parameters are a slice: `weights[cp][out][in]`, then
/// `bias[cp][out]`, the policy file's order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DenseShape {
    /// Input width.
    pub inputs: usize,
    /// Output width.
    pub outputs: usize,
    /// Weight sets: 1 for a plain layer, `k` for a phase-functioned one.
    pub control_points: usize,
    /// Non-linearity on the outputs.
    pub activation: Activation,
}

fn act<T: Scalar>(a: Activation, x: T) -> T {
    match a {
        Activation::Linear => x,
        Activation::Relu => {
            if x > T::from_f32(0.0) {
                x
            } else {
                T::from_f32(0.0)
            }
        }
        Activation::Tanh => x.tanh(),
    }
}

/// The activation's derivative, from its output.
fn act_grad<T: Scalar>(a: Activation, y: T) -> T {
    match a {
        Activation::Linear => T::from_f32(1.0),
        Activation::Relu => T::from_f32(if y > T::from_f32(0.0) { 1.0 } else { 0.0 }),
        Activation::Tanh => T::from_f32(1.0) - y * y,
    }
}

impl DenseShape {
    /// Weights per layer, all control points.
    pub fn weight_len(&self) -> usize {
        self.control_points * self.outputs * self.inputs
    }

    /// Parameters (weights and biases) of the layer.
    pub fn param_len(&self) -> usize {
        self.weight_len() + self.control_points * self.outputs
    }

    /// PyTorch's default initialisation, `U(-1/sqrt(in), 1/sqrt(in))` for weights and biases,
    /// drawn independently for every control point.
    pub fn init<T: Scalar>(&self, rng: &mut impl Rng, params: &mut [T]) {
        let bound = 1.0 / (self.inputs as f64).sqrt();
        for p in params.iter_mut() {
            *p = T::from_f64(rng.random_range(-bound..bound));
        }
    }

    /// `y = act(mix(x W^T + b))` for every sample (row) of `x`; `z` is scratch.
    pub fn forward<T: Scalar>(
        &self,
        params: &[T],
        x: &[T],
        mix: &PhaseMix,
        z: &mut Vec<T>,
        y: &mut [T],
        par: Par,
    ) {
        let batch = x.len() / self.inputs;
        let (w, b) = params.split_at(self.weight_len());
        let out = self.outputs;
        match mix {
            PhaseMix::Phase {
                samples,
                control_points,
            } if self.control_points > 1 => {
                debug_assert_eq!(*control_points, self.control_points);
                let width = self.control_points * out;
                z.resize(batch * width, T::from_f32(0.0));
                gemm::nt(z, x, w, batch, width, self.inputs, false, par);
                for (s, cps) in samples.iter().enumerate().take(batch) {
                    let zs = &z[s * width..(s + 1) * width];
                    let [i0, i1, i2, i3] = cps.indices.map(|i| usize::from(i) * out);
                    let [c0, c1, c2, c3] = cps.weights.map(T::from_f32);
                    for (o, yo) in y[s * out..(s + 1) * out].iter_mut().enumerate() {
                        let z0 = zs[i0 + o] + b[i0 + o];
                        let z1 = zs[i1 + o] + b[i1 + o];
                        let z2 = zs[i2 + o] + b[i2 + o];
                        let z3 = zs[i3 + o] + b[i3 + o];
                        *yo = act(self.activation, ((c0 * z0 + c1 * z1) + c2 * z2) + c3 * z3);
                    }
                }
            }
            _ => {
                gemm::nt(y, x, w, batch, out, self.inputs, false, par);
                for row in y.chunks_exact_mut(out).take(batch) {
                    for (v, &bo) in row.iter_mut().zip(b) {
                        *v = act(self.activation, *v + bo);
                    }
                }
            }
        }
    }

    /// Backward pass. `dy` holds the loss gradient with respect to `y` on entry (it is
    /// overwritten). Parameter gradients are added to `grads`; the input gradient is written to
    /// `dx` when asked for. `dz` is scratch.
    pub fn backward<T: Scalar>(
        &self,
        params: &[T],
        x: &[T],
        y: &[T],
        dy: &mut [T],
        mix: &PhaseMix,
        dz: &mut Vec<T>,
        grads: &mut [T],
        dx: Option<&mut [T]>,
        par: Par,
    ) {
        let batch = x.len() / self.inputs;
        let out = self.outputs;
        for (d, &yv) in dy.iter_mut().zip(y).take(batch * out) {
            *d *= act_grad(self.activation, yv);
        }
        let (w, _) = params.split_at(self.weight_len());
        let (gw, gb) = grads.split_at_mut(self.weight_len());
        let (dz, width): (&[T], usize) = match mix {
            PhaseMix::Phase { samples, .. } if self.control_points > 1 => {
                let width = self.control_points * out;
                dz.clear();
                dz.resize(batch * width, T::from_f32(0.0));
                for (s, cps) in samples.iter().enumerate().take(batch) {
                    let ds = &dy[s * out..(s + 1) * out];
                    let zs = &mut dz[s * width..(s + 1) * width];
                    for (&i, &c) in cps.indices.iter().zip(&cps.weights) {
                        let (i, c) = (usize::from(i) * out, T::from_f32(c));
                        for (o, &d) in ds.iter().enumerate() {
                            zs[i + o] += c * d;
                            gb[i + o] += c * d;
                        }
                    }
                }
                (&dz[..], width)
            }
            _ => {
                for row in dy.chunks_exact(out).take(batch) {
                    for (g, &d) in gb.iter_mut().zip(row) {
                        *g += d;
                    }
                }
                (&dy[..batch * out], out)
            }
        };
        gemm::tn(gw, dz, x, width, self.inputs, batch, true, par);
        if let Some(dx) = dx {
            gemm::nn(dx, dz, w, batch, self.inputs, width, false, par);
        }
    }
}
