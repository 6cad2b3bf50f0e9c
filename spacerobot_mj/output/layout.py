"""The Foxglove layouts of a run (``foxglove/layout.json``, ``foxglove/layout_no_camera.json``), built from one
description here so that every plotted path is a field of the ``/state`` schema and the two variants never drift.

    python -m spacerobot_mj.output.layout [DIR]   # rewrite DIR/layout.json and DIR/layout_no_camera.json

The layouts are in the Foxglove app's Export/Import ("classic") format, which Lichtblick reads too. Both hold: a 3D
panel framed on the task (the display frame is the hole, orthographic, top-down: the plug and the hole are
large, the approach comes in from the upper right), the events (``/log``), and the plots, all read from
``/state_50hz`` (every 20 ms: the viewers warn about topics above 60 Hz): pose errors X_d - X and the compliant
tracking errors X_c - X with the paper's 1e-3 spec, split by unit (m, rad); the force along the hole axis and its
error; the contact (stage, contact state and whether the tip is in the hole; the net contact force beside the force
limit, the axial contact force and the hole's whole resistance, pads and lock; the wrist torque); joint torques;
RBF weight norms. ``layout.json`` adds the camera (``/camera``, runs with ``--video``); ``layout_no_camera.json``
puts an overview of the whole robot in its place. Every legend sits left of its plot (none floats over the data),
every y axis is labelled with its unit.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

__all__ = ["LAYOUT_FILES", "PLOT_TOPIC", "SPEC_LIMIT", "layouts", "plot_paths", "write_layouts"]

PLOT_TOPIC = "/state_50hz"  # what every plot reads (blocks.COMPANION_PERIODS_S)
SPEC_LIMIT = 1e-3  # the paper's accuracy spec on |X_c - X| [rad, m], drawn as reference lines
#: file name -> with the camera panel
LAYOUT_FILES = {"layout.json": True, "layout_no_camera.json": False}
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#7f7f7f", "#ff7f0e")
GREY = "#7f7f7f"
#: a left legend's width [px] = base + per character of its longest label (Lichtblick 1.28: the colour swatch, the
#: padding and an empty value column take the base; measured on its screenshots)
LEGEND_BASE_PX, LEGEND_CHAR_PX = 66, 9


def _path(field: str, label: str, color: str, line: float | None = None) -> dict[str, Any]:
    p: dict[str, Any] = {
        "value": f"{PLOT_TOPIC}.{field}",
        "label": label,
        "enabled": True,
        "timestampMethod": "receiveTime",
        "showLine": True,
        "color": color,
    }
    if line is not None:
        p["lineSize"] = line
    return p


def _limit(value: float, label: str) -> dict[str, Any]:
    """A horizontal reference line (a number as the path)."""
    return {
        "value": repr(value),
        "label": label,
        "enabled": True,
        "timestampMethod": "receiveTime",
        "showLine": True,
        "color": GREY,
        "lineSize": 1,
    }


def _titled(cfg: dict[str, Any], title: str) -> dict[str, Any]:
    return {**cfg, "foxglovePanelTitle": title, "lichtblickPanelTitle": title}  # Lichtblick reads its own key


def _plot(title: str, unit: str, paths: list[dict[str, Any]]) -> dict[str, Any]:
    legend_px = LEGEND_BASE_PX + LEGEND_CHAR_PX * max(len(p["label"]) for p in paths)
    cfg = {
        "paths": paths,
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "showLegend": True,
        "legendDisplay": "left",
        "sidebarDimension": legend_px,
        "showPlotValuesInLegend": False,
        "isSynced": True,
        "xAxisVal": "timestamp",
        "yAxisLabel": unit,
    }
    return _titled(cfg, title)


def _pose_error(prefix: str, fields: tuple[tuple[str, str], ...], spec: bool) -> list[dict[str, Any]]:
    out = [_path(f"{prefix}.{f}", label, COLORS[i]) for i, (f, label) in enumerate(fields)]
    if spec:
        out += [_limit(SPEC_LIMIT, "spec"), _limit(-SPEC_LIMIT, "spec")]
    return out


POSITION = (("x", "x"), ("y", "y"))
ANGLE = (("theta0", "θ0"), ("theta_t", "θt"))


def _plots() -> dict[str, dict[str, Any]]:
    force = [
        _path("F_yd", "F_yd", COLORS[0]),
        _path("F_meas", "F_meas", COLORS[1]),
        _path("F_virtual", "F_virt", COLORS[2]),
    ]
    contact = [_path("contact_norm", "|F|", COLORS[1], 1.5), _path("force_limit", "limit", "#000000", 2),
               _path("F_contact", "axial", COLORS[0]), _path("F_resist", "resist", COLORS[2])]  # fmt: skip
    return {
        "Plot!error_x": _plot("X_d − X position", "m", _pose_error("e", POSITION, False)),
        "Plot!error_theta": _plot("X_d − X angle", "rad", _pose_error("e", ANGLE, False)),
        "Plot!error_c_x": _plot("X_c − X position, spec 1e-3", "m", _pose_error("e_c", POSITION, True)),
        "Plot!error_c_theta": _plot("X_c − X angle, spec 1e-3", "rad", _pose_error("e_c", ANGLE, True)),
        "Plot!force": _plot("force along the hole axis", "N", force),
        "Plot!force_error": _plot(
            "force error F_yd − F_meas",
            "N",
            [_path("e_F", "e_F", COLORS[1]), _path("F_friction_target", "F_fric", GREY)],
        ),
        "Plot!contact_force": _plot("net contact force on the plug", "N", contact),
        "Plot!wrist_torque": _plot("wrist torque (tip moment)", "N·m", [_path("wrist_torque", "M_z", COLORS[3])]),
        "Plot!torque": _plot("joint torques", "N·m", [_path(f"tau[{i}]", f"τ{i}", COLORS[i]) for i in range(4)]),
        "Plot!rbf": _plot(
            "RBF weight norms ‖W_hat_i‖", "-", [_path(f"W_norm[{i}]", f"W{i}", COLORS[i]) for i in range(4)]
        ),
    }


def _three_d(title: str, follow: str, distance: float, target: list[float], axis: float, line: float) -> dict:
    """A top-down orthographic 3D panel: ``distance`` is the visible height [m], ``target`` the point in view's
    centre in the ``follow`` frame (Lichtblick 1.28 places the camera by ``targetOffset`` only)."""
    camera = {
        "perspective": False,
        "distance": distance,
        "phi": 0.1,
        "thetaOffset": 0,
        "target": [0, 0, 0],
        "targetOffset": target,
        "targetOrientation": [0, 0, 0, 1],
        "fovy": 45,
        "near": 0.01,
        "far": 100,
    }
    cfg = {
        "cameraState": camera,
        "followMode": "follow-pose",
        "followTf": follow,
        "scene": {"transforms": {"showLabel": False, "axisScale": axis, "lineWidth": line, "enablePreloading": True}},
        "transforms": {},
        "topics": {"/scene": {"visible": True}},
        "layers": {},
    }
    return _titled(cfg, title)


def _panels(camera: bool) -> dict[str, dict[str, Any]]:
    panels: dict[str, dict[str, Any]] = {
        # the hole frame: origin at the mouth, depth along -y; the plug starts 0.5 m to the right, 0.5 m above; 0.4 m
        # of height in view: the plug (0.1 m) about a quarter of the panel
        "3D!robot": _three_d("task: plug and hole (/scene + /tf, hole frame)", "hole", 0.4, [0.06, 0.04, 0], 0.02, 1),
        "RosOut!log": _titled({"searchTerms": [], "minLogLevel": 1, "topicToRender": "/log"}, "events (/log)"),
        "StateTransitions!contact": _titled(
            {
                "isSynced": True,
                "showPoints": False,
                "paths": [
                    {
                        "value": f"{PLOT_TOPIC}.stage",
                        "label": "stage",
                        "enabled": True,
                        "timestampMethod": "receiveTime",
                    },
                    {
                        "value": f"{PLOT_TOPIC}.contact",
                        "label": "contact",
                        "enabled": True,
                        "timestampMethod": "receiveTime",
                    },
                    {  # what the target depth counts on ([verdicts]): 1 while the tip is between the walls
                        "value": f"{PLOT_TOPIC}.in_hole",
                        "label": "in hole",
                        "enabled": True,
                        "timestampMethod": "receiveTime",
                    },
                ],
            },
            "stage, contact state (clearance hole), tip in the hole",
        ),
        **_plots(),
    }
    if camera:
        panels["Image!cam"] = _titled(
            {"imageMode": {"imageTopic": "/camera"}, "scene": {"transforms": {"enablePreloading": True}}},
            "camera (/camera, runs with --video)",
        )
    else:
        panels["3D!overview"] = _three_d("the whole robot (world frame)", "world", 3.2, [0.2, 0.6, 0], 0.1, 1)
    return panels


def _split(first: Any, second: Any, direction: str, percent: float) -> dict[str, Any]:
    return {"first": first, "second": second, "direction": direction, "splitPercentage": percent}


def _row(*ids: str) -> Any:
    """Panels side by side, equal widths."""
    if len(ids) == 1:
        return ids[0]
    return _split(ids[0], _row(*ids[1:]), "row", 100.0 / len(ids))


def _tree(camera: bool) -> dict[str, Any]:
    left = _split(
        "3D!robot", _split("Image!cam" if camera else "3D!overview", "RosOut!log", "column", 62), "column", 52
    )
    errors = _row("Plot!error_x", "Plot!error_theta", "Plot!error_c_x", "Plot!error_c_theta")
    forces = _row("Plot!force", "Plot!force_error", "Plot!torque")
    contact = _row("StateTransitions!contact", "Plot!contact_force", "Plot!wrist_torque")
    right = _split(errors, _split(forces, _split(contact, "Plot!rbf", "column", 62), "column", 36), "column", 26)
    return _split(left, right, "row", 34)


def layouts() -> dict[str, dict[str, Any]]:
    """File name -> layout (:data:`LAYOUT_FILES`)."""
    return {
        name: {
            "configById": _panels(camera),
            "globalVariables": {},
            "userNodes": {},
            "playbackConfig": {"speed": 1},
            "layout": _tree(camera),
        }
        for name, camera in LAYOUT_FILES.items()
    }


def plot_paths(layout: dict[str, Any]) -> list[str]:
    """Every message path a layout reads (reference lines, which are numbers, left out)."""
    values = [p["value"] for cfg in layout["configById"].values() for p in cfg.get("paths", [])]
    return [v for v in values if v.startswith("/")]


def text(layout: dict[str, Any]) -> str:
    return json.dumps(layout, indent=2, ensure_ascii=False) + "\n"


def write_layouts(folder: Path) -> list[Path]:
    """Write every layout into ``folder``; returns the paths."""
    out = []
    for name, layout in layouts().items():
        path = Path(folder) / name
        path.write_text(text(layout), encoding="utf-8")
        out.append(path)
    return out


if __name__ == "__main__":
    print("wrote", ", ".join(str(p) for p in write_layouts(Path(sys.argv[1] if len(sys.argv) > 1 else "foxglove"))))
