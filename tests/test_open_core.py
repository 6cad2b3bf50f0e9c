"""The open testbed: a user's controller through the CLI (file.py:Name, module:Name, --set) and the Python API
with the same metrics; only the protocol is read from it; whatever it does, a run ends cleanly; metrics are a
pure function of a saved trajectory; no MuJoCo behind the metrics, no import cycle in the package."""

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import spacerobot_mj as sr
from spacerobot_mj.controllers import ControllerError
from spacerobot_mj.core.metrics import compute_metrics
from spacerobot_mj.core.trajectory import Trajectory
from tests.helpers import ENV, ROOT, hold_scenario, same_metrics, to_toml

EXAMPLE = ROOT / "examples" / "my_controller.py"


def cli(*args, env=None, cwd=None):
    return subprocess.run([sys.executable, "-m", "spacerobot_mj.cli", *map(str, args)], capture_output=True,
                          text=True, env=env or ENV, cwd=cwd, timeout=600)  # fmt: skip


def named_as(cli_metrics: dict, api_metrics: dict) -> dict:
    """The CLI run's metrics with the controller named as the API run names it (an object there, a file or module
    here: the label and the provenance's controller block say so); every number is left to compare."""
    prov = {**cli_metrics["provenance"], "controller": api_metrics["provenance"]["controller"]}
    return cli_metrics | {"controller": api_metrics["controller"], "provenance": prov}


@pytest.fixture(scope="module")
def example():
    sys.path.insert(0, str(EXAMPLE.parent))
    try:
        import my_controller

        yield my_controller
    finally:
        sys.path.remove(str(EXAMPLE.parent))


@pytest.mark.slow
def test_a_user_controller_file_runs_5_1_through_the_cli_and_its_state_is_recorded(tmp_path, example):
    out = tmp_path / "run"
    r = cli("run", "insertion_constant_friction", "--controller", f"{EXAMPLE}:TaskPD", "--out", out, "--no-mcap")
    assert r.returncode == 0, r.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["success"] and m["status"] == "ok" and m["controller"] == f"{EXAMPLE}:TaskPD"
    traj = np.load(out / "trajectory.npz")
    assert {"controller.X_c", "controller.e", "controller.e_norm"} <= set(traj.files)
    assert traj["controller.e"].shape == (len(traj["t"]), 4)
    # The Python API gives the same metrics as the CLI for the same run.
    api = sr.run(sr.load_scenario("insertion_constant_friction"), controller=example.TaskPD())
    same_metrics(api.metrics, named_as(m, api.metrics))
    # ... and metrics are a pure function of the saved trajectory and the scenario.
    again = compute_metrics(Trajectory.load(out / "trajectory.npz"), sr.load_scenario(out / "scenario.toml"))
    same_metrics(again, m)


@pytest.mark.slow
def test_module_name_and_set_on_5_2_change_the_result_and_match_the_api(tmp_path, example):
    env = {**ENV, "PYTHONPATH": f"{EXAMPLE.parent}{os.pathsep}{ENV.get('PYTHONPATH', '')}"}
    outs = {}
    for tag, extra in (("default", []), ("stiff", ["--set", "kp=[900.0, 900.0, 900.0, 900.0]"])):
        outs[tag] = tmp_path / tag
        r = cli("run", "insertion_friction_jump", "--controller", "my_controller:TaskPD", "--out", outs[tag],
                "--no-mcap", *extra, env=env)  # fmt: skip
        assert r.returncode == 0, r.stderr
    a, b = (json.loads((outs[t] / "metrics.json").read_text()) for t in ("default", "stiff"))
    assert a["success"] and b["success"]
    assert a["errors"]["y_m"]["max"] != b["errors"]["y_m"]["max"]  # --set reached the controller
    api = sr.run(sr.load_scenario("insertion_friction_jump"), controller=example.TaskPD(kp=[900.0] * 4))
    same_metrics(api.metrics, named_as(b, api.metrics))


class _Only:
    """A controller with compute alone (no reset, no state): zero torques."""

    def compute(self, obs, ref):
        return np.zeros(4)


class _Raises:
    def __init__(self, at: float = 6.0):
        self.at = at

    def compute(self, obs, ref):
        if obs.t >= self.at:
            raise ZeroDivisionError("my bug")
        return np.zeros(4)


