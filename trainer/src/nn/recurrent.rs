//! The recurrent Q-network of Phase-DRQN: a (phase-functioned) GRU as the first hidden layer,
//! then dense layers, one flat parameter vector in policy-file order (GRU gates, then the dense
//! layers). It sees one observation per step; the phase enters as the variant says, every step.

use faer::Par;
use phaserl_export::{Activation, Variant};
use rand::Rng;

use super::mlp::stage_inputs;
use super::{
    DenseShape, ForwardPass, Gradients, GruCache, GruShape, PhaseMix, Scalar, SequenceGradients,
};

/// A GRU, then dense layers.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RecurrentNet<T> {
    variant: Variant,
    observation_dim: usize,
    gru: GruShape,
    head: Vec<DenseShape>,
    params: Vec<T>,
}

impl<T: Scalar> RecurrentNet<T> {
    /// A random network: `observation_dim` inputs, a GRU of `hidden` units, then dense layers of
    /// `widths` with `activations`.
    pub fn new(
        variant: Variant,
        observation_dim: usize,
        hidden: usize,
        widths: &[usize],
        activations: &[Activation],
        rng: &mut impl Rng,
    ) -> Result<Self, crate::Error> {
        if observation_dim == 0
            || hidden == 0
            || widths.is_empty()
            || widths.contains(&0)
            || widths.len() != activations.len()
        {
            return Err(crate::Error::Usage(
                "a recurrent network needs non-zero widths and one activation per dense layer"
                    .into(),
            ));
        }
        super::mlp::refuse_tables(variant)?;
        let control_points = variant.control_points();
        let gru = GruShape {
            inputs: observation_dim + variant.extra_inputs(),
            hidden,
            control_points,
        };
        let mut head = Vec::new();
        let mut inputs = hidden;
        for (&outputs, &activation) in widths.iter().zip(activations) {
            head.push(DenseShape {
                inputs,
                outputs,
                control_points,
                activation,
            });
            inputs = outputs;
        }
        let mut params = vec![
            T::from_f32(0.0);
            gru.param_len()
                + head.iter().map(DenseShape::param_len).sum::<usize>()
        ];
        gru.init(rng, &mut params[..gru.param_len()]);
        let mut at = gru.param_len();
        for l in &head {
            l.init(rng, &mut params[at..at + l.param_len()]);
            at += l.param_len();
        }
        Ok(RecurrentNet {
            variant,
            observation_dim,
            gru,
            head,
            params,
        })
    }

    /// How the phase enters.
    pub fn variant(&self) -> Variant {
        self.variant
    }

    /// Observation width.
    pub fn observation_dim(&self) -> usize {
        self.observation_dim
    }

    /// The GRU layer.
    pub fn gru(&self) -> GruShape {
        self.gru
    }

    /// The dense layers after the GRU.
    pub fn head(&self) -> &[DenseShape] {
        &self.head
    }

    /// Output width.
    pub fn output_dim(&self) -> usize {
        self.head.last().map_or(0, |l| l.outputs)
    }

    /// All parameters, in policy-file order.
    pub fn params(&self) -> &[T] {
        &self.params
    }

    /// The outputs at every step of `batch` sequences from a zero hidden state: `obs[t]` is
    /// step `t`'s observations (`batch x obs`), `phases[t]` its phases.
    pub fn forward_sequence(
        &self,
        obs: &[Vec<f32>],
        phases: &[Vec<f32>],
        batch: usize,
        par: Par,
    ) -> Result<Vec<Vec<T>>, crate::Error> {
        let mut cache = RecurrentCache::default();
        self.forward_cached(obs, phases, batch, &mut cache, par)?;
        Ok(cache.outputs().to_vec())
    }

    /// [`forward_sequence`](Self::forward_sequence), keeping what backpropagation through time
    /// needs in `cache`; the outputs are `cache.outputs()`.
    pub fn forward_cached(
        &self,
        obs: &[Vec<f32>],
        phases: &[Vec<f32>],
        batch: usize,
        cache: &mut RecurrentCache<T>,
        par: Par,
    ) -> Result<(), crate::Error> {
        self.forward_from(None, obs, phases, batch, cache, par)
    }

