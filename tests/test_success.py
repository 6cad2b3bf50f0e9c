"""Success that includes the force (issue contact-honesty, item 4): the scenario's ``[success]`` table is parsed
strictly; stick-slip events and breakaways are counted from the recorded plug depth (synthetic trajectories with a
known answer); every criterion is required and ``criteria_failed`` names the missed ones; the bundled scenarios
pass with the default controller, with the momentum and force bars of the issue."""

import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest

import spacerobot_mj as sr
from spacerobot_mj.core.metrics import stick_slip
from spacerobot_mj.core.scenario import ScenarioError, load_scenario, parse_scenario, resolve_path
from tests.helpers import to_toml

MOMENTUM_BAR = 1e-9  # [kg m/s] the bar for linear_momentum_drift in contact
FLOOR_BAR_N = 0.1  # [N] the default controller's mean sliding e_F within this of the physical floor
DT = 1e-3  # [s] the synthetic trajectories' control period
V = 0.02  # [m/s] their commanded insertion speed


def raw(name="insertion_constant_friction"):
    return tomllib.loads(resolve_path(name).read_text())


@pytest.mark.parametrize(
    ("table", "needle"),
    [
        ({"max_stick_slips": 0}, "success.max_stick_slips: unknown key (did you mean 'max_stick_slip_events'?)"),
        ({"max_stick_slip_events": 1.5}, "success.max_stick_slip_events: expected an integer"),
        ({"static_breakaways": True}, "success.static_breakaways: expected an integer"),
        ({"static_breakaways": -1}, "success.static_breakaways: must be >= 0"),
        ({"force_excess_n": "0.1"}, "success.force_excess_n: expected a number"),
        ({"breakaway_tolerance": 0.0}, "success.breakaway_tolerance: must be > 0.0"),
        ({"breakaway_tolerance": 2.0}, "success.breakaway_tolerance: must be <= 1.0"),
    ],
)
def test_success_table_is_strict(table, needle):
    r = raw()
    r["success"] = table
    with pytest.raises(ScenarioError) as e:
        parse_scenario(r, "s.toml")
    assert str(e.value).startswith("s.toml: ") and needle in str(e.value) and "\n" not in str(e.value)


