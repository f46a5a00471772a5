//! The multi-layer perceptron: a stack of dense layers over one flat parameter vector.

use faer::Par;
use phaserl_export::{Activation, Variant};
use phaserl_runtime::math::normalise;
use phaserl_runtime::math::phase_inputs;
use rand::Rng;

use super::{DenseShape, ForwardPass, Gradients, PhaseMix, Scalar};

/// Per-entry observation normalisation, `(x - mean) / std`, stored in the policy file.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ObsNorm {
    /// Means, one per observation entry.
    pub mean: Vec<f32>,
    /// Standard deviations (positive), one per observation entry.
    pub std: Vec<f32>,
}

/// A (phase-functioned) MLP. The phase enters as the variant says: not at all (`np`), as extra
/// inputs (`ip`, `ip-sincos`), or through every layer's spline (`phase`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Mlp<T> {
    variant: Variant,
    observation_dim: usize,
    norm: Option<ObsNorm>,
    layers: Vec<DenseShape>,
    params: Vec<T>,
}

/// What a forward pass keeps for the backward pass, and the scratch both reuse.
#[derive(Debug, Clone, Default)]
pub struct MlpCache<T> {
    batch: usize,
    /// Mix phase-functioned layers by phase group ([`PhaseMix::grouped`]).
    by_phase: bool,
    mix: Option<PhaseMix>,
    /// `acts[0]` is the staged input, `acts[l + 1]` the output of layer `l` (rows in the mix's
    /// order).
    acts: Vec<Vec<T>>,
    /// The outputs in batch order, when the mix reorders rows.
    outputs: Vec<T>,
    /// One per layer, kept from the forward to the backward pass.
    scratch: Vec<Vec<T>>,
    grad: Vec<T>,
    grad_next: Vec<T>,
    /// The input gradient in the mix's row order, when the mix reorders rows.
    sorted_d_in: Vec<T>,
}

impl<T: Scalar> MlpCache<T> {
    /// A cache whose passes mix phase-functioned layers by phase group when that is cheaper
    /// ([`PhaseMix::grouped`]): for batches labelled by a phase estimator, whose few phases
    /// repeat. The default mixes every sample's control points on its own.
    pub fn grouping_phases() -> Self {
        MlpCache {
            by_phase: true,
            ..Self::default()
        }
    }

    /// The outputs of the last forward pass.
    pub fn outputs(&self) -> &[T] {
        match self.mix.as_ref().and_then(PhaseMix::order) {
            Some(_) => &self.outputs,
            None => self.acts.last().map_or(&[], |v| v.as_slice()),
        }
    }

    /// The phase groups of the last forward pass, when it mixed by group.
    pub fn phase_groups(&self) -> Option<usize> {
        match &self.mix {
            Some(PhaseMix::Grouped { groups, .. }) => Some(groups.len()),
            _ => None,
        }
    }
}

/// Row `i` of `dst` is row `order[i]` of `src`.
fn gather_rows<T: Copy>(src: &[T], width: usize, order: &[usize], dst: &mut Vec<T>) {
    dst.clear();
    for &r in order {
        dst.extend_from_slice(&src[r * width..(r + 1) * width]);
    }
}

/// Row `order[i]` of `dst` is row `i` of `src`.
fn scatter_rows<T: Copy>(src: &[T], width: usize, order: &[usize], dst: &mut [T]) {
    for (row, &r) in src.chunks_exact(width).zip(order) {
        dst[r * width..(r + 1) * width].copy_from_slice(row);
    }
}

impl<T: Scalar> Mlp<T> {
    /// A randomly initialised network. `widths` are the observation width, the hidden widths and
    /// the output width; `activations` has one entry per layer.
    pub fn new(
        variant: Variant,
        widths: &[usize],
        activations: &[Activation],
        rng: &mut impl Rng,
    ) -> Result<Self, crate::Error> {
        if widths.len() < 2 || activations.len() != widths.len() - 1 || widths.contains(&0) {
            return Err(crate::Error::Usage(format!(
                "an architecture needs at least two non-zero widths and one activation per layer (got {widths:?})"
            )));
        }
        refuse_tables(variant)?;
        let control_points = variant.control_points();
        let mut layers = Vec::new();
        let mut inputs = widths[0] + variant.extra_inputs();
        for (&outputs, &activation) in widths[1..].iter().zip(activations) {
            layers.push(DenseShape {
                inputs,
                outputs,
                control_points,
                activation,
            });
            inputs = outputs;
        }
        let mut params = vec![T::from_f32(0.0); layers.iter().map(DenseShape::param_len).sum()];
        let mut at = 0;
        for l in &layers {
            l.init(rng, &mut params[at..at + l.param_len()]);
            at += l.param_len();
        }
        Ok(Mlp {
            variant,
            observation_dim: widths[0],
            norm: None,
            layers,
            params,
        })
    }

