#!/usr/bin/env bash
# Create .venv and install the workbench with its test dependencies. Safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e '.[test,pyroboplan,roboplan]'
# The pyroboplan benchmark peer pins pin==4.0.0; its planners run on our pinocchio, so it goes in without its pins.
.venv/bin/python -m pip install --quiet --no-deps pyroboplan==1.3.1
# numba compiles the planner's kernels into their disk cache (workbench/**/__pycache__) on first use: a few
# minutes from scratch on a 2-core VM. One plan here pays it once, instead of the first plan a user starts.
echo "compiling the planner's kernels (first run only, a few minutes)..."
.venv/bin/workbench plan scenes/u_trap.toml --method full >/dev/null || echo "warning: the warm-up plan did not succeed (exit $?)"
echo "workbench installed in .venv ($(.venv/bin/python -c 'import workbench; print(workbench.__version__)'))"
