"""What a user meets at the command line: bad input is one line and exit 2 with no folder left behind (fuzzed
with hypothesis), a finished run that misses its success criterion exits 1, one run per folder, default folder
names that tell runs apart, the "wrote" line; plots, the MCAP's time order and the Foxglove layout."""

import contextlib
import io
import os
import subprocess
import sys
import tempfile
import traceback
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from spacerobot_mj import cli
from spacerobot_mj.controllers import REGISTRY
from spacerobot_mj.core.scenario import bundled_scenarios
from tests.helpers import ENV, ROOT, hold_scenario, to_toml

MAX_STDERR_LINES = 3  # the bar: a bad invocation says what is wrong in at most 3 lines
HOLD_S = 2.2  # [s] the hold scenario's 2 s move and 0.2 s of hold: the shortest complete run


def main_in(cwd: Path, argv: list[str]) -> tuple[int, str, str]:
    """``spacerobot-mj ARGV`` in process, in ``cwd``: (exit status, stdout, stderr); an exception that escapes
    is a traceback the user would see, so it fails the test with it."""
    out, err = io.StringIO(), io.StringIO()
    old = Path.cwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = cli.main([str(a) for a in argv])
            except SystemExit as exc:  # argparse
                code = exc.code
    except BaseException:
        pytest.fail(f"traceback from {argv}:\n{traceback.format_exc()}")
    finally:
        os.chdir(old)
    return code, out.getvalue(), err.getvalue()


def assert_clean_refusal(cwd: Path, argv: list[str]) -> None:
    before = sorted(p for p in cwd.rglob("*"))
    code, _, err = main_in(cwd, argv)
    lines = err.strip().splitlines()
    assert code == cli.EXIT_BAD_INPUT, (argv, code, err)
    assert 1 <= len(lines) <= MAX_STDERR_LINES, (argv, err)
    assert "Traceback" not in err
    assert sorted(p for p in cwd.rglob("*")) == before, f"{argv} left {set(cwd.rglob('*')) - set(before)}"


KNOWN_BAD = [
    ["render", "RUN", "--fps", "0"],
    ["render", "RUN", "--fps", "-5"],
    ["render", "nowhere"],
    ["friction", "free_space_tracking"],  # nothing to calibrate: today it left runs/friction-free_space_tracking/
    ["compare", "free_space_tracking", "--controllers", ""],
    ["compare", "free_space_tracking", "--controllers", "pd@sideways"],
    ["compare", "free_space_tracking", "--controllers", "pd,,nominal_rbf"],  # today: the empty name dropped
    ["run", "free_space_tracking", "--controller", "RUN:Name"],  # a folder is not a controller file
    ["run", "free_space_tracking", "--no-output", "--out", "o"],
    ["run", "free_space_tracking", "--set", "omgea=30.0"],
    ["run", "free_space_tracking", "--set", "omega=fast"],
    ["run", "free_space_tracking", "--set", "=3"],
    ["run", "free_space_tracking", "--controller", "nosuch.py:Name"],
    ["run", "free_space_tracking", "--camera", "hole_closeup"],  # --camera needs --video
    ["run", "free_space_tracking", "--video", "--camera", "nosuch"],
    ["run", "free_space_tracking", "--seed", "-1"],
    ["run", "free_space_tracking", "--impedance", "sideways"],
    ["run", "free_space_tracking", "--out", "SCEN/inside-a-file"],
    ["smoke", "--seconds", "nan"],
    ["jamming", "--clearance", "0.7"],
    ["nosuch-command"],
    ["study", "nosuch.toml"],
    ["study", "rerun"],
    ["study", "rerun", "RUN", "x"],
]


@pytest.mark.parametrize("argv", KNOWN_BAD, ids=[" ".join(a) or "empty" for a in KNOWN_BAD])
def test_known_bad_invocations_one_line_exit_2_no_folder(tmp_path, argv):
    (tmp_path / "SCEN").write_text("not a folder")
    (tmp_path / "RUN").mkdir()
    assert_clean_refusal(tmp_path, [a for a in argv])


