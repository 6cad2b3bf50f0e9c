"""A study's summary: per controller, success rates with 95 % intervals, error percentiles, the worst runs.

A success rate from n runs is a binomial proportion: its interval is Wilson's (``scipy.stats.binomtest``).
With no failure in n runs the summary says so with the one-sided 95 % upper bound of the failure rate,
1 - 0.05^(1/n) (about 3/n, the rule of three), never a bare "100 %". Errors are reported as percentiles
(p50, p95, max) over the runs that produced metrics, not as means.

The worst metric of a run is its spec margin: max |X_c - X| over the spec window divided by the spec's
tolerance, over θ0, x, y, θt (metrics.json ``spec.max_abs``; above 1 the spec is not met).

A ``saltelli`` or ``morris`` study adds ``sensitivity[metric][key]`` per controller (:mod:`.sensitivity`); a study
of the clearance hole adds ``outcomes`` (the runs per class of :mod:`.jam_map`) and, for a grid of two axes, the
``map`` of the classes over the grid.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
from scipy.stats import binomtest

from ..core.metrics import SPEC_ANGLE_RAD, SPEC_POSITION_M

__all__ = ["summarize", "summary_markdown", "wilson", "spec_margin", "ERROR_COLUMNS", "N_WORST"]

ERROR_COLUMNS = (
    "spec.max_abs.theta0_rad", "spec.max_abs.x_m", "spec.max_abs.y_m", "spec.max_abs.theta_t_rad",
    "errors.theta0_rad.max", "errors.x_m.max", "errors.y_m.max", "errors.theta_t_rad.max",
    "errors.x_c_m.max", "errors.y_c_m.max", "errors.force_n.max", "errors.force_n.sliding.excess_over_floor_n",
    "errors.force_virtual_n.max", "peak_contact_force_n", "max_abs_torque_nm",
)  # fmt: skip
SPEC_TOL = {"theta0_rad": SPEC_ANGLE_RAD, "x_m": SPEC_POSITION_M, "y_m": SPEC_POSITION_M, "theta_t_rad": SPEC_ANGLE_RAD}
N_WORST = 5  # worst runs listed per controller (all failures are analysed when there are any)
SIDE = 0.25  # a parameter is "high" in a group if the group's mean percentile rank is above 1 - SIDE


def wilson(k: int, n: int) -> tuple[float, float]:
    """95 % Wilson interval of a proportion k/n."""
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    return float(ci.low), float(ci.high)


def spec_margin(row: dict) -> float | None:
    """max over θ0, x, y, θt of spec.max_abs / tolerance (> 1: spec not met); None without metrics."""
    ratios = []
    for k, tol in SPEC_TOL.items():
        v = row.get(f"spec.max_abs.{k}")
        if v is None or not math.isfinite(v):
            return None
        ratios.append(v / tol)
    return max(ratios)


def _rate(k: int, n: int) -> dict:
    lo, hi = wilson(k, n)
    return {"count": k, "rate": k / n, "ci95": [lo, hi]}


def _percentiles(rows: list[dict], col: str) -> dict | None:
    x = np.array([r[col] for r in rows if isinstance(r.get(col), int | float) and math.isfinite(r[col])], float)
    if x.size == 0:
        return None
    return {"p50": float(np.percentile(x, 50)), "p95": float(np.percentile(x, 95)), "max": float(x.max()),
            "n": int(x.size)}  # fmt: skip


def _in_common(group: list[dict], rows: list[dict], keys: tuple[str, ...]) -> list[str]:
    """What a group of runs shares against all runs of the controller: statuses and dispersed values."""
    out = []
    statuses = sorted({r["status"] for r in group})
    if statuses != ["ok"]:
        out.append("status " + ", ".join(f"{s} ({sum(r['status'] == s for r in group)})" for s in statuses))
    for key in keys:
        vals = [r.get(key) for r in rows]
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals) and len(set(vals)) > 2:
            allv = np.sort(np.array(vals, float))
            ranks = [np.searchsorted(allv, float(r[key]), side="right") / len(allv) for r in group]
            m = float(np.mean(ranks))
            lo, hi = min(float(r[key]) for r in group), max(float(r[key]) for r in group)
            if m >= 1 - SIDE:
                out.append(f"high {key} (mean percentile {100 * m:.0f}, {lo:.4g}..{hi:.4g})")
            elif m <= SIDE:
                out.append(f"low {key} (mean percentile {100 * m:.0f}, {lo:.4g}..{hi:.4g})")
        else:
            for v in sorted({r.get(key) for r in group}, key=str):
                share = sum(r.get(key) == v for r in group) / len(group)
                base = sum(x == v for x in vals) / len(vals)
                if share >= 0.75 and share > base + 0.2:
                    out.append(f"{key} = {v!r} in {100 * share:.0f} % (of all runs: {100 * base:.0f} %)")
    return out


def _controller_summary(rows: list[dict], keys: tuple[str, ...]) -> dict:
    n = len(rows)
    ok = sum(r["success"] is True for r in rows)
    spec = sum(r.get("spec.met") is True for r in rows)
    statuses: dict[str, int] = {}
    for r in rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    out: dict = {"runs": n, "statuses": statuses}
    s = _rate(ok, n)
    out["success"], out["success_rate"], out["success_ci95"] = ok, s["rate"], s["ci95"]
    out["spec_met"] = _rate(spec, n)
    if ok == n:
        out["failure_rate_upper95"] = 1.0 - 0.05 ** (1.0 / n)
    out["percentiles"] = {c: p for c in ERROR_COLUMNS if (p := _percentiles(rows, c)) is not None}
    margin = {r["run_id"]: spec_margin(r) for r in rows}

    def badness(r):
        m = margin[r["run_id"]]
        return (r["success"] is True, -(m if m is not None else math.inf), r["run_id"])

    ranked = sorted(rows, key=badness)
    out["worst"] = [
        {"run_id": r["run_id"], "status": r["status"], "success": r["success"],
         "criteria_failed": r.get("criteria_failed") or "", "spec_met": r.get("spec.met"),
         "spec_margin": margin[r["run_id"]], **{k: r.get(k) for k in keys}}
        for r in ranked[:N_WORST]
    ]  # fmt: skip
    failures = [r for r in rows if r["success"] is not True]
    group = failures if failures else ranked[:N_WORST]
    out["in_common_of"] = "failures" if failures else f"worst {len(group)} by spec margin"
    out["in_common"] = _in_common(group, rows, keys) if len(group) < n else []
    return out


def hole_of(study) -> dict:
    """The [hole] of the study's scenario as the loader fills it (clearance, mu, tilt_rad, ...)."""
    from ..core.scenario import parse_scenario

    return parse_scenario(tomllib.loads(study.scenario_text), str(study.scenario_path)).hole


