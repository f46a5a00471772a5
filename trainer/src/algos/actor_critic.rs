//! The off-policy training loop for continuous control (DDPG, TD3): act with exploration noise
//! through the runtime's action map, store every transition with its phases, and take one
//! learning step per environment step once enough is stored.

use phaserl_export::{Head, Provenance, Variant};
use phaserl_runtime::Action;
use phaserl_runtime::math::to_bounds;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::algos::EpisodeRecord;
use crate::algos::ddpg::{Ddpg, DdpgConfig};
use crate::algos::noise::{Exploration, Noise};
use crate::algos::replay::{Batch, ReplayBuffer, Transition};
use crate::envs::{ActionSpace, Environment, checked};
use crate::files::policy_file::{self, PolicyMeta};
use crate::nn::{MlpCache, Par, pair};
use crate::{Error, Result};

/// Which learner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Learner {
    /// Lillicrap et al. 2015, as the paper ran it.
    Ddpg,
    /// Fujimoto et al. 2018: twin critics, delayed actor, target smoothing.
    Td3,
}

impl Learner {
    /// `ddpg` or `td3`, as on the command line and in provenance.
    pub fn name(self) -> &'static str {
        match self {
            Learner::Ddpg => "ddpg",
            Learner::Td3 => "td3",
        }
    }
}

/// Everything the loop needs besides the networks' own hyperparameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActorCriticConfig {
    /// Which learner.
    pub learner: Learner,
    /// Minibatch size (DDPG's paper: 64; TD3's: 100).
    pub batch: usize,
    /// Replay capacity (both papers: 1e6).
    pub replay: usize,
    /// Steps of uniformly random actions before the first update.
    pub learning_starts: u64,
    /// Exploration noise on the actor's output.
    pub exploration: Exploration,
    /// The networks' hyperparameters.
    pub nets: DdpgConfig,
}

impl ActorCriticConfig {
    /// DDPG: batch 64, Ornstein-Uhlenbeck noise (0.15, 0.2), 1,000 random steps first.
    pub fn ddpg() -> Self {
        ActorCriticConfig {
            learner: Learner::Ddpg,
            batch: 64,
            replay: 1_000_000,
            learning_starts: 1_000,
            exploration: Exploration::OrnsteinUhlenbeck {
                theta: 0.15,
                sigma: 0.2,
            },
            nets: DdpgConfig::default(),
        }
    }

    /// TD3: batch 100, Gaussian noise 0.1, 1,000 random steps first.
    pub fn td3() -> Self {
        ActorCriticConfig {
            learner: Learner::Td3,
            batch: 100,
            exploration: Exploration::Gaussian { sigma: 0.1 },
            nets: DdpgConfig::td3(),
            ..ActorCriticConfig::ddpg()
        }
    }

    /// The defaults of `learner`.
    pub fn of(learner: Learner) -> Self {
        match learner {
            Learner::Ddpg => Self::ddpg(),
            Learner::Td3 => Self::td3(),
        }
    }
}

/// The episode in progress.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
struct Episode {
    steps: u32,
    ret: f32,
    start_phase: f32,
}

/// A learner, its replay and its exploration, part-way through training. It serialises (for
/// checkpoints) everything that decides what comes next: the networks, optimisers, replay
/// buffer, random source, exploration noise, step count and episodes; the batch and cache are
/// scratch, and the thread count changes no bit (set it again with [`Self::set_threads`]).
#[derive(Debug, Serialize, Deserialize)]
pub struct ActorCriticTraining {
    config: ActorCriticConfig,
    agent: Ddpg,
    replay: ReplayBuffer,
    rng: Xoshiro256PlusPlus,
    noise: Noise,
    low: Vec<f32>,
    high: Vec<f32>,
    steps: u64,
    episodes: Vec<EpisodeRecord>,
    current: Episode,
    #[serde(skip)]
    batch: Batch,
    #[serde(skip, default = "MlpCache::grouping_phases")]
    cache: MlpCache<f32>,
    #[serde(skip, default = "sequential")]
    par: Par,
}

fn sequential() -> Par {
    Par::Seq
}

