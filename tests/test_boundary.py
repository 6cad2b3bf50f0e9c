"""The controller package never imports MuJoCo (STYLE.md rule 2)."""

import subprocess
import sys


def test_controller_package_does_not_import_mujoco():
    code = (
        "import sys, spacerobot_mj.model, spacerobot_mj.controllers; "
        "bad = [m for m in sys.modules if m == 'mujoco' or m.startswith('mujoco.')]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_public_api_resolves():
    import spacerobot_mj
    import spacerobot_mj.controllers
    import spacerobot_mj.logging
    import spacerobot_mj.model
    import spacerobot_mj.sim

    for mod in (
        spacerobot_mj,
        spacerobot_mj.model,
        spacerobot_mj.controllers,
        spacerobot_mj.sim,
        spacerobot_mj.logging,
    ):
        for name in mod.__all__:
            assert getattr(mod, name) is not None, f"{mod.__name__}.{name}"
