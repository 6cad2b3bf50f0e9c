"""A study's figures (matplotlib, Agg): error histograms, success rate against each dispersed parameter with
its 95 % Wilson interval, and the worst metric (spec margin: max |X_c - X| / tolerance) against each
parameter; three files, one panel per error or parameter. With the summary: a bar chart of the sensitivity
indices per analysed metric (:func:`spacerobot_mj.study.sensitivity.plot`) and the jam map of a two-axis grid
of the clearance hole (:func:`spacerobot_mj.study.jam_map.plot`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .summary import spec_margin, wilson

__all__ = ["plot_study", "HIST_COLUMNS", "N_BINS"]

HIST_COLUMNS = ("spec.max_abs.theta0_rad", "spec.max_abs.x_m", "spec.max_abs.y_m", "spec.max_abs.theta_t_rad",
                "errors.force_n.max", "peak_contact_force_n")  # fmt: skip
HIST_BINS = 30  # bins of an error histogram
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


def _hist(ax, rows, controllers, col):
    for c in controllers:
        x = _values([r for r in rows if r["controller"] == c], col)
        x = x[np.isfinite(x)]
        if x.size:
            ax.hist(x, bins=_hist_bins(x), alpha=0.5, label=f"{c} (n={x.size})")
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


def _success_vs(ax, rows, controllers, key):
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
                pts.append((centre, half, k / n, k / n - lo, hi - k / n))
        if pts:
            P = np.array(pts)
            ax.errorbar(P[:, 0], P[:, 2], xerr=P[:, 1], yerr=P[:, 3:5].T, fmt="o", capsize=3, label=c,
                        alpha=0.8, markersize=4 + j)  # fmt: skip
    ax.set_xlabel(key, fontsize=8)
    ax.set_ylabel("success rate, 95 % CI")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(fontsize=7)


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
            for ax, key in zip(axes, keys):
                draw(ax, rows, study.controllers, key)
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
