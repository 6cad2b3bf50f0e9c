"""Compiled kernels: numba's ``njit`` with the on-disk cache.

The first call of a kernel compiles it (about a second each) and stores the machine code beside the
source (``__pycache__``); later processes load it. IEEE arithmetic (no ``fastmath``), so results are
deterministic and agree with the numpy reference implementations to round-off. ``NUMBA_DISABLE_JIT=1``
runs the same kernels as plain Python (slow; for debugging). A kernel that calls kernels of another
module is not recompiled when only the callee's file changes: clear ``__pycache__`` after editing one
(docs/benchmarks.md).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numba

__all__ = ["njit"]

F = TypeVar("F", bound=Callable[..., Any])


def njit(fn: F) -> F:
    """``numba.njit(fn, cache=True)``, typed as ``fn`` itself (a kernel is called like the function)."""
    return numba.njit(fn, cache=True)  # type: ignore[return-value]