    /// A network from given layers and their parameters, laid out as in the policy file (an
    /// imported model's). The layers must chain from `observation_dim` plus the variant's
    /// extra inputs, and `params` must hold exactly their weights and biases.
    pub fn from_layers(
        variant: Variant,
        observation_dim: usize,
        layers: Vec<DenseShape>,
        params: Vec<T>,
    ) -> Result<Self, crate::Error> {
        refuse_tables(variant)?;
        let mut inputs = observation_dim + variant.extra_inputs();
        for (i, l) in layers.iter().enumerate() {
            if l.inputs != inputs || l.outputs == 0 || l.control_points != variant.control_points()
            {
                return Err(crate::Error::Mismatch(format!(
                    "layer {i} ({}x{}, {} weight sets) does not follow a {inputs}-wide input of a \
                     {} network",
                    l.outputs,
                    l.inputs,
                    l.control_points,
                    variant.name()
                )));
            }
            inputs = l.outputs;
        }
        let expected: usize = layers.iter().map(DenseShape::param_len).sum();
        if layers.is_empty() || params.len() != expected {
            return Err(crate::Error::Mismatch(format!(
                "{} layers need {expected} parameters, got {}",
                layers.len(),
                params.len()
            )));
        }
        Ok(Mlp {
            variant,
            observation_dim,
            norm: None,
            layers,
            params,
        })
    }

    /// Sets the observation normalisation.
    pub fn with_norm(mut self, norm: ObsNorm) -> Self {
        self.norm = Some(norm);
        self
    }

    /// The same network in another float type.
    pub fn cast<U: Scalar>(&self) -> Mlp<U> {
        Mlp {
            variant: self.variant,
            observation_dim: self.observation_dim,
            norm: self.norm.clone(),
            layers: self.layers.clone(),
            params: self
                .params
                .iter()
                .map(|&v| U::from_f64(v.to_f64()))
                .collect(),
        }
    }

    /// This plain network as a `variant` (phase-functioned) one whose every control point holds
    /// these weights: as the spline's weights sum to one, it computes this network at every
    /// phase. The start of fine-tuning.
    pub fn replicated(&self, variant: Variant) -> Result<Self, crate::Error> {
        Ok(Mlp {
            variant,
            observation_dim: self.observation_dim,
            norm: self.norm.clone(),
            layers: self
                .layers
                .iter()
                .map(|l| DenseShape {
                    control_points: variant.control_points(),
                    ..*l
                })
                .collect(),
            params: self.replicate_values(&self.params, variant)?,
        })
    }

    /// `values`, one per parameter of this plain network (the parameters themselves, or an
    /// optimiser's moments of them), laid out as [`Self::replicated`] lays out the `variant`
    /// network's parameters: each layer's weights once per control point, then its biases
    /// once per control point.
    pub fn replicate_values(&self, values: &[T], variant: Variant) -> Result<Vec<T>, crate::Error> {
        if self.variant != Variant::NoPhase || !matches!(variant, Variant::Functioned { .. }) {
            return Err(crate::Error::Usage(format!(
                "only a plain (np) network replicates into a phase one, not {} into {}",
                self.variant.name(),
                variant.name()
            )));
        }
        if values.len() != self.params.len() {
            return Err(crate::Error::Mismatch(format!(
                "{} values for a network of {} parameters",
                values.len(),
                self.params.len()
            )));
        }
        let k = variant.control_points();
        let mut out = Vec::with_capacity(values.len() * k);
        let mut at = 0;
        for l in &self.layers {
            let (w, b) = values[at..at + l.param_len()].split_at(l.weight_len());
            for part in [w, b] {
                for _ in 0..k {
                    out.extend_from_slice(part);
                }
            }
            at += l.param_len();
        }
        Ok(out)
    }

