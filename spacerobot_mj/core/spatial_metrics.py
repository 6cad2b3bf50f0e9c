"""metrics.json of a spatial run: the planar contract's verdicts, in 3-D (docs/metrics.md, "The spatial robot").

A pure function of the recorded channels (:mod:`spacerobot_mj.core.spatial_run`) and the scenario; no MuJoCo.

- The spec (Liu & Chen 2023, sec. 1, on every axis): the tracked point's position against the testbed's X_c
  within 1e-3 m per carrier axis, its orientation error log(R R_d^T) on SO(3) within 1e-3 rad per axis, the
  carrier's attitude error log(R0_d^T R0) within 1e-3 rad per axis, over every stage after its settle window.
- Linear momentum: max |P(t) - P(0)| [kg·m/s] over the run and over the contact stages (bar 1e-9 in contact:
  the free-floating system has no external force, so any drift is the simulation's error).
- Success: the run ended ``ok``, its target (insertion: the tip at the final X_d depth - 1 mm; extraction: the
  plug out), in the hole (``in_hole``: the tip never below the mouth's plane outside the bore, its distance from
  the hole's axis at most the bore's radius: a plug driven down beside the hole is not inserted), the force limit,
  the momentum bar in contact, and the scenario's ``[success]`` keys
  (``force_excess_n``, ``max_stick_slip_events``, ``static_breakaways``, ``breakaway_tolerance``) counted as the
  planar metrics count them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..model.spatial_params import SPATIAL_TABLE1

__all__ = ["MOMENTUM_BAR", "SPEC_TOL", "compute_spatial_metrics"]

#: the paper's accuracy on every axis (Liu & Chen 2023, sec. 1): position [m], orientation and attitude [rad]
SPEC_TOL = {"position_m": 1e-3, "orientation_rad": 1e-3, "attitude_rad": 1e-3}
MOMENTUM_BAR = 1e-9  # [kg·m/s] the in-contact linear momentum drift the testbed promises ([spatial], item 1)
FULL_ENGAGEMENT_M = 0.016  # [m] the tip depth of full engagement of the pads (sim/hole.py)
TARGET_TOL_M = 1e-3  # [m] an insertion reaches its target within this of the final X_d depth
STUCK_M_S, SLIP_M_S = 1e-3, 2e-3  # [m/s] a stick begins below, ends above (docs/metrics.md)
AT_REST_M_S = 1e-4  # [m/s] the plug at rest in a stick (the breakaway's force at rest)
#: the bore's radius [m]: a tip below the mouth's plane farther than this from the hole's axis is beside the hole
BORE_RADIUS_M = SPATIAL_TABLE1.hole.bore_radius
SPEC_KEYS = {"position_m": "e_position", "orientation_rad": "e_orientation", "attitude_rad": "e_attitude"}


def _max_abs(a: np.ndarray) -> list[float] | None:
    return np.abs(a).max(axis=0).tolist() if len(a) else None


def _settled(A: dict, sc: Any) -> tuple[np.ndarray, list[np.ndarray]]:
    t, stage = A["t"], A["stage"].astype(int)
    per = []
    for i, s in enumerate(sc.stages):
        per.append((stage == i) & (t >= s.t_start + s.settle_s - 1e-9))
    return np.any(per, axis=0), per


def _errors(A: dict, rows: np.ndarray) -> dict:
    out: dict = {k: _max_abs(A[ch][rows]) for k, ch in SPEC_KEYS.items()}
    out["position_vs_X_d_m"] = _max_abs(A["e_position_d"][rows])
    eng = rows & (A["engaged"] > 0)
    e_F = (A["F_yd"] - A["F_meas"])[eng]
    out["force_n"] = {"mean": float(e_F.mean()), "max": float(np.abs(e_F).max())} if e_F.size else None
    return out


def _sticks(A: dict, sc: Any) -> list[tuple[int, int]]:
    """(first, end) rows of each stick of the fully engaged plug: slower than 1 mm/s until faster than 2 mm/s (end
    exclusive); a stick still open when the run ends ends there, as the planar metrics count it."""
    speed, deep = np.abs(A["plug_speed"]), (A["plug_depth"] >= FULL_ENGAGEMENT_M) & (A["engaged"] > 0)
    out, start = [], None
    for r in range(len(speed)):
        if start is None and deep[r] and speed[r] < STUCK_M_S:
            start = r
        elif start is not None and (speed[r] > SLIP_M_S or not deep[r]):
            out.append((start, r))
            start = None
    if start is not None:
        out.append((start, len(speed)))
    return out


def _breakaways(A: dict, events: list, tol: float | None) -> list[dict]:
    """The fixture's breakaways with the force at rest before each (largest F_meas while the plug rested) and the
    force at the next step (the plug moving)."""
    t, F, speed = A["t"], A["F_meas"], np.abs(A["plug_speed"])
    out = []
    for te, _, text in events:
        if text != "breakaway":
            continue
        r = int(np.searchsorted(t, te - 1e-9))
        if r >= len(t):
            continue
        j = r - 1
        while j > 0 and speed[j] < STUCK_M_S:  # back over the stick
            j -= 1
        rest = F[j + 1 : r][speed[j + 1 : r] <= AT_REST_M_S]
        out.append({"t": float(te), "force_at_rest_n": float(np.abs(rest).max()) if rest.size else None,
                    "force_moving_n": float(abs(F[min(r, len(F) - 1)]))})  # fmt: skip
    return out


def _static(breaks: list[dict], events: list, friction: dict) -> list[dict]:
    """The breakaways from a static hold of the friction profile (``jump``: after the jump; ``extraction``: the
    first), each given its ``static_limit_n``; the others keep ``static_limit_n`` None (a stick under sliding
    friction)."""
    kind = friction["kind"]
    t_jump = next((t for t, _, text in events if text == "friction jump"), None)
    for b in breaks:
        b["static_limit_n"] = None
    if kind == "jump" and t_jump is not None:
        static = [b for b in breaks if b["t"] >= t_jump]
    elif kind == "extraction":
        static = breaks[:1]
    else:
        static = []
    for b in static:
        b["static_limit_n"] = friction["jump_n"] if kind == "jump" else friction["static_n"]
    return static


def _placement(A: dict[str, np.ndarray]) -> dict:
    """Where the tip was below the mouth's plane: ``in_hole`` (never outside the bore there), the seconds beside the
    hole and the tip's largest distance from the hole's axis while below the mouth."""
    below = A["plug_depth"] > 0.0
    beside = below & (A["tip_radial"] > BORE_RADIUS_M)
    dt = float(A["t"][1] - A["t"][0]) if len(A["t"]) > 1 else 0.0
    far = float(A["tip_radial"][below].max()) if below.any() else None
    return {"in_hole": not bool(beside.any()), "beside_hole_s": float(beside.sum()) * dt, "tip_from_axis_max_m": far,
            "bore_radius_m": BORE_RADIUS_M}  # fmt: skip


def compute_spatial_metrics(A: dict[str, np.ndarray], sc: Any, events: list, meta: dict) -> dict:
    """metrics.json of a spatial run (module docstring): ``A`` the recorded channels, ``sc`` the scenario."""
    n = len(A["t"])
    settled, per = _settled(A, sc)
    stages = [{"name": s.name, "t_start": s.t_start, "t_end": s.t_end, "settle_s": s.settle_s,
               "impedance": s.impedance, "errors": _errors(A, per[i])} for i, s in enumerate(sc.stages)]  # fmt: skip
    spec_max = {k: _max_abs(A[ch][settled]) for k, ch in SPEC_KEYS.items()}
    met = n > 0 and all(v is not None and max(v) <= SPEC_TOL[k] for k, v in spec_max.items())
    judged = A["t"][settled]
    contact = np.isin(A["stage"].astype(int), [i for i, s in enumerate(sc.stages) if s.contact])
    P = np.linalg.norm(A["momentum"], axis=1)
    drift_contact = float(P[contact].max()) if contact.any() else 0.0
    depth = float(A["plug_depth"][-1]) if n else math.nan
    last = sc.stages[-1]
    texts = [e[2] for e in events]
    if sc.variant == "extraction":
        target_ok, target = "plug out" in texts, "the plug out through the mouth"
        target_depth = math.inf  # no depth target: every stick counts (below)
    else:
        final_depth = -float(last.X_d.points[-1][3] if last.X_d.kind == "points" else last.X_d.to[2])  # -y_d
        target_depth = final_depth - TARGET_TOL_M
        target_ok = depth >= target_depth
        target = f"the tip at {target_depth:.3f} m deep"
    peak = float(A["contact_norm"].max()) if n else 0.0
    failed = []
    if meta["status"] != "ok":
        failed.append("status")
    if not target_ok:
        failed.append("target")
    placement = _placement(A)
    if not placement["in_hole"]:
        failed.append("in_hole")
    if peak > sc.force_limit_n:
        failed.append("force_limit")
    if drift_contact > MOMENTUM_BAR:
        failed.append("momentum")
    succ = sc.success
    breaks = _breakaways(A, events, succ.get("breakaway_tolerance"))
    static = _static(breaks, events, sc.friction)
    v_d_n = np.zeros(n)
    if n:
        axes = np.array([[s.axis[1], s.axis[2]] for s in sc.stages])[A["stage"].astype(int)]
        X_d_dot = np.gradient(A["X_d"][:, 1:3], A["t"], axis=0) if n > 1 else np.zeros((n, 2))
        v_d_n = np.abs(np.sum(axes * X_d_dot, axis=1))
    # A stick counts while X_d moves the plug on, short of an insertion's target: the tip stopping at the target (5.2
    # drives it onto the bore's floor there) is the task's end, not friction.
    sticks = [(a, b) for a, b in _sticks(A, sc) if v_d_n[a] > 1e-3 and A["plug_depth"][a] < target_depth]
    sliding = (contact & settled & (A["plug_depth"] >= FULL_ENGAGEMENT_M) & (A["engaged"] > 0)
               & (np.abs(A["plug_speed"]) > STUCK_M_S)
               & (np.abs(np.abs(A["plug_speed"]) - v_d_n) <= 0.25 * np.maximum(v_d_n, 1e-12)))  # fmt: skip
    e_F = A["F_yd"] - A["F_meas"]
    floor = A["F_yd"] - A["F_friction_target"]
    excess = float(np.mean(e_F[sliding] - floor[sliding])) if sliding.any() else None
    if "force_excess_n" in succ and (excess is None or abs(excess) > succ["force_excess_n"]):
        failed.append("force_excess")
    if "max_stick_slip_events" in succ and len(sticks) > succ["max_stick_slip_events"]:
        failed.append("stick_slip")
    if "static_breakaways" in succ and len(static) != succ["static_breakaways"]:
        failed.append("static_breakaways")
    tol = succ.get("breakaway_tolerance")
    if tol is not None and static:
        ok = all(b["force_at_rest_n"] is not None and b["force_at_rest_n"] <= (1 + tol) * b["static_limit_n"]
                 and b["force_moving_n"] >= (1 - tol) * b["static_limit_n"] for b in static)  # fmt: skip
        if not ok:
            failed.append("breakaway_force")
    ctrl_s = A.get("controller.s")
    return {
        **{k: meta[k] for k in ("scenario", "model", "controller", "seed", "status", "message")},
        "complete": meta["status"] == "ok",
        "success": not failed,
        "success_criterion": f"the run completes; {target}; the tip never beside the hole; the peak contact force <= "
        f"{sc.force_limit_n} N; the linear momentum drift in contact <= {MOMENTUM_BAR:g} kg m/s; the [success] table",
        "criteria_failed": failed,
        "spec": {
            "max_abs": spec_max,
            "tolerance": SPEC_TOL,
            "met": bool(met),
            "over_s": [float(judged[0]), float(judged[-1])] if judged.size else None,
            "max_abs_against_X_d": {"position_m": _max_abs(A["e_position_d"][settled])},
            "controller_s_agrees": None if ctrl_s is None else bool(
                np.nanmax(np.abs(ctrl_s - np.einsum("ij,ij->i", A["p_c"] - A["p_d"], _axes(A, sc)))) <= 1e-6),
        },
        "stages": stages,
        "linear_momentum_drift": float(P.max()) if n else 0.0,
        "linear_momentum_drift_in_contact": drift_contact,
        "linear_momentum_bar": MOMENTUM_BAR,
        "final_depth_m": depth,
        "placement": placement,
        "peak_contact_force_n": peak,
        "max_abs_torque_per_joint_nm": np.abs(A["tau"]).max(axis=0).tolist() if n else None,
        "force_excess_over_floor_n": excess,
        "stick_slip_events": len(sticks),
        "breakaway_events": len(breaks),
        "static_breakaways": len(static),
        "breakaways": breaks,
        "events": [{"t": float(t), "level": lv, "text": tx} for t, lv, tx in events],
    }  # fmt: skip


def _axes(A: dict, sc: Any) -> np.ndarray:
    return np.array([[s.axis[1], s.axis[2], 0.0] for s in sc.stages])[A["stage"].astype(int)]
