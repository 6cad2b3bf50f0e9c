"""The docs' lists that restate the code are the code's: the generated blocks are current (spacerobot_mj.rigs.docs),
and the lists they are made from are the code's own (every status a run ends with, every exit code a command
returns, every channel the ground truth writes)."""

import ast
import inspect

from spacerobot_mj import cli
from spacerobot_mj.core import episode
from spacerobot_mj.core.trajectory import CHANNELS
from spacerobot_mj.rigs import docs
from spacerobot_mj.sim.recorder import FIXTURE_CHANNELS, TRUTH_CHANNELS

from .helpers import ROOT


def test_every_generated_block_is_what_the_code_says():
    assert docs.update(ROOT, check=True) == [], "run: python -m spacerobot_mj.rigs.docs"


def _strings_passed_to(source: str, method: str) -> set[str]:
    """The string constants in the first argument of every call ``*.method(...)`` in ``source``."""
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call) and getattr(node.func, "attr", None) == method and node.args:
            found |= {
                n.value for n in ast.walk(node.args[0]) if isinstance(n, ast.Constant) and isinstance(n.value, str)
            }
    return found


def test_the_statuses_listed_are_those_a_run_ends_with():
    ended = _strings_passed_to(inspect.getsource(episode), "_end")
    assert ended == set(episode.STATUSES), ended ^ set(episode.STATUSES)
    assert set(episode.STOPPED) < set(episode.STATUSES)


def test_the_exit_codes_listed_are_those_the_commands_return():
    constants = {v for k, v in vars(cli).items() if k.startswith("EXIT_") and isinstance(v, int)}
    assert constants | {0} == set(cli.EXIT_CODES)
    returned = set()
    for node in ast.walk(ast.parse(inspect.getsource(cli))):
        if isinstance(node, ast.Return) and isinstance(node.value, ast.Name) and node.value.id.startswith("EXIT_"):
            returned.add(getattr(cli, node.value.id))
    assert returned <= set(cli.EXIT_CODES) and cli.EXIT_OUTPUT in returned


def test_every_channel_the_ground_truth_writes_is_a_documented_channel():
    assert set(TRUTH_CHANNELS) | set(FIXTURE_CHANNELS) <= set(CHANNELS)


def _documented_keys() -> set[str]:
    """The backticked names in the first column of docs/metrics.md's metrics.json table."""
    import re

    text = (ROOT / "docs" / "metrics.md").read_text()
    table = text[text.index("| key | meaning |") : text.index("Criteria (each a name")]
    rows = [line for line in table.splitlines()[2:] if line.startswith("|")]
    return {k for line in rows for k in re.findall(r"`([a-z_0-9]+)`", line.split("|")[1])}


def test_the_metrics_keys_documented_are_those_a_run_writes():
    from spacerobot_mj.core.metrics import compute_metrics

    from .test_verdicts import built

    m = compute_metrics(*built())
    assert _documented_keys() == set(m), set(m) ^ _documented_keys()


def test_the_criteria_documented_are_those_a_run_can_miss():
    from spacerobot_mj.core.metrics import CRITERIA

    text = (ROOT / "docs" / "metrics.md").read_text()
    para = text[text.index("Criteria (each a name") : text.index("**The spec is judged")]
    import re

    assert set(re.findall(r"`([a-z_]+)`", para)) >= set(CRITERIA)


def test_the_compliance_gains_documented_are_the_defaults():
    """docs/controllers.md's table of TipCompliance's gains and the engaged feedforward low-passes say what the code
    has (a default changed in controllers/compliance.py and not in the docs fails here)."""
    import re

    from spacerobot_mj.controllers import ENGAGED_WRIST_LOWPASS_HZ
    from spacerobot_mj.controllers.compliance import TipCompliance

    text = (ROOT / "docs" / "controllers.md").read_text(encoding="utf-8")
    table = {m[0]: m[1] for m in re.findall(r"^\| ((?:`\w+`(?:, )?)+) \| ([^|]+) \|", text, re.M)}
    default = TipCompliance()
    seen = set()
    for names, value in table.items():
        fields = re.findall(r"`(\w+)`", names)
        if not all(hasattr(default, f) for f in fields):
            continue
        words = re.findall(r"-?\d+(?:\.\d+)?|true|false", value)
        for f, word in zip(fields, words):
            want = getattr(default, f)
            got = (word == "true") if isinstance(want, bool) else float(word)
            assert got == want, f"docs/controllers.md: {f} = {word}, the code {want}"
            seen.add(f)
    assert seen >= {"B_x", "K_x", "B_theta", "K_theta", "M_x", "M_theta", "centre_m", "F_on", "M_on", "detect_hz"}
    along, across = ENGAGED_WRIST_LOWPASS_HZ
    assert f"`wrist_lowpass_hz` = {along:g} Hz" in text and f"`wrist_lowpass_lateral_hz` = {across:g} Hz" in text
