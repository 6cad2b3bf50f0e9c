"""Where a control step's Python goes: the parts of one 5.1 step, each timed alone on a real state.

    python benchmarks/step_parts.py

Runs the default controller on 5.1 to t = 13 s (the plug between the pads) through ``spacerobot_mj.Episode``,
then times each call many times on that state (best of 5 rounds of 20 000 calls) and prints µs per call. The
figures of docs/benchmarks.md, "Where a control step's time goes". Not part of the test suite.
"""

from __future__ import annotations

import time

from spacerobot_mj.controllers.base import impedance_kernel
from spacerobot_mj.controllers.model_based import contact_wrench_kernel, model_based_torque_kernel
from spacerobot_mj.core.loop import Episode
from spacerobot_mj.core.scenario import load_scenario
from spacerobot_mj.model.task import task_model_kernel

STEPS = 13_000  # 13 s at 1 kHz: engaged, sliding
CALLS = 20_000


def per_call_us(fn) -> float:
    best = float("inf")
    for _ in range(5):
        t = time.perf_counter()
        for _ in range(CALLS):
            fn()
        best = min(best, (time.perf_counter() - t) / CALLS)
    return best * 1e6


def main() -> None:
    ep = Episode(load_scenario("insertion_constant_friction"))
    while ep.k < STEPS:
        ep.step(ep.controller.controller.compute)
    plant, obs, ref, k = ep.plant, ep.obs, ep.ref, ep.k
    ctrl = ep.controller.controller
    inner = getattr(ctrl, "inner", ctrl)  # behind the sensor pre-stage
    kin = inner._models[(ref.holding, ref.tracked)]
    tau = ctrl.compute(obs, ref)
    t0 = k * plant.dt
    clock = iter(range(10**9))  # the fixture's slip speed needs a time that moves on
    parts = {
        "Plant.observe (q, q_dot, wrist wrench copied)": lambda: plant.observe(obs),
        "FrictionFixture.update (event logic, clamp limit)": lambda: plant.fixture.update(
            plant.data, t0 + next(clock) * 1e-3
        ),
        "Plant.actuate (clip + fixture + force-limit watch)": lambda: plant.actuate(tau),
        "Plant._check (divergence)": lambda: plant._check(k, t0),
        "task_model_kernel": lambda: task_model_kernel(kin.packed, obs.q_theta, obs.q_theta_dot, kin.buf),
        "impedance_kernel": lambda: impedance_kernel(
            inner.admittance.rec, kin.buf, obs.wrist_force, ref.X_d, ref.X_d_dot, ref.X_d_ddot, ref.axis, ref.F_yd
        ),
        "contact_wrench_kernel (+ the tip compliance)": lambda: contact_wrench_kernel(
            inner._law,
            inner._comp,
            inner.admittance.rec,
            kin.buf,
            obs.wrist_force,
            obs.wrist_torque,
            kin.params.tool_length,
            ref.holding,
        ),  # fmt: skip
        "model_based_torque_kernel": lambda: model_based_torque_kernel(
            inner._law, inner.network.rec, kin.buf, inner.admittance.rec
        ),
        "controller compute (default, all of it)": lambda: ctrl.compute(obs, ref),
        "controller state()": lambda: ctrl.state(),
    }
    print(f"5.1, default controller, step {k} (t = {t0:.1f} s, engaged: {plant.fixture_state.engaged})")
    for name, fn in parts.items():
        print(f"  {name:52s} {per_call_us(fn):6.2f} µs")
    ep.close()


if __name__ == "__main__":
    main()