impl ActorCriticTraining {
    /// Fresh networks for `env` (the actor in `variant`, the critics in `critic`), everything
    /// random drawn from `seed`; with `par` at two threads or more each update runs its
    /// independent passes side by side (the results are the same bits at every thread count).
    pub fn new<E: Environment + ?Sized>(
        env: &mut E,
        variant: Variant,
        critic: Variant,
        config: ActorCriticConfig,
        seed: u64,
        par: Par,
    ) -> Result<Self> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let (low, high) = bounds(env)?;
        let act = low.len();
        let agent = Ddpg::new(
            variant,
            critic,
            env.observation_dim(),
            act,
            config.nets,
            &mut rng,
        )?;
        let mut t = ActorCriticTraining {
            replay: ReplayBuffer::new(config.replay, env.observation_dim(), act),
            noise: Noise::new(config.exploration, act),
            low,
            high,
            config,
            agent,
            rng,
            steps: 0,
            episodes: Vec::new(),
            current: Episode::default(),
            batch: Batch::default(),
            cache: MlpCache::grouping_phases(),
            par,
        };
        env.reset(Some(seed));
        checked(env)?;
        t.current.start_phase = env.phase();
        Ok(t)
    }

    /// Environment steps taken.
    pub fn steps_done(&self) -> u64 {
        self.steps
    }

    /// Whether no step of the episode in progress is taken yet: the environment is as its last
    /// reset left it (where a run on a caller's environment checkpoints).
    pub fn at_episode_start(&self) -> bool {
        self.current.steps == 0
    }

    /// Runs each update's independent passes on `par`'s threads from now on (the same bits at
    /// every count).
    pub fn set_threads(&mut self, par: Par) {
        self.par = par;
    }

    /// Every finished episode so far.
    pub fn episodes(&self) -> &[EpisodeRecord] {
        &self.episodes
    }

    /// The learner.
    pub fn agent(&self) -> &Ddpg {
        &self.agent
    }

    /// The learner, to update outside the loop (a peer's check of one update).
    pub fn agent_mut(&mut self) -> &mut Ddpg {
        &mut self.agent
    }

    /// The replay buffer.
    pub fn replay_mut(&mut self) -> &mut ReplayBuffer {
        &mut self.replay
    }

    /// Goes on with `agent` (the fine-tuning switch): the replay, the step count and the log
    /// carry over; the episode in progress is cut here and logged, and a new one starts.
    pub fn switch_agent<E: Environment + ?Sized>(
        &mut self,
        env: &mut E,
        agent: Ddpg,
        config: ActorCriticConfig,
    ) {
        if self.current.steps > 0 {
            self.finish_episode();
        }
        self.continue_with(agent, config);
        env.reset(None);
        self.noise.reset();
        self.current.start_phase = env.phase();
    }

    /// Goes on with `agent` at `config` in the middle of the episode in progress (a branch that
    /// keeps the networks' variants): the environment, the episode, the exploration noise and
    /// everything else carry on.
    pub fn continue_with(&mut self, agent: Ddpg, config: ActorCriticConfig) {
        self.agent = agent;
        self.config = config;
    }

    fn finish_episode(&mut self) {
        self.episodes.push(EpisodeRecord {
            index: self.episodes.len() as u64,
            env_step: self.steps,
            start_phase: self.current.start_phase,
            steps: self.current.steps,
            ret: self.current.ret,
        });
        self.current = Episode::default();
    }

    /// Trains until `until` environment steps are done, calling `on_episode` after every
    /// finished episode.
    pub fn run<E: Environment + ?Sized>(
        &mut self,
        env: &mut E,
        until: u64,
        on_episode: impl FnMut(&EpisodeRecord),
    ) -> Result<()> {
        match self.par {
            // The updates' side-by-side passes need a helper thread; one serves the whole run.
            Par::Rayon(n) if n.get() > 1 => {
                pair::with_helper(|| self.run_steps(env, until, on_episode))
            }
            _ => self.run_steps(env, until, on_episode),
        }
    }

    fn run_steps<E: Environment + ?Sized>(
        &mut self,
        env: &mut E,
        until: u64,
        mut on_episode: impl FnMut(&EpisodeRecord),
    ) -> Result<()> {
        let act = self.low.len();
        let (mut net_action, mut env_action) = (vec![0.0f32; act], vec![0.0f32; act]);
        let mut obs = Vec::new();
        while self.steps < until {
            obs.clear();
            obs.extend_from_slice(env.observation());
            let phase = env.phase();
            if self.steps < self.config.learning_starts {
                for a in &mut net_action {
                    *a = self.rng.random_range(-1.0..=1.0);
                }
            } else {
                let y = self
                    .agent
                    .actor()
                    .forward(&obs, &[phase], 1, &mut self.cache, Par::Seq)?;
                let noise = self.noise.sample(&mut self.rng);
                for ((a, &y), &n) in net_action.iter_mut().zip(y).zip(noise) {
                    *a = (y + n).clamp(-1.0, 1.0);
                }
            }
            for ((e, &y), (&l, &h)) in env_action
                .iter_mut()
                .zip(&net_action)
                .zip(self.low.iter().zip(&self.high))
            {
                *e = to_bounds(y, l, h);
            }
            let step = env.step(Action::Continuous(&env_action));
            checked(env)?;
            self.replay.push(Transition {
                obs: &obs,
                phase,
                action: &net_action,
                reward: step.reward,
                next_obs: env.observation(),
                next_phase: env.phase(),
                terminated: step.terminated,
                truncated: step.truncated,
            });
            self.steps += 1;
            self.current.steps += 1;
            self.current.ret += step.reward;
            if self.steps > self.config.learning_starts {
                self.replay
                    .sample(&mut self.rng, self.config.batch, &mut self.batch);
                self.agent.update(&self.batch, &mut self.rng, self.par)?;
            }
            if step.terminated || step.truncated {
                self.finish_episode();
                if let Some(e) = self.episodes.last() {
                    on_episode(e);
                }
                env.reset(None);
                checked(env)?;
                self.noise.reset();
                self.current.start_phase = env.phase();
            }
        }
        Ok(())
    }

    /// The actor as policy-file bytes, with the environment's action bounds.
    pub fn policy_bytes(
        &self,
        provenance: Provenance<'_>,
        estimator: Option<phaserl_export::EstimatorSpec>,
    ) -> Result<Vec<u8>> {
        policy_file::encode(
            self.agent.actor(),
            &PolicyMeta {
                head: Head::Actor,
                action_bounds: Some((&self.low, &self.high)),
                estimator,
                provenance,
            },
        )
    }
}

/// The task's action bounds; a discrete task is refused.
fn bounds<E: Environment + ?Sized>(env: &E) -> Result<(Vec<f32>, Vec<f32>)> {
    match env.action_space() {
        ActionSpace::Continuous { low, high } => Ok((low, high)),
        ActionSpace::Discrete(_) => Err(Error::Mismatch(
            "DDPG and TD3 need a continuous task (hopper-v5, walker2d-v5)".into(),
        )),
    }
}
