"""Figures in the style of Liu & Chen 2023, Figures 3-11 (pose, output force, torques), the errors the spec is
about (|X − X_d| and |X − X_c| on a log scale with the spec line), and what decided the run: the settle windows the
spec leaves out shaded, the tip's depth against its target (with the rows the tip was in the hole), the net contact
force beside the axial one with the force limit, and where a run that stopped early stopped.

At metre scale X_d, X_c and X overlap, so millimetre errors only show in ``errors.png``. Every panel has a
legend and the stage switches are marked with the stages' names. Series are decimated to at most
:data:`MAX_POINTS` (min and max of each bucket, so peaks survive): a 15 s run at 1 kHz draws in a fraction of
the time, and the figures look the same. Figures are :data:`WIDTH_PX` wide.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullLocator  # noqa: E402

from ..core.metrics import SPEC_ANGLE_RAD, SPEC_POSITION_M  # noqa: E402
from .files import write_atomic  # noqa: E402

__all__ = [
    "FIGURES", "MAX_POINTS", "WIDTH_PX", "RunContext", "RunFigures", "decimate", "plot_comparison", "plot_run",
    "run_context",
]  # fmt: skip

MAX_POINTS = 2400  # per series: 1200 buckets of (min, max), about one per pixel column of a panel
WIDTH_PX = 1100  # figure width [px] (the bar: >= 1000)
DPI = 100
# Labels in plain Unicode, not mathtext: parsing TeX-like strings was a third of the drawing time.
POSE_LABELS = ("θ₀ [rad]", "x of B_t [m]", "y of B_t [m]", "θ_t [rad]")
ERROR_LABELS = ("|e θ₀| [rad]", "|e x| [m]", "|e y| [m]", "|e θ_t| [rad]")
PANEL = ("(a) carrier attitude", "(b) X-direction position", "(c) Y-direction position", "(d) end attitude")
SPEC = (SPEC_ANGLE_RAD, SPEC_POSITION_M, SPEC_POSITION_M, SPEC_ANGLE_RAD)  # the spec's tolerances, as in metrics
FLOOR = 1e-9  # lower end of the log error axes: below it is numerical noise [m, rad]


def decimate(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` with at most ``max_points`` samples: each bucket's min and max in time order (NaN-aware)."""
    n = len(t)
    if n <= max_points:
        return t, y
    size = -(-n // (max_points // 2))  # samples per bucket
    buckets = -(-n // size)  # the last bucket is the only one padded, and never only padding
    pad = buckets * size - n
    yb = np.concatenate([y, np.full(pad, np.nan)]).reshape(buckets, size)
    tb = np.concatenate([t, np.full(pad, t[-1])]).reshape(buckets, size)
    with np.errstate(all="ignore"):
        all_nan = np.isnan(yb).all(axis=1)
        safe = np.where(np.isnan(yb), 0.0, yb)
        i_lo = np.where(np.isnan(yb), np.inf, yb).argmin(axis=1)
        i_hi = np.where(np.isnan(yb), -np.inf, yb).argmax(axis=1)
    first, second = np.minimum(i_lo, i_hi), np.maximum(i_lo, i_hi)
    rows = np.arange(buckets)
    tt = np.stack([tb[rows, first], tb[rows, second]], axis=1).reshape(-1)
    yy = np.stack([safe[rows, first], safe[rows, second]], axis=1).reshape(-1)
    yy[np.repeat(all_nan, 2)] = np.nan
    return tt, yy


def _line(ax, t, y, *args, **kw):
    ax.plot(*decimate(t, np.asarray(y, dtype=float)), *args, **kw)


def _stage_lines(ax, stage_times: Sequence[float], stage_names: Sequence[str] = (), label: bool = True) -> None:
    """Grey lines at the stage switches, each named at the top of the panel."""
    for i, t in enumerate(stage_times):
        if i > 0:
            ax.axvline(t, color="0.75", lw=0.8, zorder=0)
        if label and i < len(stage_names):
            ax.annotate(stage_names[i], (t, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -3),
                        textcoords="offset points", va="top", fontsize=7, color="0.4")  # fmt: skip


def _free_corner(y: np.ndarray) -> str:
    """A right-hand legend corner away from where the series ends (matplotlib's loc="best" costs 0.2 s a panel)."""
    y = y[np.isfinite(y)]
    if y.size == 0:
        return "upper right"
    lo, hi = float(y.min()), float(y.max())
    return "lower right" if y[-1] >= (lo + hi) / 2 else "upper right"


def _figure(rows: int, cols: int, height_px: int, sharex: bool = True):
    fig, axes = plt.subplots(rows, cols, figsize=(WIDTH_PX / DPI, height_px / DPI), sharex=sharex, squeeze=False)
    for ax in axes.flat:  # a few ticks: matplotlib's cost is mostly per tick and per text
        ax.xaxis.set_major_locator(MaxNLocator(nbins=8))
        ax.yaxis.set_major_locator(MaxNLocator(nbins=5))
    return fig, axes


def _title(ax, text: str) -> None:
    ax.set_title(text, fontsize=9, y=1.0)  # an explicit y: no search for overlapping tick labels on every draw


def _log_axis(ax) -> None:
    """A log y axis with one plain label per decade and no minor ticks (mathtext tick labels are what makes
    matplotlib slow here)."""
    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(base=10, numticks=6))
    ax.yaxis.set_minor_locator(NullLocator())
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.0e}"))


