"""Vector envs: ``gymnasium.make_vec`` with Gymnasium's default (fork) start method."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent("""
    import gymnasium, numpy as np, openad_gym, torch
    assert torch.get_num_threads() == 2, torch.get_num_threads()
    env = gymnasium.make_vec("OpenADTouch-v0", num_envs=2, vectorization_mode="async", num_points=256)
    obs, info = env.reset(seed=0)
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert obs["region_points"].shape[0] == 2 and np.all(np.isfinite(reward))
    env.close()
    print("VECTOR-OK")
""")


def test_async_make_vec_with_the_default_fork_start_does_not_hang():
    """Issue 13.12: forked workers hung in the detector's first torch op (OpenMP pool after fork)."""
    env = {**os.environ, "OMP_NUM_THREADS": "2"}  # the hang needs a multi-threaded parent
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=240)
    assert out.returncode == 0 and "VECTOR-OK" in out.stdout, out.stderr[-2000:]
