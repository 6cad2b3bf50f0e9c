"""The spatial robot's verdicts (core/spatial_metrics.py, docs/metrics.md "The spatial robot"), each on hand-built
channels with a known answer: a perfect run of the scenario (the tip on X_d, sliding on its floor, no error, no drift)
and one fault at a time."""

import numpy as np
import pytest

from spacerobot_mj.core.reference import ReferenceGenerator
from spacerobot_mj.core.scenario import load_scenario
from spacerobot_mj.core.spatial_metrics import compute_spatial_metrics

DT = 1e-3  # [s] the hand-built runs' control period
FLOOR_N = 0.5  # [N] F_yd - F_friction of the perfect runs: e_F on its floor
META = {"scenario": "built", "model": "spatial_robot", "controller": "built", "seed": 0, "status": "ok", "message": ""}


def _base(sc):
    n = round(sc.duration_s / DT) + 1
    t = np.arange(n) * DT
    s0 = sc.stages[0]
    ref = ReferenceGenerator(sc, np.array(s0.X_d.to if s0.X_d.kind == "quintic" else s0.X_d.points[0][1:])).table(t)
    A = {"t": t, "stage": ref.stage.astype(float), "X_d": ref.X_d.copy(), "F_yd": ref.F_yd.copy()}
    for k in ("e_position", "e_orientation", "e_attitude", "e_position_d", "momentum", "p_c", "p_d"):
        A[k] = np.zeros((n, 3))
    A["tau"] = np.zeros((n, 9))
    A["contact_norm"] = np.zeros(n)
    contact = np.isin(ref.stage.astype(int), [i for i, s in enumerate(sc.stages) if s.contact])
    return A, ref, contact


def _fill(A, contact, depth):
    """The fixture channels of a tip at ``depth``: engaged below the nose's 12.2 mm, its speed the depth's rate,
    the friction target F_yd - 0.5 N in the contact stages and the wrist bearing it (e_F on the floor)."""
    A["plug_depth"] = depth
    A["tip_radial"] = np.zeros_like(depth)  # the tip on the hole's axis
    A["plug_speed"] = np.r_[0.0, np.diff(depth)] / DT
    A["engaged"] = (depth >= 0.0122).astype(float)
    A["F_friction_target"] = np.where(contact & (A["engaged"] > 0), A["F_yd"] - FLOOR_N, 0.0)
    A["F_meas"] = A["F_friction_target"].copy()


def insertion(speed=None):
    """A perfect 5.1 run of the spatial robot; ``speed(v)`` may change the tip's speed into the hole per row (the
    depth integrates it)."""
    sc = load_scenario("spatial_insertion_constant_friction")
    A, ref, contact = _base(sc)
    v = np.r_[0.0, np.diff(-ref.X_d[:, 2])] / DT
    if speed is not None:
        v = speed(v.copy())
    _fill(A, contact, -ref.X_d[0, 2] + np.cumsum(v) * DT)
    return A, sc, []


def extraction(rest_n=18.5, moving_n=18.5):
    """A perfect 5.3 run: the plug rests 50 mm deep until the pull moves off at 11 s (the wrist bearing F_yd up to
    ``rest_n``, ``moving_n`` on the first step of the slip), then follows X_d out; the fixture's events."""
    sc = load_scenario("spatial_extraction")
    A, ref, contact = _base(sc)
    y = ref.X_d[:, 2]
    depth = np.where(A["t"] < 11.0, 0.05, 0.05 - (y - 0.05))
    _fill(A, contact, depth)
    held = (A["t"] < 11.0) & contact
    A["F_meas"][held] = np.minimum(A["F_yd"][held], rest_n)
    k = int(np.argmax(np.abs(A["plug_speed"]) > 1e-3))
    A["F_meas"][k] = moving_n
    t_out = float(A["t"][int(np.argmax(depth < 0.0))])
    events = [(float(A["t"][k]), "INFO", "breakaway"), (t_out, "INFO", "plug out")]
    return A, sc, events


def verdict(A, sc, events, **meta):
    return compute_spatial_metrics(A, sc, events, {**META, **meta})


def test_a_perfect_run_succeeds_and_meets_the_spec():
    m = verdict(*insertion())
    assert m["success"] and m["criteria_failed"] == [] and m["spec"]["met"] is True
    assert m["force_excess_over_floor_n"] == pytest.approx(0.0, abs=1e-12) and m["stick_slip_events"] == 0
    m = verdict(*extraction())
    assert m["success"] and m["criteria_failed"] == [] and m["static_breakaways"] == 1


@pytest.mark.parametrize(("drift", "ok"), [(0.5e-9, True), (2e-9, False)])
def test_the_momentum_bar_is_1e_9_in_contact(drift, ok):
    """The free-floating system has no external force: a drift of its linear momentum in contact beyond 1e-9 kg m/s
    is the simulation's error, and the run fails ``momentum``."""
    A, sc, ev = insertion()
    A["momentum"][12000:12100, 1] = drift  # in the insert stage
    m = verdict(A, sc, ev)
    assert m["linear_momentum_drift_in_contact"] == pytest.approx(drift)
    assert m["criteria_failed"] == ([] if ok else ["momentum"])


