//! What one update works with: the networks and their targets, the scratch of each pass, the
//! bootstrap targets, and DDPG's critic step split over two threads.

use serde::{Deserialize, Serialize};

use super::critic::{Critic, CriticCache, backward_body};
use crate::Result;
use crate::algos::replay::Batch;
use crate::nn::{Adam, Mlp, MlpCache, Par, SoftTarget, pair};

/// Caches and buffers of an update: one pass's scratch per pass that can run alongside another.
#[derive(Debug)]
pub(super) struct Workspace {
    /// The bootstrap targets' pass.
    pub(super) target: TargetPass,
    /// The online networks' pass.
    pub(super) online: OnlinePass,
    pub(super) actor_grads: Vec<f32>,
    /// Body then head gradients of each critic.
    pub(super) critic_grads: Vec<[Vec<f32>; 2]>,
    pub(super) d_actions: Vec<f32>,
}

/// What the bootstrap targets are computed with, and the targets.
#[derive(Debug)]
pub(super) struct TargetPass {
    actor: MlpCache<f32>,
    critic: CriticCache,
    next_actions: Vec<f32>,
    next_q: Vec<f32>,
    /// `y` for every sample of the batch.
    pub(super) targets: Vec<f32>,
}

/// The online critics' `Q(s, a)` and the actor's `mu(s)` on the batch.
#[derive(Debug)]
pub(super) struct OnlinePass {
    pub(super) actor: MlpCache<f32>,
    /// One per critic.
    pub(super) critics: Vec<CriticCache>,
    /// Each critic's `Q(s, a)`.
    pub(super) q: Vec<Vec<f32>>,
    /// `mu(s)`, when the actor is due.
    pub(super) actions: Vec<f32>,
}

impl Workspace {
    pub(super) fn new() -> Self {
        Workspace {
            target: TargetPass {
                actor: MlpCache::grouping_phases(),
                critic: CriticCache::grouping_phases(),
                next_actions: Vec::new(),
                next_q: Vec::new(),
                targets: Vec::new(),
            },
            online: OnlinePass {
                actor: MlpCache::grouping_phases(),
                critics: Vec::new(),
                q: Vec::new(),
                actions: Vec::new(),
            },
            actor_grads: Vec::new(),
            critic_grads: Vec::new(),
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
pub(super) fn td_targets(
    net: &Networks,
    b: &Batch,
    gamma: f32,
    target_noise: &[f32],
    pass: &mut TargetPass,
) -> Result<()> {
    let n = b.len();
    pass.next_actions.clear();
    pass.next_actions
        .extend_from_slice(net.actor_target.forward(
            &b.next_obs,
            &b.next_phases,
            n,
            &mut pass.actor,
            Par::Seq,
        )?);
    for (a, e) in pass.next_actions.iter_mut().zip(target_noise) {
        *a = (*a + e).clamp(-1.0, 1.0);
    }
    pass.next_q.clear();
    for (j, target) in net.critic_targets.iter().enumerate() {
        let q = target.forward(
            &b.next_obs,
            &pass.next_actions,
            &b.next_phases,
            &mut pass.critic,
            Par::Seq,
        )?;
        if j == 0 {
            pass.next_q.extend_from_slice(q);
        } else {
            for (m, &q) in pass.next_q.iter_mut().zip(q) {
                *m = m.min(q);
            }
        }
    }
    pass.targets.clear();
    pass.targets.extend(
        pass.next_q
            .iter()
            .enumerate()
            .map(|(i, q)| b.rewards[i] + gamma * (1.0 - b.done[i]) * q),
    );
    Ok(())
}

/// Every online critic's `Q(s, a)` on the batch and, when the actor is due, the actor's `mu(s)`
/// (the actor does not change before its own step).
pub(super) fn online_values(
    net: &Networks,
    b: &Batch,
    actor_due: bool,
    pass: &mut OnlinePass,
) -> Result<()> {
    let critics = net.critics.len();
    pass.critics
        .resize_with(critics, CriticCache::grouping_phases);
    pass.q.resize_with(critics, Vec::new);
    for ((critic, cache), q) in net.critics.iter().zip(&mut pass.critics).zip(&mut pass.q) {
        q.clear();
        q.extend_from_slice(critic.forward(&b.obs, &b.actions, &b.phases, cache, Par::Seq)?);
    }
    if actor_due {
        pass.actions.clear();
        pass.actions.extend_from_slice(net.actor.forward(
            &b.obs,
            &b.phases,
            b.len(),
            &mut pass.actor,
            Par::Seq,
        )?);
    }
    Ok(())
}

/// The critics' loss, each critic's `mean (Q(s, a) - y)^2` summed, and its gradient with
/// respect to each critic's `Q`.
pub(super) fn critic_loss(qs: &[Vec<f32>], targets: &[f32], scale: f32) -> (f32, Vec<Vec<f32>>) {
    let mut loss = 0.0;
    for q in qs {
        loss += q
            .iter()
            .zip(targets)
            .map(|(q, y)| (q - y) * (q - y))
            .sum::<f32>()
            * scale;
    }
    let d_q = qs
        .iter()
        .map(|q| {
            q.iter()
                .zip(targets)
                .map(|(q, y)| 2.0 * (q - y) * scale)
                .collect()
        })
        .collect();
    (loss, d_q)
}

/// DDPG's one critic on two threads: its head's backward pass, then its body's backward pass and
/// Adam step beside most of the head's Adam step (the head holds 96% of the parameters, and the
/// body's backward pass would otherwise leave the helper idle). The same work as
/// [`Critic::backward`] and both Adam steps one after the other, so the same bits.
/// `targets` are the soft targets of the body and the head that follow them, when due.
pub(super) fn critic_step_overlapped(
    critic: &mut Critic,
    [t_body, t_head]: [Option<SoftTarget<'_, f32>>; 2],
    [body_opt, head_opt]: &mut [Adam<f32>; 2],
    cache: &mut CriticCache,
    d_q: &[f32],
    [g_body, g_head]: &mut [Vec<f32>; 2],
    par: Par,
) {
    critic.backward_head(cache, d_q, g_head, par);
    let width = critic.head_width();
    let Critic { body, head, .. } = critic;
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

/// The soft targets of a target critic's body (if it has one) and head, when they are due to
/// follow (`tau` given); none otherwise.
pub(super) fn following_critic(
    target: &mut Critic,
    tau: Option<f32>,
) -> [Option<SoftTarget<'_, f32>>; 2] {
    let Some(tau) = tau else {
        return [None, None];
    };
    let Critic { body, head, .. } = target;
    [
        body.as_mut().map(|b| following(b, tau)),
        Some(following(head, tau)),
    ]
}

pub(super) fn threads_of(par: Par) -> usize {
    match par {
        Par::Seq => 1,
        Par::Rayon(n) => n.get(),
    }
}
