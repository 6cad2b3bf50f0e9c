"""The spatial hole's friction by contact, measured with the ideal test servo (rigs/spatial_calibrate.py)."""

import math

import pytest

from spacerobot_mj.rigs import spatial_calibrate as C

KINETIC_REL_TOL = 0.02  # the bar: each resistance within 2 %
STATIC_REL_TOL = 0.02  # the bar: breakaway within 2 % of the static limit
OUT_ABS_TOL_N = 0.05  # a target of 0 N (plug out) has no relative tolerance
RIPPLE_MAX_N = 0.1  # the planar bar (docs/contact.md)
CREEP_MAX_MM_S = 0.001  # [mm/s] noslip holds: 0.000 measured, 0.03 without it (the planar bar, 0.1, would not see it)
ENTRY_PEAK_MAX_N = 25.0  # the planar bar: aligned entry at 10 mm/s
DT_REL_TOL = 0.01  # the figures at dt 0.5 and 1 ms agree within 1 %
DT_ABS_FLOOR = {"ripple_std_n": 0.01, "creep_mm_s": 0.005}  # noise-level figures compared absolutely
DTS = ("0.0005", "0.001")


@pytest.fixture(scope="module")
def cal():
    return C.calibrate_spatial(C.CASES, tuple(float(d) for d in DTS))


@pytest.mark.slow
@pytest.mark.parametrize("dt", DTS)
def test_the_four_resistances_within_two_percent(cal, dt):
    """9.5 N kinetic (5.1, 5.2 before the friction jump), 19.5 N after it (kinetic and static), 18.5 N static
    breakaway then 9.5 + 100 s N (5.3), the plug out at 0 N."""
    r = cal["per_dt"][dt]
    names = [s["name"] for s in r["segments"]]
    assert names == ["5.1 kinetic", "5.2 kinetic", "5.2 jump kinetic", "5.3 kinetic 9.5+100s", "5.3 out"]
    for s in r["segments"]:
        if s["target_n"] == 0.0:
            assert abs(s["measured_n"]) <= OUT_ABS_TOL_N, s
        else:
            assert abs(s["measured_n"] / s["target_n"] - 1) <= KINETIC_REL_TOL, s
        assert s["ripple_std_n"] <= RIPPLE_MAX_N, s
    targets = {s["name"]: s["target_n"] for s in r["segments"]}
    assert targets["5.1 kinetic"] == targets["5.2 kinetic"] == 9.5 and targets["5.2 jump kinetic"] == 19.5
    assert 11.0 < targets["5.3 kinetic 9.5+100s"] < 11.7  # 9.5 + 100 s over s = 3..34 mm
    assert sorted(s["target_n"] for s in r["static"]) == [18.5, 19.5]
    for s in r["static"]:
        assert abs(s["breakaway_n"] / s["target_n"] - 1) <= STATIC_REL_TOL, s
        assert s["creep_mm_s"] <= CREEP_MAX_MM_S, s
    assert r["entry_peak_n"] <= ENTRY_PEAK_MAX_N
    assert not C.bar_failures(r)


@pytest.mark.slow
def test_dt_agreement(cal):
    a, b = cal["per_dt"]["0.0005"], cal["per_dt"]["0.001"]
    assert math.isclose(a["entry_peak_n"], b["entry_peak_n"], rel_tol=DT_REL_TOL)
    for key in ("segments", "static"):
        for sa, sb in zip(a[key], b[key]):
            for f, va in sa.items():
                if f != "name":
                    assert math.isclose(va, sb[f], rel_tol=DT_REL_TOL, abs_tol=DT_ABS_FLOOR.get(f, 1e-9)), (sa, sb)


def test_the_fixture_index_needs_the_clamps():
    """The rigid-pad variant has no clamps: the fixture's index says so, listing the actuators there are."""
    from spacerobot_mj.sim.mjcf import ModelNameError
    from spacerobot_mj.sim.spatial_friction import SpatialFixtureIndex
    from spacerobot_mj.sim.spatial_model import load_spatial_model

    rigid, _ = load_spatial_model("insertion", rigid_pads=True)
    with pytest.raises(ModelNameError, match="tau0_x"):
        SpatialFixtureIndex.build(rigid)
