//! `phaserl import`: a model from another framework, by its kind: an ONNX graph (`.onnx`, as
//! `import-onnx`) or a Stable-Baselines3 model (its `.zip`, or a `.safetensors` state dict, as
//! `import-sb3`).

use std::path::PathBuf;

use crate::cli::args::{ActivationArg, HeadArg};
use crate::cli::import_onnx::{ImportOnnxArgs, import_onnx};
use crate::cli::import_sb3::{ImportSb3Args, import_sb3};
use crate::{Error, Result};

#[derive(clap::Args, Debug)]
pub(super) struct ImportArgs {
    /// The model: MODEL.onnx, an SB3 MODEL.zip, or a STATE.safetensors state dict.
    model: PathBuf,
    /// ONNX: what the outputs mean (default: actor if the graph ends in Tanh, q otherwise).
    #[arg(long, value_enum)]
    head: Option<HeadArg>,
    /// An actor's lower action bound: one value, or one per dimension (comma-separated).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    action_low: Vec<f32>,
    /// An actor's upper action bound, as --action-low.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    action_high: Vec<f32>,
    /// SB3: the VecNormalize statistics (`VecNormalize.save`).
    #[arg(long, value_name = "PKL")]
    vecnormalize: Option<PathBuf>,
    /// SB3 state dict: the hidden layers' activation.
    #[arg(long, value_enum)]
    activation: Option<ActivationArg>,
    /// Where to write the policy.
    #[arg(long)]
    out: PathBuf,
}

pub(super) fn import(a: ImportArgs) -> Result<()> {
    let onnx = a
        .model
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("onnx"));
    if onnx {
        if a.vecnormalize.is_some() || a.activation.is_some() {
            return Err(Error::Usage(
                "--vecnormalize and --activation are a Stable-Baselines3 model's; an ONNX graph \
                 carries its own normalisation and activations"
                    .into(),
            ));
        }
        import_onnx(ImportOnnxArgs {
            model: a.model,
            head: a.head,
            action_low: a.action_low,
            action_high: a.action_high,
            out: a.out,
        })
    } else {
        if a.head.is_some() {
            return Err(Error::Usage(
                "--head is an ONNX graph's; a Stable-Baselines3 model's head follows from its \
                 algorithm"
                    .into(),
            ));
        }
        import_sb3(ImportSb3Args {
            model: a.model,
            vecnormalize: a.vecnormalize,
            action_low: a.action_low,
            action_high: a.action_high,
            activation: a.activation,
            out: a.out,
        })
    }
}
