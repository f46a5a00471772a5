//! DRQN (Hausknecht and Stone 2015) with a plain, input-phase or phase-functioned GRU: the
//! paper's Phase-DRQN when the GRU and the layers after it are phase-functioned (equation 4).
//!
//! How the hidden state is handled, in training and in acting:
//! - **Acting**: the state starts at zero at every episode's first step and is carried from step
//!   to step, also on exploratory steps (the network reads every observation), exactly as the
//!   runtime's [`Policy::step`](phaserl_runtime::Policy::step) does on a device after `reset`.
//! - **Learning**: sequences of [`SequenceConfig::length`] consecutive steps of one episode start
//!   at uniformly drawn steps ("bootstrapped random updates"). Both the online and the target
//!   network run each sequence from a zero state; the target network runs one step further, so
//!   the target at every step `t` is `r_t + gamma max_a Q(o_{t+1}, h_{t+1}, a; p_{t+1}, beta_hat)`.
//!   The loss is the paper's `1/2 sum_t (Q(o_t, h_t, a_t; p_t, beta) - y_t)^2`, averaged over the
//!   batch's sequences. The first [`SequenceConfig::burn_in`] steps only build up the state and
//!   are left out of the loss (0 by default: every step counts, as in Hausknecht and Stone).
//!   Steps past an episode's end are padding and masked out.

use phaserl_export::{Activation, Variant};
use phaserl_runtime::math::argmax;
use rand::rngs::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::Result;
use crate::algos::dqn::{DqnConfig, QAgent};
use crate::algos::replay::{ReplayBuffer, SequenceBatch};
use crate::files::policy_file::{self, PolicyMeta};
use crate::nn::{Adam, Par, RecurrentCache, RecurrentNet};

/// How DRQN cuts its training sequences.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SequenceConfig {
    /// Steps per training sequence.
    pub length: usize,
    /// Leading steps of each sequence that only build the hidden state (no loss).
    pub burn_in: usize,
}

impl Default for SequenceConfig {
    fn default() -> Self {
        SequenceConfig {
            length: 8,
            burn_in: 0,
        }
    }
}

/// The recurrent Q-network, its target copy, the optimiser and the acting state.
///
/// The network is `config.hidden`: its first width is the GRU (the recurrent hidden layer),
/// the rest are ReLU layers, then a linear output per action. The paper's 8-8 becomes a GRU of
/// 8 units followed by an 8-unit ReLU layer.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Drqn {
    config: DqnConfig,
    sequence: SequenceConfig,
    online: RecurrentNet<f32>,
    target: RecurrentNet<f32>,
    opt: Adam<f32>,
    /// The acting state (saved with checkpoints, so a resumed run acts as an uninterrupted one).
    hidden: Vec<f32>,
    #[serde(skip)]
    grads: Vec<f32>,
    #[serde(skip)]
    cache: RecurrentCache<f32>,
    #[serde(skip)]
    target_cache: RecurrentCache<f32>,
    #[serde(skip)]
    act_cache: RecurrentCache<f32>,
    #[serde(skip)]
    batch: SequenceBatch,
}