NAMES = st.text("abcdefghijklmnopqrstuvwxyz_0123456789", min_size=1, max_size=12)
NOT_SCENARIO = NAMES.filter(lambda s: s not in bundled_scenarios())
NOT_CONTROLLER = NAMES.filter(lambda s: s not in REGISTRY)
NOT_SEED = st.one_of(st.integers(max_value=-1).map(str), st.sampled_from(["x", "1.5", "", "nan", "1e3"]))
NOT_FPS = st.one_of(st.integers(max_value=0), st.integers(min_value=241)).map(str) | st.sampled_from(["x", "2.5"])
NOT_OPTION = NAMES.filter(lambda s: s not in ("omega", "zeta", "lam", "admittance", "network"))
BAD_CLEARANCE = st.floats(allow_nan=False).filter(lambda c: not 0 < c < 0.5).map(repr)


@st.composite
def bad_invocations(draw):
    """One invocation with one thing wrong in it (the rest valid), over every command."""
    scen = draw(st.sampled_from(bundled_scenarios()))
    kind = draw(st.integers(0, 11))
    if kind == 0:
        return [draw(st.sampled_from(["run", "compare", "friction", "study"])), draw(NOT_SCENARIO)]
    if kind == 1:
        return ["run", scen, "--seed", draw(NOT_SEED)]
    if kind == 2:
        return ["run", scen, "--controller", draw(NOT_CONTROLLER)]
    if kind == 3:
        return ["run", scen, "--set", f"{draw(NOT_OPTION)}={draw(st.integers())}"]
    if kind == 4:
        return ["run", scen, "--set", draw(st.text(max_size=8).filter(lambda s: "=" not in s))]
    if kind == 5:
        return ["render", "RUN", "--fps", draw(NOT_FPS)]
    if kind == 6:
        return ["compare", scen, "--controllers", ",".join(draw(st.lists(NOT_CONTROLLER, min_size=1, max_size=3)))]
    if kind == 7:
        camera = draw(NAMES.filter(lambda s: s not in ("tracking", "hole_closeup")))
        return ["run", scen, "--camera", camera, *draw(st.sampled_from([[], ["--video"]]))]
    if kind == 8:
        return ["jamming", "--clearance", draw(BAD_CLEARANCE)]
    if kind == 9:
        return [draw(st.sampled_from(["run", "compare", "render", "list", "smoke"])), "--" + draw(NAMES)]
    if kind == 10:
        return ["smoke", "--seconds", draw(st.sampled_from(["-1", "inf", "nan", "x", "1e9"]))]
    return ["run", scen, "--impedance", draw(NAMES.filter(lambda s: s not in ("virtual", "measured")))]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(argv=bad_invocations())
def test_generated_bad_invocations_exit_2_no_traceback_no_folder(argv):
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "RUN").mkdir()  # an empty folder: not a run directory
        assert_clean_refusal(Path(d), argv)


def hold_file(tmp_path: Path, controller: str = "nominal_rbf") -> Path:
    p = tmp_path / f"hold_{controller}.toml"
    p.write_text(to_toml(hold_scenario(controller, duration=HOLD_S)))
    return p


def test_a_finished_run_that_misses_its_criterion_exits_1(tmp_path):
    """rbf with the paper's gains misses the 1e-3 tracking spec of the hold, which is its success criterion."""
    code, out, err = main_in(tmp_path, ["run", hold_file(tmp_path, "rbf"), "--no-output"])
    assert code == cli.EXIT_FAILED, (out, err)
    assert "success criterion" in err
    code, out, err = main_in(tmp_path, ["run", hold_file(tmp_path), "--no-output"])
    assert code == 0, (out, err)


