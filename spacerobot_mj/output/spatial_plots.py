"""Figures of a spatial run: the spec's errors per carrier axis, the force figure of the planar runs, the torques.

- ``errors.png``: 3 x 3 panels, |e| on a log scale per axis x, y, z of the tracked point's position against the
  testbed's X_c (and against X_d), its orientation error log(R R_dᵀ), and the carrier's attitude error
  log(R0_dᵀ R0), each with the spec line (1e-3 m, 1e-3 rad) and the settle windows the spec leaves out;
- ``force.png``: the planar :class:`~spacerobot_mj.output.plots.RunFigures` force figure, unchanged (the force
  along n, the friction target, the net contact force, the tip's depth against its target): the spatial
  channels carry the same names (docs/metrics.md, "The spatial robot"); no virtual force is recorded;
- ``torques.png``: the nine applied torques (attitude about body x, y, z, then the six joints).

The planar ``pose.png`` (θ0, x, y, θt against X_d at metre scale) is not drawn: its four coordinates are the arm's
plane only, and at that scale X_d and X overlap; the errors figure is what shows a spatial run.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..core.spatial_metrics import SPEC_TOL
from .plots import FLOOR, RunFigures, _figure, _line, _log_axis, _save, _stage_lines, _title, run_context

__all__ = ["SPATIAL_FIGURES", "plot_spatial_run"]

SPATIAL_FIGURES = ("errors", "force", "torques")
TORQUE_SPAN_NM = 1e-2  # [N·m] the least half-range of a torque panel: the out-of-plane channels are round-off on 5.1
_ROWS = (("e_position", "position − X_c [m]", "position_m"), ("e_orientation", "orientation log(R R_dᵀ) [rad]",
         "orientation_rad"), ("e_attitude", "carrier attitude [rad]", "attitude_rad"))  # fmt: skip
_TORQUES = ("τ0 x (carrier)", "τ0 y (carrier)", "τ0 z (carrier)", "shoulder yaw", "shoulder pitch", "elbow pitch",
            "wrist roll", "wrist pitch", "wrist twist")  # fmt: skip


def plot_spatial_run(A: Mapping[str, np.ndarray], out_dir: Path, scenario, status: str = "ok") -> list[Path]:
    """errors.png, force.png and torques.png (module docstring) of the recorded channels ``A`` of a run of
    ``scenario`` that ended with ``status``, into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    t = np.asarray(A["t"], dtype=float)
    t_end = float(t[-1]) if len(t) else 1.0
    ctx = run_context(scenario, status, t_end)
    times, names = [s.t_start for s in scenario.stages], [s.name for s in scenario.stages]
    paths = [_errors(A, out_dir, scenario.name, ctx, times, names)]
    planar_view = {**A, "F_virtual": np.full(len(t), np.nan)}
    paths += RunFigures(scenario.name, times, names, t_end, ("force",), ctx).save(planar_view, out_dir)
    paths.append(_torques(A, out_dir, scenario.name, times, names))
    return paths


def _errors(A, out_dir: Path, title: str, ctx, times, names) -> Path:
    fig, axes = _figure(3, 3, 900)
    t = A["t"]
    for r, (key, label, tol_key) in enumerate(_ROWS):
        tol = SPEC_TOL[tol_key]
        for c, axis in enumerate("xyz"):
            ax = axes[r, c]
            for i, (t0, t1) in enumerate(ctx.settle):
                ax.axvspan(t0, t1, color="0.92", zorder=0, label="settle window (not in the spec)" if i == 0 else None)
            if key == "e_position":
                _line(ax, t, np.maximum(np.abs(A["e_position_d"][:, c]), FLOOR), color="0.35", lw=0.8,
                      label="|X − X_d|")  # fmt: skip
            _line(ax, t, np.maximum(np.abs(A[key][:, c]), FLOOR), color="tab:green", lw=0.8,
                  label="|X − X_c|" if key == "e_position" else "|e|")  # fmt: skip
            ax.axhline(tol, color="tab:red", ls="--", lw=1.0, label=f"spec {tol:g}")
            if ctx.stopped_at is not None:
                ax.axvline(ctx.stopped_at, color="tab:red", lw=1.2, ls=":", label=f"stopped: {ctx.status}")
            _log_axis(ax)
            ax.set_ylim(FLOOR, None)
            _stage_lines(ax, times, names, label=r == 0)
            _title(ax, f"{label}, {axis}")
            if c == 0:
                ax.set_ylabel(label)
                ax.legend(fontsize=7, loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    return _save(fig, out_dir / "errors.png", f"{title}: errors per carrier axis (spec in the settled rows)")


def _torques(A, out_dir: Path, title: str, times, names) -> Path:
    fig, axes = _figure(3, 3, 760)
    for i, ax in enumerate(axes.flat):
        _line(ax, A["t"], A["tau"][:, i], color="tab:purple", lw=0.9)
        lo, hi = ax.get_ylim()
        ax.set_ylim(min(lo, -TORQUE_SPAN_NM), max(hi, TORQUE_SPAN_NM))  # round-off (1e-15 N·m) stays a flat line
        _stage_lines(ax, times, names, label=i < 3)
        _title(ax, f"applied {_TORQUES[i]}")
        if i % 3 == 0:
            ax.set_ylabel("τ [N·m]")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    return _save(fig, out_dir / "torques.png", f"{title}: applied torques")
