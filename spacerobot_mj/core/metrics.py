"""Metrics of a run: the contract of metrics.json (docs/metrics.md).

Two kinds of force error, never mixed:
- ``force_n``: the measured e_F = F_yd - F_meas along the task axis, F_meas from the wrist force
  sensor (ground truth), over the windows where the plug is engaged in the hole; with ``floor_n``,
  the physical floor |F_yd - F_friction| while the plug slides (Liu & Chen 2023 cannot beat it:
  at constant speed the gripper transmits exactly the friction).
- ``force_sensed_n``: the same with the wrist force the controller was given (sensor noise, bias, delay),
  reported beside ``force_n``; errors are always measured on the true state.
- ``force_virtual_n``: the paper's virtual force of eq. 6 along the axis,
  F_Bt = M_Bt(X_ddot - X_d_ddot) + B_Bt(X_dot - X_d_dot) + K_Bt(X - X_d), as e_F = F_yd - F_Bt:
  paper-comparable, not a measured force.
Position errors: against X_d (paper-comparable) and against the compliant reference X_c
(inner-loop accuracy). Spec (Liu & Chen 2023, sec. 1): 1e-3 rad, 1e-3 m.

Stick and slip, from the plug tip's depth (the hole fixture's rule, sim/friction.py, over the full-engagement
length, tip depth >= 16 mm, where the friction is the profile's): the plug is stuck while slower than 1 mm/s
along the hole axis; two sticks are one unless it slid faster than 2 mm/s between them; a **breakaway** is the end
of a stick in slip; a **stick-slip event** is a stick that starts while X_d moves along n (the plug stopped
although told to move). A breakaway from a static hold (5.2 after the jump, 5.3's first) has the profile's static
limit; the force it let go at is bracketed by the largest F_meas at rest in the stick (<= 0.1 mm/s) and F_meas
once the plug moves, and "within a tolerance" means the bracket reaches the limit within that fraction.
``success`` needs every criterion: the target, the force limit, no divergence and the scenario's ``[success]``
table (docs/scenarios.md); ``criteria_failed`` names those missed.

Metrics are a pure function of a :class:`~spacerobot_mj.core.trajectory.Trajectory` and its scenario (no MuJoCo):
a saved trajectory.npz gives the same metrics again. A quantity that needs what the controller did not report
(X_c, the impedance gains: docs/controllers.md) is null.
"""

from __future__ import annotations

import numpy as np

from ..sim.hole import CONTACT_STATES, FULL_ENGAGEMENT_DEPTH_M
from .scenario import Scenario
from .trajectory import Trajectory

__all__ = [
    "CRITERIA",
    "compute_metrics",
    "contact_sequence",
    "stick_slip",
    "SPEC_ANGLE_RAD",
    "SPEC_POSITION_M",
    "SLIDING_SPEED_M_S",
    "STUCK_SPEED_M_S",
]

#: every criterion a run's success may need, in the order criteria_failed lists them (docs/metrics.md)
CRITERIA = ("status", "target", "force_limit", "in_hole", "force_excess", "stick_slip", "static_breakaways",
            "breakaway_force")  # fmt: skip
SPEC_ANGLE_RAD = 1e-3  # Liu & Chen 2023, sec. 1 and abstract
SPEC_POSITION_M = 1e-3
SLIDING_SPEED_M_S = 1e-3  # |plug speed| above this while engaged counts as sliding [m/s]
STEADY_FRACTION = 0.25  # steady sliding: |speed| within 25 % of the commanded |y_d_dot|
FLOOR_TOL_N = 0.1  # [controllers] bar: within 0.1 N of the floor / setpoint
STUCK_SPEED_M_S = 1e-3  # engaged and slower than this along the hole axis: stuck (sim/friction.BREAKAWAY_SPEED_M_S)
REST_SPEED_M_S = 1e-4  # a stuck plug slower than this is at rest: the creep bar of docs/contact.md [m/s]
SLIP_SPEED_M_S = 2e-3  # a stick ends in a slip only once the plug slides faster than this (hysteresis) [m/s]
CONTACT_WINDOW_S = 0.01  # the clearance hole's contact sequence: the highest state within this window [s]