@pytest.mark.slow
def test_plain_seed_and_impedance_runs_share_a_working_folder(tmp_path):
    """Without --out and --force: each run gets its own folder, named after what changes its result."""
    sc = hold_file(tmp_path)
    folders = []
    for extra in ([], ["--seed", "3"], ["--impedance", "virtual"], ["--set", "omega=30.0"]):
        code, out, err = main_in(tmp_path, ["run", sc, "--no-mcap", *extra])
        assert code == 0, (extra, err)
        line = out.strip().splitlines()[-1]
        assert line.startswith("wrote ") and "trajectory.npz" in line and "scenario.toml" in line, line
        folders.append(line.split()[1].rstrip(":"))
    assert len(set(folders)) == 4, folders
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == sorted(Path(f).name for f in folders)


@pytest.mark.slow
def test_the_wrote_line_names_every_file(tmp_path):
    code, out, _ = main_in(tmp_path, ["run", hold_file(tmp_path), "--out", "r"])
    assert code == 0
    written = {str(p.relative_to(tmp_path / "r")) for p in (tmp_path / "r").rglob("*") if p.is_file()}
    line = out.strip().splitlines()[-1]
    assert written and all(f in line for f in written), (written, line)
    assert not (tmp_path / "r" / ".lock").exists()  # the lock goes with the run


