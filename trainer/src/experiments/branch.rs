//! Branching a DDPG or TD3 run from its checkpoint (`train --branch-from`): the branch starts
//! from the parent's whole state at its last checkpoint (networks, targets, optimisers' moments,
//! replay, random streams, the environment mid-episode, the estimator, the log and the
//! evaluations so far) and changes only what it is asked to:
//!
//! - **the variants**: a plain actor or critic becomes a phase one with its weights in every
//!   control point ([`Ddpg::branched`](crate::algos::ddpg::Ddpg::branched)), which computes
//!   the same function at every phase; the optimisers' moments follow their weights there, so
//!   the branch goes on from the parent's optimiser state rather than from fresh moments. When
//!   the networks start reading a phase, its thresholds come from the parent's motion (as
//!   fine-tuning's switch takes them) unless given, the replay's phases are recomputed with
//!   them, and the episode in progress is cut so that the next starts with a phase;
//! - **the learning rates**, scaled.
//!
//! A branch that changes nothing trains on exactly as the parent would have: its files are
//! those of the parent trained for the branch's steps more. It is a run of its own, with its
//! own checkpoints, so it resumes like any run; its checkpoint identity names the parent's
//! identity, step and checkpoint checksum, so a branch never resumes from another parent.

use std::path::{Path, PathBuf};

use phaserl_export::{EstimatorSpec, Provenance, Variant};

use crate::algos::EpisodeRecord;
use crate::envs::Environment;
use crate::experiments::locomotion::{
    self, LocomotionCheckpoint, LocomotionOutput, LocomotionSpec, Protocol,
};
use crate::experiments::logs::EvalPoint;
use crate::experiments::run::Checkpointing;
use crate::files::policy_file::TRAINER_VERSION;
use crate::{Error, Result};

/// What a branch changes; `None` keeps the parent's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BranchChange {
    /// The branch's own environment steps, after the parent's.
    pub steps: u64,
    /// The actor's variant.
    pub variant: Option<Variant>,
    /// The critics' variant (`None`: the actor's new variant when that changes, else the
    /// parent's).
    pub critic_variant: Option<Variant>,
    /// Both learning rates are the parent's times this.
    pub lr_scale: f64,
    /// The phase estimator, for a branch whose networks start reading the phase (`None`:
    /// thresholds from the parent's motion).
    pub estimator: Option<EstimatorSpec>,
    /// Threads each update's passes run on (no bit changes).
    pub threads: usize,
}

/// A parent run, opened at its last checkpoint.
pub struct Branch {
    dir: PathBuf,
    parent: LocomotionSpec,
    checksum: u32,
    saved: LocomotionCheckpoint,
}

impl Branch {
    /// Reads the checkpoint in `dir` of the run `parent`, refusing (with one line naming the
    /// file) one that is corrupted or that another run wrote, and one taken before a
    /// fine-tuning run's switch.
    pub fn open(dir: &Path, parent: LocomotionSpec) -> Result<Self> {
        let (saved, checksum) = crate::files::checkpoint::load_checked::<LocomotionCheckpoint>(
            dir,
            &parent.identity(),
        )?;
        if !saved.switched {
            return Err(Error::Mismatch(format!(
                "{}: the parent's checkpoint is from before its fine-tuning switch; branch \
                 from its end",
                crate::files::checkpoint::path(dir).display()
            )));
        }
        Ok(Branch {
            dir: dir.to_owned(),
            parent,
            checksum,
            saved,
        })
    }

    /// The parent's run folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The parent's run.
    pub fn parent(&self) -> &LocomotionSpec {
        &self.parent
    }

    /// The environment step of the parent's checkpoint, where the branch starts.
    pub fn step(&self) -> u64 {
        self.saved.training.steps_done()
    }

    /// The CRC-32 that the parent's checkpoint file carries.
    pub fn checksum(&self) -> u32 {
        self.checksum
    }

    /// The estimator the parent's networks read, if any.
    pub fn estimator(&self) -> Option<EstimatorSpec> {
        self.saved.estimator
    }

    /// The parent's actor at its checkpoint, as a policy file.
    pub fn policy(&self) -> Result<Vec<u8>> {
        let spec = &self.parent;
        self.saved.training.policy_bytes(
            Provenance {
                environment: spec.body.name(),
                algorithm: spec.config.learner.name(),
                seed: spec.seed,
                training_steps: self.step(),
                trainer_version: TRAINER_VERSION,
            },
            self.saved.estimator,
        )
    }

