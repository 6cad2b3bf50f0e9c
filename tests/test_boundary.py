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
