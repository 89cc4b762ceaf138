"""Schema-checked TOML loading: every kind of mistake is refused with a clear message."""
from __future__ import annotations

import pytest

from plant_emulator.config import ConfigError, Field, load_toml, prefixed, validate

SCHEMA = {
    "beam.ei_base_Nm2": Field(float, min=0.0, exclusive_min=True, required=True),
    "beam.sections": Field(int, min=1, max=12, default=6),
    "run.mode": Field(str, choices=("off", "full"), default="off"),
    "run.verbose": Field(bool, default=False),
    "lever.segment": Field(list, min=1, max=4, item={
        "t_s": Field(float, min=0.0, required=True),
        "deadman": Field(bool, default=True),
    }),
}


def write(tmp_path, text, name="ladder.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def load(tmp_path, text):
    return load_toml(write(tmp_path, text), SCHEMA)


def test_valid_file_gives_flat_keys_with_defaults(tmp_path):
    values = load(tmp_path, "[beam]\nei_base_Nm2 = 9\n[[lever.segment]]\nt_s = 1\n")
    assert values == {
        "beam.ei_base_Nm2": 9.0, "beam.sections": 6, "run.mode": "off", "run.verbose": False,
        "lever.segment": [{"t_s": 1.0, "deadman": True}],
    }
    assert isinstance(values["beam.ei_base_Nm2"], float)  # int accepted for float


@pytest.mark.parametrize("text, message", [
    ("[beam]\nei_base_Nm2 = -3\n", "ladder.toml: beam.ei_base_Nm2 = -3 is out of range (must be > 0)"),
    ("[beam]\nei_base_Nm2 = 1\nsections = 13\n", "beam.sections = 13 is out of range (must be in [1, 12])"),
    ("[beam]\nei_base_Nm2 = 1\nsections = 2.5\n", "beam.sections = 2.5 has the wrong type (expected int, got float)"),
    ("[beam]\nei_base_Nm2 = 1\nsections = true\n", "beam.sections = True has the wrong type (expected int, got bool)"),
    ("[beam]\nei_base_Nm2 = true\n", "expected float, got bool"),
    ("[beam]\nei_base_Nm2 = \"9e8\"\n", "expected float, got str"),
    ("[beam]\nei_base_Nm2 = nan\n", "not a finite number"),
    ("[beam]\nei_base_nm2 = 1\n", "unknown key beam.ei_base_nm2 (known keys under [beam]: ei_base_Nm2, sections); did you mean beam.ei_base_Nm2?"),
    ("[beam]\nei_base_Nm2 = 1\n[extra]\nx = 1\n", "unknown key extra.x (known top-level names: beam, lever, run)"),
    ("beam = 3\n", "beam must be a table of keys, not a value"),
    ("[run]\nmode = \"full\"\n", "missing required key beam.ei_base_Nm2 (must be > 0)"),
    ("[beam]\nei_base_Nm2 = 1\n[run]\nmode = \"fast\"\n", "run.mode = 'fast' is not allowed (must be one of 'off', 'full')"),
    ("[beam]\nei_base_Nm2 = 1\n[lever]\nsegment = []\n", "lever.segment = [] is out of range (must have 1 to 4 items)"),
    ("[beam]\nei_base_Nm2 = 1\n[[lever.segment]]\nt_s = -1\n", "lever.segment[0].t_s = -1 is out of range (must be >= 0)"),
    ("[beam]\nei_base_Nm2 = 1\n[[lever.segment]]\ndeadman = true\n", "missing required key lever.segment[0].t_s"),
    ("[beam]\nei_base_Nm2 = 1\n[[lever.segment]]\nt_s = 0\nspeed = 1\n", "unknown key lever.segment[0].speed"),
    ("[beam]\nei_base_Nm2 = 1\n[lever]\nsegment = [1, 2]\n", "lever.segment[0] must be a table (keys: t_s, deadman)"),
])
def test_mistakes_are_refused_with_file_key_and_allowed_range(tmp_path, text, message):
    with pytest.raises(ConfigError) as caught:
        load(tmp_path, text)
    assert message in str(caught.value)
    assert str(caught.value).startswith(str(tmp_path / "ladder.toml"))
    assert caught.value.user_message == str(caught.value)


def test_syntax_error_names_the_line(tmp_path):
    with pytest.raises(ConfigError, match=r"TOML syntax error: .*line 3"):
        load(tmp_path, "[beam]\nei_base_Nm2 = 1\nsections = = 2\n")


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read the file"):
        load_toml(tmp_path / "absent.toml", SCHEMA)


def test_config_error_is_a_value_error():
    assert issubclass(ConfigError, ValueError)


def test_partial_validation_checks_only_the_given_keys():
    assert validate({"beam.sections": 3}, SCHEMA, "overrides", partial=True) == {"beam.sections": 3}
    with pytest.raises(ConfigError, match="overrides: beam.sections = 0 is out of range"):
        validate({"beam.sections": 0}, SCHEMA, "overrides", partial=True)


def test_prefixed_nests_a_schema_under_a_table(tmp_path):
    schema = prefixed("scenario", {"name": Field(str, required=True)})
    assert load_toml(write(tmp_path, "[scenario]\nname = \"gust\"\n"), schema) == {"scenario.name": "gust"}
