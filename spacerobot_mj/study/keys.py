"""What a study may disperse: every scenario key the loader reads, by its dotted path, one element of a vector by
index, and a controller's constructor options (docs/studies.md, whose list is generated from :func:`doc_list`).

Scenario keys are named as :func:`~spacerobot_mj.core.scenario.apply_overrides` sets them: ``hole.tilt_rad``,
``sensors.delay_s``, ``sensors.wrist_force.bias_n[0]``, ``stages.insert.settle_s``,
``stages.insert.X_d.quintic_to[2]``. The list is made of the loader's own key tuples (``UNCERTAINTY_KEYS``,
``HOLE_KEYS``, the sensor presets' tables, ...), so a key the loader gains is dispersible, or is refused with a
reason in :data:`NOT_DISPERSIBLE` (a test keeps every loader key in one of the two). Values are never checked
here: every dispersed value a study file names is given to the loader itself at load (:func:`check_values`).

A vector element needs the vector: when the scenario file leaves it out, the loader's own value is written in
first (:func:`with_vectors`: the sensor or actuator preset's, or the parsed scenario's ``initial_q_theta`` and
stage ``axis``).

``controller.<option>`` is a keyword of the constructor of every controller of the study, checked by name and
type as ``--set`` checks it (:func:`spacerobot_mj.controllers.loading.check_options`), and passed to the run as
an option, never written into the scenario.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable, Mapping

__all__ = [
    "CONTROLLER_PREFIX",
    "NOT_DISPERSIBLE",
    "STAGE_NOT_DISPERSIBLE",
    "check_key",
    "check_values",
    "doc_list",
    "scenario_keys",
    "split_overrides",
    "with_vectors",
]

CONTROLLER_PREFIX = "controller."
_INDEX = re.compile(r"^(?P<path>.+)\[(?P<i>\d+)\]$")
VEC4 = 4  # the loader's [theta0, x, y, theta_t] vectors (initial_q_theta, a stage's axis and quintic_to)

#: top-level keys of a scenario file that are not dispersed, and why
NOT_DISPERSIBLE = {
    "name": "a label",
    "description": "a label",
    "paper_section": "a label",
    "seed": "the scenario seed is set per run by the study (each run's own seed); do not disperse it",
    "duration_s": "the stages must end at it; disperse a stage's keys instead",
    "model": "the robot: a study runs one robot's controllers, each row the metrics of that robot",
    "stages": "a list of tables; disperse one stage's key, stages.<name>.<key>",
    "control.controller": "the study's `controllers` list names the controllers",
    "control.options": "disperse a controller option as controller.<option>",
}
#: keys of a stage that are not dispersed, and why
STAGE_NOT_DISPERSIBLE = {
    "name": "the stage's label",
    "t_start": "the stages must stay contiguous from 0 to duration_s",
    "t_end": "the stages must stay contiguous from 0 to duration_s",
    "X_d": "a table; disperse one element of stages.<name>.X_d.quintic_to",
    "X_d.points": "a list of [t, theta0, x, y, theta_t] points of any length",
    "F_yd": "a force profile [[t, F], ...]; only a constant F_yd is dispersible",
}
#: dispersible top-level keys: None a scalar, n a vector of n numbers
_TOP = {"force_limit_n": None, "variant": None, "initial_q_theta": VEC4}
#: dispersible keys of every stage (``stages.<name>.<key>``)
_STAGE = {
    "settle_s": None, "F_yd": None, "impedance": None, "tracked": None, "holding": None, "grasp": None,
    "contact": None, "axis": VEC4, "X_d.quintic_to": VEC4,
}  # fmt: skip


def _preset_keys(presets: Mapping[str, dict], table_keys: Iterable[str]) -> dict[str, int | None]:
    """A preset-based table's keys (``[sensors]``, ``[actuators]``) as dotted paths, sub-tables expanded; a key
    whose preset value is a list anywhere is a vector of that length."""
    out: dict[str, int | None] = {}
    for k in table_keys:
        values = [p[k] for p in presets.values() if k in p]
        if values and isinstance(values[0], dict):
            for sub in values[0]:
                lists = [v[sub] for v in values if isinstance(v.get(sub), list)]
                out[f"{k}.{sub}"] = len(lists[0]) if lists else None
        else:
            lists = [v for v in values if isinstance(v, list)]
            out[k] = len(lists[0]) if lists else None
    return out


def _tables() -> dict[str, dict[str, int | None]]:
    """table -> its dispersible keys, from the loader's key tuples and presets."""
    from ..core.scenario import FRICTION_KEYS, HOLE_KEYS, SUCCESS_KEYS, UNCERTAINTY_KEYS
    from ..core.sensing import ACTUATOR_KEYS, ACTUATOR_PRESETS, PRESETS, SENSOR_KEYS

    def scalars(keys: Iterable[str]) -> dict[str, int | None]:
        return dict.fromkeys(keys)

    return {
        "physics": scalars(("dt_s",)),  # the loader's [physics] and [control] keys (core/scenario.py)
        "control": scalars(("dt_s",)),
        "uncertainty": scalars(UNCERTAINTY_KEYS),
        "friction": scalars(FRICTION_KEYS),
        "sensors": _preset_keys(PRESETS, SENSOR_KEYS),
        "actuators": _preset_keys(ACTUATOR_PRESETS, ACTUATOR_KEYS),
        "hole": scalars(HOLE_KEYS),
        "success": scalars(SUCCESS_KEYS),
    }


