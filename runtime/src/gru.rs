//! The (phase-functioned) GRU step of the paper's equation 4, over a caller-owned hidden state.
//!
//! `z = sigma(W_z [h, x] + b_z)`, `r = sigma(W_r [h, x] + b_r)`,
//! `h~ = tanh(W_h [r * h, x] + b_h)`, `h' = (1 - z) * h + z * h~`. Each gate is a dense layer
//! over the joined vector, so it reads its weights and mixes its control points exactly as
//! [`DenseWeights`] does.

use phaserl_export::Activation;

use crate::layers::DenseWeights;
use crate::phase::ControlPoints;

/// The `[f32; H]` hidden state of a recurrent policy, owned by the caller (a `static`, the stack).
#[derive(Debug, Clone)]
pub struct RecurrentState<const H: usize> {
    pub(crate) values: [f32; H],
}

impl<const H: usize> RecurrentState<H> {
    /// A zero state; `const`, so it can initialise a `static`.
    pub const fn new() -> Self {
        RecurrentState { values: [0.0; H] }
    }

    /// Back to zero, as at an episode's start.
    pub fn reset(&mut self) {
        self.values = [0.0; H];
    }

    /// The hidden values.
    pub fn values(&self) -> &[f32] {
        &self.values
    }
}

impl<const H: usize> Default for RecurrentState<H> {
    fn default() -> Self {
        Self::new()
    }
}

/// A GRU layer's three gates as stored in a policy file.
#[derive(Debug, Clone, Copy)]
pub(crate) struct GruWeights<'a> {
    /// Update gate (sigmoid).
    pub(crate) z: DenseWeights<'a>,
    /// Reset gate (sigmoid).
    pub(crate) r: DenseWeights<'a>,
    /// Candidate (tanh).
    pub(crate) h: DenseWeights<'a>,
    /// Input width.
    pub(crate) inputs: usize,
    /// Hidden width.
    pub(crate) hidden: usize,
}

/// One gate; whether its pre-activations were finite.
fn gate(w: &DenseWeights<'_>, cps: Option<&ControlPoints>, x: &[f32], y: &mut [f32]) -> bool {
    match cps {
        Some(c) => w.forward_phase(c, x, y),
        None => w.forward(x, y),
    }
}

impl GruWeights<'_> {
    /// The gates' activations, as the file does not store them.
    pub const GATES: [Activation; 3] = [Activation::Sigmoid, Activation::Sigmoid, Activation::Tanh];

    /// One step: reads `x`, updates `state[..hidden]`, and leaves the new hidden state in
    /// `out[..hidden]`; returns whether every gate's pre-activations were finite (the state is
    /// not to be trusted otherwise). `out` must hold `3 hidden + inputs` values and `spare`
    /// `hidden`, as the network's workspace check guarantees.
    #[must_use]
    pub(crate) fn step(
        &self,
        cps: Option<&ControlPoints>,
        x: &[f32],
        state: &mut [f32],
        out: &mut [f32],
        spare: &mut [f32],
    ) -> bool {
        let (hw, iw) = (self.hidden, self.inputs);
        let (joined, rest) = out.split_at_mut(hw + iw);
        joined[..hw].copy_from_slice(&state[..hw]);
        joined[hw..].copy_from_slice(&x[..iw]);
        let (z, rest) = rest.split_at_mut(hw);
        let r = &mut rest[..hw];
        let mut finite = gate(&self.z, cps, joined, z);
        finite &= gate(&self.r, cps, joined, r);
        for (v, &g) in joined[..hw].iter_mut().zip(r.iter()) {
            *v *= g;
        }
        let cand = &mut spare[..hw];
        finite &= gate(&self.h, cps, joined, cand);
        for ((h, &z), &c) in state[..hw].iter_mut().zip(z.iter()).zip(cand.iter()) {
            *h = (1.0 - z) * *h + z * c;
        }
        out[..hw].copy_from_slice(&state[..hw]);
        finite
    }
}
