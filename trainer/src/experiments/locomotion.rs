//! Training runs on the MuJoCo tasks under the paper's three protocols, and the phase
//! estimator's thresholds read off a trained no-phase agent's motion.
//!
//! - **Short (S)**: `S` environment steps.
//! - **Long (L)**: `4 S` steps.
//! - **Fine-tune (FT)**: a `np` agent for 70% of `S`; its thresholds are derived from its own
//!   motion; its weights are copied into every control point of a `phase` agent (critics and
//!   targets too), which trains on for the remaining 30% at a tenth of the learning rates. The
//!   replay carries over, its phases recomputed with the new estimator.
//!
//! The paper counts 10,000 and 40,000 episodes; phaserl counts steps, so that every variant gets
//! the same experience whatever its episodes' lengths.

use std::path::Path;

use phaserl_export::{EstimatorSpec, Provenance, Variant};
use phaserl_runtime::{PhaseEstimator, Policy, Workspace};
use serde::{Deserialize, Serialize};

use crate::algos::EpisodeRecord;
use crate::algos::actor_critic::{ActorCriticConfig, ActorCriticTraining};
use crate::envs::{Action, Body, Environment, Locomotion};
use crate::experiments::eval::evaluate;
use crate::experiments::logs::{self, EvalPoint, LiveLogs};
use crate::experiments::run::{self, Checkpointing, next_multiple};
use crate::files::policy_file;
use crate::files::policy_file::TRAINER_VERSION;
use crate::nn::{Par, par_from_threads};
use crate::{Error, Result};

/// A training protocol of the paper's Table 3.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Protocol {
    /// `S` steps.
    Short,
    /// `4 S` steps.
    Long,
    /// `np` for 70% of `S`, then `phase` from its weights for 30%.
    FineTune,
}

/// How much longer the long protocol trains.
pub const LONG_FACTOR: u64 = 4;
/// The share of `S` the fine-tune protocol trains its `np` start for.
pub const FINE_TUNE_SPLIT: f64 = 0.7;
/// The step at which fine-tuning, `total` steps in all, switches from `np` to `phase`.
pub fn fine_tune_switch_step(total: u64) -> u64 {
    ((total as f64) * FINE_TUNE_SPLIT).round() as u64
}
/// Fine-tuning's learning rates over the start's.
pub const FINE_TUNE_LR_SCALE: f64 = 0.1;
/// Control points of the fine-tuned `phase` networks (the paper's `k = 4`).
pub const FINE_TUNE_CONTROL_POINTS: u16 = 4;

impl Protocol {
    /// `s`, `l` or `ft`.
    pub fn name(self) -> &'static str {
        match self {
            Protocol::Short => "s",
            Protocol::Long => "l",
            Protocol::FineTune => "ft",
        }
    }

    /// The protocol [`Self::name`] names.
    pub fn named(name: &str) -> Option<Self> {
        [Protocol::Short, Protocol::Long, Protocol::FineTune]
            .into_iter()
            .find(|p| p.name() == name)
    }

    /// Environment steps in all, for a short budget of `short` steps.
    pub fn total_steps(self, short: u64) -> u64 {
        match self {
            Protocol::Short | Protocol::FineTune => short,
            Protocol::Long => LONG_FACTOR * short,
        }
    }
}

/// The estimator's discrete phases.
pub const ESTIMATOR_PHASES: u32 = 8;
/// Greedy episodes of the `np` agent whose heights set the thresholds.
pub const ESTIMATOR_EPISODES: usize = 10;
/// `d_low` and `d_high` are these percentiles of the torso height over those episodes: the
/// height the body sinks to at contact and rises to at the top of its motion, robust to the
/// odd stumble.
pub const ESTIMATOR_PERCENTILES: (f64, f64) = (0.10, 0.90);
/// Seed of those episodes (apart from every training and evaluation seed).
pub const ESTIMATOR_SEED: u64 = 7_777;
/// A motion spanning less than this (metres) gets bands this wide around its median height.
pub const ESTIMATOR_MIN_SPAN: f32 = 0.01;

