//! DQN (Mnih et al. 2015) with a plain, input-phase or phase-functioned Q-network: experience
//! replay, a target network copied every `target_period` steps, epsilon-greedy exploration, a
//! Huber (or squared) TD loss and Adam.

use phaserl_export::{Activation, Variant};
use phaserl_runtime::Action;
use phaserl_runtime::math::argmax;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::Result;
use crate::algos::EpisodeRecord;
use crate::algos::replay::{Batch, ReplayBuffer, Transition};
use crate::envs::{ActionSpace, Environment, checked};
use crate::files::policy_file::{self, PolicyMeta};
use crate::nn::{Adam, Mlp, MlpCache, Par};

/// DQN's hyperparameters. The defaults are the ones every table in `results/` uses, identical
/// for every variant. The paper fixes the network (8-8 ReLU, linear output), Adam at 1e-4, the
/// squared TD error and 50,000 iterations (here: environment steps, each followed by four
/// gradient updates once learning starts); the rest is the usual DQN practice scaled to that
/// budget. One update per step learned too slowly to reach a goal reliably in 50,000 steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DqnConfig {
    /// Environment steps (one gradient update per step once learning starts).
    pub steps: u64,
    /// Hidden layer widths.
    pub hidden: Vec<usize>,
    /// Adam learning rate.
    pub lr: f64,
    /// Discount.
    pub gamma: f32,
    /// Minibatch size.
    pub batch: usize,
    /// Replay capacity (the whole run fits: nothing is forgotten in 50k steps).
    pub replay: usize,
    /// Steps of pure exploration before the first update.
    pub learning_starts: u64,
    /// Steps between target-network copies (`tau` in the paper).
    pub target_period: u64,
    /// Exploration rate at the start.
    pub epsilon_start: f32,
    /// Exploration rate after the decay.
    pub epsilon_end: f32,
    /// Steps over which epsilon decays linearly.
    pub epsilon_decay: u64,
    /// Huber loss (delta 1) if true, the paper's squared error otherwise.
    pub huber: bool,
    /// Gradient updates per environment step once learning has started.
    pub updates_per_step: u32,
}

impl Default for DqnConfig {
    fn default() -> Self {
        DqnConfig {
            steps: 50_000,
            hidden: vec![8, 8],
            lr: 1e-4,
            gamma: 0.99,
            batch: 32,
            replay: 50_000,
            learning_starts: 1_000,
            target_period: 500,
            epsilon_start: 1.0,
            epsilon_end: 0.05,
            epsilon_decay: 25_000,
            huber: false,
            updates_per_step: 4,
        }
    }
}

impl DqnConfig {
    /// DRQN's defaults: DQN's, except one update per step, since each update already trains on
    /// a batch of whole sequences (32 x 8 steps, twice the 4 x 32 steps DQN's four updates see).
    pub fn drqn() -> Self {
        DqnConfig {
            updates_per_step: 1,
            ..DqnConfig::default()
        }
    }

    /// Epsilon after `step` steps: linear from start to end over `epsilon_decay` steps.
    pub fn epsilon(&self, step: u64) -> f32 {
        let f = (step as f64 / self.epsilon_decay.max(1) as f64).min(1.0) as f32;
        self.epsilon_start + f * (self.epsilon_end - self.epsilon_start)
    }
}

/// What the epsilon-greedy training loop ([`DqnTraining`]) needs from a Q-learning agent, so
/// DQN and DRQN share one loop, one checkpoint format and one log.
pub trait QAgent: Clone + Serialize + DeserializeOwned {
    /// The algorithm's name in policy files' provenance and on the command line.
    const ALGORITHM: &'static str;
    /// Hyperparameters.
    fn config(&self) -> &DqnConfig;
    /// The online network as policy-file bytes.
    fn policy_bytes(&self, meta: &PolicyMeta<'_>) -> Result<Vec<u8>>;
    /// A new episode starts (a recurrent agent forgets its state).
    fn begin_episode(&mut self) {}
    /// The greedy action at this step (ties to the lowest index, as on the device).
    fn greedy(&mut self, obs: &[f32], phase: f32) -> Result<usize>;
    /// This step's action is random: a recurrent agent still reads the observation.
    fn observe(&mut self, _obs: &[f32], _phase: f32) -> Result<()> {
        Ok(())
    }
    /// One gradient step on what `replay` holds; returns the loss.
    fn update(&mut self, replay: &ReplayBuffer, rng: &mut Xoshiro256PlusPlus) -> Result<f32>;
    /// Copies the online network into the target network.
    fn sync_target(&mut self);
}

/// The Q-network, its target copy and the optimiser.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Dqn {
    /// Hyperparameters.
    pub config: DqnConfig,
    online: Mlp<f32>,
    target: Mlp<f32>,
    opt: Adam<f32>,
    #[serde(skip)]
    grads: Vec<f32>,
    #[serde(skip)]
    cache: MlpCache<f32>,
    #[serde(skip)]
    target_cache: MlpCache<f32>,
    #[serde(skip)]
    act_cache: MlpCache<f32>,
    #[serde(skip)]
    batch: Batch,
}

