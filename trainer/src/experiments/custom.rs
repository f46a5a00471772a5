//! Training on an environment the trainer does not build itself, such as a user's own
//! Gymnasium environment driven from Python. DQN takes a discrete one, and DDPG or TD3 a
//! continuous one. The phase is whatever the environment reports.
//!
//! The run folder is the same as `phaserl train`'s: `log.csv` grows during training, and
//! `policy.phrl` is written at the end. The trainer cannot save such an environment's state,
//! so a checkpointed run saves at episode boundaries instead, where the environment is what
//! its last `reset(seed)` made: the environment records that seed ([`Environment::save_state`])
//! and resets with it again on resume ([`Environment::load_state`]), and the resumed run checks
//! that the observation it gets back is bit for bit the saved one.

use std::path::Path;

use phaserl_export::{Head, Provenance, Variant};

use serde::{Deserialize, Serialize};

use crate::algos::EpisodeRecord;
use crate::algos::actor_critic::{ActorCriticConfig, ActorCriticTraining};
use crate::algos::dqn::{DqnConfig, DqnTraining, QAgent};
use crate::envs::Environment;
use crate::experiments::logs::{EvalPoint, LiveLogs};
use crate::experiments::run::Checkpointing;
use crate::experiments::run::{self, RunOutput};
use crate::files::policy_file::{PolicyMeta, TRAINER_VERSION};
use crate::nn::par_from_threads;
use crate::{Error, Result};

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

/// A finished run on a caller's environment: what any run gives, and its evaluations.
#[derive(Debug, Clone)]
pub struct CustomOutput {
    /// The log, the policy and the step it resumed from.
    pub run: RunOutput,
    /// The evaluations during training, in order (empty without [`Evaluation`]).
    pub evals: Vec<EvalPoint>,
}

/// Greedy evaluations through the runtime during a run on a caller's environment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Evaluation {
    /// At the first episode start after every `every` steps, and at the end (0: never).
    pub every: u64,
    /// Episodes per evaluation.
    pub episodes: usize,
    /// Seed of each evaluation's first reset (the rest follow from the environment).
    pub seed: u64,
}

/// What a checkpoint of a run on a caller's environment holds, taken at an episode's start.
#[derive(Serialize, Deserialize)]
struct Checkpoint<T, V, P> {
    training: T,
    env_state: Vec<u8>,
    /// The observation the episode starts from, checked again on resume.
    observation: Vec<f32>,
    episodes: V,
    evals: P,
}

/// The two learners' loops, as the checkpointed run drives them.
trait Training: Serialize + serde::de::DeserializeOwned {
    fn steps_done(&self) -> u64;
    fn at_episode_start(&self) -> bool;
    fn run_until<E: Environment + ?Sized>(
        &mut self,
        env: &mut E,
        until: u64,
        on_episode: impl FnMut(&EpisodeRecord),
    ) -> Result<()>;
}

impl<A: QAgent> Training for DqnTraining<A> {
    fn steps_done(&self) -> u64 {
        DqnTraining::steps_done(self)
    }
    fn at_episode_start(&self) -> bool {
        DqnTraining::at_episode_start(self)
    }
    fn run_until<E: Environment + ?Sized>(
        &mut self,
        env: &mut E,
        until: u64,
        on_episode: impl FnMut(&EpisodeRecord),
    ) -> Result<()> {
        self.run(env, until, on_episode)
    }
}

impl Training for ActorCriticTraining {
    fn steps_done(&self) -> u64 {
        ActorCriticTraining::steps_done(self)
    }
    fn at_episode_start(&self) -> bool {
        ActorCriticTraining::at_episode_start(self)
    }
    fn run_until<E: Environment + ?Sized>(
        &mut self,
        env: &mut E,
        until: u64,
        on_episode: impl FnMut(&EpisodeRecord),
    ) -> Result<()> {
        self.run(env, until, on_episode)
    }
}

impl CustomSpec<'_> {
    /// What a checkpoint of this run is checked against: every setting that changes its
    /// results.
    fn identity(&self) -> String {
        format!(
            "custom {} variant {} seed {} steps {} {:?}",
            self.environment,
            self.variant.name(),
            self.seed,
            self.steps,
            self.learning
        )
    }
}