def _layout(fig) -> None:
    """Fixed margins [px], not tight_layout: that would draw the whole figure once more only to measure it."""
    w, h = fig.get_size_inches() * DPI
    fig.subplots_adjust(left=80 / w, right=1 - 20 / w, bottom=50 / h, top=1 - 55 / h, wspace=0.22, hspace=0.25)


def _save(fig, path: Path, title: str | None = None) -> Path:
    """Write the figure as ``path`` whole or not at all (:func:`~.rundir.write_atomic`), and close it."""
    if title:
        fig.suptitle(title, fontsize=11)
    _layout(fig)
    try:
        write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=DPI, format="png"))
    finally:
        plt.close(fig)
    return path


def _x_c(T: Mapping[str, np.ndarray]) -> np.ndarray | None:
    X_c = T.get("controller.X_c")  # reported by the controller (docs/controllers.md), else not drawn
    return X_c if X_c is not None and X_c.ndim == 2 and X_c.shape[1] == 4 else None


FIGURES = ("pose", "errors", "force", "torques")  # what plot_run draws, <name>.png each


@dataclass(frozen=True)
class RunContext:
    """What the figures mark besides the data: the settle windows [(t0, t1)] [s] the spec leaves out, the force
    limit [N], and where and why the run stopped early (``stopped_at`` [s] and ``status``; None: it reached its
    end)."""

    settle: tuple[tuple[float, float], ...] = ()
    force_limit_n: float | None = None
    stopped_at: float | None = None
    status: str = "ok"


