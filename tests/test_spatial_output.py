"""A spatial run's video, plots and comparison table (`run SPATIAL --video`, `compare SPATIAL`)."""

import json

import av
import numpy as np
import pytest

from spacerobot_mj.cli import main
from spacerobot_mj.core.scenario import load_scenario
from spacerobot_mj.core.spatial_run import run_spatial, save_spatial
from spacerobot_mj.core.tomlw import dumps
from spacerobot_mj.rigs.spatial_compare import markdown, spatial_row
from tests import helpers

VIDEO_FPS = 30  # [1/s] the recorder's default rate (one frame every 1/30 s of the run, the last row included)


def short(name: str, seconds: float = 0.3):
    """The scenario cut to its first ``seconds`` [s] (one stage)."""
    return helpers.short(name, seconds)


@pytest.mark.slow
def test_a_spatial_run_saves_its_video_and_plots(tmp_path):
    sc = short("spatial_insertion_constant_friction")
    result = run_spatial(sc)
    files = save_spatial(result, tmp_path, video=True, plots=True, camera="hole_closeup")
    names = {p.name for p in files}
    assert {"video.mp4", "errors.png", "force.png", "torques.png"} <= names
    with av.open(str(tmp_path / "video.mp4")) as c:
        frames = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
    assert len(frames) == round(sc.duration_s * VIDEO_FPS) + 1 and frames[0].shape == (480, 640, 3)
    assert frames[-1].std() > 5.0  # a picture, not a blank buffer
    assert all((tmp_path / "plots" / f"{n}.png").stat().st_size > 10_000 for n in ("errors", "force", "torques"))


def test_run_video_checks_the_spatial_cameras(capsys):
    code = main(["run", "spatial_insertion_constant_friction", "--video", "--camera", "overhead", "--no-output"])
    err = capsys.readouterr().err
    assert code == 2 and "unknown camera 'overhead'" in err and "hole_closeup" in err and "tracking" in err


def test_the_spatial_comparison_row_and_table():
    m = {"spec": {"max_abs": {"position_m": [1e-4, 2e-4, 0.0], "orientation_rad": [0.0, 0.0, 3e-4],
                              "attitude_rad": [0.0, 0.0, 7e-6]}, "met": True},
         "stages": [{"errors": {"force_n": None}}, {"errors": {"force_n": {"mean": 0.5, "max": 1.0}}},
                    {"errors": {"force_n": {"mean": 0.86, "max": 9.8}}}],
         "linear_momentum_drift_in_contact": 2.2e-12, "success": False, "status": "ok",
         "criteria_failed": ["target"]}  # fmt: skip
    row = spatial_row(m)
    assert row["position_m"] == [1e-4, 2e-4, 0.0] and row["force_mean_n"] == 0.86 and not row["success"]
    md = markdown("s", {"a": row})
    assert "| **a** | 1.0e-04 / 2.0e-04 / 0.0e+00 |" in md and "0.860" in md and "no (target)" in md


def test_compare_without_controllers_runs_the_robots_own_set():
    """`compare` without --controllers: the planar set on a planar scenario, every bundled spatial controller on a
    spatial one (the planar default names controllers a spatial scenario cannot load)."""
    from spacerobot_mj.cli import COMPARE_DEFAULT, compare_controllers
    from spacerobot_mj.controllers.spatial_loading import SPATIAL_CONTROLLERS, load_spatial_controller

    spatial = compare_controllers(load_scenario("spatial_extraction"), None)
    assert spatial == list(SPATIAL_CONTROLLERS) and all(load_spatial_controller(n) for n in spatial)
    assert compare_controllers(load_scenario("extraction"), None) == COMPARE_DEFAULT.split(",")
    assert compare_controllers(load_scenario("extraction"), "pd, rbf") == ["pd", "rbf"]


@pytest.mark.slow
def test_compare_runs_each_spatial_controller(tmp_path, capsys):
    sc = short("spatial_insertion_constant_friction")
    path = tmp_path / "short.toml"
    path.write_text(dumps(sc.raw))
    out = tmp_path / "cmp"
    code = main(["compare", str(path), "--controllers", "spatial_nominal,spatial_pd", "--out", str(out), "--no-mcap"])
    assert code == 0, capsys.readouterr().err
    data = json.loads((out / "comparison.json").read_text())
    assert list(data["rows"]) == ["spatial_nominal", "spatial_pd"] and data["model"] == "spatial_robot"
    for name in data["rows"]:
        m = json.loads((out / name / "metrics.json").read_text())
        assert m["controller"] == name and data["rows"][name]["position_m"] == m["spec"]["max_abs"]["position_m"]
        assert (out / name / "plots" / "errors.png").exists()
    A, B = (np.load(out / n / "trajectory.npz")["tau"] for n in data["rows"])
    assert np.abs(A - B).max() > 1e-3  # two different laws ran
    assert "**spatial_pd**" in (out / "comparison.md").read_text()
    bad = main(["compare", str(path), "--controllers", "spatial_nominal@virtual", "--out", str(tmp_path / "x")])
    assert bad == 2
