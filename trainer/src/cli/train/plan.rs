//! `train`'s flags, checked and resolved into the run they define before any work starts:
//! flags that do nothing for the chosen learner are refused, defaults are filled in, and the
//! inputs a run reads (an `--estimator-from` policy) are read.

use std::path::PathBuf;

use clap::Parser;

use crate::algos::actor_critic::{ActorCriticConfig, Learner};
use crate::algos::dqn::DqnConfig;
use crate::cli::args::{AlgoArg, ProtocolArg, VariantArg, parse_estimator, variant_of};
use crate::cli::train::{ActorCriticArgs, CriticActionArg, TrainArgs};
use crate::cli::{Cli, Command};
use crate::experiments::branch::{Branch, BranchChange};
use crate::experiments::locomotion::{self, LocomotionSpec, Protocol};
use crate::experiments::run::RunSpec;
use crate::{Error, Result, files::policy_file};

/// What `train` will do.
pub(super) enum TrainPlan {
    /// DQN or DRQN on a grid world.
    Grid(RunSpec),
    /// DDPG or TD3 on a MuJoCo body.
    Locomotion {
        /// The run.
        spec: LocomotionSpec,
        /// The trained `np` policy whose motion gave the estimator's thresholds, if any.
        estimator_from: Option<PathBuf>,
    },
    /// A DDPG or TD3 run branched from another's checkpoint.
    Branch {
        /// The branch's run.
        spec: LocomotionSpec,
        /// The parent, opened at its checkpoint (its replay and networks: boxed).
        parent: Box<Branch>,
    },
}

impl TryFrom<&TrainArgs> for TrainPlan {
    type Error = Error;

    fn try_from(a: &TrainArgs) -> Result<Self> {
        if let Some(parent) = &a.branch_from {
            return branch_plan(a, parent);
        }
        if a.steps == Some(0) {
            return Err(Error::Usage(
                "invalid value '0' for --steps: a run takes at least one step (a branch may \
                 take 0, to write the policy it starts from)"
                    .into(),
            ));
        }
        if a.task()?.env.body().is_some() || matches!(a.algo, AlgoArg::Ddpg | AlgoArg::Td3) {
            locomotion_plan(a)
        } else {
            grid_plan(a).map(TrainPlan::Grid)
        }
    }
}

/// A branch of the run in `dir`: its plan read back from `dir/config.toml` (as `--config`
/// reads it), its checkpoint opened, then the branch's changes applied.
fn branch_plan(a: &TrainArgs, dir: &std::path::Path) -> Result<TrainPlan> {
    let config = dir.join("config.toml");
    if !config.is_file() {
        return Err(Error::Usage(format!(
            "--branch-from {}: no config.toml there (not a run folder that train wrote)",
            dir.display()
        )));
    }
    let args = super::super::config::expand_config(
        [
            "phaserl".as_ref(),
            "train".as_ref(),
            "--config".as_ref(),
            config.as_os_str(),
            "--out".as_ref(),
            dir.as_os_str(),
        ]
        .map(std::ffi::OsString::from)
        .into(),
    )?;
    let parent = match Cli::try_parse_from(args).map(|c| c.command) {
        Ok(Command::Train(p)) if p.branch_from.is_some() => {
            return Err(Error::Usage(format!(
                "--branch-from {}: that run is a branch itself; branch from its parent, or \
                 from a run trained from scratch",
                dir.display()
            )));
        }
        Ok(Command::Train(p)) => TrainPlan::try_from(&*p),
        Ok(_) => Err(Error::Usage("not a train configuration".into())),
        Err(e) => Err(Error::Usage(e.to_string().trim_end().to_owned())),
    };
    let spec = match parent {
        Ok(TrainPlan::Locomotion { spec, .. }) => spec,
        Ok(_) => {
            return Err(Error::Usage(format!(
                "--branch-from {}: branches continue DDPG and TD3 runs",
                dir.display()
            )));
        }
        Err(e) => {
            return Err(Error::Usage(format!("{}: {e}", config.display())));
        }
    };
    let parent = Branch::open(dir, spec)?;
    if let Some(step) = a.parent_step.filter(|&s| s != parent.step()) {
        return Err(Error::Mismatch(format!(
            "--parent-step {step}: the checkpoint in {} is at step {}",
            dir.display(),
            parent.step()
        )));
    }
    if let Some(crc) = &a.parent_crc32 {
        let want = u32::from_str_radix(crc, 16)
            .map_err(|_| Error::Usage(format!("--parent-crc32 {crc:?}: give 8 hex digits")))?;
        if want != parent.checksum() {
            return Err(Error::Mismatch(format!(
                "--parent-crc32 {crc}: the checkpoint in {} carries {:08x}",
                dir.display(),
                parent.checksum()
            )));
        }
    }
    let ac = &a.actor_critic;
    let estimator = match (&ac.estimator, &ac.estimator_from) {
        (Some(e), _) => Some(parse_estimator(e)?),
        (None, Some(path)) => Some(locomotion::derive_estimator(
            parent.parent().body,
            &policy_file::read_policy(path)?,
        )?),
        (None, None) => None,
    };
    let variant = |v: Option<VariantArg>| v.map(|v| variant_of(v, a.k)).transpose();
    let change = BranchChange {
        steps: a.steps.ok_or_else(|| {
            Error::Usage("--branch-from needs --steps N, the branch's own steps".into())
        })?,
        variant: variant(a.variant)?,
        critic_variant: variant(a.critic_variant)?,
        lr_scale: a.lr_scale.unwrap_or(1.0),
        estimator,
        threads: ac.threads,
    };
    let spec = parent
        .spec(&change)
        .map_err(|e| Error::Usage(format!("--branch-from {}: {e}", dir.display())))?;
    Ok(TrainPlan::Branch {
        spec,
        parent: Box::new(parent),
    })
}

