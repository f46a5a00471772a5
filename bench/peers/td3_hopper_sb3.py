"""Stable-Baselines3's TD3 on Hopper-v5 with phaserl's TD3 hyperparameters, evaluated as
phaserl's TD3-NP (L) is: the learning-parity peer of `results/learning-parity.md`.

The settings are those of `ActorCriticConfig::td3()` (`phaserl train --algo td3 --variant np`),
listed in `sb3_td3.py`.

Every 10,000 steps the current policy runs 10 deterministic episodes of a separate Hopper-v5
(the first reset seeded with 54321, the rest unseeded, as phaserl's evaluation during training
does), and a line `env_step,mean_return,mean_steps` goes to OUT/sb3-td3-hopper-v5-seedN.csv.

    bench/peers/.venv/bin/pip install stable-baselines3==2.9.2 gymnasium mujoco==3.17.0
    bench/peers/.venv/bin/python bench/peers/td3_hopper_sb3.py --steps 200000 --seed 1 --out DIR

A run saves a checkpoint every `--checkpoint-every` steps (10,000: right after that step's
evaluation) into `--checkpoints` (default OUT): the model with its optimisers and update count,
the replay buffer, and the Python, NumPy and torch random states, written to a temporary
folder and renamed into place. `--resume` continues from the last one, with the evaluations
it had written. What a resume cannot carry is the training episode in progress: the
environment starts a new episode there (the replay keeps every transition it had), so a
resumed run is a faithful continuation of SB3's learner, not a bit-identical replay of an
uninterrupted run.
"""

import argparse
import json
import os
import pickle
import random
import shutil
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import TD3
from stable_baselines3.common.callbacks import BaseCallback

from sb3_td3 import td3

EVAL_EVERY, EVAL_EPISODES, EVAL_SEED = 10_000, 10, 54321


def evaluate(model, env):
    returns, steps = [], []
    for e in range(EVAL_EPISODES):
        obs, _ = env.reset(seed=EVAL_SEED if e == 0 else None)
        done, ret, n = False, 0.0, 0
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action)
            ret += float(reward)
            n += 1
            done = terminated or truncated
        returns.append(ret)
        steps.append(n)
    return float(np.mean(returns)), float(np.mean(steps))


class Evaluations(BaseCallback):
    """Evaluates every EVAL_EVERY steps, and checkpoints every `every` steps after that."""

    def __init__(self, path, checkpoint, every):
        super().__init__()
        self.env = gym.make("Hopper-v5")
        self.path, self.checkpoint, self.every = path, checkpoint, every
        if not os.path.exists(path):
            with open(path, "w") as f:
                f.write("env_step,mean_return,mean_steps\n")

    def _on_step(self):
        if self.num_timesteps % EVAL_EVERY == 0:
            ret, steps = evaluate(self.model, self.env)
            with open(self.path, "a") as f:
                f.write(f"{self.num_timesteps},{ret},{steps}\n")
        if self.every and self.num_timesteps % self.every == 0:
            save_checkpoint(self.model, self.checkpoint)
        return True


def save_checkpoint(model, folder):
    """The model, its replay and the random states, written beside `folder` and renamed."""
    tmp = folder + ".tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(tmp)
    model.save(os.path.join(tmp, "model.zip"))
    model.save_replay_buffer(os.path.join(tmp, "replay.pkl"))
    with open(os.path.join(tmp, "rng.pkl"), "wb") as f:
        pickle.dump({
            "python": random.getstate(), "numpy": np.random.get_state(),
            "torch": torch.get_rng_state(), "steps": model.num_timesteps,
        }, f)
    old = folder + ".old"
    shutil.rmtree(old, ignore_errors=True)
    if os.path.exists(folder):
        os.rename(folder, old)
    os.rename(tmp, folder)
    shutil.rmtree(old, ignore_errors=True)


def load_checkpoint(folder, env):
    """The model saved in `folder`, with its replay and random states restored."""
    model = TD3.load(os.path.join(folder, "model.zip"), env=env, device="cpu")
    model.load_replay_buffer(os.path.join(folder, "replay.pkl"))
    with open(os.path.join(folder, "rng.pkl"), "rb") as f:
        rng = pickle.load(f)
    random.setstate(rng["python"])
    np.random.set_state(rng["numpy"])
    torch.set_rng_state(rng["torch"])
    return model


def keep_rows_until(path, step):
    """Drops the evaluations written after `step` (the checkpoint a resume starts from)."""
    if not os.path.exists(path):
        return
    with open(path) as f:
        lines = f.read().splitlines()
    kept = [lines[0]] + [l for l in lines[1:] if int(l.split(",")[0]) <= step]
    with open(path + ".tmp", "w") as f:
        f.write("\n".join(kept) + "\n")
    os.replace(path + ".tmp", path)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", required=True)
    ap.add_argument("--checkpoints", help="where checkpoints go (default: OUT)")
    ap.add_argument("--checkpoint-every", type=int, default=10_000)
    ap.add_argument("--resume", action="store_true", help="continue from the last checkpoint")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    os.makedirs(a.out, exist_ok=True)
    env = gym.make("Hopper-v5")
    path = os.path.join(a.out, f"sb3-td3-hopper-v5-seed{a.seed}.csv")
    ckpt = os.path.join(a.checkpoints or a.out, f"sb3-td3-hopper-v5-seed{a.seed}.ckpt")
    os.makedirs(os.path.dirname(ckpt), exist_ok=True)
    start = time.time()
    if a.resume and os.path.exists(ckpt):
        model = load_checkpoint(ckpt, env)
        keep_rows_until(path, model.num_timesteps)
        print(json.dumps({"resumed_at": model.num_timesteps}), flush=True)
    else:
        if os.path.exists(path):
            os.remove(path)
        model = td3(env, a.seed)
    remaining = a.steps - model.num_timesteps
    if remaining > 0:
        model.learn(
            total_timesteps=remaining,
            callback=Evaluations(path, ckpt, a.checkpoint_every),
            reset_num_timesteps=model.num_timesteps == 0,
        )
    import stable_baselines3

    print(json.dumps({
        "peer": "stable-baselines3", "sb3": stable_baselines3.__version__,
        "torch": torch.__version__, "env": "Hopper-v5", "seed": a.seed, "steps": a.steps,
        "wall_s": round(time.time() - start, 1), "evals": path,
    }))


if __name__ == "__main__":
    main()