@pytest.mark.parametrize("key", ["e_position", "e_orientation", "e_attitude"])
def test_the_spec_holds_on_every_error_and_axis(key):
    """Liu & Chen 2023, sec. 1 on every axis: 1e-3 m of position, 1e-3 rad of orientation and of the carrier's
    attitude; one settled row 1.1e-3 off on one axis misses the spec, 0.9e-3 does not."""
    for axis in range(3):
        A, sc, ev = insertion()
        A[key][12000, axis] = 0.9e-3
        assert verdict(A, sc, ev)["spec"]["met"] is True
        A[key][12000, axis] = 1.1e-3
        m = verdict(A, sc, ev)
        name = {"e_position": "position_m", "e_orientation": "orientation_rad", "e_attitude": "attitude_rad"}[key]
        assert m["spec"]["met"] is False and m["spec"]["max_abs"][name][axis] == 1.1e-3
        assert m["success"]  # the spec is reported apart from success


def test_the_spec_leaves_out_the_settle_windows_and_nothing_else():
    """The insert stage settles for 1 s from 10 s: 5 mm off in its last settling row is not judged, 1.1 mm off on the
    first row after it is."""
    A, sc, ev = insertion()
    insert = sc.stages[2]
    k = round((insert.t_start + insert.settle_s) / DT)
    A["e_position"][k - 1, 2] = 5e-3
    assert verdict(A, sc, ev)["spec"]["met"] is True
    A["e_position"][k, 2] = 1.1e-3
    m = verdict(A, sc, ev)
    assert m["spec"]["met"] is False and m["spec"]["max_abs"]["position_m"][2] == pytest.approx(1.1e-3)


@pytest.mark.parametrize(("short_m", "ok"), [(0.9e-3, True), (1.1e-3, False)])
def test_an_insertion_reaches_its_depth_within_a_millimetre(short_m, ok):
    A, sc, ev = insertion()
    A["plug_depth"][-1] = 0.05 - short_m
    assert ("target" not in verdict(A, sc, ev)["criteria_failed"]) is ok


@pytest.mark.parametrize(("peak", "ok"), [(50.0, True), (50.001, False)])
def test_the_force_limit_is_the_peak_contact_force_at_most(peak, ok):
    A, sc, ev = insertion()
    A["contact_norm"][12000] = peak
    m = verdict(A, sc, ev)
    assert m["peak_contact_force_n"] == peak and m["criteria_failed"] == ([] if ok else ["force_limit"])


@pytest.mark.parametrize("excess", [0.05, -0.05, 0.2])
def test_the_excess_over_the_floor_is_signed_and_bounded_both_ways(excess):
    """mean(e_F - floor) over the steady sliding rows, with its sign: 0.05 N above or below the floor passes the
    0.1 N bar, 0.2 N does not."""
    A, sc, ev = insertion()
    A["F_meas"] = np.where(A["F_friction_target"] > 0, A["F_meas"] - excess, A["F_meas"])
    m = verdict(A, sc, ev)
    assert m["force_excess_over_floor_n"] == pytest.approx(excess, abs=1e-12)
    assert m["criteria_failed"] == ([] if abs(excess) <= 0.1 else ["force_excess"])


def test_a_run_that_never_slid_cannot_claim_the_floor():
    """No steady sliding row (the plug held fast where it entered): there is no excess to judge, and force_excess is
    missed."""
    A, sc, ev = insertion()
    A["plug_speed"][:] = 0.0
    m = verdict(A, sc, ev)
    assert m["force_excess_over_floor_n"] is None and "force_excess" in m["criteria_failed"]


def _stop(rows, speed_in_stick):
    def f(v):
        v[rows] = speed_in_stick
        return v

    return f


def test_a_crawl_while_x_d_moves_is_one_stick_slip_event():
    """0.5 and 1.5 mm/s alternating for 60 ms while X_d moves at 10 mm/s, never above 2 mm/s: one stick, not 30."""
    rows = slice(12000, 12060)
    A, sc, ev = insertion(_stop(rows, np.tile([0.5e-3, 1.5e-3], 30)))
    m = verdict(A, sc, ev)
    assert m["stick_slip_events"] == 1 and m["criteria_failed"] == ["stick_slip"]


def test_a_stop_while_x_d_holds_is_no_stick_slip_event():
    """The plug that stops because X_d stops (50 ms, then both go on 0.5 mm later) did what it was told."""
    rows = slice(12000, 12050)
    A, sc, ev = insertion(_stop(rows, 0.0))
    y = A["X_d"][:, 2]
    A["X_d"][12000:, 2] = np.r_[np.full(50, y[11999]), y[12000:-50]]
    m = verdict(A, sc, ev)
    assert m["stick_slip_events"] == 0 and m["criteria_failed"] == []


