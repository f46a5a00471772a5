#!/usr/bin/env python3
"""Peer benchmark: Stable-Baselines3 DQN training speed on a Gymnasium port of Freeway On-Ramp.

The environment is a line-by-line port of `trainer/src/envs/grid.rs` (Freeway On-Ramp) wrapped
like `trainer/src/envs/stack.rs` (3 frames, newest first) with the `ip` phase input appended the
way `runtime/src/phase.rs` does it (p / 2pi, p wrapped into [0, 2pi)): 31 observation values.
The DQN hyperparameters follow `DqnConfig::default()` in `trainer/src/algos/dqn.rs`.

It times `model.learn(total_timesteps=steps)` (the model is built before the clock starts) and
prints one JSON line with environment steps per second, learning included.

    bench/peers/.venv/bin/python bench/peers/dqn_freeway_sb3.py --steps 20000
    bench/peers/.venv/bin/python bench/peers/dqn_freeway_sb3.py --check-random

The Rust side of the comparison: `cargo run --release --bin phaserl -- bench --what dqn-train`.
"""

import argparse
import json
import math
import random
import sys
import time

import numpy as np

TAU = 2.0 * math.pi

# --- Freeway On-Ramp, ported from trainer/src/envs/grid.rs -------------------------------------

WIDTH, HEIGHT = 12, 12
GOALS = ((0, 11), (11, 11))
OBSTACLE_ROWS = (2, 4, 6, 8)
OBSTACLE_SPAN = (1, 10)
OBSTACLE_OFFSETS = (0, 4, 8, 12)
STEP_REWARD = -1.0
MAX_STEPS = 1000
AMPLITUDE, OFFSET, PERIOD = 20.0, 5.0, 64
EVAL_START = (5, 0)
FRAMES = 3
FRAME = 2 + 2 * len(OBSTACLE_ROWS)  # 10 values per frame
SCALE = 1.0 / (max(WIDTH, HEIGHT) - 1)  # 1/11
SEED_MIX = 0x9E37_79B9_7F4A_7C15  # dqn.rs seeds the environment with seed ^ this


def parse_angle(s):
    s = s.strip()
    if s.endswith("pi"):
        k = s[:-2]
        return math.pi if k == "" else -math.pi if k == "-" else float(k) * math.pi
    return float(s)


def parse_setting(s):
    """`omega1:omega2,phi1:phi2`, e.g. `8:8,pi:0` -> ((8, 8), (pi, 0))."""
    w, p = s.split(",", 1)
    w1, w2 = w.split(":", 1)
    p1, p2 = p.split(":", 1)
    return (float(w1), float(w2)), (parse_angle(p1), parse_angle(p2))


def obstacle_x(j, t):
    """Column of obstacle j at clock t: back and forth between the span's ends, period 18."""
    lo, hi = OBSTACLE_SPAN
    n = hi - lo
    u = (t + OBSTACLE_OFFSETS[j]) % (2 * n)
    return lo + (u if u <= n else 2 * n - u)


class FreewayOnRamp:
    """The bare world (one 10-value frame). The clock is global: reset() does not touch it."""

    MOVES = ((0, 1), (0, -1), (-1, 0), (1, 0), (0, 0))  # up (y+1), down, left, right, stay

    def __init__(self, setting="8:8,pi:0", start=None, seed=0):
        self.omega, self.phi = parse_setting(setting)
        self.start = start
        self.clock = 0
        self.steps = 0
        self.agent = start or (0, 0)
        self.rng = random.Random(seed)
        self.reset()

    def obstacles(self, t):
        return [(obstacle_x(j, t), row) for j, row in enumerate(OBSTACLE_ROWS)]

    def free(self, c):
        x, y = c
        return 0 <= x < WIDTH and 0 <= y < HEIGHT and c not in self.obstacles(self.clock)

    def phase(self):
        return TAU * (self.clock % PERIOD) / PERIOD

    def goal_reward(self, i, p):
        return AMPLITUDE * math.sin(self.omega[i] / 4.0 * p + self.phi[i]) + OFFSET

    def reset(self, seed=None):
        if seed is not None:
            self.rng = random.Random(seed)
        self.steps = 0
        s = self.start
        if s is not None:
            if self.free(s):
                self.agent = s
            else:  # an obstacle sits on the start cell: start beside it
                self.agent = next((c for c in ((s[0] - 1, s[1]), (s[0] + 1, s[1])) if self.free(c)), s)
        else:
            while True:  # uniformly random free non-goal cell
                c = (self.rng.randrange(WIDTH), self.rng.randrange(HEIGHT))
                if self.free(c) and c not in GOALS:
                    self.agent = c
                    break
        return self.frame()

    def frame(self):
        v = [self.agent[0] * SCALE, self.agent[1] * SCALE]
        for x, y in self.obstacles(self.clock):
            v.append(x * SCALE)
            v.append(y * SCALE)
        return v

    def step(self, action):
        """Returns (reward, terminated, truncated); the new frame is `frame()`."""
        p = self.phase()  # the phase the agent saw when choosing this move
        # 1. the agent moves; off the grid or into an obstacle: stays in place
        dx, dy = self.MOVES[action] if 0 <= action < 5 else (0, 0)
        to = (self.agent[0] + dx, self.agent[1] + dy)
        if self.free(to):
            self.agent = to
        # 2. arriving on a goal ends the episode
        goal = GOALS.index(self.agent) if self.agent in GOALS else None
        # 3. the clock advances, the obstacles move; one moving onto the agent pushes it along
        t = self.clock
        self.clock += 1
        for j, row in enumerate(OBSTACLE_ROWS):
            nx = obstacle_x(j, self.clock)
            if (nx, row) == self.agent:
                d = nx - obstacle_x(j, t)
                self.agent = (self.agent[0] + (d > 0) - (d < 0), self.agent[1])
        self.steps += 1
        if goal is not None:
            return self.goal_reward(goal, p), True, False
        return STEP_REWARD, False, self.steps >= MAX_STEPS


