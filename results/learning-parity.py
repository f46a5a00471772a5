"""Section 2 of results/learning-parity.md: SB3's TD3 on Hopper-v5 beside phaserl's TD3-NP (L)
and Fujimoto et al.'s ten Hopper-v1 curves, from the committed evaluation files.

    bench/peers/.venv/bin/python results/learning-parity.py FUJIMOTO_CURVES_DIR

FUJIMOTO_CURVES_DIR is sfujim/TD3's `learning_curves/Hopper` (`TD3_Hopper-v1_{0..9}.npy`, one
evaluation every 5,000 steps, index k at step 5000 k). SB3's curves are
`results/learning-parity/sb3-td3-hopper-v5-seedN.csv`, phaserl's
`results/ft-study/hopper-v5/td3-np-l/seedN/eval.csv` (both: 10 deterministic episodes every
10,000 steps). Only seeds whose curve reaches 200,000 steps count.
"""

import csv
import glob
import os
import sys

import numpy as np

STEPS = [50_000, 100_000, 150_000, 200_000]
LAST = 5  # the last five evaluations: 160k to 200k


def curves(pattern):
    """{seed: {step: return}} for every file matching `pattern` (one `*` for the seed)."""
    out = {}
    for path in sorted(glob.glob(pattern)):
        seed = path.split("seed")[-1].split(".")[0].split("/")[0]
        with open(path) as f:
            c = {int(r["env_step"]): float(r["mean_return"]) for r in csv.DictReader(f)}
        if max(c, default=0) >= STEPS[-1]:
            out[int(seed)] = c
    return out


def fmt(v):
    return f"{v:.1f}"


def main(fujimoto_dir):
    sb3 = curves("results/learning-parity/sb3-td3-hopper-v5-seed*.csv")
    ours = curves("results/ft-study/hopper-v5/td3-np-l/seed*/eval.csv")
    fuj = [np.load(os.path.join(fujimoto_dir, f"TD3_Hopper-v1_{i}.npy")) for i in range(10)]
    print("| evaluation | " + " | ".join(f"{s // 1000}k" for s in STEPS) + f" | last {LAST} (160k to 200k) | first at 1,000 or more |")
    print("|---|" + "---:|" * (len(STEPS) + 2))

    def first_above(c, level=1000.0):
        hit = [s for s in sorted(c) if c[s] >= level]
        return f"{hit[0] // 1000}k" if hit else "never"

    rows = {}
    for name, runs in [("SB3 TD3", sb3), ("phaserl TD3-NP (L)", ours)]:
        for seed, c in sorted(runs.items()):
            last = np.mean([c[s] for s in sorted(c)[-LAST:]])
            print(f"| {name}, seed {seed} | " + " | ".join(fmt(c[s]) for s in STEPS) + f" | {fmt(last)} | {first_above(c)} |")
        if runs:
            at = [np.mean([c[s] for c in runs.values()]) for s in STEPS]
            last = np.mean([np.mean([c[s] for s in sorted(c)[-LAST:]]) for c in runs.values()])
            print(f"| **{name}, mean of {len(runs)}** | " + " | ".join(fmt(v) for v in at) + f" | {fmt(last)} | |")
            rows[name] = [c[STEPS[-1]] for c in runs.values()]
    # The first evaluation at 1,000 or more, in steps (index k is step 5000 k; None: never
    # within 200k).
    firsts = []
    for c in fuj:
        hit = [k for k in range(1, STEPS[-1] // 5000 + 1) if c[k] >= 1000.0]
        firsts.append(5000 * hit[0] if hit else None)
    reached = sorted(f for f in firsts if f is not None)
    for label, f in [("mean", np.mean), ("median", np.median)]:
        at = [f([c[s // 5000] for c in fuj]) for s in STEPS]
        last = f([np.mean(c[32:41:2]) for c in fuj])  # steps 160k, 170k, ..., 200k
        first = ""
        if label == "median" and len(reached) == len(fuj):
            first = f"{np.median(reached) / 1000:.1f}k"
        print(f"| Fujimoto et al. (Hopper-v1), {label} of 10 | " + " | ".join(fmt(v) for v in at) + f" | {fmt(last)} | {first} |")
    lo = [min(c[s // 5000] for c in fuj) for s in STEPS]
    hi = [max(c[s // 5000] for c in fuj) for s in STEPS]
    span = f"{reached[0] // 1000}k to {reached[-1] // 1000}k" if reached else "never"
    if len(reached) < len(fuj):
        span += f" ({len(fuj) - len(reached)} never)"
    print("| Fujimoto et al., range of 10 | " + " | ".join(f"{a:.0f} to {b:.0f}" for a, b in zip(lo, hi)) + f" | | {span} |")
    if len(rows) == 2:
        a, b = rows["SB3 TD3"], rows["phaserl TD3-NP (L)"]
        wins = sum((x > y) + 0.5 * (x == y) for x in a for y in b)
        print()
        print(f"At 200,000 steps, P(SB3 > phaserl) over the {len(a)} x {len(b)} pairs of seeds: "
              f"{wins / (len(a) * len(b)):.2f}.")


if __name__ == "__main__":
    main(sys.argv[1])