def _stat(x: np.ndarray, with_mean: bool = False) -> dict:
    out: dict[str, float | None]
    if x.size == 0:
        out = {"rms": None, "max": None}
        if with_mean:
            out["mean"] = None
        return out
    out = {"rms": float(np.sqrt(np.mean(x**2))), "max": float(np.max(np.abs(x)))}
    if with_mean:
        out["mean"] = float(np.mean(x))
    return out


def _errors(T: dict, w: np.ndarray) -> dict:
    e = T["X_d"][w] - T["X"][w]
    ec = T["X_c"][w] - T["X"][w]  # NaN rows where the controller reports no X_c
    eF = T["F_yd"][w] - T["F_meas"][w]
    eFv = T["F_yd"][w] - T["F_virtual"][w]
    eFs = T["F_yd"][w] - T["F_meas_sensed"][w]
    engaged = T["engaged"][w] > 0.5
    full = engaged & (T["plug_depth"][w] >= FULL_ENGAGEMENT_DEPTH_M)
    # Steady sliding: moving, and within 25 % of the commanded speed (the floor assumes constant speed).
    v = T["plug_speed"][w]
    v_cmd = np.abs(T["X_d_dot"][w][:, 2])
    sliding = full & (np.abs(v) > SLIDING_SPEED_M_S) & (np.abs(np.abs(v) - v_cmd) < STEADY_FRACTION * v_cmd)
    static = full & (np.abs(v) <= SLIDING_SPEED_M_S) & (T["F_yd"][w] > 0)
    floor = T["F_yd"][w][sliding] - T["F_friction_target"][w][sliding]
    force = _stat(eF[engaged], True)
    sl = _stat(eF[sliding], True)
    force["sliding"] = sl | {
        "floor_n": float(np.mean(floor)) if floor.size else None,
        "excess_over_floor_n": float(np.mean(eF[sliding]) - np.mean(floor)) if floor.size else None,
        "samples": int(sliding.sum()),
    }
    force["static"] = _stat(eF[static], True) | {"samples": int(static.sum())}
    force["floor_n"] = force["sliding"]["floor_n"]
    return {
        "theta0_rad": _stat(e[:, 0]),
        "x_m": _stat(e[:, 1]),
        "y_m": _stat(e[:, 2]),
        "theta_t_rad": _stat(e[:, 3]),
        "x_c_m": _stat(ec[:, 1]),
        "y_c_m": _stat(ec[:, 2]),
        "force_n": force,
        # what the controller saw: the sensed wrist force ([sensors], docs/sensing.md); equal to force_n when ideal
        "force_sensed_n": _stat(eFs[engaged], True),
        # null when the controller reports no impedance gains (docs/controllers.md)
        "force_virtual_n": _stat(eFv[engaged], True) if np.isfinite(eFv).all() else _stat(np.zeros(0), True),
        "samples": int(w.sum()),
    }


def _stuck_runs(stuck: np.ndarray, speed: np.ndarray) -> list[tuple[int, int]]:
    """Intervals [start, end) of ``stuck`` rows; two are one if the plug never slid faster than ``SLIP_SPEED_M_S``
    between them (a crawl around the stuck threshold is one stick, not many)."""
    edges = np.flatnonzero(np.diff(stuck.astype(np.int8))) + 1
    bounds = np.r_[0, edges, stuck.size]
    runs = [(int(i), int(j)) for i, j in zip(bounds[:-1], bounds[1:]) if stuck[i]]
    merged: list[tuple[int, int]] = []
    for i, j in runs:
        if merged and np.max(np.abs(speed[merged[-1][1] : i])) <= SLIP_SPEED_M_S:
            merged[-1] = (merged[-1][0], j)
        else:
            merged.append((i, j))
    return merged


