"""Plots of the jamming study: the measured diagram over Whitney's parallelogram and the exact line,
and the two-point onset depth against its geometry (docs/jamming.md)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import jamming_theory as th  # noqa: E402

__all__ = ["plot_diagram", "plot_two_point"]


def plot_diagram(result: dict, path: Path) -> Path:
    """One panel per (mu, lambda): Whitney's parallelogram (Whitney 1982, sec. 4, fig. 6), the
    exact-geometry tilt-A line, and the bisected Y* points. Axes mu·X and Y [-]."""
    cases = [(f["mu"], f["lambda"]) for f in result["boundary_fits"]]
    fig, axes = plt.subplots(
        2, len(cases), figsize=(3.2 * len(cases), 5.6), squeeze=False, gridspec_kw={"height_ratios": [3, 1.2]}
    )
    for ax, res, (mu, lam) in zip(axes[0], axes[1], cases):
        rows = [r for r in result["boundary"] if r["mu"] == mu and r["lambda"] == lam]
        l, d, D = rows[0]["l_m"], rows[0]["d_m"], rows[0]["D_m"]
        P = th.whitney_parallelogram(mu, lam)
        ax.fill(mu * P[:, 0], P[:, 1], color="0.92", zorder=0, label="slides (Whitney)")
        ax.plot(mu * P[:, 0], P[:, 1], "k-", lw=1, label="Whitney parallelogram")
        Xs = np.linspace(-1 / mu, 1 / mu, 41)
        ax.plot(mu * Xs, th.exact_line(Xs, l, d, D, mu), "C0--", lw=1.2, label="exact-geometry line")
        X = np.array([r["X"] for r in rows])
        Y = np.array([np.nan if r["Y_star"] is None else r["Y_star"] for r in rows])
        ax.plot(mu * X, Y, "C3o", ms=5, label="MuJoCo $Y^*$")
        ax.set_title(f"$\\mu$ = {mu:g}, $\\lambda$ = {lam:g}", fontsize=10)
        ax.grid(alpha=0.3)
        Ye = np.array([r["Y_exact"] for r in rows])
        Yw = np.array([r["Y_whitney"] for r in rows])
        res.axhline(0, color="C0", ls="--", lw=1)
        res.plot(mu * X, 100 * (Y - Ye) / lam, "C3o-", ms=4, lw=0.8, label="MuJoCo")
        res.plot(mu * X, 100 * (Yw - Ye) / lam, "k.:", lw=0.8, label="Whitney")
        res.set_xlabel(r"$\mu X = \mu F_x/F_z$")
        res.grid(alpha=0.3)
    axes[0, 0].set_ylabel(r"$Y = M/(r F_z)$")
    axes[1, 0].set_ylabel(r"$(Y - Y^*_{exact})/\lambda$ [%]")
    axes[1, 0].legend(fontsize=7)
    axes[0, 0].legend(fontsize=7, loc="lower left")
    fig.suptitle("Jamming diagram: tip-referenced wrench, outside = jams")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_two_point(result: dict, path: Path) -> Path:
    """Tip depth at the onset of two-point contact against the tilt: (D - d cos)/sin · cos - r sin
    (Whitney 1982, sec. 3) as lines, MuJoCo as points. Depth [mm], tilt [deg]."""
    fig, ax = plt.subplots(figsize=(5, 3.6))
    for k, c in enumerate(sorted({r["c"] for r in result["two_point"]})):
        rows = [r for r in result["two_point"] if r["c"] == c]
        d, D = rows[0]["d_m"], rows[0]["D_m"]
        t = np.radians(np.linspace(0.4, 6.0, 120))
        ax.plot(np.degrees(t), [1e3 * th.tip_depth(x, d, D) for x in t], f"C{k}-", lw=1, label=f"theory c = {c:g}")
        ax.plot(
            [np.degrees(r["theta_rad"]) for r in rows], [1e3 * r["tip_depth_m"] for r in rows], f"C{k}o", ms=5,
            label=f"MuJoCo c = {c:g}",
        )  # fmt: skip
    ax.set_xlabel(r"tilt $\theta$ [deg]")
    ax.set_ylabel("tip depth at two-point onset [mm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
