"""What a study may disperse: every scenario key the loader reads, by its dotted path and vector elements by index,
and a controller's options; the override helpers that write them into a scenario; one line for a key that is not
there or cannot be dispersed; a run that takes them."""

import math
import re
import tomllib

import pytest

from spacerobot_mj.core.scenario import (
    STAGE_KEYS,
    TOP,
    ScenarioError,
    apply_overrides,
    load_scenario,
    parse_scenario,
    resolve_path,
    with_overrides,
)
from spacerobot_mj.core.tomlw import dumps
from spacerobot_mj.resources import bundled
from spacerobot_mj.study import StudyError, parse_study
from spacerobot_mj.study import keys as K
from spacerobot_mj.study.task import run_one, scenario_text_with
from tests.helpers import ROOT

TASK_PD = f"{ROOT / 'examples' / 'my_controller.py'}:TaskPD"


def clearance_raw() -> dict:
    """The bundled clearance scenario with both sensing presets realistic and its friction explicit: every table
    the loader reads is there."""
    raw = tomllib.loads(resolve_path("insertion_clearance").read_text())
    raw["friction"] = {"kind": "none"}
    raw["sensors"] = {"preset": "realistic"}
    raw["actuators"] = {"preset": "realistic"}
    return raw


def _element_keys(raw: dict) -> list[str]:
    return [k if n is None else f"{k}[0]" for k, n in K.scenario_keys(raw).items()]


# -- the list is the loader's ------------------------------------------------------------------------
@pytest.mark.parametrize("key", _element_keys(clearance_raw()))
def test_every_dispersible_key_is_read_by_the_loader(key):
    """A wrong value of each listed key is the loader's error about that key, not an unknown key: the loader
    reads it (a key it ignored would load; one it does not know would be 'unknown')."""
    raw = K.with_vectors(clearance_raw(), [key])
    with pytest.raises(ScenarioError) as e:
        parse_scenario(apply_overrides(raw, {key: "bogus"}), "s.toml")
    msg = str(e.value)
    name = key.rpartition(".")[2].partition("[")[0]
    assert "unknown key" not in msg and (name in msg or "plug" in msg), msg


def test_every_loader_key_is_dispersible_or_refused_with_a_reason():
    listed = set(K._TOP) | set(K._tables()) | set(K.NOT_DISPERSIBLE)
    assert set(TOP) <= listed, set(TOP) - listed
    stage = {k.partition(".")[0] for k in K._STAGE} | set(K.STAGE_NOT_DISPERSIBLE)
    assert set(STAGE_KEYS) <= stage, set(STAGE_KEYS) - stage


def _leaves(raw: dict):
    """Dotted keys of a scenario file's values: tables walked, stages by name, lists whole."""

    def walk(node, prefix):
        if isinstance(node, dict):
            for k, v in node.items():
                yield from walk(v, f"{prefix}{k}.")
        else:
            yield prefix[:-1]

    for k, v in raw.items():
        if k == "stages":
            for s in v:
                yield from walk(s, f"stages.{s['name']}.")
        else:
            yield from walk(v, f"{k}.")


@pytest.mark.parametrize("name", bundled("scenarios"))
def test_every_key_of_the_bundled_scenarios_is_dispersible_or_refused(name):
    raw = tomllib.loads(resolve_path(name).read_text())
    for key in _leaves(raw):
        try:
            K.check_key(raw, key)
        except ValueError as exc:
            assert "cannot be dispersed" in str(exc) or "disperse one element" in str(exc), (key, str(exc))


BAD_KEYS = {
    "hole.tilt": "did you mean 'hole.tilt_rad'",
    "sensors.wrist_force.bias_n": "a vector of 2; disperse one element, sensors.wrist_force.bias_n[0]",
    "initial_q_theta[4]": "index 4 out of range",
    "force_limit_n[0]": "is a scalar, not a vector",
    "stages.insert.t_end": "cannot be dispersed: the stages must stay contiguous",
    "stages.close.F_yd": "only a constant F_yd is dispersible",
    "control.options": "as controller.<option>",
    "stages.nosuch.settle_s": "not a dispersible scenario key",
}


@pytest.mark.parametrize("key", BAD_KEYS)
def test_a_key_that_is_not_there_or_cannot_be_dispersed(key):
    with pytest.raises(ValueError) as e:
        K.check_key(clearance_raw(), key)
    assert BAD_KEYS[key] in str(e.value) and "\n" not in str(e.value)


# -- writing them into a scenario ------------------------------------------------------------------
def test_apply_overrides_paths_stages_and_elements():
    raw = {"a": {"b": {"c": [1.0, 2.0]}}, "stages": [{"name": "x.y", "s": 1}, {"name": "x", "s": 2}]}
    out = apply_overrides(raw, {"a.b.c[1]": 5.0, "stages.x.y.s": 3, "stages.x.s": 4, "t.u": 1, "a.d": 0})
    assert out == {"a": {"b": {"c": [1.0, 5.0]}, "d": 0}, "t": {"u": 1},
                   "stages": [{"name": "x.y", "s": 3}, {"name": "x", "s": 4}]}  # fmt: skip
    assert raw["a"]["b"]["c"] == [1.0, 2.0] and raw["stages"][0]["s"] == 1  # a copy
    for key, fragment in (("stages.z.s", "no stage of that name"), ("a.b.c[2]", "a list of 2"),
                          ("a.e[0]", "no list"), ("a.b.c.d", "is not a table"), ("a[x]", "path[index]")):  # fmt: skip
        with pytest.raises(ScenarioError, match=re.escape(fragment)):
            apply_overrides(raw, {key: 1.0})


