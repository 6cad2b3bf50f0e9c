"""The recorded run: one row per control step, named channels with units, and the run's facts.

A :class:`Trajectory` is what the loop leaves behind and what metrics, plots, the report and the sinks
read. Channels are numpy arrays whose first axis is the step; ``controller.<key>`` channels hold what the
controller's ``state()`` returned (docs/controllers.md). ``trajectory.npz`` (:meth:`Trajectory.save`,
:meth:`Trajectory.load`) stores every channel under its name, ``qpos`` (the full MuJoCo state, for
re-rendering) and ``__meta__`` (a JSON string: units, the run's facts and its events); its schema is in
docs/metrics.md. No MuJoCo here.
"""

from __future__ import annotations

import io
import json
import zipfile
import zlib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["CHANNELS", "CONTROLLER_PREFIX", "DEFLATE_BELOW", "SCHEMA_VERSION", "Trajectory", "to_jsonable", "write_npz"]

SCHEMA_VERSION = 1
CONTROLLER_PREFIX = "controller."
#: an array of trajectory.npz is stored deflated if a sample of its rows deflates to less than this fraction, else
#: as it is: piecewise-constant channels (stage, engaged, gains) shrink a hundredfold in microseconds, measured and
#: noisy ones by 10-25 % only, for most of the 0.35-0.5 s that np.savez_compressed took on a 15 s run
DEFLATE_BELOW = 0.5
SAMPLE_ROWS = 256  # rows of an array that decide how it is stored
ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # a fixed member date: the same run gives the same bytes

#: The loop's channels: name -> (width (1: a scalar per step), unit, what it is). All ground truth from MuJoCo
#: except the reference (X_d, F_yd: the scenario) and tau_cmd (what the controller asked).
CHANNELS: dict[str, tuple[int, str, str]] = {
    "t": (1, "s", "time"),
    "stage": (1, "-", "scenario stage index"),
    "X": (4, "rad, m, m, rad", "task pose [theta0, x_Bt, y_Bt, theta_Bt] of the tracked point, from MuJoCo sites"),
    "X_dot": (4, "rad/s, m/s, m/s, rad/s", "its rate, from MuJoCo's frame velocity sensors"),
    "X_ddot": (4, "rad/s², m/s², m/s², rad/s²", "its acceleration, from MuJoCo's frame acceleration sensors"),
    "X_d": (4, "rad, m, m, rad", "desired pose (the scenario)"),
    "X_c": (
        4,
        "rad, m, m, rad",
        "the testbed's compliant reference (Liu & Chen 2023, eq. 6-7 with the gains the "
        "controller declares and the sensed force; X_d where it declares none): what the spec is judged on",
    ),
    "X_d_dot": (4, "rad/s, m/s, m/s, rad/s", "desired rate"),
    "X_d_ddot": (4, "rad/s², m/s², m/s², rad/s²", "desired acceleration"),
    "F_yd": (1, "N", "desired output force along the task axis n"),
    "F_meas": (1, "N", "true wrist force (sensor frame rotated into the carrier frame) along n"),
    "F_contact": (1, "N", "contact force on the plug along n"),
    "F_virtual": (1, "N", "virtual force of Liu & Chen 2023, eq. 6, with the controller's reported gains"),
    "F_friction_target": (1, "N", "friction the scenario asks of the hole (0 when not engaged)"),
    "plug_depth": (1, "m", "plug tip depth below the hole mouth"),
    "engaged": (1, "-", "1 while the plug touches a pad"),
    "plug_speed": (1, "m/s", "X_dot along n"),
    "contact_norm": (1, "N", "magnitude of the net contact force on the plug"),
    "tau": (4, "N·m", "applied torques ([actuators] model, then clipped to the actuators' ctrlrange)"),
    "tau_cmd": (4, "N·m", "torques the controller commanded"),
    "momentum": (2, "kg·m/s", "change of the system's linear momentum since t = 0"),
    "true.q_theta": (4, "rad", "true [theta0..theta3] (MuJoCo's joint sensors)"),
    "true.q_theta_dot": (4, "rad/s", "true joint rates"),
    "true.wrist_force": (2, "N", "true wrist force (fx, fy) in the sensor's (the plug's) frame"),
    "true.wrist_torque": (1, "N·m", "true wrist torque, counter-clockwise"),
    "sensed.q_theta": (4, "rad", "what the controller was given ([sensors], docs/sensing.md)"),
    "sensed.q_theta_dot": (4, "rad/s", "what the controller was given"),
    "sensed.wrist_force": (2, "N", "what the controller was given"),
    "sensed.wrist_torque": (1, "N·m", "what the controller was given"),
    "F_meas_sensed": (1, "N", "the sensed wrist force, rotated like F_meas, along n"),
    "plug_lateral": (1, "m", "the tip's lateral offset from the hole axis (the mouth frame's x)"),
    "plug_tilt": (1, "rad", "the plug axis's tilt from the hole axis, clockwise"),
    "in_hole": (
        1,
        "-",
        "1 while the tip is in the hole: below the mouth, between the walls (with the room the chamfer and "
        "a round nose leave near the mouth, sim/hole.py), within the tilt limit",
    ),
    "F_lock": (1, "N", "the hole lock's force on the plug along n (its static holds; 0 unlocked)"),
    "F_resist": (1, "N", "the hole's whole resistance on the plug along n: contact (pads, walls) and the lock"),
}


