"""Replays phaserl's TD3 updates in PyTorch, from phaserl's exact state.

`cargo run --release -p phaserl-trainer --example td3_update_dump -- DIR` writes a TD3 agent
trained on Hopper-v5 (its actor, twin critics, targets, Adam moments and step counts), then
40 updates: each one's batch (sampled from the agent's own replay), its clipped target noise,
and every parameter after it. This script rebuilds the networks in PyTorch from those bytes
and performs the same 40 updates itself, with PyTorch's autograd for every gradient:

- the bootstrap y = r + gamma (1 - done) min(Q1', Q2') at (s', clip(mu'(s') + noise, -1, 1));
- each critic's mean squared error against y, and Adam on each;
- every second update (TD3's policy delay, counted from the agent's update count), the actor
  up the first (updated) critic's Q(s, mu(s)), Adam, and the soft target updates
  (target += tau (online - target)) of the actor and both critics.

Adam is written out as phaserl computes it (its constants in float64, cast to float32; the
gradient and moment flushes below 1e-15 and 1e-30), so that what is compared is the networks'
forward and backward passes and the update's rules, not two spellings of Adam's rounding.

It reports, after every update, the largest absolute difference between PyTorch's parameters
and phaserl's for each network, relative to that network's largest parameter and to the
largest change the update made. `--chained` (the default) lets PyTorch carry its own state
through all 40 updates; `--from-ours` restarts each update from phaserl's parameters of the
update before (the moments are PyTorch's own either way).

Run: `bench/peers/.venv/bin/python bench/peers/td3_update_replay_torch.py DIR`.
"""

import argparse
import json
import math
import os
import sys

import numpy as np
import torch

torch.set_num_threads(1)
F32 = torch.float32


def read(path, count=None):
    a = np.fromfile(path, dtype="<f4")
    if count is not None and a.size != count:
        sys.exit(f"{path}: {a.size} floats, expected {count}")
    return torch.from_numpy(a.copy())


def update_inputs(folder, man, u):
    """Update `u`'s batch (obs, actions, rewards, next obs, done) and its clipped target noise."""
    obs, act, n = man["obs"], man["act"], man["batch"]
    b = read(os.path.join(folder, f"batch_{u}.f32"), n * (2 * obs + act + 2))
    o, b = b[: n * obs].view(n, obs), b[n * obs :]
    acts, b = b[: n * act].view(n, act), b[n * act :]
    r, b = b[:n], b[n:]
    o2, d = b[: n * obs].view(n, obs), b[n * obs :]
    noise = read(os.path.join(folder, f"noise_{u}.f32"), n * act).view(n, act)
    return o, acts, r, o2, d, noise


def parameters(folder, man):
    """Every parameter set after each update (index 0: the start), split by network."""
    names = [s["name"] for s in man["parameter_sets"]]
    lens = [s["len"] for s in man["parameter_sets"]]

    def split(flat):
        out, at = {}, 0
        for name, ln in zip(names, lens):
            out[name] = flat[at : at + ln].clone()
            at += ln
        return out

    return [split(read(os.path.join(folder, f"params_{u}.f32"), sum(lens)))
            for u in range(man["updates"] + 1)]


def verdict(worst, tolerance, passed):
    """Prints each network's largest relative difference; exits 1 if one is above `tolerance`."""
    print("largest relative difference per network over all updates: "
          + ", ".join(f"{k} {w:.2e}" for k, w in worst.items()))
    bad = {k: w for k, w in worst.items() if not w <= tolerance}
    if bad:
        sys.exit(f"FAIL: above the tolerance {tolerance:g}: {bad}")
    print(f"PASS: {passed}")


class Net:
    """A plain MLP whose flat parameters are phaserl's layout: per layer W[out][in], then b."""

    def __init__(self, sizes, activations):
        self.sizes, self.activations = sizes, activations

    def param_len(self):
        return sum(o * i + o for i, o in zip(self.sizes, self.sizes[1:]))

    def forward(self, flat, x):
        at = 0
        for (i, o), act in zip(zip(self.sizes, self.sizes[1:]), self.activations):
            w = flat[at : at + o * i].view(o, i)
            at += o * i
            b = flat[at : at + o]
            at += o
            x = torch.nn.functional.linear(x, w, b)
            if act == "relu":
                x = torch.relu(x)
            elif act == "tanh":
                x = torch.tanh(x)
        return x


