#!/usr/bin/env bash
# The whole test suite under AddressSanitizer + UndefinedBehaviorSanitizer:
# the C++ unit tests, then pytest against a sanitized build of the Python module
# (installed into its own virtual environment, .venv-asan, so .venv is left alone).
set -euo pipefail
cd "$(dirname "$0")/.."
flags=(-DCOMMFIELD_SANITIZE=ON -DCOMMFIELD_NATIVE=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo)

.venv/bin/cmake -S . -B build/asan-ctest -G Ninja -DCOMMFIELD_TESTS=ON "${flags[@]}" >/dev/null
.venv/bin/cmake --build build/asan-ctest
(cd build/asan-ctest && ctest --output-on-failure)

if [ ! -x .venv-asan/bin/python ]; then
  python3 -m venv .venv-asan
  .venv-asan/bin/python -m pip install -q -r requirements-dev.txt
fi
defines=()
for f in "${flags[@]}"; do defines+=("-Ccmake.define.${f#-D}"); done
.venv-asan/bin/python -m pip install -q --no-build-isolation --no-deps \
  -Cbuild-dir=build/asan-python -Ccmake.build-type=RelWithDebInfo "${defines[@]}" .
# Python itself is not instrumented: preload the runtime; CPython's allocations are not leaks.
export LD_PRELOAD="$(gcc -print-file-name=libasan.so):$(gcc -print-file-name=libubsan.so)"
export ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
# From the repository root: python/commfield is not importable from here, so the tests
# use the sanitized build installed in .venv-asan.
.venv-asan/bin/python -m pytest -q -p no:cacheprovider "${@:-tests/python}"
