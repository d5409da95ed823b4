#!/usr/bin/env bash
# Runs every check: the C++ unit tests (ctest), lint and types (ruff check, ruff format
# --check, mypy --strict as configured in pyproject.toml) and the Python tests (pytest).
# Fails if any fails; all always run.
set -uo pipefail
cd "$(dirname "$0")/.."
status=0
(cd build/py && ctest --output-on-failure -j2) || status=1
LINT_PATHS=(python tests bench examples scripts)
.venv/bin/ruff check "${LINT_PATHS[@]}" || status=1
.venv/bin/ruff format --check "${LINT_PATHS[@]}" || status=1
.venv/bin/mypy || status=1
.venv/bin/python -m pytest "$@" || status=1
exit $status
