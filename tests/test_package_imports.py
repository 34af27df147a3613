"""Layering: the low layers import without Gymnasium; the envs still register for users."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest


def _run(code: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=240)


@pytest.mark.parametrize("module", ["openad_gym", "openad_gym.objects", "openad_gym.vocabulary",
                                    "openad_gym.perception.sampling", "openad_gym.data.formats"])
def test_low_layers_import_without_gymnasium(module):
    out = _run(f"import sys, {module}; print('GYM' if 'gymnasium' in sys.modules else 'NO-GYM')")
    assert out.returncode == 0 and out.stdout.strip() == "NO-GYM", out.stderr[-2000:]


@pytest.mark.parametrize("code", [
    "import openad_gym, gymnasium",                          # the README's order
    "import gymnasium, openad_gym",                          # Gymnasium already loaded
    "import openad_gym\nfrom gymnasium import spaces\nimport gymnasium",  # a submodule first
    "import gymnasium",                                      # the module named in the id
], ids=["openad_gym-first", "gymnasium-first", "submodule-first", "module-in-id"])
def test_gymnasium_make_finds_the_envs(code):
    env_id = "openad_gym:OpenADTouch-v0" if code == "import gymnasium" else "OpenADTouch-v0"
    out = _run(code + f"""
env = gymnasium.make({env_id!r}, perception="oracle")
assert "OpenADGrasp-v0" in gymnasium.registry
loader = gymnasium.__loader__  # the import hook put Gymnasium's own loader back
assert gymnasium.__spec__.loader is loader and type(loader).__module__ != "openad_gym"
print("MADE", type(env.unwrapped).__name__)
""")
    assert out.returncode == 0 and "MADE OpenADTouchEnv" in out.stdout, out.stderr[-3000:]


def test_the_headless_rendering_default_stays():
    out = _run("import os; os.environ.pop('MUJOCO_GL', None); os.environ.pop('DISPLAY', None)\n"
               "import openad_gym; print(os.environ['MUJOCO_GL'])")
    assert out.returncode == 0 and out.stdout.strip() == "egl", out.stderr[-2000:]
