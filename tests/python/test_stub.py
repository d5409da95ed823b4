"""The committed type stub of the compiled module is the one ``scripts/stubgen.sh`` writes."""

from __future__ import annotations

import difflib
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("pybind11_stubgen")

ROOT = Path(__file__).resolve().parents[2]
STUB = ROOT / "python" / "commfield" / "_core.pyi"


def _generate(out: Path, hash_seed: str) -> str:
    env = {**os.environ, "PYTHON": sys.executable, "PYTHONHASHSEED": hash_seed}
    subprocess.run(
        ["bash", str(ROOT / "scripts" / "stubgen.sh"), str(out)],
        check=True,
        capture_output=True,
        env=env,
    )
    return out.read_text()


def test_stub_is_current_and_deterministic(tmp_path: Path) -> None:
    """The committed stub is what stubgen.sh writes, and two runs with different hash seeds
    (set and dict orders) write the same stub."""
    first = _generate(tmp_path / "_core_1.pyi", "1")
    second = _generate(tmp_path / "_core_2.pyi", "2")
    assert first == second, "stubgen.sh's output depends on the hash seed"
    old = STUB.read_text()
    if first != old:
        diff = "".join(
            list(
                difflib.unified_diff(
                    old.splitlines(True), first.splitlines(True), "committed", "generated"
                )
            )[:40]
        )
        pytest.fail(f"stale: run scripts/stubgen.sh\n{diff}")
