#!/usr/bin/env bash
# Set up (idempotent) and run the test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# One test process per core (pytest-xdist), one torch thread each; tests that share a resource (a
# local Ray, a module's trained fixture) carry an xdist_group mark and run in one process.
# PYTEST_WORKERS=0 runs them in one.
export MUJOCO_GL=${MUJOCO_GL:-egl} OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
status=0
.venv/bin/python -m pytest -n "${PYTEST_WORKERS:-2}" --dist loadgroup --durations=25 "$@" || status=$?
# tests/test_rllib.py (marked slow) needs RLlib, which lives in .venv-rllib (scripts/setup.sh); the
# main venv skips it. It runs there next when a -m expression is given (-m slow: CI's second run;
# -m "": everything), unless the arguments name test files (then they say what runs).
named=0 marked=0
for arg in "$@"; do
    if [ -e "${arg%%::*}" ]; then named=1; fi
    if [ "$arg" = "-m" ]; then marked=1; fi
done
if [ "$named" = 0 ] && [ "$marked" = 1 ] && [ -x .venv-rllib/bin/python ]; then
    rllib_status=0
    echo "--- tests/test_rllib.py (.venv-rllib) ---"
    .venv-rllib/bin/python -m pytest "$@" tests/test_rllib.py || rllib_status=$?
    # 5: no test selected
    if [ "$status" = 0 ] && [ "$rllib_status" != 5 ]; then status=$rllib_status; fi
fi
exit "$status"
