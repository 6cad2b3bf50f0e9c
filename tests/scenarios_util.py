"""Small scenarios built in code for tests (the bundled files are tested as they are)."""

import math

PI = math.pi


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
