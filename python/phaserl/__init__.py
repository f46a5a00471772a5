"""phaserl from Python: phase-functioned policies, the paper's grid worlds, and training.

- ``Policy.load(path_or_bytes)`` runs a ``.phrl`` policy through the same runtime as
  ``phaserl act`` and the firmware, so it gives the same outputs bit for bit.
- ``replay(log, policy)`` replays an episode log bit for bit.
- Importing the package registers ``phaserl/FreewayOnRamp-v0`` and
  ``phaserl/FlyingWithWind-v0`` with Gymnasium.
- ``train(env, ...)`` trains Phase-DQN, Phase-DDPG or Phase-TD3 (or their ``np``, ``ip`` and
  ``ip-sincos`` baselines) on any Gymnasium environment, and writes the same run folder as
  ``phaserl train``.
"""

from ._phaserl import (
    Policy,
    PolicyError,
    PolicyFileError,
    PolicyInputError,
    TrainingError,
    __version__,
    replay,
)
from .envs import FlyingWithWind, FreewayOnRamp, register_envs
from .training import TrainResult, train

register_envs()

__all__ = [
    "FlyingWithWind",
    "FreewayOnRamp",
    "Policy",
    "PolicyError",
    "PolicyFileError",
    "PolicyInputError",
    "TrainResult",
    "TrainingError",
    "__version__",
    "register_envs",
    "replay",
    "train",
]
