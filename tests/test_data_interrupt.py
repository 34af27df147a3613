"""Ctrl-C during ``openad-gym data build``: the real command line in a subprocess gets SIGINT (sent
to its whole process group, as a terminal sends it) once its workers are writing; it must end with
exit code 130 and a one-line message, no traceback, no temporary folder and no half-written
``--out`` (an existing one, with ``--overwrite``, left as it was)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEADER = 3
"""Bytes of an empty streamed pickle list (PROTO, protocol, EMPTY_LIST): more means a shape was written."""


def _build(out: Path, workers: int, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "openad_gym.cli", "data", "build", "--out", str(out),
           "--shapes-per-category", "5000", "--views", "1", "--categories", "Mug", "--points", "64",
           "--workers", str(workers), "--no-progress", *extra]
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), OMP_NUM_THREADS="1")
    # SIGINT back to its default in the child: a shell that starts the tests in the background hands
    # them SIGINT ignored, and Python then never turns it into KeyboardInterrupt
    return subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_for_shapes(proc: subprocess.Popen, parent: Path, name: str, timeout: float = 60.0) -> None:
    """Wait until the build's temporary folder holds a written shape (the workers are running)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        parts = list(parent.glob(f".{name}.*.tmp/openad/full_shape_train_data.pkl.part"))
        if any(p.stat().st_size > HEADER for p in parts if p.exists()):
            return
        if proc.poll() is not None:
            pytest.fail(f"the build ended before it was interrupted (rc {proc.returncode}):\n{proc.stderr.read()}")
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    pytest.fail(f"no shape written within {timeout} s")


@pytest.mark.parametrize("workers, overwrite", [(1, True), pytest.param(2, False, marks=pytest.mark.slow)])
def test_one_ctrl_c_ends_the_build_with_130_and_leaves_nothing(tmp_path, workers, overwrite):
    out = tmp_path / "ds"
    if overwrite:
        out.mkdir()
        (out / "keep.txt").write_text("old")
    proc = _build(out, workers, *(["--overwrite"] if overwrite else []))
    _wait_for_shapes(proc, tmp_path, out.name)
    os.killpg(proc.pid, signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail("the build did not end within 20 s of one SIGINT")
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.strip().splitlines()[-1] == (
        f"openad-gym: data build interrupted; {out} {'left as it was' if overwrite else 'not written'}")
    if overwrite:
        assert [p.name for p in tmp_path.iterdir()] == ["ds"] and [p.name for p in out.iterdir()] == ["keep.txt"]
        assert (out / "keep.txt").read_text() == "old"
    else:
        assert list(tmp_path.iterdir()) == []  # no temporary folder, no --out