    /// How the phase enters the network.
    pub fn variant(&self) -> Variant {
        self.variant
    }

    /// The observation width (before phase inputs).
    pub fn observation_dim(&self) -> usize {
        self.observation_dim
    }

    /// The output width.
    pub fn output_dim(&self) -> usize {
        self.layers.last().map_or(0, |l| l.outputs)
    }

    /// The layers, input to output.
    pub fn layers(&self) -> &[DenseShape] {
        &self.layers
    }

    /// The observation normalisation, if any.
    pub fn norm(&self) -> Option<&ObsNorm> {
        self.norm.as_ref()
    }

    /// All parameters, in policy-file order.
    pub fn params(&self) -> &[T] {
        &self.params
    }

    /// All parameters, mutably.
    pub fn params_mut(&mut self) -> &mut [T] {
        &mut self.params
    }

    fn stage(
        &self,
        obs: &[f32],
        phases: &[f32],
        batch: usize,
        x: &mut Vec<T>,
    ) -> Result<(), crate::Error> {
        stage_inputs(
            self.variant,
            self.observation_dim,
            self.norm.as_ref(),
            obs,
            phases,
            batch,
            x,
        )
    }

    /// Forward pass over `batch` samples (`obs` row-major, one phase per sample); the outputs
    /// are in `cache.outputs()`.
    pub fn forward<'c>(
        &self,
        obs: &[f32],
        phases: &[f32],
        batch: usize,
        cache: &'c mut MlpCache<T>,
        par: Par,
    ) -> Result<&'c [T], crate::Error> {
        let k = self.variant.control_points();
        let mix = if cache.by_phase {
            PhaseMix::grouped(k, phases)?
        } else {
            PhaseMix::new(k, phases)?
        };
        cache.acts.resize_with(self.layers.len() + 1, Vec::new);
        cache.scratch.resize_with(self.layers.len(), Vec::new);
        let mut staged = std::mem::take(&mut cache.acts[0]);
        self.stage(obs, phases, batch, &mut staged)?;
        if let Some(order) = mix.order() {
            let width = staged.len() / batch.max(1);
            gather_rows(&staged, width, order, &mut cache.grad);
            std::mem::swap(&mut staged, &mut cache.grad);
        }
        cache.acts[0] = staged;
        let mut at = 0;
        for (l, layer) in self.layers.iter().enumerate() {
            let (done, rest) = cache.acts.split_at_mut(l + 1);
            let y = &mut rest[0];
            y.resize(batch * layer.outputs, T::from_f32(0.0));
            let p = &self.params[at..at + layer.param_len()];
            layer.forward(p, &done[l], &mix, &mut cache.scratch[l], y, par);
            at += layer.param_len();
        }
        if let (Some(order), Some(last)) = (mix.order(), cache.acts.last()) {
            cache.outputs.resize(last.len(), T::from_f32(0.0));
            scatter_rows(last, self.output_dim(), order, &mut cache.outputs);
        }
        cache.batch = batch;
        cache.mix = Some(mix);
        Ok(cache.outputs())
    }

    /// Backward pass for the last forward pass: adds the parameter gradients of the loss whose
    /// gradient with respect to the outputs is `d_out` to `grads` (when given); writes the gradient with
    /// respect to the staged inputs into `d_in` when asked for.
    pub fn backward(
        &self,
        cache: &mut MlpCache<T>,
        d_out: &[T],
        grads: Option<&mut [T]>,
        d_in: Option<&mut [T]>,
        par: Par,
    ) {
        self.backward_from(cache, d_out, grads, d_in, 0, par);
    }

    /// The gradient with respect to the staged inputs `from..` only (`d_in` is
    /// `batch x (inputs - from)`), and no parameter gradients: what DDPG's actor step needs of
    /// the critic's head, whose last inputs are the action.
    pub fn input_gradient_from(
        &self,
        cache: &mut MlpCache<T>,
        d_out: &[T],
        from: usize,
        d_in: &mut [T],
        par: Par,
    ) {
        self.backward_from(cache, d_out, None, Some(d_in), from, par);
    }

    fn backward_from(
        &self,
        cache: &mut MlpCache<T>,
        d_out: &[T],
        mut grads: Option<&mut [T]>,
        d_in: Option<&mut [T]>,
        from: usize,
        par: Par,
    ) {
        let batch = cache.batch;
        let Some(mix) = cache.mix.take() else { return };
        let mut grad = std::mem::take(&mut cache.grad);
        let mut grad_next = std::mem::take(&mut cache.grad_next);
        match mix.order() {
            Some(order) => gather_rows(d_out, self.output_dim(), order, &mut grad),
            None => {
                grad.clear();
                grad.extend_from_slice(d_out);
            }
        }
        let mut at = self.params.len();
        // A reordered batch's input gradient is computed in its order, then put back.
        let mut sorted_d_in = std::mem::take(&mut cache.sorted_d_in);
        let mut d_in = d_in;
        if let (Some(d), Some(_)) = (&d_in, mix.order()) {
            sorted_d_in.resize(d.len(), T::from_f32(0.0));
        }
        for (l, layer) in self.layers.iter().enumerate().rev() {
            at -= layer.param_len();
            let range = at..at + layer.param_len();
            let dx = if l > 0 {
                grad_next.resize(batch * layer.inputs, T::from_f32(0.0));
                Some(grad_next.as_mut_slice())
            } else if mix.order().is_some() {
                d_in.is_some().then_some(sorted_d_in.as_mut_slice())
            } else {
                d_in.take()
            };
            let pass = ForwardPass {
                x: &cache.acts[l],
                y: &cache.acts[l + 1],
                mix: &mix,
            };
            let want = Gradients {
                params: grads.as_deref_mut().map(|g| &mut g[range.clone()]),
                inputs: dx.map(|d| (d, if l == 0 { from } else { 0 })),
            };
            let p = &self.params[range];
            layer.backward(p, pass, &mut grad, &mut cache.scratch[l], want, par);
            std::mem::swap(&mut grad, &mut grad_next);
        }
        if let (Some(order), Some(d)) = (mix.order(), d_in) {
            let width = self.layers.first().map_or(0, |l| l.inputs) - from;
            scatter_rows(&sorted_d_in, width, order, d);
        }
        cache.grad = grad;
        cache.grad_next = grad_next;
        cache.sorted_d_in = sorted_d_in;
        cache.mix = Some(mix);
    }
}

