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

use phaserl_export::{EstimatorSpec, Provenance, Variant};
use phaserl_runtime::{PhaseEstimator, Policy, Workspace};

use crate::algos::actor_critic::{ActorCriticConfig, ActorCriticTraining};
use crate::algos::dqn::EpisodeRecord;
use crate::envs::{Action, Body, Environment, Locomotion};
use crate::nn::par_from_threads;
use crate::policy_file::TRAINER_VERSION;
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
    if policy.network().observation_dim() != env.observation_dim() {
        return Err(Error::Usage(format!(
            "the policy reads {} observation values, {} gives {}",
            policy.network().observation_dim(),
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

/// Everything that defines a locomotion run.
#[derive(Debug, Clone, PartialEq)]
pub struct LocomotionSpec {
    /// The task.
    pub body: Body,
    /// How the phase enters the networks (`phase` for fine-tuning).
    pub variant: Variant,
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
    /// Threads each update's batch is split over (results depend on it).
    pub threads: usize,
}

/// What a finished locomotion run produced.
#[derive(Debug, Clone)]
pub struct LocomotionOutput {
    /// Every training episode.
    pub episodes: Vec<EpisodeRecord>,
    /// The exported actor (with its estimator when it reads a phase).
    pub policy: Vec<u8>,
    /// The estimator it trained with.
    pub estimator: Option<EstimatorSpec>,
}

/// Trains `spec`, calling `on_episode` after every episode.
pub fn train(
    spec: &LocomotionSpec,
    mut on_episode: impl FnMut(&EpisodeRecord),
) -> Result<LocomotionOutput> {
    let reads_phase = spec.variant != Variant::NoPhase;
    let estimator = match spec.protocol {
        Protocol::FineTune => {
            if !matches!(spec.variant, Variant::Functioned { .. }) {
                return Err(Error::Usage(
                    "--protocol ft fine-tunes a phase network: use --variant phase".into(),
                ));
            }
            None
        }
        _ if reads_phase => Some(spec.estimator.ok_or_else(|| {
            Error::Usage(format!(
                "the {} variant reads the self-generated phase: give --estimator H,V,N,LOW,HIGH \
                 or --estimator-from NP_POLICY.phrl (a trained np agent), or use --protocol ft",
                spec.variant.name()
            ))
        })?),
        _ => None,
    };
    let par = par_from_threads(spec.threads.max(1));
    let mut env = Locomotion::new(spec.body, spec.seed.wrapping_add(1), estimator)?;
    let total = spec.protocol.total_steps(spec.short_steps);
    let provenance = |steps| Provenance {
        environment: spec.body.name(),
        algorithm: spec.config.learner.name(),
        seed: spec.seed,
        training_steps: steps,
        trainer_version: TRAINER_VERSION,
    };
    let (training, estimator) = if spec.protocol == Protocol::FineTune {
        let start = ((spec.short_steps as f64) * FINE_TUNE_SPLIT).round() as u64;
        let mut t =
            ActorCriticTraining::new(&mut env, Variant::NoPhase, spec.config, spec.seed, par)?;
        t.run(&mut env, start, &mut on_episode)?;
        let np = t.policy_bytes(provenance(start), None)?;
        let est = derive_estimator(spec.body, &np)?;
        let mut config = spec.config;
        config.nets.actor_lr *= FINE_TUNE_LR_SCALE;
        config.nets.critic_lr *= FINE_TUNE_LR_SCALE;
        let agent = t.agent().to_phase(FINE_TUNE_CONTROL_POINTS, config.nets)?;
        let mut labeller = PhaseEstimator::new(est)?;
        t.replay_mut().relabel_phases(|obs| {
            // Each transition on its own: the estimator's memory only matters at a vertical
            // velocity of exactly zero.
            labeller.reset();
            labeller.phase(obs).unwrap_or(0.0)
        });
        env.set_estimator(Some(est))?;
        t.switch_agent(&mut env, agent, config);
        t.run(&mut env, total, &mut on_episode)?;
        (t, Some(est))
    } else {
        let mut t = ActorCriticTraining::new(&mut env, spec.variant, spec.config, spec.seed, par)?;
        t.run(&mut env, total, &mut on_episode)?;
        (t, estimator)
    };
    let policy = training.policy_bytes(provenance(total), estimator)?;
    Ok(LocomotionOutput {
        episodes: training.episodes().to_vec(),
        policy,
        estimator,
    })
}
