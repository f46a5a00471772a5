//! `train`'s settings (a [`RunSpec`], from flags or a `config.toml`), checked and resolved into
//! the run they define before any work starts: settings that do nothing for the chosen learner
//! are refused, defaults are filled in, and the inputs a run reads (an `--estimator-from`
//! policy) are read.

use std::path::PathBuf;

use clap::{Parser, ValueEnum};
use phaserl_export::Variant;

use crate::algos::actor_critic::{ActorCriticConfig, Learner};
use crate::algos::dqn::DqnConfig;
use crate::cli::args::{AlgoArg, EnvArg, EnvArgs, parse_estimator, with_control_points};
use crate::cli::train::TrainArgs;
use crate::cli::{Cli, Command};
use crate::experiments::branch::{Branch, BranchChange};
use crate::experiments::locomotion::{self, LocomotionSpec, Protocol};
use crate::experiments::run::{EnvSpec, GridSpec};
use crate::experiments::spec::RunSpec;
use crate::{Error, Result, files::policy_file};

/// What `train` will do.
pub(super) enum TrainPlan {
    /// DQN or DRQN on a grid world.
    Grid(GridSpec),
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

/// The learner a run names (default dqn), as `reproduce --algo` names it.
fn algo(r: &RunSpec) -> Result<AlgoArg> {
    let name = r.algo.as_deref().unwrap_or("dqn");
    AlgoArg::from_str(name, false)
        .map_err(|_| Error::Usage(format!("--algo {name:?}: dqn, drqn, ddpg or td3")))
}

/// The variant `name` and `--k` stand for (the variant checks `k`).
fn variant_of(name: &str, k: Option<usize>) -> Result<Variant> {
    let v = name
        .parse::<Variant>()
        .map_err(|e| Error::Usage(format!("--variant {name:?}: {e}")))?;
    with_control_points(v, k)
}

/// The task a run names: `--env` and its settings.
fn task(r: &RunSpec) -> Result<EnvArgs> {
    let name = r
        .env
        .as_deref()
        .ok_or_else(|| Error::Usage("train needs --env TASK (or --branch-from RUN)".into()))?;
    Ok(EnvArgs {
        env: EnvArg::from_str(name, false).map_err(|_| {
            Error::Usage(format!(
                "--env {name:?}: freeway, wind, hopper-v5 or walker2d-v5"
            ))
        })?,
        setting: r.setting.clone(),
        p_wind: r.p_wind,
        directions: r.directions,
    })
}

impl TryFrom<&TrainArgs> for TrainPlan {
    type Error = Error;

