"""The parameter file: the default crane of docs/formats.md loads, every kind of bad file is refused by name."""

import copy
import json
import math
import os

import pytest

from antiswing.config import (config_from_dict, default_config, load_config, loads_config,
                                  paper_config, save_config)
from antiswing.errors import ConfigError

CONTRACT_EXAMPLE = {
    "crane": {"cable_length_m": 0.9, "load_mass_kg": 0.6, "trolley_mass_kg": 2.0,
              "jib_inertia_kgm2": 1.2, "motor_gain_x": 1.0, "motor_gain_gamma": 0.6,
              "voltage_limit_v": 10.0},
    "friction": {"x": {"coulomb_v": 0.9, "viscous_vs": 1.5},
                 "gamma": {"coulomb_v": 1.17, "viscous_vs": 0.083}},
}


def changed(path, value):
    data = copy.deepcopy(CONTRACT_EXAMPLE)
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


def test_contract_example_loads_with_symmetric_friction():
    config = config_from_dict(CONTRACT_EXAMPLE)
    assert config.crane.cable_length_m == 0.9
    fx = config.friction("x")
    assert (fx.c_pos, fx.c_neg, fx.b_pos, fx.b_neg) == (0.9, 0.9, 1.5, 1.5)
    assert fx.s_pos == fx.c_pos  # no stiction key: breakaway at the Coulomb level
    assert config.crane.swing_period_s == pytest.approx(2 * math.pi * math.sqrt(0.9 / 9.81))


def test_round_trip_through_a_file(tmp_path):
    for config in (default_config(), paper_config()):
        path = tmp_path / "p.json"
        save_config(config, path)
        assert load_config(path) == config


def test_optional_direction_keys_are_read():
    config = paper_config()
    fx = config.friction("x")
    assert (fx.c_pos, fx.c_neg, fx.b_pos, fx.b_neg, fx.s_pos, fx.s_neg) == \
        (0.9, 1.2, 1.5, 6.0, 1.0, 1.2)


@pytest.mark.parametrize("path, value, words", [
    (("crane", "cable_length_m"), 0.0, "crane.cable_length_m"),
    (("crane", "cable_length_m"), -0.5, "crane.cable_length_m"),
    (("crane", "load_mass_kg"), -1.0, "crane.load_mass_kg"),
    (("crane", "trolley_mass_kg"), -2.0, "crane.trolley_mass_kg"),
    (("crane", "jib_inertia_kgm2"), 0, "crane.jib_inertia_kgm2"),
    (("crane", "cable_length_m"), "0.9", "crane.cable_length_m must be a number"),
    (("crane", "cable_length_m"), True, "crane.cable_length_m must be a number"),
    (("crane", "cable_length_m"), None, "crane.cable_length_m must be a number"),
    (("crane", "cable_length_m"), KeyError, "missing required key crane.cable_length_m"),
    (("crane", "cable_length_cm"), 90, "crane.cable_length_cm (did you mean 'cable_length_m' in m"),
    (("crane", "colour"), 1, "unknown key crane.colour"),
    (("friction", "x", "coulomb_v"), -0.1, "friction.x.coulomb_v"),
    (("friction", "x", "coulumb_v"), 0.1, "unknown key friction.x.coulumb_v"),
    (("friction", "y"), {}, "unknown key friction.y"),
    (("friction", "gamma"), KeyError, "friction.gamma"),
    (("friction", "x", "zero_band"), 0.0, "friction.x.zero_band"),
    (("gains",), {}, "unknown key (top level).gains"),
    (("friction", "x", "stiction_v"), 0.1, "friction.x.stiction_v = 0.1 V is below the Coulomb"),
    (("limits",), {"x_min_m": 1.0, "x_max_m": 0.5}, "limits.x_min_m"),
    (("limits",), {"x_max": 1.0}, "unknown key limits.x_max"),
    (("effects",), {"stiction:x": {"excess_v": "big"}}, "effects.stiction:x.excess_v"),
])
def test_bad_values_are_refused_naming_the_field(path, value, words):
    with pytest.raises(ConfigError) as info:
        config_from_dict(changed(path, value))
    assert words in str(info.value)


@pytest.mark.parametrize("text, words", [
    (json.dumps(CONTRACT_EXAMPLE).replace("0.6,", "NaN,", 1), "crane.load_mass_kg must be finite"),
    (json.dumps(CONTRACT_EXAMPLE).replace("1.5", "-Infinity"), "friction.x.viscous_vs must be finite"),
    ('{"crane": ', "not valid JSON"),
    ('[1, 2]', "must be a JSON object"),
])
def test_bad_json_is_refused(text, words):
    with pytest.raises(ConfigError) as info:
        loads_config(text, "p.json")
    assert words in str(info.value) and "p.json" in str(info.value)


def test_huge_value_that_looks_like_centimetres_is_refused():
    with pytest.raises(ConfigError, match=r"crane.cable_length_m = 90.0 m is outside"):
        config_from_dict(changed(("crane", "cable_length_m"), 90))


def test_missing_file_names_the_path(tmp_path):
    with pytest.raises(ConfigError, match="nope.json"):
        load_config(tmp_path / "nope.json")


def test_save_is_atomic_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "p.json"
    save_config(default_config(), path)
    assert json.loads(path.read_text())["crane"]["cable_length_m"] == 0.9
    assert [p.name for p in tmp_path.iterdir()] == ["p.json"]


# --- files no parser should choke on ------------------------------------------------------------

def test_nesting_deeper_than_any_parameter_file_is_refused_before_parsing(tmp_path):
    path = tmp_path / "deep.json"
    path.write_text('{"crane": ' + "[" * 100_000 + "]" * 100_000 + "}")   # RecursionError once
    with pytest.raises(ConfigError, match=r"deep.json: not valid JSON: nested more than 32 "
                                          r"levels deep at line 1 column 42"):
        load_config(path)


def test_brackets_inside_strings_do_not_count_as_nesting():
    data = changed(("crane", "cable_length_m"), 0.9)
    text = json.dumps({**data, "recording": {"notes": "[" * 500}})
    assert loads_config(text).recording["notes"] == "[" * 500


def test_an_integer_of_thousands_of_digits_is_refused_naming_the_field():
    text = json.dumps(CONTRACT_EXAMPLE).replace('"load_mass_kg": 0.6',
                                                '"load_mass_kg": ' + "9" * 5000)
    with pytest.raises(ConfigError, match="crane.load_mass_kg must be finite"):
        loads_config(text)


def test_binary_directory_and_fifo_are_refused_without_blocking(tmp_path):
    binary = tmp_path / "binary.json"
    binary.write_bytes(b'{"crane": "\xff\xfe"}')
    with pytest.raises(ConfigError, match="binary.json line 1: not UTF-8"):
        load_config(binary)
    (tmp_path / "dir.json").mkdir()
    with pytest.raises(ConfigError, match="dir.json: not a regular file .*a directory"):
        load_config(tmp_path / "dir.json")
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)         # nobody writes: an ordinary open would wait forever
    with pytest.raises(ConfigError, match="fifo.json: not a regular file .*named pipe"):
        load_config(fifo)