def stick_slip(T: dict, sc: Scenario) -> dict:
    """Breakaways and stick-slip events of a run (module docstring) from the recorded channels ``T``.

    Returns ``stick_slip_events`` (count), ``stick_slip_t_s`` (when each stick began [s]), ``breakaway_events``
    (count) and ``breakaways``: per breakaway ``t`` [s] (the first step of the slip), ``static_limit_n`` (the
    profile's static limit of that hold [N], None for a stick under sliding friction), ``force_at_rest_n`` (the
    largest F_meas along n while the plug was at rest in that stick, |v| <= 0.1 mm/s: a lower bound of the
    force it let go at [N]; None if it never rested) and ``force_moving_n`` (F_meas at the first step after
    that, the plug accelerating: an upper bound [N]).
    """
    t, depth = T["t"], T["plug_depth"]
    if t.size < 2:
        return {"stick_slip_events": 0, "stick_slip_t_s": [], "breakaway_events": 0, "breakaways": []}
    full = (T["engaged"] > 0.5) & (depth >= FULL_ENGAGEMENT_DEPTH_M)
    v = np.zeros_like(depth)
    v[1:] = np.diff(depth) / np.diff(t)  # the tip's speed into the hole, differenced as the fixture does [m/s]
    v[0] = v[1]  # no difference at the first step: not a stop
    stuck = full & (np.abs(v) < STUCK_SPEED_M_S)
    axes = np.array([s.axis for s in sc.stages], dtype=float)[T["stage"].astype(int)]
    v_d = np.einsum("ij,ij->i", T["X_d_dot"], axes)
    runs = _stuck_runs(stuck, v)
    sticks = [i for i, _ in runs if i > 0 and abs(v_d[i]) > SLIDING_SPEED_M_S]
    fr = sc.friction
    out: list[dict] = []
    for i, j in (r for r in runs if r[1] < t.size and full[r[1]]):  # a stuck run that ends in slip, not out
        limit = None
        if fr.get("kind") == "jump" and depth[:j].max() >= fr["jump_depth_m"]:
            limit = float(fr["jump_n"])
        elif fr.get("kind") == "extraction" and not out:
            limit = float(fr["static_n"])
        # The force the hold let go at lies between the largest F_meas at rest (no inertia: a lower bound) and
        # F_meas once the plug moves (it accelerates: an upper bound); the sampling resolves no more.
        rest = np.flatnonzero(np.abs(v[i:j]) <= REST_SPEED_M_S) + i
        k = int(rest[-1]) + 1 if rest.size else i
        out.append({
            "t": float(t[j]),
            "static_limit_n": limit,
            "force_at_rest_n": float(np.max(T["F_meas"][rest])) if rest.size else None,
            "force_moving_n": float(T["F_meas"][min(k, j)]),
        })  # fmt: skip
    return {
        "stick_slip_events": len(sticks),
        "stick_slip_t_s": [float(t[i]) for i in sticks],
        "breakaway_events": len(out),
        "breakaways": out,
    }


def _criteria(sc: Scenario, base: dict, excess: float | None, events: dict) -> tuple[dict[str, bool], str]:
    """Every success criterion (name -> met) and their description: ``base`` (status, target, force limit) and
    the scenario's ``[success]`` table."""
    crit, text = dict(base), []
    S = sc.success
    if "force_excess_n" in S:
        crit["force_excess"] = excess is not None and abs(excess) <= S["force_excess_n"]
        text.append(f"mean sliding e_F within {S['force_excess_n']} N of the floor")
    if "max_stick_slip_events" in S:
        crit["stick_slip"] = events["stick_slip_events"] <= S["max_stick_slip_events"]
        text.append(f"<= {S['max_stick_slip_events']} stick-slip events")
    static = [b for b in events["breakaways"] if b["static_limit_n"] is not None]
    if "static_breakaways" in S:
        crit["static_breakaways"] = len(static) == S["static_breakaways"]
        text.append(f"{S['static_breakaways']} breakaway(s) from a static hold")
    if "breakaway_tolerance" in S:
        tol = S["breakaway_tolerance"]
        crit["breakaway_force"] = all(
            (b["force_at_rest_n"] if b["force_at_rest_n"] is not None else b["force_moving_n"])
            <= (1 + tol) * b["static_limit_n"]
            and b["force_moving_n"] >= (1 - tol) * b["static_limit_n"]
            for b in static
        )
        text.append(f"each within {100 * S['breakaway_tolerance']:g} % of its static limit")
    return crit, "; ".join(text)


