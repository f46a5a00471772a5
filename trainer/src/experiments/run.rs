//! One training run: what it trains on, and the files it leaves in its folder.

use std::fmt::Write as _;
use std::path::Path;

use phaserl_export::{Head, Provenance, Variant};
use serde::{Deserialize, Serialize};

use crate::algos::dqn::{Dqn, DqnConfig, DqnTraining, EpisodeRecord, QAgent};
use crate::algos::drqn::{Drqn, SequenceConfig};
use crate::envs::{
    Environment, FlyingWithWind, FrameStack, FreewayOnRamp, FreewaySetting, GridConfig, WindConfig,
};
use crate::policy_file::{self, PolicyMeta, TRAINER_VERSION};
use crate::{Error, Result};

/// Observation values of one grid-world frame.
pub const GRID_FRAME: usize = 10;

/// Which task, with its settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum EnvSpec {
    /// Freeway On-Ramp with a reward setting such as `8:8,pi:0`.
    Freeway {
        /// `omega1:omega2,phi1:phi2`.
        setting: String,
    },
    /// Flying with Wind.
    Wind {
        /// Push probability.
        p_wind: f32,
        /// Wind directions `k`.
        directions: u32,
    },
    /// A MuJoCo body (`hopper-v5`, `walker2d-v5`), without a phase estimator: policies that
    /// read the phase carry their own.
    Locomotion {
        /// Which body.
        body: crate::envs::Body,
    },
}

impl EnvSpec {
    /// A short name for logs, provenance and tables, e.g. `freeway:8:8,pi:0` or `wind:0.6:k8`.
    pub fn name(&self) -> String {
        match self {
            EnvSpec::Freeway { setting } => format!("freeway:{setting}"),
            EnvSpec::Wind { p_wind, directions } => format!("wind:{p_wind}:k{directions}"),
            EnvSpec::Locomotion { body } => body.name().into(),
        }
    }

    /// The environment, starting episodes at `start` (random free cells when `None`), seeded by
    /// `seed`, with `frames` stacked observations (the grid worlds; a body takes neither).
    pub fn build(
        &self,
        start: Option<(i32, i32)>,
        seed: u64,
        frames: usize,
    ) -> Result<Box<dyn Environment + Send>> {
        let grid = GridConfig {
            start,
            seed,
            ..GridConfig::default()
        };
        let env: Box<dyn Environment + Send> = match self {
            EnvSpec::Freeway { setting } => {
                Box::new(FreewayOnRamp::new(grid, FreewaySetting::parse(setting)?)?)
            }
            EnvSpec::Wind { p_wind, directions } => Box::new(FlyingWithWind::new(
                grid,
                WindConfig {
                    p_wind: *p_wind,
                    directions: *directions,
                    ..WindConfig::default()
                },
            )?),
            EnvSpec::Locomotion { body } => {
                return Ok(Box::new(crate::envs::Locomotion::new(*body, seed, None)?));
            }
        };
        Ok(if frames > 1 {
            Box::new(FrameStack::new(env, frames))
        } else {
            env
        })
    }
}

/// Everything that defines a training run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// The task.
    pub env: EnvSpec,
    /// How the phase enters the network.
    pub variant: Variant,
    /// Seed of everything random in the run.
    pub seed: u64,
    /// DQN's hyperparameters (DRQN's too).
    pub dqn: DqnConfig,
    /// `Some` for DRQN: a recurrent network trained on sequences cut this way.
    pub recurrent: Option<SequenceConfig>,
    /// Stacked frames the network sees (3 for feed-forward networks, 1 for recurrent ones).
    pub frames: usize,
}

impl RunSpec {
    /// `dqn` or `drqn`.
    pub fn algorithm(&self) -> &'static str {
        match self.recurrent {
            Some(_) => Drqn::ALGORITHM,
            None => Dqn::ALGORITHM,
        }
    }
}

/// What a finished run produced.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// Every training episode.
    pub episodes: Vec<EpisodeRecord>,
    /// The exported policy.
    pub policy: Vec<u8>,
}

/// The CSV log of a run: one line per training episode.
pub fn episodes_csv(episodes: &[EpisodeRecord]) -> String {
    let mut s = String::from("episode,env_step,start_phase,steps,return\n");
    for e in episodes {
        let _ = writeln!(
            s,
            "{},{},{},{},{}",
            e.index, e.env_step, e.start_phase, e.steps, e.ret
        );
    }
    s
}

/// A run's checkpoint file: everything needed to go on exactly where it stopped.
pub const CHECKPOINT: &str = "checkpoint.bin";

/// What a checkpoint holds: the run it belongs to, the training state, the environment's state
/// and the episodes so far.
#[derive(Serialize, Deserialize)]
#[serde(bound = "A: QAgent")]
struct Checkpoint<A> {
    env: EnvSpec,
    variant: Variant,
    seed: u64,
    frames: usize,
    dqn: DqnConfig,
    recurrent: Option<SequenceConfig>,
    training: DqnTraining<A>,
    env_state: Vec<u8>,
    episodes: Vec<EpisodeRecord>,
}

