//! Training on an environment the trainer does not build itself, such as a user's own
//! Gymnasium environment driven from Python. DQN takes a discrete one, and DDPG or TD3 a
//! continuous one. The phase is whatever the environment reports.
//!
//! The run folder is the same as `phaserl train`'s: `log.csv` grows during training, and
//! `policy.phrl` is written at the end. There are no checkpoints, because the trainer cannot
//! save such an environment's state.

use std::path::Path;

use phaserl_export::{Head, Provenance, Variant};

use crate::Result;
use crate::algos::EpisodeRecord;
use crate::algos::actor_critic::{ActorCriticConfig, ActorCriticTraining};
use crate::algos::dqn::{DqnConfig, DqnTraining, QAgent};
use crate::envs::Environment;
use crate::experiments::logs::LiveLogs;
use crate::experiments::run::{self, RunOutput};
use crate::files::policy_file::{PolicyMeta, TRAINER_VERSION};
use crate::nn::par_from_threads;

/// The learner, with its hyperparameters.
#[derive(Debug, Clone, PartialEq)]
pub enum Learning {
    /// DQN. Its `steps` are the run's.
    Dqn(DqnConfig),
    /// DDPG or TD3.
    ActorCritic(ActorCriticConfig),
}

/// A run on an environment the caller owns.
#[derive(Debug, Clone, PartialEq)]
pub struct CustomSpec<'a> {
    /// The environment's name, written into the policy's provenance.
    pub environment: &'a str,
    /// How the phase enters the network.
    pub variant: Variant,
    /// Seed of everything random in the run (the environment's own randomness is the caller's).
    pub seed: u64,
    /// Environment steps.
    pub steps: u64,
    /// The learner.
    pub learning: Learning,
    /// DDPG/TD3: threads for each update's independent passes. The results are the same bits at
    /// every count.
    pub threads: usize,
}

/// Trains `spec` on `env`, calling `on_episode` after every episode. With `dir`, `log.csv`
/// grows there during training, and `log.csv` and `policy.phrl` are written at the end, each
/// atomically. The caller claims the folder first.
pub fn train<E: Environment + ?Sized>(
    env: &mut E,
    spec: &CustomSpec<'_>,
    dir: Option<&Path>,
    mut on_episode: impl FnMut(&EpisodeRecord),
) -> Result<RunOutput> {
    let mut logs = dir.map(|d| LiveLogs::start(d, &[], None)).transpose()?;
    let mut episodes = Vec::new();
    let provenance = |algorithm| Provenance {
        environment: spec.environment,
        algorithm,
        seed: spec.seed,
        training_steps: spec.steps,
        trainer_version: TRAINER_VERSION,
    };
    let mut record = |e: &EpisodeRecord| {
        episodes.push(*e);
        if let Some(l) = &mut logs {
            l.episode(e);
        }
        on_episode(e);
    };
    let policy = match &spec.learning {
        Learning::Dqn(config) => {
            let config = DqnConfig {
                steps: spec.steps,
                ..config.clone()
            };
            let mut t = DqnTraining::new(env, spec.variant, config, spec.seed)?;
            t.run(env, spec.steps, &mut record)?;
            let meta = PolicyMeta {
                head: Head::QValues,
                action_bounds: None,
                estimator: None,
                provenance: provenance(crate::algos::dqn::Dqn::ALGORITHM),
            };
            t.agent().policy_bytes(&meta)?
        }
        Learning::ActorCritic(config) => {
            let par = par_from_threads(spec.threads.max(1));
            let mut t =
                ActorCriticTraining::new(env, spec.variant, spec.variant, *config, spec.seed, par)?;
            t.run(env, spec.steps, &mut record)?;
            t.policy_bytes(provenance(config.learner.name()), None)?
        }
    };
    if let Some(l) = &mut logs {
        l.check()?;
    }
    if let Some(d) = dir {
        run::write_files(d, &episodes, &policy)?;
    }
    Ok(RunOutput {
        episodes,
        policy,
        resumed_at: None,
    })
}
