//! `train`'s flags, checked and resolved into the run they define before any work starts:
//! flags that do nothing for the chosen learner are refused, defaults are filled in, and the
//! inputs a run reads (an `--estimator-from` policy) are read.

use crate::algos::actor_critic::{ActorCriticConfig, Learner};
use crate::algos::dqn::DqnConfig;
use crate::experiments::locomotion::{self, LocomotionSpec, Protocol};
use crate::experiments::run::RunSpec;

use super::*;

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
}

impl TryFrom<&TrainArgs> for TrainPlan {
    type Error = Error;

    fn try_from(a: &TrainArgs) -> Result<Self> {
        if a.task.env.body().is_some() || matches!(a.algo, AlgoArg::Ddpg | AlgoArg::Td3) {
            locomotion_plan(a)
        } else {
            grid_plan(a).map(TrainPlan::Grid)
        }
    }
}

/// DQN or DRQN on a grid world: DDPG's and TD3's flags are refused.
fn grid_plan(a: &TrainArgs) -> Result<RunSpec> {
    let ac = &a.actor_critic;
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
        env: a.task.spec()?,
        variant: variant_of(a.variant, a.k)?,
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
    let d = crate::experiments::table3::PERIODIC_EVAL;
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
        a.task.env.body(),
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
    let spec = LocomotionSpec {
        body,
        variant: variant_of(a.variant, a.k)?,
        protocol,
        short_steps: a.steps.unwrap_or(crate::experiments::table3::SHORT_STEPS),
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