def summarize(rows: list[dict], study) -> dict:
    """summary.json: the study and, per controller, its figures (see module docstring)."""
    from . import jam_map

    keys = study.keys
    per = {}
    clearance = jam_map.is_clearance(rows)
    hole = hole_of(study) if clearance else {}
    for c in study.controllers:
        rc = [r for r in rows if r["controller"] == c]
        per[c] = s = _controller_summary(rc, keys)
        if study.analysis is not None:
            from .sensitivity import analyze

            s["sensitivity"] = analyze(study, rc)
        if clearance:
            s["outcomes"] = jam_map.outcomes(rc, hole)
            if len(study.grid) == 2:
                s["map"] = jam_map.grid_map(rc, study, hole)
    out = {
        "study": study.name,
        "scenario": tomllib.loads(study.scenario_text).get("name", study.scenario_path.stem),
        "runs_per_controller": study.runs,
        "rows": len(rows),
        "complete": len(rows) == study.n_total,
        "seed": study.seed,
        "sampling": study.sampling,
        "dispersions": {d.key: {d.kind: list(d.args)} for d in study.dispersions},
    }
    if study.grid:
        out["grid"] = {a.key: list(a.values) for a in study.grid}
    if study.analysis is not None:
        a = study.analysis
        out["analysis"] = {"method": a.method, "metrics": list(a.metrics), "base_runs": study.n_base}
    if clearance:
        out["outcome_classes"] = jam_map.CLASSES
    out["worst_metric"] = "spec_margin = max over theta0, x, y, theta_t of spec.max_abs / tolerance (>1: spec not met)"
    out["controllers"] = per
    return out


def _f(v, fmt=".3g") -> str:
    return "–" if v is None else format(v, fmt)