# --- Gymnasium wrapper: 3 stacked frames (stack.rs) + ip phase input (phase.rs) ------------------


def make_gym_env(setting="8:8,pi:0", start=None, seed=0):
    import gymnasium as gym
    from gymnasium import spaces

    class FreewayIpEnv(gym.Env):
        metadata = {"render_modes": []}

        def __init__(self):
            super().__init__()
            self.world = FreewayOnRamp(setting, start, seed ^ SEED_MIX)
            self.observation_space = spaces.Box(0.0, 1.0, (FRAMES * FRAME + 1,), np.float32)
            self.action_space = spaces.Discrete(5)
            self.stacked = np.zeros(FRAMES * FRAME, np.float32)

        def _obs(self):
            # p / 2pi with p wrapped into [0, 2pi), as phase_inputs(Variant::InputPhase, p)
            p = self.world.phase() % TAU
            out = np.empty(FRAMES * FRAME + 1, np.float32)
            out[:-1] = self.stacked
            out[-1] = p / TAU
            return out

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            frame = self.world.reset(None if seed is None else seed ^ SEED_MIX)
            self.stacked[:] = frame * FRAMES  # the first frame fills every slot
            return self._obs(), {}

        def step(self, action):
            r, term, trunc = self.world.step(int(action))
            self.stacked[FRAME:] = self.stacked[:-FRAME].copy()  # newest first
            self.stacked[:FRAME] = self.world.frame()
            return self._obs(), float(r), term, trunc, {}

    return FreewayIpEnv()


# --- the checks and the benchmark --------------------------------------------------------------


def check_random(episodes, seed, setting):
    """Mean episode length of a uniformly random policy from (5, 0) (Rust: about 478)."""
    world = FreewayOnRamp(setting, EVAL_START, seed)
    rng = random.Random(seed + 1)
    lengths, returns = [], []
    for _ in range(episodes):
        world.reset()
        n, ret = 0, 0.0
        while True:
            r, term, trunc = world.step(rng.randrange(5))
            n += 1
            ret += r
            if term or trunc:
                break
        lengths.append(n)
        returns.append(ret)
    m = sum(lengths) / episodes
    sd = math.sqrt(sum((x - m) ** 2 for x in lengths) / (episodes - 1))
    print(json.dumps({
        "check": "random-policy", "env": f"freeway:{setting}", "start": list(EVAL_START),
        "episodes": episodes, "mean_len": round(m, 1), "ci95_len": round(1.96 * sd / math.sqrt(episodes), 1),
        "truncated": sum(1 for x in lengths if x >= MAX_STEPS), "mean_return": round(sum(returns) / episodes, 1),
    }, separators=(",", ":")))


def bench(steps, seed, threads, setting):
    import stable_baselines3
    import torch
    from stable_baselines3 import DQN

    torch.set_num_threads(threads)
    env = make_gym_env(setting, None, seed)
    model = DQN(
        "MlpPolicy",
        env,
        learning_rate=1e-4,
        buffer_size=50_000,
        learning_starts=1000,
        batch_size=32,
        gamma=0.99,
        train_freq=1,
        gradient_steps=4,
        target_update_interval=500,
        exploration_fraction=25_000 / steps,  # epsilon decays over 25,000 steps, like DqnConfig
        exploration_initial_eps=1.0,
        exploration_final_eps=0.05,
        max_grad_norm=1e9,  # the Rust DQN does not clip
        policy_kwargs=dict(net_arch=[8, 8], activation_fn=torch.nn.ReLU),
        device="cpu",
        seed=seed,
        verbose=0,
    )
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    seconds = time.perf_counter() - t0
    print(json.dumps({
        "peer": "sb3-dqn", "sb3": stable_baselines3.__version__, "torch": torch.__version__,
        "env": f"freeway:{setting}", "variant": "ip", "steps": steps,
        "seconds": round(seconds, 3), "steps_per_s": round(steps / seconds, 1),
    }, separators=(",", ":")))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=20000, help="environment steps to train (default 20000)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=1, help="torch.set_num_threads (default 1)")
    ap.add_argument("--setting", default="8:8,pi:0", help="Freeway reward setting omega1:omega2,phi1:phi2")
    ap.add_argument("--check-random", nargs="?", type=int, const=300, default=None, metavar="EPISODES",
                    help="instead of training: mean episode length of a random policy from (5, 0) (default 300 episodes)")
    a = ap.parse_args()
    if a.check_random is not None:
        check_random(a.check_random, a.seed, a.setting)
    else:
        bench(a.steps, a.seed, a.threads, a.setting)
    return 0


if __name__ == "__main__":
    sys.exit(main())
