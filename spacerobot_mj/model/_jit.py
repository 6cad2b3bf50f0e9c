"""Compiled kernels: numba's ``njit`` with the on-disk cache.

The first call of a kernel compiles it (about a second each) and stores the machine code beside the
source (``__pycache__``); later processes load it. IEEE arithmetic (no ``fastmath``), so results are
deterministic and agree with the numpy reference implementations to round-off. ``NUMBA_DISABLE_JIT=1``
runs the same kernels as plain Python (slow; for debugging). A kernel that calls kernels of another
module is not recompiled when only the callee's file changes: clear ``__pycache__`` after editing one
(docs/benchmarks.md).
"""

from __future__ import annotations

import functools

import numba

__all__ = ["njit"]

njit = functools.partial(numba.njit, cache=True)
