"""The clearance hole's capture range: a grid of grasp misalignments, one run each, classified (docs/jamming.md §7).

    python benchmarks/compliance_grid.py [--controller NAME] [--set KEY=VALUE ...] [--offsets MM,..] [--tilts MRAD,..]
                                         [--signs] [--random N [--seed S]] [--out FILE.json] [--map FILE.png] [--table]

Each case is ``scenarios/insertion_clearance.toml`` (c = 0.01, mu = 0.3, 1 mm chamfer, capsule plug, F_yd = 10 N)
with ``[hole] lateral_offset_m`` and ``tilt_rad`` set: the plug held off its nominal grasp, which the controller
does not know. One run per case, sequentially (one simulation process at a time). A case is

- ``ok``: success (target depth, force limit, no divergence), the plug *inside* the hole at the end (the centre of its
  round nose within the radial gap of the hole's axis, plus the contact penetration: not beside the hole, which the
  depth alone would also count), and the peak contact force <= 3 F_yd;
- ``peak``: the same but the peak contact force above 3 F_yd (perhaps above the force limit, briefly: the
  scenario's ``force_limit`` criterion then fails while the status stays ``ok``);
- ``beside``: at depth, but not between the walls;
- ``jammed`` / ``wedged``: the run stopped as ``force_limit`` (the contact force above the force limit for 50 ms) or
  stuck short of the depth; ``wedged`` when it was held in two-point contact at a tilt above c/mu (wedging possible,
  Whitney 1982: the line through the contacts inside both friction cones), ``jammed`` otherwise (one-point contact,
  or two-point below c/mu); the contact state at the stall is kept;
- ``stalled``: short of the depth without a jam, inside the mouth; ``missed``: never entered (tip depth under
  1 mm at the end: the nose rests on the mouth's edge or the face beside it, beyond the chamfer's capture).

``--random N`` runs N misalignments drawn uniformly from the issue's range instead (offset -0.9..0.9 mm, tilt
-20..20 mrad; ``random.Random(seed)``, offset then tilt per case, rounded to 1 µm and 0.01 mrad): cases chosen
independently of the grid.

``--set KEY=VALUE`` passes a controller option as ``spacerobot-mj run --set`` does (VALUE in TOML), e.g. the
default's stiff law: ``--set 'compliance={enabled=false}'``.

Writes ``--out`` (default runs/compliance_grid.json; JSON: the command line, the package's revision, every case's
metrics, rewritten atomically after each case) and prints the markdown table of docs/jamming.md §7; ``--map`` draws
the jam map (matplotlib). ``--table FILE.json`` prints the table of an earlier run without running anything.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

HOLE_X_M = 1.178  # the hole's axis from O1 along the carrier's x (models/space_robot/space_robot.xml) [m]
PLUG_D_M = 0.020  # plug width [m]
NOSE_R_M = 0.010  # radius of the plug's round nose [m]
INSIDE_TOL_M = 2e-5  # contact penetration allowed beyond the radial gap [m]
F_YD_N = 10.0  # the insertion force of the scenario [N]
PEAK_FACTOR = 3.0  # the bar: peak contact force <= 3 F_yd
MISSED_DEPTH_MM = 1.0  # a stall with the tip less deep than this never entered the hole [mm]
OFFSETS_MM = (0.0, 0.15, 0.3, 0.45, 0.6, 0.75, 0.9)
TILTS_MRAD = (0.0, 4.0, 8.0, 12.0, 16.0, 20.0)
RANGE_MM, RANGE_MRAD = 0.9, 20.0  # [compliant-insertion]'s range: offsets to 0.9 of the 1 mm chamfer, tilts to 20 mrad


def scenario(offset_m: float, tilt_rad: float, base: str = "insertion_clearance"):
    """The base scenario with the plug held ``offset_m`` [m] and ``tilt_rad`` [rad] off its grasp; and its [hole]."""
    from spacerobot_mj.core.scenario import parse_scenario, resolve_path

    raw = tomllib.loads(resolve_path(base).read_text())
    raw["hole"]["lateral_offset_m"] = offset_m
    raw["hole"]["tilt_rad"] = tilt_rad
    return parse_scenario(raw, f"<{base}: lateral_offset_m = {offset_m}, tilt_rad = {tilt_rad}>"), raw["hole"]


def classify(m: dict, T, hole: dict) -> dict:
    """The case's class and the numbers it is judged by (module docstring)."""
    from spacerobot_mj.rigs.jamming_theory import hole_width

    D = hole_width(PLUG_D_M, hole["clearance"])
    gap = 0.5 * (D - PLUG_D_M)
    X = T["X"]
    # The centre of the round nose, NOSE_R_M behind the tip on the plug's axis u = (sin theta, cos theta) (eq. 4).
    axis = X[:, 1] - NOSE_R_M * np.sin(X[:, 3]) - HOLE_X_M
    inside = bool(abs(axis[-1]) <= gap + INSIDE_TOL_M)
    cs = T["contact_state"]
    peak = float(m["peak_contact_force_n"])
    reached = "target" not in m["criteria_failed"]
    two_point = bool(np.any(cs >= 2))
    out = {
        "status": m["status"],
        "success": bool(m["success"]),
        "final_depth_mm": 1e3 * m["final_depth_m"],
        "peak_contact_force_n": peak,
        "tip_from_axis_mm": 1e3 * float(X[-1, 1] - HOLE_X_M),
        "nose_centre_from_axis_mm": 1e3 * float(axis[-1]),
        "inside": inside,
        "final_tilt_mrad": 1e3 * float(X[-1, 3] - math.pi),
        "contact_states": m["contact_states"],
        "two_point_reached": two_point,
        "contact_sequence": m.get("contact_sequence"),
    }
    stopped = m["status"] == "force_limit"  # held above the force limit for 50 ms: the run stopped
    if stopped or not reached:
        k = len(cs) - 1 if stopped else int(np.flatnonzero(cs > 0)[-1]) if np.any(cs > 0) else -1
        state = int(cs[k]) if k >= 0 else 0
        tilt = abs(float(X[k, 3] - math.pi))
        wedge = state >= 2 and tilt > hole["clearance"] / hole["mu"]
        if stopped or state == 3:
            out["class"] = "wedged" if wedge else "jammed"
        else:
            out["class"] = "missed" if out["final_depth_mm"] < MISSED_DEPTH_MM else "stalled"
        out["stall_state"] = ("free", "one-point", "two-point", "two-point")[state]
        out["stall_tilt_mrad"] = 1e3 * tilt
    elif not inside:
        out["class"] = "beside"
    elif not m["success"] and m["criteria_failed"] != ["force_limit"]:
        out["class"] = "failed (" + ", ".join(m["criteria_failed"]) + ")"
    elif peak > PEAK_FACTOR * F_YD_N:  # in at depth, but a contact force peak above 3 F_yd (or the force limit)
        out["class"] = "peak"
    else:
        out["class"] = "ok"
    return out


