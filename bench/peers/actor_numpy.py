"""One action of a Hopper-sized actor (11-400-300-3) in NumPy on one thread: the simplest Python a
user would write, as the peer of `cargo bench -p phaserl-runtime --bench act`.

- plain: three `W @ h + b` (ReLU, ReLU, tanh).
- phase, stacked: the four control-point matrices of a layer stacked into one `(4 out) x in`
  matrix, one matvec, then the cubic mix of the four output blocks (and of the biases).
- phase, blended: the naive formulation, the four matrices blended into one first, then a
  matvec (for reference: it reads the weights and writes a blended copy every action).

The phase function is the paper's cyclic Catmull-Rom spline over k = 4 control points, evaluated
at each action's phase (part of the timed work, as it is in the runtime). Weights are random in
[-0.05, 0.05), like the Rust bench's. Prints one JSON object.

Run (OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE are set on these machines for older OpenBLAS builds
and slow a current one, so unset both for this command):

    env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE bench/peers/.venv-np/bin/python bench/peers/actor_numpy.py
"""

import argparse
import json
import math
import time

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

WIDTHS = [11, 400, 300, 3]
K = 4


def catmull_rom(phase, k=K):
    """Indices and weights of the cyclic Catmull-Rom spline at `phase` (radians)."""
    p = (k * phase / (2 * math.pi)) % k
    k1 = int(p)
    w = p - k1
    idx = [(k1 - 1) % k, k1 % k, (k1 + 1) % k, (k1 + 2) % k]
    w2, w3 = w * w, w * w * w
    c = [
        -0.5 * w + w2 - 0.5 * w3,
        1.0 - 2.5 * w2 + 1.5 * w3,
        0.5 * w + 2.0 * w2 - 1.5 * w3,
        -0.5 * w2 + 0.5 * w3,
    ]
    return idx, np.array(c, dtype=np.float32)


def build(rng):
    plain, phase = [], []
    for i, o in zip(WIDTHS[:-1], WIDTHS[1:]):
        plain.append((rng.uniform(-0.05, 0.05, (o, i)).astype(np.float32),
                      rng.uniform(-0.05, 0.05, o).astype(np.float32)))
        w = rng.uniform(-0.05, 0.05, (K, o, i)).astype(np.float32)
        b = rng.uniform(-0.05, 0.05, (K, o)).astype(np.float32)
        phase.append((w, w.reshape(K * o, i).copy(), b))
    return plain, phase


def act_plain(layers, x):
    h = x
    for n, (w, b) in enumerate(layers):
        h = w @ h + b
        h = np.tanh(h) if n == len(layers) - 1 else np.maximum(h, 0.0)
    return h


def act_stacked(layers, x, phase):
    idx, c = catmull_rom(phase)
    h = x
    for n, (w, stacked, b) in enumerate(layers):
        o = w.shape[1]
        z = (stacked @ h).reshape(K, o)[idx]
        h = c @ z + c @ b[idx]
        h = np.tanh(h) if n == len(layers) - 1 else np.maximum(h, 0.0)
    return h


def act_blended(layers, x, phase):
    idx, c = catmull_rom(phase)
    h = x
    for n, (w, _, b) in enumerate(layers):
        wb = np.tensordot(c, w[idx], axes=1)
        h = wb @ h + c @ b[idx]
        h = np.tanh(h) if n == len(layers) - 1 else np.maximum(h, 0.0)
    return h


def per_action_us(f, iters, rounds):
    for _ in range(iters):  # warm-up
        f()
    times = []
    for _ in range(rounds):
        t = time.perf_counter()
        for _ in range(iters):
            f()
        times.append((time.perf_counter() - t) / iters * 1e6)
    return float(np.median(times))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iters", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=15)
    a = ap.parse_args()
    rng = np.random.default_rng(1)
    plain, phase = build(rng)
    x = np.sin(np.arange(11, dtype=np.float32) * 0.7)
    state = {"t": 0.0}

    def next_phase():
        state["t"] += 0.01
        return state["t"]

    with threadpool_limits(limits=1):
        info = [
            {k: i.get(k) for k in ("internal_api", "version", "architecture", "num_threads")}
            for i in threadpool_info()
        ]
        out = {
            "peer": "numpy",
            "numpy": np.__version__,
            "blas": info,
            "actor": "11-400-300-3",
            "plain_us": per_action_us(lambda: act_plain(plain, x), a.iters, a.rounds),
            "phase_stacked_us": per_action_us(
                lambda: act_stacked(phase, x, next_phase()), a.iters, a.rounds),
            "phase_blended_us": per_action_us(
                lambda: act_blended(phase, x, next_phase()), a.iters // 4, a.rounds),
        }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
