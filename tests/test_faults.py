"""Faults while writing output: one line naming the file and the OS error, exit 4, every file written completely
kept; bad input found before the run removes only a folder it left empty; Ctrl-C in the API stops a loop of runs
after closing the run's files."""

from __future__ import annotations

import contextlib
import errno
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from spacerobot_mj import cli
from spacerobot_mj.core.loop import RunInterrupted, run
from spacerobot_mj.core.scenario import parse_scenario
from spacerobot_mj.core.trajectory import Trajectory
from spacerobot_mj.output import RunSink

from .helpers import ENV, ROOT, hold_scenario, to_toml

TMPFS_MB = 7  # 5.1's run.mcap (4.7 MB) fits, its trajectory.npz (9.2 MB) does not


def _hold(tmp_path: Path, duration: float = 2.5) -> Path:
    path = tmp_path / "hold.toml"
    path.write_text(to_toml(hold_scenario("pd", duration=duration)))
    return path


def _one_line(err: str) -> str:
    """The one error line of a command's stderr (besides its progress lines), and no traceback."""
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.slow
def test_a_file_that_cannot_be_written_is_one_line_exit_4_and_the_rest_is_kept(tmp_path, monkeypatch, capsys):
    """trajectory.npz cannot be written (ENOSPC): exit 4, one line naming it; metrics.json (written first), the
    MCAP, scenario.toml and the plots are there; no half-written trajectory.npz, no temporary file."""

    def full(self, path):
        Path(path).write_bytes(b"x" * 1000)  # a part was written when the disk filled
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Trajectory, "save", full)
    out = tmp_path / "run"
    rc = cli.main(["run", str(_hold(tmp_path)), "--out", str(out)])
    line = _one_line(capsys.readouterr().err)
    assert rc == cli.EXIT_OUTPUT == 4
    assert line.startswith(f"error: cannot write {out / 'trajectory.npz'}: [Errno 28] No space left on device")
    assert "kept" in line and "metrics.json" in line
    assert json.loads((out / "metrics.json").read_text())["status"] == "ok"
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "plots", "run.mcap", "scenario.toml"]
    assert len(list((out / "plots").glob("*.png"))) == 4
    with open(out / "run.mcap", "rb") as f:
        assert make_reader(f).get_summary() is not None


def test_a_folder_that_vanishes_mid_run_is_exit_4_not_bad_input(tmp_path, capsys):
    """The run folder is removed while the run writes into it: exit 4 (not 2, "bad input"), one line."""

    class Vanish:
        def start(self, info):
            pass

        def block(self, traj, k0, k1):
            if k0 == 500:
                shutil.rmtree(out)

        def close(self, traj, status):
            pass

    from spacerobot_mj.output import run_to_dir

    out = tmp_path / "run"
    original = run_to_dir.run

    def run_with_vanish(*args, sinks=(), **kw):
        return original(*args, sinks=[*sinks, Vanish()], **kw)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(run_to_dir, "run", run_with_vanish)
        rc = cli.main(["run", str(_hold(tmp_path)), "--out", str(out)])
    line = _one_line(capsys.readouterr().err)
    assert rc == 4 and line.startswith("error: cannot write ") and str(out) in line


@pytest.mark.slow
def test_compare_keeps_the_finished_runs_when_a_later_one_cannot_write(tmp_path, monkeypatch, capsys):
    from spacerobot_mj.output import rundir

    calls = {"n": 0}
    original = rundir.write_run_files

    def second_fails(result, out, plots=True):
        calls["n"] += 1
        if calls["n"] == 2:
            raise rundir.OutputError(out / "metrics.json", "[Errno 28] No space left on device")
        return original(result, out, plots)

    monkeypatch.setattr(rundir, "write_run_files", second_fails)
    from spacerobot_mj.output import run_to_dir

    monkeypatch.setattr(run_to_dir, "write_run_files", second_fails)
    out = tmp_path / "cmp"
    rc = cli.main(["compare", str(_hold(tmp_path)), "--controllers", "pd,nominal_rbf", "--out", str(out), "--no-mcap"])
    assert rc == 4, capsys.readouterr().err
    first = next(p for p in out.iterdir() if p.is_dir() and (p / "metrics.json").exists())
    assert json.loads((first / "metrics.json").read_text())["controller"] == "pd"


