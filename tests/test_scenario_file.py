"""Scenario files: a Scenario from a mapping, YAML or JSON; bad keys and values refused by name."""

import dataclasses
import json

import pytest

from hfv_gym.scenario_file import load_scenario, scenario_from_dict
from hfv_gym.scenarios import SCENARIOS, RandomCommands, Range, Scenario

STEEP = """
name: steep
description: pitch-hybrid, shorter, with a late morph
base: pitch-hybrid
duration: 1.5
morph_time: [1.0, 1.2]
sensor_noise: 1.0e-3
random_commands: {n_steps: [1, 2], value_deg: [-3, 3]}
"""


def test_a_yaml_file_gives_the_scenario_it_describes(tmp_path):
    path = tmp_path / "steep.yaml"
    path.write_text(STEEP)
    expected = dataclasses.replace(
        SCENARIOS["pitch-hybrid"], name="steep", description="pitch-hybrid, shorter, with a late "
        "morph", duration=1.5, morph_time=Range(1.0, 1.2), sensor_noise=Range.fixed(1e-3),
        random_commands=RandomCommands(n_steps=(1, 2), value_deg=Range(-3.0, 3.0)),
    )  # fmt: skip
    assert load_scenario(path) == expected


def test_a_json_file_without_a_base_gives_every_field(tmp_path):
    data = {
        "name": "plain",
        "description": "theta step, no morph",
        "tracked": [False, False, True],
        "commands": [[0.0, [0.0, 0.0, 0.05]]],
        "morph_time": None,
        "d_mu_deg": [-2, 2],
    }
    path = tmp_path / "plain.json"
    path.write_text(json.dumps(data))
    scenario = load_scenario(path)
    assert scenario == Scenario(
        "plain", "theta step, no morph", (False, False, True),
        commands=((0.0, (0.0, 0.0, 0.05)),), morph_time=None, d_mu_deg=Range(-2.0, 2.0),
    )  # fmt: skip


@pytest.mark.parametrize(
    "change, message",
    [
        ({"durration": 1.0}, "unknown field 'durration'; valid fields: .*'duration'"),
        ({"random_commands": {"n_step": [1, 2]}}, "unknown field 'random_commands.n_step'"),
        ({"duration": "long"}, "field 'duration' must be a number, got 'long'"),
        ({"duration": -1.0}, "duration must be > 0, got -1.0"),
        ({"sensor_noise": [0.1, 0.0]}, r"field 'sensor_noise' must be .*, got \[0.1, 0.0\]"),
        ({"morph_time": [1, 2, 3]}, r"field 'morph_time' must be a number or \[low, high\]"),
        ({"tracked": [1, 0, 0]}, r"field 'tracked\[0\]' must be true or false, got 1"),
        ({"tracked": [True]}, "field 'tracked' must be a list of 3 entries"),
        ({"random_commands": {"n_steps": [1.5, 2]}}, r"'random_commands.n_steps\[0\]'.*1.5"),
        ({"preset": "mars"}, "unknown preset 'mars'"),
        (
            {"sensor_noise": -1e-3},
            r"sensor_noise must be >= 0.*-0.001",
        ),
        ({"inertia_spread": True}, "field 'inertia_spread' must be a number, got True"),
        ({"base": "mars"}, "'base' must name a built-in scenario, got 'mars'"),
        ({1: 2}, "unknown field '1'"),
        ({"name": " "}, "field 'name' must not be blank"),
    ],
)
def test_a_bad_field_or_value_is_refused_by_name(change, message):
    with pytest.raises(ValueError, match=message):
        scenario_from_dict({"name": "x", "base": "pitch-hybrid", **change})


def test_missing_fields_and_broken_files_are_refused_naming_them(tmp_path):
    with pytest.raises(ValueError, match=r"missing field\(s\) \['description', 'tracked'\]"):
        scenario_from_dict({"name": "x"})
    with pytest.raises(ValueError, match="missing field 'name'"):
        scenario_from_dict({"base": "pitch-hybrid"})
    with pytest.raises(ValueError, match="must be a mapping"):
        scenario_from_dict([1, 2])
    for name, text, message in (("a.json", "{oops", "not valid JSON"),
                                ("b.yaml", "a: [1", "not valid YAML"),
                                ("c.yaml", "- 1", "a scenario must be a mapping")):  # fmt: skip
        (tmp_path / name).write_text(text)
        with pytest.raises(ValueError, match=f"scenario file .*{name}: {message}"):
            load_scenario(tmp_path / name)
    with pytest.raises(ValueError, match="nowhere.yaml: cannot be read"):
        load_scenario(tmp_path / "nowhere.yaml")


def test_a_changed_scenario_may_not_take_a_built_in_name():
    assert (
        scenario_from_dict({"name": "pitch-hybrid", "base": "pitch-hybrid"})
        == SCENARIOS["pitch-hybrid"]
    )
    with pytest.raises(ValueError, match="name 'pitch-hybrid' is that of a built-in scenario"):
        scenario_from_dict({"name": "pitch-hybrid", "base": "pitch-hybrid", "duration": 2.0})
