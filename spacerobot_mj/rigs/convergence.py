"""Timestep convergence: every metric of a scenario at physics dt and dt / 2, the control period fixed.

    python -m spacerobot_mj.rigs.convergence OUT [--scenarios A,B,...] [--dt 0.001 0.0005] [--controller C]

runs each scenario (default: Liu & Chen 2023, sections 5.1-5.3) at each physics dt with the default (or the given)
controller and compares every scalar of metrics.json between the first dt and each other one. The bar (issue
contact-honesty): a value may change by 1 % of itself, or by 1 % of its spec where the value is that small:
1e-5 rad, 1e-5 m (the 1e-3 spec of Liu & Chen 2023, sec. 1), 5e-3 N (1 % of the 0.5 N floor); counts and flags
must be equal; event times may move by one control period. ``linear_momentum_drift`` is not a converging
quantity but a round-off bound (<= 1e-9 kg m/s at every dt): it is reported, not compared. Writes
``convergence.json`` (every leaf) and ``convergence.md`` (the headline metrics and the worst leaves); exit 1 if
a leaf misses the bar, 2 on bad input. docs/contact.md, "Timestep convergence".
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = ["FLOORS", "compare", "leaves", "run_at", "tolerance", "unit"]

DEFAULT_SCENARIOS = ("insertion_constant_friction", "insertion_friction_jump", "extraction")
DEFAULT_DTS = (0.001, 0.0005)
REL = 0.01  # 1 % of the value
FLOORS = {"rad": 1e-5, "m": 1e-5, "N": 5e-3, "N·m": 0.0, "s": 0.0, "count": 0.0, "flag": 0.0, "-": 0.0}
"""1 % of the spec per unit: 1e-3 rad and 1e-3 m (Liu & Chen 2023, sec. 1), 0.5 N (the physical floor F_yd - F_f)."""
MOMENTUM_BAR = 1e-9  # [kg m/s] linear_momentum_drift at every dt (issue contact-honesty)
#: metrics.json keys that are no metric of the physics: what ran, wall time, text, the event log
SKIP = ("scenario", "controller", "seed", "status", "message", "success_criterion", "events", "provenance",
        "wall_time_s", "sensing", "against", "linear_momentum_drift")  # fmt: skip
HEADLINE = (
    "spec.max_abs.theta0_rad", "spec.max_abs.x_m", "spec.max_abs.y_m", "spec.max_abs.theta_t_rad",
    "errors.y_m.max", "errors.force_n.sliding.mean", "errors.force_n.sliding.excess_over_floor_n",
    "errors.force_virtual_n.max", "peak_contact_force_n", "max_abs_torque_nm", "final_depth_m",
    "stick_slip_events", "breakaway_events", "breakaways[0].force_at_rest_n",
)  # fmt: skip
_SUFFIX = (("_rad", "rad"), ("_nm", "N·m"), ("_n", "N"), ("_m", "m"), ("_s", "s"))


def leaves(d: Any, path: str = "") -> Iterator[tuple[str, float | bool]]:
    """Every number and flag of a metrics.json dictionary under its dotted path (lists indexed, ``stages[2].x``)."""
    if isinstance(d, dict):
        for k, v in d.items():
            if k not in SKIP:
                yield from leaves(v, f"{path}.{k}" if path else str(k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from leaves(v, f"{path}[{i}]")
    elif isinstance(d, bool):
        yield path, d
    elif isinstance(d, int | float):
        yield path, float(d)


def unit(path: str) -> str:
    """The unit of a leaf from its name or its parent's (``errors.x_m.max`` is in m): rad, m, N, N·m, s; ``count``
    for sample and event counts, ``flag`` for booleans is decided by :func:`compare`, ``-`` otherwise."""
    parts = [re.sub(r"\[\d+\]$", "", p) for p in path.split(".")]
    if parts[-1] in ("samples",) or parts[-1].endswith("_events"):
        return "count"
    if parts[-1] == "t" or parts[-1] in ("t_start", "t_end", "settle_s"):
        return "s"
    for p in reversed(parts):
        for suffix, u in _SUFFIX:
            if p.endswith(suffix):
                return u
    return "-"


def tolerance(path: str, ref: float, control_dt_s: float) -> float:
    """The change the bar allows a leaf of value ``ref``: max(1 % of it, 1 % of its spec); a count none; an event
    time one control period [its unit]."""
    u = unit(path)
    if u == "count":
        return 0.0
    if u == "s":
        return control_dt_s * (1 + 1e-9)
    return max(REL * abs(ref), FLOORS[u])


def compare(a: dict, b: dict, control_dt_s: float) -> list[dict]:
    """Every leaf of metrics ``a`` against ``b``: path, unit, both values, change, allowed change, ok."""
    la, lb = dict(leaves(a)), dict(leaves(b))
    rows = []
    for path in sorted(set(la) | set(lb)):
        x, y = la.get(path), lb.get(path)
        if x is None or y is None or isinstance(x, bool) or isinstance(y, bool):
            rows.append({"path": path, "unit": "flag", "a": x, "b": y, "change": None, "tol": 0.0, "ok": x == y})
            continue
        tol = tolerance(path, x, control_dt_s)
        d = y - x
        rows.append({"path": path, "unit": unit(path), "a": x, "b": y, "change": d, "tol": tol, "ok": abs(d) <= tol})
    return rows


def run_at(name: str, dt_s: float, controller: str | None = None, duration_s: float | None = None) -> dict:
    """metrics.json of scenario ``name`` with ``[physics] dt_s`` set to ``dt_s`` [s] (and optionally cut at
    ``duration_s`` [s], the last stage shortened to end there)."""
    from ..core.loop import run
    from ..core.scenario import load_scenario, parse_scenario

    sc = load_scenario(name)
    raw = json.loads(json.dumps(sc.raw))
    raw["physics"]["dt_s"] = dt_s
    if duration_s is not None:
        raw["duration_s"] = duration_s
        raw["stages"] = [s for s in raw["stages"] if s["t_start"] < duration_s]
        last = raw["stages"][-1]
        last["t_end"] = duration_s
        last["settle_s"] = min(last.get("settle_s", 0.0), duration_s - last["t_start"])
    return run(parse_scenario(raw, sc.source), controller=controller).metrics


def _fmt(v: float | bool | None) -> str:
    return "-" if v is None else str(v) if isinstance(v, bool) else f"{v:.6g}"


def _markdown(results: dict, dts: list[float]) -> str:
    a, b = dts[0], dts[1]
    L = [f"Physics dt {a * 1e3:g} ms vs {b * 1e3:g} ms, control period fixed; bar: max(1 %, 1 % of the spec).", ""]
    L.append(f"| scenario | metric | {a * 1e3:g} ms | {b * 1e3:g} ms | change | allowed |")
    L.append("|---|---|---|---|---|---|")
    for name, r in results.items():
        rows = {row["path"]: row for row in r["rows"]}
        for path in HEADLINE:
            row = rows.get(path)
            if row is None or row["unit"] == "flag":
                continue
            ch = row["change"]
            rel = f" ({100 * ch / row['a']:+.2f} %)" if row["a"] else ""
            L.append(f"| {name} | `{path}` | {_fmt(row['a'])} | {_fmt(row['b'])} | {ch:+.2g}{rel} | {row['tol']:.2g} |")
        L.append(f"| {name} | `linear_momentum_drift` | {_fmt(r['momentum'][0])} | {_fmt(r['momentum'][1])} | "
                 f"(a bound) | ≤ {MOMENTUM_BAR:g} |")  # fmt: skip
    L.append("")
    for name, r in results.items():
        bad = [row for row in r["rows"] if not row["ok"]]
        worst = sorted((row for row in r["rows"] if row["change"] is not None and row["tol"] > 0),
                       key=lambda row: -abs(row["change"]) / row["tol"])[:3]  # fmt: skip
        w = "; ".join(f"`{row['path']}` {abs(row['change']) / row['tol']:.2f} of its allowance" for row in worst)
        missed = f", missed: {', '.join(row['path'] for row in bad)}" if bad else ""
        n_ok = len(r["rows"]) - len(bad)
        L.append(f"- {name}: {n_ok} of {len(r['rows'])} leaves within the bar{missed}; closest: {w}.")
    return "\n".join(L) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m spacerobot_mj.rigs.convergence", description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path, help="output folder: convergence.json, convergence.md")
    ap.add_argument("--scenarios", default=",".join(DEFAULT_SCENARIOS), help="comma-separated scenario names")
    ap.add_argument("--dt", type=float, nargs="+", default=list(DEFAULT_DTS), help="physics dt [s], first = reference")
    ap.add_argument("--controller", default=None, help="controller (default: each scenario's)")
    args = ap.parse_args(argv)
    from ..core.errors import ScenarioError
    from ..core.scenario import load_scenario

    if len(args.dt) < 2:
        print("error: --dt needs at least two values", file=sys.stderr)
        return 2
    results: dict = {}
    missed = False
    try:
        for name in args.scenarios.split(","):
            runs = {dt: run_at(name, dt, args.controller) for dt in args.dt}
            m0 = runs[args.dt[0]]
            cdt = load_scenario(name).control_dt_s
            for dt in args.dt[1:]:
                rows = compare(m0, runs[dt], cdt)
                key = name if len(args.dt) == 2 else f"{name} @ {dt}"
                mom = [runs[args.dt[0]]["linear_momentum_drift"], runs[dt]["linear_momentum_drift"]]
                results[key] = {"rows": rows, "momentum": mom, "dt_s": [args.dt[0], dt]}
                missed |= not all(r["ok"] for r in rows) or max(mom) > MOMENTUM_BAR
            print(f"{name}: done", file=sys.stderr)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "convergence.json").write_text(json.dumps(results, indent=1))
    md = _markdown(results, args.dt)
    (args.out / "convergence.md").write_text(md)
    print(md)
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
