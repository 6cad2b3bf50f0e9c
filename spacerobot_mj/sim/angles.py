"""Planar frame angles from MuJoCo's quaternions, in the paper's convention (Liu & Chen 2023, eq. 4: clockwise).

Pure numpy, elementwise: each function takes floats or arrays alike, so that a whole block of recorded rows
(:class:`spacerobot_mj.sim.recorder.TruthRecorder`) and one live step (:class:`spacerobot_mj.gym.reward.TruthProbe`)
derive the same angle by the same arithmetic.
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np

__all__ = ["clockwise_angle", "near"]

A = TypeVar("A", float, np.ndarray)


def clockwise_angle(quat_w: A, quat_z: A) -> A:
    """The clockwise rotation about z [rad] of a planar frame, from its quaternion's w and z components."""
    return -2.0 * np.arctan2(quat_z, quat_w)


def near(angle: A, ref: A) -> A:
    """``angle`` shifted by multiples of 2 pi to lie within pi of ``ref`` (the joint-angle branch) [rad]."""
    return ref + (angle - ref + np.pi) % (2.0 * np.pi) - np.pi