@pytest.mark.slow
def test_two_runs_into_one_folder_one_refuses(tmp_path):
    """Started together into one folder (even with --force): one completes, the other exits 2 'in use by'."""
    sc = hold_file(tmp_path)
    cmd = [sys.executable, "-m", "spacerobot_mj.cli", "run", str(sc), "--out", "same", "--force"]
    procs = [subprocess.Popen(cmd, cwd=tmp_path, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]  # fmt: skip
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    codes = sorted(c for c, _ in results)
    assert codes == [0, 2], results
    refused = next(e for c, e in results if c == 2)
    assert "in use by pid" in refused and len(refused.strip().splitlines()) == 1
    assert (tmp_path / "same" / "metrics.json").exists() and (tmp_path / "same" / "run.mcap").exists()


def test_a_refused_run_names_a_holder_that_has_just_taken_the_folder(tmp_path):
    """The holder writes who it is right after it takes the lock; a run refused in between waits for that line
    rather than saying "another run" (seen in CI: two runs started together)."""
    import fcntl
    import threading

    from spacerobot_mj.output import rundir as artifacts

    (tmp_path / "busy").mkdir()
    fd = os.open(tmp_path / "busy" / artifacts.LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # taken, not yet written
    writer = threading.Timer(0.2, lambda: os.write(fd, b"pid 4242 (spacerobot-mj run)\n"))
    writer.start()
    try:
        with pytest.raises(artifacts.RunDirBusyError, match="in use by pid 4242"):
            artifacts.prepare_run_dir(tmp_path / "busy", force=True)
    finally:
        writer.join()
        os.close(fd)


def test_default_run_dir_names_every_result_changing_option():
    args = cli.build_parser().parse_args(["run", "s", "--seed", "3", "--impedance", "virtual", "--set", "omega=30"])
    assert cli.default_run_dir("s", "pd", args) == "runs/s-pd-virtual-seed3-omega=30"
    args = cli.build_parser().parse_args(["run", "s", "--controller", "my/ctrl.py:TaskPD"])
    assert cli.default_run_dir("s", "my/ctrl.py:TaskPD", args) == "runs/s-ctrl.TaskPD"


# -- plots -----------------------------------------------------------------------------------------------------


def synthetic_channels(n: int = 6000) -> dict:
    """A run's plotted channels: a move 20 mm down the hole's axis into the hole with millimetre errors, a virtual
    force spike of 40 N and a net contact spike of 70 N."""
    import numpy as np

    t = np.arange(n) * 1e-3
    X_d = np.stack([0 * t, 1.0 + 0 * t, 0.02 - 0.01 * t, 3.0 + 0 * t], axis=1)
    X_c = X_d + 2e-4
    X = X_c + 1e-5 * np.sin(t)[:, None]
    F_virtual = np.where((t > 3.0) & (t < 3.01), 40.0, 1.0)
    engaged = (t > 2.0).astype(float)
    depth = -X[:, 2]  # the mouth at y = 0, the hole along -y
    contact = 9.5 * engaged + np.where(t > 5.5, 60.0, 0.0)
    return {"t": t, "X": X, "X_d": X_d, "controller.X_c": X_c, "F_yd": 10 + 0 * t, "F_meas": 9.5 * engaged,
            "F_virtual": F_virtual, "F_friction_target": 9.5 * engaged, "engaged": engaged,
            "tau": np.stack([np.sin(t)] * 4, axis=1), "plug_depth": depth, "contact_norm": contact,
            "in_hole": (depth > 0).astype(float)}  # fmt: skip


def test_decimate_keeps_every_extreme():
    import numpy as np

    from spacerobot_mj.output.plots import MAX_POINTS, decimate

    rng = np.random.default_rng(0)
    t, y = np.arange(15001) * 1e-3, rng.normal(size=15001)
    y[7777] = 50.0  # a one-sample spike must survive
    td, yd = decimate(t, y)
    assert len(td) <= MAX_POINTS and np.all(np.diff(td) >= 0)
    assert yd.max() == y.max() and yd.min() == y.min()


@pytest.mark.slow
def test_plots_show_errors_with_the_spec_legends_stage_names_and_no_clipping(tmp_path, monkeypatch):
    import numpy as np

    from spacerobot_mj.output import plots

    figs = {}
    save = plots._save

    def keep(fig, path, title=None):
        figs[path.name] = fig
        fig.canvas.draw()  # limits as saved
        return save(fig, path, title)

    monkeypatch.setattr(plots, "_save", keep)
    T = synthetic_channels()
    context = plots.RunContext(settle=((0.0, 1.0),), force_limit_n=50.0, stopped_at=5.9, status="force_limit")
    paths = plots.plot_run(T, tmp_path, "synthetic", [0.0, 2.0], ["approach", "insert"], context=context)
    assert {p.name for p in paths} == {"pose.png", "errors.png", "force.png", "torques.png"}
    for name, fig in figs.items():
        assert fig.get_size_inches()[0] * fig.dpi >= 1000, name
        for ax in fig.axes:
            assert ax.get_legend() is not None, f"{name}: a panel without a legend"
            texts = {t.get_text() for t in ax.texts}
            assert {"approach", "insert"} <= texts, f"{name}: stage markers without names"
    errors = figs["errors.png"].axes
    assert all(ax.get_yscale() == "log" for ax in errors)
    labels = {t.get_text() for t in errors[1].get_legend().get_texts()}
    assert {"|X − X_d|", "|X − X_c|", "spec 0.001"} <= labels
    force, depth = figs["force.png"].axes
    lo, hi = force.get_ylim()
    assert lo <= np.nanmin(T["F_virtual"]) and hi >= np.nanmax(T["contact_norm"]), "the force plot clips a series"
    for name, fig in figs.items():  # what decided the run, on every figure: the settle window and the stop
        for ax in fig.axes:
            labels = {t.get_text() for t in ax.get_legend().get_texts()}
            assert {"settle window (not in the spec)", "stopped: force_limit"} <= labels, (name, labels)
    labels = {t.get_text() for t in force.get_legend().get_texts()}
    assert {"force limit 50 N", "net contact force on the plug |F| (ground truth)"} <= labels
    lo, hi = depth.get_ylim()
    assert lo <= np.min(T["plug_depth"]) and hi >= np.max(T["plug_depth"]), "the depth plot clips the tip"
    (inside,) = [line for line in depth.lines if line.get_label() == "tip in the hole"]
    y = np.asarray(inside.get_ydata(), dtype=float)
    assert np.isnan(y).any() and np.nanmin(y) > 0, "the in-hole band is drawn outside the hole"


def test_the_depth_plot_cuts_a_long_approach_and_says_where_it_started():
    import matplotlib.pyplot as plt
    import numpy as np

    from spacerobot_mj.output import plots

    fig, ax = plt.subplots()
    depth = np.linspace(-0.52, 0.05, 500)  # half a metre above the mouth, then 50 mm in
    plots._zoom_depth(ax, depth, depth)
    lo, hi = ax.get_ylim()
    plt.close(fig)
    assert -0.05 <= lo < 0.0 and hi >= 0.05, "the hole is not what the panel shows"
    assert any("0.52 m above the mouth" in t.get_text() for t in ax.texts), "the cut is not said"


def test_the_friction_plot_says_mu_and_starts_its_target_where_contact_starts(tmp_path, monkeypatch):
    from types import SimpleNamespace

    import matplotlib.pyplot as plt
    import numpy as np

    from spacerobot_mj.rigs import calibrate

    figs = []
    monkeypatch.setattr(plt, "close", figs.append)  # keep the figure as saved
    case = SimpleNamespace(name="c", profile=SimpleNamespace(kind="constant"), speed_m_s=0.01)
    depth = np.linspace(-0.02, 0.09, 12)
    engaged = depth >= 0.012  # the pads are reached at 12 mm
    rows = [(0.0, d, 9.5 * e, 0.0, 9.5, 0.01, "in", (), bool(e)) for d, e in zip(depth, engaged, strict=True)]
    calibrate._plot([case], [0.001], {("c", 0.001): rows}, tmp_path / "friction.png")
    (ax,) = figs[0].axes
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("μ" in text for text in labels) and not any("mu" in text.split() for text in labels), labels
    (target,) = [line for line in ax.lines if line.get_label() == calibrate.TARGET_LABEL]
    y = np.asarray(target.get_ydata(), dtype=float)
    assert np.isnan(y[~engaged]).all() and (y[engaged] == 9.5).all()


def test_the_readme_commands_table_names_every_command_and_flag():
    """Each subcommand has a row in the README's table that names each of its flags (`--help` aside)."""
    import argparse

    rows = [line for line in (ROOT / "README.md").read_text(encoding="utf-8").splitlines() if line.startswith("| `")]
    (sub,) = [a for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    for name, parser in sub.choices.items():
        row = [r for r in rows if r.startswith(f"| `spacerobot-mj {name}")]
        assert row, f"the README's commands table has no row for {name!r}"
        flags = [o for a in parser._actions for o in a.option_strings if o.startswith("--") and o != "--help"]
        missing = [f for f in flags if f not in row[0]]
        assert not missing, f"README row of {name!r} lacks {missing}"


# -- speed of a whole command --------------------------------------------------------------------------------


@pytest.mark.slow
def test_a_run_without_output_loads_neither_pyav_nor_matplotlib_nor_mcap(tmp_path):
    """What a run's own process imports is paid by every command: a run that writes nothing loads neither the
    MCAP stack (mcap, protobuf), nor matplotlib, nor PyAV (only loaded for --video)."""
    sc = hold_file(tmp_path)
    heavy = ("av", "matplotlib", "mcap", "google.protobuf")
    code = (
        "import sys; from spacerobot_mj import cli; "
        f"rc = cli.main(['run', {str(sc)!r}, '--no-output']); "
        f"print(rc, sorted(m for m in {heavy!r} if m in sys.modules))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "0 []"


def test_trajectory_npz_deflates_only_what_shrinks_and_gives_the_same_bytes_twice(tmp_path):
    """np.savez_compressed took 0.35-0.5 s of a 15 s run's command to shrink noisy float channels by 10-25 %:
    those are stored as they are now, piecewise-constant ones still deflated; np.load reads both alike."""
    import zipfile

    import numpy as np

    from spacerobot_mj.core.trajectory import Trajectory

    n = 5000
    traj = Trajectory(n, {"scenario": "synthetic"})
    traj.length = n
    rng = np.random.default_rng(0)
    traj.buffer("X")[:] = rng.standard_normal((n, 4))  # measured: noise in every mantissa bit
    traj.buffer("stage")[:] = np.repeat([0.0, 1.0], n // 2)  # piecewise constant
    traj.qpos = rng.standard_normal((n, 8))
    a, b = traj.save(tmp_path / "a.npz"), traj.save(tmp_path / "b.npz")
    assert a.read_bytes() == b.read_bytes()  # no member dates from the clock
    kinds = {i.filename: i.compress_type for i in zipfile.ZipFile(a).infolist()}
    assert kinds["X.npy"] == kinds["qpos.npy"] == zipfile.ZIP_STORED
    assert kinds["stage.npy"] == kinds["F_yd.npy"] == zipfile.ZIP_DEFLATED  # F_yd: all NaN, as unrecorded
    back = Trajectory.load(a)
    assert all(np.array_equal(back[k], traj[k], equal_nan=True) for k in traj)
    assert np.array_equal(back.qpos, traj.qpos) and back.meta == traj.meta
    with np.load(a) as z:  # what a user without this package does
        assert np.array_equal(z["X"], traj["X"])


@pytest.mark.slow
@pytest.mark.parametrize(("argv", "status"), [(["list"], 0), (["run", "nosuch"], cli.EXIT_BAD_INPUT)])
def test_the_program_ends_without_the_interpreters_teardown(argv, status):
    """Tearing down numba's, mujoco's and numpy's modules took 0.1-0.25 s after the last file was written: the
    console script skips it (an object left in __main__ is never finalised) but keeps the exit status, what was
    printed and the atexit handlers."""
    code = (
        "import atexit, sys; from spacerobot_mj import cli\n"
        "class Teardown:\n    def __del__(self): print('torn down')\n"
        "left = Teardown(); atexit.register(lambda: print('atexit ran'))\n"
        f"sys.argv = ['spacerobot-mj', *{argv!r}]; cli.console_main()"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=120)
    assert r.returncode == status, r.stderr
    lines = r.stdout.splitlines()
    assert lines[-1] == "atexit ran" and "torn down" not in lines, r.stdout
    assert ("controllers:" in lines) if status == 0 else r.stderr.startswith("error: "), (r.stdout, r.stderr)


@pytest.mark.slow
def test_run_to_dir_draws_the_plots_and_the_run_is_complete(tmp_path):
    """run_to_dir draws the plots after the run; when it returns they are all on disk and the run is complete."""
    import json

    from spacerobot_mj.core.scenario import load_scenario
    from spacerobot_mj.output.run_to_dir import run_to_dir

    out = tmp_path / "r"
    out.mkdir()
    result = run_to_dir(load_scenario(hold_file(tmp_path)), out=out, mcap=False, progress=False)
    assert result.status == "ok"
    pngs = sorted((out / "plots").glob("*.png"))
    assert [p.name for p in pngs] == ["errors.png", "force.png", "pose.png", "torques.png"]
    assert json.loads((out / "metrics.json").read_text())["complete"] is True


# -- one vocabulary ------------------------------------------------------------------------------------------


def test_run_summary_and_compare_use_one_statistic_per_name():
    """The same run: `run`'s summary and `compare`'s table show the same number under the same header (today
    the summary's eF virt was a mean, 9.562, and compare's a max, 14.535)."""
    from spacerobot_mj.rigs.compare import HEADERS, LEGEND, markdown, table_row

    stat = {"max": 14.535, "mean": 9.562, "rms": 10.0}
    errors = {k: dict(stat) for k in HEADERS}
    errors["force_n"] = {**stat, "sliding": {"floor_n": 0.5, "excess_over_floor_n": 0.01}}
    metrics = {"stages": [{"name": "insert", "errors": errors}], "errors": errors, "spec": {"met": True,
               "max_abs": 1e-5}, "success": False, "status": "ok", "wall_time_s": 1.0}  # fmt: skip
    summary = cli._summary(metrics)
    table = markdown("s", {"c": table_row(metrics)})
    head = HEADERS["force_virtual_n"][1]
    assert head in summary and head in table
    assert summary.splitlines()[0].endswith(f"{HEADERS['force_n'][1]} {head}")  # the last two columns
    assert summary.splitlines()[1].split()[-2:] == ["9.562", "14.535"]  # the mean of e_F, the max of e_F virt
    row = next(line for line in table.splitlines() if line.startswith("| **c**"))
    assert "14.535" in row and "9.562" in row  # the max of e_F virt, the mean of e_F
    assert LEGEND in summary and "spec" in LEGEND and "success" in LEGEND


# -- MCAP and the Foxglove layout ------------------------------------------------------------------------------


@pytest.mark.slow
def test_mcap_in_log_time_order_with_a_100hz_state_companion(tmp_path):
    """A streaming reader sees time go forward only (today: chunks overlapped, time ran backwards); /state_100hz
    is /state every 10 ms."""
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    code, _, err = main_in(tmp_path, ["run", hold_file(tmp_path), "--out", "r"])
    assert code == 0, err
    topics, counts, regressions, last = {}, {}, 0, -1
    with open(tmp_path / "r" / "run.mcap", "rb") as f:
        for rec in StreamReader(f).records:
            if isinstance(rec, Channel):
                topics[rec.id] = rec.topic
            elif isinstance(rec, Message):
                regressions += rec.log_time < last
                last = max(last, rec.log_time)
                counts[topics[rec.channel_id]] = counts.get(topics[rec.channel_id], 0) + 1
    assert regressions == 0
    assert {"/state", "/state_100hz", "/tf", "/scene", "/log"} <= set(counts)
    assert counts["/state_100hz"] == -(-counts["/state"] // 10)


# Renamed from ..._the_10ms_topic (eb71a5d): the plots read /state_50hz (20 ms) since the viewers warn above 60 Hz.
def test_layout_titles_for_lichtblick_error_plots_preloading_and_the_20ms_topic():
    import json

    layout = json.loads((ROOT / "foxglove" / "layout.json").read_text())
    panels = layout["configById"]
    for pid, cfg in panels.items():
        assert cfg.get("lichtblickPanelTitle") == cfg["foxglovePanelTitle"], pid  # Lichtblick ignores the other
    values = [p["value"] for cfg in panels.values() for p in cfg.get("paths", []) if p["value"].startswith("/")]
    assert values and all(v.startswith("/state_50hz.") for v in values)  # no high-frequency warning (< 60 Hz)
    assert any(".e_c." in v for v in values) and "/state_50hz.e_F" in values  # X_c − X and the force error
    # what decides a run: the net contact force against the limit, the hole's resistance, the tip in the hole
    assert {f"/state_50hz.{f}" for f in ("contact_norm", "force_limit", "F_resist", "in_hole")} <= set(values)
    assert panels["3D!robot"]["scene"]["transforms"]["enablePreloading"] is True


def test_the_arm_is_not_drawn_white_on_the_viewers_light_background():
    from spacerobot_mj.output.scene import NEAR_WHITE, scene_entities
    from spacerobot_mj.sim.mjcf import load_model

    model, _ = load_model()
    links = [e for e in scene_entities(model) if e.id.startswith("link")]
    colours = [p.color for e in links for kind in ("cubes", "cylinders", "spheres") for p in getattr(e, kind)]
    assert colours and all(min(c.r, c.g, c.b) <= NEAR_WHITE for c in colours)


# -- video ---------------------------------------------------------------------------------------------------

MIN_TASK_PX = 40  # the bar: plug and hole at least this long on the tracking camera [px]
VIDEO_H = 480  # the run's video height [px]


def test_the_tracking_camera_frames_the_plug_and_the_hole():
    """Pinhole scale of the top-down tracking camera at the start: the plug (capsule) and the hole's walls are at
    least 40 px long, and the hole is inside the frame."""
    import math

    import mujoco
    import numpy as np

    from spacerobot_mj.sim.mjcf import load_model

    model, _ = load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    cam = model.camera("tracking").id
    px_per_m = VIDEO_H / (2 * data.cam_xpos[cam][2] * math.tan(math.radians(model.cam_fovy[cam]) / 2))
    plug = model.geom("plug").size
    wall = model.geom("hole_wall_left").size
    assert 2 * (plug[1] + plug[0]) * px_per_m >= MIN_TASK_PX
    assert 2 * wall[1] * px_per_m >= MIN_TASK_PX
    offset = (data.xpos[model.body("hole").id][:2] - data.cam_xpos[cam][:2]) * px_per_m
    assert np.all(np.abs(offset) < [320, 240]), offset


def test_the_carrier_is_shaded_and_the_frame_carries_time_and_stage():
    import mujoco

    from spacerobot_mj.core.scenario import load_scenario
    from spacerobot_mj.output.video import VideoRecorder, burn_in, caption_at
    from spacerobot_mj.sim.mjcf import load_model

    model, _ = load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    with tempfile.TemporaryDirectory() as d, VideoRecorder(model, Path(d) / "v.mp4") as rec:
        image = rec.render(data)
    carrier = image[300:470, 10:300].astype(float).mean(axis=2)  # the carrier's top face, lower left
    assert carrier.max() < 250, "over-exposed"
    assert carrier.max() - carrier.min() > 20, "flat: no shading across the carrier"
    sc = load_scenario("insertion_constant_friction")
    text = caption_at(sc, 11.0)
    assert "11.00 s" in text and sc.stages[-1].name in text
    stamped = burn_in(image, text)
    assert stamped.shape == image.shape and (stamped[:30, :150] != image[:30, :150]).any()


@pytest.mark.slow
def test_compare_and_report_number_their_runs(tmp_path, capsys):
    """Progress lines say "run k/n" across the calls that make up a report (here runs 4 and 5 of 7)."""
    from spacerobot_mj.core.scenario import load_scenario
    from spacerobot_mj.rigs.compare import compare

    compare(load_scenario(hold_file(tmp_path)), ["nominal_rbf", "pd"], tmp_path / "cmp", count=(3, 7))
    err = capsys.readouterr().err
    assert "run 4/7 hold/nominal_rbf" in err and "run 5/7 hold/pd" in err and "run 6/7" not in err


def test_a_study_logs_its_start_first_row_tenths_and_a_line_a_minute(monkeypatch):
    """Off a terminal (a log file): a line at the start, at the first row (its rate and ETA), each tenth, at the
    end, and one at least every LOG_EVERY_S between them, so a million-run study never goes quiet for hours."""
    from spacerobot_mj.output import progress

    now = [100.0]
    monkeypatch.setattr(progress.time, "perf_counter", lambda: now[0])
    out = io.StringIO()
    bar = progress.StudyProgress(1_000_000, 0, stream=out)
    assert out.getvalue().splitlines() == [f"[{' ' * 25}] 0/1000000 runs, 0 failed, 0 missed the spec, 0 runs/min, "
                                           "elapsed 0m00s, ETA ?"]  # fmt: skip
    for k in range(1, 301):  # a row every 0.5 s: 300 rows in 150 s
        now[0] += 0.5
        bar.update(k % 3 != 0, True)
    lines = out.getvalue().splitlines()
    assert len(lines) == 1 + 1 + 2  # the start, the first row, then a line a minute (no tenth in 300 rows)
    assert lines[1].startswith("[") and " 1/1000000 runs, 0 failed," in lines[1] and "120 runs/min" in lines[1]
    assert " 121/1000000 runs, 40 failed," in lines[2] and "ETA 138h52m" in lines[2]  # 60 s after the first
    assert " 241/1000000 runs, 80 failed," in lines[3]