@pytest.mark.parametrize(("rest_n", "moving_n", "ok"), [(18.5, 18.5, True), (18.8, 18.8, True), (19.0, 19.0, False),
                                                        (16.0, 16.0, False)])  # fmt: skip
def test_the_static_breakaway_lets_go_at_its_limit_within_the_tolerance(rest_n, moving_n, ok):
    """5.3's 18.5 N hold within 2 % (18.13..18.87 N): held to 19 N, or let go at 16 N, it fails breakaway_force."""
    m = verdict(*extraction(rest_n, moving_n))
    (b,) = m["breakaways"]
    assert b["static_limit_n"] == 18.5 and b["force_at_rest_n"] == pytest.approx(rest_n)
    assert b["force_moving_n"] == pytest.approx(moving_n)
    assert m["criteria_failed"] == ([] if ok else ["breakaway_force"])


def test_only_the_first_breakaway_of_an_extraction_is_from_its_static_hold():
    """Once broken away the friction is kinetic: a second breakaway on the way out has no static limit and does not
    count against ``static_breakaways = 1``."""
    A, sc, ev = extraction()
    k = round(12.5 / DT)
    A["plug_speed"][k - 20 : k] = 0.0  # stuck for 20 ms on the way out, then slipping on
    ev = sorted([*ev, (float(A["t"][k]), "INFO", "breakaway")])
    m = verdict(A, sc, ev)
    assert [b["static_limit_n"] for b in m["breakaways"]] == [18.5, None] and m["static_breakaways"] == 1
    assert "static_breakaways" not in m["criteria_failed"]


def test_a_plug_that_sticks_until_the_end_while_x_d_moves_is_a_stick_slip_event():
    """Counted as planar (docs/metrics.md): a plug that jams at 40 mm at 14 s while X_d moves on, and stays stuck to
    the end of the run, stuck once while told to move: one stick-slip event (core.metrics.stick_slip counts it)."""

    def jam(v):
        v[round(14.0 / DT) :] = 0.0
        return v

    m = verdict(*insertion(jam))
    assert "target" in m["criteria_failed"]
    assert m["stick_slip_events"] == 1 and "stick_slip" in m["criteria_failed"]


def test_a_tip_driven_down_beside_the_hole_is_not_in_it():
    """The spatial Drifter: the tip reaches the target depth along the hole's axis, but 5 cm off it (outside the
    16 mm bore) for a second while below the mouth's plane: target depth met, in_hole failed, not a success. The
    same run 5 mm off the axis (inside the bore) is in the hole."""
    from spacerobot_mj.core.spatial_metrics import BORE_RADIUS_M

    A, sc, ev = insertion()
    below = A["plug_depth"] > 0.0
    k = int(np.argmax(below))
    A["tip_radial"][k : k + round(1.0 / DT)] = 0.05
    m = verdict(A, sc, ev)
    assert "target" not in m["criteria_failed"] and "in_hole" in m["criteria_failed"] and not m["success"]
    assert m["placement"]["beside_hole_s"] == pytest.approx(1.0, abs=2 * DT)
    A["tip_radial"][below] = 0.005
    m = verdict(A, sc, ev)
    assert m["success"] and m["placement"]["in_hole"] and m["placement"]["tip_from_axis_max_m"] < BORE_RADIUS_M


def test_the_sliding_floor_is_judged_only_while_the_pads_are_engaged():
    """As planar: rows deep enough but with the pads not engaged (the fixture says so) are not sliding rows, so 4.5 N
    of force error there does not count against the floor."""
    A, sc, ev = insertion()
    deep = np.flatnonzero(A["plug_depth"] >= 0.016)
    off = deep[len(deep) // 2 :]
    A["engaged"][off] = 0.0
    A["F_meas"][off] = A["F_yd"][off] - 5.0
    m = verdict(A, sc, ev)
    assert "force_excess" not in m["criteria_failed"] and abs(m["force_excess_over_floor_n"]) < 1e-9


@pytest.mark.parametrize(("short_mm", "events"), [(0.5, 0), (2.0, 1)])
def test_a_stop_at_the_target_depth_is_the_task_s_end_not_a_stick(short_mm, events):
    """The tip stops while X_d moves on: within 1 mm of an insertion's target depth (spatial 5.2 meets the bore's
    floor there) that is no stick-slip event; 2 mm short of it, it is one (and the target is missed)."""

    def stop(v):
        depth = np.cumsum(v) * DT
        k = int(np.argmax(depth >= depth[-1] - short_mm * 1e-3))
        v[k:] = 0.0
        return v

    A, sc, ev = insertion(stop)
    m = verdict(A, sc, ev)
    assert m["stick_slip_events"] == events
    assert ("stick_slip" in m["criteria_failed"]) == bool(events) and ("target" in m["criteria_failed"]) == bool(events)