/// The phase estimator for `body` from the motion of the `np` policy in `policy` (a policy file):
/// [`ESTIMATOR_EPISODES`] greedy episodes through the runtime (seed [`ESTIMATOR_SEED`]), the
/// torso height at every step, thresholds at [`ESTIMATOR_PERCENTILES`], [`ESTIMATOR_PHASES`]
/// phases.
pub fn derive_estimator(body: Body, policy: &[u8]) -> Result<EstimatorSpec> {
    let policy = Policy::from_bytes(policy)?;
    let mut env = Locomotion::new(body, ESTIMATOR_SEED, None)?;
    if policy.observation_dim() != env.observation_dim() {
        return Err(Error::Usage(format!(
            "the policy reads {} observation values, {} gives {}",
            policy.observation_dim(),
            body.name(),
            env.observation_dim()
        )));
    }
    let (height, velocity) = body.estimator_inputs();
    let mut ws = Box::new(Workspace::<1024>::new());
    let mut heights = Vec::new();
    let mut action = Vec::new();
    for e in 0..ESTIMATOR_EPISODES {
        if e > 0 {
            env.reset(None);
        }
        loop {
            heights.push(env.observation()[height as usize]);
            let d = policy.act(&mut *ws, env.observation(), 0.0)?;
            let Action::Continuous(a) = d.action else {
                return Err(Error::Usage("thresholds come from an actor policy".into()));
            };
            action.clear();
            action.extend_from_slice(a);
            let s = env.step(Action::Continuous(&action));
            if s.terminated || s.truncated {
                break;
            }
        }
    }
    heights.sort_by(f32::total_cmp);
    let at = |p: f64| heights[((heights.len() - 1) as f64 * p).round() as usize];
    let (mut low, mut high) = (at(ESTIMATOR_PERCENTILES.0), at(ESTIMATOR_PERCENTILES.1));
    if high - low < ESTIMATOR_MIN_SPAN {
        let mid = at(0.5);
        (low, high) = (
            mid - ESTIMATOR_MIN_SPAN / 2.0,
            mid + ESTIMATOR_MIN_SPAN / 2.0,
        );
    }
    let spec = EstimatorSpec {
        height_index: height,
        velocity_index: velocity,
        phases: ESTIMATOR_PHASES,
        low,
        high,
    };
    PhaseEstimator::new(spec)?;
    Ok(spec)
}

/// Evaluation during training (what Stable-Baselines3's `EvalCallback` gives): every `every`
/// environment steps the current actor is exported and run greedily through the runtime for
/// `episodes` episodes of a separate environment seeded with `seed` (the same episodes' starts
/// every time). Training's own environment and random source are untouched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct PeriodicEval {
    /// Environment steps between evaluations.
    pub every: u64,
    /// Episodes per evaluation.
    pub episodes: usize,
    /// Seed of the evaluation environment.
    pub seed: u64,
}

/// Everything that defines a locomotion run.
#[derive(Debug, Clone, PartialEq)]
pub struct LocomotionSpec {
    /// The task.
    pub body: Body,
    /// How the phase enters the networks (`phase` for fine-tuning).
    pub variant: Variant,
    /// How it enters the critics, where that differs from the actor's `variant` (the phase in
    /// the actor alone); `None`: as in the actor.
    pub critic_variant: Option<Variant>,
    /// The protocol.
    pub protocol: Protocol,
    /// The short budget `S`, in environment steps.
    pub short_steps: u64,
    /// Seed of everything random in the run.
    pub seed: u64,
    /// The phase estimator, for `ip`, `ip-sincos` and `phase` under S and L (fine-tuning derives
    /// its own). `np` ignores it.
    pub estimator: Option<EstimatorSpec>,
    /// The learner and its hyperparameters.
    pub config: ActorCriticConfig,
    /// Threads each update's independent passes run on (the results are the same bits at
    /// every count).
    pub threads: usize,
    /// Evaluation during training, if any.
    pub eval: Option<PeriodicEval>,
}

impl LocomotionSpec {
    /// What a checkpoint of this run is checked against: every setting that changes its files
    /// (not the thread count, which changes no bit).
    pub fn identity(&self) -> String {
        let mut id = format!(
            "{} {} variant {} protocol {} steps {} seed {} estimator {:?} {:?} eval {:?}",
            self.config.learner.name(),
            self.body.name(),
            self.variant.name(),
            self.protocol.name(),
            self.short_steps,
            self.seed,
            self.estimator,
            self.config,
            self.eval
        );
        // Only where it departs from the actor's, so that every earlier run keeps its identity.
        if self.critic() != self.variant {
            id.push_str(&format!(" critic variant {}", self.critic().name()));
        }
        id
    }

    /// How the phase enters the critics.
    pub fn critic(&self) -> Variant {
        self.critic_variant.unwrap_or(self.variant)
    }

    /// Whether the actor or the critics read the self-generated phase.
    pub fn reads_phase(&self) -> bool {
        self.variant != Variant::NoPhase || self.critic() != Variant::NoPhase
    }

    /// Environment steps in all.
    pub fn total_steps(&self) -> u64 {
        self.protocol.total_steps(self.short_steps)
    }

    /// The step at which fine-tuning switches from `np` to `phase` (fine-tuning only).
    pub fn fine_tune_at(&self) -> Option<u64> {
        (self.protocol == Protocol::FineTune).then(|| fine_tune_switch_step(self.short_steps))
    }
}

