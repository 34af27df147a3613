"""openad-gym: open-vocabulary affordance detection (OpenAD) inside MuJoCo robot-learning envs.

``import openad_gym`` makes the Gymnasium environments ``OpenADTouch-v0`` and ``OpenADGrasp-v0``
available, without importing Gymnasium itself (so ``import openad_gym.objects`` and the other
low layers stay free of it): when Gymnasium is already loaded the envs are registered at once,
otherwise as soon as anything imports it. Either order works::

    import openad_gym, gymnasium
    env = gymnasium.make("OpenADTouch-v0")

Without importing ``openad_gym`` first, name the module in the id:
``gymnasium.make("openad_gym:OpenADTouch-v0")``. (Gymnasium 1.x has no entry-point plugin
loading, so a plain ``gymnasium.make("OpenADTouch-v0")`` alone cannot find the envs.)
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import os as _os
import sys as _sys
import warnings as _warnings
from types import ModuleType

if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
    _os.environ["MUJOCO_GL"] = "egl"  # headless rendering by default (set before mujoco is imported)

__version__ = "0.1.0"

from openad_gym import vocabulary  # noqa: E402,F401


def _register_envs() -> None:
    """Register the envs with Gymnasium (imports it); skipped where the envs package is absent."""
    try:
        from openad_gym.envs import registration
    except ImportError:  # envs not built yet (or an optional dependency missing)
        return
    registration.register_all()


class _RegisterAfterLoad(importlib.abc.Loader):
    """Runs Gymnasium's own loader, then registers the envs; puts the real loader back first."""

    def __init__(self, loader: importlib.abc.Loader) -> None:
        self.loader = loader

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self.loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        module.__loader__ = self.loader
        if module.__spec__ is not None:
            module.__spec__.loader = self.loader
        self.loader.exec_module(module)  # type: ignore[attr-defined]
        try:
            _register_envs()
        except Exception as err:  # never break `import gymnasium` itself
            _warnings.warn(f"openad_gym could not register its Gymnasium envs: {err!r}", stacklevel=2)


class _GymnasiumImportHook(importlib.abc.MetaPathFinder):
    """One-shot import hook: wraps the loader of the first ``import gymnasium``, then leaves."""

    def find_spec(self, fullname: str, path: object = None, target: object = None):
        if fullname != "gymnasium":
            return None
        _remove_hook()
        spec = importlib.util.find_spec(fullname)  # the other finders' answer
        if spec is not None and hasattr(spec.loader, "exec_module"):
            spec.loader = _RegisterAfterLoad(spec.loader)
        return spec


def _remove_hook() -> None:
    _sys.meta_path[:] = [f for f in _sys.meta_path if type(f).__name__ != _GymnasiumImportHook.__name__]


if "gymnasium" in _sys.modules:
    _register_envs()  # already loaded, so registering costs nothing
else:
    _remove_hook()  # a re-import must not stack hooks
    _sys.meta_path.insert(0, _GymnasiumImportHook())