class Adam:
    """phaserl's Adam: nn/adam.rs, step for step."""

    def __init__(self, m, v, t, lr, b1, b2, eps, flush):
        self.m, self.v, self.t = m, v, t
        self.lr, self.b1, self.b2, self.eps, self.flush = lr, b1, b2, eps, flush

    def step(self, p, g, target=None, tau=None):
        self.t += 1
        f = lambda x: torch.tensor(x, dtype=F32)
        b1, b2 = f(self.b1), f(self.b2)
        one_b1, one_b2 = f(1.0 - self.b1), f(1.0 - self.b2)
        step = f(self.lr / (1.0 - self.b1 ** self.t))
        v_scale = f(1.0 / (1.0 - self.b2 ** self.t))
        eps = f(self.eps)
        zero = torch.zeros((), dtype=F32)
        if self.flush:
            g = torch.where(g.abs() < f(1e-15), zero, g)
        m1 = b1 * self.m + one_b1 * g
        v1 = b2 * self.v + (one_b2 * g) * g
        if self.flush:
            m1 = torch.where(m1.abs() < f(1e-30), zero, m1)
            v1 = torch.where(v1 < f(1e-30), zero, v1)
        self.m, self.v = m1, v1
        p = p - (step * m1) / (torch.sqrt(v1 * v_scale) + eps)
        if target is not None:
            target = target + f(tau) * (p - target)
        return p, target


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--from-ours", action="store_true")
    ap.add_argument("--tolerance", type=float, default=1e-5,
                    help="largest |difference| / largest |parameter| allowed, per network")
    a = ap.parse_args()
    man = json.load(open(os.path.join(a.dir, "manifest.json")))
    obs, act, (h0, h1), n = man["obs"], man["act"], man["hidden"], man["batch"]
    sets = man["parameter_sets"]
    names = [s["name"] for s in sets]
    lens = [s["len"] for s in sets]
    want = ["actor", "critic0.head", "critic1.head", "actor_target",
            "critic0_target.head", "critic1_target.head"]
    if names != want:
        sys.exit(f"this replay knows TD3 with input critics ({want}), got {names}")
    actor = Net([obs, h0, h1, act], ["relu", "relu", "tanh"])
    critic = Net([obs + act, h0, h1, 1], ["relu", "relu", "linear"])
    assert [actor.param_len(), critic.param_len()] == lens[:2]

    ours = parameters(a.dir, man)
    moments = read(os.path.join(a.dir, "moments_0.f32"))
    opts, at = {}, 0
    for s in sets:
        if s["adam_steps"] is None:
            continue
        ln = s["len"]
        m, v = moments[at : at + ln].clone(), moments[at + ln : at + 2 * ln].clone()
        at += 2 * ln
        lr = man["actor_lr"] if s["name"] == "actor" else man["critic_lr"]
        opts[s["name"]] = Adam(m, v, s["adam_steps"], lr, man["beta1"], man["beta2"],
                               man["eps"], man["flush_subnormals"])
    gamma = torch.tensor(man["gamma"], dtype=F32)
    tau, delay = man["tau"], man["policy_delay"]
    p = {k: v.clone() for k, v in ours[0].items()}
    worst = {k: 0.0 for k in names}
    print("update  actor_due  " + "  ".join(f"{k:>20}" for k in names))
    for u in range(1, man["updates"] + 1):
        if a.from_ours:
            p = {k: v.clone() for k, v in ours[u - 1].items()}
        o, acts, r, o2, d, noise = update_inputs(a.dir, man, u)
        with torch.no_grad():
            a2 = torch.clamp(actor.forward(p["actor_target"], o2) + noise, -1.0, 1.0)
            q1t = critic.forward(p["critic0_target.head"], torch.cat([o2, a2], 1))[:, 0]
            q2t = critic.forward(p["critic1_target.head"], torch.cat([o2, a2], 1))[:, 0]
            y = r + (gamma * (1.0 - d)) * torch.minimum(q1t, q2t)
        actor_due = (man["updates_before"] + u) % delay == 0
        new = dict(p)
        for j in (0, 1):
            name = f"critic{j}.head"
            w = p[name].clone().requires_grad_(True)
            q = critic.forward(w, torch.cat([o, acts], 1))[:, 0]
            loss = ((q - y) ** 2).mean()
            (g,) = torch.autograd.grad(loss, w)
            tname = f"critic{j}_target.head"
            new[name], t = opts[name].step(p[name], g, p[tname] if actor_due else None, tau)
            if actor_due:
                new[tname] = t
        if actor_due:
            w = p["actor"].clone().requires_grad_(True)
            q = critic.forward(new["critic0.head"], torch.cat([o, actor.forward(w, o)], 1))
            (g,) = torch.autograd.grad(-q.mean(), w)
            new["actor"], new["actor_target"] = opts["actor"].step(
                p["actor"], g, p["actor_target"], tau)
        p = new
        row = []
        for k in names:
            diff = (p[k] - ours[u][k]).abs().max().item()
            scale = ours[u][k].abs().max().item()
            moved = (ours[u][k] - ours[u - 1][k]).abs().max().item()
            rel = diff / scale
            worst[k] = max(worst[k], rel)
            row.append(f"{rel:9.2e}/{(diff / moved if moved else 0):8.1e}")
        print(f"{u:6d}  {str(actor_due):>9}  " + "  ".join(f"{c:>20}" for c in row))
    print("columns: max |torch - phaserl| / max |phaserl parameter| / (max |difference| / "
          "max |change this update|)")
    verdict(worst, a.tolerance, f"every network within {a.tolerance:g} of its largest parameter "
            f"after every update ({'from phaserl state each update' if a.from_ours else 'chained'})")


if __name__ == "__main__":
    main()