def _stages(raw: dict) -> list[dict]:
    return [s for s in raw.get("stages", []) if isinstance(s, dict) and isinstance(s.get("name"), str)]


def scenario_keys(raw: dict) -> dict[str, int | None]:
    """Every dispersible scenario key of a parsed scenario file (stages by name) -> None (a scalar) or the length
    of its vector (dispersed one element at a time, ``key[i]``)."""
    out = dict(_TOP)
    for table, keys in _tables().items():
        out.update({f"{table}.{k}": n for k, n in keys.items()})
    for s in _stages(raw):
        for k, n in _STAGE.items():
            if k == "F_yd" and not isinstance(s.get("F_yd", 0.0), int | float):
                continue
            if k == "X_d.quintic_to" and not (isinstance(s.get("X_d"), dict) and "quintic_to" in s["X_d"]):
                continue
            out[f"stages.{s['name']}.{k}"] = n
    return out


def _reasons(raw: dict) -> dict[str, str]:
    out = dict(NOT_DISPERSIBLE)
    for s in _stages(raw):
        out.update({f"stages.{s['name']}.{k}": why for k, why in STAGE_NOT_DISPERSIBLE.items()})
    return out


def _names(valid: Mapping[str, int | None]) -> list[str]:
    return [k if n is None else f"{k}[{i}]" for k, n in valid.items() for i in ([0] if n is None else range(n))]


def check_key(raw: dict, key: str) -> None:
    """Raise ValueError (one line, with the nearest valid key) unless ``key`` is a dispersible key of this
    scenario file (a scenario key; controller options are :func:`check_values`' part)."""
    m = _INDEX.match(key)
    path, index = (m["path"], int(m["i"])) if m else (key, None)
    valid = scenario_keys(raw)
    if path in valid:
        n = valid[path]
        if index is None and n is not None:
            raise ValueError(f"not a dispersible scalar: a vector of {n}; disperse one element, "
                             f"{path}[0] .. {path}[{n - 1}]")  # fmt: skip
        if index is not None and n is None:
            raise ValueError(f"{path} is a scalar, not a vector: disperse {path} itself")
        if index is not None and n is not None and index >= n:
            raise ValueError(f"index {index} out of range: {path} is a vector of {n} (0..{n - 1})")
        return
    why = _reasons(raw).get(path)
    if why:
        raise ValueError(f"cannot be dispersed: {why}")
    names = _names(valid)
    near = difflib.get_close_matches(key, names, n=1, cutoff=0.5)
    hint = f" (did you mean {near[0]!r}?)" if near else ""
    raise ValueError(f"not a dispersible scenario key{hint}; valid: {', '.join(names)}, controller.<option>")


def split_overrides(overrides: Mapping[str, object]) -> tuple[dict, dict]:
    """(scenario keys, controller options) of a run's dispersed values: ``controller.kp`` -> option ``kp``."""
    scenario, options = {}, {}
    for k, v in overrides.items():
        if k.startswith(CONTROLLER_PREFIX):
            options[k.removeprefix(CONTROLLER_PREFIX)] = v
        else:
            scenario[k] = v
    return scenario, options


def _get(raw: dict, path: str):
    """The value at a dotted path of a parsed scenario file (stages by name), or None."""
    node: object = raw
    parts = path.split(".")
    if parts[0] == "stages":
        rest = path.removeprefix("stages.")
        named = [s for s in _stages(raw) if rest.startswith(s["name"] + ".")]
        if not named:
            return None
        node = max(named, key=lambda s: len(s["name"]))
        parts = rest[len(node["name"]) + 1 :].split(".")
    for p in parts:
        if not isinstance(node, dict) or p not in node:
            return None
        node = node[p]
    return node


