"""Friction fixture ground truth: the calibration bar, profile parsing, events, momentum.

The pad contact width (solimp 0.2 mm) is in the MJCF; docs/contact.md has the measurements.
"""

import math

import numpy as np
import pytest

from spacerobot_mj.rigs import calibrate as C
from spacerobot_mj.sim.friction import FrictionProfile
from tests.momentum_rig import slide_momentum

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
DTS = ("0.0005", "0.001")  # the calibration's physics steps [s], as friction.json keys them


@pytest.fixture(scope="module")
def cal(tmp_path_factory):
    """The three paper cases (5.1, 5.2, 5.3) at both dt, the scene as bundled."""
    return C.calibrate(C.CASES, tuple(float(d) for d in DTS), tmp_path_factory.mktemp("cal"), plot=False)


@pytest.mark.slow
def test_json_shape(cal):
    assert set(cal) == {"dt_s", "segments", "static", "entry_peak_n", "per_dt"}
    assert set(cal["per_dt"]) == set(DTS) and cal["dt_s"] == 0.001
    assert cal["segments"] == cal["per_dt"]["0.001"]["segments"]  # top level = the largest dt
    assert all(set(s) == {"name", "target_n", "measured_n", "ripple_std_n"} for s in cal["segments"])
    assert all(set(s) == {"name", "target_n", "breakaway_n", "creep_mm_s"} for s in cal["static"])


@pytest.mark.slow
@pytest.mark.parametrize("dt", DTS)
def test_bar(cal, dt):
    """Kinetic 9.5 / 19.5 / 9.5 + 100 s N within 2 %, ripple <= 0.1 N; static 19.5 and 18.5 N break away
    within 2 %, creep <= 0.1 mm/s under a 90 % hold; aligned entry <= 25 N."""
    r = cal["per_dt"][dt]
    names = [s["name"] for s in r["segments"]]
    assert names == ["5.1 kinetic", "5.2 kinetic", "5.2 jump kinetic", "5.3 kinetic 9.5+100s", "5.3 out"]
    for s in r["segments"]:
        if s["target_n"] == 0.0:
            assert abs(s["measured_n"]) <= OUT_ABS_TOL_N, s
        else:
            assert abs(s["measured_n"] / s["target_n"] - 1) <= KINETIC_REL_TOL, s
        assert s["ripple_std_n"] <= RIPPLE_MAX_N, s
    kinetic = {s["name"]: s["target_n"] for s in r["segments"]}
    assert kinetic["5.1 kinetic"] == kinetic["5.2 kinetic"] == 9.5 and kinetic["5.2 jump kinetic"] == 19.5
    assert sorted(s["target_n"] for s in r["static"]) == [18.5, 19.5]
    for s in r["static"]:
        assert abs(s["breakaway_n"] / s["target_n"] - 1) <= STATIC_REL_TOL, s
        assert s["creep_mm_s"] <= CREEP_MAX_MM_S, s
    assert r["entry_peak_n"] <= ENTRY_PEAK_MAX_N


@pytest.mark.slow
def test_dt_agreement(cal):
    """Every figure at dt 0.5 ms agrees with 1 ms within 1 % (noise-level figures absolutely)."""
    a, b = cal["per_dt"]["0.0005"], cal["per_dt"]["0.001"]
    assert math.isclose(a["entry_peak_n"], b["entry_peak_n"], rel_tol=DT_REL_TOL)
    for key in ("segments", "static"):
        assert len(a[key]) == len(b[key])
        for sa, sb in zip(a[key], b[key]):
            for f, va in sa.items():
                if f == "name":
                    assert va == sb[f]
                    continue
                assert math.isclose(va, sb[f], rel_tol=DT_REL_TOL, abs_tol=DT_ABS_FLOOR.get(f, 1e-9)), (sa, sb)


@pytest.mark.slow
def test_events_and_sign():
    """Events fire in order; the contact sensor reads the force ON the plug, + out of the hole."""
    segs, stat, entry, rows = C._run_case(C.CASES[1], 0.001)
    events = [e for r in rows if r[6] != "settle" for e in r[7]]  # the fixture is reset after settling
    assert events[:3] == ["first contact", "friction jump", "breakaway"]
    segs, stat, entry, rows_out = C._run_case(C.CASES[2], 0.001)
    assert [e for r in rows_out if r[6] != "settle" for e in r[7]] == ["first contact", "breakaway", "plug out"]
    # contact sensor: equals the servo's push going in, and minus its pull going out (constant speed)
    ins = [r for r in rows if r[6] == "in" and 0.02 < r[1] < 0.038]
    out = [r for r in rows_out if r[6] == "out" and 0.02 < r[1] < 0.04]
    assert len(ins) > 100 and len(out) > 100
    assert all(abs(r[3] - r[2]) < SIGN_CHECK_ABS_N and r[3] > 0 for r in ins)
    assert all(abs(r[3] - r[2]) < SIGN_CHECK_ABS_N and r[3] < 0 for r in out)


def test_profile_from_dict_strict():
    p = FrictionProfile.from_dict({"kind": "jump", "jump_n": 19.5})
    assert p.kind == "jump" and p.jump_n == 19.5 and p.kinetic_n == 9.5
    with pytest.raises(ValueError, match="valid keys: kind, kinetic_n"):
        FrictionProfile.from_dict({"kind": "jump", "jump_force": 1})
    with pytest.raises(ValueError, match="valid: none, constant, jump, extraction"):
        FrictionProfile.from_dict({"kind": "sticky"})
    with pytest.raises(ValueError, match="finite number >= 0"):
        FrictionProfile.from_dict({"kind": "jump", "jump_n": -1.0})


def test_momentum_conserved_while_sliding():
    """Free-floating robot, plug sliding 10 mm in the pads at 10 mm/s against 9.5 N, RK4 1 ms."""
    p_slide, p_settle, travel, _ = slide_momentum(dt=0.001, T=1.0, push_n=9.5, friction_n=9.5)
    assert travel > 0.009
    assert p_slide <= MOMENTUM_MAX


def _engaged_from_contacts(data, ix) -> bool:
    g = data.contact.geom[: data.ncon]
    with_plug = (g == ix.geom_plug).any(axis=1)
    with_pad = np.isin(g, ix.geom_pads).any(axis=1)
    return bool((with_plug & with_pad).any())


@pytest.mark.slow
def test_fixture_sensors_agree_with_the_contact_list_and_the_sites():
    """The fixture reads the pad contact sensors and the tip-in-mouth sensor: the same as the contact list and
    the site frames, every step of an insertion and an extraction (entry, sliding, breakaway, exit)."""
    from spacerobot_mj.core.loop import run
    from spacerobot_mj.core.scenario import load_scenario

    class Check:  # a live sink: sees the plant after every step
        live = True
        n_engaged = 0

        def start(self, info):
            pass

        def step(self, plant, k):
            d, ix, fx = plant.data, plant.ix, plant.fixture
            engaged = fx._engaged(d.sensordata)
            assert engaged == _engaged_from_contacts(d, ix), k
            r = d.site_xpos[ix.site_tip] - d.site_xpos[ix.site_mouth]
            depth = -(r @ d.site_xmat[ix.site_mouth].reshape(3, 3)[:, 1])
            assert abs(fx.depth(d) - depth) <= 1e-12
            self.n_engaged += engaged

        def block(self, traj, k0, k1):
            pass

        def close(self, traj, status):
            pass

    for name in ("insertion_constant_friction", "extraction"):
        check = Check()
        assert run(load_scenario(name), sinks=[check]).status == "ok"
        assert check.n_engaged > 1000, name  # the plug spent seconds between the pads
