#!/usr/bin/env bash
# Regenerates python/commfield/_core.pyi from the built module (pybind11-stubgen).
set -euo pipefail
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
.venv/bin/pybind11-stubgen commfield._core -o "$tmp" --numpy-array-remove-parameters >/dev/null
cp "$tmp/commfield/_core.pyi" python/commfield/_core.pyi
rm -rf "$tmp"
echo "wrote python/commfield/_core.pyi"