/// What a finished locomotion run produced.
#[derive(Debug, Clone)]
pub struct LocomotionOutput {
    /// Every training episode.
    pub episodes: Vec<EpisodeRecord>,
    /// Every evaluation during training.
    pub evals: Vec<EvalPoint>,
    /// The exported actor (with its estimator when it reads a phase).
    pub policy: Vec<u8>,
    /// The estimator it trained with.
    pub estimator: Option<EstimatorSpec>,
    /// The step it resumed from, when it did.
    pub resumed_at: Option<u64>,
}

impl LocomotionOutput {
    /// Writes the run folder's `log.csv` and `policy.phrl` and, for a run that evaluated during
    /// training, `eval.csv`, each atomically (the bytes the growing files reached).
    pub fn write(&self, dir: &Path, with_evals: bool) -> Result<()> {
        run::write_files(dir, &self.episodes, &self.policy)?;
        if with_evals {
            policy_file::write_atomic(
                &dir.join("eval.csv"),
                logs::evals_csv(&self.evals).as_bytes(),
            )?;
        }
        Ok(())
    }
}

/// What a locomotion checkpoint holds besides the run's identity.
#[derive(Serialize, Deserialize)]
pub(super) struct LocomotionCheckpoint {
    pub(super) training: ActorCriticTraining,
    pub(super) env_state: Vec<u8>,
    /// Whether the networks are the ones the run ends with (false only before fine-tuning's
    /// switch).
    pub(super) switched: bool,
    /// The estimator the networks read (fine-tuning's, once derived).
    pub(super) estimator: Option<EstimatorSpec>,
    pub(super) evals: Vec<EvalPoint>,
}

/// Trains `spec`, calling `on_episode` after every episode and `on_eval` after every
/// evaluation. With `ck`, it keeps the run folder's `log.csv` (and, with evaluations,
/// `eval.csv`) growing, checkpoints every `ck.every` steps and at the end, and resumes from the
/// folder's checkpoint when asked: a resumed run ends with the same files as one that never
/// stopped, at any thread count.
pub fn train(
    spec: &LocomotionSpec,
    ck: Option<Checkpointing<'_>>,
    on_episode: impl FnMut(&EpisodeRecord),
    on_eval: impl FnMut(&EvalPoint),
) -> Result<LocomotionOutput> {
    let estimator = match spec.protocol {
        Protocol::FineTune => {
            if !matches!(spec.variant, Variant::Functioned { .. }) || spec.critic_variant.is_some()
            {
                return Err(Error::Usage(
                    "fine-tuning (protocol ft) turns the actor and the critics into phase \
                     networks: its variant is phase, for both"
                        .into(),
                ));
            }
            None
        }
        _ if spec.reads_phase() => Some(spec.estimator.ok_or(Error::NoEstimator {
            variant: spec.variant.name(),
        })?),
        _ => None,
    };
    let fresh = |env: &mut Locomotion, par| {
        let (actor, critic) = if spec.fine_tune_at().is_some() {
            (Variant::NoPhase, Variant::NoPhase)
        } else {
            (spec.variant, spec.critic())
        };
        Ok(LocomotionCheckpoint {
            training: ActorCriticTraining::new(env, actor, critic, spec.config, spec.seed, par)?,
            env_state: Vec::new(),
            switched: spec.fine_tune_at().is_none(),
            estimator,
            evals: Vec::new(),
        })
    };
    train_with(
        spec,
        &spec.identity(),
        estimator,
        fresh,
        ck,
        on_episode,
        on_eval,
    )
}

