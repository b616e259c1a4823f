#!/usr/bin/env bash
# The whole test suite, slow and browser tests included (browser tests need /usr/bin/chromium).
set -euo pipefail
cd "$(dirname "$0")/.."
exec .venv/bin/python -m pytest -q "$@"
