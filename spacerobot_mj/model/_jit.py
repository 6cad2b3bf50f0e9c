"""Compiled kernels: numba's ``njit`` with an on-disk cache keyed by the kernels' sources.

The first call of a kernel compiles it (about a second each) and stores the machine code; later
processes load it. IEEE arithmetic (no ``fastmath``), so results are deterministic and agree with the
numpy reference implementations to round-off. ``NUMBA_DISABLE_JIT=1`` runs the same kernels as plain
Python (slow; for debugging).

Why the cache has its own key: numba's own cache checks only the file of the function it compiled, so a
kernel that calls a kernel of another module (``nominal_rbf_kernel`` calls ``rbf_update_kernel``) would
keep running the old callee after that file is edited, silently. Here every kernel's cache lives in a
directory named by a hash of all kernel sources (:data:`KERNEL_SOURCES`) and the numba version: any edit
to them compiles everything afresh (once, ~10 s), nothing stale is ever loaded. The directories live in the
user's cache folder (``$SPACEROBOT_MJ_CACHE``, else ``$XDG_CACHE_HOME/spacerobot-mj``, else
``~/.cache/spacerobot-mj``), never inside the installed package; :func:`prune_caches` removes those of older
sources (the CLI calls it when it compiles).
"""

from __future__ import annotations

import hashlib
import os
import shutil
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar

import numba

__all__ = ["CACHE_DIR", "KERNEL_SOURCES", "cache_root", "njit", "prune_caches", "sources_hash"]

_PKG = Path(__file__).resolve().parent.parent
#: The modules that hold kernels (and so every callee of a kernel).
KERNEL_SOURCES = tuple(
    sorted([*(_PKG / "model").glob("*.py"), *(_PKG / "controllers").glob("*.py"), _PKG / "sim" / "plant.py"])
)
KEEP = 3  # cache directories of earlier sources kept (other checkouts or branches of the same tree)


def sources_hash(paths: Iterable[Path]) -> str:
    """SHA-256 (16 hex digits) over the files' names and bytes, and the numba version."""
    h = hashlib.sha256(numba.__version__.encode())
    for p in paths:
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def cache_root() -> Path:
    """The folder of the kernel caches (see the module docstring)."""
    if os.environ.get("SPACEROBOT_MJ_CACHE"):
        return Path(os.environ["SPACEROBOT_MJ_CACHE"]) / "numba"
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "spacerobot-mj" / "numba"


def prune_caches(keep: int = KEEP) -> None:
    """Remove the cache directories of older kernel sources but the ``keep`` newest (errors are ignored)."""
    root = CACHE_DIR.parent
    try:
        older = sorted((d for d in root.iterdir() if d.is_dir() and d != CACHE_DIR), key=lambda d: d.stat().st_mtime)
    except OSError:
        return
    for d in older[: max(0, len(older) - keep)]:
        shutil.rmtree(d, ignore_errors=True)


CACHE_DIR = cache_root() / sources_hash(KERNEL_SOURCES)
F = TypeVar("F", bound=Callable[..., Any])


def njit(fn: F) -> F:
    """``numba.njit(fn, cache=True)`` with its cache in :data:`CACHE_DIR`, typed as ``fn`` itself."""
    config: Any = numba.config
    saved = config.CACHE_DIR
    config.CACHE_DIR = str(CACHE_DIR)  # read when the decorator picks the cache locator, i.e. now
    try:
        return numba.njit(fn, cache=True)  # type: ignore[return-value]
    finally:
        config.CACHE_DIR = saved
