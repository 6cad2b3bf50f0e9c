"""Recording a controller's ``state()`` every control step, as ``controller.<key>`` channels of the trajectory.

The general path copies each value into its channel, one numpy assignment per key (the default controller
reports 14 keys). A controller can make that cheaper without changing what is recorded:

- **Views.** An array value that is the *same object* every step, a view of a small C-contiguous buffer that the
  controller overwrites in place (its compiled kernels' records), is recorded by copying that buffer's bytes once
  per step, for every key it holds; the values are cut out of those rows when the block is flushed. A view must
  keep its shape and dtype (an array resized in place is not detected).
- **Scalars.** Plain numbers (floats, ints, bools, numpy scalars) are recorded together, one row per step.
- Any other value (a view of a large buffer, a list) is copied on its own, as on the general path.

Nothing is assumed: at every step the array values are checked to be the objects seen at the first step. The
first step on which that fails (a new array, a missing key, a shape that changed, no state at all) and every
later step take the general path, which also names a bad value (:class:`ControllerStateError`). Both paths
record the same numbers (tests/test_state_log.py, on the bundled controllers too).
"""

from __future__ import annotations

import operator
from collections.abc import Mapping
from typing import Any

import numpy as np

from .trajectory import CONTROLLER_PREFIX, Trajectory

__all__ = ["ControllerStateError", "StateLog", "MAX_ROOT_BYTES"]

MAX_ROOT_BYTES = 4096  # a buffer larger than this is not copied whole per step: its views are copied one by one


class ControllerStateError(ValueError):
    """A controller's ``state()`` returned something the recorder cannot record (a changed shape, not numbers)."""


def _root(a: np.ndarray) -> np.ndarray:
    """The array that owns ``a``'s memory (following ``.base``)."""
    while isinstance(a.base, np.ndarray):
        a = a.base
    return a


class _View:
    """Where a key's value lies in its root buffer: byte offset, shape, strides, dtype."""

    def __init__(self, key: str, value: np.ndarray, root: np.ndarray, channel: np.ndarray):
        self.key, self.value, self.channel = key, value, channel
        self.offset = value.__array_interface__["data"][0] - root.__array_interface__["data"][0]
        self.shape, self.strides, self.dtype = value.shape, value.strides, value.dtype


