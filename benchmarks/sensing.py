"""Every bundled controller with ideal and realistic sensing, and what breaks first (docs/reproduction.md).

    python benchmarks/sensing.py [matrix] [sweep] [actuators] [--fresh] [--docs-only]

``matrix``: each controller of the REGISTRY on 5.1-5.3 with ideal sensing, ``[sensors] preset = "realistic"``,
and both ``[sensors]`` and ``[actuators]`` realistic. ``sweep``: for the paper's controller (``rbf``) and the
default (``nominal_rbf``), from ideal, one impairment at a time over a range of levels, until the run fails; and
the default told its hardware's lag (``TOLD``) over the sensor and actuator delays and the drive bandwidth.
``actuators``: the default with the realistic ``[actuators]`` alone, with its default options and told its
drives (the ``actuators`` option, docs/controllers.md). Without a subcommand all three. One process, one run
at a time (seed 0, the scenario's default belief). Every finished run is stored at once in
benchmarks/sensing_results.json (a rerun skips the runs stored there; ``--fresh`` starts over), and the tables
are written between the markers of docs/reproduction.md (``--docs-only``: just that, from the stored runs), the
thresholds to benchmarks/sensing_thresholds.json. Takes ~20-30 min on a loaded 2-core machine.
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import json
import math
import os
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import spacerobot_mj as sr  # noqa: E402
from spacerobot_mj.controllers import REGISTRY  # noqa: E402
from spacerobot_mj.core.scenario import parse_scenario, resolve_path  # noqa: E402
from spacerobot_mj.rigs.report import PAPER_SCENARIOS, SENSING_BEGIN, SENSING_END  # noqa: E402

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "sensing_results.json"
DOC = HERE.parent / "docs" / "reproduction.md"
SHORT = {"insertion_constant_friction": "5.1", "insertion_friction_jump": "5.2", "extraction": "5.3"}
TOL = {"theta0_rad": 1e-3, "x_m": 1e-3, "y_m": 1e-3, "theta_t_rad": 1e-3}  # the paper's spec (metrics.json)
CASES = {  # matrix columns: name -> (sensors table, actuators table)
    "ideal": (None, None),
    "sensors realistic": ({"preset": "realistic"}, None),
    "both realistic": ({"preset": "realistic"}, {"preset": "realistic"}),
}
SWEPT = ("rbf", "nominal_rbf")
#: The default told its hardware's lag (docs/controllers.md): the ``actuators`` option of nominal_rbf (the figures
#: of the scenario's [actuators] table) and the estimator's ``delay_s`` (the [sensors] delay); swept on the actuator
#: delay and bandwidth and the sensor delay only.
TOLD = "nominal_rbf, told"
TOLD_NOTE = (
    "`nominal_rbf` told its hardware's lag at each level (docs/controllers.md): for the actuator delay and "
    "bandwidth the `actuators` option set to the scenario's `[actuators]` table, for the sensor delay "
    "`estimator = {delay_s = ...}` set to the scenario's `[sensors] delay_s`."
)
ENC = [20, 18, 16, 14, 12, 10]  # encoder bits


def _joints(bits: int) -> dict:
    return {"joints": {"rate": "difference", "resolution_rad": 2 * math.pi / 2**bits}}


def _attitude(scale: float) -> dict:
    """The realistic star tracker and gyro (noise, rate noise, rate bias), all scaled by ``scale``."""
    a = {"noise_std_rad": 2.4e-5, "rate_noise_std_rad_s": 9.2e-5, "rate_bias_rad_s": 3.9e-7}
    return {"attitude": {k: v * scale for k, v in a.items()}}


#: name -> (unit, realistic level, [(level, sensors table, actuators table)], mild to severe). The realistic
#: level is the one of the "realistic" presets (docs/sensing.md); None: the preset leaves it off.
IMPAIRMENTS: dict[str, tuple[str, Any, list[tuple[Any, dict | None, dict | None]]]] = {
    "wrist-force noise": (
        "N (std per axis)",
        0.06,
        [(v, {"wrist_force": {"noise_std_n": v}}, None) for v in (0.06, 0.2, 0.6, 2.0, 6.0, 20.0)],
    ),
    "wrist-force bias": (
        "N (fx and fy)",
        None,
        [(v, {"wrist_force": {"bias_n": [v, v]}}, None) for v in (0.03, 0.1, 0.3, 1.0, 3.0, 10.0)],
    ),
    "wrist-force resolution": (
        "N",
        0.0625,
        [(v, {"wrist_force": {"resolution_n": v}}, None) for v in (0.0625, 0.25, 1.0, 4.0, 16.0)],
    ),
    "wrist low-pass": (
        "Hz (force and torque)",
        500.0,
        [
            (v, {"wrist_force": {"lowpass_hz": v}, "wrist_torque": {"lowpass_hz": v}}, None)
            for v in (500.0, 200.0, 100.0, 50.0, 20.0, 10.0)
        ],
    ),
    "joint rates differenced (exact angles)": ("—", "on", [("on", {"joints": {"rate": "difference"}}, None)]),
    "joint encoder, differenced rates": ("bits", 20, [(b, _joints(b), None) for b in ENC]),
    "attitude noise": (
        "× realistic (5 arcsec, gyro ARW and bias)",
        1,
        [(s, _attitude(s), None) for s in (1, 4, 16, 64, 256)],
    ),
    "sensor delay": ("ms", 1, [(v, {"delay_s": v * 1e-3}, None) for v in (1, 2, 3, 5, 10, 20)]),
    "actuator delay": ("ms", 1, [(v, None, {"delay_s": v * 1e-3}) for v in (1, 2, 3, 5, 10, 20)]),
    "actuator bandwidth": (
        "Hz",
        66.0,
        [(v, None, {"bandwidth_hz": v}) for v in (200.0, 66.0, 30.0, 15.0, 7.0, 3.0)],
    ),
    "actuator resolution": ("N·m", 0.01, [(v, None, {"resolution_nm": v}) for v in (0.01, 0.1, 0.3, 1.0, 3.0)]),
}
LAG_IMPAIRMENTS = ("sensor delay", "actuator delay", "actuator bandwidth")  # the ones the told variant is about


def _margin(max_abs: dict) -> float:
    """The spec margin: max over theta0, x, y, theta_t of max |X_c - X| / tolerance (> 1: spec missed)."""
    return max(max_abs[k] / TOL[k] for k in TOL)


def run_case(scenario: str, controller: str, sensors: dict | None, actuators: dict | None,
             options: dict | None = None) -> dict:  # fmt: skip
    """One run; the row of metrics the tables use."""
    raw = tomllib.loads(resolve_path(scenario).read_text())
    if sensors is not None:
        raw["sensors"] = copy.deepcopy(sensors)
    if actuators is not None:
        raw["actuators"] = copy.deepcopy(actuators)
    t0 = time.perf_counter()
    r = sr.run(parse_scenario(raw, scenario), controller, options=options)
    m = r.metrics
    f = m["errors"]["force_n"]
    spec = m["spec"]
    return {
        "status": r.status,
        "success": bool(m["success"]),
        "spec_met": bool(spec["met"]),
        "max_abs": spec["max_abs"],
        "margin": _margin(spec["max_abs"]),
        "force_near_floor": spec.get("force_within_0p1_of_floor"),
        "sliding_excess_n": f["sliding"]["excess_over_floor_n"],
        "static_mean_n": f["static"]["mean"],
        "criteria_failed": m.get("criteria_failed", []),
        "inputs": inputs_sha(scenario),
        "wall_s": time.perf_counter() - t0,
    }


def inputs_sha(scenario: str) -> str:
    """What a stored row's verdict depends on besides the controllers: the scenario file (its [success] table
    among the rest) and the metrics that judge the run (spacerobot_mj/metrics.py). A row whose value differs
    from the current one is stale: rerun, never shown."""
    h = hashlib.sha256(resolve_path(scenario).read_bytes())
    h.update((Path(sr.__file__).parent / "metrics.py").read_bytes())
    return h.hexdigest()[:16]


def _told(actuators: dict | None, sensors: dict | None = None) -> dict:
    """What nominal_rbf is told of its hardware: the scenario's [actuators] table (its ``actuators`` option) and,
    with ``sensors``, their ``delay_s`` (the estimator's ``delay_s``; docs/controllers.md)."""
    opts: dict = {"actuators": {"preset": "ideal", **(actuators or {})}}
    if sensors and sensors.get("delay_s"):
        opts["estimator"] = {"delay_s": sensors["delay_s"]}
    return opts


class Store:
    """The stored runs, keyed "part|scenario|...". On loading, rows computed from other inputs (``inputs_sha``:
    another scenario file or other metrics, e.g. before a change of the success criteria) are dropped, so they
    are rerun and never tabulated; run_case's row for a key is a pure function of the key and those inputs."""

    def __init__(self, fresh: bool) -> None:
        rows: dict[str, dict] = {} if fresh or not RESULTS.exists() else json.loads(RESULTS.read_text())
        current = {sc: inputs_sha(sc) for sc in PAPER_SCENARIOS}
        self.rows = {k: r for k, r in rows.items() if r.get("inputs") == current.get(k.split("|")[1])}
        if len(self.rows) < len(rows):
            print(f"{len(rows) - len(self.rows)} of {len(rows)} stored runs are stale (other scenario files or "
                  "metrics): dropped, to be rerun", file=sys.stderr)  # fmt: skip

    def get(self, key: str, make) -> dict:
        if key not in self.rows:
            t = time.perf_counter()
            self.rows[key] = make()
            tmp = RESULTS.with_suffix(".part")
            tmp.write_text(json.dumps(self.rows, indent=1, sort_keys=True) + "\n")
            tmp.replace(RESULTS)
            row = self.rows[key]
            took = time.perf_counter() - t
            print(f"{key}: {row['status']} success={row['success']} spec={row['spec_met']} "
                  f"margin={row['margin']:.3g} ({took:.1f} s)", file=sys.stderr, flush=True)  # fmt: skip
        return self.rows[key]


def matrix(store: Store) -> None:
    for sc in PAPER_SCENARIOS:
        for c in REGISTRY:
            for case, (s, a) in CASES.items():
                store.get(f"matrix|{sc}|{c}|{case}", lambda s=s, a=a, sc=sc, c=c: run_case(sc, c, s, a))


ACT_CASES = {"ideal": None, "actuators realistic": {"preset": "realistic"}}


def actuators_part(store: Store) -> None:
    """nominal_rbf with the realistic [actuators] alone (and both presets): by default and told its drives."""
    for sc in PAPER_SCENARIOS:
        for case, a in ACT_CASES.items():
            for s_name, s in (("ideal sensors", None), ("realistic sensors", {"preset": "realistic"})):
                for variant, opts in (("default", None), ("told", _told(a))):
                    store.get(f"actuators|{sc}|{variant}|{case}|{s_name}",
                              lambda sc=sc, s=s, a=a, opts=opts: run_case(sc, "nominal_rbf", s, a, opts))  # fmt: skip


def actuators_md(rows: dict) -> list[str]:
    out = [
        "| scenario | actuators | sensors | nominal_rbf | status | success | spec | θ0 [rad] | x [m] | y [m] "
        "| θt [rad] | sliding excess [N] | static mean [N] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for sc in PAPER_SCENARIOS:
        for case in ACT_CASES:
            for s_name in ("ideal sensors", "realistic sensors"):
                for variant in ("default", "told"):
                    r = rows.get(f"actuators|{sc}|{variant}|{case}|{s_name}")
                    if r is None:
                        continue
                    ma = r["max_abs"]
                    told = "`actuators` = the scenario's" if variant == "told" else "default options"
                    out.append(
                        f"| {SHORT[sc]} | {case.split()[-1]} | {s_name.split()[0]} | {told} | {r['status']} | "
                        f"{_succ(r)} | {_yn(r['spec_met'])} | "
                        + " | ".join(_f(ma[k]) for k in TOL)
                        + f" | {_f(r['sliding_excess_n'], '+.4f')} | {_f(r['static_mean_n'], '+.4f')} |"
                    )
    return out + [""]


DEGRADED = 3.0  # an axis' max |X_c - X| this many times its ideal value marks a run already failing at ideal


def _degraded(row: dict, ideal: dict) -> bool:
    return any(row["max_abs"][k] >= DEGRADED * ideal["max_abs"][k] for k in TOL)


def _broken(row: dict, ideal: dict) -> bool:
    """Stop a sweep here: the run failed, or (already failing at ideal) an axis' error grew DEGRADED-fold."""
    if row["status"] != "ok" or (ideal["success"] and not row["success"]):
        return True
    return not ideal["success"] and _degraded(row, ideal)


#: Sweep order, most telling first (a stopped sweep resumes where it was): the default, the paper's controller on
#: 5.3 (the one it succeeds at ideal), the default told its hardware, then the paper's on 5.1 and 5.2.
ORDER = [("nominal_rbf", sc) for sc in PAPER_SCENARIOS] + [("rbf", "extraction")]
ORDER += [(TOLD, sc) for sc in PAPER_SCENARIOS] + [
    ("rbf", "insertion_constant_friction"),
    ("rbf", "insertion_friction_jump"),
]


def sweep(store: Store) -> None:
    for c, sc in ORDER:
        name = "nominal_rbf" if c == TOLD else c
        ideal = store.get(f"matrix|{sc}|{name}|ideal", lambda sc=sc, name=name: run_case(sc, name, None, None))
        for imp, (_, _, levels) in IMPAIRMENTS.items():
            if c == TOLD and imp not in LAG_IMPAIRMENTS:
                continue
            for level, s, a in levels:
                opts = _told(a, s) if c == TOLD else None
                key = f"sweep|{sc}|{c}|{imp}|{level}"
                row = store.get(key, lambda sc=sc, name=name, s=s, a=a, o=opts: run_case(sc, name, s, a, o))
                if _broken(row, ideal):
                    break


# -- the markdown ------------------------------------------------------------------------------------------------
def _yn(v: bool) -> str:
    return "yes" if v else "**no**"


def _succ(r: dict) -> str:
    """success, with the criteria missed (metrics.json ``criteria_failed``) when it is not."""
    missed = r.get("criteria_failed") or []
    return _yn(r["success"]) + (f" ({', '.join(missed)})" if missed and not r["success"] else "")


def _f(v: float | None, fmt: str = ".1e") -> str:
    return "—" if v is None else format(v, fmt)


def matrix_md(rows: dict) -> list[str]:
    out = []
    for sc in PAPER_SCENARIOS:
        out += [
            f"#### {sc} ({SHORT[sc]})",
            "",
            "| controller | sensing | status | success | spec | θ0 [rad] | x [m] | y [m] | θt [rad] | margin |"
            " sliding excess [N] | static mean [N] |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for c in REGISTRY:
            for case in CASES:
                r = rows.get(f"matrix|{sc}|{c}|{case}")
                if r is None:
                    continue
                ma = r["max_abs"]
                out.append(
                    f"| {c} | {case} | {r['status']} | {_succ(r)} | {_yn(r['spec_met'])} | "
                    + " | ".join(_f(ma[k]) for k in TOL)
                    + f" | {r['margin']:.2f} | {_f(r['sliding_excess_n'], '+.3f')} | {_f(r['static_mean_n'], '+.3f')} |"
                )
        out.append("")
    return out


def _verdict(r: dict | None, ideal: dict) -> str:
    if r is None:
        return "·"
    if r["status"] != "ok":
        return f"{r['status']}"
    s = f"{r['margin']:.2f}"
    if not r["success"] and ideal["success"]:
        s += " ✗"
    elif not r["spec_met"] and ideal["spec_met"]:
        s += " ◦"
    elif _degraded(r, ideal):
        s += " †"
    return s


def _heading(c: str, what: str) -> list[str]:
    """A controller's section heading in the sweep tables, with the told controller's note under it."""
    return [f"#### {c}{what}", "", *([TOLD_NOTE, ""] if c == TOLD else [])]


def sweep_md(rows: dict) -> list[str]:
    out: list[str] = []
    for c in (*SWEPT, TOLD):
        out += [
            *_heading(c, ""),
            "Spec margin (max over θ0, x, y, θt of max |X_c − X| / 1e-3; > 1 misses the spec) per level, mild to "
            "severe; ◦ the spec lost (met at ideal), ✗ success lost (held at ideal), † an axis' max |X_c − X| "
            f"{DEGRADED:g}× its ideal value (runs failing already at ideal), · not run (an earlier level failed); "
            "the realistic preset's level in bold.",
            "",
            "| impairment | unit | ideal 5.1 / 5.2 / 5.3 | levels: 5.1 / 5.2 / 5.3 |",
            "|---|---|---|---|",
        ]
        for imp, (unit, real, levels) in IMPAIRMENTS.items():
            if c == TOLD and imp not in LAG_IMPAIRMENTS:
                continue
            name = "nominal_rbf" if c == TOLD else c
            ideals = [rows.get(f"matrix|{sc}|{name}|ideal") for sc in PAPER_SCENARIOS]
            if None in ideals:
                continue
            cells = []
            for level, _, _ in levels:
                v = " / ".join(_verdict(rows.get(f"sweep|{sc}|{c}|{imp}|{level}"), i)
                               for sc, i in zip(PAPER_SCENARIOS, ideals))  # fmt: skip
                lv = f"**{level}**" if level == real else f"{level}"
                cells.append(f"{lv}: {v}")
            base = " / ".join(f"{i['margin']:.2f}" for i in ideals)
            out.append(f"| {imp} | {unit} | {base} | " + "; ".join(cells) + " |")
        out += [""]
    return out


def thresholds(rows: dict) -> dict:
    """Per controller, impairment and scenario: the first level losing the spec and the first losing success."""
    res: dict = {}
    for c in (*SWEPT, TOLD):
        name = "nominal_rbf" if c == TOLD else c
        for imp, (_, _, levels) in IMPAIRMENTS.items():
            for sc in PAPER_SCENARIOS:
                ideal = rows.get(f"matrix|{sc}|{name}|ideal")
                if ideal is None:
                    continue
                spec = succ = worse = None
                for level, _, _ in levels:
                    r = rows.get(f"sweep|{sc}|{c}|{imp}|{level}")
                    if r is None:
                        break
                    if spec is None and ideal["spec_met"] and (not r["spec_met"] or r["status"] != "ok"):
                        spec = level
                    if succ is None and ideal["success"] and (not r["success"] or r["status"] != "ok"):
                        succ = level
                    if worse is None and (_degraded(r, ideal) or r["status"] != "ok"):
                        worse = level
                res.setdefault(c, {}).setdefault(imp, {})[sc] = {"spec": spec, "success": succ, "degraded": worse}
    return res


def _first(levels: list, hit: Any, ran: bool, worst_ok: Any) -> str:
    if hit is not None:
        return f"{hit}"
    return f"> {worst_ok}" if ran else "·"


def thresholds_md(rows: dict) -> list[str]:
    """Per controller: the first level of each impairment that loses the spec, success (or, failing at ideal,
    triples an axis' error), per scenario; and what already does at the realistic preset's level."""
    th = thresholds(rows)
    out: list[str] = []
    for c in (*SWEPT, TOLD):
        out += [
            *_heading(c, ": thresholds"),
            "First level (mild to severe) at which the run loses the spec, loses success, and has an axis' max "
            f'|X_c − X| {DEGRADED:g}× its ideal value (the first visible effect), 5.1 / 5.2 / 5.3; "> L": not '
            'reached up to L, the most severe level run; "—": lost already at ideal; ·: not run.',
            "",
            f"| impairment | realistic level | spec lost at | success lost at | error {DEGRADED:g}× at |",
            "|---|---|---|---|---|",
        ]
        at_real: dict[str, list[str]] = {}
        for imp, (unit, real, levels) in IMPAIRMENTS.items():
            if c not in th or imp not in th[c] or (c == TOLD and imp not in LAG_IMPAIRMENTS):
                continue
            cols = {"spec": [], "success": [], "degraded": []}
            for sc in PAPER_SCENARIOS:
                t = th[c][imp].get(sc)
                name = "nominal_rbf" if c == TOLD else c
                ideal = rows.get(f"matrix|{sc}|{name}|ideal")
                ran = [lv for lv, _, _ in levels if f"sweep|{sc}|{c}|{imp}|{lv}" in rows]
                for k in cols:
                    applicable = ideal is not None and (
                        (k == "spec" and ideal["spec_met"]) or (k == "success" and ideal["success"])
                        or k == "degraded"
                    )  # fmt: skip
                    if t is None or not applicable:
                        cols[k].append("—" if t is not None else "·")
                        continue
                    cols[k].append(_first(levels, t[k], bool(ran), ran[-1] if ran else None))
                    if t[k] is not None and t[k] == real:
                        at_real.setdefault(k, []).append(f"{imp} ({SHORT[sc]})")
            r = "off" if real is None else f"{real}"
            out.append(f"| {imp} [{unit}] | {r} | " + " | ".join(" / ".join(cols[k]) for k in cols) + " |")
        what = {"spec": "spec lost", "success": "success lost", "degraded": f"an axis' error {DEGRADED:g}×"}
        lost = "; ".join(f"{what[k]}: {', '.join(at_real[k])}" for k in what if k in at_real) or "nothing"
        out += ["", f"At the realistic preset's level, each alone: {lost}.", ""]
    return out


#: A reading of the tables, by hand from the runs of 2026-12 (seed 0, the [success] tables of the bundled
#: scenarios); revise it when the numbers move.
READING = """\
**Reading (seed 0).** Success is every criterion of metrics.json, the force behaviour of each scenario's
`[success]` table included (sliding force on its floor, stick-slip, breakaways; docs/scenarios.md); the cells
name the criteria missed. With both realistic presets the default `nominal_rbf` meets the spec and succeeds on
5.1-5.3 (margins 0.18 / 0.20 / 0.87: 5.3 keeps the least). The paper's `rbf` misses the spec already on ideal
sensing in all three (y lags by centimetres) and succeeds only on 5.3; there, **1 ms of delay alone, in the
sensors or in the drives, loses it** (target, force limit, stick-slip), as do 18-bit differenced encoders
(breakaway force) and a 3 Hz drive bandwidth: for the paper's controller latency breaks first. On 5.1 and 5.2,
failing at ideal, its errors triple only from 3 ms of delay, 12-bit encoders or 1-3 N·m of torque resolution;
noise, bias, force resolution, filtering and attitude noise up to the most severe levels change no verdict. For
the default, the force criteria go before the spec: the first impairment to cost success and the spec at its
realistic level is the **66 Hz drive bandwidth** (alone, ideal sensors: the plug-inertia feedforward through a
lagging loop; success lost on 5.1 and 5.2, the spec on all three; fixed by telling the controller its drives,
the `actuators` option, after which 15 Hz or 10 ms of drive delay break it). Next come a pure sensor or drive
delay of 2 ms (twice the preset; with gyro-like rates the pre-stage sees no evidence and leaves the compensation
off; told the sensor delay, the estimator's `delay_s`, it holds up to 5 ms, and 10 ms diverges), then, with the
spec still met, 18-bit differenced encoders (sliding force excess, all three; the preset's 20 bits pass),
wrist-force noise of 2 N (5.2, 5.3: the breakaway force), attitude noise 16x (5.2) to 256x (5.1) and 1 N·m of
torque resolution (5.2). `ppc` misses the spec on 5.3 at ideal already (1.14); the oracle `computed_torque`
meets it with realistic sensors but misses the sliding force criterion on all three, and with both presets
succeeds and misses the spec on 5.3 (1.08); `rbf_ff` stick-slips on 5.2 at ideal. A gap means a run not stored
(·: not run, an earlier level failed).
"""


def write_docs(rows: dict) -> None:
    body = [
        SENSING_BEGIN,
        "## Every controller with ideal and realistic sensing (generated)",
        "",
        "Written by `python benchmarks/sensing.py` (runs stored in benchmarks/sensing_results.json; "
        '`--docs-only` rewrites this part from them). Seed 0, each scenario\'s default belief; "sensors realistic" '
        'is `[sensors] preset = "realistic"`, "both realistic" adds `[actuators] preset = "realistic"` '
        "(docs/sensing.md). Spec: max |X_c − X| outside the settle windows per axis; margin = the worst axis / "
        "1e-3; force errors of metrics.json (`errors.force_n.sliding.excess_over_floor_n`, "
        "`errors.force_n.static.mean`, on the true wrist force).",
        "",
        *matrix_md(rows),
        "### What breaks first: one impairment at a time",
        "",
        "From ideal, one setting of docs/sensing.md at a time (the rest ideal), its level raised until the run "
        f"fails (for a run already failing at ideal: until an axis' error is {DEGRADED:g}× its ideal value).",
        "",
        READING,
        *thresholds_md(rows),
        *sweep_md(rows),
        "### The default with lagging drives (the `actuators` option)",
        "",
        '`nominal_rbf` with `[actuators] preset = "realistic"`, by default and with the controller option '
        "`actuators` set to the scenario's table (docs/controllers.md).",
        "",
        *actuators_md(rows),
        SENSING_END,
    ]
    text = DOC.read_text(encoding="utf-8")
    if SENSING_BEGIN in text:
        head, rest = text.split(SENSING_BEGIN, 1)
        tail = rest.split(SENSING_END, 1)[1] if SENSING_END in rest else ""
    else:
        head, tail = text.rstrip("\n") + "\n\n", "\n"
    DOC.write_text(head + "\n".join(body) + tail, encoding="utf-8")
    (HERE / "sensing_thresholds.json").write_text(json.dumps(thresholds(rows), indent=1) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("parts", nargs="*", help="matrix, sweep, actuators (default: all three)")
    ap.add_argument("--fresh", action="store_true", help="forget the stored runs")
    ap.add_argument("--docs-only", action="store_true", help="only rewrite docs/reproduction.md from stored runs")
    args = ap.parse_args()
    bad = [p for p in args.parts if p not in ("matrix", "sweep", "actuators")]
    if bad:
        ap.error(f"unknown part {bad[0]!r}; valid: matrix, sweep, actuators")
    store = Store(args.fresh)
    if not args.docs_only:
        parts = args.parts or ["matrix", "sweep", "actuators"]
        if "matrix" in parts:
            matrix(store)
        if "actuators" in parts:
            actuators_part(store)
        if "sweep" in parts:
            sweep(store)
    write_docs(store.rows)


if __name__ == "__main__":
    main()
