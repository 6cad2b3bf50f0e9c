"""What a result records of the inputs that shaped it (the controller's spec, options, source file and its hash,
the seed, the scenario as run), where a controller's failure was raised, and that a scenario file runs no code
without consent."""

import hashlib
import json
import subprocess
import sys

import numpy as np
import pytest

import spacerobot_mj as sr
from spacerobot_mj import cli as cli_mod
from spacerobot_mj.controllers import ControllerError
from tests.helpers import ENV, ROOT, hold_scenario, to_toml

EXAMPLE = ROOT / "examples" / "my_controller.py"

BROKEN = '''import numpy as np


class Breaks:
    """Zero torques until step 40, then a ZeroDivisionError from a helper."""

    def reset(self, belief, dt):
        self.k = 0

    def compute(self, obs, ref):
        self.k += 1
        if self.k > 40:
            return self.helper()
        return np.zeros(4)

    def helper(self):
        return 1 / 0  # line 17
'''


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "spacerobot_mj.cli", *map(str, args)], capture_output=True,
                          text=True, env=ENV, cwd=cwd, timeout=600)  # fmt: skip


def short_raw(controller="nominal_rbf", duration=0.3) -> dict:
    """:func:`hold_scenario` cut to ``duration`` [s]: the move's first 0.2 s, then a hold."""
    raw = hold_scenario(controller, duration=duration + 2.0)
    raw["duration_s"] = duration
    move, hold = raw["stages"]
    move["t_end"] = hold["t_start"] = 0.2
    hold["t_end"] = duration
    hold["X_d"] = {"points": [[0.2, 0.0, 1.6, 0.45, 2.7], [duration, 0.0, 1.6, 0.45, 2.7]]}
    return raw


def short(tmp_path, controller="nominal_rbf", duration=0.3) -> sr.Scenario:
    path = tmp_path / "s.toml"
    path.write_text(to_toml(short_raw(controller, duration)))
    return sr.load_scenario(path)


def test_a_file_controller_is_recorded_with_its_options_its_file_and_its_hash(tmp_path):
    ctrl = tmp_path / "mine.py"
    ctrl.write_text(EXAMPLE.read_text())
    r = sr.run(short(tmp_path), controller=f"{ctrl}:TaskPD", options={"kp": [400.0] * 4}, seed=7)
    prov = r.metrics["provenance"]
    assert prov["seed"] == 7
    c = prov["controller"]
    assert c["spec"] == f"{ctrl}:TaskPD" and c["kind"] == "file" and c["options"] == {"kp": [400.0] * 4}
    assert c["source"] == str(ctrl) and c["source_sha256"] == hashlib.sha256(ctrl.read_bytes()).hexdigest()
    assert r.trajectory.meta["provenance"]["controller"] == c  # the trajectory (and so the MCAP) says the same
    ctrl.write_text(EXAMPLE.read_text() + "\n# edited\n")  # an edit changes the recorded hash
    r2 = sr.run(short(tmp_path), controller=f"{ctrl}:TaskPD", options={"kp": [400.0] * 4}, seed=7)
    assert r2.metrics["provenance"]["controller"]["source_sha256"] != c["source_sha256"]


def test_a_bundled_controller_is_recorded_by_name_and_options(tmp_path):
    r = sr.run(short(tmp_path), options={"omega": 30.0})
    c = r.metrics["provenance"]["controller"]
    assert c["kind"] == "bundled" and c["spec"] == "nominal_rbf" and c["source"] is None
    assert c["options"] == {"omega": 30.0}
    assert {"package_version", "git_sha", "git_dirty", "mujoco_version"} <= set(r.metrics["provenance"])


@pytest.mark.slow
def test_the_run_folders_scenario_toml_reruns_the_run_with_its_controller_options_and_seed(tmp_path):
    sc_path = tmp_path / "s.toml"
    raw = short_raw(duration=0.6)
    raw["sensors"] = {"preset": "realistic"}  # noise: the seed matters
    sc_path.write_text(to_toml(raw))
    out = tmp_path / "run"
    r = cli("run", sc_path, "--set", "omega=30.0", "--seed", "11", "--out", out, "--no-mcap")
    assert r.returncode in (0, cli_mod.EXIT_FAILED), r.stderr  # finished (a 0.2 s move may miss the spec)
    first = json.loads((out / "metrics.json").read_text())
    assert first["provenance"]["controller"]["options"] == {"omega": 30.0} and first["provenance"]["seed"] == 11
    again = sr.run(sr.load_scenario(out / "scenario.toml"))  # no flags: the folder says how it was run
    traj = np.load(out / "trajectory.npz")
    assert np.array_equal(again.trajectory["X"], traj["X"]) and np.array_equal(again.trajectory["F_meas"],
                                                                               traj["F_meas"])  # fmt: skip