/// DQN or DRQN on a grid world: DDPG's and TD3's flags are refused.
fn grid_plan(a: &TrainArgs) -> Result<RunSpec> {
    let ac = &a.actor_critic;
    if a.critic_variant.is_some() {
        return Err(Error::Usage(
            "--critic-variant is DDPG's and TD3's (add --algo ddpg or td3 and a MuJoCo --env)"
                .into(),
        ));
    }
    if ac.protocol.is_some()
        || ac.estimator.is_some()
        || ac.estimator_from.is_some()
        || ac.actor_lr.is_some()
        || ac.critic_lr.is_some()
        || ac.tau.is_some()
        || ac.critic_action.is_some()
        || ac.eval_every.is_some()
        || ac.eval_episodes.is_some()
        || ac.eval_seed.is_some()
    {
        return Err(Error::Usage(
            "--protocol, --estimator, --estimator-from, --actor-lr, --critic-lr, --tau, \
             --critic-action and --eval-* are DDPG's and TD3's (add --algo ddpg or td3 and a \
             MuJoCo --env)"
                .into(),
        ));
    }
    // DDPG and TD3 went to `locomotion_plan`.
    let (mut dqn, recurrent, frames) = if matches!(a.algo, AlgoArg::Drqn) {
        (DqnConfig::drqn(), Some(a.dqn.sequence()), 1)
    } else {
        (DqnConfig::default(), None, 3)
    };
    if recurrent.is_none() && (a.dqn.sequence_length.is_some() || a.dqn.burn_in.is_some()) {
        return Err(Error::Usage(
            "--sequence-length and --burn-in are DRQN's (add --algo drqn)".into(),
        ));
    }
    if let Some(steps) = a.steps {
        dqn.steps = steps;
    }
    a.dqn.apply(&mut dqn);
    Ok(RunSpec {
        env: a.task()?.spec()?,
        variant: variant_of(a.variant.unwrap_or(VariantArg::Phase), a.k)?,
        seed: a.seed,
        dqn,
        recurrent,
        frames,
    })
}

/// The evaluation during training that `--eval-every`, `--eval-episodes` and `--eval-seed`
/// ask for (Table 3's by default).
fn periodic_eval(
    ac: &ActorCriticArgs,
) -> Result<Option<crate::experiments::locomotion::PeriodicEval>> {
    let d = crate::experiments::locomotion_table::PERIODIC_EVAL;
    let every = ac.eval_every.unwrap_or(d.every);
    let episodes = ac.eval_episodes.unwrap_or(d.episodes);
    if every == 0 {
        if ac.eval_episodes.is_some() || ac.eval_seed.is_some() {
            return Err(Error::Usage(
                "--eval-episodes and --eval-seed need evaluations (--eval-every is 0)".into(),
            ));
        }
        return Ok(None);
    }
    if episodes == 0 {
        return Err(Error::Usage("--eval-episodes must be at least 1".into()));
    }
    Ok(Some(crate::experiments::locomotion::PeriodicEval {
        every,
        episodes,
        seed: ac.eval_seed.unwrap_or(d.seed),
    }))
}