    fn try_from(a: &TrainArgs) -> Result<Self> {
        let r = &a.run;
        if let Some(parent) = &r.branch_from {
            return branch_plan(r, parent);
        }
        if r.steps == Some(0) {
            return Err(Error::Usage(
                "invalid value '0' for --steps: a run takes at least one step (a branch may \
                 take 0, to write the policy it starts from)"
                    .into(),
            ));
        }
        if task(r)?.env.body().is_some() || matches!(algo(r)?, AlgoArg::Ddpg | AlgoArg::Td3) {
            locomotion_plan(r)
        } else {
            grid_plan(r).map(TrainPlan::Grid)
        }
    }
}

/// A branch of the run in `dir`: its plan read back from `dir/config.toml` (as `--config`
/// reads it), its checkpoint opened, then the branch's changes applied.
fn branch_plan(a: &RunSpec, dir: &std::path::Path) -> Result<TrainPlan> {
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
        Ok(Command::Train(p)) if p.run.branch_from.is_some() => {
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
    let estimator = match (&a.estimator, &a.estimator_from) {
        (Some(e), _) => Some(parse_estimator(e)?),
        (None, Some(path)) => Some(locomotion::derive_estimator(
            parent.parent().body,
            &policy_file::read_policy(path)?,
        )?),
        (None, None) => None,
    };
    let variant = |v: &Option<String>| v.as_deref().map(|v| variant_of(v, a.k)).transpose();
    let change = BranchChange {
        steps: a.steps.ok_or_else(|| {
            Error::Usage("--branch-from needs --steps N, the branch's own steps".into())
        })?,
        variant: variant(&a.variant)?,
        critic_variant: variant(&a.critic_variant)?,
        lr_scale: a.lr_scale.unwrap_or(1.0),
        estimator,
        threads: a.threads.unwrap_or(1),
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
fn grid_plan(a: &RunSpec) -> Result<GridSpec> {
    if a.critic_variant.is_some() {
        return Err(Error::Usage(
            "--critic-variant is DDPG's and TD3's (add --algo ddpg or td3 and a MuJoCo --env)"
                .into(),
        ));
    }
    if a.protocol.is_some()
        || a.estimator.is_some()
        || a.estimator_from.is_some()
        || a.actor_lr.is_some()
        || a.critic_lr.is_some()
        || a.tau.is_some()
        || a.critic_action.is_some()
        || a.eval_every.is_some()
        || a.eval_episodes.is_some()
        || a.eval_seed.is_some()
    {
        return Err(Error::Usage(
            "--protocol, --estimator, --estimator-from, --actor-lr, --critic-lr, --tau, \
             --critic-action and --eval-* are DDPG's and TD3's (add --algo ddpg or td3 and a \
             MuJoCo --env)"
                .into(),
        ));
    }
    // DDPG and TD3 went to `locomotion_plan`.
    let (mut dqn, recurrent, frames) = if matches!(algo(a)?, AlgoArg::Drqn) {
        (DqnConfig::drqn(), Some(a.sequence()), 1)
    } else {
        (DqnConfig::default(), None, 3)
    };
    if recurrent.is_none() && (a.sequence_length.is_some() || a.burn_in.is_some()) {
        return Err(Error::Usage(
            "--sequence-length and --burn-in are DRQN's (add --algo drqn)".into(),
        ));
    }
    if let Some(steps) = a.steps {
        dqn.steps = steps;
    }
    a.apply_dqn(&mut dqn);
    let env: EnvSpec = task(a)?.spec()?;
    Ok(GridSpec {
        env,
        variant: variant_of(a.variant.as_deref().unwrap_or("phase"), a.k)?,
        seed: a.seed.unwrap_or(1),
        dqn,
        recurrent,
        frames,
    })
}

/// The evaluation during training that `--eval-every`, `--eval-episodes` and `--eval-seed`
/// ask for (Table 3's by default).
fn periodic_eval(ac: &RunSpec) -> Result<Option<crate::experiments::locomotion::PeriodicEval>> {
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
fn locomotion_plan(a: &RunSpec) -> Result<TrainPlan> {
    let (Some(body), learner) = (
        task(a)?.env.body(),
        match algo(a)? {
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
    if a.lr.is_some()
        || a.target_period.is_some()
        || a.epsilon_decay.is_some()
        || a.epsilon_end.is_some()
        || a.updates_per_step.is_some()
        || a.huber.is_some()
        || a.sequence_length.is_some()
        || a.burn_in.is_some()
    {
        return Err(Error::Usage(
            "that flag is DQN's; DDPG and TD3 take --actor-lr, --critic-lr, --tau, --batch, \
             --gamma and --learning-starts"
                .into(),
        ));
    }
    let mut config = ActorCriticConfig::of(learner);
    a.apply_actor_critic(&mut config)?;
    let estimator = match (&a.estimator, &a.estimator_from) {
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
    let name = a.protocol.as_deref().unwrap_or("s");
    let protocol = Protocol::named(name)
        .ok_or_else(|| Error::Usage(format!("--protocol {name:?}: s, l or ft")))?;
    let variant = variant_of(a.variant.as_deref().unwrap_or("phase"), a.k)?;
    let critic_variant = a
        .critic_variant
        .as_deref()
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
        seed: a.seed.unwrap_or(1),
        estimator,
        config,
        threads: a.threads.unwrap_or(1),
        eval: periodic_eval(a)?,
    };
    Ok(TrainPlan::Locomotion {
        spec,
        // clap refuses --estimator with --estimator-from.
        estimator_from: a.estimator_from.clone(),
    })
}