class StateLog:
    """The ``controller.<key>`` channels of one run; :meth:`record` each step, :meth:`flush` per block of rows."""

    #: False: every key by the general path (to check that both paths record the same numbers)
    fast_path = True

    def __init__(self, traj: Trajectory, ring_rows: int):
        self.traj, self.ring_rows = traj, ring_rows
        self._slots: list[tuple[str, np.ndarray]] | None = None
        self._fast = False  # the view/scalar path is on
        self._start = 0  # the first row with a state (the fast path's rows begin there)
        self._fast_end = 0  # rows [start, fast_end) were recorded on the fast path and wait in the rings
        self._flushed = 0

    # -- per step ------------------------------------------------------------------------------
    def record(self, k: int, state: Any) -> None:
        """Step ``k``'s ``state()`` (None: the controller has no state this step; its row stays NaN)."""
        if state is None:
            self._fast = False  # a row the rings would not hold: from here on the general path
            return
        if self._slots is None:
            self._open(state, k)
        if self._fast:
            try:
                arrays = self._get_arrays(state) if self._arrays else ()
                if all(map(operator.is_, arrays, self._values)):
                    j = k % self.ring_rows
                    for ring, raw in self._roots:
                        ring[j] = raw
                    if self._scalars:
                        self._scalar_ring[j] = self._get_scalars(state)
                    self._fast_end = k + 1
                    if self._others:
                        self._record_each(k, state, self._others)
                    return
            except (KeyError, TypeError, ValueError):
                pass
            self._fast = False  # from this step on: the general path
        self._record_each(k, state, self._slots)

    def _record_each(self, k: int, state: Any, slots: list[tuple[str, np.ndarray]] | None) -> None:
        assert slots is not None
        for key, buf in slots:
            try:
                buf[k] = state[key]
            except KeyError:
                pass  # a key missing this step stays NaN
            except (TypeError, ValueError) as exc:
                raise ControllerStateError(
                    f"state()[{key!r}] at step {k}: {exc} (each key keeps the shape of its first value)"
                ) from None

    def _open(self, state: Any, k: int) -> None:
        """One ``controller.<key>`` channel per key of the first ``state()`` (at step ``k``), of that value's shape;
        the fast path's layout: views of small contiguous buffers, scalars, the others."""
        if not isinstance(state, Mapping) and not hasattr(state, "items"):
            raise ControllerStateError(f"state() must return a mapping of names to numbers, got {type(state).__name__}")
        items = list(state.items())
        slots = []
        for key, value in items:
            if not isinstance(key, str):
                raise ControllerStateError(f"state() keys must be strings (channel names), got {key!r}")
            try:
                shape = np.shape(np.asarray(value, dtype=float))
            except (TypeError, ValueError):
                raise ControllerStateError(f"state()[{key!r}] is not a number or an array: {value!r}") from None
            slots.append((key, self.traj.add_channel(CONTROLLER_PREFIX + key, shape)))
        self._slots, self._start = slots, k
        if not self.fast_path:
            return
        scalars: list[tuple[str, np.ndarray]] = []
        others: list[tuple[str, np.ndarray]] = []
        roots: dict[int, tuple[np.ndarray, list[_View]]] = {}
        for (key, channel), (_, value) in zip(slots, items, strict=True):
            if isinstance(value, np.ndarray):
                root = _root(value)
                if root.flags.c_contiguous and root.nbytes <= MAX_ROOT_BYTES and value.dtype.kind in "fiub":
                    roots.setdefault(id(root), (root, []))[1].append(_View(key, value, root, channel))
                else:
                    others.append((key, channel))
            elif isinstance(value, int | float | np.number | np.bool_):
                scalars.append((key, channel))
            else:
                others.append((key, channel))
        self._others = others
        self._views = tuple(v for _, views in roots.values() for v in views)  # in the order of _get_arrays
        self._arrays = [v.key for v in self._views]
        self._values = tuple(v.value for v in self._views)  # the objects every later state() must hold
        self._get_arrays = _getter(self._arrays)
        self._roots = []  # (ring (rows, nbytes) uint8, the root's bytes)
        self._layout = []  # (ring, views)
        for root, views in roots.values():
            ring = np.zeros((self.ring_rows, root.nbytes), dtype=np.uint8)
            self._roots.append((ring, root.reshape(-1).view(np.uint8)))
            self._layout.append((ring, views))
        self._scalars = scalars
        self._get_scalars = _getter([key for key, _ in scalars])
        self._scalar_ring = np.full((self.ring_rows, len(scalars)), np.nan)
        self._fast = True

    # -- per block -----------------------------------------------------------------------------
    def flush(self, k1: int) -> None:
        """Write the fast path's rows below ``k1`` into their channels (the general path wrote its own)."""
        k0, end = max(self._flushed, self._start), min(k1, self._fast_end)
        self._flushed = max(self._flushed, k1)
        if end <= k0:
            return
        rows = np.arange(k0, end) % self.ring_rows
        n = end - k0
        for ring, views in self._layout:
            raw = ring[rows]
            for v in views:
                cut = np.ndarray(
                    (n, *v.shape), v.dtype, buffer=raw, offset=v.offset, strides=(raw.strides[0], *v.strides)
                )
                v.channel[k0:end] = cut
        if self._scalars:
            block = self._scalar_ring[rows]
            for i, (_, channel) in enumerate(self._scalars):
                channel[k0:end] = block[:, i]


def _getter(keys: list[str]):
    """``state -> tuple of its values at keys`` (operator.itemgetter returns a bare value for one key)."""
    if not keys:
        return lambda state: ()
    if len(keys) == 1:
        key = keys[0]
        return lambda state: (state[key],)
    return operator.itemgetter(*keys)