def summary_markdown(summary: dict, study=None) -> str:
    """summary.md: the same figures for people (``study``: for the sensitivity tables' design figures)."""
    L = [f"# Study {summary['study']}", "",
         f"Scenario `{summary['scenario']}`, {summary['runs_per_controller']} runs per controller, seed "
         f"{summary['seed']}, {summary['sampling']} sampling; {summary['rows']} rows"
         f"{'' if summary['complete'] else ' (incomplete)'}.", ""]  # fmt: skip
    if summary["dispersions"]:
        L.append("Dispersions: " + "; ".join(f"`{k}` {next(iter(v))} {next(iter(v.values()))}"
                                             for k, v in summary["dispersions"].items()) + ".")  # fmt: skip
        L.append("")
    if "grid" in summary:

        def values(v: list) -> str:
            return ", ".join(_f(x, ".4g") if isinstance(x, float) else str(x) for x in v)

        L += ["Grid (every combination): " + "; ".join(f"`{k}` {values(v)}" for k, v in summary["grid"].items()), ""]
    L += ["| controller | runs | success | 95 % CI | spec met | 95 % CI | statuses |", "|---|---|---|---|---|---|---|"]
    for c, s in summary["controllers"].items():
        lo, hi = s["success_ci95"]
        sm = s["spec_met"]
        st = ", ".join(f"{k} {v}" for k, v in s["statuses"].items())
        slo, shi = sm["ci95"]
        L.append(f"| {c} | {s['runs']} | {100 * s['success_rate']:.1f} % | {100 * lo:.1f}–{100 * hi:.1f} % | "
                 f"{100 * sm['rate']:.1f} % | {100 * slo:.1f}–{100 * shi:.1f} % | {st} |")  # fmt: skip
    for c, s in summary["controllers"].items():
        L += ["", f"## {c}", ""]
        sm = s["spec_met"]
        if "failure_rate_upper95" in s:
            L.append(f"Every run of {s['runs']} succeeded: the failure rate is below "
                     f"{100 * s['failure_rate_upper95']:.2g} % (one-sided 95 %, rule of three).")  # fmt: skip
        else:
            L.append(f"{s['success']} of {s['runs']} runs succeeded.")
        L.append(f"The spec was met in {sm['count']} of {s['runs']} runs (success and spec are different verdicts: "
                 "a run can succeed without meeting the spec, and meet it until it stops).")  # fmt: skip
        L.append("")
        L += ["| error | p50 | p95 | max |", "|---|---|---|---|"]
        for col, p in s["percentiles"].items():
            L.append(f"| `{col}` | {_f(p['p50'])} | {_f(p['p95'])} | {_f(p['max'])} |")
        L += ["", "Worst runs (failures first, then by spec margin):", ""]
        fixed = ("run_id", "status", "success", "criteria_failed", "spec_met", "spec_margin")
        for w in s["worst"]:
            shown = {k: v for k, v in w.items() if k not in fixed}
            params = ", ".join(f"{k} = {_f(v, '.4g') if isinstance(v, float) else v}" for k, v in shown.items())
            missed = f" (missed: {w['criteria_failed']})" if w.get("criteria_failed") else ""
            L.append(
                f"- run {w['run_id']}: {w['status']}, success {w['success']}{missed}, spec met "
                f"{w.get('spec_met')}, spec margin {_f(w['spec_margin'])}" + (f"; {params}" if params else "")
            )
        common = "; ".join(s["in_common"]) if s["in_common"] else "nothing stands out"
        L += ["", f"In common ({s['in_common_of']}): {common}."]
        L += _extras(s, summary, study)
    return "\n".join(L) + "\n"


def _extras(s: dict, summary: dict, study) -> list[str]:
    """The clearance hole's outcomes and map, the sensitivity indices: summary.md's lines of one controller."""
    from . import jam_map

    L: list[str] = []
    if "outcomes" in s:
        o = s["outcomes"]
        L += ["", "Outcomes (docs/jamming.md §7): " + ", ".join(f"{k} {v}" for k, v in o["classes"].items())
              + f"; two-point contact reached in {o['two_point_reached']}."]  # fmt: skip
    if "map" in s:
        L += ["", "Map (² = two-point contact reached):", "", *jam_map.markdown(s["map"])]
    if "sensitivity" in s and study is not None:
        from .sensitivity import markdown

        L += markdown(s["sensitivity"], study)
    return L