class RunFigures:
    """The figures of :func:`plot_run`: axes, titles, labels, stage markers, empty lines and legends, built first;
    :meth:`save` puts the data in and writes the PNGs.

    Args:
        title: the figures' title.
        stage_times: the stages' start times [s]; ``stage_names`` their names.
        t_end: the run's end [s] (the x range).
        only: a subset of :data:`FIGURES` (default all).
        context: the settle windows, the force limit and the stop (:class:`RunContext`).
    """

    def __init__(self, title: str, stage_times: Sequence[float], stage_names: Sequence[str] = (), t_end: float = 1.0,
                 only: Collection[str] | None = None, context: RunContext | None = None):  # fmt: skip
        self.title, self.stage_times, self.stage_names = title, list(stage_times), list(stage_names)
        self.context = context or RunContext()
        build = {"pose": self._pose, "errors": self._errors, "force": self._force, "torques": self._torques}
        self._figures = {name: build[name]() for name in FIGURES if only is None or name in only}
        for fig, _ in self._figures.values():
            _layout(fig)
            for ax in fig.axes:
                ax.set_xlim(0.0, t_end)

    def save(self, T: Mapping[str, np.ndarray], out_dir: Path, only: Collection[str] | None = None) -> list[Path]:
        """Put the channels ``T`` into the figures (those of ``only``, default all built) and write
        ``out_dir/<name>.png`` each; the figures are closed."""
        out_dir.mkdir(parents=True, exist_ok=True)
        paths = []
        for name, (fig, fill) in self._figures.items():
            if only is None or name in only:
                fill(T)
                for ax in fig.axes:
                    ax.set_autoscalex_on(True)
                    ax.relim()
                    ax.autoscale_view()
                paths.append(_save(fig, out_dir / f"{name}.png"))
            else:
                plt.close(fig)
        self._figures = {}
        return paths

    def _axes(self, rows: int, cols: int, height_px: int, xlabel_row: bool = True, sharex: bool = True):
        fig, axes = _figure(rows, cols, height_px, sharex=sharex)
        ctx = self.context
        for ax in axes.flat:
            _stage_lines(ax, self.stage_times, self.stage_names)
            for i, (t0, t1) in enumerate(ctx.settle):  # the rows the spec leaves out
                ax.axvspan(t0, t1, color="0.92", zorder=0, label="settle window (not in the spec)" if i == 0 else None)
            if ctx.stopped_at is not None:
                ax.axvline(ctx.stopped_at, color="tab:red", lw=1.2, ls=":", zorder=4, label=f"stopped: {ctx.status}")
        for ax in axes[-1] if xlabel_row else ():
            ax.set_xlabel("t [s]")
        return fig, axes

    def _pose(self):
        fig, axes = self._axes(2, 2, 760)
        fig.suptitle(self.title, fontsize=11)
        panels = []
        for i, ax in enumerate(axes.flat):
            lines = (_empty(ax, "k--", lw=1.2, label="desired X_d"),
                     _empty(ax, color="tab:green", lw=0.8, label="compliant X_c"),
                     _empty(ax, color="tab:red", lw=1.0, label="actual X"))  # fmt: skip
            ax.set_ylabel(POSE_LABELS[i])
            _title(ax, PANEL[i])
            panels.append((ax, lines, ax.legend(fontsize=7, loc="upper right")))

        def fill(T):
            t, X, X_d, X_c = T["t"], T["X"], T["X_d"], _x_c(T)
            for i, (ax, (d, c, a), legend) in enumerate(panels):
                _set(d, t, X_d[:, i])
                _set(a, t, X[:, i])
                if X_c is None:  # not reported by the controller: not drawn
                    c.remove()
                    legend = ax.legend(fontsize=7)
                else:
                    _set(c, t, X_c[:, i])
                legend.set_loc(_free_corner(X[:, i]))

        return fig, fill

    def _errors(self):
        fig, axes = self._axes(2, 2, 760)
        fig.suptitle(f"{self.title}: tracking errors (spec: |X − X_c| in impedance stages)", fontsize=11)
        panels = []
        for i, ax in enumerate(axes.flat):
            lines = (_empty(ax, color="0.35", lw=0.8, label="|X − X_d|"),
                     _empty(ax, color="tab:green", lw=0.8, label="|X − X_c|"))  # fmt: skip
            ax.axhline(SPEC[i], color="tab:red", ls="--", lw=1.0, label=f"spec {SPEC[i]:g}")
            _log_axis(ax)
            ax.set_ylim(FLOOR, 10 * SPEC[i])
            ax.set_ylabel(ERROR_LABELS[i])
            _title(ax, PANEL[i])
            ax.legend(fontsize=7, loc="lower right")
            panels.append((ax, lines))

        def fill(T):
            t, X, X_d, X_c = T["t"], T["X"], T["X_d"], _x_c(T)
            for i, (ax, (d, c)) in enumerate(panels):
                _set(d, t, np.maximum(np.abs(X[:, i] - X_d[:, i]), FLOOR))
                if X_c is None:
                    c.remove()
                    ax.legend(fontsize=7, loc="lower right")
                else:
                    _set(c, t, np.maximum(np.abs(X[:, i] - X_c[:, i]), FLOOR))
                ax.set_autoscaley_on(True)
                ax.relim()
                ax.autoscale_view()
                ax.set_ylim(FLOOR, None)

        return fig, fill

    def _force(self):
        fig, axes = self._axes(2, 1, 760)
        fig.suptitle(self.title, fontsize=11)
        ax, dax = axes[0, 0], axes[1, 0]
        desired = _empty(ax, "k--", label="desired F_yd")
        measured = _empty(ax, color="tab:red", lw=1.0, zorder=3, label="measured (wrist sensor) along n")
        virtual = _empty(ax, color="tab:blue", lw=0.8, alpha=0.8, label="virtual, Liu & Chen 2023 eq. 6")
        target = _empty(ax, color="tab:gray", lw=1.0, label="friction target while engaged (ground truth)")
        net = _empty(ax, color="tab:orange", lw=0.9, label="net contact force on the plug |F| (ground truth)")
        if self.context.force_limit_n is not None:
            ax.axhline(self.context.force_limit_n, color="tab:orange", ls="--", lw=1.0,
                       label=f"force limit {self.context.force_limit_n:g} N")  # fmt: skip
        ax.set_ylabel("force [N]")
        _title(ax, "(a) force along the hole axis, and the net contact force")
        ax.margins(y=0.05)  # every series inside the axes: the limits follow the data, nothing is clamped
        ax.legend(fontsize=7, loc="upper left")
        depth = _empty(dax, color="tab:green", lw=1.0, label="tip depth below the mouth")
        goal = _empty(dax, "k--", lw=1.0, label="the reference's depth (of the tracked point)")
        inside = _empty(dax, color="tab:green", lw=4.0, alpha=0.25, label="tip in the hole")
        dax.axhline(0.0, color="0.5", lw=0.8)
        dax.set_ylabel("depth [m]")
        _title(dax, "(b) tip depth against its target (depth counts only in the hole)")
        dax.legend(fontsize=7, loc="upper left")

        def fill(T):
            t = T["t"]
            _set(desired, t, T["F_yd"])
            _set(measured, t, T["F_meas"])
            if np.isfinite(T["F_virtual"]).any():
                _set(virtual, t, T["F_virtual"])
            else:  # no gains reported: no virtual force
                virtual.remove()
                ax.legend(fontsize=7, loc="upper left")
            engaged = np.asarray(T["engaged"]) > 0.5  # the target line starts where contact starts
            _set(target, t, np.where(engaged, T["F_friction_target"], np.nan))
            _set(net, t, T["contact_norm"])
            d = np.asarray(T["plug_depth"], dtype=float)
            _set(depth, t, d)
            X_d = np.asarray(T["X_d"], dtype=float)
            _set(goal, t, -X_d[:, 2])  # the mouth is at y = 0 of the task frame, the hole axis along -y
            if "in_hole" in T:
                _set(inside, t, np.where(np.asarray(T["in_hole"]) > 0.5, d, np.nan))
            _zoom_depth(dax, d, -X_d[:, 2])

        return fig, fill

    def _torques(self):
        fig, axes = self._axes(2, 2, 620)
        fig.suptitle(self.title, fontsize=11)
        names = ("(a) the base", "(b) joint 1", "(c) joint 2", "(d) joint 3")
        lines = []
        for i, ax in enumerate(axes.flat):
            lines.append(_empty(ax, color="tab:purple", lw=0.9, label=f"applied τ{'₀₁₂₃'[i]}"))
            _title(ax, names[i])
            ax.set_ylabel("τ [N·m]")
            ax.legend(fontsize=7, loc="lower right")

        def fill(T):
            for i, line in enumerate(lines):
                _set(line, T["t"], T["tau"][:, i])

        return fig, fill


