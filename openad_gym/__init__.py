"""openad-gym: open-vocabulary affordance detection (OpenAD) inside MuJoCo robot-learning envs.

``import openad_gym`` registers the Gymnasium environments ``OpenADTouch-v0`` and
``OpenADGrasp-v0`` (when the envs package is installed alongside).
"""

from __future__ import annotations

import os as _os

if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
    _os.environ["MUJOCO_GL"] = "egl"  # headless rendering by default (set before mujoco is imported)

__version__ = "0.1.0"

from openad_gym import vocabulary  # noqa: F401


def _register_envs() -> None:
    try:
        from openad_gym.envs import registration
    except ImportError:  # envs not built yet (or an optional dependency missing)
        return
    registration.register_all()


_register_envs()
