"""Settings have one definition, the config schema: the package's defaults come from it and
config.yaml must repeat them exactly; one helper checks a value against it."""

import json
from pathlib import Path

import jsonschema
import pytest
import yaml

from waistmodel.errors import InputError
from waistmodel.settings import DEFAULTS, SCHEMA_PATH, check_param, check_setting, stage_settings

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = json.loads(SCHEMA_PATH.read_text())
CONFIG = yaml.safe_load((ROOT / "config/config.yaml").read_text())


def test_config_yaml_repeats_the_package_defaults():
    for stage, values in DEFAULTS.items():
        assert CONFIG[stage] == values, stage


def test_schema_defaults_repeat_the_package_defaults():
    for stage, values in DEFAULTS.items():
        properties = SCHEMA["properties"][stage]["properties"]
        assert set(properties) == set(values), stage
        assert {k: v["default"] for k, v in properties.items()} == values, stage


def test_config_yaml_is_valid_against_its_schema():
    jsonschema.validate(CONFIG, SCHEMA)


@pytest.mark.parametrize(
    ("stage", "key", "bad"),
    [("model", "r2_min", 1.5), ("plan", "duration_s", -1.0), ("ingest", "max_gap_s", 0)],
)
def test_schema_refuses_out_of_range_values(stage, key, bad):
    config = json.loads(json.dumps(CONFIG))
    config[stage][key] = bad
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(config, SCHEMA)


def test_stage_settings_merges_and_refuses_unknown_keys():
    assert stage_settings("model", {"r2_min": 0.99})["r2_min"] == 0.99
    assert stage_settings("model")["r2_min"] == DEFAULTS["model"]["r2_min"]
    with pytest.raises(InputError, match="r2_minn"):
        stage_settings("model", {"r2_minn": 0.9})


def test_the_workflow_reads_the_schema_the_package_ships():
    assert (ROOT / "workflow/schemas/config.schema.json").read_text() == SCHEMA_PATH.read_text()


def test_every_setting_says_what_it_means():
    for stage in DEFAULTS:
        for key, spec in SCHEMA["properties"][stage]["properties"].items():
            assert len(spec.get("description", "")) > 10, f"{stage}.{key}"


@pytest.mark.parametrize(
    ("stage", "key", "bad", "allowed"),
    [
        ("model", "r2_min", 1.5, "a number >= 0 and <= 1"),
        ("model", "min_cycles", 2.5, "an integer >= 1"),
        ("ingest", "filter_order_total", 3, "an even integer >= 2"),
        ("plan", "quintic_mode", "fast", "one of rest, reference"),
        ("plan", "max_speed_mm_s", -1.0, "a number > 0 or null"),
        ("cables", "control_rate_hz", float("inf"), "a number > 0"),
    ],
)
def test_one_helper_checks_a_setting_against_the_schema(stage, key, bad, allowed):
    with pytest.raises(InputError, match=f"^{stage}.{key} must be {allowed}, got "):
        check_setting(stage, key, bad)
    assert check_setting(stage, key, DEFAULTS[stage][key]) == DEFAULTS[stage][key]
    refused = f"{key}: .* is not (allowed|a finite number); use {allowed}"
    with pytest.raises(InputError, match=refused):
        stage_settings(stage, {key: bad})


def test_check_param_takes_numpy_numbers_and_refuses_the_rest():
    import numpy as np

    assert check_param("n", np.int64(3), exclusiveMinimum=0) == 3
    assert check_param("x", np.float64(0.5), maximum=1) == 0.5
    for bad in (True, "1", None, float("nan"), np.float64(-1)):
        with pytest.raises(InputError, match=r"^x must be a number > 0"):
            check_param("x", bad, exclusiveMinimum=0)