impl Drqn {
    /// A fresh agent for `obs`-wide observations and `actions` actions.
    pub fn new(
        variant: Variant,
        obs: usize,
        actions: usize,
        config: DqnConfig,
        sequence: SequenceConfig,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Self> {
        let Some((&gru, rest)) = config.hidden.split_first() else {
            return Err(crate::Error::Usage(
                "DRQN needs at least one hidden layer (the GRU)".into(),
            ));
        };
        if sequence.length == 0 || sequence.burn_in >= sequence.length {
            return Err(crate::Error::Usage(format!(
                "a training sequence needs at least one step after its burn-in (length {}, burn-in {})",
                sequence.length, sequence.burn_in
            )));
        }
        let mut widths = rest.to_vec();
        widths.push(actions);
        let mut acts = vec![Activation::Relu; rest.len()];
        acts.push(Activation::Linear);
        let online = RecurrentNet::new(variant, obs, gru, &widths, &acts, rng)?;
        Ok(Drqn {
            opt: Adam::new(online.params().len(), config.lr),
            grads: vec![0.0; online.params().len()],
            target: online.clone(),
            online,
            hidden: vec![0.0; gru],
            config,
            sequence,
            cache: RecurrentCache::default(),
            target_cache: RecurrentCache::default(),
            act_cache: RecurrentCache::default(),
            batch: SequenceBatch::default(),
        })
    }

    /// The online network (what gets exported).
    pub fn network(&self) -> &RecurrentNet<f32> {
        &self.online
    }

    /// The target network.
    pub fn target_network(&self) -> &RecurrentNet<f32> {
        &self.target
    }

    /// How training sequences are cut.
    pub fn sequence(&self) -> SequenceConfig {
        self.sequence
    }

    /// The online network's outputs at this step, advancing the acting state.
    fn step(&mut self, obs: &[f32], phase: f32) -> Result<&[f32]> {
        self.online.forward_from(
            Some(&self.hidden),
            &[obs.to_vec()],
            &[vec![phase]],
            1,
            &mut self.act_cache,
            Par::Seq,
        )?;
        self.hidden.clear();
        self.hidden.extend_from_slice(self.act_cache.last_hidden());
        Ok(&self.act_cache.outputs()[0])
    }
}

impl QAgent for Drqn {
    const ALGORITHM: &'static str = "drqn";

    fn config(&self) -> &DqnConfig {
        &self.config
    }

    fn policy_bytes(&self, meta: &PolicyMeta<'_>) -> Result<Vec<u8>> {
        policy_file::encode_recurrent(&self.online, meta)
    }

    fn begin_episode(&mut self) {
        self.hidden.fill(0.0);
    }

    fn greedy(&mut self, obs: &[f32], phase: f32) -> Result<usize> {
        Ok(argmax(self.step(obs, phase)?))
    }

    fn observe(&mut self, obs: &[f32], phase: f32) -> Result<()> {
        self.step(obs, phase).map(|_| ())
    }

    fn sync_target(&mut self) {
        self.target
            .params_mut()
            .copy_from_slice(self.online.params());
    }

    /// One gradient step on a batch of sequences; returns the loss per sequence.
    fn update(&mut self, replay: &ReplayBuffer, rng: &mut Xoshiro256PlusPlus) -> Result<f32> {
        let (n, len) = (self.config.batch, self.sequence.length);
        replay.sample_sequences(rng, n, len, &mut self.batch);
        let b = &self.batch;
        if b.sequences == 0 {
            return Ok(0.0);
        }
        self.target
            .forward_cached(&b.obs, &b.phases, n, &mut self.target_cache, Par::Seq)?;
        self.online.forward_cached(
            &b.obs[..len],
            &b.phases[..len],
            n,
            &mut self.cache,
            Par::Seq,
        )?;
        let na = self.online.output_dim();
        let (q, q_next) = (self.cache.outputs(), self.target_cache.outputs());
        let mut d_q = vec![vec![0.0f32; n * na]; len];
        let mut loss = 0.0;
        for t in self.sequence.burn_in..len {
            for i in 0..n {
                if b.mask[t][i] == 0.0 {
                    continue;
                }
                let best = q_next[t + 1][i * na..(i + 1) * na]
                    .iter()
                    .copied()
                    .fold(f32::NEG_INFINITY, f32::max);
                let y = b.rewards[t][i] + self.config.gamma * (1.0 - b.done[t][i]) * best;
                let a = (b.actions[t][i] as usize).min(na - 1);
                let delta = q[t][i * na + a] - y;
                let (l, g) = if self.config.huber && delta.abs() > 1.0 {
                    (delta.abs() - 0.5, delta.signum())
                } else {
                    (0.5 * delta * delta, delta)
                };
                loss += l;
                d_q[t][i * na + a] = g / n as f32;
            }
        }
        // Zero: the last Adam step cleared it.
        self.grads.resize(self.online.params().len(), 0.0);
        self.online
            .backward(&mut self.cache, &d_q, &mut self.grads, Par::Seq);
        self.opt.step(self.online.params_mut(), &mut self.grads, 1);
        Ok(loss / n as f32)
    }
}
