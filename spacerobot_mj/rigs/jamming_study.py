"""The jamming study: every measurement of the rig, written as DIR/jamming.json and plots.

``spacerobot-mj jamming`` calls :func:`run_jamming_study` then :func:`write_jamming_study`. The rows (docs/jamming.md):

- ``two_point``: {theta_rad, d_m, D_m, tip_depth_m} measured tip depth at the onset of two-point
  contact (plus c, the commanded tilt and the exact value, for reading);
- ``boundary``: {mu, lambda, X, l_m, d_m, D_m, Y_star} bisected slide/jam boundary (plus the exact
  and Whitney values); ``boundary_fits``: the line fitted through each case's points;
- ``wedging``: {mu, lambda, residual_normal_n: [tip, mouth], drift_m} after squeeze and release.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from . import jamming_theory as th
from .jamming import Rig, RigParams, bisect_boundary, measure_two_point, measure_wedging

__all__ = ["JammingStudy", "run_jamming_study", "write_jamming_study", "summary_lines"]


@dataclass(frozen=True)
class JammingStudy:
    """What to measure. Defaults: the acceptance protocol of docs/jamming.md plus a few more tilts and
    wedging depths; :meth:`quick` is the protocol alone."""

    clearances: tuple[float, ...] = (0.01, 0.02)  # two-point onset [-]
    tilts_deg: tuple[float, ...] = (0.5, 1.0, 2.0, 3.0, 4.0, 5.0)  # two-point onset tilts [deg]
    cases: tuple[tuple[float, float], ...] = (
        (0.5, 2.0),
        (0.5, 4.0),
        (0.3, 2.0),
        (0.3, 4.0),
        (0.3, 8.0),
    )  # (mu, lambda)
    X_mu: tuple[float, ...] = (-0.75, -0.5, 0.0, 0.5, 0.75)  # X·mu at which Y* is bisected [-]
    boundary_c: float = 0.01  # clearance of the boundary and wedging runs [-]
    wedging_mu: float = 0.5  # [-]
    wedging_lambdas: tuple[float, ...] = (0.3, 0.5, 0.8, 1.2, 2.0)  # [-]
    tol: float = 1e-3  # bisection width, fraction of lambda [-]
    hold: float = 0.5  # hold after the load ramp [s]
    rig: RigParams = field(default_factory=RigParams)

    @classmethod
    def quick(cls) -> JammingStudy:
        """The acceptance protocol's rows only, a coarser bisection (0.4 % of lambda), a 0.25 s hold."""
        return cls(tilts_deg=(1.0, 2.0, 3.0, 5.0), wedging_lambdas=(0.5, 1.2, 2.0), tol=4e-3, hold=0.25)

    def validate(self) -> None:
        """Raise ValueError (one line) for a clearance outside (0, 0.5), a tilt outside (0, arccos(d/D)),
        mu <= 0, or a lambda too shallow for two-point contact."""
        d = self.rig.d
        for name in ("clearances", "tilts_deg", "cases"):
            if hasattr(self, name) and not getattr(self, name):
                raise ValueError(f"{name}: give at least one")
        for c in (*self.clearances, self.boundary_c):
            if not 0.0 < c < 0.5:
                raise ValueError(f"clearance ratio c = {c} must be in (0, 0.5)")
        for c in self.clearances:
            limit = math.degrees(th.max_tilt(d, th.hole_width(d, c)))
            for t in self.tilts_deg:
                if not 0.0 < t < limit:
                    raise ValueError(f"tilt {t} deg is outside (0, arccos(d/D) = {limit:.3f} deg) for c = {c}")
        D = th.hole_width(d, self.boundary_c)
        for mu, lam in (*self.cases, *((self.wedging_mu, lam) for lam in self.wedging_lambdas)):
            if not mu > 0.0:
                raise ValueError(f"friction mu = {mu} must be > 0")
            if not lam * mu * d > math.sqrt(D * D - d * d):
                raise ValueError(f"lambda = {lam} at mu = {mu} is too shallow for two-point contact")


