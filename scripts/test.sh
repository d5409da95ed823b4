#!/usr/bin/env bash
# Runs every test: the C++ unit tests (ctest) and the Python tests (pytest).
# Fails if either fails; both always run.
set -uo pipefail
cd "$(dirname "$0")/.."
status=0
(cd build/ctest && ctest --output-on-failure -j2) || status=1
.venv/bin/python -m pytest "$@" || status=1
exit $status
