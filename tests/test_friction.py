"""Friction fixture ground truth: the calibration bar, profile parsing, events, momentum.

Until the XML diff of REPORT.md is applied, PROPOSED_PAD_EDIT applies it through MjSpec
(afterwards it is a no-op and can go).
"""
import math

import pytest

try:
    from spacerobot_mj.sim import calibrate as C
    from spacerobot_mj.sim.friction import FrictionProfile
    from spacerobot_mj.sim import momentum as MOM
except ImportError:  # scratch layout
    import calibrate as C
    import momentum as MOM
    from friction import FrictionProfile

KINETIC_REL_TOL = 0.02  # the bar: kinetic friction within +-2 % of target
OUT_ABS_TOL_N = 0.05  # a target of 0 N (plug out) has no relative tolerance
RIPPLE_MAX_N = 0.1  # the bar: ripple std <= 0.1 N
STATIC_REL_TOL = 0.02  # the bar: breakaway within +-2 % of the static limit
CREEP_MAX_MM_S = 0.1  # the bar: creep under the 90 % hold <= 0.1 mm/s
ENTRY_PEAK_MAX_N = 25.0  # the bar: aligned entry at 0.01 m/s
DT_REL_TOL = 0.01  # the bar: the figures at dt 0.5 and 1 ms agree within 1 %
DT_ABS_FLOOR = {"ripple_std_n": 0.01, "creep_mm_s": 0.005}  # noise-level figures compared absolutely
SIGN_CHECK_ABS_N = 2e-3  # servo vs contact sensor at "constant" speed: m*a of the servo settling (0.9 mN seen)
MOMENTUM_MAX = 1e-9  # [kg m/s] the bar for total linear momentum while the plug slides

PAD_SOLIMP = [0.95, 0.99, 0.0002, 0.5, 2.0]  # REPORT.md: pad contact width 0.2 mm


def PROPOSED_PAD_EDIT(spec):
    for n in ("pad_left", "pad_right"):
        spec.geom(n).solimp = PAD_SOLIMP


@pytest.fixture(scope="module")
def cal(tmp_path_factory):
    return C.calibrate(C.CASES, (0.0005, 0.001), tmp_path_factory.mktemp("cal"), plot=False,
                       spec_edit=PROPOSED_PAD_EDIT)


def test_json_shape(cal):
    assert set(cal) == {"segments", "static", "entry_peak_n", "per_dt"}
    assert set(cal["per_dt"]) == {"0.0005", "0.001"}
    assert all(set(s) == {"name", "target_n", "measured_n", "ripple_std_n"} for s in cal["segments"])
    assert all(set(s) == {"name", "target_n", "breakaway_n", "creep_mm_s"} for s in cal["static"])


@pytest.mark.parametrize("dt", ["0.0005", "0.001"])
def test_bar(cal, dt):
    r = cal["per_dt"][dt]
    for s in r["segments"]:
        if s["target_n"] == 0.0:
            assert abs(s["measured_n"]) <= OUT_ABS_TOL_N, s
        else:
            assert abs(s["measured_n"] / s["target_n"] - 1) <= KINETIC_REL_TOL, s
        assert s["ripple_std_n"] <= RIPPLE_MAX_N, s
    targets = sorted(s["target_n"] for s in r["static"])
    assert targets == [18.5, 19.5]
    for s in r["static"]:
        assert abs(s["breakaway_n"] / s["target_n"] - 1) <= STATIC_REL_TOL, s
        assert s["creep_mm_s"] <= CREEP_MAX_MM_S, s
    assert r["entry_peak_n"] <= ENTRY_PEAK_MAX_N


def test_dt_agreement(cal):
    a, b = cal["per_dt"]["0.0005"], cal["per_dt"]["0.001"]
    assert math.isclose(a["entry_peak_n"], b["entry_peak_n"], rel_tol=DT_REL_TOL)
    for key in ("segments", "static"):
        for sa, sb in zip(a[key], b[key]):
            for f, va in sa.items():
                if f == "name":
                    continue
                assert math.isclose(va, sb[f], rel_tol=DT_REL_TOL, abs_tol=DT_ABS_FLOOR.get(f, 1e-9)), (sa, sb)


def test_events_and_sign():
    segs, stat, entry, rows = C._run_case(C.CASES[1], 0.001, PROPOSED_PAD_EDIT)
    events = [e for r in rows if r[6] != "settle" for e in r[7]]  # the fixture is reset after settling
    assert events[:3] == ["first contact", "jam", "breakaway"]
    segs, stat, entry, rows_out = C._run_case(C.CASES[2], 0.001, PROPOSED_PAD_EDIT)
    assert [e for r in rows_out if r[6] != "settle" for e in r[7]] == ["first contact", "breakaway", "plug out"]
    # contact sensor: force ON the plug, + out of the hole: equals the servo's push going in,
    # and minus its pull going out (both at constant speed)
    ins = [r for r in rows if r[6] == "in" and 0.02 < r[1] < 0.038]
    out = [r for r in rows_out if r[6] == "out" and 0.02 < r[1] < 0.04]
    assert all(abs(r[3] - r[2]) < SIGN_CHECK_ABS_N and r[3] > 0 for r in ins)
    assert all(abs(r[3] - r[2]) < SIGN_CHECK_ABS_N and r[3] < 0 for r in out)


def test_profile_from_dict_strict():
    p = FrictionProfile.from_dict({"kind": "jam", "jam_n": 19.5})
    assert p.kind == "jam" and p.jam_n == 19.5 and p.kinetic_n == 9.5
    with pytest.raises(ValueError, match="valid keys: kind, kinetic_n"):
        FrictionProfile.from_dict({"kind": "jam", "jam_force": 1})
    with pytest.raises(ValueError, match="valid: none, constant, jam, extraction"):
        FrictionProfile.from_dict({"kind": "sticky"})


def test_momentum_conserved_while_sliding():
    """Free-floating robot, plug sliding 10 mm in the pads at 10 mm/s against 9.5 N, RK4 1 ms."""
    p_slide, p_settle, travel, _ = MOM.slide_momentum(dt=0.001, T=1.0, push_n=9.5, friction_n=9.5,
                                                      spec_edit=PROPOSED_PAD_EDIT)
    assert travel > 0.009
    assert p_slide <= MOMENTUM_MAX
