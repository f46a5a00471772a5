//! `phaserl import-sb3`: a Stable-Baselines3 TD3, DDPG, SAC or DQN policy as a policy file.

use std::path::PathBuf;

use crate::Result;
use crate::cli::args::ActivationArg;
use crate::cli::output::{check_output, report_import};
use crate::files::policy_file;
use crate::import::Sb3Options;

#[derive(clap::Args, Debug)]
pub(super) struct ImportSb3Args {
    /// The model: the .zip that `model.save` writes, or the policy's state dict saved as
    /// .safetensors (`safetensors.torch.save_file(model.policy.state_dict(), PATH)`).
    pub(super) model: PathBuf,
    /// The VecNormalize statistics (`VecNormalize.save`), which become the input normalisation.
    #[arg(long, value_name = "PKL")]
    pub(super) vecnormalize: Option<PathBuf>,
    /// An actor's lower action bound: one value, or one per dimension (comma-separated).
    /// Default: the .zip's action space; -1 for a state dict.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub(super) action_low: Vec<f32>,
    /// An actor's upper action bound, as --action-low (default: the action space, or 1).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub(super) action_high: Vec<f32>,
    /// The hidden layers' activation, for a state dict (default: the .zip's policy_kwargs, or
    /// SB3's ReLU).
    #[arg(long, value_enum)]
    pub(super) activation: Option<ActivationArg>,
    /// Where to write the policy.
    #[arg(long)]
    pub(super) out: PathBuf,
}

pub(super) fn import_sb3(a: ImportSb3Args) -> Result<()> {
    let mut inputs = vec![a.model.as_path()];
    inputs.extend(a.vecnormalize.as_deref());
    check_output("--out", &a.out, &inputs)?;
    let options = Sb3Options {
        vecnormalize: a.vecnormalize.clone(),
        action_low: a.action_low,
        action_high: a.action_high,
        activation: a.activation.map(Into::into),
    };
    let mlp = crate::import::from_sb3(&a.model, &options)?;
    let bytes = mlp.encode()?;
    policy_file::write_atomic(&a.out, &bytes)?;
    report_import(&a.model, &mlp, &a.out, bytes.len());
    if mlp.norm.is_some() {
        outln!(
            "  note: VecNormalize also clips normalised entries at clip_obs (10 by default); the \
             policy does not, so the two agree while |x - mean| / std stays below it"
        );
    }
    Ok(())
}