class _BadShape(_Only):
    def compute(self, obs, ref):
        return np.zeros(3)


class _NaN(_Only):
    def compute(self, obs, ref):
        return np.full(4, np.nan) if obs.t > 1.0 else np.zeros(4)


class _Wild:
    """Random torques at the limits: whatever it does, the run must end with a status."""

    def __init__(self):
        self.rng = np.random.default_rng(1)

    def compute(self, obs, ref):
        return self.rng.uniform(-100, 100, 4)

    def state(self):
        return {"V": 1.0}


@pytest.mark.slow
@pytest.mark.parametrize(
    "ctrl, status",
    [(_Only(), "ok"), (_Raises(), "controller_error"), (_BadShape(), "controller_error"), (_NaN(), "diverged"),
     (_Wild(), None)],
    ids=["compute-only", "raises", "bad-shape", "nan", "wild"],
)  # fmt: skip
def test_extraction_ends_cleanly_whatever_the_controller_does(ctrl, status, tmp_path):
    sc = sr.load_scenario("extraction")
    r = sr.run(sc, controller=ctrl)
    assert r.status in ("ok", "diverged", "force_limit", "controller_error")
    if status is not None:
        assert r.status == status, r.message
    assert "\n" not in r.message
    assert r.metrics["status"] == r.status and r.metrics["success"] is False
    # No X_c or gains reported: the spec is judged against X_d (not skipped), and none of these tracks it.
    assert r.metrics["spec"]["controller_X_c"] is None and r.metrics["spec"]["met"] is False
    assert r.metrics["errors"]["force_virtual_n"]["mean"] is None  # no impedance gains reported
    r.save(tmp_path / "saved", mcap=True)
    assert json.loads((tmp_path / "saved" / "metrics.json").read_text())["status"] == r.status
    assert (tmp_path / "saved" / "run.mcap").stat().st_size > 0


@pytest.mark.slow
def test_a_controller_error_exits_3_with_one_line(tmp_path):
    f = tmp_path / "ctrl.py"
    f.write_text("import numpy as np\nclass C:\n    def compute(self, obs, ref):\n        raise ValueError('boom')\n")
    sc = tmp_path / "hold.toml"
    sc.write_text(to_toml(hold_scenario("pd", duration=2.5)))
    r = cli("run", sc, "--controller", f"{f}:C", "--out", tmp_path / "o", "--no-mcap")
    assert r.returncode == 3, r.stderr
    assert f"controller compute() raised ValueError: boom ({f}:4 in compute) at step 0" in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.slow
@pytest.mark.parametrize(
    "spec, sets, expect",
    [
        ("{f}:Nope", [], "has no 'Nope'"),
        ("{f}:TaskPD", ["kpp=1.0"], "unknown option 'kpp' (did you mean 'kp'?); valid: kp"),
        ("nominal_rbf", ["omega=fast"], "option 'omega' expects float, got str 'fast'"),
        ("nominal_rbf", ["omgea=30.0"], "unknown option 'omgea' (did you mean 'omega'?)"),
        ("{d}/missing.py:X", [], "not found"),
        ("{d}/pkg.py:X", [], "pkg.py: a directory, not a Python file"),
        ("{d}/broken.py:X", [], "import failed: SyntaxError"),
        ("no_such_module_xyz:X", [], "not found (is it on PYTHONPATH?)"),
        ("nomnal_rbf", [], "unknown controller 'nomnal_rbf' (did you mean 'nominal_rbf'?)"),
        ("{f}:TaskPD", ["=3"], "expected KEY=VALUE"),
    ],
)
def test_bad_controller_input_is_one_line_exit_2_and_writes_nothing(tmp_path, spec, sets, expect):
    (tmp_path / "broken.py").write_text("def f(:\n")
    (tmp_path / "pkg.py").mkdir()  # a folder named like a file
    sc = tmp_path / "hold.toml"
    sc.write_text(to_toml(hold_scenario("pd", duration=2.5)))
    args = ["run", sc, "--controller", spec.format(f=EXAMPLE, d=tmp_path), "--out", tmp_path / "o"]
    for s in sets:
        args += ["--set", s]
    r = cli(*args)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and expect in lines[0], r.stderr
    assert not (tmp_path / "o").exists()


