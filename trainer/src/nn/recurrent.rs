//! The recurrent Q-network of Phase-DRQN: a (phase-functioned) GRU as the first hidden layer,
//! then dense layers, one flat parameter vector in policy-file order (GRU gates, then the dense
//! layers). It sees one observation per step; the phase enters as the variant says, every step.

use faer::Par;
use phaserl_export::{Activation, Variant};
use rand::Rng;

use super::mlp::stage_inputs;
use super::{DenseShape, GruCache, GruShape, PhaseMix, Scalar};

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
        let cps = self.variant.control_points();
        let mut xs = Vec::with_capacity(obs.len());
        let mut mixes = Vec::with_capacity(obs.len());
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
            mixes.push(PhaseMix::new(cps, p)?);
        }
        let mut cache = GruCache::default();
        let g = self.gru.param_len();
        self.gru
            .forward(&self.params[..g], &xs, &mixes, batch, &mut cache, par);
        let mut outputs = Vec::with_capacity(obs.len());
        let mut scratch = Vec::new();
        for (t, mix) in mixes.iter().enumerate() {
            let mut x = cache.hidden(t).to_vec();
            let mut at = g;
            for l in &self.head {
                let mut y = vec![T::from_f32(0.0); batch * l.outputs];
                l.forward(
                    &self.params[at..at + l.param_len()],
                    &x,
                    mix,
                    &mut scratch,
                    &mut y,
                    par,
                );
                at += l.param_len();
                x = y;
            }
            outputs.push(x);
        }
        Ok(outputs)
    }
}
