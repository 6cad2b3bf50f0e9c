"""Controllers side by side on a spatial scenario: ``spacerobot-mj compare SPATIAL --controllers A,B``.

The spatial counterpart of :mod:`spacerobot_mj.rigs.compare`: each controller runs the scenario into
``out/<controller>/`` (the files of ``spacerobot-mj run``, plots included) and one table compares them, written as
comparison.md and comparison.json. The columns are the spatial spec's (docs/metrics.md, "The spatial robot"): the
largest error over the settled rows per carrier axis x / y / z of the tracked point's position against X_c, its
orientation log(R R_dᵀ) and the carrier's attitude; the mean force error while engaged over the contact stages; the
linear momentum drift in contact; spec met and success. The paper has no spatial table, so no paper rows.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ..core.scenario import Scenario
from ..output.files import write_json_atomic

__all__ = ["COLUMNS", "spatial_compare", "spatial_row"]

#: spec key of metrics.json -> column header
COLUMNS = {"position_m": "pos − X_c x/y/z [m]", "orientation_rad": "orient x/y/z [rad]",
           "attitude_rad": "attitude x/y/z [rad]"}  # fmt: skip


def spatial_row(metrics: dict) -> dict:
    """One run's row: the spec's max per axis (over the settled rows of every stage), the mean e_F over the
    engaged rows of the contact stages, the momentum drift in contact, spec met, success, status."""
    row: dict = {k: metrics["spec"]["max_abs"][k] for k in COLUMNS}
    forces = [s["errors"]["force_n"]["mean"] for s in metrics["stages"] if s["errors"].get("force_n")]
    row["force_mean_n"] = forces[-1] if forces else None  # the last contact stage's (the paper's window)
    row["momentum_drift_in_contact"] = metrics["linear_momentum_drift_in_contact"]
    row.update(spec_met=metrics["spec"]["met"], success=metrics["success"], status=metrics["status"],
               criteria_failed=metrics.get("criteria_failed", []))  # fmt: skip
    return row


def _fmt(v) -> str:
    return "—" if v is None else f"{v:.1e}"


def markdown(scenario_name: str, rows: dict[str, dict]) -> str:
    lines = [f"### {scenario_name} (spatial)", ""]
    lines.append("| | " + " | ".join(COLUMNS.values()) + " | mean e_F [N] | P drift in contact [kg m/s] | spec met "
                 "| success |")  # fmt: skip
    lines.append("|---" * (len(COLUMNS) + 5) + "|")
    for name, r in rows.items():
        axes = [" / ".join(_fmt(v) for v in r[k]) if r[k] is not None else "—" for k in COLUMNS]
        f = "—" if r["force_mean_n"] is None else f"{r['force_mean_n']:.3f}"
        ok = "yes" if r["success"] else "no" + (f" ({', '.join(r['criteria_failed'])})" if r["criteria_failed"] else "")
        lines.append(f"| **{name}** | " + " | ".join(axes) + f" | {f} | {_fmt(r['momentum_drift_in_contact'])} | "
                     f"{'yes' if r['spec_met'] else 'no'} | {ok} |")  # fmt: skip
    lines.append("")
    lines.append("Max |error| per carrier axis over the settled rows of every stage (spec 1e-3 m, 1e-3 rad per axis, "
                 "X_c the testbed's compliant reference); mean e_F = F_yd − F_meas over the engaged rows of the last "
                 "contact stage; the momentum bar in contact is 1e-9 kg m/s.")  # fmt: skip
    return "\n".join(lines)


def spatial_compare(scenario: Scenario, controllers: list[str], out: Path, seed: int | None = None,
                    mcap: bool = False) -> dict:  # fmt: skip
    """Run each controller on the spatial ``scenario`` into out/<controller>/ and tabulate (module docstring);
    returns ``{"markdown", "runs", "rows"}`` as :func:`~spacerobot_mj.rigs.compare.compare` does."""
    from ..core.spatial_run import run_spatial, save_spatial

    rows, runs = {}, {}
    for i, name in enumerate(controllers, 1):
        sub = Path(out) / name
        sub.mkdir(parents=True, exist_ok=True)
        print(f"run {i}/{len(controllers)}: {scenario.name} with {name}", file=sys.stderr, flush=True)
        result = run_spatial(scenario, name, seed)
        save_spatial(result, sub, mcap=mcap, plots=True)
        m = result.metrics
        rows[name] = spatial_row(m)
        runs[name] = {"status": m["status"], "success": m["success"], "criteria_failed": m.get("criteria_failed", []),
                      "metrics": str(sub / "metrics.json")}  # fmt: skip
    md = markdown(scenario.name, rows)
    write_json_atomic(Path(out) / "comparison.json", {"scenario": scenario.name, "model": scenario.model,
                                                      "rows": rows, "runs": runs})  # fmt: skip
    (Path(out) / "comparison.md").write_text(md + "\n", encoding="utf-8")
    return {"markdown": md, "runs": runs, "rows": rows}