@pytest.mark.slow
def test_a_controller_exception_names_its_file_and_line_and_keeps_the_traceback(tmp_path):
    ctrl = tmp_path / "breaks.py"
    ctrl.write_text(BROKEN)
    out = tmp_path / "run"
    r = cli("run", short(tmp_path).source, "--controller", f"{ctrl}:Breaks", "--out", out, "--no-mcap")
    assert r.returncode == cli_mod.EXIT_DIVERGED, r.stderr  # the run stopped early
    line = f"{ctrl}:17 in helper"
    assert line in r.stderr, r.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "controller_error" and line in m["message"]
    text = (out / "error.txt").read_text()
    assert "ZeroDivisionError" in text and f'File "{ctrl}", line 17, in helper' in text
    assert f'File "{ctrl}", line 13, in compute' in text  # the whole traceback, not only the last frame


def test_debug_lets_the_controllers_exception_through_after_the_files_are_closed(tmp_path):
    ctrl = tmp_path / "breaks.py"
    ctrl.write_text(BROKEN)
    with pytest.raises(ZeroDivisionError):
        sr.run(short(tmp_path), controller=f"{ctrl}:Breaks", debug=True)
    r = sr.run(short(tmp_path), controller=f"{ctrl}:Breaks")  # without: a status and a message
    assert r.status == "controller_error" and "ZeroDivisionError" in r.traceback


@pytest.mark.slow
def test_a_scenario_naming_a_controller_file_runs_it_only_with_consent(tmp_path):
    ctrl = tmp_path / "mine.py"
    ctrl.write_text(EXAMPLE.read_text() + "\nopen(__file__ + '.ran', 'w').close()\n")  # leaves a mark if imported
    sc = short(tmp_path, controller="mine.py:TaskPD")
    with pytest.raises(ControllerError, match=f"would import and run the code of {ctrl}"):
        sr.run(sc)
    assert not (tmp_path / "mine.py.ran").exists(), "the file's code ran without consent"
    out = tmp_path / "run"
    r = cli("run", sc.source, "--out", out)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and str(ctrl) in r.stderr, r.stderr
    assert "--allow-code" in r.stderr and not out.exists() and not (tmp_path / "mine.py.ran").exists()
    r = cli("run", sc.source, "--out", out, "--no-mcap", "--allow-code")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "mine.py.ran").exists()
    assert sr.run(sc, allow_code=True).status == "ok"
    assert sr.run(sc, controller="mine.py:TaskPD").status == "ok"  # named by the caller: the caller's consent


@pytest.mark.slow
def test_a_run_of_a_file_controller_reruns_from_its_folder_anywhere_with_consent(tmp_path):
    (tmp_path / "src").mkdir()
    ctrl = tmp_path / "src" / "mine.py"
    ctrl.write_text(EXAMPLE.read_text())
    sc = short(tmp_path)
    out = tmp_path / "run"
    r = cli("run", sc.source, "--controller", "src/mine.py:TaskPD", "--out", out, "--no-mcap", cwd=tmp_path)
    assert r.returncode in (0, cli_mod.EXIT_FAILED), r.stderr
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    r = cli("run", out, "--no-output", cwd=elsewhere)  # the folder names code: not without consent
    assert r.returncode == cli_mod.EXIT_BAD_INPUT and str(ctrl) in r.stderr, r.stderr
    again = sr.run(sr.load_scenario(out / "scenario.toml"), allow_code=True)
    assert np.array_equal(again.trajectory["X"], np.load(out / "trajectory.npz")["X"])
    assert again.metrics["provenance"]["controller"]["source_sha256"] == hashlib.sha256(ctrl.read_bytes()).hexdigest()


def test_no_output_and_an_output_folder_contradict(tmp_path):
    r = cli("run", short(tmp_path).source, "--no-output", "--out", tmp_path / "o")
    assert r.returncode == cli_mod.EXIT_BAD_INPUT and "--no-output" in r.stderr and not (tmp_path / "o").exists()


def test_save_never_mixes_two_runs_in_one_folder(tmp_path):
    out = tmp_path / "saved"
    first = sr.run(short(tmp_path), seed=1)
    first.save(out, mcap=False, plots=False)
    (out / "video.mp4").write_bytes(b"the earlier run's video")  # as if saved with video=True
    (out / "notes.txt").write_text("mine")
    second = sr.run(short(tmp_path), options={"omega": 30.0})
    with pytest.raises(FileExistsError, match="holds a run already"):
        second.save(out, mcap=False, plots=False)
    assert json.loads((out / "metrics.json").read_text())["provenance"]["seed"] == 1  # untouched
    second.save(out, mcap=False, plots=False, overwrite=True)
    m = json.loads((out / "metrics.json").read_text())
    assert m["provenance"]["controller"]["options"] == {"omega": 30.0}
    assert not (out / "video.mp4").exists() and (out / "notes.txt").read_text() == "mine"
