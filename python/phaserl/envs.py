"""The paper's grid worlds as Gymnasium environments, backed by the trainer's Rust ones.

The phase is in ``info["phase"]`` (radians, in [0, 2pi)). Seeding works as in Gymnasium:
``reset(seed=s)`` reseeds the world, and a later ``reset()`` goes on from there. So an
episode stream seeded with ``s`` is the one that ``phaserl eval --random --seed s`` evaluates.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ._phaserl import GridWorld


# A cell's colour in ``rgb_array`` frames, and its size in pixels.
_COLOURS = {
    "A": (220, 40, 40),
    "#": (60, 60, 60),
    "1": (40, 160, 60),
    "2": (40, 90, 200),
    ".": (235, 235, 235),
}
_CELL = 16


class _Grid(gym.Env):
    """A grid world: ``Discrete(5)`` moves, a ``Box`` of float32 observations.

    ``render_mode="ansi"`` renders the grid as text, the top row (the goals' row) first: ``A``
    the agent, ``#`` an obstacle, ``1`` and ``2`` the goals, ``.`` a free cell.
    ``render_mode="rgb_array"`` renders the same picture as an RGB image, 16 pixels a cell.
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 8}
    _kind = ""

    def __init__(
        self,
        *,
        start: tuple[int, int] | None = None,
        frames: int = 1,
        render_mode: str | None = None,
        **world: Any,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: ansi, rgb_array or None")
        self.render_mode = render_mode
        self._world = GridWorld(self._kind, start=start, frames=frames, **world)
        self.frames = frames
        dim = self._world.observation_dim
        # Cells and obstacles as fractions of the grid's width.
        self.observation_space = spaces.Box(0.0, 1.0, shape=(dim,), dtype=np.float32)
        self.action_space = spaces.Discrete(self._world.actions)

    def __repr__(self) -> str:
        given = {k: v for k, v in self.task().items() if k != "env" and v is not None}
        settings = ", ".join(f"{k}={v!r}" for k, v in given.items())
        return f"{type(self).__name__}({settings}, frames={self.frames})"

    def render(self):
        """The current frame in the ``render_mode`` the environment was made with (``None``
        without one)."""
        if self.render_mode is None:
            return None
        text = self._world.text_frame()
        if self.render_mode == "ansi":
            return text
        rows = text.splitlines()
        image = np.array([[_COLOURS[c] for c in row] for row in rows], dtype=np.uint8)
        return np.kron(image, np.ones((_CELL, _CELL, 1), dtype=np.uint8))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None and seed < 0:
            raise ValueError(f"seed must be non-negative, not {seed}")
        obs, phase = self._world.reset(seed)
        return obs, {"phase": phase}

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        obs, reward, terminated, truncated, phase = self._world.step(int(action))
        return obs, float(reward), terminated, truncated, {"phase": phase}


class FreewayOnRamp(_Grid):
    """Freeway On-Ramp: the goals' rewards follow a cycle. ``setting`` is
    ``omega1:omega2,phi1:phi2`` as on the command line (``8:8,pi:0`` is Table 1's first row)."""

    _kind = "freeway"

    def __init__(self, setting: str = "8:8,pi:0", **kwargs: Any):
        super().__init__(setting=setting, **kwargs)
        self.setting = setting

    def task(self) -> dict:
        """The world as ``phaserl train`` names it: ``--env freeway --setting ...``."""
        return {"env": "freeway", "setting": self.setting, "p_wind": None, "directions": None}


class FlyingWithWind(_Grid):
    """Flying with Wind: a wind whose direction turns through ``directions`` headings pushes
    the agent with probability ``p_wind``."""

    _kind = "wind"

    def __init__(self, p_wind: float = 0.6, directions: int = 8, **kwargs: Any):
        super().__init__(p_wind=p_wind, directions=directions, **kwargs)
        self.p_wind = p_wind
        self.directions = directions

    def task(self) -> dict:
        """The world as ``phaserl train`` names it: ``--env wind --p-wind ... --directions ...``."""
        return {"env": "wind", "setting": None, "p_wind": self.p_wind, "directions": self.directions}


def register_envs() -> None:
    """Registers ``phaserl/FreewayOnRamp-v0`` and ``phaserl/FlyingWithWind-v0`` (done on import)."""
    for name, cls in (("FreewayOnRamp", FreewayOnRamp), ("FlyingWithWind", FlyingWithWind)):
        env_id = f"phaserl/{name}-v0"
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=f"{__name__}:{cls.__name__}")