/// DDPG or TD3 on a MuJoCo body: DQN's flags are refused, the estimator is resolved (read from
/// `--estimator-from`'s policy, which must exist already).
fn locomotion_plan(a: &TrainArgs) -> Result<TrainPlan> {
    let (Some(body), learner) = (
        a.task()?.env.body(),
        match a.algo {
            AlgoArg::Ddpg => Learner::Ddpg,
            AlgoArg::Td3 => Learner::Td3,
            AlgoArg::Dqn | AlgoArg::Drqn => {
                return Err(Error::Usage(
                    "the MuJoCo tasks have continuous actions: use --algo ddpg or td3".into(),
                ));
            }
        },
    ) else {
        return Err(Error::Usage(
            "DDPG and TD3 train on the MuJoCo tasks: --env hopper-v5 or walker2d-v5".into(),
        ));
    };
    let d = &a.dqn;
    if d.lr.is_some()
        || d.target_period.is_some()
        || d.epsilon_decay.is_some()
        || d.epsilon_end.is_some()
        || d.updates_per_step.is_some()
        || d.huber
        || d.sequence_length.is_some()
        || d.burn_in.is_some()
    {
        return Err(Error::Usage(
            "that flag is DQN's; DDPG and TD3 take --actor-lr, --critic-lr, --tau, --batch, \
             --gamma and --learning-starts"
                .into(),
        ));
    }
    let ac = &a.actor_critic;
    let mut config = ActorCriticConfig::of(learner);
    config.batch = d.batch.unwrap_or(config.batch);
    config.learning_starts = d.learning_starts.unwrap_or(config.learning_starts);
    config.nets.gamma = d.gamma.unwrap_or(config.nets.gamma);
    config.nets.actor_lr = ac.actor_lr.unwrap_or(config.nets.actor_lr);
    config.nets.critic_lr = ac.critic_lr.unwrap_or(config.nets.critic_lr);
    config.nets.tau = ac.tau.unwrap_or(config.nets.tau);
    if let Some(c) = ac.critic_action {
        config.nets.critic_action = match c {
            CriticActionArg::FirstLayer => crate::algos::ddpg::CriticAction::FirstLayer,
            CriticActionArg::Input => crate::algos::ddpg::CriticAction::Input,
        };
    }
    let estimator = match (&ac.estimator, &ac.estimator_from) {
        (Some(e), _) => Some(parse_estimator(e)?),
        (None, Some(path)) => {
            if !path.exists() {
                return Err(Error::Usage(format!(
                    "--estimator-from {}: no such policy yet; it is written by the run in {}, \
                     which must finish first (an earlier stage of a sweep's plan)",
                    path.display(),
                    path.parent()
                        .map_or(".".into(), |p| p.display().to_string())
                )));
            }
            Some(locomotion::derive_estimator(
                body,
                &policy_file::read_policy(path)?,
            )?)
        }
        (None, None) => None,
    };
    let protocol = match ac.protocol.unwrap_or(ProtocolArg::S) {
        ProtocolArg::S => Protocol::Short,
        ProtocolArg::L => Protocol::Long,
        ProtocolArg::Ft => Protocol::FineTune,
    };
    let variant = variant_of(a.variant.unwrap_or(VariantArg::Phase), a.k)?;
    let critic_variant = a
        .critic_variant
        .map(|v| variant_of(v, a.k))
        .transpose()?
        .filter(|&c| c != variant);
    let spec = LocomotionSpec {
        body,
        variant,
        critic_variant,
        protocol,
        short_steps: a
            .steps
            .unwrap_or(crate::experiments::locomotion_table::SHORT_STEPS),
        seed: a.seed,
        estimator,
        config,
        threads: ac.threads,
        eval: periodic_eval(ac)?,
    };
    Ok(TrainPlan::Locomotion {
        spec,
        // clap refuses --estimator with --estimator-from.
        estimator_from: ac.estimator_from.clone(),
    })
}