def compute_metrics(traj: Trajectory, scenario: Scenario) -> dict:
    """The metrics.json dictionary of a run (docs/metrics.md) from its trajectory and scenario."""
    sc = scenario
    T = _channels(traj)
    has_X_c = bool(traj.length) and bool(np.isfinite(T["X_c"]).all())
    status = traj.meta.get("status", "ok")
    t = T["t"]
    stages, spec_mask, contact_mask = _stages(T, sc, has_X_c)
    spec = _spec(T, spec_mask, has_X_c)
    errors = _errors(T, contact_mask)
    if not has_X_c:
        errors["x_c_m"] = errors["y_c_m"] = {"rms": None, "max": None}
    fs = errors["force_n"]
    spec["force_within_0p1_of_floor"] = _force_on_floor(fs)
    peak = float(np.nanmax(T["contact_norm"])) if t.size else 0.0
    place = _placement(T, sc)
    reached, target = _target(T, sc, spec_mask, has_X_c, place)
    events = stick_slip(T, sc)
    base = {"status": status == "ok", "target": reached, "force_limit": peak <= sc.force_limit_n}
    if place is not None:
        base["in_hole"] = place["in_hole"]
    criteria, extra = _criteria(sc, base, fs["sliding"]["excess_over_floor_n"], events)
    failed = [k for k in CRITERIA if k in criteria and not criteria[k]]
    meta = traj.meta
    return {
        "scenario": sc.name,
        "controller": meta.get("controller"),
        "seed": meta.get("seed"),
        "status": status,
        "message": meta.get("message", ""),
        "complete": status == "ok",
        "success": not failed,
        "success_criterion": f"{target}, peak contact force <= {sc.force_limit_n} N, no divergence"
        + (f"; {extra}" if extra else ""),
        "criteria_failed": failed,
        "final_depth_m": float(T["plug_depth"][-1]) if t.size else None,
        "placement": place,
        "errors": errors,
        "stages": stages,
        "spec": spec,
        "peak_contact_force_n": peak,
        "peak_resisting_force_n": float(np.nanmax(np.abs(T["F_resist"]))) if t.size else 0.0,
        **_torques_and_momentum(T),
        **events,
        "contact_states": _contact_states(T),
        "contact_sequence": _contact_sequence(T),
        "wall_time_s": meta.get("wall_time_s"),
        "events": [{"t": t_, "level": lv, "text": tx} for t_, lv, tx in traj.events],
        "sensing": {
            "sensors": sc.sensing.sensors.preset,
            "actuators": sc.sensing.actuators.preset,
            "ideal": bool(sc.sensing.sensors.ideal),
        },  # fmt: skip
        "provenance": meta.get("provenance"),
    }


def _channels(traj: Trajectory) -> dict:
    """The recorded channels; ``X_c`` is the testbed's compliant reference (core/compliance.py), ``X_c_own`` the
    controller's reported one (NaN if it reports none)."""
    T = {k: traj[k] for k in traj}
    n = traj.length
    own = traj.controller("X_c")
    T["X_c_own"] = own if own is not None and own.shape == (n, 4) else np.full((n, 4), np.nan)
    return T


def _placement(T: dict, sc: Scenario) -> dict | None:
    """Where the plug ends against the hole (sim/hole.py: "in the hole" is below the mouth, between the walls,
    within the tilt limit; anywhere else below the mouth plane is beside it): None without a contact stage.

    ``in_hole``, the criterion: an insertion ends with the tip in the hole and was never beside it; an extraction
    was never beside it (its plug leaves through the mouth)."""
    if not any(s.contact for s in sc.stages) or not T["t"].size:
        return None
    inside = T["in_hole"] > 0.5
    beside = (T["plug_depth"] > 0.0) & ~inside
    dt = float(T["t"][1] - T["t"][0]) if T["t"].size > 1 else 0.0
    end_in = bool(inside[-1])
    ok = not beside.any() and (end_in or sc.variant == "extraction")
    return {
        "in_hole": ok,
        "in_hole_at_end": end_in,
        "beside_hole_s": float(beside.sum() * dt),
        "final_lateral_m": float(T["plug_lateral"][-1]),
        "final_tilt_rad": float(T["plug_tilt"][-1]),
    }


