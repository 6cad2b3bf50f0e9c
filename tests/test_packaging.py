"""The package as installed: its data found through importlib.resources, nothing set or written on import, the
numba cache outside the package, and a scenario name that a folder in the working directory cannot shadow."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

import spacerobot_mj as sr
from spacerobot_mj import resources
from spacerobot_mj.core.scenario import ScenarioError, bundled_scenarios, load_scenario, resolve_path
from tests.helpers import ENV, ROOT

PKG = Path(sr.__file__).resolve().parent


def _python(code: str, env: dict | None = None, cwd: Path | None = None) -> str:
    r = subprocess.run([sys.executable, "-c", code], env=env or ENV, cwd=cwd, capture_output=True, text=True,
                       timeout=120)  # fmt: skip
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def test_the_bundled_data_are_the_repositorys_folders_reached_from_the_package():
    data = resources.data_dir()
    assert data.resolve().is_relative_to(ROOT) and str(data).startswith(str(PKG))  # the package's own folder
    assert bundled_scenarios() == sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml"))
    assert resources.bundled("studies") == sorted(p.stem for p in (ROOT / "studies").glob("*.toml"))
    assert (data / "models").resolve() == (ROOT / "models").resolve()
    assert resources.layout_path().read_bytes() == (ROOT / "foxglove" / "layout.json").read_bytes()
    no_camera = (ROOT / "foxglove" / "layout_no_camera.json").read_bytes()
    assert resources.layout_path(camera=False).read_bytes() == no_camera


@pytest.mark.slow
def test_importing_the_package_sets_no_environment_and_rendering_picks_its_context():
    env = {k: v for k, v in ENV.items() if k != "MUJOCO_GL"}
    code = (
        "import os, mujoco, spacerobot_mj, spacerobot_mj.sim.plant\n"
        "print('MUJOCO_GL' in os.environ)\n"
        "from spacerobot_mj.sim.mjcf import load_model\n"
        "from spacerobot_mj.output.camera import Camera\n"
        "m, _ = load_model(); d = mujoco.MjData(m); mujoco.mj_resetDataKeyframe(m, d, 0); mujoco.mj_forward(m, d)\n"
        "c = Camera(m, 64, 48); img = c.render(d); c.close()\n"
        "print(os.environ['MUJOCO_GL'], img.shape, int(img.max()) > 0)\n"
    )
    assert _python(code, env).splitlines() == ["False", "egl (48, 64, 3) True"]


def test_the_kernel_cache_lives_in_the_users_cache_folder(tmp_path):
    from spacerobot_mj.model import _jit

    assert not _jit.CACHE_DIR.is_relative_to(PKG)
    out = _python("from spacerobot_mj.model._jit import CACHE_DIR; print(CACHE_DIR)",
                  {**ENV, "SPACEROBOT_MJ_CACHE": str(tmp_path)})  # fmt: skip
    assert Path(out).parent == tmp_path / "numba"


def test_a_scenario_is_a_file_only_if_it_is_one(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "insertion_constant_friction").mkdir()  # a folder named like a bundled scenario
    assert load_scenario("insertion_constant_friction").source == str(
        resources.scenario_path("insertion_constant_friction")
    )
    run = tmp_path / "some_run"
    run.mkdir()
    (run / "scenario.toml").write_text(resources.scenario_path("extraction").read_text())
    assert resolve_path("some_run") == Path("some_run") / "scenario.toml"  # a run folder: rerun that run
    assert load_scenario("some_run").name == "extraction"
    (tmp_path / "empty").mkdir()
    with pytest.raises(ScenarioError, match="a folder without scenario.toml"):
        load_scenario("empty")
    with pytest.raises(ScenarioError, match="file not found.*bundled name"):
        load_scenario("no_such_scenario")
    assert os.getcwd() == str(tmp_path)