    /// [`forward_cached`](Self::forward_cached) from the GRU state `start` (`batch x hidden`)
    /// instead of zero; the state after the last step is `cache.last_hidden()`.
    pub fn forward_from(
        &self,
        start: Option<&[T]>,
        obs: &[Vec<f32>],
        phases: &[Vec<f32>],
        batch: usize,
        cache: &mut RecurrentCache<T>,
        par: Par,
    ) -> Result<(), crate::Error> {
        let cps = self.variant.control_points();
        let mut xs = Vec::with_capacity(obs.len());
        cache.mixes.clear();
        for (o, p) in obs.iter().zip(phases) {
            let mut x = Vec::new();
            stage_inputs(
                self.variant,
                self.observation_dim,
                None,
                o,
                p,
                batch,
                &mut x,
            )?;
            xs.push(x);
            cache.mixes.push(PhaseMix::new(cps, p)?);
        }
        let g = self.gru.param_len();
        self.gru.forward_from(
            &self.params[..g],
            start,
            &xs,
            &cache.mixes,
            &mut cache.gru,
            par,
        );
        cache.acts.clear();
        for (t, mix) in cache.mixes.iter().enumerate() {
            // acts[t][0] is the GRU's hidden state, acts[t][l + 1] dense layer l's output.
            let mut acts = vec![cache.gru.hidden(t).to_vec()];
            let mut at = g;
            for l in &self.head {
                let mut y = vec![T::from_f32(0.0); batch * l.outputs];
                l.forward(
                    &self.params[at..at + l.param_len()],
                    &acts[acts.len() - 1],
                    mix,
                    &mut cache.scratch,
                    &mut y,
                    par,
                );
                at += l.param_len();
                acts.push(y);
            }
            cache.acts.push(acts);
        }
        cache.outputs = cache.acts.iter().map(|a| a[a.len() - 1].clone()).collect();
        Ok(())
    }

    /// Backpropagation through time for the last [`forward_cached`](Self::forward_cached):
    /// `d_out[t]` is the loss gradient with respect to step `t`'s outputs; parameter gradients,
    /// summed over steps, are added to `grads`.
    pub fn backward(
        &self,
        cache: &mut RecurrentCache<T>,
        d_out: &[Vec<T>],
        grads: &mut [T],
        par: Par,
    ) {
        let g = self.gru.param_len();
        let (g_gru, g_head) = grads.split_at_mut(g);
        let mut d_hidden = Vec::with_capacity(d_out.len());
        for (t, d) in d_out.iter().enumerate() {
            let mut grad = d.clone();
            let mut at = self.params.len() - g;
            for (l, layer) in self.head.iter().enumerate().rev() {
                at -= layer.param_len();
                let mut dx = vec![T::from_f32(0.0); grad.len() / layer.outputs * layer.inputs];
                let p = &self.params[g + at..g + at + layer.param_len()];
                let (x, y) = (&cache.acts[t][l], &cache.acts[t][l + 1]);
                let pass = ForwardPass {
                    x,
                    y,
                    mix: &cache.mixes[t],
                };
                let want = Gradients {
                    params: Some(&mut g_head[at..at + layer.param_len()]),
                    inputs: Some((&mut dx, 0)),
                };
                layer.backward(p, pass, &mut grad, &mut cache.scratch, want, par);
                grad = dx;
            }
            d_hidden.push(grad);
        }
        self.gru.backward(
            &self.params[..g],
            &cache.mixes,
            &mut cache.gru,
            &d_hidden,
            SequenceGradients {
                params: g_gru,
                inputs: None,
            },
            par,
        );
    }

    /// All parameters, mutably.
    pub fn params_mut(&mut self) -> &mut [T] {
        &mut self.params
    }
}

/// What a sequence forward pass keeps for backpropagation through time.
#[derive(Debug, Clone, Default)]
pub struct RecurrentCache<T> {
    gru: GruCache<T>,
    mixes: Vec<PhaseMix>,
    acts: Vec<Vec<Vec<T>>>,
    outputs: Vec<Vec<T>>,
    scratch: Vec<T>,
}

impl<T> RecurrentCache<T> {
    /// The outputs of every step of the last forward pass.
    pub fn outputs(&self) -> &[Vec<T>] {
        &self.outputs
    }

    /// The GRU's hidden state after the last step of the last forward pass.
    pub fn last_hidden(&self) -> &[T] {
        self.acts.last().map_or(&[], |a| &a[0])
    }
}
