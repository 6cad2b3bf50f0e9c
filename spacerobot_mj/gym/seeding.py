"""The run seed of an environment's reset, one rule for the planar and the spatial environment."""

from __future__ import annotations

from typing import Any

__all__ = ["episode_seed"]

_SEED_MAX = 2**31 - 1  # seeds drawn for unseeded resets lie in [0, this)


def episode_seed(env: Any, seed: int | None) -> int:
    """The run seed of a reset of ``env`` (this module's or the spatial environment): ``seed`` if given; else the
    scenario's own on the first reset (the CLI run), and a draw from the environment's ``np_random`` after it."""
    if seed is not None:
        run_seed = int(seed)
    elif env._first_reset:
        run_seed = env.scenario.seed
    else:
        run_seed = int(env.np_random.integers(_SEED_MAX))
    env._first_reset = False
    return run_seed