@pytest.mark.slow
def test_success_table_bad_input_is_one_line_and_exit_2(tmp_path):
    r = raw()
    r["success"] = {"max_stick_slip_events": "none"}
    path = tmp_path / "bad.toml"
    path.write_text(to_toml(r))
    p = subprocess.run([sys.executable, "-m", "spacerobot_mj.cli", "run", str(path), "--no-output"],
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 2 and len(lines) == 1 and "success.max_stick_slip_events" in lines[0], p.stderr


def test_bundled_scenarios_state_their_success_tables():
    assert load_scenario("insertion_constant_friction").success == {
        "force_excess_n": 0.1, "max_stick_slip_events": 0, "static_breakaways": 0}  # fmt: skip
    for name in ("insertion_friction_jump", "extraction"):
        s = load_scenario(name).success
        assert s["force_excess_n"] == 0.1 and s["static_breakaways"] == 1 and s["breakaway_tolerance"] == 0.02
    assert load_scenario("free_space_tracking").success == {}


def synthetic(speed, force=None, sc_name="insertion_constant_friction"):
    """A trajectory of the insertion stage: the tip at full engagement, moving at ``speed`` [m/s] per step
    (into the hole), X_d commanding V throughout."""
    sc = load_scenario(sc_name)
    n = len(speed)
    depth = 0.02 + np.concatenate([[0.0], np.cumsum(speed[1:]) * DT])
    X_d_dot = np.zeros((n, 4))
    X_d_dot[:, 2] = -V  # along n = -y: into the hole
    last = len(sc.stages) - 1
    T = {"t": 10.0 + DT * np.arange(n), "plug_depth": depth, "engaged": np.ones(n), "stage": np.full(n, last),
         "X_d_dot": X_d_dot, "F_meas": np.zeros(n) if force is None else np.asarray(force, dtype=float)}  # fmt: skip
    return T, sc


def test_steady_sliding_has_no_stick_and_no_breakaway():
    ev = stick_slip(*synthetic(np.full(2000, V)))
    assert ev["stick_slip_events"] == 0 and ev["breakaway_events"] == 0 and ev["breakaways"] == []


def test_a_stop_while_x_d_moves_is_one_stick_slip_event_and_one_breakaway():
    v = np.full(3000, V)
    v[1000:1100] = 0.0  # stuck for 0.1 s while X_d moves on
    ev = stick_slip(*synthetic(v))
    assert ev["stick_slip_events"] == 1 and ev["stick_slip_t_s"] == [pytest.approx(11.0)]
    assert ev["breakaway_events"] == 1 and ev["breakaways"][0]["t"] == pytest.approx(11.1)
    assert ev["breakaways"][0]["static_limit_n"] is None  # 5.1 has no static hold


def test_a_crawl_around_the_stuck_speed_is_one_stick():
    """0.5 and 1.5 mm/s alternating, never 2 mm/s: one stick, not fifty."""
    v = np.full(3000, V)
    v[1000:1100] = np.tile([0.5e-3, 1.5e-3], 50)
    ev = stick_slip(*synthetic(v))
    assert ev["stick_slip_events"] == 1 and ev["breakaway_events"] == 1


def test_a_static_breakaway_is_bracketed_by_the_force_at_rest_and_moving():
    """5.2 after the friction jump (41 mm): held at rest while the push ramps to 19.5 N, then slipping at 19.8 N."""
    n = 1000
    v = np.zeros(n)
    v[500:] = V
    F = np.linspace(10.0, 19.5, n)
    F[500:] = 19.8
    T, sc = synthetic(v, F, "insertion_friction_jump")
    T["plug_depth"] = T["plug_depth"] + 0.03  # 50 mm deep: past the jump
    b = stick_slip(T, sc)["breakaways"]
    assert len(b) == 1 and b[0]["static_limit_n"] == 19.5
    assert b[0]["force_at_rest_n"] == pytest.approx(F[499]) and b[0]["force_moving_n"] == 19.8


@pytest.fixture(scope="module")
def bundled():
    return {n: sr.run(load_scenario(n)).metrics for n in ("insertion_constant_friction", "insertion_friction_jump",
                                                           "extraction")}  # fmt: skip


@pytest.mark.slow
def test_bundled_runs_meet_every_criterion_and_the_bars(bundled):
    expected = {"insertion_constant_friction": (0, 0), "insertion_friction_jump": (0, 1), "extraction": (1, 2)}
    for name, m in bundled.items():
        assert m["success"] and m["criteria_failed"] == [], (name, m["criteria_failed"])
        assert (m["stick_slip_events"], m["breakaway_events"]) == expected[name], name
        assert m["linear_momentum_drift"] <= MOMENTUM_BAR, (name, m["linear_momentum_drift"])
        assert abs(m["errors"]["force_n"]["sliding"]["excess_over_floor_n"]) <= FLOOR_BAR_N, name
        for b in m["breakaways"]:
            if b["static_limit_n"] is not None:
                assert b["force_at_rest_n"] == pytest.approx(b["static_limit_n"], rel=0.02), (name, b)
    json.dumps(bundled)  # metrics.json stays JSON


@pytest.mark.slow
def test_a_missed_criterion_fails_the_run_and_is_named():
    """5.3 with no stick-slip allowed: its one re-stick at the 11 s stage switch fails the run, by name only."""
    r = raw("extraction")
    r["success"]["max_stick_slip_events"] = 0
    m = sr.run(parse_scenario(r, "strict.toml")).metrics
    assert m["success"] is False and m["criteria_failed"] == ["stick_slip"]
    assert "<= 0 stick-slip events" in m["success_criterion"]


def test_a_plug_sliding_slower_than_told_but_above_1_mm_s_is_not_stuck():
    """Stuck means slower than 1 mm/s (docs/metrics.md): a plug that lags at 1.5 mm/s for 0.1 s while X_d moves at
    20 mm/s slides; it neither sticks nor breaks away."""
    v = np.full(3000, V)
    v[1000:1100] = 1.5e-3
    ev = stick_slip(*synthetic(v))
    assert ev["stick_slip_events"] == 0 and ev["breakaway_events"] == 0


def test_a_stop_while_x_d_holds_is_a_breakaway_but_no_stick_slip_event():
    """A stick-slip event is a stick that begins while X_d moves along n: a plug that stops with X_d (a hold) and
    goes on with it has stuck once and broken away once, and no event."""
    v = np.full(3000, V)
    v[1000:1100] = 0.0
    T, sc = synthetic(v)
    T["X_d_dot"][1000:1100] = 0.0
    ev = stick_slip(T, sc)
    assert ev["stick_slip_events"] == 0 and ev["stick_slip_t_s"] == []
    assert ev["breakaway_events"] == 1 and ev["breakaways"][0]["t"] == pytest.approx(11.1)


def test_only_a_stick_past_the_friction_jump_breaks_a_static_hold():
    """5.2: up to 41 mm the friction is kinetic (9.5 N), a stick there has no static limit; past the jump the hold
    is 19.5 N (the scenario's jump_n)."""
    v = np.full(3000, V)
    v[500:600] = 0.0  # stuck at 30 mm: before the jump
    v[1600:1700] = 0.0  # stuck at 50 mm: past it
    T, sc = synthetic(v, None, "insertion_friction_jump")
    assert T["plug_depth"][[550, 1650]] == pytest.approx([0.03, 0.05], abs=1e-4)
    b = stick_slip(T, sc)["breakaways"]
    assert [x["static_limit_n"] for x in b] == [None, 19.5]


def test_only_the_first_breakaway_of_an_extraction_is_from_its_static_hold():
    """5.3: the plug rests in the hole held by the 18.5 N static friction; once broken away the friction is
    kinetic, 9.5 + 100 s N, and a later stick has no static limit."""
    v = np.full(3000, -V)  # out of the hole
    v[:200] = 0.0  # at rest in the hole until the pull breaks the hold
    v[1000:1100] = 0.0  # a stick on the way out (still 50 - 16 mm deep)
    T, sc = synthetic(v, None, "extraction")
    T["plug_depth"] = T["plug_depth"] + 0.03  # the tip 50 mm deep at the start (5.3)
    assert T["plug_depth"][1050] > 0.016
    b = stick_slip(T, sc)["breakaways"]
    assert [x["static_limit_n"] for x in b] == [18.5, None]


def test_the_force_at_rest_is_read_where_the_plug_rests_not_where_it_creeps():
    """The bracket's lower bound is F_meas at rest (<= 0.1 mm/s: no inertia, the force the hold bears): while the
    plug still creeps into the stick at 0.5 mm/s (decelerating, the push 22 N) the force is not the hold's."""
    n = 1000
    v = np.zeros(n)
    v[:100] = V
    v[100:200] = 0.5e-3  # creeping into the stick
    v[700:] = V
    F = np.full(n, 19.5)
    F[100:200] = 22.0
    F[200:700] = np.linspace(15.0, 19.5, 500)  # at rest, the push ramping to the hold's 19.5 N
    F[700:] = 19.8
    T, sc = synthetic(v, F, "insertion_friction_jump")
    T["plug_depth"] = T["plug_depth"] + 0.03  # past the jump
    b = stick_slip(T, sc)["breakaways"]
    assert len(b) == 1 and b[0]["force_at_rest_n"] == pytest.approx(19.5) and b[0]["force_moving_n"] == 19.8
