"""What a study may disperse: the override helpers that write a run's values into a scenario."""

import re

import pytest

from spacerobot_mj.core.scenario import ScenarioError, apply_overrides, load_scenario, with_overrides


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