def _stages(T: dict, sc: Scenario, has_X_c: bool) -> tuple[list[dict], np.ndarray, np.ndarray]:
    """Per stage: its errors outside its settle window; and the masks of the spec (all settled rows) and of the
    contact stages (the paper's comparison window)."""
    t = T["t"]
    stages = []
    spec_mask = np.zeros(t.size, dtype=bool)
    contact_mask = np.zeros(t.size, dtype=bool)
    for i, s in enumerate(sc.stages):
        in_stage = T["stage"] == i
        settled = in_stage & (t >= s.t_start + s.settle_s)
        spec_mask |= settled
        if s.contact:
            contact_mask |= settled
        errors = _errors(T, settled)
        if not has_X_c:
            errors["x_c_m"] = errors["y_c_m"] = {"rms": None, "max": None}
        stages.append({"name": s.name, "t_start": s.t_start, "t_end": s.t_end, "settle_s": s.settle_s,
                       "impedance": s.impedance, "errors": errors})  # fmt: skip
    return stages, spec_mask, contact_mask


def _spec(T: dict, spec_mask: np.ndarray, has_X_c: bool) -> dict:
    """The paper's accuracy (Liu & Chen 2023, sec. 1): max |X_c - X| outside settle windows against the tolerances,
    X_c the testbed's compliant reference (core/compliance.py); beside it max |X_d - X| over the same rows, and
    how far the controller's own X_c is from the testbed's."""
    ec = (T["X_c"] - T["X"])[spec_mask]
    max_abs = np.abs(ec).max(axis=0) if ec.size and has_X_c else np.full(4, np.nan)
    e_d = np.abs((T["X_d"] - T["X"])[spec_mask]).max(axis=0) if ec.size else np.full(4, np.nan)
    t = T["t"][spec_mask]
    spec: dict = {
        "against": "the testbed's X_c (Liu & Chen 2023, eq. 6-7 with the controller's declared gains and the sensed "
        "force; X_d where none are declared or impedance is off); outside settle windows",
        "angle_tolerance_rad": SPEC_ANGLE_RAD,
        "position_tolerance_m": SPEC_POSITION_M,
        "max_abs": _pose_dict(max_abs),
        "over_s": [float(t[0]), float(t[-1])] if t.size else None,
        "max_abs_against_X_d": _pose_dict(e_d),
        "controller_X_c": _own_X_c(T, spec_mask),
    }
    spec["met"] = bool(
        ec.size
        and max_abs[0] < SPEC_ANGLE_RAD
        and max_abs[3] < SPEC_ANGLE_RAD
        and max_abs[1] < SPEC_POSITION_M
        and max_abs[2] < SPEC_POSITION_M
    )
    return spec


def _pose_dict(v: np.ndarray) -> dict:
    return {"theta0_rad": float(v[0]), "x_m": float(v[1]), "y_m": float(v[2]), "theta_t_rad": float(v[3])}


#: the controller's own X_c agrees with the testbed's when within this of it, per coordinate [rad or m]
OWN_X_C_TOL = 1e-6


def _own_X_c(T: dict, mask: np.ndarray) -> dict | None:
    """The largest |X_c (the controller's) - X_c (the testbed's)| over the spec's rows, and whether they agree
    (within :data:`OWN_X_C_TOL`); None when the controller reports no X_c."""
    own = T["X_c_own"][mask]
    if not own.size or not np.isfinite(own).all():
        return None
    d = np.abs(own - T["X_c"][mask]).max(axis=0)
    return {"max_abs_difference": _pose_dict(d), "agrees": bool(np.all(d <= OWN_X_C_TOL))}


