//! `phaserl.from_onnx` and `phaserl.from_sb3`: the trainer's importers, returning a loaded
//! [`Policy`] (save it with `Policy.save`).

use std::path::PathBuf;

use pyo3::prelude::*;

use crate::errors;
use crate::policy::Policy;

/// One bound for every dimension, or one per dimension.
#[derive(FromPyObject)]
pub enum Bounds {
    One(f32),
    Each(Vec<f32>),
}

fn bounds(b: Option<Bounds>) -> Vec<f32> {
    match b {
        None => Vec::new(),
        Some(Bounds::One(v)) => vec![v],
        Some(Bounds::Each(v)) => v,
    }
}

fn loaded(mlp: phaserl_trainer::import::ImportedMlp) -> PyResult<Policy> {
    Policy::from_owned(mlp.encode().map_err(errors::trainer)?)
}

/// Imports a feed-forward ONNX graph (Gemm or MatMul + Add layers with Relu, Tanh, Sigmoid or
/// Identity, and optional Sub/Div of the input) as a plain policy. `head` is "q" or "actor"
/// (default: actor if the graph ends in Tanh); an actor's bounds are one value or one per
/// dimension (default -1 and 1).
#[pyfunction]
#[pyo3(signature = (path, *, head=None, action_low=None, action_high=None))]
pub fn from_onnx(
    path: PathBuf,
    head: Option<&str>,
    action_low: Option<Bounds>,
    action_high: Option<Bounds>,
) -> PyResult<Policy> {
    let head = match head {
        None => None,
        Some("q") => Some(phaserl_export::Head::QValues),
        Some("actor") => Some(phaserl_export::Head::Actor),
        Some(other) => {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "head must be 'q' or 'actor', not {other:?}"
            )));
        }
    };
    let mlp =
        phaserl_trainer::import::from_onnx(&path, head, &bounds(action_low), &bounds(action_high))
            .map_err(errors::trainer)?;
    loaded(mlp)
}

/// Imports a Stable-Baselines3 TD3, DDPG, SAC or DQN policy from the `.zip` that `model.save`
/// writes, or from its state dict saved as `.safetensors`. `vecnormalize` is the path
/// `VecNormalize.save` wrote; its observation statistics become the input normalisation.
/// `activation` ("relu", "tanh", "sigmoid" or "linear") names a state dict's hidden activation.
#[pyfunction]
#[pyo3(signature = (path, *, vecnormalize=None, action_low=None, action_high=None, activation=None))]
pub fn from_sb3(
    path: PathBuf,
    vecnormalize: Option<PathBuf>,
    action_low: Option<Bounds>,
    action_high: Option<Bounds>,
    activation: Option<&str>,
) -> PyResult<Policy> {
    use phaserl_export::Activation;
    let activation = match activation {
        None => None,
        Some("relu") => Some(Activation::Relu),
        Some("tanh") => Some(Activation::Tanh),
        Some("sigmoid") => Some(Activation::Sigmoid),
        Some("linear") => Some(Activation::Linear),
        Some(other) => {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "activation must be 'relu', 'tanh', 'sigmoid' or 'linear', not {other:?}"
            )));
        }
    };
    let options = phaserl_trainer::import::Sb3Options {
        vecnormalize,
        action_low: bounds(action_low),
        action_high: bounds(action_high),
        activation,
    };
    let mlp = phaserl_trainer::import::from_sb3(&path, &options).map_err(errors::trainer)?;
    loaded(mlp)
}