impl Dqn {
    /// A fresh agent for `obs`-wide observations and `actions` actions.
    pub fn new(
        variant: Variant,
        obs: usize,
        actions: usize,
        config: DqnConfig,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Self> {
        let mut widths = vec![obs];
        widths.extend(&config.hidden);
        widths.push(actions);
        let mut acts = vec![Activation::Relu; config.hidden.len()];
        acts.push(Activation::Linear);
        let online = Mlp::new(variant, &widths, &acts, rng)?;
        Ok(Dqn {
            opt: Adam::new(online.params().len(), config.lr),
            grads: vec![0.0; online.params().len()],
            target: online.clone(),
            online,
            config,
            cache: MlpCache::default(),
            target_cache: MlpCache::default(),
            act_cache: MlpCache::default(),
            batch: Batch::default(),
        })
    }

    /// The online network (what gets exported).
    pub fn network(&self) -> &Mlp<f32> {
        &self.online
    }

    /// The target network.
    pub fn target_network(&self) -> &Mlp<f32> {
        &self.target
    }
}

impl QAgent for Dqn {
    const ALGORITHM: &'static str = "dqn";

    fn config(&self) -> &DqnConfig {
        &self.config
    }

    fn policy_bytes(&self, meta: &PolicyMeta<'_>) -> Result<Vec<u8>> {
        policy_file::encode(&self.online, meta)
    }

    fn sync_target(&mut self) {
        self.target
            .params_mut()
            .copy_from_slice(self.online.params());
    }

    fn greedy(&mut self, obs: &[f32], phase: f32) -> Result<usize> {
        Ok(argmax(self.online.forward(
            obs,
            &[phase],
            1,
            &mut self.act_cache,
            Par::Seq,
        )?))
    }

    /// One gradient step on a batch of single transitions; returns the mean loss.
    fn update(&mut self, replay: &ReplayBuffer, rng: &mut Xoshiro256PlusPlus) -> Result<f32> {
        let n = self.config.batch;
        replay.sample(rng, n, &mut self.batch);
        let b = &self.batch;
        let q_next = self.target.forward(
            &b.next_obs,
            &b.next_phases,
            n,
            &mut self.target_cache,
            Par::Seq,
        )?;
        let na = self.online.output_dim();
        let y: Vec<f32> = (0..n)
            .map(|i| {
                let best = q_next[i * na..(i + 1) * na]
                    .iter()
                    .copied()
                    .fold(f32::NEG_INFINITY, f32::max);
                b.rewards[i] + self.config.gamma * (1.0 - b.done[i]) * best
            })
            .collect();
        let q = self
            .online
            .forward(&b.obs, &b.phases, n, &mut self.cache, Par::Seq)?;
        let mut d_q = vec![0.0f32; n * na];
        let mut loss = 0.0;
        for i in 0..n {
            let a = (b.actions[i] as usize).min(na - 1);
            let delta = q[i * na + a] - y[i];
            let (l, g) = if self.config.huber && delta.abs() > 1.0 {
                (delta.abs() - 0.5, delta.signum())
            } else {
                (0.5 * delta * delta, delta)
            };
            loss += l;
            d_q[i * na + a] = g / n as f32;
        }
        // Zero: the last Adam step cleared it.
        self.grads.resize(self.online.params().len(), 0.0);
        self.online
            .backward(&mut self.cache, &d_q, Some(&mut self.grads), None, Par::Seq);
        self.opt.step(self.online.params_mut(), &mut self.grads, 1);
        Ok(loss / n as f32)
    }
}

/// A DQN or DRQN training run in progress: the agent, its replay buffer, its random source and
/// where the current episode stands. Serialisable, so a run can stop at any step and resume
/// with the same result as never stopping.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(bound = "A: QAgent")]
pub struct DqnTraining<A = Dqn> {
    agent: A,
    replay: ReplayBuffer,
    rng: Xoshiro256PlusPlus,
    actions: usize,
    step: u64,
    episode: u64,
    episode_steps: u32,
    episode_return: f32,
    start_phase: f32,
    obs: Vec<f32>,
}

impl DqnTraining<Dqn> {
    /// A fresh DQN run on `env` (which it resets with a seed derived from `seed`).
    pub fn new<E: Environment + ?Sized>(
        env: &mut E,
        variant: Variant,
        config: DqnConfig,
        seed: u64,
    ) -> Result<Self> {
        Self::with_agent(env, seed, |obs, actions, rng| {
            Dqn::new(variant, obs, actions, config, rng)
        })
    }
}

impl<A: QAgent> DqnTraining<A> {
    /// A fresh run on `env` (which it resets with a seed derived from `seed`) of the agent that
    /// `make(observation width, actions, rng)` builds from the run's random source.
    pub fn with_agent<E: Environment + ?Sized>(
        env: &mut E,
        seed: u64,
        make: impl FnOnce(usize, usize, &mut Xoshiro256PlusPlus) -> Result<A>,
    ) -> Result<Self> {
        let ActionSpace::Discrete(actions) = env.action_space() else {
            return Err(crate::Error::Mismatch(
                "Q-learning needs a discrete action space".into(),
            ));
        };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut agent = make(env.observation_dim(), actions, &mut rng)?;
        let replay = ReplayBuffer::new(agent.config().replay, env.observation_dim(), 1);
        env.reset(Some(seed ^ 0x9e37_79b9_7f4a_7c15));
        checked(env)?;
        agent.begin_episode();
        Ok(DqnTraining {
            agent,
            replay,
            rng,
            actions,
            step: 0,
            episode: 0,
            episode_steps: 0,
            episode_return: 0.0,
            start_phase: env.phase(),
            obs: env.observation().to_vec(),
        })
    }

