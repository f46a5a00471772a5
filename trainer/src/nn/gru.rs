//! The (phase-functioned) GRU of the paper's equation 4, batched over sequences, with
//! backpropagation through time.
//!
//! `z = sigma(W_z [h, x] + b_z)`, `r = sigma(W_r [h, x] + b_r)`,
//! `h~ = tanh(W_h [r * h, x] + b_h)`, `h' = (1 - z) * h + z * h~`, every `W` and `b` taken at the
//! step's own phase. Each gate is a [`DenseShape`] over the concatenation `[h, x]` (in that order,
//! as in equation 4) mixed by that step's [`PhaseMix`], so the spline, the GEMMs and the
//! parameter layout are the dense layer's. Parameters: `W_z, b_z, W_r, b_r, W_h, b_h`.

use faer::Par;
use phaserl_export::Activation;
use rand::Rng;

use super::activation::sigmoid;
use super::{DenseShape, ForwardPass, Gradients, PhaseMix, Scalar};

/// A GRU layer's shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct GruShape {
    /// Input width.
    pub inputs: usize,
    /// Hidden width.
    pub hidden: usize,
    /// Weight sets per gate: 1 (plain) or `k`.
    pub control_points: usize,
}

/// What backpropagation through time is asked for.
pub struct SequenceGradients<'a, T> {
    /// The parameters' gradients, summed over the steps: added to.
    pub params: &'a mut [T],
    /// Each step's input gradient, `batch x inputs`: written, when given.
    pub inputs: Option<&'a mut [Vec<T>]>,
}

/// What a sequence forward pass keeps for BPTT.
#[derive(Debug, Clone, Default)]
pub struct GruCache<T> {
    batch: usize,
    /// Per step: `[h_{t-1}, x_t]`, `z_t`, `r_t`, `[r_t h_{t-1}, x_t]`, `h~_t`.
    hx: Vec<Vec<T>>,
    z: Vec<Vec<T>>,
    r: Vec<Vec<T>>,
    rhx: Vec<Vec<T>>,
    cand: Vec<Vec<T>>,
    /// `h_0 .. h_T`.
    h: Vec<Vec<T>>,
    scratch: Vec<T>,
}

impl<T: Scalar> GruCache<T> {
    /// The hidden state after step `t` (`t` from 0), `batch x hidden`.
    pub fn hidden(&self, t: usize) -> &[T] {
        &self.h[t + 1]
    }
}

impl GruShape {
    fn gate(&self) -> DenseShape {
        DenseShape {
            inputs: self.hidden + self.inputs,
            outputs: self.hidden,
            control_points: self.control_points,
            activation: Activation::Linear,
        }
    }

    /// Parameters of the layer.
    pub fn param_len(&self) -> usize {
        3 * self.gate().param_len()
    }

    /// PyTorch-style initialisation, `U(-1/sqrt(hidden), 1/sqrt(hidden))` for every weight.
    pub fn init<T: Scalar>(&self, rng: &mut impl Rng, params: &mut [T]) {
        DenseShape {
            inputs: self.hidden,
            ..self.gate()
        }
        .init(rng, params);
    }