def _loader_vector(raw: dict, path: str) -> list | None:
    """The loader's value of a vector the file leaves out: the preset's (sensors, actuators) or the parsed
    scenario's (initial_q_theta, a stage's axis); None where there is none."""
    from ..core.scenario import parse_scenario
    from ..core.sensing import ACTUATOR_PRESETS, PRESETS

    parts = path.split(".")
    if parts[0] in ("sensors", "actuators"):
        presets = PRESETS if parts[0] == "sensors" else ACTUATOR_PRESETS
        table = raw.get(parts[0], {})
        value: object = presets.get(table.get("preset", "ideal"), {}) if isinstance(table, dict) else {}
        for p in parts[1:]:
            value = value.get(p) if isinstance(value, dict) else None
        return list(value) if isinstance(value, list | tuple) else None
    sc = parse_scenario(raw)
    if path == "initial_q_theta":
        return list(sc.initial_q_theta)
    if path.startswith("stages.") and path.endswith(".axis"):
        name = path.removeprefix("stages.").removesuffix(".axis")
        return next(list(s.axis) for s in sc.stages if s.name == name)
    return None


def with_vectors(raw: dict, keys: Iterable[str]) -> dict:
    """``raw`` with the loader's value written in for every vector an indexed key names and the file leaves out
    (a copy; ``raw`` itself if none is missing). Raises ValueError when there is no vector to take an element of."""
    from ..core.scenario import apply_overrides

    missing: dict[str, object] = {}
    for key in keys:
        m = _INDEX.match(key)
        if not m or isinstance(_get(raw, m["path"]), list) or m["path"] in missing:
            continue
        vec = _loader_vector(raw, m["path"])
        if vec is None:
            raise ValueError(f"the scenario has no {m['path']} to take element {m['i']} of (its preset has none): "
                             f"give {m['path']} in the scenario file")  # fmt: skip
        missing[m["path"]] = vec
    return apply_overrides(raw, missing) if missing else raw


def check_values(raw: dict, src: str, key: str, values: Iterable, controllers: Iterable[str]) -> None:
    """Raise ValueError (one line) unless every value of ``key`` gives a valid run: a scenario key through the
    scenario loader itself, ``controller.<option>`` through every controller's option check (name and type, as
    ``--set``)."""
    from ..core.scenario import ScenarioError, apply_overrides, parse_scenario

    if key.startswith(CONTROLLER_PREFIX):
        from ..controllers.loading import ControllerError, check_options, resolve

        option = key.removeprefix(CONTROLLER_PREFIX)
        if not option.isidentifier():
            raise ValueError(f"expected controller.<option> with an option's name (a whole option), got {key!r}")
        for c in controllers:
            factory, label, _ = resolve(c)
            try:
                for v in values:
                    check_options(factory, {option: v}, label)
            except ControllerError as exc:
                raise ValueError(str(exc)) from None
        return
    check_key(raw, key)
    base = with_vectors(raw, [key])
    for v in values:
        try:
            parse_scenario(apply_overrides(base, {key: v}), src)
        except ScenarioError as exc:
            msg = str(exc).removeprefix(f"{src}: ")
            raise ValueError(f"value {v!r} gives an invalid scenario: {msg}") from None


def doc_list() -> str:
    """The dispersible keys as docs/studies.md lists them (its generated block ``dispersible_keys``)."""

    def show(k: str, n: int | None) -> str:
        return f"`{k}`" if n is None else f"`{k}[i]` (i < {n})"

    lines = ["- top level: " + ", ".join(show(k, n) for k, n in _TOP.items())]
    for table, keys in _tables().items():
        lines.append(f"- `[{table}]`: " + ", ".join(show(f"{table}.{k}", n) for k, n in keys.items()))
    lines.append("- every stage, by name: " + ", ".join(show(f"stages.<name>.{k}", n) for k, n in _STAGE.items())
                 + " (a constant `F_yd` only; `quintic_to` of a quintic stage)")  # fmt: skip
    lines.append("- `controller.<option>`: a constructor option of every controller of the study, checked by name "
                 "and type as `--set` checks it")  # fmt: skip
    never = [f"`{k}` ({why})" for k, why in NOT_DISPERSIBLE.items()]
    never += [f"`stages.<name>.{k}` ({why})" for k, why in STAGE_NOT_DISPERSIBLE.items()]
    lines.append("- not dispersible: " + "; ".join(never))
    return "\n".join(lines) + "\n"
