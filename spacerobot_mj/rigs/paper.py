"""The numbers Liu & Chen 2023 reported (Tables 3-5), for side-by-side comparison.

Columns: ||e||_q0 [rad], ||e||_X [m], ||e||_Y [m], ||e||_qt [rad], ||e||_F [N]. The paper never
defines ||e|| (docs/scenarios.md); we compare them with the max |error| over the contact stage,
positions against X_d and ||e||_F against the virtual force of eq. 6, which is what they can be.
"""

from __future__ import annotations

__all__ = ["PAPER_TABLES", "COLUMNS", "percentage"]

COLUMNS = ("theta0_rad", "x_m", "y_m", "theta_t_rad", "force_virtual_n")

PAPER_TABLES: dict[str, dict] = {
    "insertion_constant_friction": {
        "table": "Table 3 (sec. 5.1)",
        "PPC": (7e-8, 2e-7, 9.5e-4, 2e-5, 0.022),
        "RBF": (4.5e-7, 2.5e-7, 8e-4, 3e-5, 0.015),
        "printed_percentage": ("542.86% ↑", "25% ↑", "15.79% ↓", "50% ↑", "25% ↓"),
    },
    "insertion_friction_jump": {
        "table": "Table 4 (sec. 5.2)",
        "PPC": (8e-6, 2e-6, 1.2e-3, 1e-6, 0.022),
        "RBF": (2.2e-6, 1.3e-6, 9e-4, 4e-6, 0.025),
        "printed_percentage": ("72.5% ↓", "35% ↓", "25% ↓", "300% ↑", "13.64% ↑"),
    },
    "extraction": {
        "table": "Table 5 (sec. 5.3)",
        "PPC": (8e-7, 4.8e-4, 1.4e-3, 1e-5, 0.6),
        "RBF": (5.1e-4, 5e-4, 4e-4, 5e-4, 0.3),
        "printed_percentage": ("63650% ↑", "4.17% ↑", "28.57% ↓", "400% ↑", "50% ↓"),
    },
}


def percentage(ppc: float, rbf: float) -> str:
    """(RBF - PPC) / PPC recomputed; '↓' = RBF error smaller (better), '↑' = larger."""
    p = (rbf - ppc) / ppc * 100.0
    return f"{abs(p):.2f}% {'↑' if p > 0 else '↓'}"
