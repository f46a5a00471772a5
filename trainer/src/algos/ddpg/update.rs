//! What one update works with: the networks and their targets, the scratch of each pass, the
//! bootstrap targets, and DDPG's critic step split over two threads.

use serde::{Deserialize, Serialize};

use super::critic::{Critic, CriticCache, backward_body};
use crate::Result;
use crate::algos::replay::Batch;
use crate::nn::{Adam, Mlp, MlpCache, Par, SoftTarget, pair};

/// Caches and buffers of an update, one cache per network pass that can run alongside another.
#[derive(Debug)]
pub(super) struct Workspace {
    pub(super) actor: MlpCache<f32>,
    pub(super) actor_target: MlpCache<f32>,
    /// One per critic.
    pub(super) critics: Vec<CriticCache>,
    pub(super) critic_target: CriticCache,
    pub(super) actor_grads: Vec<f32>,
    /// Body then head gradients of each critic.
    pub(super) critic_grads: Vec<[Vec<f32>; 2]>,
    /// Each critic's `Q(s, a)`.
    pub(super) q: Vec<Vec<f32>>,
    pub(super) next_actions: Vec<f32>,
    pub(super) next_q: Vec<f32>,
    pub(super) targets: Vec<f32>,
    pub(super) actions: Vec<f32>,
    pub(super) d_actions: Vec<f32>,
}

impl Workspace {
    pub(super) fn new() -> Self {
        Workspace {
            actor: MlpCache::grouping_phases(),
            actor_target: MlpCache::grouping_phases(),
            critics: Vec::new(),
            critic_target: CriticCache::grouping_phases(),
            actor_grads: Vec::new(),
            critic_grads: Vec::new(),
            q: Vec::new(),
            next_actions: Vec::new(),
            next_q: Vec::new(),
            targets: Vec::new(),
            actions: Vec::new(),
            d_actions: Vec::new(),
        }
    }
}

/// The actor, one or two critics, and their targets.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct Networks {
    pub(super) actor: Mlp<f32>,
    pub(super) actor_target: Mlp<f32>,
    pub(super) critics: Vec<Critic>,
    pub(super) critic_targets: Vec<Critic>,
}

/// The bootstrap targets `y = r + gamma (1 - done) min_j Q'_j(s', mu'(s') [+ clipped noise])`.
#[allow(clippy::too_many_arguments)]
pub(super) fn td_targets(
    net: &Networks,
    b: &Batch,
    gamma: f32,
    target_noise: &[f32],
    actor: &mut MlpCache<f32>,
    critic: &mut CriticCache,
    next_actions: &mut Vec<f32>,
    next_q: &mut Vec<f32>,
    targets: &mut Vec<f32>,
) -> Result<()> {
    let n = b.len();
    next_actions.clear();
    next_actions.extend_from_slice(net.actor_target.forward(
        &b.next_obs,
        &b.next_phases,
        n,
        actor,
        Par::Seq,
    )?);
    for (a, e) in next_actions.iter_mut().zip(target_noise) {
        *a = (*a + e).clamp(-1.0, 1.0);
    }
    next_q.clear();
    for (j, target) in net.critic_targets.iter().enumerate() {
        let q = target.forward(&b.next_obs, next_actions, &b.next_phases, critic, Par::Seq)?;
        if j == 0 {
            next_q.extend_from_slice(q);
        } else {
            for (m, &q) in next_q.iter_mut().zip(q) {
                *m = m.min(q);
            }
        }
    }
    targets.clear();
    targets.extend(
        next_q
            .iter()
            .enumerate()
            .map(|(i, q)| b.rewards[i] + gamma * (1.0 - b.done[i]) * q),
    );
    Ok(())
}

/// DDPG's one critic on two threads: its head's backward pass, then its body's backward pass and
/// Adam step beside most of the head's Adam step (the head holds 96% of the parameters, and the
/// body's backward pass would otherwise leave the helper idle). The same work as
/// [`Critic::backward`] and both Adam steps one after the other, so the same bits.
#[allow(clippy::too_many_arguments)]
pub(super) fn critic_step_overlapped(
    critic: &mut Critic,
    target: Option<&mut Critic>,
    [body_opt, head_opt]: &mut [Adam<f32>; 2],
    cache: &mut CriticCache,
    d_q: &[f32],
    [g_body, g_head]: &mut [Vec<f32>; 2],
    tau: f32,
    par: Par,
) {
    critic.backward_head(cache, d_q, g_head, par);
    let width = critic.head_width();
    let Critic { body, head, .. } = critic;
    let (t_body, t_head) = match target {
        Some(t) => (
            t.body.as_mut().map(|b| following(b, tau)),
            Some(following(&mut t.head, tau)),
        ),
        None => (None, None),
    };
    // This thread's share of the head's step: with the body's work, about the helper's time.
    let at = head.params().len() / 3;
    let [here, there] = head_opt.step_parts(head.params_mut(), g_head, t_head, at);
    pair::join(
        || {
            if let Some(body) = body {
                backward_body(body, width, cache, g_body, Par::Seq);
                body_opt.step_tracked(body.params_mut(), g_body, t_body, 1);
            }
            here.run();
        },
        || there.run(),
    );
}

/// `target` as a soft target that moves `tau` of the way to its online network at each step.
pub(super) fn following(target: &mut Mlp<f32>, tau: f32) -> SoftTarget<'_, f32> {
    SoftTarget {
        params: target.params_mut(),
        tau,
    }
}

pub(super) fn threads_of(par: Par) -> usize {
    match par {
        Par::Seq => 1,
        Par::Rayon(n) => n.get(),
    }
}
