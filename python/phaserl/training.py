"""``phaserl.train``: the trainer's DQN, DDPG and TD3 on any Gymnasium environment.

The Rust trainer drives the environment step by step. This module only adapts the
environment's spaces, observations and phase to what the trainer reads.
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
from gymnasium import spaces

from . import _phaserl
from ._phaserl import Policy
from .envs import FlyingWithWind, FreewayOnRamp

TAU = 2.0 * math.pi

PhaseSource = Callable[[np.ndarray, dict], float] | str | None


class _Adapter:
    """What the trainer steps: float32 observations and the phase, in radians in [0, 2pi)."""

    def __init__(self, env, phase: PhaseSource, needs_phase: bool):
        if not isinstance(env.observation_space, spaces.Box):
            raise TypeError(
                f"phaserl.train needs a Box observation space, not {env.observation_space}"
            )
        self.env = env
        self.observation_dim = int(np.prod(env.observation_space.shape))
        space = env.action_space
        if isinstance(space, spaces.Discrete):
            if space.start != 0:
                raise TypeError(f"Discrete actions must start at 0, not {space.start}")
            self.actions, self.low, self.high = int(space.n), None, None
        elif isinstance(space, spaces.Box):
            if not (np.isfinite(space.low).all() and np.isfinite(space.high).all()):
                raise TypeError("a Box action space needs finite bounds")
            self.actions = None
            self.low = [float(v) for v in np.ravel(space.low)]
            self.high = [float(v) for v in np.ravel(space.high)]
            self._shape = space.shape
            self._dtype = space.dtype
        else:
            raise TypeError(f"phaserl.train needs Discrete or Box actions, not {space}")
        if needs_phase and phase is None:
            raise ValueError(
                "this variant reads a phase: give phase= (a callable (obs, info) -> radians, or "
                "the name of an info key), or use variant='np'"
            )
        self._phase = phase

    def _phase_of(self, obs, info) -> float:
        if self._phase is None:
            return 0.0
        if isinstance(self._phase, str):
            if self._phase not in info:
                raise KeyError(f"the environment's info has no {self._phase!r} key for the phase")
            p = float(info[self._phase])
        else:
            p = float(self._phase(obs, info))
        if not math.isfinite(p):
            raise ValueError(f"the phase is not a finite number: {p}")
        return p % TAU

    def _obs(self, obs) -> np.ndarray:
        return np.ascontiguousarray(obs, dtype=np.float32).reshape(-1)

    def reset(self, seed):
        obs, info = self.env.reset(seed=seed)
        return self._obs(obs), self._phase_of(obs, info)

    def step(self, action):
        if self.actions is None:
            action = np.asarray(action, dtype=self._dtype).reshape(self._shape)
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._obs(obs), float(reward), bool(terminated), bool(truncated), self._phase_of(obs, info)


@dataclass(repr=False)
class TrainResult:
    """A finished run: the policy (loaded in the runtime), its bytes, every training episode
    (``episode``, ``env_step``, ``start_phase``, ``steps``, ``return``), the evaluations during
    training (``env_step``, ``mean_return``, ``mean_steps``; empty without ``eval_every``), the
    run folder if one was written, and the wall time in seconds. Its repr names the folder, the policy's
    shape, the episodes and the time, never the bytes (megabytes for an actor)."""

    policy: Policy
    policy_bytes: bytes
    episodes: list[dict] = field(repr=False)
    out: Path | None
    seconds: float
    evaluations: list[dict] = field(default_factory=list, repr=False)

    def __repr__(self) -> str:
        out = "no folder" if self.out is None else f"out={os.fspath(self.out)!r}"
        return (
            f"<phaserl.TrainResult {out} policy={self.policy!r} "
            f"({len(self.policy_bytes)} bytes) episodes={len(self.episodes)} "
            f"seconds={self.seconds:.1f}>"
        )


def _progress_printer(steps: int) -> Callable[[dict], None]:
    """A line on stderr at every tenth of the run (works in notebooks and logs alike)."""
    tenth = max(1, -(-steps // 10))
    state = {"next": tenth, "returns": []}

    def show(e: dict) -> None:
        state["returns"].append(e["return"])
        if e["env_step"] >= state["next"]:
            recent = state["returns"][-100:]
            print(
                f"step {e['env_step']}/{steps}: {e['episode'] + 1} episodes, "
                f"mean return of the last {len(recent)} {sum(recent) / len(recent):.2f}",
                file=sys.stderr,
                flush=True,
            )
            state["next"] = (e["env_step"] // tenth + 1) * tenth

    return show


def _progress_bar(steps: int):
    """A tqdm bar over the run's environment steps, with the mean return of the last 100
    episodes beside it. Returns the episode callback and the bar (closed at the run's end)."""
    try:
        from tqdm.auto import tqdm
    except ImportError as e:
        raise ImportError("progress='tqdm' needs tqdm: pip install tqdm") from e
    bar = tqdm(total=steps, unit="step", dynamic_ncols=True)
    returns: list[float] = []

    def show(e: dict) -> None:
        returns.append(e["return"])
        recent = returns[-100:]
        bar.update(e["env_step"] - bar.n)
        bar.set_postfix(episodes=e["episode"] + 1, mean_return=f"{sum(recent) / len(recent):.2f}")

    return show, bar


def train(
    env,
    *,
    phase: PhaseSource = None,
    algo: str = "dqn",
    variant: str = "phase",
    k: int | None = None,
    steps: int = 50_000,
    seed: int = 1,
    out: str | os.PathLike | None = None,
    force: bool = False,
    checkpoint_every: int = 0,
    resume: bool = False,
    eval_every: int = 0,
    eval_episodes: int = 10,
    eval_seed: int = 54321,
    threads: int = 1,
    callback: Callable[[dict], Any] | None = None,
    progress: bool | str = False,
    name: str | None = None,
    **hyperparameters: Any,
) -> TrainResult:
    """Trains a policy on the Gymnasium environment ``env``.

    ``phase`` is a callable ``(obs, info) -> radians`` or the name of an ``info`` key (any real
    number; it is wrapped into [0, 2pi)). ``np`` policies need none. ``algo`` is ``dqn``
    (Discrete actions), ``ddpg`` or ``td3`` (Box actions). ``variant`` is ``np``, ``ip``,
    ``ip-sincos`` or ``phase`` (with ``k`` control points, default 4). Hyperparameters are
    keyword arguments with the CLI's defaults. DQN takes ``hidden``, ``lr``, ``gamma``,
    ``batch``, ``replay``, ``learning_starts``, ``target_period``, ``epsilon_start``,
    ``epsilon_end``, ``epsilon_decay``, ``huber`` and ``updates_per_step``. DDPG and TD3 take
    ``hidden`` (two widths), ``actor_lr``, ``critic_lr``, ``tau``, ``gamma``, ``batch``,
    ``replay``, ``learning_starts``, ``policy_delay``, ``target_noise``, ``target_noise_clip``,
    ``critic_action`` (``first-layer`` or ``input``) and ``noise_sigma``.

    With ``out``, the run folder of ``phaserl train`` is written: ``config.toml`` (the run's
    settings, in the words and form ``phaserl train`` writes them; on one of phaserl's grid
    worlds, the file the CLI writes for the same settings), ``log.csv``, which grows during
    training, and ``policy.phrl``. A folder that already holds a run is refused unless
    ``force``. ``callback`` sees every finished episode as a dict; ``progress=True`` prints a line
    at every tenth of the run, and ``progress="tqdm"`` shows a tqdm bar (tqdm installed
    separately). Everything random in the learner flows from ``seed``. The
    environment's own randomness is seeded through its first ``reset(seed=...)``, which the
    trainer makes.

    With ``checkpoint_every=N`` (and ``out``), the run saves ``checkpoint.bin`` at the first
    episode start after every ``N`` steps, and ``resume=True`` continues from the folder's
    checkpoint (or starts afresh if it has none): the resumed run writes the same
    ``policy.phrl`` and ``log.csv``, byte for byte, as one that was never stopped. The trainer
    cannot save a Python environment's state, and need not: a checkpointed run seeds every
    episode's ``reset(seed=...)`` from the run's own stream, and on resume resets with the
    saved episode's seed again, checking that the observation it gets is the saved one. So any
    environment whose ``reset(seed=...)`` determines its state resumes exactly (one that does
    not is refused on resume). Seeding every reset is the one difference from a run without
    checkpoints, whose resets after the first are unseeded.

    With ``eval_every=N``, the policy so far is evaluated greedily through the runtime (as the
    firmware would run it) for ``eval_episodes`` episodes, the first reset seeded with
    ``eval_seed``, at the first episode start after every ``N`` steps and at the end; the
    evaluations run on ``env`` itself, which is then reset with its episode's seed back to
    where training left it, and ``eval.csv`` (``env_step,mean_return,mean_steps``, as
    ``phaserl train`` writes it) grows in ``out``; the result's ``evaluations`` hold them too.

    An environment that raises, or gives a NaN or wrongly shaped observation, stops the run
    with ``phaserl.EnvironmentFailure`` (a ``TrainingError``) naming the step, with the
    original exception as its ``__cause__``; the last checkpoint stays as it was.
    """
    if algo not in ("dqn", "ddpg", "td3"):
        raise ValueError(f"unknown algo {algo!r}: dqn, ddpg or td3")
    if variant not in ("np", "ip", "ip-sincos", "phase"):
        raise ValueError(f"unknown variant {variant!r}: np, ip, ip-sincos or phase")
    adapter = _Adapter(env, phase, needs_phase=variant != "np")
    if algo == "dqn" and adapter.actions is None:
        raise TypeError("DQN needs Discrete actions; use algo='ddpg' or 'td3' for Box actions")
    if algo != "dqn" and adapter.actions is not None:
        raise TypeError(f"{algo} needs Box actions; use algo='dqn' for Discrete actions")
    bar = None
    if progress == "tqdm":
        show, bar = _progress_bar(steps)
    elif progress is True or progress is False:
        show = _progress_printer(steps) if progress else None
    else:
        raise ValueError(f"progress must be True, False or 'tqdm', not {progress!r}")
    callbacks = [c for c in (callback, show) if c]

    def on_episode(e: dict) -> None:
        for c in callbacks:
            c(e)

    if name is None:
        spec = getattr(env, "spec", None)
        name = spec.id if spec is not None else type(env).__name__
    world = getattr(env, "unwrapped", env)
    task = world.task() if isinstance(world, (FreewayOnRamp, FlyingWithWind)) else None
    start = time.perf_counter()
    run = {
        "name": name,
        "algo": algo,
        "variant": variant,
        "k": k,
        "steps": int(steps),
        "seed": int(seed),
        "out": None if out is None else os.fspath(out),
        "force": bool(force),
        "checkpoint_every": int(checkpoint_every),
        "resume": bool(resume),
        "eval_every": int(eval_every),
        "eval_episodes": int(eval_episodes),
        "eval_seed": int(eval_seed),
        "threads": int(threads),
        "task": task,
        "frames": int(getattr(world, "frames", 1)) if task is not None else 1,
    }
    try:
        policy_bytes, episodes, evaluations = _phaserl.train(
            adapter, run, hyperparameters, on_episode if callbacks else None
        )
        if bar is not None:
            bar.update(bar.total - bar.n)  # the steps of the episode the run ended in
    finally:
        if bar is not None:
            bar.close()
    seconds = time.perf_counter() - start
    return TrainResult(
        policy=Policy.load(policy_bytes),
        policy_bytes=policy_bytes,
        episodes=episodes,
        out=None if out is None else Path(out),
        seconds=seconds,
        evaluations=evaluations,
    )
