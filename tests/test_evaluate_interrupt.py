"""Ctrl-C on the real command line, in a subprocess: ``openad-gym evaluate`` gets SIGINT (sent to its
process group, as a terminal sends it) once an episode is done and exits 130 with a partial report
of the finished episodes; any command stopped while it imports torch exits 130 in one line."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent

EVALUATE = """
import sys
from conftest import register_toy
from openad_gym.cli import main
register_toy()
sys.exit(main(sys.argv[1:]))
"""
"""The real ``main`` on the toy env (registered in the subprocess as the test session does)."""

SIGINT_ON_TORCH_IMPORT = """
import os, signal, sys
class SigintOnTorch:
    def find_spec(self, name, path=None, target=None):
        if name == "torch":
            os.kill(os.getpid(), signal.SIGINT)
        return None
from openad_gym.cli import main
assert "torch" not in sys.modules
sys.meta_path.insert(0, SigintOnTorch())
sys.exit(main(sys.argv[1:]))
"""
"""A real SIGINT to this process the moment anything first imports torch (inside ``main``)."""


def _start(code: str, *args: str, stderr=subprocess.PIPE) -> subprocess.Popen:
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), OMP_NUM_THREADS="1",
               PYTHONPATH=os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]))
    # a fresh session, SIGINT not ignored: as under a terminal (a backgrounded pytest hands it ignored)
    return subprocess.Popen([sys.executable, "-c", code, *args], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=stderr, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _finish(proc: subprocess.Popen, timeout: float = 30.0) -> tuple[str, str]:
    try:
        return proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"the command did not end within {timeout} s of one SIGINT")


@pytest.mark.slow  # heavy; CI runs it (.ci/run: -m slow)
def test_ctrl_c_in_evaluate_exits_130_with_a_partial_report(tmp_path):
    out, log = tmp_path / "ev", tmp_path / "stderr.txt"
    with log.open("w") as err_file:
        proc = _start(EVALUATE, "evaluate", "--env", "ToyTouch-v0", "--policy", "random", "--perception", "oracle",
                      "--episodes", "100000", "--out", str(out), stderr=err_file)
        deadline = time.monotonic() + 120
        while not re.search(r"\b([1-9]\d*)/100000\b", log.read_text()):  # the progress bar: an episode done
            if proc.poll() is not None:
                pytest.fail(f"evaluate ended before it was interrupted (rc {proc.returncode}):\n{log.read_text()}")
            if time.monotonic() > deadline:
                os.killpg(proc.pid, signal.SIGKILL)
                pytest.fail(f"no episode finished within 120 s:\n{log.read_text()}")
            time.sleep(0.1)
        os.killpg(proc.pid, signal.SIGINT)
        stdout, _ = _finish(proc)
    err = log.read_text()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    last = err.strip().splitlines()[-1]
    done = int(re.fullmatch(rf"openad-gym: evaluate interrupted after (\d+) of 100000 episodes; "
                            rf"partial report in {re.escape(str(out))}", last).group(1))
    assert done >= 1 and "PARTIAL REPORT" in stdout
    data = json.loads((out / "summary.json").read_text())
    assert data["partial"] is True and data["episodes_done"] == done == len(data["episodes"])
    assert data["episodes_planned"] == 100000
    assert [e["seed"] for e in data["episodes"]] == list(range(done))  # the first episodes, in order
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ev", "stderr.txt"]  # no temporary folder left


def test_ctrl_c_while_importing_torch_exits_130_in_one_line():
    proc = _start(SIGINT_ON_TORCH_IMPORT, "evaluate", "--env", "ToyTouch-v0", "--policy", "random")
    stdout, err = _finish(proc)
    assert proc.returncode == 130, err
    assert err == "openad-gym: interrupted\n" and stdout == ""
