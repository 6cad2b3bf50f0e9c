"""Controllers side by side in the layout of Liu & Chen 2023, Tables 3-5."""

from __future__ import annotations

from pathlib import Path

from ..core.scenario import Scenario
from ..output.rundir import write_json_atomic
from .paper import COLUMNS, PAPER_TABLES, percentage

__all__ = ["ERRORS", "HEADERS", "LEGEND", "compare", "table_row"]

#: metrics.json error key -> (statistic, column header): one vocabulary for ``run``'s summary and ``compare``
#: (the same statistic always under the same name, units in the header)
HEADERS = {
    "theta0_rad": ("max", "max|e θ0| [rad]"),
    "x_m": ("max", "max|e x| [m]"),
    "y_m": ("max", "max|e y| [m]"),
    "theta_t_rad": ("max", "max|e θt| [rad]"),
    "y_c_m": ("max", "max|e_c y| [m]"),
    "force_n": ("mean", "mean e_F [N]"),
    "force_virtual_n": ("max", "max|e_F virt| [N]"),
}
HEAD = tuple(HEADERS[c][1] for c in COLUMNS)
#: what the columns are, and "spec" vs "success" in one line each
ERRORS = (
    "e = X_d − X, e_c = X_c − X after the settle windows; e_F = F_yd − F_meas (wrist sensor), e_F virt against "
    "the virtual force of Liu & Chen 2023, eq. 6."
)
LEGEND = (
    "spec = max |X_c − X| < 1e-3 rad, 1e-3 m outside settle windows (the paper's accuracy), X_c the testbed's "
    "compliant reference (eq. 6-7 with the gains the controller declares); success = the task done (the tip in "
    "the hole at the target depth / the plug out through the mouth) within the force limit, no divergence, and "
    "the force behaviour of the scenario's [success] table (sliding force on its floor, stick-slip, breakaways)."
)


def table_row(metrics: dict) -> dict:
    """Our numbers for one run: max |error| over the contact stage (the paper's window)."""
    e = metrics["errors"]
    row = {c: e[c]["max"] for c in COLUMNS[:4]}
    row["force_virtual_n"] = e["force_virtual_n"]["max"]
    f = e["force_n"]
    row["force_measured_mean_n"] = f["mean"]
    row["force_sliding_floor_n"] = f["sliding"]["floor_n"]
    row["force_sliding_excess_n"] = f["sliding"]["excess_over_floor_n"]
    row["spec_max_abs"] = metrics["spec"]["max_abs"]
    row["spec_met"] = metrics["spec"]["met"]
    row["success"] = metrics["success"]
    row["status"] = metrics["status"]
    return row


def _fmt(v) -> str:
    return "—" if v is None else f"{v:.2e}" if abs(v) < 0.01 or abs(v) >= 1000 else f"{v:.3f}"


def markdown(scenario_name: str, rows: dict[str, dict]) -> str:
    paper = PAPER_TABLES.get(scenario_name)
    lines = [f"### {scenario_name}" + (f" — cf. {paper['table']}" if paper else ""), ""]
    lines.append("| | " + " | ".join(HEAD) + f" | {HEADERS['force_n'][1]} | floor [N] | spec met | success |")
    lines.append("|---" * (len(HEAD) + 5) + "|")
    if paper:
        for who in ("PPC", "RBF"):
            lines.append(f"| paper {who} | " + " | ".join(_fmt(v) for v in paper[who]) + " | — | — | — | — |")
        pct = [percentage(p, r) for p, r in zip(paper["PPC"], paper["RBF"])]
        lines.append("| paper %, recomputed | " + " | ".join(pct) + " | | | | |")
        lines.append("| paper %, as printed | " + " | ".join(paper["printed_percentage"]) + " | | | | |")
    for name, r in rows.items():
        cells = [_fmt(r[c]) for c in COLUMNS]
        lines.append(
            f"| **{name}** | " + " | ".join(cells)
            + f" | {_fmt(r['force_measured_mean_n'])} | {_fmt(r['force_sliding_floor_n'])}"
            + f" | {'yes' if r['spec_met'] else 'no'} | {'yes' if r['success'] else 'no'} |"
        )  # fmt: skip
    lines.append("")
    lines.append(f"Over the contact stage(s), the paper's window (its ‖e‖ columns as max|e|). {ERRORS} {LEGEND}")
    return "\n".join(lines)


def compare(scenario: Scenario, controllers: list[str], out: Path, seed: int | None = None, mcap: bool = False,
            count: tuple[int, int] | None = None) -> dict:  # fmt: skip
    """Run each controller on ``scenario`` into out/<controller>/ and tabulate. ``count`` = (runs before these,
    runs in all) numbers the progress lines "run k/n" across several calls (``report``)."""
    done, total = count or (0, len(controllers))
    from ..core.scenario import with_impedance
    from ..output.run_to_dir import run_to_dir

    rows, runs, trajs = {}, {}, {}
    for name in controllers:
        ctrl, _, mode = name.partition("@")  # "nominal_rbf@virtual": the paper's impedance reading
        sub = out / name.replace("@", "-")
        sub.mkdir(parents=True, exist_ok=True)
        done += 1
        result = run_to_dir(with_impedance(scenario, mode or None), ctrl, seed, sub, mcap=mcap, video=False,
                            label=f"run {done}/{total}")  # fmt: skip
        metrics = result.metrics
        rows[name] = table_row(metrics)
        runs[name] = {
            "status": metrics["status"],
            "success": metrics["success"],
            "criteria_failed": metrics.get("criteria_failed", []),
            "metrics": str(sub / "metrics.json"),
        }
        trajs[name] = result.trajectory
    md = markdown(scenario.name, rows)
    from ..output.plots import plot_comparison  # here: matplotlib only when plots are drawn

    stage_times = [s.t_start for s in scenario.stages]
    plot_comparison(trajs, out / "plots", scenario.name, stage_times, [s.name for s in scenario.stages])
    data = {"scenario": scenario.name, "paper": PAPER_TABLES.get(scenario.name), "rows": rows, "runs": runs}
    write_json_atomic(out / "comparison.json", data)
    (out / "comparison.md").write_text(md + "\n", encoding="utf-8")
    return {"markdown": md, "runs": runs, "rows": rows}
