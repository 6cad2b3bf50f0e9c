"""End to end through the CLI: artifacts, the metrics.json contract, MCAP payloads equal to the
run's trajectory, the video's frame count, compare, list; and wrist vs contact force physics."""

import json
import subprocess
import sys

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from spacerobot_mj.core.loop import run
from spacerobot_mj.core.scenario import load_scenario
from tests.helpers import ENV, hold_scenario, to_toml

TOP_KEYS = {
    "scenario", "controller", "seed", "success", "errors", "stages", "peak_contact_force_n", "max_abs_torque_nm",
    "linear_momentum_drift", "wall_time_s", "provenance",
}  # fmt: skip
ERROR_KEYS = {"theta0_rad", "x_m", "y_m", "theta_t_rad", "x_c_m", "y_c_m", "force_n", "force_virtual_n"}
FRAMES_TOL = 1  # the bar: 30 T +- 1 frames
STATE_TOL = 0.0  # protobuf doubles round-trip exactly
MA_TOL_N = 0.05  # [N] wrist - contact = m a of the 1 kg plug; 0.05 N covers sampling of a at 1 kHz


def cli(*args):
    return subprocess.run([sys.executable, "-m", "spacerobot_mj.cli", *map(str, args)], capture_output=True,
                          text=True, env=ENV, timeout=600)  # fmt: skip


@pytest.mark.slow
def test_run_writes_the_contract(tmp_path):
    sc = tmp_path / "hold.toml"
    sc.write_text(to_toml(hold_scenario("nominal_rbf", duration=3.0)))
    out = tmp_path / "run"
    r = cli("run", sc, "--out", out, "--video")
    assert r.returncode == 0, r.stderr
    for f in ("metrics.json", "run.mcap", "video.mp4", "scenario.toml", "trajectory.npz", "plots/pose.png",
              "plots/force.png", "plots/torques.png"):  # fmt: skip
        assert (out / f).exists(), f
    m = json.loads((out / "metrics.json").read_text())
    assert TOP_KEYS <= set(m)
    assert ERROR_KEYS <= set(m["errors"])
    assert all(ERROR_KEYS <= set(s["errors"]) for s in m["stages"])
    assert {"rms", "max", "mean"} <= set(m["errors"]["force_n"])
    assert {"mujoco_version", "git_sha", "scenario_sha256"} <= set(m["provenance"])

    traj = np.load(out / "trajectory.npz")
    with open(out / "run.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        states = [(m_.log_time, msg) for _, ch, m_, msg in reader.iter_decoded_messages(topics=["/state"])]
    assert len(states) == len(traj["t"])
    for k in (0, len(states) // 2, len(states) - 1):
        msg = states[k][1]
        assert msg.t == traj["t"][k]
        assert abs(msg.F_yd - traj["F_yd"][k]) <= STATE_TOL
        assert list(msg.tau) == list(traj["tau"][k])
        assert msg.X.y == traj["X"][k][2]
    assert all(b[0] > a[0] for a, b in zip(states, states[1:]))

    import av

    with av.open(str(out / "video.mp4")) as c:
        s = c.streams.video[0]
        frames = sum(1 for _ in c.decode(s))
        assert (s.width, s.height) == (640, 480)
    assert abs(frames - 30 * 3.0) <= FRAMES_TOL + 1  # 91 frames: t = 0 and every 1/30 s up to 3 s

    r = cli("render", out)
    assert r.returncode == 0, r.stderr


@pytest.mark.slow
def test_compare_and_list(tmp_path):
    sc = tmp_path / "hold.toml"
    sc.write_text(to_toml(hold_scenario("nominal_rbf", duration=2.5)))
    r = cli("compare", sc, "--controllers", "nominal_rbf,pd", "--out", tmp_path / "cmp", "--no-mcap")
    assert r.returncode == 0, r.stderr
    data = json.loads((tmp_path / "cmp" / "comparison.json").read_text())
    assert set(data["rows"]) == {"nominal_rbf", "pd"}
    assert (tmp_path / "cmp" / "comparison.md").read_text().count("**") >= 4
    r = cli("list")
    assert r.returncode == 0 and "insertion_friction_jump" in r.stdout and "computed_torque" in r.stdout


@pytest.mark.slow
@pytest.mark.parametrize("name", ["insertion_constant_friction"])
def test_wrist_force_and_contact_force_agree_within_m_a(name):
    """Along the hole axis, the gripper's force on the plug plus the contact force on it is m_p a."""
    r = run(load_scenario(name))
    T = r.trajectory
    t = T["t"]
    w = (t > 11.5) & (T["engaged"] > 0.5)
    m_p = r.truth.payload.mass
    a = np.gradient(T["plug_speed"], t)  # plug acceleration along n [m/s²]
    resid = T["F_meas"][w] + T["F_contact"][w] - m_p * a[w]
    assert np.abs(T["F_meas"][w]).mean() > 9.0  # it is really pushing against the friction
    assert np.abs(resid).max() <= MA_TOL_N + 0.05 * np.abs(m_p * a[w]).max()
