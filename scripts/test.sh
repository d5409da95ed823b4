#!/usr/bin/env bash
# Runs every check: the C++ unit tests (ctest), lint and types (ruff check, ruff format
# --check, mypy --strict as configured in pyproject.toml), the Python tests (pytest, on
# every core), then the numerical tests again with OpenBLAS forced to another kernel
# family (scripts/blas_kernel.py), as on another CPU. Fails if any fails; all always run.
# Arguments go to the first pytest run; with arguments the second run is left out.
set -uo pipefail
cd "$(dirname "$0")/.."
status=0
LINT_PATHS=(python tests bench examples scripts)
.venv/bin/ruff check "${LINT_PATHS[@]}" || status=1
.venv/bin/ruff format --check "${LINT_PATHS[@]}" || status=1
# mypy (one core, ~15 s) beside ctest
.venv/bin/mypy > build/mypy.log 2>&1 &
mypy_pid=$!
(cd build/py && ctest --output-on-failure -j2) || status=1
wait "$mypy_pid" || status=1
cat build/mypy.log
# loadscope: a module's tests share one worker, so module fixtures are built once.
PYTEST=(.venv/bin/python -m pytest -n auto --dist loadscope)
"${PYTEST[@]}" "$@" || status=1

# The tests whose results come through BLAS/LAPACK: the fits, kriging and its connectivity,
# the exact field and the records, less a few that take over 10 s each. On another kernel
# family they must hold to the tolerances they state.
NUMERICAL=()
for name in learning likelihood kriging regression exact_lambda fields trend; do
  NUMERICAL+=("tests/python/test_$name.py")
done
SLOW='M500 or M2000 or sweep_rows or paper_scenario_connectivity'
if [ $# -eq 0 ]; then
  if kernel=$(.venv/bin/python scripts/blas_kernel.py); then
    echo "== the numerical tests again with OpenBLAS's $kernel kernels (OPENBLAS_CORETYPE)"
    OPENBLAS_CORETYPE=$kernel OPENBLAS_VERBOSE=2 "${PYTEST[@]}" -q --durations=5 \
      -k "not ($SLOW)" "${NUMERICAL[@]}" \
      || status=1
  else
    echo "== no other OpenBLAS kernel family runs on this CPU: the second run is left out"
  fi
fi
exit $status
