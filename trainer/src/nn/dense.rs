//! The batched dense layer, plain (`k = 1`) or phase-functioned (`k >= 4`): its shape, its
//! initialisation, and its forward and backward passes. How a batch's phases mix the weight
//! sets is `nn::mix`, and the activations are `nn::activation`.

use std::ops::Range;

use faer::Par;
use phaserl_export::Activation;
use rand::{Rng, RngExt};

use super::activation::{ActivationGrad, BiasActivation, RowSums, activate_all};
use super::gemm::{product, rows, rows_mut};
use super::mix::{mix_sets, spread_sets};
use super::simd::vectorized;
use super::{GroupSet, PhaseMix, Scalar, pair};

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

    /// `y = act(mix(x W^T + b))` for every sample (row) of `x`. `z` is the layer's scratch; a
    /// [`PhaseMix::Grouped`] mix leaves its blended weight sets there for [`Self::backward`],
    /// so it must be this layer's own and untouched in between.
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
                product(
                    rows_mut(z, batch, width),
                    rows(x, batch, self.inputs),
                    rows(w, width, self.inputs).transpose(),
                    false,
                    Par::Seq,
                );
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
            PhaseMix::Grouped { groups, blends, .. } if self.control_points > 1 => {
                let set = out * self.inputs;
                z.resize(blends.len() * (set + out), T::from_f32(0.0));
                let (blend_w, blend_b) = z.split_at_mut(blends.len() * set);
                mix_sets(w, set, blends, blend_w);
                mix_sets(b, out, blends, blend_b);
                let (blend_w, blend_b) = (&*blend_w, &*blend_b);
                let sets: Vec<(&[T], &[T])> = groups
                    .iter()
                    .map(|g| match g.set {
                        GroupSet::Knot(i) => {
                            (&w[i * set..(i + 1) * set], &b[i * out..(i + 1) * out])
                        }
                        GroupSet::Blend(n) => (
                            &blend_w[n * set..(n + 1) * set],
                            &blend_b[n * out..(n + 1) * out],
                        ),
                    })
                    .collect();
                self.rows_side_by_side(par, batch, y, |y, rows| {
                    for (g, &(wg, bg)) in groups.iter().zip(&sets) {
                        let (lo, hi) = (g.rows.start.max(rows.start), g.rows.end.min(rows.end));
                        if lo < hi {
                            let yg = &mut y[(lo - rows.start) * out..(hi - rows.start) * out];
                            self.affine(&x[lo * self.inputs..hi * self.inputs], wg, bg, yg);
                        }
                    }
                });
            }
            _ => self.affine_side_by_side(x, w, b, &mut y[..batch * out], par),
        }
    }

    /// [`Self::affine`] on two threads when `par` allows: the GEMM on both halves of the outputs
    /// side by side, so that each thread packs only its half of `W` (splitting the rows instead
    /// would pack all of it twice), then the bias and activation on both halves of the rows. An
    /// output's value does not depend on which other outputs share its GEMM.
    fn affine_side_by_side<T: Scalar>(&self, x: &[T], w: &[T], b: &[T], y: &mut [T], par: Par) {
        let (out, inputs) = (self.outputs, self.inputs);
        // Halves on a 16-float boundary, so each keeps whole vector-width tiles.
        let mid = (out / 2) & !15;
        if mid == 0 || !two_threads(par) {
            return self.affine(x, w, b, y);
        }
        let rows_n = x.len() / inputs;
        let (left, right) = rows_mut(&mut *y, rows_n, out).split_at_col_mut(mid);
        let (w_left, w_right) = w[..out * inputs].split_at(mid * inputs);
        let x = rows(x, rows_n, inputs);
        let w_left = rows(w_left, mid, inputs).transpose();
        let w_right = rows(w_right, out - mid, inputs).transpose();
        pair::join(
            || product(left, x, w_left, false, Par::Seq),
            || product(right, x, w_right, false, Par::Seq),
        );
        self.rows_side_by_side(par, rows_n, y, |y, _| {
            vectorized(BiasActivation {
                activation: self.activation,
                y,
                b: &b[..out],
            })
        });
    }

    /// `y = act(x W^T + b)` for the rows of `x`, one weight set.
    fn affine<T: Scalar>(&self, x: &[T], w: &[T], b: &[T], y: &mut [T]) {
        let (out, n) = (self.outputs, x.len() / self.inputs);
        product(
            rows_mut(&mut y[..n * out], n, out),
            rows(x, n, self.inputs),
            rows(w, out, self.inputs).transpose(),
            false,
            Par::Seq,
        );
        vectorized(BiasActivation {
            activation: self.activation,
            y: &mut y[..n * out],
            b: &b[..out],
        });
    }

    /// Runs `f` on the output rows of a batch: on both halves side by side when `par` allows
    /// two threads (a row's values do not depend on which other rows share its GEMM).
    fn rows_side_by_side<T: Scalar>(
        &self,
        par: Par,
        batch: usize,
        y: &mut [T],
        f: impl Fn(&mut [T], Range<usize>) + Sync,
    ) {
        let half = batch / 2;
        if half == 0 || !two_threads(par) {
            return f(&mut y[..batch * self.outputs], 0..batch);
        }
        let (top, bottom) = y[..batch * self.outputs].split_at_mut(half * self.outputs);
        pair::join(|| f(top, 0..half), || f(bottom, half..batch));
    }

    /// Backward pass through `pass`, whose scratch `dz` was the forward pass's `z`. `dy` holds
    /// the loss gradient with respect to `y` on entry (it is overwritten). What it computes
    /// besides is what `want` asks for: parameter gradients added to `want.params` (a caller
    /// that only needs the input gradient, like DDPG's actor step through the critic, skips
    /// their GEMM), the input gradient written to `want.inputs`.
    pub fn backward<T: Scalar>(
        &self,
        params: &[T],
        pass: ForwardPass<'_, T>,
        dy: &mut [T],
        dz: &mut Vec<T>,
        want: Gradients<'_, T>,
        par: Par,
    ) {
        let ForwardPass { x, y, mix } = pass;
        let batch = x.len() / self.inputs;
        let out = self.outputs;
        vectorized(ActivationGrad {
            activation: self.activation,
            dy: &mut dy[..batch * out],
            y,
        });
        let (w, _) = params.split_at(self.weight_len());
        if matches!(mix, PhaseMix::Grouped { .. }) && self.control_points > 1 {
            self.backward_grouped(w, pass, dy, dz, want, par);
            return;
        }
        let Gradients {
            params: grads,
            inputs: dx,
        } = want;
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
                    vectorized(RowSums {
                        sums: &mut gb[..out],
                        rows: &dy[..batch * out],
                    });
                }
                (&dy[..batch * out], out)
            }
        };
        let inputs = self.inputs;
        pair::join_if(
            two_threads(par),
            || {
                if let Some((gw, _)) = grads {
                    let dz = rows(dz, batch, width).transpose();
                    product(
                        rows_mut(gw, width, inputs),
                        dz,
                        rows(x, batch, inputs),
                        true,
                        Par::Seq,
                    );
                }
            },
            || {
                if let Some((dx, from)) = dx {
                    let w = rows(w, width, inputs).subcols(from, inputs - from);
                    let dx = rows_mut(dx, batch, inputs - from);
                    product(dx, rows(dz, batch, width), w, false, Par::Seq);
                }
            },
        );
    }

    /// [`Self::backward`] for a grouped mix: per group, `dW_g = dY_g^T X_g` goes to the group's
    /// control point, or (off a knot) is spread over its four with their coefficients;
    /// `dX_g = dY_g W_g` uses the set the forward pass blended.
    fn backward_grouped<T: Scalar>(
        &self,
        w: &[T],
        pass: ForwardPass<'_, T>,
        dy: &[T],
        scratch: &mut Vec<T>,
        want: Gradients<'_, T>,
        par: Par,
    ) {
        let PhaseMix::Grouped {
            groups,
            blends: blended,
            ..
        } = pass.mix
        else {
            return;
        };
        let x = pass.x;
        let grads = want.params.map(|g| g.split_at_mut(self.weight_len()));
        let (out, inputs) = (self.outputs, self.inputs);
        let set = out * inputs;
        let kept = blended.len() * (set + out);
        let spare = if grads.is_some() { kept } else { 0 };
        scratch.resize(kept + spare, T::from_f32(0.0));
        let (blends, spare) = scratch.split_at_mut(kept);
        let blend_w = &blends[..blended.len() * set];
        let weight_side = || {
            let Some((gw, gb)) = grads else { return };
            let (dw, db) = spare.split_at_mut(blended.len() * set);
            db.fill(T::from_f32(0.0));
            for g in groups {
                let dyg = &dy[g.rows.start * out..g.rows.end * out];
                let xg = &x[g.rows.start * inputs..g.rows.end * inputs];
                // A knot's gradients go straight to its set; a blend's wait in its slot.
                let (gwg, gbg) = match g.set {
                    GroupSet::Knot(i) => (
                        &mut gw[i * set..(i + 1) * set],
                        &mut gb[i * out..(i + 1) * out],
                    ),
                    GroupSet::Blend(n) => (
                        &mut dw[n * set..(n + 1) * set],
                        &mut db[n * out..(n + 1) * out],
                    ),
                };
                vectorized(RowSums {
                    sums: gbg,
                    rows: dyg,
                });
                let n = g.rows.len();
                product(
                    rows_mut(gwg, out, inputs),
                    rows(dyg, n, out).transpose(),
                    rows(xg, n, inputs),
                    matches!(g.set, GroupSet::Knot(_)),
                    Par::Seq,
                );
            }
            spread_sets(dw, set, blended, gw);
            spread_sets(db, out, blended, gb);
        };
        let input_side = || {
            let Some((dx, dx_from)) = want.inputs else {
                return;
            };
            for g in groups {
                let wg = match g.set {
                    GroupSet::Knot(i) => &w[i * set..(i + 1) * set],
                    GroupSet::Blend(n) => &blend_w[n * set..(n + 1) * set],
                };
                let dyg = &dy[g.rows.start * out..g.rows.end * out];
                let wide = inputs - dx_from;
                let dxg = &mut dx[g.rows.start * wide..g.rows.end * wide];
                let n = g.rows.len();
                product(
                    rows_mut(dxg, n, wide),
                    rows(dyg, n, out),
                    rows(wg, out, inputs).subcols(dx_from, wide),
                    false,
                    Par::Seq,
                );
            }
        };
        pair::join_if(two_threads(par), weight_side, input_side);
    }
}

/// One forward pass of a layer, as its backward pass needs it: the input, the output (after
/// the activation), and the phase mix.
#[derive(Clone, Copy)]
pub struct ForwardPass<'a, T> {
    /// The layer's input, `batch x inputs`.
    pub x: &'a [T],
    /// The layer's output, `batch x outputs`.
    pub y: &'a [T],
    /// How the batch's phases mixed the weight sets.
    pub mix: &'a PhaseMix,
}

/// What a backward pass is asked for besides the gradient it passes down.
pub struct Gradients<'a, T> {
    /// The parameters' gradients, in the parameters' order: added to.
    pub params: Option<&'a mut [T]>,
    /// The gradient with respect to the inputs `from..` only, `batch x (inputs - from)`:
    /// written. DDPG's actor step wants the critic's gradient with respect to the action,
    /// which enters last, and nothing else.
    pub inputs: Option<(&'a mut [T], usize)>,
}

/// Whether `par` asks for a second thread: then a pass's independent halves go to [`pair`].
fn two_threads(par: Par) -> bool {
    matches!(par, Par::Rayon(n) if n.get() > 1)
}
