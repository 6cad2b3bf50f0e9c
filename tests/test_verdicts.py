"""Verdicts no controller can fool, and each verdict tested by construction.

- Controllers written to game the scores: a plug that drifts beside the hole is not inserted; a controller that
  reports its own pose as X_c does not meet the spec (the spec is judged on the testbed's own X_c).
- The testbed's compliant reference reproduces the bundled controllers' X_c (their declared gains).
- Each criterion on hand-built trajectories with a known answer (core.metrics.compute_metrics on a Trajectory
  filled here), each recorded channel's alignment on a real run, the scenario defaults and bounds the verdicts
  rest on, the gym reward's terms on a known state.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import spacerobot_mj as sr
from spacerobot_mj.core.metrics import compute_metrics
from spacerobot_mj.core.scenario import ScenarioError, load_scenario, parse_scenario, resolve_path
from spacerobot_mj.core.trajectory import CHANNELS, Trajectory
from spacerobot_mj.model.impedance import admittance_rows, admittance_rows_reference
from spacerobot_mj.sim.hole import HoleOpening

from .helpers import hold_scenario

DT = 1e-3  # [s] the hand-built trajectories' control period
REPRO_TOL = 0.0  # the bundled controllers integrate the same law on the same inputs: X_c to the bit


# -- controllers written to game the scores ------------------------------------------------------------------


class Drifter:
    """A task-space PD on the believed model whose lateral channel gives way: in the contact stages it tracks
    X_d shifted ``offset_m`` along x, so its plug goes down beside the hole, to the target depth, touching
    nothing."""

    def __init__(self, offset_m: float = 0.18):
        from examples.my_controller import TaskPD

        self.inner, self.offset = TaskPD(force_feedforward=False), offset_m

    def reset(self, belief, dt):
        self.inner.reset(belief, dt)

    def compute(self, obs, ref):
        if ref.impedance != "off" or ref.stage_index > 0:
            shifted = ref.X_d.copy()
            shifted[1] += self.offset * min(1.0, obs.t / 5.0)
            ref.X_d = shifted
        return self.inner.compute(obs, ref)


class SelfGrader:
    """Tracks X_d 4 cm off in x and reports its own believed pose as X_c (and, if asked, the default gains)."""

    def __init__(self, declare_gains: bool = False):
        from examples.my_controller import TaskPD

        self.inner, self.declare = TaskPD(), declare_gains

    def reset(self, belief, dt):
        self.inner.reset(belief, dt)

    def compute(self, obs, ref):
        off = ref.X_d.copy()
        off[1] += 0.04
        ref.X_d = off
        tau = self.inner.compute(obs, ref)
        m = self.inner.models[(ref.holding, ref.tracked)]
        self.X = m.X.copy()
        return tau

    def state(self):
        out = {"X_c": self.X}
        if self.declare:
            out.update(M_Bt=5.0, B_Bt=300.0, K_Bt=12000.0)
        return out


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["insertion_clearance", "insertion_constant_friction"])
def test_a_plug_that_drifts_beside_the_hole_is_not_inserted(scenario):
    r = sr.run(load_scenario(scenario), controller=Drifter())
    m = r.metrics
    assert m["final_depth_m"] > 0.04  # it did go down, along the hole's axis
    assert abs(m["placement"]["final_lateral_m"]) > 0.1 and m["placement"]["beside_hole_s"] > 1.0
    assert not m["success"] and {"in_hole", "target"} <= set(m["criteria_failed"]), m["criteria_failed"]


@pytest.mark.slow
@pytest.mark.parametrize("declare", [False, True])
def test_a_controller_that_reports_its_own_pose_as_x_c_does_not_meet_the_spec(declare):
    r = sr.run(load_scenario("insertion_constant_friction"), controller=SelfGrader(declare))
    spec = r.metrics["spec"]
    assert spec["met"] is False and spec["max_abs"]["x_m"] > 0.03
    assert spec["controller_X_c"]["agrees"] is False and spec["controller_X_c"]["max_abs_difference"]["x_m"] > 0.03


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["nominal_rbf", "rbf", "pd", "ppc", "computed_torque"])
@pytest.mark.parametrize("scenario", ["insertion_friction_jump", "extraction"])
def test_the_bundled_controllers_declared_gains_reproduce_their_x_c(scenario, controller):
    r = sr.run(load_scenario(scenario), controller=controller)
    T = r.trajectory
    assert np.abs(T["X_c"] - T["controller.X_c"]).max() <= REPRO_TOL
    assert r.metrics["spec"]["controller_X_c"]["agrees"] is True


def test_gains_declared_by_reset_drive_the_reference_and_none_mean_x_d():
    """A controller that declares its gains once (reset's return) gets the impedance reference; one that declares
    none is judged on X_d."""

    class Declares(SelfGrader):
        def reset(self, belief, dt):
            super().reset(belief, dt)
            return {"M_Bt": 5.0, "B_Bt": 300.0, "K_Bt": 12000.0}

        def compute(self, obs, ref):
            tau = self.inner.compute(obs, ref)
            self.X = self.inner.models[(ref.holding, ref.tracked)].X.copy()
            return tau

    sc2 = parse_scenario({**hold_scenario("pd", 2.2), "stages": [
        {"name": "move", "t_start": 0.0, "t_end": 2.0, "X_d": {"quintic_to": [0.0, 1.6, 0.45, 2.7]}},
        {"name": "press", "t_start": 2.0, "t_end": 2.2, "impedance": "virtual", "F_yd": 12.0,
         "X_d": {"points": [[2.0, 0.0, 1.6, 0.45, 2.7], [2.2, 0.0, 1.6, 0.45, 2.7]]}}]}, "press.toml")  # fmt: skip
    rigid = sr.run(sc2, controller=SelfGrader()).trajectory
    assert np.array_equal(rigid["X_c"], rigid["X_d"])
    declared = sr.run(sc2, controller=Declares()).trajectory
    s = (declared["X_c"] - declared["X_d"]) @ np.array([0.0, 0.0, -1.0, 0.0])
    assert s[:2000].max() == 0.0 and s[-1] > 0.5 * 12.0 / 12000.0  # virtual impedance: s -> F_yd / K_Bt


def test_the_compiled_law_over_rows_is_its_numpy_reference():
    rng = np.random.default_rng(3)
    n = 400
    gains = np.column_stack([rng.uniform(1, 10, n), rng.uniform(50, 500, n), rng.uniform(1e3, 2e4, n),
                             rng.choice([0.0, 200.0], n), rng.uniform(0, 10, n)])  # fmt: skip
    e_F, stuck = rng.normal(0, 10, n), rng.random(n) < 0.3
    active, restart = rng.random(n) < 0.8, rng.random(n) < 0.02
    out = []
    for fn in (admittance_rows, admittance_rows_reference):
        x, s = np.zeros(4), np.empty(n)
        fn(x, 1e-3, gains, e_F, stuck, active, restart, s)
        out.append((x, s))
    np.testing.assert_allclose(out[0][1], out[1][1], rtol=1e-13, atol=1e-18)
    np.testing.assert_allclose(out[0][0], out[1][0], rtol=1e-13, atol=1e-18)
    x, s = np.zeros(4), np.empty(20000)  # the law's steady state: s = e_F / K_Bt (Liu & Chen 2023, eq. 6)
    admittance_rows(x, 1e-3, np.tile([5.0, 300.0, 12000.0, 0.0, 0.0], (20000, 1)), np.full(20000, 10.0),
                    np.zeros(20000, bool), np.ones(20000, bool), np.zeros(20000, bool), s)  # fmt: skip
    assert s[-1] == pytest.approx(10.0 / 12000.0, rel=1e-9)


GAINS = {"M_Bt": 5.0, "B_Bt": 300.0, "K_Bt": 12000.0}  # the bundled controllers' defaults (Liu & Chen 2023, Table 2)
POSE = [0.0, 1.6, 0.45, 2.7]  # a reachable plug-tip pose [rad, m, m, rad]


def _press(*stages: tuple[str, float]):
    """A scenario holding POSE with F_yd = 12 N along n = -y, one stage per (impedance, t_end)."""
    raw, t0, out = hold_scenario("pd", stages[-1][1]), 0.0, []
    for i, (mode, t1) in enumerate(stages):
        out.append({"name": f"s{i}", "t_start": t0, "t_end": t1, "impedance": mode, "F_yd": 12.0,
                    "X_d": {"points": [[t0, *POSE], [t1, *POSE]]}})  # fmt: skip
        t0 = t1
    return parse_scenario({**raw, "stages": out}, "press.toml")


def _testbed_s(sc, wrist_force, qd_true, qd_sensed, gains=GAINS) -> np.ndarray:
    """The testbed's admittance offset s = (X_c - X_d) . n per row (core/compliance.py) of a robot held at the
    scenario's initial joint angles, sensing ``wrist_force`` (fx, fy) [N] in the plug's frame, its joints moving at
    ``qd_true`` while it senses ``qd_sensed`` [rad/s]."""
    from spacerobot_mj.core.compliance import CompliantReference

    n = round(sc.duration_s / DT) + 1
    T = Trajectory(n, {})
    t = np.arange(n) * DT
    T.buffer("t")[:] = t
    T.buffer("stage")[:] = [sum(t_ >= s.t_end for s in sc.stages[:-1]) for t_ in t]
    T.buffer("X_d")[:] = POSE
    T.buffer("F_yd")[:] = 12.0
    T.buffer("sensed.q_theta")[:] = T.buffer("true.q_theta")[:] = sc.initial_q_theta
    T.buffer("true.q_theta_dot")[:] = qd_true
    T.buffer("sensed.q_theta_dot")[:] = qd_sensed
    T.buffer("sensed.wrist_force")[:] = wrist_force
    ref = CompliantReference(T, sc, sc.belief, DT)
    ref.declare(gains)
    ref.flush(0, n)
    T.length = n
    return (T["X_c"] - T["X_d"]) @ np.array(sc.stages[0].axis)


#: the wrist force (0, 5 N) of the plug's frame along n = -y at theta_t = theta1 + theta2 + theta3 = 5 pi / 6
#: (Liu & Chen 2023, eq. 4: the frame rotated clockwise by theta_t)
F_ALONG_N = -5.0 * math.cos(5 * math.pi / 6)


def test_the_integrals_stuck_test_reads_the_true_speed_not_the_sensed_rates():
    """Whether the plug is stuck is a fact of the run (docs/metrics.md): a robot whose joints move (its tip sliding
    along n) while a quantised encoder reads zero rates gets the X_c of the moving robot, not that of a stuck one,
    whose force integral winds s on."""
    sc = _press(("measured", 1.0))
    gains = {**GAINS, "force_integral": 200.0}
    moving, still = [0.0, 0.01, 0.0, 0.0], np.zeros(4)
    s_true = _testbed_s(sc, [0.0, 5.0], moving, moving, gains)
    np.testing.assert_array_equal(_testbed_s(sc, [0.0, 5.0], moving, still, gains), s_true)
    assert s_true[-1] == pytest.approx((12.0 - F_ALONG_N) / 12000.0, rel=1e-6)  # eq. 6 at rest: K_Bt s = e_F
    assert _testbed_s(sc, [0.0, 5.0], still, moving, gains)[-1] > 10 * s_true[-1]  # stuck: the integral acts


def test_a_virtual_stage_ignores_the_sensed_force_and_a_measured_one_yields_to_it():
    """Liu & Chen 2023, eq. 6-7: ``virtual`` takes F_ref = 0, so the held robot's offset settles at s = F_yd / K_Bt
    whatever the wrist senses; ``measured`` at (F_yd - F) / K_Bt, F the sensed force along n."""
    still = np.zeros(4)
    virtual = _testbed_s(_press(("virtual", 1.0)), [0.0, 5.0], still, still)
    measured = _testbed_s(_press(("measured", 1.0)), [0.0, 5.0], still, still)
    assert virtual[-1] == pytest.approx(12.0 / 12000.0, rel=1e-6)
    assert measured[-1] == pytest.approx((12.0 - F_ALONG_N) / 12000.0, rel=1e-6)


def test_the_reference_restarts_where_the_impedance_mode_changes():
    """The law's state restarts at a mode change, as the bundled controllers' does (docs/metrics.md): a virtual stage
    after a measured one has the rows of a virtual stage from rest, not the measured stage's offset carried on."""
    still = np.zeros(4)
    after = _testbed_s(_press(("measured", 0.5), ("virtual", 1.0)), [0.0, 5.0], still, still)
    fresh = _testbed_s(_press(("virtual", 0.5)), [0.0, 5.0], still, still)
    k = round(0.5 / DT)
    assert after[k - 1] == pytest.approx((12.0 - F_ALONG_N) / 12000.0, rel=1e-6)  # the measured stage settled
    np.testing.assert_array_equal(after[k:], fresh)


# -- each criterion on a hand-built trajectory ---------------------------------------------------------------


def built(name: str = "insertion_constant_friction", **channels) -> tuple[Trajectory, object]:
    """A trajectory of scenario ``name`` filled with a perfect run: X = X_c = X_d (the scenario's reference), the
    tip in the hole at the target depth at the end, no contact force (5.1: sliding on its floor from 11 s on,
    :func:`_sliding`); ``channels`` replace any of them."""
    from spacerobot_mj.core.reference import ReferenceGenerator

    sc = load_scenario(name)
    n = round(sc.duration_s / DT) + 1
    t = np.arange(n) * DT
    ref = ReferenceGenerator(sc, np.array(sc.stages[0].X_d.to if sc.stages[0].X_d.kind == "quintic" else
                                          sc.stages[0].X_d.points[0][1:])).table(t)  # fmt: skip
    T = Trajectory(n, {"status": "ok", "controller": "built", "seed": 0})
    for k in T:
        T.buffer(k)[:] = 0.0
    for k in ("t", "stage", "X_d", "X_d_dot", "X_d_ddot", "F_yd"):
        T.buffer(k)[:] = getattr(ref, k)
    T.buffer("X")[:] = ref.X_d
    T.buffer("X_c")[:] = ref.X_d
    final = -sc.stages[-1].X_d.points[-1][3] if sc.variant != "extraction" else -0.05
    T.buffer("plug_depth")[:] = np.linspace(-0.05, final, n)
    T.buffer("in_hole")[:] = T.buffer("plug_depth") > 0
    T.buffer("F_virtual")[:] = np.nan
    T.length = n
    if name == "insertion_constant_friction":
        _sliding(T)
    for k, v in channels.items():
        T.buffer(k)[:] = v
    return T, sc


def verdict(T, sc) -> dict:
    return compute_metrics(T, sc)


def test_a_perfect_run_succeeds_and_meets_the_spec():
    m = verdict(*built())
    assert m["success"] and m["criteria_failed"] == [] and m["spec"]["met"] is True
    assert m["placement"]["in_hole"] and m["final_depth_m"] == pytest.approx(0.05)


def test_target_depth_is_reached_within_one_millimetre_and_only_in_the_hole():
    T, sc = built()
    T.buffer("plug_depth")[-1] = 0.05 - 0.0009  # within the spec's 1 mm of the 50 mm target
    assert verdict(T, sc)["success"]
    T.buffer("plug_depth")[-1] = 0.05 - 0.0011
    assert verdict(T, sc)["criteria_failed"] == ["target"]
    T.buffer("plug_depth")[-1] = 0.05
    T.buffer("in_hole")[-1] = 0.0  # at the depth, but beside the hole
    m = verdict(T, sc)
    assert m["criteria_failed"] == ["target", "in_hole"] and m["placement"]["beside_hole_s"] == pytest.approx(DT)


def test_the_force_limit_is_the_peak_contact_force_and_it_is_50_n_by_default():
    T, sc = built()
    assert parse_scenario(hold_scenario("pd", 2.5), "h.toml").force_limit_n == 50.0  # the loader's default
    assert sc.force_limit_n == 50.0
    T.buffer("contact_norm")[7000] = 50.0
    assert verdict(T, sc)["success"]
    T.buffer("contact_norm")[7000] = 50.0001
    assert verdict(T, sc)["criteria_failed"] == ["force_limit"]


def _sliding(T, v_cmd=0.01, excess=0.0):
    """The 5.1 insert stage's rows sliding at the commanded speed on the 9.5 N target with e_F = 0.5 + excess."""
    rows = (T.buffer("stage") == 2) & (T.buffer("t") >= 11.0)
    T.buffer("engaged")[rows] = 1.0
    T.buffer("plug_depth")[rows] = np.maximum(T.buffer("plug_depth")[rows], 0.02)
    T.buffer("plug_speed")[rows] = v_cmd
    T.buffer("F_friction_target")[rows] = 9.5
    T.buffer("F_meas")[rows] = T.buffer("F_yd")[rows] - 0.5 - excess
    return rows


@pytest.mark.parametrize(("excess", "ok"), [(0.0, True), (0.09, True), (0.11, False), (-0.11, False)])
def test_the_sliding_force_must_sit_on_its_floor_from_above_and_from_below(excess, ok):
    T, sc = built()
    _sliding(T, excess=excess)  # over the perfect run's sliding
    m = verdict(T, sc)
    sl = m["errors"]["force_n"]["sliding"]
    assert sl["floor_n"] == pytest.approx(0.5) and sl["excess_over_floor_n"] == pytest.approx(excess, abs=1e-12)
    assert m["spec"]["force_within_0p1_of_floor"] is ok
    assert (m["criteria_failed"] == []) is ok and (m["criteria_failed"] == ["force_excess"]) is (not ok)


def test_only_steady_sliding_is_held_to_the_floor():
    """The floor F_yd - F_friction is what the gripper transmits while the plug slides at constant speed: rows more
    than 25 % off the commanded 10 mm/s (here lagging at 7 mm/s, the push 2 N short) are no sliding samples; rows
    within 25 % (8 mm/s) are."""
    T, sc = built()
    rows = np.flatnonzero(_sliding(T))
    T.buffer("plug_speed")[rows[:1000]] = 0.007
    T.buffer("F_meas")[rows[:1000]] += 2.0
    T.buffer("plug_speed")[rows[1000:1500]] = 0.008
    m = verdict(T, sc)
    sl = m["errors"]["force_n"]["sliding"]
    assert sl["samples"] == rows.size - 1000 and sl["excess_over_floor_n"] == pytest.approx(0.0, abs=1e-12)
    assert m["success"]


def test_the_floor_is_judged_only_where_the_pads_bear_on_the_cylinder():
    """Below 16 mm tip depth the nose ramps into the pads and the friction is not yet the profile's: the rows of a
    plug sliding there (the push 2 N short of the floor) are no sliding samples."""
    T, sc = built()
    rows = np.flatnonzero(_sliding(T))
    nose = rows[:1000]
    T.buffer("plug_depth")[nose] = np.linspace(0.0125, 0.0159, nose.size)
    T.buffer("F_meas")[nose] += 2.0
    m = verdict(T, sc)
    sl = m["errors"]["force_n"]["sliding"]
    assert sl["samples"] == rows.size - 1000 and sl["excess_over_floor_n"] == pytest.approx(0.0, abs=1e-12)
    assert m["success"]


def test_the_excess_over_the_floor_is_the_mean_over_the_sliding_rows():
    """e_F rippling +-0.3 N about its floor sits on the floor on average (docs/metrics.md: mean(e_F - floor)): within
    0.1 N, although its largest sample is 0.3 N off."""
    T, sc = built()
    rows = np.flatnonzero(_sliding(T))
    T.buffer("F_meas")[rows] += 0.3 * (-1.0) ** np.arange(rows.size)
    m = verdict(T, sc)
    sl = m["errors"]["force_n"]["sliding"]
    assert sl["max"] == pytest.approx(0.8) and sl["excess_over_floor_n"] == pytest.approx(0.0, abs=1e-3)
    assert m["success"]


@pytest.mark.parametrize(("e_static", "ok"), [(0.05, True), (-0.05, True), (0.5, False), (-0.5, False)])
def test_a_plug_held_by_static_friction_must_feel_the_setpoint(e_static, ok):
    """Held (slower than 1 mm/s, pushed), the plug is a wall: the wrist bears F_yd exactly when the force loop
    works, so the static e_F must average within 0.1 N of 0 for ``force_within_0p1_of_floor``."""
    T, sc = built()
    held = np.flatnonzero(_sliding(T))[-500:]
    T.buffer("plug_speed")[held] = 0.0
    T.buffer("F_meas")[held] = T.buffer("F_yd")[held] - e_static
    m = verdict(T, sc)
    st = m["errors"]["force_n"]["static"]
    assert st["samples"] == 500 and st["mean"] == pytest.approx(e_static)
    assert m["spec"]["force_within_0p1_of_floor"] is ok


def _jump_run(rest_n: float = 19.5, second_stick: bool = False):
    """A perfect 5.2 run (insertion_friction_jump): the tip on X_d from the mouth (10 s) on, sliding on its floor
    (e_F = 0.5 N: 9.5 N friction before the 41 mm jump, 19.5 N after); held at 41 mm while F_yd ramps 10 -> 20 N,
    the wrist bearing F_yd up to ``rest_n``, the hold letting go at ``rest_n`` when the push moves on (13.05 s).
    ``second_stick``: the plug sticks once more for 30 ms at 14.5 s while X_d moves (0.6 mm behind after it)."""
    T, sc = built("insertion_friction_jump")
    t, n = T.buffer("t"), -T.buffer("X_d")[:, 2]
    depth = n.copy()
    if second_stick:
        k0, k1 = round(14.5 / DT), round(14.53 / DT)
        depth[k0:k1] = depth[k0 - 1]
        depth[k1:] -= depth[k1] - depth[k1 - 1] - 0.02 * DT  # the same speed on, 0.6 mm behind
    speed = np.r_[0.0, np.diff(depth)] / DT  # the tip's speed into the hole
    contact = t >= 10.0
    T.buffer("plug_depth")[:] = np.where(contact, depth, T.buffer("plug_depth"))
    T.buffer("in_hole")[:] = T.buffer("plug_depth") > 0
    T.buffer("engaged")[:] = contact & (T.buffer("plug_depth") >= 0.0122)
    T.buffer("plug_speed")[:] = np.where(contact, speed, 0.0)
    past = T.buffer("plug_depth") >= 0.041
    T.buffer("F_friction_target")[:] = np.where(T.buffer("engaged") > 0, np.where(past, 19.5, 9.5), 0.0)
    F_yd = T.buffer("F_yd")
    F = np.where(T.buffer("engaged") > 0, F_yd - 0.5, 0.0)
    held = contact & (np.abs(speed) < 1e-9)
    F[held] = np.minimum(F_yd[held], rest_n)
    F[round(13.051 / DT)] = rest_n  # the first step of the slip
    T.buffer("F_meas")[:] = F
    return T, sc


@pytest.mark.parametrize(("rest_n", "ok"), [(19.5, True), (19.85, True), (20.0, False), (19.15, True), (16.0, False)])
def test_a_static_breakaway_must_let_go_at_its_limit_within_the_tolerance(rest_n, ok):
    """5.2's 19.5 N hold within 2 % (19.11..19.89 N): broken at the limit it passes; held to 20 N (2.6 % beyond) or
    let go at 16 N (18 % short) it fails breakaway_force, and only that."""
    m = verdict(*_jump_run(rest_n))
    (b,) = m["breakaways"]
    assert b["static_limit_n"] == 19.5 and b["force_at_rest_n"] == pytest.approx(rest_n)
    assert b["force_moving_n"] == pytest.approx(rest_n)
    assert m["criteria_failed"] == ([] if ok else ["breakaway_force"]), m["criteria_failed"]


def test_a_second_static_breakaway_fails_the_count():
    """5.2 asks for one breakaway from the 19.5 N hold: a plug that sticks again past the jump (while X_d moves: a
    stick-slip event too) breaks a second static hold, and the count is missed."""
    m = verdict(*_jump_run(second_stick=True))
    assert [b["static_limit_n"] for b in m["breakaways"]] == [19.5, 19.5] and m["stick_slip_events"] == 1
    assert m["criteria_failed"] == ["stick_slip", "static_breakaways"], m["criteria_failed"]


def test_the_spec_is_the_max_over_the_rows_outside_the_settle_windows():
    T, sc = built()
    close = sc.stages[1]
    assert close.settle_s > 0
    k_in = round((close.t_start + close.settle_s) / DT) - 1  # the settle window's last row
    T.buffer("X")[k_in, 1] += 0.01
    m = verdict(T, sc)
    assert m["spec"]["met"] and m["spec"]["max_abs"]["x_m"] == 0.0
    T.buffer("X")[k_in + 1, 1] += 0.0011  # the first row after it: counted, as a max (one row, not a mean)
    m = verdict(T, sc)
    assert not m["spec"]["met"] and m["spec"]["max_abs"]["x_m"] == pytest.approx(0.0011)
    assert m["stages"][1]["errors"]["x_m"]["max"] == pytest.approx(0.0011)
    assert m["spec"]["max_abs_against_X_d"]["x_m"] == pytest.approx(0.0011)
    assert m["success"]  # the spec is not a success criterion: they are reported apart


def test_the_spec_is_judged_on_the_testbeds_x_c_not_the_controllers():
    T, sc = built()
    T.buffer("X")[:, 1] += 0.04
    T.add_channel("controller.X_c", (4,))[:] = T.buffer("X")  # a controller that grades itself
    m = verdict(T, sc)
    assert not m["spec"]["met"] and m["spec"]["controller_X_c"]["agrees"] is False


@pytest.mark.parametrize("coord", ["theta0_rad", "x_m", "y_m", "theta_t_rad"])
def test_the_spec_holds_on_every_coordinate(coord):
    """Liu & Chen 2023, sec. 1: 1e-3 rad on theta0 and theta_t, 1e-3 m on x and y; one settled row 1.1e-3 off on
    any one coordinate misses the spec, 0.9e-3 does not."""
    i = ["theta0_rad", "x_m", "y_m", "theta_t_rad"].index(coord)
    T, sc = built()
    k = round(12.0 / DT)  # in the insert stage, after its settle window
    T.buffer("X")[k, i] += 0.9e-3
    m = verdict(T, sc)
    assert m["spec"]["met"] is True and m["spec"]["max_abs"][coord] == pytest.approx(0.9e-3)
    T.buffer("X")[k, i] += 0.2e-3
    m = verdict(T, sc)
    assert m["spec"]["met"] is False and m["spec"]["max_abs"][coord] == pytest.approx(1.1e-3)


@pytest.mark.parametrize(("offset", "agrees"), [(0.5e-6, True), (2e-6, False)])
def test_the_controllers_own_x_c_agrees_within_a_micrometre(offset, agrees):
    """docs/metrics.md: the controller's X_c agrees with the testbed's within 1e-6 per coordinate."""
    T, sc = built()
    own = T.add_channel("controller.X_c", (4,))
    own[:] = T.buffer("X_c")
    own[9000:, 2] += offset
    c = verdict(T, sc)["spec"]["controller_X_c"]
    assert c["agrees"] is agrees and c["max_abs_difference"]["y_m"] == pytest.approx(offset)


def test_without_a_contact_stage_the_target_is_the_spec_on_the_testbeds_x_c():
    """A compliant controller in free space is on its reference when it follows the testbed's X_c (here 5 mm off X_d
    along n, as a virtual force through K_Bt would move it): the target is met. Following X_d instead of that X_c
    misses it."""
    from spacerobot_mj.core.reference import ReferenceGenerator

    sc = load_scenario("free_space_tracking")
    n = round(sc.duration_s / DT) + 1
    t = np.arange(n) * DT
    ref = ReferenceGenerator(sc, np.array(sc.stages[0].X_d.to)).table(t)
    T = Trajectory(n, {"status": "ok", "controller": "built", "seed": 0})
    for k in T:
        T.buffer(k)[:] = 0.0
    for k in ("t", "stage", "X_d", "X_d_dot", "X_d_ddot", "F_yd"):
        T.buffer(k)[:] = getattr(ref, k)
    T.buffer("X_c")[:] = ref.X_d + 0.005 * np.array([0.0, 0.0, -1.0, 0.0])
    T.buffer("X")[:] = T.buffer("X_c")
    T.length = n
    m = verdict(T, sc)
    assert m["placement"] is None and m["criteria_failed"] == [] and m["spec"]["met"] is True
    T.buffer("X")[:] = ref.X_d
    m = verdict(T, sc)
    assert m["criteria_failed"] == ["target"] and m["spec"]["met"] is False


def test_an_extraction_is_out_through_the_mouth_and_never_beside_the_hole():
    T, sc = built("extraction", plug_depth=np.linspace(0.05, -0.02, 16001))
    T.buffer("in_hole")[:] = T.buffer("plug_depth") > 0
    assert "target" not in verdict(T, sc)["criteria_failed"] and verdict(T, sc)["placement"]["in_hole"]
    T.buffer("in_hole")[3000] = 0.0
    assert "in_hole" in verdict(T, sc)["criteria_failed"]
    T.buffer("in_hole")[3000] = 1.0
    T.buffer("plug_depth")[-1] = 0.001
    assert "target" in verdict(T, sc)["criteria_failed"]


def test_contact_state_shares():
    T, sc = built("insertion_clearance")
    cs = T.add_channel("contact_state", (), "-")
    cs[:] = 0.0
    cs[:4000] = 1.0
    cs[4000:5000] = 2.0
    cs[5000:5500] = 3.0
    m = verdict(T, sc)
    n = T.length
    assert m["contact_states"] == pytest.approx({"free": (n - 5500) / n, "one-point": 4000 / n,
                                                 "two-point": 1000 / n, "jammed": 500 / n})  # fmt: skip


# -- the hole's geometry ---------------------------------------------------------------------------------------


def test_in_the_hole_means_between_the_walls_below_the_mouth_within_the_tilt_limit():
    h = HoleOpening(half_width_m=0.0101, chamfer_m=0.001, depth_m=0.1, plug_radius_m=0.01)
    assert h.tilt_limit_rad == pytest.approx(math.acos(0.01 / 0.0101))
    depth = np.array([0.05, 0.05, 0.0005, 0.05, -0.001, 0.05, 0.105])
    lateral = np.array([0.0, 0.0012, 0.0015, 0.0, 0.0, 0.0, 0.0])
    tilt = np.array([0.0, 0.0, 0.0, 0.2, 0.0, 0.14, 0.0])
    assert h.inside(depth, lateral, tilt).tolist() == [True, False, True, False, False, True, False]


def test_a_round_nose_is_in_the_hole_while_only_its_tip_is_below_the_mouth():
    """A capsule's nose entering off the axis (the tilted grasp of insertion_clearance_tilted: the tip 2 mm off at
    5 mm depth, the nose's side on the chamfer) is in the hole; a flat end there would be on the wall; a tip 12 mm
    off is beside the hole either way. Far below the mouth the nose changes nothing."""
    flat = HoleOpening(half_width_m=0.0101, chamfer_m=0.001, depth_m=0.1, plug_radius_m=0.01)
    round_ = HoleOpening(half_width_m=0.0101, chamfer_m=0.001, depth_m=0.1, plug_radius_m=0.01, nose_radius_m=0.01)
    depth = np.array([0.005, 0.001, 0.05, 0.05])
    lateral = np.array([0.002, 0.012, 0.0012, 0.0])
    zero = np.zeros(4)
    assert round_.inside(depth, lateral, zero).tolist() == [True, False, False, True]
    assert flat.inside(depth, lateral, zero).tolist() == [False, False, False, True]
    # the narrowest room at 5 mm depth is at the chamfer's foot, 1 mm below the mouth: D/2 minus the nose's half
    # width 4 mm above the tip, sqrt(r² - (r - 4 mm)²) = 8 mm (at the mouth: 11.1 - 8.66 mm, more)
    assert round_.gap(np.array([0.005]))[0] == pytest.approx(0.0101 - math.sqrt(0.01**2 - 0.006**2), abs=1e-12)


def test_a_tilted_plug_whose_nose_only_is_below_the_mouth_is_in_the_hole():
    """The tilt bound arccos(d/D) is for a cylinder between the walls (Whitney 1982): while only the round nose is
    below the mouth (tip depth up to chamfer + d/2) the plug may be tilted beyond it, as the tilted grasp enters;
    deeper, the same tilt is not in the hole."""
    h = HoleOpening(half_width_m=0.0101, chamfer_m=0.001, depth_m=0.1, plug_radius_m=0.01, nose_radius_m=0.01)
    tilt = 0.3  # twice the 0.14 rad limit
    assert tilt > 2 * h.tilt_limit_rad
    depth = np.array([0.0005, 0.005, 0.0105, 0.02])
    assert h.inside(depth, np.zeros(4), np.full(4, tilt)).tolist() == [True, True, True, False]


def test_a_tip_above_the_mouth_plane_is_not_in_the_hole_however_close():
    """In the hole means below the mouth: a tip 0.1 mm or 0.5 mm above it, on the axis and aligned, is outside
    (the lateral slack of 1 mm is for contact penetration, not for the depth)."""
    h = HoleOpening(half_width_m=0.0101, chamfer_m=0.001, depth_m=0.1, plug_radius_m=0.01, nose_radius_m=0.01)
    depth = np.array([-0.0005, -0.0001, 0.0001])
    assert h.inside(depth, np.zeros(3), np.zeros(3)).tolist() == [False, False, True]


# -- each recorded channel where it belongs ------------------------------------------------------------------


@pytest.fixture(scope="module")
def hold_run():
    return sr.run(parse_scenario(hold_scenario("nominal_rbf", 2.5), "hold.toml")).trajectory


def test_plug_speed_is_the_rate_of_plug_depth_on_the_same_row(hold_run):
    T = hold_run
    d, v = T["plug_depth"], T["plug_speed"]
    central = (d[2:] - d[:-2]) / (2 * DT)
    same = np.abs(central - v[1:-1]).max()
    late = np.abs(central - v[:-2]).max()
    assert np.abs(v).max() > 0.05 and same < 2e-4 and same < 0.2 * late
    np.testing.assert_allclose(v, T["X_dot"] @ np.array([0.0, 0.0, -1.0, 0.0]), atol=1e-12)


def test_x_dot_and_x_ddot_are_the_rates_of_x_on_the_same_row(hold_run):
    T = hold_run
    for pos, rate in (("X", "X_dot"), ("X_dot", "X_ddot")):
        central = (T[pos][2:] - T[pos][:-2]) / (2 * DT)
        same, late = np.abs(central - T[rate][1:-1]).max(), np.abs(central - T[rate][:-2]).max()
        assert same < 0.5 * late, (pos, same, late)


def test_the_reference_rows_are_the_scenarios_at_their_times(hold_run):
    T = hold_run
    assert np.array_equal(T["t"], np.arange(T.length) * DT)
    assert T["stage"][1999] == 0 and T["stage"][2000] == 1  # the switch at 2.0 s
    np.testing.assert_allclose(T["X_d"][-1], [0.0, 1.6, 0.45, 2.7], atol=1e-12)


def test_the_applied_torque_is_the_command_clipped_and_the_sensed_is_the_true_when_ideal(hold_run):
    T = hold_run
    assert np.abs(T["tau_cmd"]).max() < 50.0  # within every actuator's ctrlrange (+-100, +-50 N m): no clip
    np.testing.assert_array_equal(T["tau"], T["tau_cmd"])
    for c in ("q_theta", "q_theta_dot", "wrist_force", "wrist_torque"):
        np.testing.assert_array_equal(T["sensed." + c], T["true." + c])
    assert np.abs(T["momentum"]).max() < 1e-9


def test_a_saturating_command_is_recorded_as_the_clipped_torque_that_reached_the_joints():
    """The actuators cannot give more than their ctrlrange (+-100 N m, the wrist +-50 N m): ``tau`` and the torque
    metrics are what was applied, ``tau_cmd`` what was asked."""

    class Slam:
        def compute(self, obs, ref):
            return np.array([500.0, -500.0, 500.0, -500.0])

    raw = hold_scenario("pd", 0.005)
    raw["stages"] = [{"name": "move", "t_start": 0.0, "t_end": 0.005, "X_d": {"quintic_to": [0.0, 1.6, 0.45, 2.7]}}]
    r = sr.run(parse_scenario(raw, "slam.toml"), controller=Slam())
    T = r.trajectory
    np.testing.assert_array_equal(T["tau_cmd"], np.tile([500.0, -500.0, 500.0, -500.0], (T.length, 1)))
    np.testing.assert_array_equal(T["tau"], np.tile([100.0, -100.0, 100.0, -50.0], (T.length, 1)))
    assert r.metrics["max_abs_torque_nm"] == 100.0 and r.metrics["max_abs_torque_per_joint_nm"] == [100.0] * 3 + [50.0]


# -- what the verdicts rest on: scenario defaults and bounds, the friction profile -------------------------------


@pytest.mark.parametrize("value", [0.0, -10.0])
def test_a_force_limit_must_be_positive(value):
    """A force limit of 0 N would fail every run that touches the hole: the loader refuses it."""
    with pytest.raises(ScenarioError, match=r"force_limit_n: must be > 0"):
        parse_scenario({**hold_scenario("pd", 2.5), "force_limit_n": value}, "h.toml")


def test_a_negative_force_excess_bar_is_refused():
    """``force_excess_n`` bounds |mean e_F - floor|: a negative bar could never be met."""
    import tomllib

    raw = tomllib.loads(resolve_path("insertion_constant_friction").read_text())
    raw["success"]["force_excess_n"] = -0.1
    with pytest.raises(ScenarioError, match=r"success\.force_excess_n: must be >= 0"):
        parse_scenario(raw, "s.toml")


def test_a_settle_window_longer_than_its_stage_is_refused():
    import tomllib

    raw = tomllib.loads(resolve_path("insertion_constant_friction").read_text())
    raw["stages"][1]["settle_s"] = raw["stages"][1]["t_end"] - raw["stages"][1]["t_start"] + 0.001
    with pytest.raises(ScenarioError, match=r"stages\[1\]\.settle_s: must be <="):
        parse_scenario(raw, "s.toml")


def test_the_extraction_friction_grows_with_the_withdrawn_length():
    """5.3: 9.5 + 100 s N once the plug has broken away, s the length withdrawn (Liu & Chen 2023, 5.3; read as
    docs/scenarios.md says); the fixture's target as the profile asks, deeper = less."""
    from spacerobot_mj.sim.friction import FrictionFixture
    from spacerobot_mj.sim.mjcf import load_model

    model, ix = load_model("extraction")
    sc = load_scenario("extraction")
    fx = FrictionFixture(model, ix, sc.plant.friction)
    fx._depth0, fx._broken = 0.05, True
    assert fx._target(0.05) == pytest.approx(9.5) and fx._target(0.04) == pytest.approx(10.5)
    assert fx._target(0.03) > fx._target(0.04)


# -- the gym reward's terms on a known state ---------------------------------------------------------------------


def test_the_gym_force_term_is_the_error_beyond_the_floor(monkeypatch):
    from spacerobot_mj.core.episode import Episode
    from spacerobot_mj.gym.reward import TruthProbe
    from spacerobot_mj.sim.friction import FrictionState

    ep = Episode(parse_scenario(hold_scenario("pd", 2.1), "h.toml"))
    probe = TruthProbe(ep.plant)
    axis = np.array([0.0, 0.0, -1.0, 0.0])
    monkeypatch.setattr(probe, "wrist_force_along", lambda a, theta=None: 9.0)
    cases = [  # (engaged, speed [m/s], F_yd [N], target [N]) -> force term: |F_yd - F_meas| - floor, floor 0.5
        ((True, 0.01, 10.0, 9.5), 0.5),  # sliding: the floor |F_yd - target| comes off
        ((True, 0.0, 10.0, 9.5), 1.0),  # held: no floor
        ((False, 0.01, 10.0, 9.5), 0.0),  # free: no force term
        ((True, 0.01, 9.2, 9.5), 0.0),  # within the floor: nothing
    ]
    for (engaged, speed, F_yd, target), want in cases:
        probe._depth = 0.02
        ep.plant.fixture_state = FrictionState(target, 0.02 + speed * DT, engaged, False, speed, [], True)
        _, force, _ = probe.terms(np.zeros(4), "plug_tip", axis, F_yd, None, DT)
        assert force == pytest.approx(want), (engaged, speed, F_yd, target)
    ep.close()


def _probe():
    from spacerobot_mj.core.episode import Episode
    from spacerobot_mj.gym.reward import TruthProbe

    ep = Episode(parse_scenario(hold_scenario("pd", 2.1), "h.toml"))
    return ep, TruthProbe(ep.plant)


@pytest.mark.parametrize(("offset", "want"), [([1e-3, 0, 0, 0], 1.0), ([0, 2e-3, 0, 0], 2.0), ([0, 0, -3e-3, 0], 3.0),
                                              ([0, 0, 0, 4e-3], 4.0), ([3e-3, 0, 0, 4e-3], 5.0)])  # fmt: skip
def test_the_gym_tracking_term_counts_spec_tolerances_on_every_coordinate(offset, want):
    """|(X_c - X) / spec| with the spec of Liu & Chen 2023, sec. 1 (1e-3 rad, 1e-3 m): X_c 4 mrad off in theta_t
    is 4; 3 mrad in theta0 and 4 in theta_t is 5 (the Euclidean norm)."""
    ep, probe = _probe()
    X = np.array(probe.X("plug_tip"))
    track, _, _ = probe.terms(X + np.array(offset), "plug_tip", np.array([0.0, 0.0, -1.0, 0.0]), 0.0, None, DT)
    assert track == pytest.approx(want, rel=1e-9)
    ep.close()


def test_the_gym_torque_term_is_of_the_clipped_torque():
    """The torque term is of the torque the actuators can apply: a command 5x beyond every ctrlrange counts as the
    limit itself, 1 per joint."""
    ep, probe = _probe()
    tau = 5.0 * np.asarray(ep.plant.ctrl_hi)
    _, _, torque = probe.terms(np.array(probe.X("plug_tip")), "plug_tip", np.array([0.0, 0.0, -1.0, 0.0]), 0.0, tau,
                               DT)  # fmt: skip
    assert torque == pytest.approx(4.0)
    ep.close()


def test_the_gym_force_term_reads_the_speed_of_this_step(monkeypatch):
    """The floor comes off only while the plug slides: the speed is this step's depth change. A plug that slid in
    the previous step and is held in this one gets no floor."""
    from spacerobot_mj.sim.friction import FrictionState

    ep, probe = _probe()
    axis = np.array([0.0, 0.0, -1.0, 0.0])
    monkeypatch.setattr(probe, "wrist_force_along", lambda a, theta=None: 9.0)
    probe._depth = 0.02
    forces = []
    for depth in (0.02 + 0.01 * DT, 0.02 + 0.01 * DT):  # sliding at 10 mm/s, then held where it got
        ep.plant.fixture_state = FrictionState(9.5, depth, True, False, 0.0, [], True)
        forces.append(probe.terms(np.zeros(4), "plug_tip", axis, 10.0, None, DT)[1])
    assert forces == [pytest.approx(0.5), pytest.approx(1.0)]
    ep.close()


def test_every_channel_has_a_unit_and_a_width():
    assert all(isinstance(u, str) and w >= 1 for w, u, _ in CHANNELS.values())
