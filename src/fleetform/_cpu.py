"""Code generation settings that numba reads when it is imported, set by ``import fleetform``
before any of its modules imports numba.

On a CPU with AVX-512 LLVM's tuning for the CPU prefers 256-bit vectors; the agent-SIMD path
(:mod:`fleetform.sim.simd`) runs 8 float64 agents per instruction with 512-bit ones (n = 1000,
one core, alternated, separate caches: 12.8–13.3 M agent-steps/s with 256 bits, 15.1–17.8 M with
512; docs/design.md). So numba gets the host's own features plus ``-prefer-256-bit`` through
``NUMBA_CPU_FEATURES``. The arithmetic of each lane is the same, so results are too. A value the
user set is kept, and nothing is changed once numba is imported (it has read its configuration).
"""

from __future__ import annotations

import os
import sys


def wide_vectors() -> None:
    """Set ``NUMBA_CPU_FEATURES`` to the host's features plus ``-prefer-256-bit`` where the host
    has AVX-512 (see the module's docstring)."""
    if "NUMBA_CPU_FEATURES" in os.environ or "numba" in sys.modules:
        return
    try:
        import llvmlite.binding as llvm

        llvm.initialize_native_target()
        features = llvm.get_host_cpu_features().flatten()
    except Exception:  # no host features to read: numba's defaults
        return
    if "+avx512f" in features.split(","):
        os.environ["NUMBA_CPU_FEATURES"] = features + ",-prefer-256-bit"
