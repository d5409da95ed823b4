"""Print an OpenBLAS kernel family other than the one this CPU gets, for a second test run.

    python scripts/blas_kernel.py            # e.g. "Sandybridge" on an AVX2 CPU

OpenBLAS picks its kernels for the CPU at run time, and ``OPENBLAS_CORETYPE`` forces
another family: results then differ in their last bits as they would on another machine.
``scripts/test.sh`` reruns the numerical tests with the family printed here, so a result
tuned to one CPU fails before it fails for a user. The choice: Haswell (AVX2) on a CPU whose
default is an AVX-512 family, Sandybridge (AVX, no FMA) on an AVX2 one, Nehalem (SSE4.2) on
an older one. The family is checked to run here (a forced family the CPU cannot execute
would crash); exit status 1 and nothing printed when none does.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

_PROBE = (
    "import json, os\n"
    "import commfield._core\n"
    "from threadpoolctl import threadpool_info\n"
    "print(json.dumps(sorted({i['architecture'] for i in threadpool_info()"
    " if os.path.basename(i['filepath']).startswith('libopenblas')})))\n"
)
_AVX512 = {"SkylakeX", "Cooperlake", "SapphireRapids"}
_AVX2 = {"Haswell", "Zen"}


def kernel(coretype: str | None) -> str | None:
    """The family Debian's OpenBLAS (the one commfield's core links) runs with ``coretype``
    forced (None: the CPU's own); None if that process fails."""
    env = {
        k: v for k, v in os.environ.items() if k not in ("OPENBLAS_CORETYPE", "OPENBLAS_VERBOSE")
    }
    if coretype is not None:
        env["OPENBLAS_CORETYPE"] = coretype
    p = subprocess.run(
        [sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=120
    )
    if p.returncode != 0:
        return None
    families = json.loads(p.stdout)
    return families[0] if len(families) == 1 else None


def other_family() -> str | None:
    """A family other than the CPU's own that runs on it, or None."""
    own = kernel(None)
    if own in _AVX512:
        candidates = ["Haswell", "Sandybridge"]
    elif own in _AVX2:
        candidates = ["Sandybridge", "Nehalem"]
    else:
        candidates = ["Nehalem", "Core2"]
    for c in candidates:
        if c != own and kernel(c) == c:
            return c
    return None


if __name__ == "__main__":
    family = other_family()
    if family is None:
        sys.exit(1)
    print(family)
