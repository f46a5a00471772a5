"""Replays phaserl's TD3 updates through Stable-Baselines3's own `TD3.train()`.

`td3_update_replay_torch.py` checks phaserl's updates against TD3's rules written out in
PyTorch. This script checks them against SB3's code itself, so that a difference between the
two learning curves (`results/learning-parity.md`) can be put down to the update or ruled out
of it. From the dump of `cargo run --release -p phaserl-trainer --example td3_update_dump --
DIR` it builds SB3's TD3 with phaserl's settings (`sb3_td3.td3`), writes phaserl's actor, twin
critics, targets and Adam moments into SB3's networks and optimisers, sets SB3's update count
to phaserl's, and calls `model.train(gradient_steps=1)` 40 times. Each call gets the dumped
batch (SB3's replay `sample` is replaced) and the dumped target noise (the one
`Tensor.normal_` SB3's TD3 draws per update is replaced; SB3 clips it again, which changes
nothing). Everything else is SB3's: the twin-critic minimum, the summed critic losses under one
Adam, the policy delay counted on `_n_updates`, the actor loss on the updated first critic,
`polyak_update`, the learning rates it writes at every `train()`, and PyTorch's Adam.

After every update it reports the largest difference between SB3's parameters and phaserl's,
relative to each network's largest parameter, and fails above `--tolerance`. PyTorch's Adam
rounds differently from phaserl's (it divides by the square root of the bias correction, and
does not flush subnormals), so the differences are rounding, not zero.

Run: `bench/peers/.venv/bin/python bench/peers/td3_update_replay_sb3.py DIR`.
"""

import argparse
import json
import os
import sys

import gymnasium as gym
import torch
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from sb3_td3 import td3
from td3_update_replay_torch import parameters, read, update_inputs, verdict

torch.set_num_threads(1)


def linears(seq):
    """The `Linear` layers of an SB3 network, in order."""
    return [m for m in seq if isinstance(m, torch.nn.Linear)]


def flat_params(seq):
    """The network's parameters in phaserl's layout: per layer W[out][in], then b."""
    return torch.cat([t.detach().reshape(-1) for l in linears(seq) for t in (l.weight, l.bias)])


def set_params(seq, flat):
    """Writes phaserl's flat layout into the network's layers."""
    at = 0
    with torch.no_grad():
        for l in linears(seq):
            for t in (l.weight, l.bias):
                t.copy_(flat[at : at + t.numel()].view_as(t))
                at += t.numel()
    if at != flat.numel():
        sys.exit(f"layout mismatch: {at} parameters, phaserl has {flat.numel()}")


def set_moments(opt, seqs, m, v, steps):
    """Adam's moments and step count of every parameter of `seqs`, under `opt`."""
    at = 0
    for seq in seqs:
        for l in linears(seq):
            for t in (l.weight, l.bias):
                k = t.numel()
                opt.state[t] = {
                    "step": torch.tensor(float(steps)),
                    "exp_avg": m[at : at + k].view_as(t).clone(),
                    "exp_avg_sq": v[at : at + k].view_as(t).clone(),
                }
                at += k
    return at


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--tolerance", type=float, default=1e-5,
                    help="largest |difference| / largest |parameter| allowed, per network")
    a = ap.parse_args()
    man = json.load(open(os.path.join(a.dir, "manifest.json")))
    sets = man["parameter_sets"]
    names = [s["name"] for s in sets]
    want = ["actor", "critic0.head", "critic1.head", "actor_target",
            "critic0_target.head", "critic1_target.head"]
    if names != want or man["env"] != "hopper-v5":
        sys.exit(f"this replay knows TD3 with input critics on hopper-v5 ({want}), got {names}")
    model = td3(gym.make("Hopper-v5"), seed=0)
    model.set_logger(Logger(folder=None, output_formats=[]))
    for key, ours in [("tau", man["tau"]), ("gamma", man["gamma"]),
                      ("policy_delay", man["policy_delay"]),
                      ("target_policy_noise", man["target_noise"]),
                      ("target_noise_clip", man["target_noise_clip"])]:
        if abs(getattr(model, key) - ours) > 1e-6:
            sys.exit(f"SB3's {key} is {getattr(model, key)}, phaserl's {ours}")
    p = model.policy
    nets = {
        "actor": p.actor.mu, "critic0.head": p.critic.q_networks[0],
        "critic1.head": p.critic.q_networks[1], "actor_target": p.actor_target.mu,
        "critic0_target.head": p.critic_target.q_networks[0],
        "critic1_target.head": p.critic_target.q_networks[1],
    }
    ours = parameters(a.dir, man)
    for name, seq in nets.items():
        set_params(seq, ours[0][name])
    moments = read(os.path.join(a.dir, "moments_0.f32"))
    a_len, c_len = sets[0]["len"], sets[1]["len"]
    at = 0
    m, v = moments[at : at + a_len], moments[at + a_len : at + 2 * a_len]
    at += 2 * a_len
    set_moments(p.actor.optimizer, [nets["actor"]], m, v, sets[0]["adam_steps"])
    # SB3's one critic optimiser holds both critics: phaserl's moments of critic 0, then 1.
    c_m = torch.cat([moments[at : at + c_len], moments[at + 2 * c_len : at + 3 * c_len]])
    c_v = torch.cat([moments[at + c_len : at + 2 * c_len], moments[at + 3 * c_len : at + 4 * c_len]])
    if sets[1]["adam_steps"] != sets[2]["adam_steps"]:
        sys.exit("the two critics' Adam step counts differ; SB3 keeps one")
    set_moments(p.critic.optimizer, [nets["critic0.head"], nets["critic1.head"]], c_m, c_v,
                sets[1]["adam_steps"])
    model._n_updates = man["updates_before"]

    batch = {}
    model.replay_buffer.sample = lambda n, env=None: batch["samples"]
    normal = torch.Tensor.normal_

    def dumped_noise(t, mean=0.0, std=1.0, *, generator=None):
        return t.copy_(batch["noise"])

    worst = {k: 0.0 for k in names}
    print("update  actor_moved  " + "  ".join(f"{k:>20}" for k in names))
    for u in range(1, man["updates"] + 1):
        o, acts, r, o2, d, noise = update_inputs(a.dir, man, u)
        batch["samples"] = ReplayBufferSamples(o, acts, o2, d[:, None], r[:, None], None)
        batch["noise"] = noise
        before = flat_params(nets["actor"])
        torch.Tensor.normal_ = dumped_noise
        try:
            model.train(gradient_steps=1, batch_size=man["batch"])
        finally:
            torch.Tensor.normal_ = normal
        moved = not torch.equal(before, flat_params(nets["actor"]))
        row = []
        for k in names:
            diff = (flat_params(nets[k]) - ours[u][k]).abs().max().item()
            rel = diff / ours[u][k].abs().max().item()
            worst[k] = max(worst[k], rel)
            row.append(f"{rel:20.2e}")
        print(f"{u:6d}  {str(moved):>11}  " + "  ".join(row))
    print("columns: max |SB3 - phaserl| / max |phaserl parameter|")
    verdict(worst, a.tolerance, f"SB3's train() stays within {a.tolerance:g} of phaserl's "
            f"parameters after every one of {man['updates']} updates")


if __name__ == "__main__":
    main()
