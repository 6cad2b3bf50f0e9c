"""Watching a run while it runs: pacing (spacerobot_mj.output.pacing)."""

from __future__ import annotations

import pytest

from spacerobot_mj.core.loop import run
from spacerobot_mj.core.scenario import parse_scenario
from spacerobot_mj.output.pacing import Pacer
from spacerobot_mj.output.run_sink import RunSink

from .helpers import hold_scenario, same_metrics

HOLD_S = 2.6  # [s] of the hold scenario: ten blocks of 250 steps and a bit
PACE = 5.0  # the tests' pacing factor


def hold(controller: str = "pd", duration: float = HOLD_S):
    return parse_scenario(hold_scenario(controller, duration=duration), "hold.toml")


@pytest.mark.slow
def test_a_paced_run_has_the_metrics_and_the_file_of_a_plain_run(tmp_path):
    """Pacing only sleeps: the metrics are a plain run's (but its wall time), the MCAP file the plain run's, byte for
    byte."""
    sc = hold()
    (tmp_path / "plain").mkdir()
    (tmp_path / "paced").mkdir()
    plain = run(sc, sinks=[RunSink(tmp_path / "plain", sc)])
    paced = run(sc, sinks=[Pacer(PACE), RunSink(tmp_path / "paced", sc)])
    same_metrics(plain.metrics, paced.metrics)
    assert (tmp_path / "paced" / "run.mcap").read_bytes() == (tmp_path / "plain" / "run.mcap").read_bytes()


def test_the_pacer_sleeps_until_each_step_is_due(monkeypatch):
    """Against a fake clock: after step k the wall clock has reached (k + 1) dt / factor since step 0 (within the
    minimum sleep), and a late step is made up by the next ones."""
    from types import SimpleNamespace

    from spacerobot_mj.output import pacing

    clock = [100.0]
    monkeypatch.setattr(pacing.time, "perf_counter", lambda: clock[0])
    monkeypatch.setattr(pacing.time, "sleep", lambda s: clock.__setitem__(0, clock[0] + s))
    p = Pacer(2.0)
    p.start(SimpleNamespace(scenario=SimpleNamespace(control_dt_s=0.001)))
    p.step(None, 0)  # starts the clock: step 0 is due now
    wall0 = clock[0] - 0.001 / 2.0
    for k in range(1, 2000):
        clock[0] += 0.0001 if k != 700 else 0.05  # 0.1 ms of work a step; step 700 is 50 ms late
        p.step(None, k)
        due = wall0 + (k + 1) * 0.001 / 2.0
        assert clock[0] >= due - pacing.MIN_SLEEP_S or k in range(700, 800), k
    assert clock[0] == pytest.approx(wall0 + 2000 * 0.001 / 2.0, abs=pacing.MIN_SLEEP_S)  # on time at the end
