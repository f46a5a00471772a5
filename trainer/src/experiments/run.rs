//! One training run: what it trains on, and the files it leaves in its folder.

use std::path::{Path, PathBuf};

use phaserl_export::{Head, Provenance, Variant};
use serde::{Deserialize, Serialize};

use crate::algos::EpisodeRecord;
use crate::algos::dqn::{Dqn, DqnConfig, DqnTraining, QAgent};
use crate::algos::drqn::{Drqn, SequenceConfig};
use crate::envs::{
    Environment, FlyingWithWind, FrameStack, FreewayOnRamp, GridConfig, NamedSetting, WindConfig,
};
use crate::experiments::logs::{LiveLogs, episodes_csv};
use crate::files::policy_file::{self, PolicyMeta, TRAINER_VERSION};
use crate::{Error, Result};

/// Observation values of one grid-world frame.
pub const GRID_FRAME: usize = 10;

/// Which task, with its settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum EnvSpec {
    /// Freeway On-Ramp with a reward setting such as `8:8,pi:0`.
    Freeway {
        /// `omega1:omega2,phi1:phi2`, parsed.
        setting: NamedSetting,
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
    #[cfg(feature = "mujoco")]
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
            #[cfg(feature = "mujoco")]
            EnvSpec::Locomotion { body } => body.name().into(),
        }
    }

    /// The task [`name`](Self::name) wrote (a policy's provenance): `freeway:SETTING`,
    /// `wind:P:kD`, or a body's name.
    pub fn from_name(name: &str) -> Result<Self> {
        let unknown = || Error::Usage(format!("{name:?} is not a task phaserl has"));
        if let Some(setting) = name.strip_prefix("freeway:") {
            return Ok(EnvSpec::Freeway {
                setting: NamedSetting::parse(setting)?,
            });
        }
        if let Some(rest) = name.strip_prefix("wind:") {
            let (p, k) = rest.split_once(":k").ok_or_else(unknown)?;
            return Ok(EnvSpec::Wind {
                p_wind: p.parse().map_err(|_| unknown())?,
                directions: k.parse().map_err(|_| unknown())?,
            });
        }
        #[cfg(feature = "mujoco")]
        for body in [crate::envs::Body::Hopper, crate::envs::Body::Walker2d] {
            if body.name() == name {
                return Ok(EnvSpec::Locomotion { body });
            }
        }
        Err(unknown())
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
            EnvSpec::Freeway { setting } => Box::new(FreewayOnRamp::new(grid, setting.setting())?),
            EnvSpec::Wind { p_wind, directions } => Box::new(FlyingWithWind::new(
                grid,
                WindConfig {
                    p_wind: *p_wind,
                    directions: *directions,
                    ..WindConfig::default()
                },
            )?),
            #[cfg(feature = "mujoco")]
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
pub struct GridSpec {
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

impl GridSpec {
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
    /// The step it resumed from, when it did.
    pub resumed_at: Option<u64>,
}

/// A run's checkpoint file: everything needed to go on exactly where it stopped.
pub const CHECKPOINT: &str = crate::files::checkpoint::FILE;

/// What a DQN or DRQN checkpoint holds besides the run's identity: the training state, the
/// environment's state and the episodes so far.
#[derive(Serialize, Deserialize)]
#[serde(bound = "A: QAgent")]
struct Checkpoint<A> {
    training: DqnTraining<A>,
    env_state: Vec<u8>,
    episodes: Vec<EpisodeRecord>,
}

/// How a run saves and resumes, in its folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Checkpointing<'a> {
    /// The run folder: `checkpoint.bin`, and `log.csv` (and `eval.csv`) as they grow.
    pub dir: &'a Path,
    /// Steps between checkpoints; 0 writes none.
    pub every: u64,
    /// Start from the folder's checkpoint, if it has one, instead of from scratch.
    pub resume: bool,
}

impl Checkpointing<'_> {
    /// The checkpoint to resume from, when asked to and there is one (stale temporaries of a
    /// killed write are removed either way).
    pub fn resuming(&self) -> bool {
        crate::files::checkpoint::remove_stale_temporaries(self.dir);
        self.resume && crate::files::checkpoint::path(self.dir).exists()
    }

    /// Whether a checkpoint is due after `step` steps of `total`.
    pub fn due(&self, step: u64, total: u64) -> bool {
        self.every > 0 && (step.is_multiple_of(self.every) || step >= total)
    }

    /// The next step after `step` at which a checkpoint is due (`u64::MAX` for none).
    pub fn next_after(&self, step: u64) -> u64 {
        next_multiple(step, self.every)
    }
}

/// The first multiple of `every` after `step` (`u64::MAX` when `every` is 0).
pub fn next_multiple(step: u64, every: u64) -> u64 {
    step.checked_div(every)
        .map_or(u64::MAX, |n| (n + 1).saturating_mul(every))
}

/// Trains `spec`, calling `on_episode` after every episode, and returns the log and the policy.
pub fn train(spec: &GridSpec, on_episode: impl FnMut(&EpisodeRecord)) -> Result<RunOutput> {
    train_checkpointed(spec, None, on_episode)
}

