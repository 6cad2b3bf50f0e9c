"""The jam map: what each run of a clearance-hole study ended as, and a grid study's map of it (docs/jamming.md, §7).

A run's class comes from its row alone: ``success``, ``status`` and the shares of steps in each contact state
(``contact_states.*``: 0 free, 1 one-point, 2 two-point, 3 jammed = two-point, pushed along the axis and not
moving; sim/recorder.py), with the plug's tilt in the gripper and the hole's clearance ratio c and friction μ
(the row's dispersed ``hole.*`` values, else the scenario's). First match:

- ``success``: metrics.json ``success`` (the target depth, the force limit, the scenario's criteria);
- ``error``: no physical outcome (a status other than ``ok`` and ``force_limit``: diverged, a controller error,
  an invalid parameter set, a worker that died);
- ``inserted``: the run ended with the tip in the hole at the target depth (``criteria_failed`` names neither
  ``target`` nor ``in_hole``) but missed another criterion, e.g. a contact-force peak over the force limit on
  the way in: the plug went in, too hard. Not stuck, whatever its contact states touched;
- ``wedged``: stuck (status ``force_limit``, or any step in contact state 3) after two-point contact with
  |tilt| > c/μ: Whitney's wedge, λ < 1, the contact forces can hold the plug without load (Whitney 1982, wedging;
  docs/jamming.md §1). The tilt is the grasp's, not the measured tilt at contact (the arm's θt error adds to it);
- ``jammed``: stuck otherwise: held pushed above the force limit (one-point on the chamfer, or two-point with
  λ ≥ 1), or two-point, pushed and not moving;
- ``two-point``: two-point contact reached, not stuck, the target missed;
- ``missed``: none of these and the target missed (stalled below the force limit, beside the hole, too shallow).

"Two-point reached" (any step in contact state 2 or 3) is marked on every class of the map, successes too.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["CLASSES", "classify", "two_point_reached", "outcomes", "grid_map", "markdown", "plot"]

#: the classes of a clearance-hole run, in the order they are tried, and what each means
CLASSES = {
    "success": "the run succeeded (metrics.json `success`)",
    "error": "no physical outcome: diverged, a controller error, an invalid parameter set, a worker that died",
    "inserted": "in the hole at the target depth, another criterion missed (e.g. a contact-force peak over the force "
    "limit on the way in)",
    "wedged": "stuck (status `force_limit`, or a step in contact state 3) after two-point contact, with the grasp "
    "tilt above c/μ (λ < 1: held without load)",
    "jammed": "stuck otherwise: over the force limit (one-point on the chamfer, or two-point with λ ≥ 1), or "
    "two-point, pushed and not moving (contact state 3)",
    "two-point": "two-point contact reached, not stuck, the target missed",
    "missed": "the target missed with neither two-point contact nor a jam (stalled below the force limit, beside "
    "the hole, short)",
}
SHORT = {
    "success": "ok",
    "error": "err",
    "inserted": "in+",
    "wedged": "wedge",
    "jammed": "jam",
    "two-point": "2-pt",
    "missed": "miss",
}
COLORS = {"success": "#4daf4a", "error": "#999999", "inserted": "#a6d96a", "wedged": "#984ea3", "jammed": "#e41a1c",
          "two-point": "#ff7f00", "missed": "#377eb8"}  # fmt: skip
STATE = "contact_states."  # the columns of metrics.json contact_states
PHYSICAL = ("ok", "force_limit")  # statuses with a physical outcome


def _share(row: dict, state: str) -> float:
    v = row.get(STATE + state)
    return float(v) if isinstance(v, int | float) and math.isfinite(v) else 0.0


def two_point_reached(row: dict) -> bool:
    """Any step of the run in two-point contact (contact state 2 or 3)."""
    return _share(row, "two-point") + _share(row, "jammed") > 0.0


def inserted(row: dict) -> bool:
    """The row's run ended in the hole at the target depth: it failed criteria, none of them ``target`` or
    ``in_hole`` (a row without ``criteria_failed`` says nothing: False)."""
    failed = row.get("criteria_failed")
    if not isinstance(failed, str) or not failed.strip():
        return False
    names = {c.strip() for c in failed.split(",")}
    return not names & {"status", "target", "in_hole"}


def classify(row: dict, hole: dict) -> str:
    """The class of one row (module docstring); ``hole``: the scenario's [hole] (clearance, mu, tilt_rad)."""
    if row.get("success") is True:
        return "success"
    status = row.get("status")
    if status not in PHYSICAL:
        return "error"
    if status == "ok" and inserted(row):
        return "inserted"
    stuck = status == "force_limit" or _share(row, "jammed") > 0.0
    two = two_point_reached(row)
    c = float(row.get("hole.clearance", hole["clearance"]))
    mu = float(row.get("hole.mu", hole["mu"]))
    tilt = abs(float(row.get("hole.tilt_rad", hole["tilt_rad"])))
    if stuck and two and tilt > c / mu:
        return "wedged"
    if stuck:
        return "jammed"
    return "two-point" if two else "missed"


