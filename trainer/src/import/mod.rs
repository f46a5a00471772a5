//! Policies trained elsewhere, as policy files: feed-forward graphs from ONNX ([`from_onnx`])
//! and Stable-Baselines3 models ([`from_sb3`]). Both readers end in an [`ImportedMlp`], which
//! becomes a plain (`np`) policy through the same encoder as a trained network, so an imported
//! policy is checked, stored, quantized and run exactly as one of ours.
//!
//! Nothing here executes what it reads: the ONNX graph is matched against the few operators a
//! feed-forward policy uses, and the pickles inside an SB3 model are decoded into plain values
//! without importing or calling anything (the private `pickle` module).

mod onnx;
mod pickle;
mod sb3;

use phaserl_export::{Activation, Head, Provenance, Variant};

use crate::files::policy_file::{self, PolicyMeta, TRAINER_VERSION};
use crate::nn::{DenseShape, Mlp, ObsNorm};
use crate::{Error, Result};

pub use onnx::from_onnx;
pub use sb3::{Sb3Options, from_sb3};

/// One dense layer read from another framework, in the policy file's layout.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportedLayer {
    /// Input width.
    pub inputs: usize,
    /// Output width.
    pub outputs: usize,
    /// `outputs x inputs`, row-major: the weight from input `i` to output `o` is at
    /// `o * inputs + i` (PyTorch's `Linear.weight` layout).
    pub weights: Vec<f32>,
    /// One per output.
    pub bias: Vec<f32>,
    /// Non-linearity on the outputs.
    pub activation: Activation,
}

/// A plain MLP policy read from another framework, ready to encode.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportedMlp {
    /// Per-entry input normalisation `(x - mean) / std`, if the source had one.
    pub norm: Option<ObsNorm>,
    /// The layers, input to output.
    pub layers: Vec<ImportedLayer>,
    /// What the outputs mean.
    pub head: Head,
    /// An actor's action bounds, one pair per action dimension.
    pub bounds: Option<ActionBounds>,
    /// What the weights came from, e.g. `onnx` or `sb3-td3`: the file's provenance.
    pub source: &'static str,
}

/// An actor's lower and upper action bounds.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionBounds {
    /// Lower bounds, one per action dimension.
    pub low: Vec<f32>,
    /// Upper bounds, one per action dimension.
    pub high: Vec<f32>,
}

impl ActionBounds {
    /// Bounds for `dims` actions from command-line values: one value for every dimension, or
    /// one per dimension; `[-1, 1]` where none is given. Each pair must be finite with
    /// `low <= high`.
    pub fn from_values(low: &[f32], high: &[f32], dims: usize) -> Result<Self> {
        let expand = |v: &[f32], default: f32, flag: &str| -> Result<Vec<f32>> {
            match v.len() {
                0 => Ok(vec![default; dims]),
                1 => Ok(vec![v[0]; dims]),
                n if n == dims => Ok(v.to_vec()),
                n => Err(Error::Usage(format!(
                    "{flag} has {n} values: give one, or one per action dimension ({dims})"
                ))),
            }
        };
        let bounds = ActionBounds {
            low: expand(low, -1.0, "--action-low")?,
            high: expand(high, 1.0, "--action-high")?,
        };
        bounds.check()?;
        Ok(bounds)
    }

    fn check(&self) -> Result<()> {
        for (i, (&l, &h)) in self.low.iter().zip(&self.high).enumerate() {
            if !(l.is_finite() && h.is_finite() && l <= h) {
                return Err(Error::Usage(format!(
                    "action dimension {i}: bounds [{l}, {h}] must be finite with low <= high"
                )));
            }
        }
        Ok(())
    }
}

impl ImportedMlp {
    /// The observation width the policy takes.
    pub fn observation_dim(&self) -> usize {
        self.layers.first().map_or(0, |l| l.inputs)
    }

    /// The number of outputs: actions of a Q head, action dimensions of an actor.
    pub fn outputs(&self) -> usize {
        self.layers.last().map_or(0, |l| l.outputs)
    }

    /// The policy-file bytes: a plain (`np`) policy with f32 weights. The layers must chain,
    /// an actor must end in `tanh` and carry one bound pair per output, and the file format's
    /// own limits apply (each refused with a typed error).
    pub fn encode(&self) -> Result<Vec<u8>> {
        let mismatch = |what: String| Err(Error::Mismatch(what));
        if self.layers.is_empty() {
            return mismatch("an imported policy needs at least one layer".into());
        }
        for (i, pair) in self.layers.windows(2).enumerate() {
            if pair[0].outputs != pair[1].inputs {
                return mismatch(format!(
                    "layer {i} has {} outputs but layer {} takes {} inputs",
                    pair[0].outputs,
                    i + 1,
                    pair[1].inputs
                ));
            }
        }
        let outputs = self.outputs();
        match (&self.head, &self.bounds) {
            (Head::Actor, Some(b)) => {
                if self.layers[self.layers.len() - 1].activation != Activation::Tanh {
                    return mismatch(
                        "an actor must end in tanh: the runtime maps [-1, 1] onto the bounds"
                            .into(),
                    );
                }
                if b.low.len() != outputs || b.high.len() != outputs {
                    return mismatch(format!(
                        "{} action bounds for an actor with {outputs} outputs",
                        b.low.len()
                    ));
                }
                b.check()?;
            }
            (Head::Actor, None) => return mismatch("an actor needs action bounds".into()),
            (Head::QValues, Some(_)) => {
                return mismatch("a Q policy has no action bounds".into());
            }
            (Head::QValues, None) => {}
        }
        let mut shapes = Vec::with_capacity(self.layers.len());
        let mut params = Vec::new();
        for l in &self.layers {
            if l.weights.len() != l.inputs * l.outputs || l.bias.len() != l.outputs {
                return mismatch(format!(
                    "a {}x{} layer with {} weights and {} biases",
                    l.outputs,
                    l.inputs,
                    l.weights.len(),
                    l.bias.len()
                ));
            }
            shapes.push(DenseShape {
                inputs: l.inputs,
                outputs: l.outputs,
                control_points: 1,
                activation: l.activation,
            });
            params.extend_from_slice(&l.weights);
            params.extend_from_slice(&l.bias);
        }
        let mut mlp = Mlp::from_layers(Variant::NoPhase, self.observation_dim(), shapes, params)?;
        if let Some(n) = &self.norm {
            mlp = mlp.with_norm(n.clone());
        }
        let meta = PolicyMeta {
            head: self.head,
            action_bounds: self
                .bounds
                .as_ref()
                .map(|b| (b.low.as_slice(), b.high.as_slice())),
            estimator: None,
            provenance: Provenance {
                environment: "none",
                algorithm: self.source,
                seed: 0,
                training_steps: 0,
                trainer_version: TRAINER_VERSION,
            },
        };
        policy_file::encode(&mlp, &meta)
    }
}

/// The error for a model that cannot be imported: the file and one line saying why.
fn refuse(path: &std::path::Path, what: impl Into<String>) -> Error {
    Error::Import {
        path: path.display().to_string(),
        what: what.into(),
    }
}