/// [`train`], saving a checkpoint every `every` steps (and at the end) and optionally resuming
/// from one. A resumed run gives the same log and policy bytes as an uninterrupted one.
pub fn train_checkpointed(
    spec: &GridSpec,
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

impl GridSpec {
    /// What a checkpoint of this run is checked against: every setting that changes its
    /// results.
    pub fn identity(&self) -> String {
        format!(
            "{} {} variant {} seed {} frames {} {:?} {:?}",
            self.algorithm(),
            self.env.name(),
            self.variant.name(),
            self.seed,
            self.frames,
            self.dqn,
            self.recurrent
        )
    }
}

fn train_agent<A: QAgent>(
    spec: &GridSpec,
    ck: Option<Checkpointing<'_>>,
    mut on_episode: impl FnMut(&EpisodeRecord),
    fresh: impl FnOnce(&mut (dyn Environment + Send)) -> Result<DqnTraining<A>>,
) -> Result<RunOutput> {
    let mut env = spec.env.build(None, spec.seed, spec.frames)?;
    let identity = spec.identity();
    let mut resumed_at = None;
    let (mut training, mut episodes) = match ck {
        Some(c) if c.resuming() => {
            let saved: Checkpoint<A> = crate::files::checkpoint::load(c.dir, &identity)?;
            env.load_state(&saved.env_state)?;
            resumed_at = Some(saved.training.steps_done());
            (saved.training, saved.episodes)
        }
        _ => (fresh(&mut *env)?, Vec::new()),
    };
    let mut logs = ck
        .map(|c| LiveLogs::start(c.dir, &episodes, None))
        .transpose()?;
    let total = spec.dqn.steps;
    while !training.finished() {
        let until = ck.map_or(u64::MAX, |c| c.next_after(training.steps_done()));
        training.run(&mut env, until, |e| {
            episodes.push(*e);
            if let Some(l) = &mut logs {
                l.episode(e);
            }
            on_episode(e);
        })?;
        if let Some(l) = &mut logs {
            l.check()?;
        }
        if let Some(c) = ck.filter(|c| c.due(training.steps_done(), total)) {
            let saved = Checkpoint {
                training: training.clone(),
                env_state: env.save_state()?,
                episodes: episodes.clone(),
            };
            crate::files::checkpoint::save(c.dir, &identity, &saved)?;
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
        resumed_at,
    })
}

/// Writes a run's `log.csv` and `policy.phrl` into `dir` (created if needed), each atomically.
/// (`log.csv` has the same bytes as the one that grew during training.)
pub fn write(dir: &Path, out: &RunOutput) -> Result<()> {
    write_files(dir, &out.episodes, &out.policy)
}

/// [`write()`] from the parts.
pub fn write_files(dir: &Path, episodes: &[EpisodeRecord], policy: &[u8]) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(Error::io(dir))?;
    policy_file::write_atomic(&dir.join("log.csv"), episodes_csv(episodes).as_bytes())?;
    policy_file::write_atomic(&dir.join("policy.phrl"), policy)
}

/// A run folder claimed by one training process: created first (so an unwritable place fails
/// before any step is trained), refused while another live process holds it (`OUT/.lock`, with
/// that process's id), and refused when it already holds files unless the run resumes or is
/// forced to replace them. The lock goes when the claim is dropped; one left by a killed process
/// is taken over.
#[derive(Debug)]
pub struct RunFolder {
    lock: PathBuf,
}

impl RunFolder {
    /// Claims `dir` for a run (`resume`: continue what is there; `force`: replace it).
    pub fn claim(dir: &Path, resume: bool, force: bool) -> Result<Self> {
        let io = |path: &Path| {
            let path = path.display().to_string();
            move |source| Error::Io { path, source }
        };
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let lock = dir.join(".lock");
        let me = std::process::id();
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&lock)
        {
            Ok(mut f) => {
                use std::io::Write as _;
                write!(f, "{me}").map_err(io(&lock))?;
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let owner = std::fs::read_to_string(&lock).unwrap_or_default();
                let owner = owner.trim().parse::<u32>().ok();
                if let Some(pid) = owner.filter(|&p| p != me)
                    && Path::new(&format!("/proc/{pid}")).exists()
                {
                    return Err(Error::Usage(format!(
                        "{} is in use by another phaserl (process {pid}); wait for it to end, or \
                         remove {} if that process is not phaserl",
                        dir.display(),
                        lock.display()
                    )));
                }
                // Left by a process that is gone (killed, say): this run takes it over.
                std::fs::write(&lock, me.to_string()).map_err(io(&lock))?;
            }
            Err(e) => return Err(io(&lock)(e)),
        }
        let claim = RunFolder { lock };
        if !resume && !force {
            let held: Vec<String> = std::fs::read_dir(dir)
                .map_err(io(dir))?
                .filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n != ".lock")
                .collect();
            if !held.is_empty() {
                return Err(Error::RunExists {
                    path: dir.display().to_string(),
                    files: held.join(", "),
                });
            }
        }
        Ok(claim)
    }
}

impl Drop for RunFolder {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.lock);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::files::checkpoint;

    #[test]
    fn resume_removes_a_killed_writes_temporary() {
        let dir = std::env::temp_dir().join(format!("phaserl-ck-tmp-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        checkpoint::save(&dir, "run", &1u8).unwrap();
        let stale = dir.join(format!(".{}.tmp4242", checkpoint::FILE));
        std::fs::write(&stale, b"half").unwrap();
        let resume = Checkpointing {
            dir: &dir,
            every: 1,
            resume: true,
        };
        assert!(resume.resuming());
        assert!(!stale.exists());
        assert_eq!(checkpoint::load::<u8>(&dir, "run").unwrap(), 1);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
