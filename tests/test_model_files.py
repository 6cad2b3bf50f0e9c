"""Every scene variant compiles and steps 1 s under random torques with no MuJoCo warning."""

import mujoco
import numpy as np
import pytest

from spacerobot_mj.sim import load_model


@pytest.mark.parametrize("variant", ["insertion", "extraction"])
@pytest.mark.parametrize("rigid_pads", [False, True])
def test_scene_steps_without_warnings(variant, rigid_pads):
    model, ix = load_model(variant, rigid_pads=rigid_pads)
    assert model.opt.gravity.tolist() == [0.0, 0.0, 0.0]
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    rng = np.random.default_rng(0)
    for k in range(1000):
        if k % 50 == 0:
            data.ctrl[ix.act_robot] = rng.uniform(-1.5, 1.5, 4)
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos))
    assert all(w.number == 0 for w in data.warning), [(i, w.number) for i, w in enumerate(data.warning)]


def test_missing_name_lists_what_exists():
    from spacerobot_mj.sim.mjcf import ModelNameError, _id

    model, _ = load_model()
    with pytest.raises(ModelNameError, match="theta1"):
        _id(model, mujoco.mjtObj.mjOBJ_JOINT, "theta9", "joint", model.njnt)
