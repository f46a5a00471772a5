#!/usr/bin/env python3
"""Time one DDPG update step (Lillicrap et al. 2015) in PyTorch, float32, CPU.

Networks:
  actor : obs -> 400 ReLU -> 300 ReLU -> act tanh
  critic: obs -> 400 ReLU; concat(h1, action) -> 300 ReLU -> 1 linear
plus target copies of both.

One update = target computation (no_grad), critic MSE step (Adam lr 1e-3),
actor step maximizing Q (Adam lr 1e-4), soft target update (tau 0.005).

Prints one JSON line per (batch, threads) combination.
"""
import argparse
import copy
import json
import statistics
import time

import torch
import torch.nn as nn


class Actor(nn.Module):
    def __init__(self, obs_dim, act_dim):
        super().__init__()
        self.l1 = nn.Linear(obs_dim, 400)
        self.l2 = nn.Linear(400, 300)
        self.l3 = nn.Linear(300, act_dim)

    def forward(self, s):
        h = torch.relu(self.l1(s))
        h = torch.relu(self.l2(h))
        return torch.tanh(self.l3(h))


class Critic(nn.Module):
    def __init__(self, obs_dim, act_dim):
        super().__init__()
        self.l1 = nn.Linear(obs_dim, 400)
        self.l2 = nn.Linear(400 + act_dim, 300)
        self.l3 = nn.Linear(300, 1)

    def forward(self, s, a):
        h = torch.relu(self.l1(s))
        h = torch.relu(self.l2(torch.cat([h, a], dim=1)))
        return self.l3(h)


def int_list(text):
    return [int(x) for x in text.split(",") if x.strip()]


def make_update(obs_dim, act_dim, batch, seed):
    """Fresh, seeded networks and optimisers, and a closure that runs one DDPG update."""
    torch.manual_seed(seed)
    actor = Actor(obs_dim, act_dim)
    critic = Critic(obs_dim, act_dim)
    actor_t = copy.deepcopy(actor)
    critic_t = copy.deepcopy(critic)
    for p in list(actor_t.parameters()) + list(critic_t.parameters()):
        p.requires_grad_(False)
    actor_opt = torch.optim.Adam(actor.parameters(), lr=1e-4)
    critic_opt = torch.optim.Adam(critic.parameters(), lr=1e-3)

    gamma, tau = 0.99, 0.005
    g = torch.Generator().manual_seed(seed + 1)
    s = torch.rand(batch, obs_dim, generator=g) * 2.0 - 1.0
    a = torch.rand(batch, act_dim, generator=g) * 2.0 - 1.0
    r = torch.rand(batch, 1, generator=g) * 2.0 - 1.0
    s2 = torch.rand(batch, obs_dim, generator=g) * 2.0 - 1.0
    done = torch.zeros(batch, 1)

    online = list(actor.parameters()) + list(critic.parameters())
    target = list(actor_t.parameters()) + list(critic_t.parameters())

    def update():
        # (1) target
        with torch.no_grad():
            a2 = actor_t(s2)
            y = r + gamma * (1.0 - done) * critic_t(s2, a2)
        # (2) critic
        critic_loss = (critic(s, a) - y).pow(2).mean()
        critic_opt.zero_grad(set_to_none=False)
        critic_loss.backward()
        critic_opt.step()
        # (3) actor (critic grads from this pass are zeroed at the next critic step)
        actor_loss = -critic(s, actor(s)).mean()
        actor_opt.zero_grad(set_to_none=False)
        actor_loss.backward()
        actor_opt.step()
        # (4) soft target update: t = (1 - tau) * t + tau * p
        with torch.no_grad():
            torch._foreach_mul_(target, 1.0 - tau)
            torch._foreach_add_(target, online, alpha=tau)

    return update


def bench_one(obs_dim, act_dim, batch, threads, updates, rounds, seed):
    """Median updates/s over `rounds` rounds, after one discarded warm-up round. Every round
    starts from freshly seeded networks and times `updates` updates, as `phaserl bench` does,
    so every round (and both peers) time the same work."""
    torch.set_num_threads(threads)
    rates = []
    for r in range(rounds + 1):
        update = make_update(obs_dim, act_dim, batch, seed)
        t0 = time.perf_counter()
        for _ in range(updates):
            update()
        el = time.perf_counter() - t0
        if r > 0:
            rates.append(updates / el)

    return {
        "peer": "pytorch",
        "torch": torch.__version__,
        "obs": obs_dim,
        "act": act_dim,
        "batch": batch,
        "threads": threads,
        "updates_per_s": round(statistics.median(rates), 2),
        "rounds": [round(x, 2) for x in rates],
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--obs", type=int, default=11)
    ap.add_argument("--act", type=int, default=3)
    ap.add_argument("--batch", type=int_list, default=[64], help="comma list, e.g. 64,256")
    ap.add_argument("--threads", type=int_list, default=[1], help="comma list, e.g. 1,2")
    ap.add_argument("--updates", type=int, default=100, help="updates per timed round")
    ap.add_argument("--rounds", type=int, default=5, help="timed rounds, after one warm-up round")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    for batch in args.batch:
        for threads in args.threads:
            res = bench_one(args.obs, args.act, batch, threads, args.updates,
                            args.rounds, args.seed)
            print(json.dumps(res), flush=True)


if __name__ == "__main__":
    main()