def run_jamming_study(s: JammingStudy) -> dict:
    """Run every measurement; returns the jamming.json document."""
    s.validate()
    d = s.rig.d
    two_point = []
    for c in s.clearances:
        p = _with(s.rig, c=c)
        for t in s.tilts_deg:
            depth, theta = measure_two_point(p, math.radians(t))
            two_point.append(
                dict(theta_rad=theta, d_m=d, D_m=p.D, tip_depth_m=depth, c=c, theta_cmd_rad=math.radians(t),
                     tip_depth_exact_m=th.tip_depth(theta, d, p.D))
            )  # fmt: skip
    boundary, fits = [], []
    for mu, lam in s.cases:
        rig = Rig(_with(s.rig, c=s.boundary_c, mu=mu))
        D, l = rig.p.D, lam * mu * d
        Xs, Ys = [], []
        for xm in s.X_mu:
            X = xm / mu
            b = bisect_boundary(rig, lam, X, tol=s.tol, hold=s.hold)
            boundary.append(
                dict(mu=mu, **{"lambda": lam}, X=X, l_m=l, d_m=d, D_m=D, Y_star=b.Y_star,
                     Y_exact=th.exact_line(X, l, d, D, mu), Y_whitney=float(th.whitney_line(X, mu, lam)),
                     theta_rad=th.tilt_at_depth(l, d, D), bracketed=b.bracket_ok)
            )  # fmt: skip
            Xs.append(X)
            Ys.append(b.Y_star)
        fit = np.all(np.isfinite(Ys)) and len(set(Xs)) >= 2  # a line needs two points
        slope, intercept = np.polyfit(Xs, Ys, 1) if fit else (math.nan, math.nan)
        fits.append(
            dict(mu=mu, **{"lambda": lam}, intercept=float(intercept), slope=float(slope),
                 intercept_exact=th.exact_line(0.0, l, d, D, mu), slope_whitney=-mu * (1 + lam))
        )  # fmt: skip
    wedging = []
    rig = Rig(_with(s.rig, c=s.boundary_c, mu=s.wedging_mu))
    for lam in s.wedging_lambdas:
        w = measure_wedging(rig, lam)
        l = lam * s.wedging_mu * d
        wedging.append(
            dict(mu=s.wedging_mu, **{"lambda": lam}, residual_normal_n=list(w.residual_normal_n), drift_m=w.drift_m,
                 l_m=l, d_m=d, D_m=rig.p.D, theta_rad=th.tilt_at_depth(l, d, rig.p.D),
                 wedging_theory=th.wedging_possible(l, d, rig.p.D, s.wedging_mu))
        )  # fmt: skip
    settings = asdict(s)
    settings["conventions"] = (
        "wrench at the tip centre; F_z > 0 into the hole, F_x > 0 towards wall A (the wall the tip touches), "
        "M > 0 increases the tilt; X = F_x/F_z, Y = M/(r F_z), lambda = l/(mu d); F_z = 1 N"
    )
    return dict(settings=settings, two_point=two_point, boundary=boundary, boundary_fits=fits, wedging=wedging)


def _with(p: RigParams, **kw) -> RigParams:
    return replace(p, **kw)


def _finite_or_none(x):
    """NaN (an unbracketed boundary) as JSON null, recursively."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _finite_or_none(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite_or_none(v) for v in x]
    return x


def write_jamming_study(result: dict, out: Path) -> list[Path]:
    """Write out/jamming.json (atomically) and out/jamming_diagram.png, out/two_point.png."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "jamming.json"
    tmp = path.with_suffix(".json.part")
    tmp.write_text(json.dumps(_finite_or_none(result), indent=2, allow_nan=False) + "\n")
    os.replace(tmp, path)
    from .jamming_plots import plot_diagram, plot_two_point

    return [path, plot_diagram(result, out / "jamming_diagram.png"), plot_two_point(result, out / "two_point.png")]


def summary_lines(result: dict) -> list[str]:
    """A few lines for the terminal: worst errors against the theory."""
    tp = max(abs(r["tip_depth_m"] - r["tip_depth_exact_m"]) for r in result["two_point"])
    pts = [abs(r["Y_star"] - r["Y_exact"]) / r["lambda"] for r in result["boundary"]]
    lines = [f"two-point onset: max |error| {tp * 1e6:.1f} um over {len(result['two_point'])} tilts"]
    lines.append(f"boundary: max |Y* - Y*_exact|/lambda {max(pts) * 100:.2f} % over {len(pts)} points")
    for f in result["boundary_fits"]:
        lines.append(
            f"  mu {f['mu']:.2f} lambda {f['lambda']:g}: intercept {f['intercept']:.3f} (exact "
            f"{f['intercept_exact']:.3f}), slope {f['slope']:.3f} (Whitney {f['slope_whitney']:.3f})"
        )
    for w in result["wedging"]:
        n = w["residual_normal_n"]
        lines.append(
            f"wedging lambda {w['lambda']:g}: residual N tip {n[0]:.3f} / mouth {n[1]:.3f} N, "
            f"drift {w['drift_m'] * 1e6:.2f} um (theory: {'wedges' if w['wedging_theory'] else 'releases'})"
        )
    return lines