def run_case(offset_mm: float, tilt_mrad: float, controller: str | None, options: dict | None = None) -> dict:
    """One case, run and classified: offset [mm], tilt [mrad]; ``controller`` None for the scenario's, with
    ``options`` (as ``--set`` gives them)."""
    import spacerobot_mj as sr

    sc, hole = scenario(offset_mm * 1e-3, tilt_mrad * 1e-3)
    t0 = time.perf_counter()
    r = sr.run(sc, controller=controller, options=options or None)
    row = {"offset_mm": offset_mm, "tilt_mrad": tilt_mrad, "controller": r.controller, "options": options or {},
           "seed": r.metrics["seed"]}  # fmt: skip
    row |= classify(r.metrics, r.trajectory, hole)
    row["wall_s"] = time.perf_counter() - t0
    return row


def cell(r: dict) -> str:
    """A case as a table cell: its peak contact force [N] if ``ok`` (² if two-point), else its class and peak."""
    if r["class"] == "ok":
        return f"{r['peak_contact_force_n']:.1f}" + ("²" if r["two_point_reached"] else "")
    return f"**{r['class']}** {r['peak_contact_force_n']:.0f}"


def label(r: dict) -> str:
    """A case's controller with the options it ran with (``--set``)."""
    opts = r.get("options") or {}
    return r["controller"] + "".join(f" --set {k}={json.dumps(v)}" for k, v in opts.items())


def table(rows: list[dict]) -> str:
    """Rows: tilt; columns: lateral offset; cell: the peak contact force [N] of an ``ok`` case (² if two-point contact
    was reached), else the class and the peak. One table per controller (and options) of ``rows``."""
    labels = list(dict.fromkeys(label(r) for r in rows))
    if len(labels) > 1:
        return "\n\n".join(f"**{k}**\n\n" + table([r for r in rows if label(r) == k]) for k in labels)
    offs = sorted({r["offset_mm"] for r in rows})
    tilts = sorted({r["tilt_mrad"] for r in rows})
    by = {(r["offset_mm"], r["tilt_mrad"]): r for r in rows}
    head = "| tilt [mrad] \\ offset [mm] | " + " | ".join(f"{o:g}" for o in offs) + " |"
    lines = [head, "|" + "---|" * (len(offs) + 1)]
    for t in tilts:
        lines.append(f"| {t:g} | " + " | ".join(cell(by[(o, t)]) if (o, t) in by else "" for o in offs) + " |")
    n = len(rows)
    ok = sum(r["class"] == "ok" for r in rows)
    worst = max(rows, key=lambda r: r["peak_contact_force_n"])
    lines.append("")
    lines.append(f"{ok} of {n} cases ok; largest peak contact force {worst['peak_contact_force_n']:.1f} N at "
                 f"{worst['offset_mm']:g} mm, {worst['tilt_mrad']:g} mrad; nose centre within "
                 f"{max(abs(r['nose_centre_from_axis_mm']) for r in rows):.3f} mm of the axis; "
                 f"two-point contact reached in {sum(r['two_point_reached'] for r in rows)}.")  # fmt: skip
    return "\n".join(lines)


