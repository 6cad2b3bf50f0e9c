"""`spacerobot-mj run` and `spacerobot-mj friction` on spatial scenarios."""

import json
import subprocess
import sys

import numpy as np
import pytest

from spacerobot_mj.core.tomlw import dumps
from tests.helpers import short_raw

SPATIAL = ("spatial_insertion_constant_friction", "spatial_insertion_friction_jump", "spatial_extraction")
FRICTION_BAR = 0.02  # the bar: every kinetic and static figure within 2 % of its target


def cli(*args: str, timeout: float = 300):
    return subprocess.run([sys.executable, "-m", "spacerobot_mj.cli", *args], capture_output=True, text=True,
                          timeout=timeout)  # fmt: skip


@pytest.mark.slow
def test_run_writes_a_spatial_run(tmp_path):
    raw = short_raw("spatial_insertion_constant_friction", 0.3)
    path = tmp_path / "short.toml"
    path.write_text(dumps(raw))
    r = cli("run", str(path), "--out", str(tmp_path / "run"))
    assert r.returncode in (0, 1), r.stderr
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert m["model"] == "spatial_robot" and m["controller"] == "spatial_nominal" and m["status"] == "ok"
    assert set(m["spec"]["max_abs"]) == {"position_m", "orientation_rad", "attitude_rad"}
    A = np.load(tmp_path / "run" / "trajectory.npz")
    assert A["tau"].shape == (301, 9) and A["p"].shape == (301, 3)
    assert "spatial_robot" in (tmp_path / "run" / "scenario.toml").read_text()
    bad = cli("run", str(path), "--controller", "nominal_rbf", "--no-output")
    assert bad.returncode == 2 and "unknown spatial controller" in bad.stderr


@pytest.mark.slow
@pytest.mark.parametrize("name", SPATIAL)
def test_friction_measures_the_spatial_hole_within_two_percent(name, tmp_path):
    r = cli("friction", name, "--out", str(tmp_path / "fr"))
    assert r.returncode == 0, r.stderr
    res = json.loads((tmp_path / "fr" / "friction.json").read_text())
    assert res["model"] == "spatial_robot" and res["dt_s"] == 0.001
    figures = [(s["measured_n"], s["target_n"]) for s in res["segments"] if s["target_n"] > 0]
    figures += [(s["breakaway_n"], s["target_n"]) for s in res["static"]]
    assert figures and all(abs(got - want) <= FRICTION_BAR * want for got, want in figures), figures
    want = {"spatial_insertion_constant_friction": 9.5, "spatial_insertion_friction_jump": 19.5,
            "spatial_extraction": 18.5}[name]  # fmt: skip
    assert any(abs(t - want) < 1e-9 for _, t in figures)
