"""Phase-TD3 against TD3-NP on Gymnasium's Pendulum-v1, the pendulum's angle as the phase.

The pendulum swings through a cycle, and its angle atan2(sin, cos) is a natural phase. This
script trains TD3 with a phase-functioned actor and critics (`phase`) and TD3 with plain
networks (`np`) on the same seeds. It evaluates each final policy greedily through the runtime
(10 episodes, seeds 100 to 109) and plots the training returns, seed mean with a min-max band.

    python python/examples/pendulum_phase.py --steps 20000 --seeds 1,2,3 --out runs/pendulum

Writes OUT/<variant>/seed<N>/ (the run folder of `phaserl train`: log.csv, policy.phrl),
OUT/summary.json, and OUT/curves.png when matplotlib is installed.
"""

import argparse
import json
import math
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import phaserl


def angle(obs, info):
    """The pendulum's angle, in radians: phaserl wraps it into [0, 2pi)."""
    return math.atan2(obs[1], obs[0])


def greedy_return(policy, variant, episodes=10, first_seed=100):
    env = gym.make("Pendulum-v1")
    total = 0.0
    for e in range(episodes):
        obs, info = env.reset(seed=first_seed + e)
        done = False
        while not done:
            phase = None if variant == "np" else angle(obs, info) % (2 * math.pi)
            _, action = policy.act(np.asarray(obs, dtype=np.float32), phase)
            obs, reward, terminated, truncated, info = env.step(action)
            total += reward
            done = terminated or truncated
    return total / episodes


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--variants", default="phase,np")
    ap.add_argument("--hidden", default="400,300", help="the two hidden widths (TD3's default)")
    ap.add_argument("--out", default="runs/pendulum")
    a = ap.parse_args()
    seeds = [int(s) for s in a.seeds.split(",")]
    hidden = tuple(int(h) for h in a.hidden.split(","))
    out = Path(a.out)
    runs = []
    for variant in a.variants.split(","):
        for seed in seeds:
            start = time.perf_counter()
            r = phaserl.train(
                gym.make("Pendulum-v1"),
                phase=None if variant == "np" else angle,
                algo="td3",
                variant=variant,
                steps=a.steps,
                seed=seed,
                hidden=hidden,
                out=out / variant / f"seed{seed}",
                force=True,
            )
            train_s = time.perf_counter() - start
            ret = greedy_return(r.policy, variant)
            runs.append(
                {
                    "variant": variant,
                    "seed": seed,
                    "greedy_return": ret,
                    "train_s": train_s,
                    "curve": [(e["env_step"], e["return"]) for e in r.episodes],
                }
            )
            print(json.dumps({k: v for k, v in runs[-1].items() if k != "curve"}), flush=True)
    summary = {"steps": a.steps, "hidden": hidden, "runs": runs}
    (out / "summary.json").write_text(json.dumps(summary))
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no plot (pip install matplotlib)")
        return
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for variant in a.variants.split(","):
        curves = [np.array(r["curve"]) for r in runs if r["variant"] == variant]
        n = min(len(c) for c in curves)
        steps = curves[0][:n, 0]
        returns = np.stack([c[:n, 1] for c in curves])
        label = "Phase-TD3" if variant == "phase" else f"TD3-{variant.upper()}"
        ax.plot(steps, returns.mean(0), label=label)
        ax.fill_between(steps, returns.min(0), returns.max(0), alpha=0.2)
    ax.set_xlabel("environment step")
    ax.set_ylabel("training episode return")
    ax.set_title(f"Pendulum-v1, TD3, {len(seeds)} seeds (mean, min-max band)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "curves.png", dpi=100)
    print(f"wrote {out / 'curves.png'}")


if __name__ == "__main__":
    main()
