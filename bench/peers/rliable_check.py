"""The statistics of phaserl's tables computed by rliable itself (Agarwal et al. 2021), for
`trainer/tests/stats.rs` to compare with `trainer/src/experiments/stats.rs`.

Input: a scores file, `{"source": ..., "tasks": [...], "scores": {variant: [[runs of task 0],
[runs of task 1], ...]}}`, or a sweep's run folders (`--runs DIR`: every `DIR/TASK/VARIANT/
seedN/eval.json`, its `mean_return`; `--variants np,ip,...` keeps those variant folders only),
from which it can also write such a file (`--write-scores`).

Output (stdout, JSON): per task and variant the IQM and the mean with 95% percentile
stratified-bootstrap intervals; per task and over all tasks the probability of improvement of
`phase` over each other variant with its interval (independent resampling of the two). Every
estimate is computed twice, with two random states, so that the test knows the Monte Carlo error
of the bootstrap at this resample count; `--more K` adds the per-task intervals at K more random
states (`"more"`), for cells whose bootstrap distribution has jumps (a failed run of -1000
entering the middle half of a resample), where two states understate that error.

Run:

    python3 -m venv bench/peers/.venv-rl && bench/peers/.venv-rl/bin/pip install rliable
    bench/peers/.venv-rl/bin/python bench/peers/rliable_check.py \\
        --scores trainer/tests/data/rliable/scores.json > trainer/tests/data/rliable/expected.json
"""

import argparse
import glob
import json
import os

import numpy as np
from rliable import library as rly
from rliable import metrics


def from_runs(root, only=None):
    tasks, scores = [], {}
    paths = glob.glob(os.path.join(root, "*", "*", "seed*", "eval.json"))
    # Seeds in number order (seed2 before seed10), as the Rust side reads them.
    paths.sort(key=lambda p: (os.path.dirname(os.path.dirname(p)),
                              int(os.path.basename(os.path.dirname(p))[4:])))
    for path in paths:
        seed_dir = os.path.dirname(path)
        variant_dir = os.path.dirname(seed_dir)
        task = os.path.relpath(os.path.dirname(variant_dir), root)
        variant = os.path.basename(variant_dir)
        if only is not None and variant not in only:
            continue
        if task not in tasks:
            tasks.append(task)
        with open(path) as f:
            value = json.load(f)["mean_return"]
        per_task = scores.setdefault(variant, {})
        per_task.setdefault(task, []).append(value)
    return {
        "source": f"eval.json files under {root}",
        "tasks": tasks,
        "scores": {v: [t[task] for task in tasks] for v, t in scores.items()},
    }


def estimates(data, reps, seed, improvement=True):
    tasks, scores = data["tasks"], data["scores"]
    rs = np.random.RandomState(seed)
    out = {"per_task": {}, "improvement": {}}
    for m, task in enumerate(tasks):
        cell = {}
        for variant, runs in scores.items():
            x = np.array(runs[m], dtype=float)[:, None]
            point, ci = {}, {}
            for name, f in (("iqm", metrics.aggregate_iqm), ("mean", metrics.aggregate_mean)):
                p, i = rly.get_interval_estimates(
                    {variant: x}, lambda s, f=f: np.array([f(s)]), reps=reps, random_state=rs)
                point[name] = [float(p[variant][0]), float(i[variant][0][0]),
                               float(i[variant][1][0])]
            cell[variant] = point
        out["per_task"][task] = cell
    if improvement and "phase" in scores:
        for other in (v for v in scores if v != "phase"):
            key = f"phase>{other}"
            res = {"per_task": {}}
            groups = [("all", list(range(len(tasks))))] + [(t, [m]) for m, t in enumerate(tasks)]
            for label, idx in groups:
                # Tasks may have different run counts: one matrix per task would be ragged, so
                # the average over tasks of rliable's own per-task probability, each task's runs
                # resampled on their own, is what both sides compute.
                xs = [np.array(scores["phase"][m], dtype=float)[:, None] for m in idx]
                ys = [np.array(scores[other][m], dtype=float)[:, None] for m in idx]

                def poi(*a, n=len(idx)):
                    return np.array([np.mean([
                        metrics.probability_of_improvement(a[k], a[n + k]) for k in range(n)])])

                p, i = rly.get_interval_estimates(
                    {key: xs + ys}, poi, reps=reps, random_state=rs)
                v = [float(p[key][0]), float(i[key][0][0]), float(i[key][1][0])]
                if label == "all":
                    res["all"] = v
                else:
                    res["per_task"][label] = v
            out["improvement"][key] = res
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--scores", help="a scores file")
    src.add_argument("--runs", help="a sweep's runs folder")
    ap.add_argument("--write-scores", help="with --runs: also write the scores file here")
    ap.add_argument("--variants", help="with --runs: only these variant folders (comma-separated)")
    ap.add_argument("--reps", type=int, default=50000)
    ap.add_argument("--more", type=int, default=0, metavar="K",
                    help="also the per-task intervals with K more random states (3, 4, ...): "
                    "the bootstrap's Monte Carlo spread where two states understate it")
    ap.add_argument("--merge", metavar="EXPECTED",
                    help="with --more: add them to this earlier output instead of starting over")
    a = ap.parse_args()
    if a.scores:
        with open(a.scores) as f:
            data = json.load(f)
    else:
        data = from_runs(a.runs, a.variants.split(",") if a.variants else None)
        if a.write_scores:
            with open(a.write_scores, "w") as f:
                json.dump(data, f, indent=1)
    import rliable
    if a.merge:
        with open(a.merge) as f:
            out = json.load(f)
    else:
        out = {
            "rliable": getattr(rliable, "__version__", "1.2.0"),
            "reps": a.reps,
            "source": data["source"],
            "first": estimates(data, a.reps, 1),
            "second": estimates(data, a.reps, 2),
        }
    if a.more:
        out["more"] = [estimates(data, a.reps, 3 + k, improvement=False)["per_task"]
                       for k in range(a.more)]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
