"""Sinks fed by the run loop: MCAP logs with Foxglove schemas, and video."""

from __future__ import annotations


def make_sinks(out, scenario, mcap: bool = True, video: bool = False) -> list:
    return []
