"""Helpers shared by the test files: small scenarios built in code (the bundled files are tested as they are) and
their TOML text, the environment of the CLI child processes, and the comparison of two metrics.json dictionaries."""

import ast
import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

from spacerobot_mj.core.trajectory import to_jsonable

PI = math.pi
ROOT = Path(__file__).resolve().parents[1]
#: The environment of child processes: this checkout first on the path, whatever the cwd (MUJOCO_GL is already
#: in os.environ: importing spacerobot_mj sets it).
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
VOLATILE = ("wall_time_s",)  # the only metrics.json key that differs between two executions of one run


def imported(code: str, packages: tuple[str, ...] = ("mujoco",)) -> list[str]:
    """The modules of ``packages`` (top-level names) that a fresh interpreter holds after running ``code``."""
    probe = f"{code}\nimport sys\nprint(sorted(m for m in sys.modules if m.split('.')[0] in {packages!r}))"
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=ENV)
    assert r.returncode == 0, r.stderr
    return ast.literal_eval(r.stdout.strip().splitlines()[-1])


def default_sigint() -> None:
    """``preexec_fn`` of a child process a test interrupts: SIGINT back to its default, so that the child's Python
    turns it into KeyboardInterrupt even when the suite itself runs with SIGINT ignored (a background job of a shell
    without job control inherits SIG_IGN, and Python leaves an ignored SIGINT ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def same_metrics(a: dict, b: dict) -> None:
    """Assert two metrics.json dictionaries equal as JSON, apart from the :data:`VOLATILE` keys."""
    a, b = dict(a), dict(b)
    for k in VOLATILE:
        a.pop(k, None), b.pop(k, None)
    assert json.loads(json.dumps(to_jsonable(a))) == json.loads(json.dumps(to_jsonable(b)))


def hold_scenario(controller: str = "rbf", duration: float = 6.0) -> dict:
    """A 2 s free-space quintic move, then a hold: no contact, nominal belief."""
    return {
        "name": "hold",
        "duration_s": duration,
        "physics": {"dt_s": 0.001},
        "control": {"dt_s": 0.001, "controller": controller},
        "friction": {"kind": "none"},
        "stages": [
            {"name": "move", "t_start": 0.0, "t_end": 2.0, "X_d": {"quintic_to": [0.0, 1.6, 0.45, 2.7]}},
            {
                "name": "hold",
                "t_start": 2.0,
                "t_end": duration,
                "X_d": {"points": [[2.0, 0.0, 1.6, 0.45, 2.7], [duration, 0.0, 1.6, 0.45, 2.7]]},
            },
        ],
    }


def to_toml(raw) -> str:
    """A scenario table as TOML text (what `spacerobot-mj run` reads)."""

    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {val(x)}" for k, x in v.items()) + " }"
        return repr(v)

    lines, tables = [], []
    for k, v in raw.items():
        if isinstance(v, dict):
            tables.append(f"[{k}]\n" + "\n".join(f"{a} = {val(b)}" for a, b in v.items()))
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for item in v:
                tables.append(f"[[{k}]]\n" + "\n".join(f"{a} = {val(b)}" for a, b in item.items()))
        else:
            lines.append(f"{k} = {val(v)}")
    return "\n".join(lines) + "\n\n" + "\n\n".join(tables) + "\n"


def short_raw(name: str, seconds: float) -> dict:
    """A bundled scenario's file (as a dict) cut to its first ``seconds`` [s]: one stage, no settle window."""
    from spacerobot_mj.core.scenario import load_scenario

    raw = dict(load_scenario(name).raw)
    raw["duration_s"] = seconds
    raw["stages"] = [{**raw["stages"][0], "t_end": seconds, "settle_s": 0.0}]
    return raw


def short(name: str, seconds: float):
    """:func:`short_raw` loaded (its source the bundled file's)."""
    from spacerobot_mj.core.scenario import load_scenario, parse_scenario

    return parse_scenario(short_raw(name, seconds), load_scenario(name).source)
