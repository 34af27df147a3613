#!/usr/bin/env bash
# Set up (idempotent) and run the test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# One test process per core (pytest-xdist), one torch thread each; tests that share a resource (a
# local Ray, a module's trained fixture) carry an xdist_group mark and run in one process.
# PYTEST_WORKERS=0 runs them in one.
export MUJOCO_GL=${MUJOCO_GL:-egl} OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
# tests/test_rllib.py needs RLlib, which lives in .venv-rllib (scripts/setup.sh); the main venv
# skips it. It runs there alongside the main suite (its report follows), unless the arguments
# name test files (then they say what runs).
named=0
for arg in "$@"; do
    if [ -e "${arg%%::*}" ]; then named=1; fi
done
rllib_pid=""
if [ "$named" = 0 ] && [ -x .venv-rllib/bin/python ]; then
    rllib_log=$(mktemp)
    trap 'rm -f "$rllib_log"' EXIT
    .venv-rllib/bin/python -m pytest "$@" tests/test_rllib.py > "$rllib_log" 2>&1 &
    rllib_pid=$!
fi
status=0
.venv/bin/python -m pytest -n "${PYTEST_WORKERS:-2}" --dist loadgroup --durations=25 "$@" || status=$?
if [ -n "$rllib_pid" ]; then
    rllib_status=0
    wait "$rllib_pid" || rllib_status=$?
    echo "--- tests/test_rllib.py (.venv-rllib) ---"
    cat "$rllib_log"
    # 5: no test selected (e.g. -m slow)
    if [ "$status" = 0 ] && [ "$rllib_status" != 5 ]; then status=$rllib_status; fi
fi
exit "$status"
