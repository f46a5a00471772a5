//! `phaserl init`: a randomly initialised policy, a dry run for firmware.

use std::path::PathBuf;

use phaserl_export::{Activation, Head, Provenance};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;

use crate::cli::args::{ActivationArg, HeadArg, VariantArg, parse_estimator, variant_of};
use crate::files::policy_file::{PolicyMeta, TRAINER_VERSION};
use crate::nn::{Mlp, RecurrentNet};
use crate::{Error, Result, files::policy_file};

#[derive(clap::Args, Debug)]
pub(super) struct InitArgs {
    /// Layer widths: observation, hidden..., output (e.g. 30,8,8,5).
    #[arg(long, value_delimiter = ',', required = true)]
    arch: Vec<usize>,
    /// How the phase enters the network.
    #[arg(long, value_enum, default_value = "phase")]
    variant: VariantArg,
    /// Control points of a `phase` network (default 4).
    #[arg(long)]
    k: Option<usize>,
    /// Seed of the initialisation.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// What the outputs mean.
    #[arg(long, value_enum, default_value = "q")]
    head: HeadArg,
    /// Activation of the hidden layers.
    #[arg(long, value_enum, default_value = "relu")]
    hidden_activation: ActivationArg,
    /// Lower action bound of an actor, for every action dimension (default -1).
    #[arg(long, allow_hyphen_values = true)]
    action_low: Option<f32>,
    /// Upper action bound of an actor (default 1).
    #[arg(long, allow_hyphen_values = true)]
    action_high: Option<f32>,
    /// A phase estimator for the device, `HEIGHT,VELOCITY,N,LOW,HIGH`: the observation entries
    /// of height and vertical velocity, the number of phases and the two height thresholds.
    #[arg(long, value_name = "H,V,N,LOW,HIGH")]
    estimator: Option<String>,
    /// Make the first hidden layer a GRU (a recurrent policy, as Phase-DRQN's).
    #[arg(long)]
    recurrent: bool,
    /// Where to write the policy.
    #[arg(long)]
    out: PathBuf,
}

pub(super) fn init(a: InitArgs) -> Result<()> {
    let variant = variant_of(a.variant, a.k)?;
    if a.arch.len() < 2 {
        return Err(Error::Usage(
            "--arch needs at least an input and an output width".into(),
        ));
    }
    let (head, last) = match a.head {
        HeadArg::Q => (Head::QValues, Activation::Linear),
        HeadArg::Actor => (Head::Actor, Activation::Tanh),
    };
    let mut activations = vec![Activation::from(a.hidden_activation); a.arch.len() - 2];
    activations.push(last);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(a.seed);
    let outputs = a.arch[a.arch.len() - 1];
    if head == Head::QValues && (a.action_low.is_some() || a.action_high.is_some()) {
        return Err(Error::Usage(
            "--action-low and --action-high are an actor's (add --head actor)".into(),
        ));
    }
    let (action_low, action_high) = (a.action_low.unwrap_or(-1.0), a.action_high.unwrap_or(1.0));
    if head == Head::Actor
        && !(action_low.is_finite() && action_high.is_finite() && action_low <= action_high)
    {
        return Err(Error::Usage(format!(
            "--action-low {action_low} --action-high {action_high}: the bounds must be finite \
             with low <= high"
        )));
    }
    let (low, high) = (vec![action_low; outputs], vec![action_high; outputs]);
    let estimator = a.estimator.as_deref().map(parse_estimator).transpose()?;
    let meta = PolicyMeta {
        head,
        action_bounds: matches!(head, Head::Actor).then_some((low.as_slice(), high.as_slice())),
        estimator,
        provenance: Provenance {
            environment: "none",
            algorithm: "init",
            seed: a.seed,
            training_steps: 0,
            trainer_version: TRAINER_VERSION,
        },
    };
    let (bytes, parameters) = if a.recurrent {
        if a.arch.len() < 3 {
            return Err(Error::Usage(
                "--recurrent needs a hidden layer to make the GRU (e.g. --arch 10,8,8,5)".into(),
            ));
        }
        let net = RecurrentNet::<f32>::new(
            variant,
            a.arch[0],
            a.arch[1],
            &a.arch[2..],
            &activations[1..],
            &mut rng,
        )?;
        (
            policy_file::encode_recurrent(&net, &meta)?,
            net.params().len(),
        )
    } else {
        let mlp = Mlp::<f32>::new(variant, &a.arch, &activations, &mut rng)?;
        (policy_file::encode(&mlp, &meta)?, mlp.params().len())
    };
    policy_file::write_atomic(&a.out, &bytes)?;
    outln!(
        "wrote {} ({} bytes, {parameters} parameters)",
        a.out.display(),
        bytes.len()
    );
    Ok(())
}
