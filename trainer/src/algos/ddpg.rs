//! The DDPG learning step (Lillicrap et al. 2015) with phase-functioned or plain networks.
//!
//! Actor: `obs -> 400 ReLU -> 300 ReLU -> act tanh`. Critic: `obs -> 400 ReLU`, then the action
//! joins the first hidden layer's output: `[h1, a] -> 300 ReLU -> 1`. The critic is two `Mlp`s:
//! the phase enters its first part as the variant says and (for `phase`) its second part through
//! the spline too; input-phase variants append the phase to the observation only once.

use phaserl_export::{Activation, Variant};
use rand::Rng;

use crate::Result;
use crate::nn::{Adam, Mlp, MlpCache, Par};

/// DDPG's hyperparameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DdpgConfig {
    /// Discount.
    pub gamma: f32,
    /// Soft target update rate.
    pub tau: f32,
    /// Actor learning rate.
    pub actor_lr: f64,
    /// Critic learning rate.
    pub critic_lr: f64,
    /// Hidden widths (the paper: 400, 300).
    pub hidden: [usize; 2],
}

impl Default for DdpgConfig {
    fn default() -> Self {
        DdpgConfig { gamma: 0.99, tau: 0.005, actor_lr: 1e-4, critic_lr: 1e-3, hidden: [400, 300] }
    }
}

/// One batch of transitions, row-major.
#[derive(Debug, Clone, Default)]
pub struct Transitions {
    /// Observations, `batch x obs`.
    pub obs: Vec<f32>,
    /// Actions taken, `batch x act`.
    pub actions: Vec<f32>,
    /// Rewards.
    pub rewards: Vec<f32>,
    /// Next observations.
    pub next_obs: Vec<f32>,
    /// 1 where the episode terminated (no bootstrap), 0 otherwise.
    pub done: Vec<f32>,
    /// Phases of `obs`.
    pub phases: Vec<f32>,
    /// Phases of `next_obs`.
    pub next_phases: Vec<f32>,
}

impl Transitions {
    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }
}

#[derive(Debug, Clone)]
struct Critic {
    body: Mlp<f32>,
    head: Mlp<f32>,
}

#[derive(Debug, Default)]
struct CriticCache {
    body: MlpCache<f32>,
    head: MlpCache<f32>,
    joined: Vec<f32>,
    d_joined: Vec<f32>,
}

impl Critic {
    fn new(variant: Variant, obs: usize, act: usize, hidden: [usize; 2], rng: &mut impl Rng) -> Result<Self> {
        let body = Mlp::new(variant, &[obs, hidden[0]], &[Activation::Relu], rng)?;
        let head_variant = match variant {
            Variant::Functioned { .. } => variant,
            _ => Variant::NoPhase,
        };
        let head = Mlp::new(head_variant, &[hidden[0] + act, hidden[1], 1], &[Activation::Relu, Activation::Linear], rng)?;
        Ok(Critic { body, head })
    }

    fn forward<'c>(&self, obs: &[f32], actions: &[f32], phases: &[f32], c: &'c mut CriticCache, par: Par) -> Result<&'c [f32]> {
        let batch = phases.len();
        let h = self.body.forward(obs, phases, batch, &mut c.body, par)?;
        let (hw, aw) = (self.body.output_dim(), actions.len() / batch.max(1));
        c.joined.clear();
        for (hr, ar) in h.chunks_exact(hw).zip(actions.chunks_exact(aw)) {
            c.joined.extend_from_slice(hr);
            c.joined.extend_from_slice(ar);
        }
        self.head.forward(&c.joined, phases, batch, &mut c.head, par)
    }

    /// Backward from `d_q`; adds parameter gradients (body then head) when `grads` is given, and
    /// returns the gradient with respect to the actions in `d_actions`.
    fn backward(&self, c: &mut CriticCache, d_q: &[f32], grads: Option<(&mut [f32], &mut [f32])>, d_actions: Option<&mut Vec<f32>>, par: Par) {
        let batch = d_q.len();
        let width = self.head.layers()[0].inputs;
        c.d_joined.resize(batch * width, 0.0);
        let hw = self.body.output_dim();
        match grads {
            Some((g_body, g_head)) => {
                self.head.backward(&mut c.head, d_q, Some(g_head), Some(&mut c.d_joined), par);
                let d_h: Vec<f32> = c.d_joined.chunks_exact(width).flat_map(|r| r[..hw].iter().copied()).collect();
                self.body.backward(&mut c.body, &d_h, Some(g_body), None, par);
            }
            // Only the action gradient is wanted: no parameter-gradient GEMMs at all.
            None => self.head.backward(&mut c.head, d_q, None, Some(&mut c.d_joined), par),
        }
        if let Some(d_a) = d_actions {
            d_a.clear();
            d_a.extend(c.d_joined.chunks_exact(width).flat_map(|r| r[hw..].iter().copied()));
        }
    }
}

/// DDPG's four networks, their optimisers and scratch.
#[derive(Debug)]
pub struct Ddpg {
    /// Hyperparameters.
    pub config: DdpgConfig,
    actor: Mlp<f32>,
    actor_target: Mlp<f32>,
    critic: Critic,
    critic_target: Critic,
    actor_opt: Adam<f32>,
    critic_body_opt: Adam<f32>,
    critic_head_opt: Adam<f32>,
    actor_grads: Vec<f32>,
    critic_body_grads: Vec<f32>,
    critic_head_grads: Vec<f32>,
    actor_cache: MlpCache<f32>,
    critic_cache: CriticCache,
}

