"""Bad input gets one line and exit 2; divergence exit 3 with a readable MCAP; Ctrl-C/SIGTERM 130;
no overwrite without --force; same scenario and seed, same numbers and MCAP payloads; a fuzzed
scenario file only ever raises ScenarioError."""

import json
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from spacerobot_mj.core.scenario import ScenarioError, parse_scenario, resolve_path
from tests.helpers import ENV, default_sigint, hold_scenario, to_toml

BASE = tomllib.loads(resolve_path("insertion_constant_friction").read_text())


def cli(*args, cwd=None, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "spacerobot_mj.cli", *map(str, args)], capture_output=True, text=True, cwd=cwd,
        timeout=timeout, env=ENV,
    )  # fmt: skip


def write(tmp_path, text, name="bad.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def mutate(**changes):
    raw = json.loads(json.dumps(BASE))
    for k, v in changes.items():
        raw[k] = v
    return raw


BAD = {
    "syntax": ("name = \n", "TOML syntax error"),
    "unknown_key": (to_toml(mutate(durtion_s=1.0)), "did you mean 'duration_s'"),
    "wrong_type": (to_toml(mutate(duration_s="fifteen")), "duration_s: expected a number"),
    "gap": (
        to_toml(mutate(stages=[{**BASE["stages"][0], "t_end": 4.0}, *BASE["stages"][1:]])),
        "leaves a gap",
    ),
    "control_dt": (to_toml(mutate(control={"dt_s": 0.0015, "controller": "nominal_rbf"})), "integer multiple"),
    "friction_kind": (to_toml(mutate(friction={"kind": "sticky"})), "friction.kind"),
    "unreachable": (
        to_toml(
            mutate(
                stages=[{**BASE["stages"][0], "X_d": {"quintic_to": [0.0, 2.604, 0.05, 3.14159]}}, *BASE["stages"][1:]]
            )
        ),  # fmt: skip
        "unreachable",
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(BAD))
def test_bad_scenario_one_line_exit_2(tmp_path, case):
    text, needle = BAD[case]
    r = cli("run", write(tmp_path, text), "--out", tmp_path / "out", "--no-mcap")
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert needle in lines[0] and "bad.toml" in lines[0], lines[0]


@pytest.mark.slow
def test_unknown_controller_and_missing_file(tmp_path):
    r = cli("run", "insertion_constant_friction", "--controller", "magic", "--no-output")
    assert r.returncode == 2 and "unknown controller 'magic'" in r.stderr
    r = cli("run", tmp_path / "nope.toml", "--no-output")
    assert r.returncode == 2 and "file not found" in r.stderr


@pytest.mark.slow
def test_bad_camera_and_render_dir(tmp_path):
    r = cli("run", "free_space_tracking", "--video", "--camera", "nosuch", "--no-output")
    assert r.returncode == 2 and "unknown camera 'nosuch'; the scene has: tracking" in r.stderr, r.stderr
    r = cli("render", tmp_path)
    assert r.returncode == 2 and "no trajectory.npz" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.slow
def test_existing_output_needs_force(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    r = cli("run", "free_space_tracking", "--out", out, "--no-mcap")
    assert r.returncode == 2 and "--force" in r.stderr
    assert (out / "keep.txt").read_text() == "mine"


@pytest.mark.slow
def test_force_leaves_no_artifact_of_the_earlier_run(tmp_path):
    """A run with an MCAP, then --force --no-mcap into the same directory: the old run.mcap must not stay
    beside the new metrics as if it were the new run's."""
    out = tmp_path / "run"
    sc = write(tmp_path, to_toml(hold_scenario("nominal_rbf", duration=2.5)), "short.toml")  # pd: exit 1
    assert cli("run", sc, "--out", out).returncode == 0 and (out / "run.mcap").exists()
    (out / "notes.txt").write_text("mine")
    r = cli("run", sc, "--out", out, "--force", "--no-mcap")
    assert r.returncode == 0, r.stderr
    assert not (out / "run.mcap").exists() and (out / "metrics.json").exists()
    assert (out / "notes.txt").read_text() == "mine"


def _readable(path: Path) -> dict[str, int]:
    with open(path, "rb") as f:
        counts: dict[str, int] = {}
        for _, channel, _ in make_reader(f).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


@pytest.mark.slow
def test_divergence_exit_3_with_readable_mcap(tmp_path):
    raw = mutate(control={"dt_s": 0.001, "controller": "computed_torque", "options": {"omega": 4000.0}})
    p = write(tmp_path, to_toml(raw), "wild.toml")
    r = cli("run", p, "--out", tmp_path / "out")
    assert r.returncode == 3, r.stdout + r.stderr
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert m["status"] == "diverged" and not m["complete"] and not m["success"]
    counts = _readable(tmp_path / "out" / "run.mcap")
    assert counts["/state"] > 0 and counts["/log"] > 0


@pytest.mark.slow
def test_over_the_force_limit_exit_3(tmp_path):
    """5.1 with a 5 N force limit: the 9.5 N friction is over it."""
    p = write(tmp_path, to_toml(mutate(force_limit_n=5.0)), "fragile.toml")
    r = cli("run", p, "--out", tmp_path / "out")
    assert r.returncode == 3 and "contact force above the force limit 5.0 N" in r.stderr, r.stderr
    assert json.loads((tmp_path / "out" / "metrics.json").read_text())["status"] == "force_limit"
    assert _readable(tmp_path / "out" / "run.mcap")["/log"] > 0


PART_STEPPING_BYTES = 1_000_000  # run.mcap.part this large holds chunks of /state [bytes]


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_exit_130_partial_results(tmp_path, sig):
    # 5.1 runs in about a second now: a 300 s hold is long enough to be interrupted mid-run.
    long = write(tmp_path, to_toml(hold_scenario("nominal_rbf", duration=300.0)), "long.toml")
    out = tmp_path / "out"
    p = subprocess.Popen(
        [sys.executable, "-m", "spacerobot_mj.cli", "run", str(long), "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV, preexec_fn=default_sigint,
    )  # fmt: skip
    deadline = time.time() + 120
    part = out / "run.mcap.part"
    # The .part is made when the sink starts, before the first step (and before the process's first kernel call
    # loads the compiled code): wait until the writer has written /state chunks (the header and attachments are
    # ~10 kB), i.e. the run is well into its steps, whatever the machine's load.
    while not (part.exists() and part.stat().st_size > PART_STEPPING_BYTES) and time.time() < deadline:
        time.sleep(0.05)
    p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "interrupted" and m["complete"] is False
    assert _readable(out / "run.mcap")["/state"] > 0


@pytest.mark.slow
def test_same_seed_same_numbers_and_mcap_payloads(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for d in (a, b):
        assert cli("run", "free_space_tracking", "--out", d).returncode == 0
    ma, mb = (json.loads((d / "metrics.json").read_text()) for d in (a, b))
    for m in (ma, mb):
        m.pop("wall_time_s")
    assert ma == mb

    def payloads(d):
        with open(d / "run.mcap", "rb") as f:
            return [(c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages()]

    assert payloads(a) == payloads(b)


keys = st.sampled_from(["name", "duration_s", "seed", "physics", "control", "stages", "friction", "x", "uncertainty"])
values = st.one_of(
    st.none(), st.booleans(), st.integers(-5, 5), st.floats(allow_nan=True), st.text(max_size=5),
    st.lists(st.floats(-2, 2), max_size=6), st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
)  # fmt: skip


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(keys, values, max_size=4), st.integers(0, 2), st.sampled_from(list(BASE["stages"][0])))
def test_fuzzed_scenarios_raise_only_scenario_error(changes, stage_i, stage_key):
    raw = mutate(**{k: v for k, v in changes.items() if v is not None})
    if (
        isinstance(raw.get("stages"), list)
        and len(raw["stages"]) > stage_i
        and isinstance(raw["stages"][stage_i], dict)
    ):
        raw["stages"][stage_i] = {**raw["stages"][stage_i], stage_key: changes.get("x", 0.5)}
    try:
        parse_scenario(raw, "fuzz.toml")
    except ScenarioError as exc:
        assert str(exc).startswith("fuzz.toml") and "\n" not in str(exc)