/// [`train`] under the checkpoint identity `identity`, from the state `start` makes (on the
/// environment, built with `estimator`) unless the run folder has a checkpoint to resume.
pub(super) fn train_with(
    spec: &LocomotionSpec,
    identity: &str,
    estimator: Option<EstimatorSpec>,
    start: impl FnOnce(&mut Locomotion, Par) -> Result<LocomotionCheckpoint>,
    ck: Option<Checkpointing<'_>>,
    mut on_episode: impl FnMut(&EpisodeRecord),
    mut on_eval: impl FnMut(&EvalPoint),
) -> Result<LocomotionOutput> {
    let par = par_from_threads(spec.threads.max(1));
    let mut env = Locomotion::new(spec.body, spec.seed.wrapping_add(1), estimator)?;
    let total = spec.total_steps();
    let fine_tune_at = spec.fine_tune_at();
    let provenance = |steps| Provenance {
        environment: spec.body.name(),
        algorithm: spec.config.learner.name(),
        seed: spec.seed,
        training_steps: steps,
        trainer_version: TRAINER_VERSION,
    };
    let mut resumed_at = None;
    let mut state = match ck {
        Some(c) if c.resuming() => {
            let mut saved: LocomotionCheckpoint = crate::files::checkpoint::load(c.dir, identity)?;
            env.load_state(&saved.env_state)?;
            saved.training.set_threads(par);
            resumed_at = Some(saved.training.steps_done());
            saved
        }
        _ => start(&mut env, par)?,
    };
    let mut logs = match ck {
        Some(c) => Some(LiveLogs::start(
            c.dir,
            state.training.episodes(),
            spec.eval.map(|_| state.evals.as_slice()),
        )?),
        None => None,
    };
    loop {
        let step = state.training.steps_done();
        if step >= total {
            break;
        }
        let mut until = total;
        if let (Some(at), false) = (fine_tune_at, state.switched) {
            until = until.min(at);
        }
        if let Some(c) = ck {
            until = until.min(c.next_after(step));
        }
        if let Some(e) = spec.eval {
            until = until.min(next_multiple(step, e.every));
        }
        state.training.run(&mut env, until, |e| {
            if let Some(l) = &mut logs {
                l.episode(e);
            }
            on_episode(e);
        })?;
        if fine_tune_at == Some(until) && !state.switched {
            let est = fine_tune_switch(spec, &mut state.training, &mut env, provenance(until))?;
            state.estimator = Some(est);
            state.switched = true;
        }
        if let Some(e) = spec
            .eval
            .filter(|e| e.every > 0 && until.is_multiple_of(e.every))
        {
            let bytes = state
                .training
                .policy_bytes(provenance(until), state.estimator)?;
            let point = evaluate_now(spec.body, &bytes, until, e)?;
            state.evals.push(point);
            if let Some(l) = &mut logs {
                l.evaluated(&point);
            }
            on_eval(&point);
        }
        if let Some(l) = &mut logs {
            l.check()?;
        }
        if let Some(c) = ck.filter(|c| c.due(until, total)) {
            state.env_state = env.save_state()?;
            crate::files::checkpoint::save(c.dir, identity, &state)?;
        }
    }
    let policy = state
        .training
        .policy_bytes(provenance(total), state.estimator)?;
    Ok(LocomotionOutput {
        episodes: state.training.episodes().to_vec(),
        evals: state.evals,
        policy,
        estimator: state.estimator,
        resumed_at,
    })
}

/// Fine-tuning's switch: thresholds from the `np` agent's own motion, its weights copied into
/// every control point of a `phase` agent at a tenth of the learning rates, the replay's phases
/// recomputed with the new estimator, and the environment reading it from the next episode.
fn fine_tune_switch(
    spec: &LocomotionSpec,
    t: &mut ActorCriticTraining,
    env: &mut Locomotion,
    provenance: Provenance<'_>,
) -> Result<EstimatorSpec> {
    let np = t.policy_bytes(provenance, None)?;
    let est = derive_estimator(spec.body, &np)?;
    let mut config = spec.config;
    config.nets.actor_lr *= FINE_TUNE_LR_SCALE;
    config.nets.critic_lr *= FINE_TUNE_LR_SCALE;
    let agent = t.agent().to_phase(FINE_TUNE_CONTROL_POINTS, config.nets)?;
    start_reading_phase(t, env, est, agent, config)?;
    Ok(est)
}

/// Goes on with `agent`, whose networks read the phase `est` gives where the last ones read
/// none: the replay's phases are recomputed with it, and the environment reads it from a new
/// episode (the one in progress is cut where it stands).
pub(super) fn start_reading_phase(
    t: &mut ActorCriticTraining,
    env: &mut Locomotion,
    est: EstimatorSpec,
    agent: crate::algos::ddpg::Ddpg,
    config: ActorCriticConfig,
) -> Result<()> {
    let mut labeller = PhaseEstimator::new(est)?;
    t.replay_mut().relabel_phases(|obs| {
        // Each transition on its own: the estimator's memory only matters at a vertical
        // velocity of exactly zero.
        labeller.reset();
        labeller.phase(obs).unwrap_or(0.0)
    });
    env.set_estimator(Some(est))?;
    t.switch_agent(env, agent, config);
    Ok(())
}

/// One evaluation during training of the policy `bytes` (through the runtime).
fn evaluate_now(body: Body, bytes: &[u8], step: u64, e: PeriodicEval) -> Result<EvalPoint> {
    let policy = Policy::from_bytes(bytes)?;
    let mut env = Locomotion::new(body, e.seed, None)?;
    let stats = evaluate(&mut env, Some(&policy), e.episodes, e.seed)?;
    Ok(EvalPoint {
        env_step: step,
        mean_return: stats.ret.mean,
        mean_steps: stats.steps.mean,
    })
}