/// Trains `spec` on `env`, calling `on_episode` after every episode. With `dir`, `log.csv`
/// grows there during training, and `log.csv` and `policy.phrl` are written at the end, each
/// atomically. The caller claims the folder first. With `ck` (in `dir`), a checkpoint is
/// saved at the first episode start after every `ck.every` steps, and a run that `ck.resume`s
/// continues from the folder's checkpoint: its log and policy are the bytes an uninterrupted
/// run writes. With `eval`, the policy so far is evaluated greedily through the runtime on
/// `env` itself at episode starts (then `env` is put back to the episode start with
/// [`Environment::load_state`], checked bit for bit), and `eval.csv` grows beside the log.
pub fn train<E: Environment + ?Sized>(
    env: &mut E,
    spec: &CustomSpec<'_>,
    dir: Option<&Path>,
    ck: Option<Checkpointing<'_>>,
    eval: Option<Evaluation>,
    on_episode: impl FnMut(&EpisodeRecord),
) -> Result<CustomOutput> {
    let provenance = |algorithm| Provenance {
        environment: spec.environment,
        algorithm,
        seed: spec.seed,
        training_steps: spec.steps,
        trainer_version: TRAINER_VERSION,
    };
    match &spec.learning {
        Learning::Dqn(config) => {
            let config = DqnConfig {
                steps: spec.steps,
                ..config.clone()
            };
            let meta = PolicyMeta {
                head: Head::QValues,
                action_bounds: None,
                estimator: None,
                provenance: provenance(crate::algos::dqn::Dqn::ALGORITHM),
            };
            drive(
                env,
                spec,
                (dir, ck, eval),
                on_episode,
                |env| DqnTraining::new(env, spec.variant, config, spec.seed),
                |t: &DqnTraining<_>| t.agent().policy_bytes(&meta),
            )
        }
        Learning::ActorCritic(config) => {
            let par = par_from_threads(spec.threads.max(1));
            drive(
                env,
                spec,
                (dir, ck, eval),
                on_episode,
                |env| {
                    ActorCriticTraining::new(
                        env,
                        spec.variant,
                        spec.variant,
                        *config,
                        spec.seed,
                        par,
                    )
                },
                |t: &ActorCriticTraining| t.policy_bytes(provenance(config.learner.name()), None),
            )
        }
    }
}

/// Where a run's outputs go: its folder, its checkpoints and its evaluations.
type Outputs<'a> = (
    Option<&'a Path>,
    Option<Checkpointing<'a>>,
    Option<Evaluation>,
);

/// Whether `env`'s observation is bit for bit `saved`.
fn same_observation<E: Environment + ?Sized>(env: &E, saved: &[f32]) -> bool {
    let now = env.observation();
    now.len() == saved.len()
        && now
            .iter()
            .zip(saved)
            .all(|(a, b)| a.to_bits() == b.to_bits())
}

/// The error for an environment whose `reset(seed)` did not give the saved start back.
fn not_determined(what: &str) -> Error {
    Error::Checkpoint(format!(
        "{what}: the environment's reset(seed) gave another observation than the saved one, so \
         the run cannot resume exactly (does reset(seed=...) determine the environment's state?)"
    ))
}

/// The greedy evaluation of `policy` on `env` at `step`. With `restore`, `env` is at an
/// episode start, to which it is put back (and checked) afterwards; the run's last
/// evaluation leaves it as it is.
fn evaluate<E: Environment + ?Sized>(
    env: &mut E,
    policy: &[u8],
    e: Evaluation,
    step: u64,
    restore: bool,
) -> Result<EvalPoint> {
    let p = phaserl_runtime::Policy::from_bytes(policy)?;
    let start = if restore {
        Some((env.save_state()?, env.observation().to_vec()))
    } else {
        None
    };
    let stats = crate::experiments::eval::evaluate(env, Some(&p), e.episodes, e.seed)?;
    if let Some((state, observation)) = start {
        env.load_state(&state)?;
        if !same_observation(env, &observation) {
            return Err(not_determined("evaluation during training"));
        }
    }
    Ok(EvalPoint {
        env_step: step,
        mean_return: stats.ret.mean,
        mean_steps: stats.steps.mean,
    })
}

