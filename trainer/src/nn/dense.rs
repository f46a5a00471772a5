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
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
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
        Activation::Sigmoid => sigmoid(x),
    }
}

/// The logistic function as `(1 + tanh(x / 2)) / 2`, the runtime's form.
pub(crate) fn sigmoid<T: Scalar>(x: T) -> T {
    (T::from_f32(1.0) + (x * T::from_f32(0.5)).tanh()) * T::from_f32(0.5)
}

/// Applies the activation to every value of `v` in place.
fn activate_all<T: Scalar>(a: Activation, v: &mut [T]) {
    match a {
        Activation::Linear => {}
        Activation::Relu => v.iter_mut().for_each(|x| *x = act(Activation::Relu, *x)),
        Activation::Tanh => v.iter_mut().for_each(|x| *x = x.tanh()),
        Activation::Sigmoid => v.iter_mut().for_each(|x| *x = sigmoid(*x)),
    }
}

/// The activation's derivative, from its output.
fn act_grad<T: Scalar>(a: Activation, y: T) -> T {
    match a {
        Activation::Linear => T::from_f32(1.0),
        Activation::Relu => T::from_f32(if y > T::from_f32(0.0) { 1.0 } else { 0.0 }),
        Activation::Tanh => T::from_f32(1.0) - y * y,
        Activation::Sigmoid => y * (T::from_f32(1.0) - y),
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
            PhaseMix::Phase { samples, .. } if self.control_points > 1 => {
                let width = self.control_points * out;
                z.resize(batch * width, T::from_f32(0.0));
                gemm::nt(z, x, w, batch, width, self.inputs, false, par);
                for ((zs, ys), cps) in z
                    .chunks_exact(width)
                    .zip(y.chunks_exact_mut(out))
                    .zip(samples)
                {
                    let block = |v: &[T], n: usize| -> (usize, usize) {
                        let at = usize::from(cps.indices[n]) * out;
                        debug_assert!(at + out <= v.len());
                        (at, at + out)
                    };
                    let r: [(usize, usize); 4] =
                        [block(zs, 0), block(zs, 1), block(zs, 2), block(zs, 3)];
                    let (z0, z1, z2, z3) = (
                        &zs[r[0].0..r[0].1],
                        &zs[r[1].0..r[1].1],
                        &zs[r[2].0..r[2].1],
                        &zs[r[3].0..r[3].1],
                    );
                    let (b0, b1, b2, b3) = (
                        &b[r[0].0..r[0].1],
                        &b[r[1].0..r[1].1],
                        &b[r[2].0..r[2].1],
                        &b[r[3].0..r[3].1],
                    );
                    let [c0, c1, c2, c3] = cps.weights.map(T::from_f32);
                    for o in 0..out {
                        ys[o] = ((c0 * (z0[o] + b0[o]) + c1 * (z1[o] + b1[o]))
                            + c2 * (z2[o] + b2[o]))
                            + c3 * (z3[o] + b3[o]);
                    }
                    activate_all(self.activation, ys);
                }
            }
            _ => {
                gemm::nt(y, x, w, batch, out, self.inputs, false, par);
                for row in y.chunks_exact_mut(out).take(batch) {
                    for (v, &bo) in row.iter_mut().zip(b) {
                        *v += bo;
                    }
                    activate_all(self.activation, row);
                }
            }
        }
    }

    /// Backward pass. `dy` holds the loss gradient with respect to `y` on entry (it is
    /// overwritten). Parameter gradients are added to `grads` when it is given (a caller that
    /// only needs the input gradient, like DDPG's actor step through the critic, skips their
    /// GEMM); the input gradient is written to `dx` when asked for. `dz` is scratch.
    pub fn backward<T: Scalar>(
        &self,
        params: &[T],
        x: &[T],
        y: &[T],
        dy: &mut [T],
        mix: &PhaseMix,
        dz: &mut Vec<T>,
        grads: Option<&mut [T]>,
        dx: Option<&mut [T]>,
        par: Par,
    ) {
        let batch = x.len() / self.inputs;
        let out = self.outputs;
        for (d, &yv) in dy.iter_mut().zip(y).take(batch * out) {
            *d *= act_grad(self.activation, yv);
        }
        let (w, _) = params.split_at(self.weight_len());
        let mut grads = grads.map(|g| g.split_at_mut(self.weight_len()));
        let (dz, width): (&[T], usize) = match mix {
            PhaseMix::Phase { samples, .. } if self.control_points > 1 => {
                let width = self.control_points * out;
                // Every block of dz is written (the four selected ones scaled, the others
                // zeroed), so the buffer needs no clearing first.
                dz.resize(batch * width, T::from_f32(0.0));
                for ((zs, ds), cps) in dz
                    .chunks_exact_mut(width)
                    .zip(dy.chunks_exact(out))
                    .zip(samples)
                {
                    for (j, zb) in zs.chunks_exact_mut(out).enumerate() {
                        match cps.indices.iter().position(|&i| usize::from(i) == j) {
                            Some(n) => {
                                let c = T::from_f32(cps.weights[n]);
                                for (z, &d) in zb.iter_mut().zip(ds) {
                                    *z = c * d;
                                }
                                if let Some((_, gb)) = grads.as_mut() {
                                    for (g, &z) in
                                        gb[j * out..(j + 1) * out].iter_mut().zip(zb.iter())
                                    {
                                        *g += z;
                                    }
                                }
                            }
                            None => zb.fill(T::from_f32(0.0)),
                        }
                    }
                }
                (&dz[..], width)
            }
            _ => {
                if let Some((_, gb)) = grads.as_mut() {
                    for row in dy.chunks_exact(out).take(batch) {
                        for (g, &d) in gb.iter_mut().zip(row) {
                            *g += d;
                        }
                    }
                }
                (&dy[..batch * out], out)
            }
        };
        if let Some((gw, _)) = grads {
            gemm::tn(gw, dz, x, width, self.inputs, batch, true, par);
        }
        if let Some(dx) = dx {
            gemm::nn(dx, dz, w, batch, self.inputs, width, false, par);
        }
    }
}