def _empty(ax, *args, **kw):
    """A line without data yet (:func:`_set` gives it its series)."""
    return ax.plot([], [], *args, **kw)[0]


def _zoom_depth(ax, depth: np.ndarray, goal: np.ndarray) -> None:
    """Depth limits that show the hole: from a little above the mouth to below the deepest point; the approach
    from far above (off the hole's axis, where depth means nothing) is cut and its start written instead."""
    if not len(depth):
        return
    deepest = float(np.nanmax(np.concatenate([depth, goal, [0.0]])))
    floor = -max(0.5 * deepest, 0.02)  # [m] above the mouth
    top = deepest + max(0.1 * deepest, 0.002)
    start = float(np.nanmin(depth))
    if start >= 2.0 * floor:  # close enough: all of it
        ax.set_ylim(start - 0.05 * (top - start), top)
        return
    ax.set_ylim(floor, top)
    ax.text(0.99, 0.03, f"cut: the tip starts {-start:.2f} m above the mouth", transform=ax.transAxes,
            ha="right", va="bottom", fontsize=7, color="0.35")  # fmt: skip


def _set(line, t, y) -> None:
    line.set_data(*decimate(t, np.asarray(y, dtype=float)))


def plot_run(T: Mapping[str, np.ndarray], out_dir: Path, title: str, stage_times: Sequence[float],
             stage_names: Sequence[str] = (), only: Collection[str] | None = None,
             context: RunContext | None = None) -> list[Path]:  # fmt: skip
    """pose.png (Fig. 3/6/9), errors.png (|X − X_d|, |X − X_c|, spec), force.png (Fig. 4/7/10: the forces, the
    depth against its target), torques.png (Fig. 5/8/11) in ``out_dir``; ``only`` a subset of :data:`FIGURES`;
    ``context`` what they mark (:class:`RunContext`)."""
    t_end = float(T["t"][-1]) if len(T["t"]) else 1.0
    return RunFigures(title, stage_times, stage_names, t_end, only, context).save(T, out_dir)