fn soft_update(target: &mut [f32], online: &[f32], tau: f32) {
    for (t, &o) in target.iter_mut().zip(online) {
        *t += tau * (o - *t);
    }
}

impl Ddpg {
    /// Fresh networks for `obs`-dimensional observations and `act`-dimensional actions.
    pub fn new(variant: Variant, obs: usize, act: usize, config: DdpgConfig, rng: &mut impl Rng) -> Result<Self> {
        let [h0, h1] = config.hidden;
        let actor = Mlp::new(variant, &[obs, h0, h1, act], &[Activation::Relu, Activation::Relu, Activation::Tanh], rng)?;
        let critic = Critic::new(variant, obs, act, config.hidden, rng)?;
        Ok(Ddpg {
            actor_opt: Adam::new(actor.params().len(), config.actor_lr),
            critic_body_opt: Adam::new(critic.body.params().len(), config.critic_lr),
            critic_head_opt: Adam::new(critic.head.params().len(), config.critic_lr),
            actor_grads: vec![0.0; actor.params().len()],
            critic_body_grads: vec![0.0; critic.body.params().len()],
            critic_head_grads: vec![0.0; critic.head.params().len()],
            actor_target: actor.clone(),
            critic_target: critic.clone(),
            actor,
            critic,
            config,
            actor_cache: MlpCache::default(),
            critic_cache: CriticCache::default(),
        })
    }

    /// The actor, for export.
    pub fn actor(&self) -> &Mlp<f32> {
        &self.actor
    }

    /// One learning step on `batch`; returns the critic's mean squared TD error before the step.
    pub fn update(&mut self, batch: &Transitions, par: Par) -> Result<f32> {
        let n = batch.len();
        let scale = 1.0 / n as f32;
        // Targets: y = r + gamma (1 - done) Q'(s', mu'(s')).
        let next_a = self.actor_target.forward(&batch.next_obs, &batch.next_phases, n, &mut self.actor_cache, par)?.to_vec();
        let next_q = self.critic_target.forward(&batch.next_obs, &next_a, &batch.next_phases, &mut self.critic_cache, par)?;
        let y: Vec<f32> = (0..n).map(|i| batch.rewards[i] + self.config.gamma * (1.0 - batch.done[i]) * next_q[i]).collect();

        // Critic: minimise mean (Q(s, a) - y)^2.
        let q = self.critic.forward(&batch.obs, &batch.actions, &batch.phases, &mut self.critic_cache, par)?;
        let loss = q.iter().zip(&y).map(|(q, y)| (q - y) * (q - y)).sum::<f32>() * scale;
        let d_q: Vec<f32> = q.iter().zip(&y).map(|(q, y)| 2.0 * (q - y) * scale).collect();
        self.critic_body_grads.fill(0.0);
        self.critic_head_grads.fill(0.0);
        let grads = Some((self.critic_body_grads.as_mut_slice(), self.critic_head_grads.as_mut_slice()));
        self.critic.backward(&mut self.critic_cache, &d_q, grads, None, par);
        self.critic_body_opt.step(self.critic.body.params_mut(), &self.critic_body_grads);
        self.critic_head_opt.step(self.critic.head.params_mut(), &self.critic_head_grads);

        // Actor: ascend Q(s, mu(s)); only the action gradient flows back from the critic.
        let a = self.actor.forward(&batch.obs, &batch.phases, n, &mut self.actor_cache, par)?.to_vec();
        self.critic.forward(&batch.obs, &a, &batch.phases, &mut self.critic_cache, par)?;
        let d_q = vec![-scale; n];
        let mut d_a = Vec::new();
        self.critic.backward(&mut self.critic_cache, &d_q, None, Some(&mut d_a), par);
        self.actor_grads.fill(0.0);
        self.actor.backward(&mut self.actor_cache, &d_a, Some(&mut self.actor_grads), None, par);
        self.actor_opt.step(self.actor.params_mut(), &self.actor_grads);

        let tau = self.config.tau;
        soft_update(self.actor_target.params_mut(), self.actor.params(), tau);
        soft_update(self.critic_target.body.params_mut(), self.critic.body.params(), tau);
        soft_update(self.critic_target.head.params_mut(), self.critic.head.params(), tau);
        Ok(loss)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::Xoshiro256PlusPlus;

    /// On a fixed batch with terminal transitions (y = r), the critic's error falls.
    #[test]
    fn critic_fits_a_fixed_batch() {
        for variant in [Variant::NoPhase, Variant::Functioned { control_points: 4 }] {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
            let config = DdpgConfig { hidden: [32, 16], ..DdpgConfig::default() };
            let mut d = Ddpg::new(variant, 3, 2, config, &mut rng).unwrap();
            let n = 32;
            let batch = Transitions {
                obs: (0..n * 3).map(|i| ((i * 7) % 11) as f32 / 11.0).collect(),
                actions: (0..n * 2).map(|i| ((i * 5) % 9) as f32 / 9.0 - 0.5).collect(),
                rewards: (0..n).map(|i| (i as f32 * 0.3).sin()).collect(),
                next_obs: vec![0.0; n * 3],
                done: vec![1.0; n],
                phases: (0..n).map(|i| i as f32 * 0.2).collect(),
                next_phases: vec![0.0; n],
            };
            let first = d.update(&batch, Par::Seq).unwrap();
            let mut last = first;
            for _ in 0..300 {
                last = d.update(&batch, Par::Seq).unwrap();
            }
            assert!(last < 0.2 * first, "{variant:?}: critic error {first} -> {last}");
        }
    }
}
