"""Default settings of every stage: the one definition.

``config/config.yaml`` repeats these values for users to edit and
``workflow/schemas/config.schema.json`` states their types, ranges and the same defaults; a test
keeps the three in step. Each stage takes its section as a plain dict; :func:`stage_settings`
fills in defaults, refuses unknown keys and checks every value against the schema, so the CLI
refuses out-of-range settings as the workflow does.
"""

from __future__ import annotations

import copy
import functools
import json
import math
from pathlib import Path
from typing import Any

from waistmodel.errors import InputError

__all__ = [
    "DEFAULTS",
    "SCHEMAS_DIR",
    "SCHEMA_PATH",
    "config_problems",
    "normalise_config",
    "settings_digest",
    "stage_settings",
]

# the workflow's JSON schemas, next to the package in the repository layout (workflow/schemas/)
SCHEMAS_DIR = Path(__file__).resolve().parents[2] / "schemas"
SCHEMA_PATH = SCHEMAS_DIR / "config.schema.json"

DEFAULTS: dict[str, dict[str, Any]] = {
    "ingest": {
        # gaps up to this long are filled by cubic spline
        "max_gap_s": 0.1,
        # one waist marker missing for up to this long is rebuilt from the other three (rigid body);
        # longer is refused: the fill limit
        "max_rebuild_s": 3.0,
        # zero-lag Butterworth low-pass: cut-off and TOTAL order (order/2 per pass, forward+back)
        "lowpass_hz": 6.0,  # None: no filtering (tests of exact synthetic signals)
        "filter_order_total": 4,
        # the standing phase ends when the pelvis leaves a circle of this radius about its start
        "standing_radius_mm": 15.0,
        "min_standing_s": 0.5,
        # a pelvis path whose horizontal extent is below this is implausible for the units
        "min_motion_mm": 5.0,
    },
    "model": {
        "min_cycles": 5,
        "point_count_tolerance": 0.25,
        "r2_min": 0.985,
        "rmse_max_fraction": 0.05,
        "drift_sigma": 3.0,
        # segmentation: the phase counts only this far (fraction of the median radius) from the
        # twist centre; a phase falling back more than max_reversal_deg is not twisting
        "min_radius_fraction": 0.5,
        "max_reversal_deg": 90.0,
    },
    "plan": {
        "duration_s": 40.0,
        "kt": 1.0,
        # joint comfort bounds on the hip-ankle distance h: in mm, or (None) as fractions of the
        # subject's H; the fractions are the paper's 850 and 1250 mm for H = 1100 mm
        "h_lo_mm": None,
        "h_hi_mm": None,
        "h_lo_fraction": 850.0 / 1100.0,
        "h_hi_fraction": 1250.0 / 1100.0,
        "alpha_max_rad": 0.39269908169872414,
        "grid_step": 0.01,
        "thigh_fraction": 0.5,
        "max_speed_mm_s": None,
        "max_accel_mm_s2": None,
        # boundary mode of the quintic point-to-point comparison: "rest" or "reference"
        "quintic_mode": "rest",
    },
    "cables": {
        "control_rate_hz": 1000.0,
    },
}


def stage_settings(stage: str, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Return the settings of ``stage``: defaults updated with ``overrides``.

    >>> stage_settings("model", {"r2_min": 0.99})["r2_min"]
    0.99
    """
    if stage not in DEFAULTS:
        raise InputError(f"unknown settings section {stage!r}; use one of {sorted(DEFAULTS)}")
    merged = copy.deepcopy(DEFAULTS[stage])
    unknown = sorted(set(overrides or {}) - set(merged))
    if unknown:
        raise InputError(
            f"unknown {stage} setting(s) {', '.join(unknown)}; known: {', '.join(sorted(merged))}"
        )
    merged.update(overrides or {})
    problems = [
        f"{'.'.join(map(str, error.absolute_path)) or stage}: {error.message}"
        for error in _validator(stage).iter_errors(merged)
    ]
    problems += [  # JSON schema ranges let NaN and infinity through
        f"{key}: {value} is not a finite number"
        for key, value in merged.items()
        if isinstance(value, float) and not math.isfinite(value)
    ]
    if problems:
        raise InputError(f"{stage} settings out of range: {'; '.join(sorted(problems))}")
    return merged


@functools.cache
def _validator(stage: str):
    """The JSON-schema validator of one config section (workflow/schemas/config.schema.json)."""
    import jsonschema

    schema = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    section = dict(schema["properties"][stage], additionalProperties=True)
    return jsonschema.Draft202012Validator(section)


def settings_digest(settings: dict[str, Any]) -> str:
    """A short stable digest of a settings dict, for provenance."""
    import hashlib

    text = json.dumps(settings, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------- the workflow's whole config
def _schema() -> dict:
    return json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))


def normalise_config(config: dict[str, Any]) -> dict[str, Any]:
    """Turn the text Snakemake's ``--config 'model={r2_min: 0.99}'`` leaves in a nested section
    (``'0.99'``) into the number, null or boolean the schema asks for; returns ``config``."""
    import yaml

    for section, spec in _schema()["properties"].items():
        values = config.get(section)
        if not isinstance(values, dict):
            continue
        for key, value in values.items():
            allowed = (spec.get("properties", {}).get(key) or {}).get("type")
            allowed = [allowed] if isinstance(allowed, str) else allowed or []
            if isinstance(value, str) and allowed and "string" not in allowed:
                try:
                    parsed = yaml.safe_load(value)
                except yaml.YAMLError:
                    continue
                if parsed is None or isinstance(parsed, bool | int | float):
                    values[key] = parsed
    return config


def _allowed(spec: dict) -> str:
    """A schema property's allowed values in words: ``a number from 0 to 1``."""
    if "enum" in spec:
        return "one of " + ", ".join(map(str, spec["enum"]))
    kinds = spec.get("type")
    kinds = [kinds] if isinstance(kinds, str) else list(kinds or [])
    noun = (
        "an even integer"
        if spec.get("multipleOf") == 2
        else ("an integer" if "integer" in kinds else "a number")
    )
    bounds = []
    for key, word in (
        ("minimum", ">="),
        ("exclusiveMinimum", ">"),
        ("maximum", "<="),
        ("exclusiveMaximum", "<"),
    ):
        if key in spec:
            bounds.append(f"{word} {spec[key]:g}")
    text = f"{noun} {' and '.join(bounds)}".strip()
    return text + (" or null" if "null" in kinds else "")


def config_problems(config: dict[str, Any]) -> list[str]:
    """Every problem of the workflow's config, one line each naming the key path, the value and
    what is allowed (``model.r2_min: 1.5 is not allowed; use a number >= 0 and <= 1``)."""
    import jsonschema

    schema = _schema()
    problems = []
    for error in jsonschema.Draft202012Validator(schema).iter_errors(config):
        path = ".".join(map(str, error.absolute_path))
        if error.validator == "additionalProperties":
            known = sorted(error.schema.get("properties", {}))
            extra = sorted(set(error.instance) - set(known))
            for key in extra:
                problems.append(
                    f"{path + '.' if path else ''}{key}: unknown setting; known: {', '.join(known)}"
                )
        elif error.validator == "required":
            problems.append(f"{path or 'config'}: {error.message}")
        else:
            problems.append(
                f"{path}: {error.instance!r} is not allowed; use {_allowed(error.schema)}"
            )
    for section in DEFAULTS:
        for key, value in (config.get(section) or {}).items():
            if isinstance(value, float) and not math.isfinite(value):
                problems.append(f"{section}.{key}: {value} is not a finite number")
    return sorted(set(problems))