    /// The branch's run: the parent's, with `change` applied and `change.steps` more steps.
    pub fn spec(&self, change: &BranchChange) -> Result<LocomotionSpec> {
        let parent = &self.parent;
        let agent = self.saved.training.agent();
        let (was_actor, was_critic) = (agent.actor().variant(), agent.critic_variant());
        let variant = change.variant.unwrap_or(was_actor);
        let critic = change
            .critic_variant
            .unwrap_or(if change.variant.is_some() {
                variant
            } else {
                was_critic
            });
        // What `Ddpg::branched` can do, checked before any work: keep a network's variant, or
        // turn a plain one into a phase one.
        for (net, was, to) in [
            ("actor", was_actor, variant),
            ("critics", was_critic, critic),
        ] {
            let replicable = was == Variant::NoPhase && matches!(to, Variant::Functioned { .. });
            if was != to && !replicable {
                return Err(Error::Usage(format!(
                    "a branch keeps each network's variant or turns np into phase: the \
                     parent's {net} cannot go from {} to {}",
                    was.name(),
                    to.name()
                )));
            }
        }
        if !(change.lr_scale.is_finite() && change.lr_scale > 0.0) {
            return Err(Error::Usage(format!(
                "the learning-rate scale must be a positive number, not {}",
                change.lr_scale
            )));
        }
        let mut config = parent.config;
        config.nets.actor_lr *= change.lr_scale;
        config.nets.critic_lr *= change.lr_scale;
        let reads = |a: Variant, c: Variant| a != Variant::NoPhase || c != Variant::NoPhase;
        let estimator = match (self.saved.estimator, reads(variant, critic)) {
            (Some(_), _) if change.estimator.is_some() => {
                return Err(Error::Usage(
                    "the parent's networks read a phase already: a branch keeps its estimator"
                        .into(),
                ));
            }
            (Some(e), _) => Some(e),
            (None, true) => match change.estimator {
                Some(e) => Some(e),
                None => Some(locomotion::derive_estimator(parent.body, &self.policy()?)?),
            },
            (None, false) if change.estimator.is_some() => {
                return Err(Error::Usage(
                    "an estimator is for a branch whose networks read the phase".into(),
                ));
            }
            (None, false) => None,
        };
        Ok(LocomotionSpec {
            body: parent.body,
            variant,
            critic_variant: (critic != variant).then_some(critic),
            protocol: Protocol::Short,
            short_steps: self.step().saturating_add(change.steps),
            seed: parent.seed,
            estimator,
            config,
            threads: change.threads,
            eval: parent.eval,
        })
    }

    /// What the branch's checkpoints are checked against: its own run, the parent's, and the
    /// parent's checkpoint (step and checksum).
    pub fn identity(&self, spec: &LocomotionSpec) -> String {
        format!(
            "{} branched from [{}] at step {} checkpoint crc32 {:08x}",
            spec.identity(),
            self.parent.identity(),
            self.step(),
            self.checksum
        )
    }

    /// Trains the branch `spec` (made by [`Self::spec`]) as [`locomotion::train`] trains a
    /// run, from the parent's state unless the branch's folder has a checkpoint to resume.
    pub fn train(
        self,
        spec: &LocomotionSpec,
        ck: Option<Checkpointing<'_>>,
        on_episode: impl FnMut(&EpisodeRecord),
        on_eval: impl FnMut(&EvalPoint),
    ) -> Result<LocomotionOutput> {
        let identity = self.identity(spec);
        let start = |env: &mut crate::envs::Locomotion, par| {
            let mut s = self.saved;
            env.load_state(&s.env_state)?;
            s.training.set_threads(par);
            let agent =
                s.training
                    .agent()
                    .branched(spec.variant, spec.critic(), spec.config.nets)?;
            match (s.estimator, spec.estimator) {
                (None, Some(est)) => {
                    locomotion::start_reading_phase(&mut s.training, env, est, agent, spec.config)?;
                    s.estimator = Some(est);
                }
                _ => s.training.continue_with(agent, spec.config),
            }
            Ok(s)
        };
        locomotion::train_with(spec, &identity, None, start, ck, on_episode, on_eval)
    }
}