    fn gates<'p, T>(&self, params: &'p [T]) -> [&'p [T]; 3] {
        let n = self.gate().param_len();
        [&params[..n], &params[n..2 * n], &params[2 * n..3 * n]]
    }

    /// Runs a batch of sequences from a zero hidden state. `xs[t]` is step `t`'s input
    /// (`batch x inputs`, the same batch at every step), `mixes[t]` its phase mix. The hidden
    /// states are in the cache.
    pub fn forward<T: Scalar>(
        &self,
        params: &[T],
        xs: &[Vec<T>],
        mixes: &[PhaseMix],
        cache: &mut GruCache<T>,
        par: Par,
    ) {
        self.forward_from(params, None, xs, mixes, cache, par);
    }

    /// [`forward`](Self::forward) from the hidden state `start` (`batch x hidden`; zero when
    /// `None`), as an agent acting one step at a time needs.
    pub fn forward_from<T: Scalar>(
        &self,
        params: &[T],
        start: Option<&[T]>,
        xs: &[Vec<T>],
        mixes: &[PhaseMix],
        cache: &mut GruCache<T>,
        par: Par,
    ) {
        let (h_w, i_w) = (self.hidden, self.inputs);
        let batch = match (xs.first(), start) {
            (Some(x), _) => x.len() / i_w.max(1),
            (None, Some(h)) => h.len() / h_w.max(1),
            (None, None) => 0,
        };
        let gate = self.gate();
        let [pz, pr, ph] = self.gates(params);
        let steps = xs.len();
        cache.batch = batch;
        cache.h = vec![start.map_or_else(|| vec![T::from_f32(0.0); batch * h_w], <[T]>::to_vec)];
        for v in [
            &mut cache.hx,
            &mut cache.z,
            &mut cache.r,
            &mut cache.rhx,
            &mut cache.cand,
        ] {
            v.clear();
        }
        for t in 0..steps {
            let h = &cache.h[t];
            let mut hx = Vec::with_capacity(batch * (h_w + i_w));
            for (hr, xr) in h.chunks_exact(h_w).zip(xs[t].chunks_exact(i_w)) {
                hx.extend_from_slice(hr);
                hx.extend_from_slice(xr);
            }
            let mut z = vec![T::from_f32(0.0); batch * h_w];
            let mut r = vec![T::from_f32(0.0); batch * h_w];
            gate.forward(pz, &hx, &mixes[t], &mut cache.scratch, &mut z, par);
            gate.forward(pr, &hx, &mixes[t], &mut cache.scratch, &mut r, par);
            z.iter_mut().for_each(|v| *v = sigmoid(*v));
            r.iter_mut().for_each(|v| *v = sigmoid(*v));
            let mut rhx = hx.clone();
            for (row, rr) in rhx.chunks_exact_mut(h_w + i_w).zip(r.chunks_exact(h_w)) {
                for (v, &g) in row[..h_w].iter_mut().zip(rr) {
                    *v *= g;
                }
            }
            let mut cand = vec![T::from_f32(0.0); batch * h_w];
            gate.forward(ph, &rhx, &mixes[t], &mut cache.scratch, &mut cand, par);
            cand.iter_mut().for_each(|v| *v = v.tanh());
            let one = T::from_f32(1.0);
            let next: Vec<T> = h
                .iter()
                .zip(&z)
                .zip(&cand)
                .map(|((&h, &z), &c)| (one - z) * h + z * c)
                .collect();
            cache.hx.push(hx);
            cache.z.push(z);
            cache.r.push(r);
            cache.rhx.push(rhx);
            cache.cand.push(cand);
            cache.h.push(next);
        }
    }

    /// Backpropagation through time over the last forward pass, whose phase mixes were
    /// `mixes`. `d_h[t]` is the loss gradient with respect to the hidden state after step `t`
    /// (from whatever reads it); parameter gradients are added to `want.params` (summed over
    /// steps, as in the paper); input gradients go to `want.inputs[t]` when asked for.
    pub fn backward<T: Scalar>(
        &self,
        params: &[T],
        mixes: &[PhaseMix],
        cache: &mut GruCache<T>,
        d_h: &[Vec<T>],
        want: SequenceGradients<'_, T>,
        par: Par,
    ) {
        let SequenceGradients {
            params: grads,
            inputs: mut d_xs,
        } = want;
        let (h_w, i_w, batch) = (self.hidden, self.inputs, cache.batch);
        let gate = self.gate();
        let [pz, pr, ph] = self.gates(params);
        let n = gate.param_len();
        let (gz, rest) = grads.split_at_mut(n);
        let (gr, gh) = rest.split_at_mut(n);
        let one = T::from_f32(1.0);
        let mut carry = vec![T::from_f32(0.0); batch * h_w];
        let mut d_in = vec![T::from_f32(0.0); batch * (h_w + i_w)];
        for t in (0..cache.z.len()).rev() {
            let dh: Vec<T> = carry.iter().zip(&d_h[t]).map(|(&a, &b)| a + b).collect();
            let (h, z, r, cand) = (&cache.h[t], &cache.z[t], &cache.r[t], &cache.cand[t]);
            // h' = (1 - z) h + z c
            let mut d_cand: Vec<T> = dh
                .iter()
                .zip(z)
                .zip(cand)
                .map(|((&d, &z), &c)| d * z * (one - c * c))
                .collect();
            let mut d_z: Vec<T> = dh
                .iter()
                .zip(h)
                .zip(cand)
                .zip(z)
                .map(|(((&d, &h), &c), &z)| d * (c - h) * z * (one - z))
                .collect();
            let mut d_h_prev: Vec<T> = dh.iter().zip(z).map(|(&d, &z)| d * (one - z)).collect();
            // Candidate gate, over [r h, x].
            let ones = vec![one; batch * h_w];
            let pass = ForwardPass {
                x: &cache.rhx[t],
                y: &ones,
                mix: &mixes[t],
            };
            let want = Gradients {
                params: Some(&mut *gh),
                inputs: Some((&mut d_in, 0)),
            };
            gate.backward(ph, pass, &mut d_cand, &mut cache.scratch, want, par);
            let mut d_r = vec![T::from_f32(0.0); batch * h_w];
            let mut d_x = vec![T::from_f32(0.0); batch * i_w];
            // The candidate read r * h: split its input gradient between r, h and x.
            for (s, row) in d_in.chunks_exact(h_w + i_w).enumerate() {
                let at = s * h_w..(s + 1) * h_w;
                let terms = d_r[at.clone()]
                    .iter_mut()
                    .zip(&mut d_h_prev[at.clone()])
                    .zip(&h[at.clone()])
                    .zip(&r[at]);
                for ((((dr, dh), &hv), &rv), &g) in terms.zip(&row[..h_w]) {
                    *dr = g * hv * rv * (one - rv);
                    *dh += g * rv;
                }
                d_x[s * i_w..(s + 1) * i_w].copy_from_slice(&row[h_w..]);
            }
            // Update and reset gates, over [h, x].
            for (p, g, d) in [(pz, &mut *gz, &mut d_z), (pr, &mut *gr, &mut d_r)] {
                let pass = ForwardPass {
                    x: &cache.hx[t],
                    y: &ones,
                    mix: &mixes[t],
                };
                let want = Gradients {
                    params: Some(g),
                    inputs: Some((&mut d_in, 0)),
                };
                gate.backward(p, pass, d, &mut cache.scratch, want, par);
                for s in 0..batch {
                    let row = &d_in[s * (h_w + i_w)..(s + 1) * (h_w + i_w)];
                    for (dp, &v) in d_h_prev[s * h_w..(s + 1) * h_w].iter_mut().zip(&row[..h_w]) {
                        *dp += v;
                    }
                    for (dx, &v) in d_x[s * i_w..(s + 1) * i_w].iter_mut().zip(&row[h_w..]) {
                        *dx += v;
                    }
                }
            }
            if let Some(d_xs) = d_xs.as_deref_mut() {
                d_xs[t] = d_x;
            }
            carry = d_h_prev;
        }
    }
}