def test_bad_input_before_the_run_leaves_no_empty_folder_and_keeps_one_with_a_file(tmp_path, capsys):
    out = tmp_path / "new" / "run"
    assert cli.main(["run", str(_hold(tmp_path)), "--out", str(out), "--controller", "no_such"]) == 2
    assert not (tmp_path / "new").exists()
    from spacerobot_mj.output import rundir

    kept = tmp_path / "kept"
    rundir.prepare_run_dir(kept, force=False)
    (kept / "note.txt").write_text("mine")
    rundir.remove_created_run_dirs()
    assert (kept / "note.txt").read_text() == "mine"


def test_ctrl_c_in_the_api_closes_the_files_and_stops_a_loop_of_runs(tmp_path):
    """Ctrl-C (here raised by a sink at the third block) in ``run()``: the run ends as interrupted, its MCAP is
    finished, and ``RunInterrupted`` (a KeyboardInterrupt holding the result) leaves the caller's loop."""

    class CtrlC:
        n = 0

        def start(self, info):
            pass

        def block(self, traj, k0, k1):
            CtrlC.n += 1
            if CtrlC.n == 3:
                raise KeyboardInterrupt

        def close(self, traj, status):
            pass

    sc = parse_scenario(hold_scenario("pd", duration=2.5), "hold.toml")
    for seed in range(3):
        (tmp_path / str(seed)).mkdir()
    done = []
    with pytest.raises(KeyboardInterrupt) as caught:
        for seed in range(3):
            done.append(run(sc, seed=seed, sinks=[RunSink(tmp_path / str(seed), sc), CtrlC()]).status)
    assert done == [] and isinstance(caught.value, RunInterrupted)
    result = caught.value.result
    assert result.status == "interrupted" and result.metrics["complete"] is False
    assert 500 <= result.trajectory.length < 2501 and not result.output_errors
    with open(tmp_path / "0" / "run.mcap", "rb") as f:
        assert make_reader(f).get_summary() is not None


@contextlib.contextmanager
def _tmpfs(path: Path, megabytes: int):
    path.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={megabytes}m", "tmpfs", str(path)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (root and CAP_SYS_ADMIN needed): {r.stderr.decode().strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


@pytest.mark.slow
def test_a_full_disk_keeps_the_finished_mcap_and_the_metrics(tmp_path):
    """A real full disk (a 7 MB tmpfs): 5.1's run.mcap and metrics.json are written, trajectory.npz is not; the
    command says so in one line and exits 4; nothing written completely is deleted."""
    with _tmpfs(tmp_path / "disk", TMPFS_MB) as disk:
        out = disk / "run"
        cmd = [sys.executable, "-m", "spacerobot_mj.cli", "run", "insertion_constant_friction", "--out", str(out)]
        p = subprocess.run(cmd, capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=600)
        line = _one_line(p.stderr)
        assert p.returncode == 4, p.stderr
        assert "trajectory.npz" in line and "No space left on device" in line
        assert json.loads((out / "metrics.json").read_text())["success"] is True
        with open(out / "run.mcap", "rb") as f:
            assert make_reader(f).get_summary() is not None
        assert not (out / "trajectory.npz").exists() and not list(out.glob(".*.tmp"))


@pytest.mark.slow
def test_a_disk_too_full_for_the_mcap_still_keeps_the_metrics(tmp_path):
    """A 1 MB tmpfs: the MCAP written as the run goes fills it, so it cannot be finished; its incomplete
    run.mcap.part gives its room to metrics.json (the result), and the line names the MCAP and the full disk."""
    with _tmpfs(tmp_path / "disk", 1) as disk:
        out = disk / "run"
        cmd = [sys.executable, "-m", "spacerobot_mj.cli", "run", "insertion_constant_friction", "--out", str(out)]
        p = subprocess.run(cmd, capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=600)
        line = _one_line(p.stderr)
        assert p.returncode == 4, p.stderr
        assert line.startswith(f"error: cannot write {out / 'run.mcap'}: [Errno 28] No space left on device"), line
        assert json.loads((out / "metrics.json").read_text())["success"] is True
        assert not (out / "run.mcap").exists() and not (out / "run.mcap.part").exists()
