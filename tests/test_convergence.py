"""Timestep convergence (issue contact-honesty, item 3): the bar's tolerance rule, and 5.3's plug-out transient at
physics dt 1 ms and 0.5 ms (control 1 ms). Before the clamps closed over the nose these maxima moved 14-22 %
(docs/contact.md, "Timestep convergence"); an abrupt clamp release brings that back (8.8 %)."""

import pytest

from spacerobot_mj.rigs.convergence import compare, run_at, tolerance, unit

CUT_S = 13.2  # [s] 5.3 to just past the plug out (12.92 s): the transient and every contact event, 82 % of the run
TRANSIENT_REL = 0.01  # the plug-out maxima within 1 % of themselves: stricter than the bar, whose 1e-5 m / rad
# floor is above this transient's dt sensitivity before the fix (2e-6 m, 1e-5 rad); they move 0.25 % / 0.18 % now


def test_tolerance_rule():
    assert unit("errors.x_m.max") == "m" and unit("spec.max_abs.theta_t_rad") == "rad"
    assert unit("errors.force_n.sliding.excess_over_floor_n") == "N" and unit("max_abs_torque_per_joint_nm[3]") == "N·m"
    assert unit("stages[2].errors.force_n.sliding.samples") == "count" and unit("stick_slip_events") == "count"
    assert unit("breakaways[0].t") == "s" and unit("stick_slip_t_s[0]") == "s"
    assert tolerance("errors.x_m.max", 5e-4, 1e-3) == 1e-5  # 1 % of the 1e-3 m spec where 1 % of it is smaller
    assert tolerance("errors.x_m.max", 0.1, 1e-3) == pytest.approx(1e-3)  # 1 % of itself
    assert tolerance("errors.force_n.mean", 0.1, 1e-3) == 5e-3 and tolerance("breakaway_events", 2, 1e-3) == 0
    a = {"errors": {"x_m": {"max": 1e-4}}, "breakaway_events": 1, "success": True, "wall_time_s": 1.0}
    b = {"errors": {"x_m": {"max": 1.2e-4}}, "breakaway_events": 2, "success": True, "wall_time_s": 9.0}
    rows = {r["path"]: r["ok"] for r in compare(a, b, 1e-3)}
    assert rows == {"errors.x_m.max": False, "breakaway_events": False, "success": True}  # wall time is no metric


@pytest.mark.slow
def test_extraction_plug_out_transient_converges_in_dt():
    a, b = (run_at("extraction", dt, duration_s=CUT_S) for dt in (0.001, 0.0005))
    assert a["status"] == b["status"] == "ok" and a["breakaway_events"] == 2  # the hold, the 11 s re-slip
    extract = [s for s in a["stages"] if s["name"] == "extract"][0]["errors"], [
        s for s in b["stages"] if s["name"] == "extract"][0]["errors"]  # fmt: skip
    for key in ("x_m", "theta_t_rad"):
        x, y = extract[0][key]["max"], extract[1][key]["max"]
        assert abs(y - x) <= TRANSIENT_REL * abs(x), (key, x, y)
    missed = [r for r in compare(a, b, 0.001) if not r["ok"]]
    assert not missed, missed