def test_with_overrides_names_the_file():
    sc = load_scenario("insertion_constant_friction")
    assert with_overrides(sc, {"stages.insert.settle_s": 0.5}).stages[-1].settle_s == 0.5
    with pytest.raises(ScenarioError, match=r"insertion_constant_friction\.toml: stages\.nosuch\.x: no stage"):
        with_overrides(sc, {"stages.nosuch.x": 1})


def test_a_vector_the_file_leaves_out_is_the_loaders():
    raw = clearance_raw()
    out = K.with_vectors(raw, ["sensors.wrist_force.bias_n[1]", "initial_q_theta[0]", "stages.insert.axis[2]"])
    assert out["sensors"]["wrist_force"]["bias_n"] == [0.0, 0.0]
    assert out["initial_q_theta"] == raw["initial_q_theta"]
    assert next(s for s in out["stages"] if s["name"] == "insert")["axis"] == [0.0, 0.0, -1.0, 0.0]
    del raw["initial_q_theta"]  # the loader's default pose
    assert K.with_vectors(raw, ["initial_q_theta[1]"])["initial_q_theta"][1] == pytest.approx(math.pi / 6)
    raw["actuators"] = {}  # ideal: no torque limit of its own
    with pytest.raises(ValueError, match="no actuators.torque_limit_nm to take element 1"):
        K.with_vectors(raw, ["actuators.torque_limit_nm[1]"])


# -- in a study ------------------------------------------------------------------------------------
def _study(tmp_path, dispersions: dict, controllers=("nominal_rbf",), **extra) -> dict:
    (tmp_path / "c.toml").write_text(dumps(clearance_raw()))
    return {"name": "k", "scenario": "c.toml", "controllers": list(controllers), "runs": 2,
            "dispersions": dispersions, **extra}  # fmt: skip


BAD_STUDIES = {
    "unknown option": ({"controller.kpp": {"uniform": [1.0, 2.0]}}, (TASK_PD,), "unknown option 'kpp' (did you mean"),
    "option of one controller only": (
        {"controller.kp": {"uniform": [1.0, 2.0]}},
        (TASK_PD, "pd"),
        "controller pd: unknown option 'kp'",
    ),  # fmt: skip
    "option type": ({"controller.force_feedforward": {"uniform": [0.0, 1.0]}}, (TASK_PD,), "expects bool, got float"),
    "option element": ({"controller.kp[0]": {"uniform": [1.0, 2.0]}}, (TASK_PD,), "a whole option"),
    "a vector element out of the loader's range": (
        {"sensors.wrist_force.bias_n[0]": {"uniform": [0.0, 2e3]}},
        ("pd",),
        "bias_n[0]: must be <= 1000.0",
    ),  # fmt: skip
    "delay not a multiple": ({"sensors.delay_s": {"choice": [0.001, 0.0015]}}, ("pd",), "multiple of the control"),
    "hole tilt beyond the limit": ({"hole.tilt_rad": {"normal": [0.15, 0.01]}}, ("pd",), "geometric limit"),
}


@pytest.mark.parametrize("case", BAD_STUDIES)
def test_a_bad_dispersion_is_one_line(tmp_path, case):
    disp, ctrls, fragment = BAD_STUDIES[case]
    with pytest.raises(StudyError) as e:
        parse_study(_study(tmp_path, disp, ctrls), "s.toml", tmp_path, allow_code=True)
    msg = str(e.value)
    assert fragment in msg and "\n" not in msg and msg.startswith("s.toml: dispersions."), msg


@pytest.mark.slow
def test_a_run_takes_the_dispersed_values():
    """A sensor delay, a bias element and a controller option each change the run as they should."""
    sc = {"name": "tiny", "duration_s": 0.08, "physics": {"dt_s": 0.001},
          "control": {"dt_s": 0.001, "controller": "nominal_rbf"},
          "stages": [{"name": "move", "t_start": 0.0, "t_end": 0.08, "impedance": "measured",
                      "X_d": {"quintic_to": [0.0, 1.6, 0.45, 2.7]}}]}  # fmt: skip
    text = dumps(sc)
    written = tomllib.loads(scenario_text_with(text, {"sensors.wrist_force.bias_n[1]": 2.0, "controller.kp": 1.0}))
    assert written["sensors"]["wrist_force"]["bias_n"] == [0.0, 2.0] and "options" not in written["control"]

    def run(overrides, controller="nominal_rbf"):
        row = run_one(text, "x", overrides, controller, 1)
        assert row["status"] == "ok", row["message"]
        return row

    base = run({})
    biased = run({"sensors.wrist_force.bias_n[1]": 2.0})
    # the measured impedance complies with the force the controller senses: a bias moves the plug
    assert biased["stages.move.errors.y_m.rms"] != base["stages.move.errors.y_m.rms"]
    delayed = run({"sensors.delay_s": 0.005})
    assert delayed["stages.move.errors.y_m.rms"] != base["stages.move.errors.y_m.rms"]
    soft, stiff = run({"controller.kp": 100.0}, TASK_PD), run({"controller.kp": 900.0}, TASK_PD)
    assert stiff["stages.move.errors.y_m.rms"] < soft["stages.move.errors.y_m.rms"]