def test_the_scenario_names_a_controller_file_and_its_options(tmp_path):
    raw = hold_scenario("my_controller.py:TaskPD", duration=3.0)
    raw["control"]["options"] = {"kp": [100.0, 100.0, 100.0, 100.0]}
    (tmp_path / "my_controller.py").write_text(EXAMPLE.read_text())
    (tmp_path / "s.toml").write_text(to_toml(raw))
    with pytest.raises(ControllerError, match="would import and run the code of"):
        sr.run(sr.load_scenario(tmp_path / "s.toml"))  # a scenario file is data: no code without consent
    r = sr.run(sr.load_scenario(tmp_path / "s.toml"), allow_code=True)  # the file is found beside the scenario
    assert r.status == "ok" and r.metrics["spec"]["met"] is not None
    with pytest.raises(ControllerError, match="unknown option 'k'"):
        sr.run(sr.load_scenario(tmp_path / "s.toml"), options={"k": 1.0}, allow_code=True)


def test_only_the_oracle_is_given_the_truth():
    sc = sr.load_scenario("free_space_tracking")
    seen = {}

    class Spy:
        def __init__(self, tag):
            self.tag = tag

        def reset(self, belief, dt):
            seen[self.tag] = (belief, dt)

        def compute(self, obs, ref):
            raise RuntimeError("stop")  # the first step is enough

    class Oracle(Spy):
        needs_truth = True

    r1 = sr.run(sc, controller=Spy("user"))
    r2 = sr.run(sc, controller=Oracle("oracle"))
    assert seen["user"][0] == sc.belief != r1.truth
    assert seen["oracle"][0] == r2.truth
    assert seen["user"][1] == sc.control_dt_s
    assert sr.REGISTRY["computed_torque"].needs_truth
    assert [n for n, e in sr.REGISTRY.items() if e.needs_truth] == ["computed_torque"]


def test_register_controller_for_programs(example):
    sr.register_controller("task_pd_test", example.TaskPD, "a test registration")
    try:
        sc = sr.parse_scenario(hold_scenario("task_pd_test", duration=2.5), "hold.toml")
        r = sr.run(sc, options={"kp": [200.0] * 4})
        assert r.status == "ok" and r.controller == "task_pd_test"
    finally:
        del sr.REGISTRY["task_pd_test"]


def test_metrics_import_without_mujoco():
    code = "import sys, spacerobot_mj.core.metrics, spacerobot_mj.core.trajectory; sys.exit('mujoco' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def _imports(path: Path, pkg: str) -> set[str]:
    """Package modules a module imports anywhere in its body (function-level imports included)."""
    mod = pkg + "." + ".".join(path.relative_to(ROOT / pkg).with_suffix("").parts)
    mod = mod.removesuffix(".__init__")
    base = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                parts = base.split(".")
                root = ".".join(parts[: len(parts) - node.level + 1])
                target = f"{root}.{node.module}" if node.module else root
            else:
                target = node.module or ""
            if target.startswith(pkg):
                out.add(target)
                for a in node.names:  # "from . import model": a submodule
                    if (ROOT / Path(*f"{target}.{a.name}".split("."))).with_suffix(".py").exists():
                        out.add(f"{target}.{a.name}")
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith(pkg)}
    return out - {mod}


@pytest.mark.slow
def test_no_import_cycle_in_the_package():
    pkg = "spacerobot_mj"
    graph = {}
    for p in (ROOT / pkg).rglob("*.py"):
        mod = (pkg + "." + ".".join(p.relative_to(ROOT / pkg).with_suffix("").parts)).removesuffix(".__init__")
        graph[mod] = _imports(p, pkg)

    def parents(m):  # importing a.b.c runs a/__init__ and a/b/__init__ first
        parts = m.split(".")
        return [".".join(parts[:i]) for i in range(1, len(parts))]

    for m in graph:
        deps = {t for t in graph[m] if t in graph} | {p for t in graph[m] for p in parents(t) if p in graph}
        graph[m] = deps - {m}
    state: dict[str, int] = {}

    def visit(m, path):
        state[m] = 1
        for n in sorted(graph[m]):
            if n in parents(m):
                continue  # a package's own __init__ is running already when its module is imported
            if state.get(n) == 1:
                raise AssertionError("import cycle: " + " -> ".join([*path, m, n]))
            if n not in state:
                visit(n, [*path, m])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [])
