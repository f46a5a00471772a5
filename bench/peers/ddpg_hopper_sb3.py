#!/usr/bin/env python3
"""Peer benchmark: Stable-Baselines3 DDPG training speed on Gymnasium's Hopper-v5.

The same task as phaserl's `hopper-v5` (Gymnasium 1.4.0, MuJoCo 3.17.0) and the same learning
setup as `ActorCriticConfig::ddpg()` in `trainer/src/algos/actor_critic.rs`: actor and critic of
400 and 300 ReLU units, Adam (SB3 takes one rate for both: 1e-3; speed does not depend on it), batch 64, replay 1e6, tau 0.005,
gamma 0.99, Ornstein-Uhlenbeck noise (theta 0.15, sigma 0.2), one gradient step per environment
step after 1,000 random steps. One difference SB3 does not let go: its critic takes the action at
its input, not after the first hidden layer (3 more inputs to the first layer, 3 fewer to the
second: the same cost to within 1%).

It first runs the 1,000 random warm-up steps (untimed), then times `model.learn` over `--steps`
more steps with learning, and prints one JSON line with environment steps per second.

    bench/peers/.venv/bin/pip install stable-baselines3 gymnasium mujoco==3.17.0 imageio packaging
    bench/peers/.venv/bin/python bench/peers/ddpg_hopper_sb3.py --steps 2000

The Rust side of the comparison: `cargo run --release --bin phaserl -- bench --what ddpg-train`.
"""

import argparse
import json
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import DDPG
from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000, help="timed steps with learning")
    ap.add_argument("--warmup", type=int, default=1000, help="untimed random steps first")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--env", default="Hopper-v5")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    env = gym.make(a.env)
    act = env.action_space.shape[0]
    noise = OrnsteinUhlenbeckActionNoise(
        mean=np.zeros(act), sigma=0.2 * np.ones(act), theta=0.15, dt=1.0
    )
    model = DDPG(
        "MlpPolicy",
        env,
        learning_rate=1e-3,
        buffer_size=1_000_000,
        learning_starts=a.warmup,
        batch_size=64,
        tau=0.005,
        gamma=0.99,
        train_freq=1,
        gradient_steps=1,
        action_noise=noise,
        policy_kwargs=dict(net_arch=dict(pi=[400, 300], qf=[400, 300])),
        seed=a.seed,
        device="cpu",
        verbose=0,
    )
    model.learn(total_timesteps=a.warmup)
    start = time.perf_counter()
    model.learn(total_timesteps=a.steps, reset_num_timesteps=False)
    elapsed = time.perf_counter() - start
    print(
        json.dumps(
            {
                "peer": "stable-baselines3",
                "sb3": __import__("stable_baselines3").__version__,
                "torch": torch.__version__,
                "env": a.env,
                "threads": a.threads,
                "steps": a.steps,
                "steps_per_s": round(a.steps / elapsed, 2),
            }
        )
    )


if __name__ == "__main__":
    main()