def jam_map(rows: list[dict], path: Path, title: str) -> None:
    """The jam map: every case at (offset, tilt), marked by its class, the issue's range dashed; a PNG at ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    style = {"ok": ("o", "tab:green"), "peak": ("s", "tab:orange"), "beside": ("D", "tab:purple"),
             "jammed": ("x", "tab:red"), "wedged": ("X", "black"), "stalled": ("v", "tab:blue"),
             "missed": ("^", "tab:grey")}  # fmt: skip
    fig, ax = plt.subplots(figsize=(7, 5))
    for cls, (mk, col) in style.items():
        pts = [r for r in rows if r["class"] == cls]
        if pts:
            ax.scatter([r["offset_mm"] for r in pts], [r["tilt_mrad"] for r in pts], marker=mk, c=col, s=45,
                       label=f"{cls} ({len(pts)})")  # fmt: skip
    other = [r for r in rows if r["class"] not in style]
    if other:
        ax.scatter([r["offset_mm"] for r in other], [r["tilt_mrad"] for r in other], marker="*", c="grey",
                   label=f"other ({len(other)})")  # fmt: skip
    ax.add_patch(plt.Rectangle((-0.9, -20), 1.8, 40, fill=False, ls="--", ec="grey"))
    ax.set_xlabel("lateral offset of the plug in the gripper [mm] (chamfer 1 mm)")
    ax.set_ylabel("tilt of the plug in the gripper [mrad]")
    ax.set_title(title)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    """The command line (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--controller", default=None, help="a controller name or file.py:Name (default: the scenario's)")
    ap.add_argument("--set", action="append", metavar="KEY=VALUE", help="a controller option (repeatable; TOML)")
    ap.add_argument("--offsets", default=",".join(f"{o:g}" for o in OFFSETS_MM), help="lateral offsets [mm]")
    ap.add_argument("--tilts", default=",".join(f"{t:g}" for t in TILTS_MRAD), help="tilts [mrad]")
    ap.add_argument("--signs", action="store_true", help="also every sign combination (-offset, -tilt)")
    ap.add_argument("--random", type=int, default=0, help="N random cases inside the range instead of the grid")
    ap.add_argument("--seed", type=int, default=0, help="the seed of --random")
    ap.add_argument("--out", type=Path, default=Path("runs/compliance_grid.json"), help="the cases' JSON")
    ap.add_argument("--map", type=Path, default=None, help="draw the jam map to this PNG")
    ap.add_argument("--table", type=Path, default=None, help="print the table of an earlier --out and stop")
    a = ap.parse_args(argv)
    if a.table is not None:
        rows = json.loads(a.table.read_text())["rows"]
        print(table(rows))
        if a.map is not None:
            jam_map(rows, a.map, f"{rows[0]['controller']}: clearance hole c = 0.01, mu = 0.3, 1 mm chamfer")
        return
    offs = [float(v) for v in a.offsets.split(",")]
    tilts = [float(v) for v in a.tilts.split(",")]
    cases = [(o, t) for o in offs for t in tilts]
    if a.random:
        rng = random.Random(a.seed)
        cases = [(round(rng.uniform(-RANGE_MM, RANGE_MM), 3), round(rng.uniform(-RANGE_MRAD, RANGE_MRAD), 2))
                 for _ in range(a.random)]  # fmt: skip
    if a.signs and not a.random:
        cases += [(so * o, st * t) for o in offs for t in tilts for so, st in ((-1, 1), (1, -1), (-1, -1))
                  if (so * o, st * t) not in cases]  # fmt: skip
        cases = list(dict.fromkeys((o + 0.0, t + 0.0) for o, t in cases))
    from spacerobot_mj.cli import parse_sets
    from spacerobot_mj.core.provenance import provenance
    from spacerobot_mj.output.files import write_json_atomic

    options = parse_sets(a.set)
    head = {"argv": ["python", "benchmarks/compliance_grid.py", *(argv if argv is not None else sys.argv[1:])],
            "git_sha": provenance(scenario(0.0, 0.0)[0])["git_sha"], "cases": len(cases)}  # fmt: skip
    a.out.parent.mkdir(parents=True, exist_ok=True)
    rows = []
    for i, (o, t) in enumerate(cases):
        row = run_case(o, t, a.controller, options)
        rows.append(row)
        print(f"[{i + 1}/{len(cases)}] {o:+.2f} mm {t:+.1f} mrad: {row['class']}, "
              f"peak {row['peak_contact_force_n']:.1f} N, depth {row['final_depth_mm']:.1f} mm, "
              f"nose {row['nose_centre_from_axis_mm']:+.3f} mm, {row['wall_s']:.0f} s", flush=True)  # fmt: skip
        write_json_atomic(a.out, {**head, "rows": rows})  # a crash keeps every finished case
    print(table(rows))
    if a.map is not None:
        jam_map(rows, a.map, f"{rows[0]['controller']}: clearance hole c = 0.01, mu = 0.3, 1 mm chamfer")


if __name__ == "__main__":
    main()
