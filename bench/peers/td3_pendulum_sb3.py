"""Stable-Baselines3's TD3 on Pendulum-v1 with phaserl's TD3 hyperparameters, the peer of
`python/examples/pendulum_phase.py --variants np`.

The settings are those of `ActorCriticConfig::td3()`:
- 400-300 ReLU actor and critics, the action at the critics' input;
- Adam 1e-3 for both, batch 100, replay 1e6, gamma 0.99, tau 0.005;
- 1,000 uniformly random steps before learning, one update per step;
- the actor updated every 2nd critic update, target noise 0.2 clipped to 0.5;
- Gaussian exploration noise 0.1 on the [-1, 1]-scaled action.

Each final policy gets 10 greedy episodes, seeds 100 to 109. Prints one JSON line per seed:
the greedy return and the training wall time.

    bench/peers/.venv/bin/pip install stable-baselines3 gymnasium
    bench/peers/.venv/bin/python bench/peers/td3_pendulum_sb3.py --steps 20000 --seeds 1,2,3
"""

import argparse
import json
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import TD3
from stable_baselines3.common.noise import NormalActionNoise


def greedy_return(model, episodes=10, first_seed=100):
    env = gym.make("Pendulum-v1")
    total = 0.0
    for e in range(episodes):
        obs, _ = env.reset(seed=first_seed + e)
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action)
            total += reward
            done = terminated or truncated
    return total / episodes


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    for seed in (int(s) for s in a.seeds.split(",")):
        env = gym.make("Pendulum-v1")
        # SB3 scales Box actions to [-1, 1] and adds the noise there, as phaserl does.
        noise = NormalActionNoise(mean=np.zeros(1), sigma=0.1 * np.ones(1))
        model = TD3(
            "MlpPolicy",
            env,
            learning_rate=1e-3,
            buffer_size=1_000_000,
            learning_starts=1_000,
            batch_size=100,
            tau=0.005,
            gamma=0.99,
            train_freq=1,
            gradient_steps=1,
            action_noise=noise,
            policy_delay=2,
            target_policy_noise=0.2,
            target_noise_clip=0.5,
            policy_kwargs={"net_arch": [400, 300]},
            seed=seed,
            device="cpu",
        )
        start = time.perf_counter()
        model.learn(total_timesteps=a.steps)
        train_s = time.perf_counter() - start
        print(json.dumps({"peer": "sb3", "seed": seed, "greedy_return": greedy_return(model), "train_s": train_s}), flush=True)


if __name__ == "__main__":
    main()