    /// Environment steps taken.
    pub fn steps_done(&self) -> u64 {
        self.step
    }

    /// Whether no step of the episode in progress is taken yet: the environment is as its last
    /// reset left it (where a run on a caller's environment checkpoints).
    pub fn at_episode_start(&self) -> bool {
        self.episode_steps == 0
    }

    /// Whether all `config.steps` steps are done.
    pub fn finished(&self) -> bool {
        self.step >= self.agent.config().steps
    }

    /// The agent.
    pub fn agent(&self) -> &A {
        &self.agent
    }

    /// Runs until `until` steps are done (or the run's end); `on_episode` sees every finished
    /// episode.
    pub fn run<E: Environment + ?Sized>(
        &mut self,
        env: &mut E,
        until: u64,
        mut on_episode: impl FnMut(&EpisodeRecord),
    ) -> Result<()> {
        let until = until.min(self.agent.config().steps);
        while self.step < until {
            let c = self.agent.config();
            let phase = env.phase();
            let explore = self.rng.random::<f32>() < c.epsilon(self.step);
            let a = if explore {
                self.agent.observe(&self.obs, phase)?;
                self.rng.random_range(0..self.actions)
            } else {
                self.agent.greedy(&self.obs, phase)?
            };
            let s = env.step(Action::Discrete(a));
            checked(env)?;
            self.replay.push(Transition {
                obs: &self.obs,
                phase,
                action: &[a as f32],
                reward: s.reward,
                next_obs: env.observation(),
                next_phase: env.phase(),
                terminated: s.terminated,
                truncated: s.truncated,
            });
            self.step += 1;
            self.episode_steps += 1;
            self.episode_return += s.reward;
            if s.terminated || s.truncated {
                on_episode(&EpisodeRecord {
                    index: self.episode,
                    env_step: self.step,
                    start_phase: self.start_phase,
                    steps: self.episode_steps,
                    ret: self.episode_return,
                });
                self.episode += 1;
                (self.episode_steps, self.episode_return) = (0, 0.0);
                env.reset(None);
                checked(env)?;
                self.agent.begin_episode();
                self.start_phase = env.phase();
            }
            self.obs.clear();
            self.obs.extend_from_slice(env.observation());
            let c = self.agent.config();
            let (learn, updates, sync) = (
                self.step >= c.learning_starts,
                c.updates_per_step,
                self.step.is_multiple_of(c.target_period.max(1)),
            );
            if learn {
                for _ in 0..updates {
                    self.agent.update(&self.replay, &mut self.rng)?;
                }
            }
            if sync {
                self.agent.sync_target();
            }
        }
        Ok(())
    }
}

/// Trains a DQN agent on `env` for `config.steps` steps. `on_episode` sees every finished
/// episode (for logs and progress bars). Everything random flows from `seed`.
pub fn train<E: Environment + ?Sized>(
    env: &mut E,
    variant: Variant,
    config: DqnConfig,
    seed: u64,
    on_episode: impl FnMut(&EpisodeRecord),
) -> Result<Dqn> {
    let steps = config.steps;
    let mut t = DqnTraining::new(env, variant, config, seed)?;
    t.run(env, steps, on_episode)?;
    Ok(t.agent)
}
