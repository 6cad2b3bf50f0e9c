"""The hole fixture's friction does not hang on the pads' soft-contact parameters (docs/contact.md).

Sliding friction is contact (pads pressed with a saturated clamp, F = 2 mu N); a static hold is the hole
lock (a tendon with frictionloss, solved by noslip) that engages while the plug is stuck. The full table
over every perturbation is `python -m spacerobot_mj.rigs.calibrate sensitivity OUT`.
"""

import mujoco
import numpy as np
import pytest

from spacerobot_mj.core.loop import run
from spacerobot_mj.core.scenario import load_scenario
from spacerobot_mj.rigs import calibrate as C
from spacerobot_mj.sim.friction import (
    CLAMP_OPEN_DEPTH_M,
    FULL_ENGAGEMENT_DEPTH_M,
    LOCK_TENDON,
    FrictionProfile,
    clamp_closure,
)

MOMENTUM_MAX = 1e-9  # [kg m/s] the bar: total linear momentum drift over a whole scenario, contact included
CORNERS = [p for p in C.PERTURBATIONS if p.name in ("soft corner", "stiff corner")]


@pytest.mark.slow
@pytest.mark.parametrize("perturbation", CORNERS, ids=lambda p: p.name)
def test_friction_on_target_at_the_corners_of_the_pad_contact_ranges(perturbation, tmp_path):
    """solref 0.03 / 0.01 s, solimp width 1 mm, impratio 10, clamp stiffness x0.5 / x2 at once."""
    r = C.calibrate(C.CASES, (0.001,), tmp_path, plot=False, spec_edit=perturbation.edit)
    assert C.bar_failures(r) == [], r


def test_the_lock_holds_a_stuck_plug_exactly_and_lets_go_at_breakaway():
    rig = C.Rig(0.001, FrictionProfile("extraction"))
    m, d, fx = rig.model, rig.data, rig.fixture
    lock = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, LOCK_TENDON)
    condim = m.geom_condim[rig.ix.geom_pads].copy()
    rig.place(C.EXTRACTION_START_DEPTH_M)
    rig.run_servo(0.0, "settle", lambda r: r[0] >= C.SETTLE_S)
    fx.reset(d)
    rig.step("settle")
    assert fx.locked and m.tendon_frictionloss[lock] == 18.5
    assert (m.geom_condim[rig.ix.geom_pads] == 1).all()  # the pads press but hold nothing while locked
    rig.to_force_mode()
    d.ctrl[rig.act_push] = -18.0  # pull out with 97 % of the static limit for 0.5 s: not a micrometre
    depth0 = fx.depth(d)
    for _ in range(500):
        rig.step("hold")
    assert abs(fx.depth(d) - depth0) < 1e-9 and fx.locked
    d.ctrl[rig.act_push] = -19.0
    while "breakaway" not in rig.step("pull")[7]:
        assert d.time < 5.0
    assert not fx.locked and m.tendon_frictionloss[lock] == 0.0
    assert (m.geom_condim[rig.ix.geom_pads] == condim).all()


def test_clamp_closure():
    assert clamp_closure(0.0) == clamp_closure(CLAMP_OPEN_DEPTH_M) == 0.0
    assert clamp_closure(FULL_ENGAGEMENT_DEPTH_M) == clamp_closure(0.1) == 1.0
    assert clamp_closure(0.5 * (CLAMP_OPEN_DEPTH_M + FULL_ENGAGEMENT_DEPTH_M)) == pytest.approx(0.5)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["insertion_constant_friction", "insertion_friction_jump", "extraction"])
def test_linear_momentum_conserved_over_the_whole_scenario(name):
    """The bar of docs/contact.md, "Momentum": <= 1e-9 kg m/s from start to end, contact included."""
    r = run(load_scenario(name))
    assert r.status == "ok"
    drift = np.linalg.norm(r.trajectory["momentum"], axis=1)
    assert np.nanmax(drift) <= MOMENTUM_MAX