def to_jsonable(x: Any) -> Any:
    """Plain JSON data of nested dicts, lists, numpy arrays and scalars; non-finite floats become None."""
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist())
    if isinstance(x, np.floating | float):
        v = float(x)
        return v if np.isfinite(v) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


class Trajectory(Mapping[str, np.ndarray]):
    """Recorded channels (a read-only mapping name -> array of the recorded rows) and the run's facts.

    Attributes:
        length: rows recorded [-].
        meta: the run's facts: scenario, controller, seed, status, message, wall_time_s, dt_s, stage_names,
            provenance, ... (JSON-able).
        events: [(t [s], level, text)] in time order.
        units: channel name -> unit.
        qpos: (length, nq) MuJoCo qpos per step (for re-rendering), or None.
    """

    def __init__(self, capacity: int, meta: Mapping[str, Any] | None = None):
        self._data: dict[str, np.ndarray] = {
            k: np.full((capacity, w) if w > 1 else capacity, np.nan) for k, (w, _, _) in CHANNELS.items()
        }
        self.units: dict[str, str] = {k: u for k, (_, u, _) in CHANNELS.items()}
        self.capacity = capacity
        self.length = 0
        self.meta: dict[str, Any] = dict(meta or {})
        self.events: list[tuple[float, str, str]] = []
        self.qpos: np.ndarray | None = None

    # -- writing (the recorder) -----------------------------------------------------------------
    def add_channel(self, name: str, shape: tuple[int, ...], unit: str = "") -> np.ndarray:
        """A new channel of ``shape`` per row (NaN-filled); returns its full-capacity array."""
        if name in self._data:
            raise ValueError(f"trajectory channel {name!r} exists")
        self._data[name] = np.full((self.capacity, *shape), np.nan)
        self.units[name] = unit
        return self._data[name]

    def buffer(self, name: str) -> np.ndarray:
        """The full-capacity array of a channel (rows beyond :attr:`length` are not recorded yet)."""
        return self._data[name]

    # -- reading ---------------------------------------------------------------------------------
    def __getitem__(self, name: str) -> np.ndarray:
        return self._data[name][: self.length]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def controller_keys(self) -> list[str]:
        """The keys the controller's ``state()`` reported (without the ``controller.`` prefix)."""
        n = len(CONTROLLER_PREFIX)
        return [k[n:] for k in self._data if k.startswith(CONTROLLER_PREFIX)]

    def controller(self, key: str) -> np.ndarray | None:
        """The channel ``controller.<key>``, or None if the controller did not report it."""
        name = CONTROLLER_PREFIX + key
        return self[name] if name in self._data else None

    # -- files -----------------------------------------------------------------------------------
    def save(self, path: Path) -> Path:
        """Write trajectory.npz (:func:`write_npz`): every channel, ``qpos``, ``__meta__`` (JSON)."""
        meta = {
            "schema_version": SCHEMA_VERSION,
            "units": self.units,
            "meta": to_jsonable(self.meta),
            "events": [list(e) for e in self.events],
        }
        arrays: dict[str, Any] = {k: self[k] for k in self._data}
        if self.qpos is not None:
            arrays["qpos"] = self.qpos[: self.length]
        arrays["__meta__"] = np.array(json.dumps(meta))
        return write_npz(Path(path), arrays)

    @classmethod
    def load(cls, path: Path) -> Trajectory:
        """Read a trajectory.npz written by :meth:`save`."""
        with np.load(Path(path), allow_pickle=False) as z:
            if "__meta__" not in z.files:
                raise ValueError(f"{path}: not a spacerobot-mj trajectory (no __meta__)")
            meta = json.loads(str(z["__meta__"]))
            arrays = {k: z[k] for k in z.files if k != "__meta__"}
        n = len(arrays["t"])
        traj = cls(n, meta["meta"])
        traj._data = {k: v for k, v in arrays.items() if k != "qpos"}
        traj.units = dict(meta["units"])
        traj.events = [(float(t), str(lv), str(tx)) for t, lv, tx in meta["events"]]
        traj.qpos = arrays.get("qpos")
        traj.length = n
        return traj


def write_npz(path: Path, arrays: Mapping[str, np.ndarray]) -> Path:
    """An ``.npz`` that ``np.load`` reads like ``np.savez``'s: one ``<name>.npy`` per array, each deflated (level 1)
    only where a sample of its rows deflates below :data:`DEFLATE_BELOW` of its size, with a fixed date."""
    with zipfile.ZipFile(path, "w", allowZip64=True) as z:
        for name, value in arrays.items():
            a = np.asanyarray(value)
            sample = np.ascontiguousarray(a[:: max(1, len(a) // SAMPLE_ROWS)] if a.ndim else a).tobytes()
            deflate = len(zlib.compress(sample, 1)) < DEFLATE_BELOW * max(len(sample), 1)
            buf = io.BytesIO()
            np.lib.format.write_array(buf, a, allow_pickle=False)
            kind = zipfile.ZIP_DEFLATED if deflate else zipfile.ZIP_STORED
            z.writestr(zipfile.ZipInfo(f"{name}.npy", date_time=ZIP_DATE), buf.getbuffer(), kind, compresslevel=1)
    return path
