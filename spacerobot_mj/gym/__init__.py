"""spacerobot-mj as Gymnasium environments (docs/gym.md).

``import spacerobot_mj.gym`` registers, with ``gymnasium.make(id, scenario=..., controller=..., action_mode=...,
sensors=...)`` building any scenario file from any of them:

=================================  =========================================  ============================
id                                 scenario                                   Liu & Chen 2023
=================================  =========================================  ============================
``spacerobot_mj/Insertion-v0``     ``insertion_constant_friction``            sec. 5.1
``spacerobot_mj/InsertionFrictionJump-v0``  ``insertion_friction_jump``      sec. 5.2
``spacerobot_mj/Extraction-v0``    ``extraction``                             sec. 5.3
=================================  =========================================  ============================

Gymnasium (>= 1.0) is an optional dependency: ``pip install "spacerobot-mj[gym]"``.
"""

from __future__ import annotations

import gymnasium

from .env import SpaceRobotEnv, with_sensors
from .reward import RewardConfig
from .spaces import ACTION_MODES, OBSERVATION

__all__ = ["ACTION_MODES", "ENV_IDS", "OBSERVATION", "RewardConfig", "SpaceRobotEnv", "with_sensors"]

#: the registered ids and their scenarios
ENV_IDS = {
    "spacerobot_mj/Insertion-v0": "insertion_constant_friction",
    "spacerobot_mj/InsertionFrictionJump-v0": "insertion_friction_jump",
    "spacerobot_mj/Extraction-v0": "extraction",
}

for _id, _scenario in ENV_IDS.items():
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point="spacerobot_mj.gym.env:make_env", kwargs={"scenario": _scenario})
