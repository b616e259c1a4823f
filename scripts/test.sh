#!/usr/bin/env bash
# The whole test suite, slow and browser tests included (browser tests need /usr/bin/chromium).
#   scripts/test.sh               everything: the planner's tests on every core (pytest-xdist), then the browser
#                                 tests on their own (they time a page against one server: no neighbours)
#   scripts/test.sh ARGS...       pytest ARGS (one process), e.g. scripts/test.sh tests/test_qp.py -x
set -uo pipefail
cd "$(dirname "$0")/.."
if [ $# -gt 0 ]; then
  exec .venv/bin/python -m pytest -q "$@"
fi
rc=0
# --durations: the slowest tests, printed at the end of each run (where CI's time goes)
.venv/bin/python -m pytest -q --durations=10 -n "${WORKBENCH_TEST_WORKERS:-auto}" -m "not browser" || rc=$?
.venv/bin/python -m pytest -q --durations=25 -m browser || rc=$?
exit "$rc"