/// The run's loop over either learner: fresh or resumed, checkpointed and evaluated at
/// episode starts.
fn drive<E: Environment + ?Sized, T: Training>(
    env: &mut E,
    spec: &CustomSpec<'_>,
    (dir, ck, eval): Outputs<'_>,
    mut on_episode: impl FnMut(&EpisodeRecord),
    fresh: impl FnOnce(&mut E) -> Result<T>,
    policy: impl Fn(&T) -> Result<Vec<u8>>,
) -> Result<CustomOutput> {
    let identity = spec.identity();
    let mut resumed_at = None;
    let (mut t, mut episodes, mut evals) = match ck {
        Some(c) if c.resuming() => {
            let saved: Checkpoint<T, Vec<EpisodeRecord>, Vec<EvalPoint>> =
                crate::files::checkpoint::load(c.dir, &identity)?;
            env.load_state(&saved.env_state)?;
            if !same_observation(env, &saved.observation) {
                let file = crate::files::checkpoint::path(c.dir);
                return Err(not_determined(&file.display().to_string()));
            }
            resumed_at = Some(saved.training.steps_done());
            (saved.training, saved.episodes, saved.evals)
        }
        _ => (fresh(env)?, Vec::new(), Vec::new()),
    };
    let mut logs = dir
        .map(|d| LiveLogs::start(d, &episodes, eval.map(|_| evals.as_slice())))
        .transpose()?;
    let mut record =
        |episodes: &mut Vec<EpisodeRecord>, logs: &mut Option<LiveLogs>, e: &EpisodeRecord| {
            episodes.push(*e);
            if let Some(l) = logs {
                l.episode(e);
            }
            on_episode(e);
        };
    let total = spec.steps;
    let ck_every = ck.map_or(0, |c| c.every);
    let eval_every = eval.map_or(0, |e| e.every);
    let mut last_checkpoint = resumed_at.unwrap_or(0);
    while t.steps_done() < total {
        let step = t.steps_done();
        let until = run::next_multiple(step, ck_every)
            .min(run::next_multiple(step, eval_every))
            .min(total);
        t.run_until(env, until, |e| record(&mut episodes, &mut logs, e))?;
        if ck_every == 0 && eval_every == 0 {
            continue;
        }
        // On to the next episode's start, where the environment's state is its seeded reset.
        while !t.at_episode_start() && t.steps_done() < total {
            let next = t.steps_done() + 1;
            t.run_until(env, next, |e| record(&mut episodes, &mut logs, e))?;
        }
        let step = t.steps_done();
        if step >= total {
            break;
        }
        let last_eval = evals.last().map_or(0, |p| p.env_step);
        if let Some(e) = eval.filter(|e| e.every > 0 && step / e.every > last_eval / e.every) {
            let point = evaluate(env, &policy(&t)?, e, step, true)?;
            evals.push(point);
            if let Some(l) = &mut logs {
                l.evaluated(&point);
            }
        }
        if let Some(c) = ck.filter(|c| c.every > 0 && step / c.every > last_checkpoint / c.every) {
            let saved = Checkpoint {
                training: &t,
                env_state: env.save_state()?,
                observation: env.observation().to_vec(),
                episodes: &episodes,
                evals: &evals,
            };
            crate::files::checkpoint::save(c.dir, &identity, &saved)?;
            last_checkpoint = step;
        }
    }
    let evaluating = eval.filter(|e| e.every > 0);
    if let Some(e) = evaluating.filter(|_| evals.last().map(|p| p.env_step) != Some(total)) {
        let point = evaluate(env, &policy(&t)?, e, total, false)?;
        evals.push(point);
        if let Some(l) = &mut logs {
            l.evaluated(&point);
        }
    }
    if let Some(l) = &mut logs {
        l.check()?;
    }
    let policy = policy(&t)?;
    if let Some(d) = dir {
        run::write_files(d, &episodes, &policy)?;
        if evaluating.is_some() {
            crate::files::policy_file::write_atomic(
                &d.join("eval.csv"),
                crate::experiments::logs::evals_csv(&evals).as_bytes(),
            )?;
        }
    }
    Ok(CustomOutput {
        run: RunOutput {
            episodes,
            policy,
            resumed_at,
        },
        evals,
    })
}
