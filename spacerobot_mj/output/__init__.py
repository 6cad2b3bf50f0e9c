"""The output of a run: its folder and files (:mod:`.rundir`), the plots (:mod:`.plots`), the MCAP for Foxglove
(``/tf``, ``/scene``, ``/state``, ``/log``, ``/camera``: :mod:`.mcap_log`, :mod:`.run_sink`) and H.264 video
(:mod:`.video`). Sinks are fed by the run loop and compute nothing about the run."""

from importlib import import_module

from ..core.interrupts import Terminated

#: public name -> the module that defines it, imported on first use: a run without output loads neither mcap nor
#: protobuf nor PyAV
_LAZY = {
    "DEFAULT_T0_NS": "mcap_log", "TOPICS": "mcap_log", "RunLogger": "mcap_log",
    "Camera": "camera", "DRAWN_GROUPS": "camera",
    "BodyFrames": "scene", "body_transforms": "scene", "scene_entities": "scene",
    "RunSink": "run_sink", "replay_to_sinks": "run_sink",
    "LiveView": "live", "Pacer": "pacing",
    "STATE_FIELDS": "state_message", "StateEncoder": "state_message", "StateField": "state_message",
    "state_message_class": "state_message",
    "VideoRecorder": "video",
}  # fmt: skip


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def make_sinks(out, scenario, mcap: bool = True, video: bool = False, camera: str = "tracking", live=None,
               realtime: float = 0.0, live_wait: bool = False) -> list:  # fmt: skip
    """The sinks the CLI attaches to a run: a :class:`~.pacing.Pacer` if ``realtime`` > 0 (the factor of real
    time; with ``live``, its lead is the view's lag), and one RunSink for the MCAP and/or the video and/or the live
    view ``live`` (a :class:`~.live.LiveView`; ``live_wait``: wait for its first client before the first step)."""
    from .run_sink import LIVE_LAG_STEPS, RunSink

    sinks: list = []
    pacer = None
    if realtime > 0:
        from .pacing import Pacer

        lead_s = LIVE_LAG_STEPS * scenario.control_dt_s if live is not None else 0.0  # the view's lag, unpaced
        pacer = Pacer(realtime, lead_s)
        sinks.append(pacer)
    if mcap or video or live is not None:
        sinks.append(RunSink(out, scenario, mcap=mcap, video=video, camera=camera, view=live, pacer=pacer,
                             wait=live_wait))  # fmt: skip
    return sinks


__all__ = [
    "DEFAULT_T0_NS",
    "DRAWN_GROUPS",
    "STATE_FIELDS",
    "TOPICS",
    "BodyFrames",
    "Camera",
    "LiveView",
    "Pacer",
    "RunLogger",
    "RunSink",
    "StateEncoder",
    "StateField",
    "Terminated",
    "VideoRecorder",
    "body_transforms",
    "make_sinks",
    "replay_to_sinks",
    "scene_entities",
    "state_message_class",
]
