"""A study's figures (matplotlib, Agg): error histograms, success rate against each dispersed parameter with
its 95 % Wilson interval, and the worst metric (spec margin: max |X_c - X| / tolerance) against each
parameter; three files, one panel per error or parameter. With the summary: a bar chart of the sensitivity
indices per analysed metric (:func:`spacerobot_mj.study.sensitivity.plot`) and the jam map of a two-axis grid
of the clearance hole (:func:`spacerobot_mj.study.jam_map.plot`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .summary import SPEC_TOL, spec_margin, wilson

__all__ = ["plot_study", "HIST_COLUMNS", "N_BINS"]

HIST_COLUMNS = ("spec.max_abs.theta0_rad", "spec.max_abs.x_m", "spec.max_abs.y_m", "spec.max_abs.theta_t_rad",
                "errors.force_n.max", "peak_contact_force_n")  # fmt: skip
HIST_BINS = 30  # bins of an error histogram
FEW = 10  # a success-rate bin of fewer runs is marked hollow, with its count: its interval is wide
N_BINS = 6  # parameter bins of the success-rate plot (quantile bins; one per value for a choice)


def _values(rows: list[dict], col: str) -> np.ndarray:
    return np.array([r[col] if isinstance(r.get(col), int | float) else np.nan for r in rows], float)


def _grid(n: int):
    import matplotlib.pyplot as plt

    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.4 * cols, 3.3 * rows), squeeze=False)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.14 / rows, top=1 - 0.04 / rows, wspace=0.35, hspace=0.45)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:n])


def _save(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=90)  # fixed margins: tight_layout would draw every figure twice
    plt.close(fig)


def _hist_bins(x: np.ndarray) -> int:
    """30 bins, or 1 where the values span too few floats for 30 (a metric constant to round-off)."""
    try:
        np.histogram_bin_edges(x, bins=HIST_BINS)
    except ValueError:
        return 1
    return HIST_BINS


def _log_bins(x: np.ndarray, tol: float | None) -> np.ndarray | int:
    """Log-spaced bin edges over the positive values (and the tolerance, so that its line is on the axis); the
    linear :func:`_hist_bins` when a value is not positive, or for a column without a tolerance whose values lie
    within a decade."""
    if not x.size or x.min() <= 0 or (tol is None and x.max() < 10 * x.min()):  # within a decade: linear
        return _hist_bins(x)
    lo, hi = x.min(), max(x.max(), tol or 0.0)
    if hi <= lo * (1 + 1e-9):
        return np.array([lo / 1.5, lo * 1.5])
    return np.geomspace(lo / 1.01, hi * 1.01, HIST_BINS + 1)


def _hist(ax, rows, controllers, col):
    """Each controller's histogram as an outline (side by side, none hidden under another), on log-spaced bins of a
    log axis: an error of 1e-5 and one of 1e-2 are both visible. A spec column gets its tolerance line."""
    tol = SPEC_TOL.get(col.removeprefix("spec.max_abs.")) if col.startswith("spec.max_abs.") else None
    xs = {c: _values([r for r in rows if r["controller"] == c], col) for c in controllers}
    xs = {c: x[np.isfinite(x)] for c, x in xs.items()}
    every = np.concatenate([x for x in xs.values()]) if xs else np.zeros(0)
    bins = _log_bins(every, tol)
    for c, x in xs.items():
        if x.size:
            ax.hist(x, bins=bins, histtype="step", lw=1.4, label=f"{c} (n={x.size})")
    if not isinstance(bins, int):
        ax.set_xscale("log")
    if tol is not None:
        ax.axvline(tol, color="k", lw=0.8, ls="--", label=f"spec tolerance {tol:g}")
    ax.set_xlabel(col, fontsize=8)
    ax.set_ylabel("runs")
    ax.legend(fontsize=7)


def _bins(x: np.ndarray) -> list[tuple[float, float, np.ndarray]]:
    """(centre, half width, mask) per bin: one per distinct value if there are few, else quantile bins."""
    u = np.unique(x)
    if u.size <= N_BINS:
        return [(float(v), 0.0, x == v) for v in u]
    edges = np.unique(np.quantile(x, np.linspace(0, 1, N_BINS + 1)))
    out = []
    for i, (a, b) in enumerate(zip(edges, edges[1:])):
        m = (x >= a) & ((x <= b) if i == len(edges) - 2 else (x < b))
        out.append(((a + b) / 2, (b - a) / 2, m))
    return out


def _success_vs(ax, rows, controllers, key) -> int:
    """Success rate per parameter bin with its 95 % Wilson interval, the controllers side by side within each bin
    (shifted by a fraction of the bin, none drawn over another). A bin of fewer than :data:`FEW` runs is a hollow
    marker labelled with its count: its interval is wide. Returns how many such bins were drawn."""
    x_all = _values(rows, key)
    finite = x_all[np.isfinite(x_all)]
    span = float(finite.max() - finite.min()) if finite.size else 0.0
    step = (span or 1.0) / (N_BINS * (len(controllers) + 1))  # the offset between controllers in a bin
    few = 0
    for j, c in enumerate(controllers):
        rs = [r for r in rows if r["controller"] == c]
        x = _values(rs, key)
        ok = np.array([r["success"] is True for r in rs])
        pts = []
        for centre, half, m in _bins(x):
            n = int(m.sum())
            if n:
                k = int(ok[m].sum())
                lo, hi = wilson(k, n)
                pts.append((centre, half, k / n, k / n - lo, hi - k / n, n))
        if not pts:
            continue
        P = np.array(pts)
        xj = P[:, 0] + (j - (len(controllers) - 1) / 2) * step
        line = ax.errorbar(xj, P[:, 2], yerr=P[:, 3:5].T, fmt="o", capsize=3, label=c, markersize=5)
        thin = P[:, 5] < FEW
        if thin.any():
            few += int(thin.sum())
            colour = line[0].get_color()
            ax.plot(xj[thin], P[thin, 2], "o", markersize=5, color=colour, markerfacecolor="white", zorder=4)
            for xx, yy, n in zip(xj[thin], P[thin, 2], P[thin, 5]):
                ax.annotate(f"n={int(n)}", (xx, yy), textcoords="offset points", xytext=(3, 4), fontsize=6)
    ax.set_xlabel(key, fontsize=8)
    ax.set_ylabel("success rate, 95 % CI")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(fontsize=7)
    return few


def _worst_vs(ax, rows, controllers, key):
    for c in controllers:
        rs = [r for r in rows if r["controller"] == c]
        x = _values(rs, key)
        y = np.array([m if (m := spec_margin(r)) is not None else np.nan for r in rs])
        ax.scatter(x, y, s=8, alpha=0.6, label=c)
    ax.axhline(1.0, color="k", lw=0.8, ls="--", label="spec tolerance")
    ax.set_xlabel(key, fontsize=8)
    ax.set_ylabel("spec margin")
    ax.set_yscale("log")
    ax.legend(fontsize=7)


def plot_study(rows: list[dict], study, out: Path, summary: dict | None = None) -> list[Path]:
    """Write errors_hist.png, success_vs_params.png and worst_vs_params.png into ``out`` (created): one panel
    per error column or dispersed parameter; with ``summary``, sensitivity_<metric>.png and jam_map.png where it
    has their figures. Returns the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    cols = [c for c in HIST_COLUMNS if any(isinstance(r.get(c), int | float) and math.isfinite(r[c]) for r in rows)]
    if cols:
        fig, axes = _grid(len(cols))
        for ax, col in zip(axes, cols):
            _hist(ax, rows, study.controllers, col)
        _save(fig, out / "errors_hist.png")
        written.append(out / "errors_hist.png")
    # a choice of strings has no axis: the summary's tables cover it
    keys = [k for k in study.keys if any(isinstance(r.get(k), int | float) for r in rows)]
    for name, draw in (("success_vs_params.png", _success_vs), ("worst_vs_params.png", _worst_vs)):
        if keys:
            fig, axes = _grid(len(keys))
            few = sum(draw(ax, rows, study.controllers, key) or 0 for ax, key in zip(axes, keys))
            if few:
                fig.text(0.99, 0.999, f"hollow: a bin of fewer than {FEW} runs ({few} here), its interval wide",
                         fontsize=7, ha="right", va="top")  # fmt: skip
            _save(fig, out / name)
            written.append(out / name)
    per = summary["controllers"] if summary else {}
    if per and all("sensitivity" in s for s in per.values()):
        from .sensitivity import plot

        written += plot({c: s["sensitivity"] for c, s in per.items()}, study, out)
    if per and all("map" in s for s in per.values()):
        from .jam_map import plot as plot_map
        from .summary import hole_of

        written.append(plot_map({c: s["map"] for c, s in per.items()}, hole_of(study), out / "jam_map.png"))
    return written