/// How a run saves and resumes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Checkpointing<'a> {
    /// Folder of `checkpoint.bin`.
    pub dir: &'a Path,
    /// Steps between checkpoints.
    pub every: u64,
    /// Start from the folder's checkpoint instead of from scratch.
    pub resume: bool,
}

/// Trains `spec`, calling `on_episode` after every episode, and returns the log and the policy.
pub fn train(spec: &RunSpec, on_episode: impl FnMut(&EpisodeRecord)) -> Result<RunOutput> {
    train_checkpointed(spec, None, on_episode)
}

/// [`train`], saving a checkpoint every `every` steps (and at the end) and optionally resuming
/// from one. A resumed run gives the same log and policy bytes as an uninterrupted one.
pub fn train_checkpointed(
    spec: &RunSpec,
    ck: Option<Checkpointing<'_>>,
    on_episode: impl FnMut(&EpisodeRecord),
) -> Result<RunOutput> {
    match spec.recurrent {
        None => train_agent(spec, ck, on_episode, |env| {
            DqnTraining::new(env, spec.variant, spec.dqn.clone(), spec.seed)
        }),
        Some(sequence) => train_agent(spec, ck, on_episode, |env| {
            DqnTraining::with_agent(env, spec.seed, |obs, actions, rng| {
                Drqn::new(spec.variant, obs, actions, spec.dqn.clone(), sequence, rng)
            })
        }),
    }
}

fn train_agent<A: QAgent>(
    spec: &RunSpec,
    ck: Option<Checkpointing<'_>>,
    mut on_episode: impl FnMut(&EpisodeRecord),
    fresh: impl FnOnce(&mut (dyn Environment + Send)) -> Result<DqnTraining<A>>,
) -> Result<RunOutput> {
    let mut env = spec.env.build(None, spec.seed, spec.frames)?;
    let (mut training, mut episodes) = match ck {
        Some(c) if c.resume => {
            let path = c.dir.join(CHECKPOINT);
            let bytes = policy_file::read(&path)?;
            let saved: Checkpoint<A> = postcard::from_bytes(&bytes)
                .map_err(|e| Error::Checkpoint(format!("{}: {e}", path.display())))?;
            if saved.env != spec.env
                || saved.variant != spec.variant
                || saved.seed != spec.seed
                || saved.frames != spec.frames
                || saved.dqn != spec.dqn
                || saved.recurrent != spec.recurrent
            {
                return Err(Error::Checkpoint(format!(
                    "{} belongs to another run (give the same flags as the run that wrote it)",
                    path.display()
                )));
            }
            env.load_state(&saved.env_state)?;
            (saved.training, saved.episodes)
        }
        _ => (fresh(&mut *env)?, Vec::new()),
    };
    let every = ck.map_or(u64::MAX, |c| c.every.max(1));
    while !training.finished() {
        let until = (training.steps_done() / every + 1).saturating_mul(every);
        training.run(&mut env, until, |e| {
            episodes.push(*e);
            on_episode(e);
        })?;
        if let Some(c) = ck {
            let saved = Checkpoint {
                env: spec.env.clone(),
                variant: spec.variant,
                seed: spec.seed,
                frames: spec.frames,
                dqn: spec.dqn.clone(),
                recurrent: spec.recurrent,
                training: training.clone(),
                env_state: env.save_state()?,
                episodes: episodes.clone(),
            };
            let bytes =
                postcard::to_allocvec(&saved).map_err(|e| Error::Checkpoint(e.to_string()))?;
            std::fs::create_dir_all(c.dir).map_err(|source| Error::Io {
                path: c.dir.display().to_string(),
                source,
            })?;
            policy_file::write_atomic(&c.dir.join(CHECKPOINT), &bytes)?;
        }
    }
    let name = spec.env.name();
    let meta = PolicyMeta {
        head: Head::QValues,
        action_bounds: None,
        estimator: None,
        provenance: Provenance {
            environment: &name,
            algorithm: A::ALGORITHM,
            seed: spec.seed,
            training_steps: spec.dqn.steps,
            trainer_version: TRAINER_VERSION,
        },
    };
    Ok(RunOutput {
        policy: training.agent().policy_bytes(&meta)?,
        episodes,
    })
}

/// Writes a run's `log.csv` and `policy.phrl` into `dir` (created if needed), each atomically.
pub fn write(dir: &Path, out: &RunOutput) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|source| Error::Io {
        path: dir.display().to_string(),
        source,
    })?;
    policy_file::write_atomic(&dir.join("log.csv"), episodes_csv(&out.episodes).as_bytes())?;
    policy_file::write_atomic(&dir.join("policy.phrl"), &out.policy)
}