def is_clearance(rows: list[dict]) -> bool:
    """The rows are of the clearance hole (they have contact-state shares)."""
    return any(STATE + "free" in r for r in rows)


def outcomes(rows: list[dict], hole: dict) -> dict:
    """Counts per class of one controller's rows (every class listed) and how many reached two-point contact."""
    counts = dict.fromkeys(CLASSES, 0)
    for r in rows:
        counts[classify(r, hole)] += 1
    return {"classes": counts, "two_point_reached": sum(two_point_reached(r) for r in rows)}


def grid_map(rows: list[dict], study, hole: dict) -> dict:
    """A two-axis grid's map for one controller: ``cells[j][i]`` the class at (x = axis 0 value i, y = axis 1
    value j), ``two_point[j][i]`` whether it reached two-point contact (None where no row is stored)."""
    ax, ay = study.grid
    by_sample = {r["sample"]: r for r in rows}
    nx, ny = len(ax.values), len(ay.values)
    cells: list[list] = [[None] * nx for _ in range(ny)]
    two: list[list] = [[None] * nx for _ in range(ny)]
    for s, r in by_sample.items():
        i, j = divmod(s, ny)  # itertools.product: the last axis fastest
        cells[j][i] = classify(r, hole)
        two[j][i] = two_point_reached(r)
    return {"x": ax.key, "y": ay.key, "x_values": list(ax.values), "y_values": list(ay.values), "cells": cells,
            "two_point": two}  # fmt: skip


def _scaled(key: str) -> tuple[float, str]:
    """Display factor and unit of a key: mm for [m], mrad for [rad]."""
    if key.endswith("_m"):
        return 1e3, "mm"
    if key.endswith("_rad"):
        return 1e3, "mrad"
    return 1.0, ""


def markdown(m: dict) -> list[str]:
    """summary.md's lines of one map: rows the y axis, columns the x axis; ² marks two-point contact reached."""
    fx, ux = _scaled(m["x"])
    fy, uy = _scaled(m["y"])
    L = [f"| `{m['y']}` {uy} \\ `{m['x']}` {ux} | " + " | ".join(f"{fx * v:.4g}" for v in m["x_values"]) + " |",
         "|---|" + "---|" * len(m["x_values"])]  # fmt: skip
    for j, y in enumerate(m["y_values"]):
        cells = ["–" if c is None else SHORT[c] + ("²" if t else "") for c, t in zip(m["cells"][j], m["two_point"][j])]
        L.append(f"| {fy * y:.4g} | " + " | ".join(cells) + " |")
    return L


def plot(maps: dict[str, dict], hole: dict, path: Path) -> Path:
    """``jam_map.png``: one panel per controller, a cell per grid point coloured by its class, a dot where
    two-point contact was reached, and the wedging line tilt = c/μ when the y axis is the plug's tilt."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    names = list(CLASSES)
    cmap = ListedColormap([COLORS[n] for n in names])
    n = len(maps)
    cols = min(4, n)
    rows = math.ceil(n / cols)
    W, H = max(3.6 * cols, 7.5), 3.0 * rows + 1.0  # [in]: the panels, then two rows of legend below
    fig, axes = plt.subplots(rows, cols, figsize=(W, H), squeeze=False)
    fig.subplots_adjust(left=0.75 / W, right=1 - 0.15 / W, bottom=1.25 / H, top=1 - 0.3 / H, wspace=0.35, hspace=0.5)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax, (c, m) in zip(axes.flat, maps.items()):
        fx, ux = _scaled(m["x"])
        fy, uy = _scaled(m["y"])
        x, y = fx * np.asarray(m["x_values"], float), fy * np.asarray(m["y_values"], float)
        idx = np.array([[np.nan if v is None else names.index(v) for v in row] for row in m["cells"]], float)
        ax.pcolormesh(_edges(x), _edges(y), np.ma.masked_invalid(idx), cmap=cmap, vmin=-0.5, vmax=len(names) - 0.5)
        jj, ii = np.nonzero(np.array([[bool(t) for t in row] for row in m["two_point"]]))
        ax.plot(x[ii], y[jj], "k.", ms=4)
        if m["y"] == "hole.tilt_rad":
            ax.axhline(fy * hole["clearance"] / hole["mu"], color="k", ls="--", lw=0.8)
        ax.set_title(c.rpartition("/")[2], fontsize=9)  # a file controller by its file name
        ax.set_xlabel(f"{m['x']} [{ux}]" if ux else m["x"], fontsize=8)
        ax.set_ylabel(f"{m['y']} [{uy}]" if uy else m["y"], fontsize=8)
    handles: list = [Patch(color=COLORS[k], label=k) for k in names]
    handles.append(plt.Line2D([], [], color="k", marker=".", ls="", label="two-point reached"))
    handles.append(plt.Line2D([], [], color="k", ls="--", lw=0.8, label="tilt = c/μ (wedging above)"))
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=7, frameon=False)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges around grid values (midpoints; the ends half a step out)."""
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = (v[1:] + v[:-1]) / 2
    return np.r_[2 * v[0] - mid[0], mid, 2 * v[-1] - mid[-1]]
