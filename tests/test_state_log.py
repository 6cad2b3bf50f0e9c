"""The recording of a controller's state() (spacerobot_mj.core.state_log): the fast path (views of buffers the
controller rewrites in place, plain scalars) records exactly what the general path records, across ring blocks,
and gives way to the general path as soon as a state() breaks its assumptions."""

import numpy as np
import pytest

from spacerobot_mj.core.state_log import ControllerStateError, StateLog
from spacerobot_mj.core.trajectory import Trajectory

RING = 250  # the recording's block (core.recording.BLOCK_STEPS)
N = 700  # steps: three blocks and a part


class InPlace:
    """state() of views of one structured record rewritten each step (as the bundled controllers' kernels do)."""

    def __init__(self):
        self.rec = np.zeros(1, dtype=[("a", float, (3,)), ("pad", float), ("b", float)])
        self.flags = np.zeros(2, dtype=bool)
        self.out = {"a": self.rec["a"][0], "b": self.rec["b"].reshape(()), "flags": self.flags, "x": 0.0}

    def state(self, k: int):
        self.rec["a"][0] = [k, 2.0 * k, -k]
        self.rec["b"] = 0.25 * k
        self.flags[:] = (k % 2 == 0, k % 3 == 0)
        self.out["x"] = float(k) ** 0.5
        return self.out


def expected(k: int) -> dict:
    return {"a": [k, 2.0 * k, -k], "b": 0.25 * k, "flags": [k % 2 == 0, k % 3 == 0], "x": float(k) ** 0.5}


def run(states) -> tuple[Trajectory, StateLog]:
    traj = Trajectory(N)
    log = StateLog(traj, RING)
    flushed = 0
    for k in range(N):
        if k - flushed >= RING:  # as Recorder.snapshot does, before row k
            log.flush(k)
            flushed = k
        log.record(k, states(k))
    log.flush(N)
    return traj, log


def check(traj: Trajectory, rows=range(N)) -> None:
    for k in rows:
        for key, want in expected(k).items():
            np.testing.assert_array_equal(traj.buffer("controller." + key)[k], np.asarray(want, dtype=float))


def test_views_and_scalars_take_the_fast_path_and_record_every_row():
    c = InPlace()
    traj, log = run(c.state)
    assert log._fast, "the in-place views should be recorded by the fast path"
    check(traj)


def test_a_fresh_array_mid_run_hands_over_to_the_general_path_without_losing_a_row():
    c = InPlace()

    def states(k):
        out = c.state(k)
        if k >= 333:  # from here on a new array each step (the fast path cannot copy a buffer it has not seen)
            out = dict(out, a=np.array(out["a"]))
        return out

    traj, log = run(states)
    assert not log._fast
    check(traj)


def test_a_missing_key_leaves_its_row_nan_and_the_rest_recorded():
    c = InPlace()

    def states(k):
        out = c.state(k)
        return {key: v for key, v in out.items() if key != "b"} if k == 400 else out

    traj, _ = run(states)
    assert np.isnan(traj.buffer("controller.b")[400])
    check(traj, [k for k in range(N) if k != 400 and k < 400])
    check(traj, range(401, N))


def test_a_value_of_another_shape_is_a_one_line_error_naming_the_key():
    c = InPlace()

    def states(k):
        out = c.state(k)
        return dict(out, x=np.zeros(5)) if k == 10 else out

    with pytest.raises(ControllerStateError, match=r"state\(\)\['x'\] at step 10"):
        run(states)


def test_steps_without_a_state_stay_nan_whenever_they_come():
    """No state() at steps 0-4 (the first state comes late) and at 100 and 300 (after the fast path began)."""
    c = InPlace()
    gaps = {0, 1, 2, 3, 4, 100, 300}
    traj, _ = run(lambda k: None if k in gaps else c.state(k))
    for key in ("a", "b", "flags", "x"):
        assert np.isnan(traj.buffer("controller." + key)[sorted(gaps)]).all(), key
    check(traj, [k for k in range(N) if k not in gaps])


def test_a_large_buffer_and_a_list_are_copied_one_by_one_beside_the_fast_path():
    c = InPlace()
    big = np.zeros(10_000)  # 80 kB: above MAX_ROOT_BYTES

    def states(k):
        out = c.state(k)
        big[:2] = k, -k
        return {**out, "big": big[:2], "lst": [k, k + 1]}

    traj, log = run(states)
    assert log._fast and [key for key, _ in log._others] == ["big", "lst"]
    check(traj)
    np.testing.assert_array_equal(traj.buffer("controller.big")[:, 0], np.arange(N))
    np.testing.assert_array_equal(traj.buffer("controller.lst")[:, 1], np.arange(N) + 1)


def test_a_mapping_with_items_only_and_keys_that_are_not_strings():
    class ItemsOnly:  # what the protocol asks: items() and [key]
        def __init__(self, d):
            self.d = d

        def items(self):
            return self.d.items()

        def __getitem__(self, key):
            return self.d[key]

    c = InPlace()
    traj, _ = run(lambda k: ItemsOnly(c.state(k)))
    check(traj)
    with pytest.raises(ControllerStateError, match="keys must be strings"):
        run(lambda k: {0: float(k)})


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["nominal_rbf"])
def test_the_bundled_controllers_record_the_same_numbers_on_both_paths(controller, monkeypatch):
    """5.1: every controller.* channel, fast path on and off (the default: its state() holds views of three kernel
    records, plain numbers and a buffer of its own; rbf's is built the same way, ppc copies its arrays and takes
    the general path either way)."""
    import spacerobot_mj as sr
    from spacerobot_mj.core.state_log import StateLog

    sc = sr.load_scenario("insertion_constant_friction")
    fast = sr.run(sc, controller=controller).trajectory
    monkeypatch.setattr(StateLog, "fast_path", False)
    slow = sr.run(sc, controller=controller).trajectory
    keys = fast.controller_keys()
    assert keys and keys == slow.controller_keys()
    for key in keys:
        np.testing.assert_array_equal(fast["controller." + key], slow["controller." + key], err_msg=key)
