"""phaserl from Python: phase-functioned policies, the paper's grid worlds, and training.

- ``Policy.load(path_or_bytes)`` runs a ``.phrl`` policy through the same runtime as
  ``phaserl act`` and the firmware, so it gives the same outputs bit for bit.
- ``from_onnx(path)`` and ``from_sb3(path, vecnormalize=...)`` import plain MLP policies
  trained elsewhere (an ONNX graph; a Stable-Baselines3 TD3, DDPG, SAC or DQN model) as a
  ``Policy``; ``Policy.save(path)`` writes its ``.phrl`` file.
- ``replay(log, policy)`` replays an episode log bit for bit.
- Importing the package registers ``phaserl/FreewayOnRamp-v0`` and
  ``phaserl/FlyingWithWind-v0`` with Gymnasium.
- ``train(env, ...)`` trains Phase-DQN, Phase-DDPG or Phase-TD3 (or their ``np``, ``ip`` and
  ``ip-sincos`` baselines) on any Gymnasium environment, and writes the same run folder as
  ``phaserl train``.
"""

from ._phaserl import (
    EnvironmentFailure,
    Policy,
    PolicyError,
    PolicyFileError,
    PolicyInputError,
    TrainingError,
    UnsupportedModelError,
    __version__,
    from_onnx,
    from_sb3,
    replay,
)
from .envs import FlyingWithWind, FreewayOnRamp, register_envs
from .training import TrainResult, train

register_envs()

__all__ = [
    "EnvironmentFailure",
    "FlyingWithWind",
    "FreewayOnRamp",
    "Policy",
    "PolicyError",
    "PolicyFileError",
    "PolicyInputError",
    "TrainResult",
    "TrainingError",
    "UnsupportedModelError",
    "__version__",
    "from_onnx",
    "from_sb3",
    "register_envs",
    "replay",
    "train",
]