def run_context(scenario, status: str, t_end: float) -> RunContext:
    """The :class:`RunContext` of a run of ``scenario`` that ended with ``status`` at ``t_end`` [s]."""
    settle = tuple((s.t_start, s.t_start + s.settle_s) for s in scenario.stages if s.settle_s > 0)
    stopped = t_end if status != "ok" else None
    return RunContext(settle, float(scenario.force_limit_n), stopped, status)


def plot_comparison(runs: Mapping[str, Mapping[str, np.ndarray]], out_dir: Path, title: str,
                    stage_times: Sequence[float], stage_names: Sequence[str] = ()) -> list[Path]:  # fmt: skip
    """Controllers overlaid (the RBFNN on/off figure): pose errors |X − X_d| and measured force."""
    if not runs:
        raise ValueError("plot_comparison: no runs to plot")
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    fig, axes = _figure(2, 2, 760)
    for i, ax in enumerate(axes.flat):
        for name, T in runs.items():
            _line(ax, T["t"], np.maximum(np.abs(T["X"][:, i] - T["X_d"][:, i]), FLOOR), lw=0.9, label=name)
        ax.axhline(SPEC[i], color="tab:red", ls="--", lw=1.0, label=f"spec {SPEC[i]:g}")
        _log_axis(ax)
        ax.set_ylabel(ERROR_LABELS[i])
        _title(ax, PANEL[i] + ": |X − X_d|")
        _stage_lines(ax, stage_times, stage_names)
        ax.legend(fontsize=7, loc="lower right")
    for ax in axes[1]:
        ax.set_xlabel("t [s]")
    paths.append(_save(fig, out_dir / "compare_pose.png", title))
    fig, axes = _figure(1, 1, 500)
    ax = axes[0, 0]
    first = next(iter(runs.values()))
    _line(ax, first["t"], first["F_yd"], "k--", label="desired F_yd")
    for name, T in runs.items():
        _line(ax, T["t"], T["F_meas"], lw=1.0, label=f"{name} (measured)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("measured output force along the hole axis [N]")
    _stage_lines(ax, stage_times, stage_names)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(title)
    paths.append(_save(fig, out_dir / "compare_force.png"))
    return paths
