"""The Python package's cost per decision, beside NumPy computing the same network.

For a phase-functioned Q network from tests/data (30-8-8-5), a Hopper-sized phase actor
(11-400-300-3, random weights from `phaserl init`) and the plain (np) actor of the same shape,
it measures four things:

- `Policy.act` per call, against one decision in NumPy (the four control-point matrices of a
  layer stacked into one matrix, one matvec, then the cubic mix of the four output blocks).
- `Policy.act_batch` over N rows with a phase each (GIL released, rows one after another in the
  runtime), against NumPy's batched formulation: one (N x in) @ (in x 4 out) matmul per layer,
  then each row's cubic mix (for the plain actor, one (N x in) @ (in x out) matmul).

Each figure is the median of 7 rounds, on one thread (NumPy's BLAS is held to one). The NumPy network is built from `Policy.info()`'s
weights, and its answers are checked against the runtime's: the float32 sums run in another
order, so they agree to rounding, not bit for bit. Prints one JSON object per policy.

    env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE python bench/peers/python_policy.py
"""

import json
import math
import os
import subprocess
import tempfile
import time
from pathlib import Path

# One BLAS thread: the runtime computes on one core, and so does the peer.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import phaserl  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
K = 4


def cli() -> str:
    return os.environ.get("PHASERL_BIN") or str(ROOT / "target" / "release" / "phaserl")


def catmull_rom(phases):
    """Per row: the four control-point indices and the spline's weights at each phase."""
    p = np.mod(K * np.asarray(phases, dtype=np.float64) / (2 * math.pi), K)
    k1 = np.floor(p).astype(np.int64)
    w = (p - k1).astype(np.float32)
    idx = np.stack([(k1 - 1) % K, k1 % K, (k1 + 1) % K, (k1 + 2) % K], axis=1)
    w2, w3 = w * w, w * w * w
    c = np.stack(
        [-0.5 * w + w2 - 0.5 * w3, 1 - 2.5 * w2 + 1.5 * w3, 0.5 * w + 2 * w2 - 1.5 * w3, -0.5 * w2 + 0.5 * w3],
        axis=1,
    )
    return idx, c.astype(np.float32)


ACT = {"relu": lambda x: np.maximum(x, 0), "tanh": np.tanh, "linear": lambda x: x}


class NumpyNet:
    """The file's phase-functioned network in NumPy."""

    def __init__(self, info):
        assert info["variant"] in ("phase", "np") and info["obs_norm"] is None
        self.plain = info["variant"] == "np"
        self.layers = []
        for layer in info["layers"]:
            w = np.asarray(layer["weights"], dtype=np.float32)  # [cp][out][in]
            b = np.asarray(layer["bias"], dtype=np.float32)  # [cp][out]
            out, inp = w.shape[1], w.shape[2]
            stacked = np.ascontiguousarray(w.transpose(2, 0, 1).reshape(inp, len(w) * out))  # in x (cp out)
            self.layers.append((stacked, b, out, ACT[layer["activation"]]))

    def batch(self, x, phases):
        if self.plain:
            h = x
            for stacked, b, out, act in self.layers:
                h = act(h @ stacked + b[0])
            return h
        idx, c = catmull_rom(phases)
        rows = np.arange(len(x))[:, None]
        h = x
        for stacked, b, out, act in self.layers:
            y = (h @ stacked).reshape(len(x), K, out)  # every control point's output
            mixed = np.einsum("nj,njo->no", c, y[rows, idx]) + np.einsum("nj,njo->no", c, b[idx])
            h = act(mixed)
        return h

    def one(self, x, phase):
        if self.plain:
            return self.batch(x[None, :], None)[0]
        idx, c = catmull_rom([phase])
        idx, c = idx[0], c[0]
        h = x
        for stacked, b, out, act in self.layers:
            y = (h @ stacked).reshape(K, out)
            h = act(c @ y[idx] + c @ b[idx])
        return h


def median_time(fn, rounds=7):
    fn()
    times = []
    for _ in range(rounds):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def measure(name, policy, calls=5_000, n=4_096):
    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, (n, policy.observation_dim)).astype(np.float32)
    phases = rng.uniform(0, 2 * math.pi, n).astype(np.float32)
    net = NumpyNet(policy.info())
    # The two agree, to float32 rounding.
    ours, _ = policy.act_batch(obs[:256], phases[:256])
    theirs = net.batch(obs[:256], phases[:256])
    if policy.head == "actor":
        theirs = np.tanh(theirs) if policy.info()["activations"][-1] != "tanh" else theirs
    max_diff = float(np.max(np.abs(ours - theirs)))
    assert max_diff < 1e-4, max_diff
    one_obs, one_phase = obs[0], float(phases[0])

    def act_loop():
        for _ in range(calls):
            policy.act(one_obs, one_phase)

    def numpy_loop():
        for _ in range(calls):
            net.one(one_obs, one_phase)

    act_s = median_time(act_loop) / calls
    numpy_s = median_time(numpy_loop) / calls
    batch_s = median_time(lambda: policy.act_batch(obs, phases))
    numpy_batch_s = median_time(lambda: net.batch(obs, phases))
    return {
        "policy": name,
        "act_us_per_call": act_s * 1e6,
        "numpy_us_per_decision": numpy_s * 1e6,
        "act_batch_rows_per_s": n / batch_s,
        "numpy_batch_rows_per_s": n / numpy_batch_s,
        "batch_rows": n,
        "max_abs_difference": max_diff,
    }


def main():
    with tempfile.TemporaryDirectory() as d:
        actor = Path(d) / "actor.phrl"
        subprocess.run(
            [cli(), "init", "--arch", "11,400,300,3", "--variant", "phase", "--head", "actor",
             "--seed", "3", "--out", str(actor)],
            check=True, capture_output=True,
        )
        plain = Path(d) / "plain.phrl"
        subprocess.run(
            [cli(), "init", "--arch", "11,400,300,3", "--variant", "np", "--head", "actor",
             "--seed", "3", "--out", str(plain)],
            check=True, capture_output=True,
        )
        for name, path in (
            ("q_phase 30-8-8-5", ROOT / "tests/data/q_phase.phrl"),
            ("phase actor 11-400-300-3", actor),
            ("plain actor 11-400-300-3", plain),
        ):
            print(json.dumps(measure(name, phaserl.Policy.load(path))), flush=True)


if __name__ == "__main__":
    main()