/// Writes a batch's network inputs into `x`: each observation (normalised when `norm` is
/// given, with the runtime's formula), then the variant's phase inputs (the runtime's too).
pub(crate) fn stage_inputs<T: Scalar>(
    variant: Variant,
    od: usize,
    norm: Option<&ObsNorm>,
    obs: &[f32],
    phases: &[f32],
    batch: usize,
    x: &mut Vec<T>,
) -> Result<(), crate::Error> {
    if obs.len() != batch * od || phases.len() != batch {
        return Err(crate::Error::Mismatch(format!(
            "batch of {batch}: expected {} observation values and {batch} phases, got {} and {}",
            batch * od,
            obs.len(),
            phases.len()
        )));
    }
    x.clear();
    x.reserve(batch * (od + variant.extra_inputs()));
    for (o, &p) in obs.chunks_exact(od).zip(phases) {
        match norm {
            Some(n) => x.extend(
                o.iter()
                    .zip(n.mean.iter().zip(&n.std))
                    .map(|(&v, (&m, &s))| T::from_f32(normalise(v, m, s))),
            ),
            None => x.extend(o.iter().map(|&v| T::from_f32(v))),
        }
        let (extra, n) = phase_inputs(variant, p)?;
        x.extend(extra[..n].iter().map(|&v| T::from_f32(v)));
    }
    Ok(())
}

/// Phase tables are made from a trained `phase` network by `phaserl export`, never trained.
pub(crate) fn refuse_tables(variant: Variant) -> Result<(), crate::Error> {
    match variant {
        Variant::Table { .. } => Err(crate::Error::Usage(
            "a phase-table network is made from a trained phase network, not trained".into(),
        )),
        _ => Ok(()),
    }
}