def _force_on_floor(fs: dict) -> bool | None:
    """Sliding e_F within FLOOR_TOL_N of its floor and static e_F within it of 0 (None: neither happened)."""
    force_ok = None
    if fs["sliding"]["samples"]:
        force_ok = abs(fs["sliding"]["excess_over_floor_n"]) <= FLOOR_TOL_N
    if fs["static"]["samples"]:
        force_ok = (force_ok is not False) and abs(fs["static"]["mean"]) <= FLOOR_TOL_N
    return force_ok


def _target(T: dict, sc: Scenario, spec_mask: np.ndarray, has_X_c: bool, place: dict | None) -> tuple[bool, str]:
    """Whether the run reached its target, and the target in words: an insertion's depth counts only with the tip
    in the hole (``place``, :func:`_placement`)."""
    t, depth = T["t"], T["plug_depth"]
    if not any(s.contact for s in sc.stages):
        # No contact stage: the tracking spec, against X_d where the controller reports no X_c.
        e_track = (T["X_c"] if has_X_c else T["X_d"]) - T["X"]
        worst = np.abs(e_track[spec_mask]).max(axis=0) if spec_mask.any() else np.full(4, np.inf)
        reached = bool(
            worst[0] < SPEC_ANGLE_RAD and worst[3] < SPEC_ANGLE_RAD and max(worst[1], worst[2]) < SPEC_POSITION_M
        )
        return reached, "no contact stage: tracking spec met"
    if sc.variant == "extraction":
        return bool(t.size and depth[-1] < 0.0), "the plug left the hole through its mouth"
    final_target = -float(sc.stages[-1].X_d.points[-1][3]) if sc.stages[-1].X_d.kind == "points" else 0.0
    in_hole = place is not None and place["in_hole_at_end"]
    reached = bool(t.size and in_hole and depth[-1] >= final_target - SPEC_POSITION_M)
    return reached, f"tip in the hole at depth >= {final_target - SPEC_POSITION_M:.4f} m"


def _torques_and_momentum(T: dict) -> dict:
    """The largest applied torques and the largest change of the system's linear momentum (its conservation)."""
    t = T["t"]
    mom = np.linalg.norm(T["momentum"], axis=1) if t.size else np.zeros(1)
    return {
        "max_abs_torque_nm": float(np.nanmax(np.abs(T["tau"]))) if t.size else 0.0,
        "max_abs_torque_per_joint_nm": np.nanmax(np.abs(T["tau"]), axis=0).tolist() if t.size else [],
        "linear_momentum_drift": float(np.nanmax(mom)) if t.size else 0.0,
    }


def _contact_states(T: dict) -> dict | None:
    """The clearance hole (docs/jamming.md): the share of steps in each contact state; None in the pad hole."""
    if "contact_state" not in T or not T["t"].size:
        return None
    cs = T["contact_state"]
    return {name: float(np.mean(cs == i)) for i, name in enumerate(CONTACT_STATES)}


def contact_sequence(t: np.ndarray, cs: np.ndarray, window_s: float = CONTACT_WINDOW_S) -> list[list]:
    """The clearance hole's contact states in the order they came, ``[[t_start [s], name], ...]``, of the states
    through a running maximum over ``window_s`` (centred): a plug that touches a wall on and off within a few
    steps (it chatters) is in one-point contact for that while, and a two-point touch of a step or two shows as
    two-point contact. The raw per-step channel is ``contact_state``."""
    if t.size == 0:
        return []
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    half = max(int(round(0.5 * window_s / dt)), 0)
    padded = np.r_[np.zeros(half, dtype=cs.dtype), cs, np.zeros(half, dtype=cs.dtype)]
    held = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1).max(axis=1)
    starts = np.r_[0, np.flatnonzero(np.diff(held)) + 1]
    return [[round(float(t[i]), 6), CONTACT_STATES[int(held[i])]] for i in starts]


def _contact_sequence(T: dict) -> list[list] | None:
    """The clearance hole: :func:`contact_sequence` of the per-step ``contact_state``; None in the pad hole."""
    if "contact_state" not in T or not T["t"].size:
        return None
    return contact_sequence(T["t"], T["contact_state"].astype(int))
