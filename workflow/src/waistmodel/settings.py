"""Settings of every stage, from one definition: the config schema.

``schemas/config.schema.json`` (shipped inside the package; ``workflow/schemas`` links to it) states
each setting's type, range, default and meaning. :data:`DEFAULTS` is generated from its defaults;
``config/config.yaml`` repeats them for users to edit and a test keeps the two equal. Each stage
takes its section as a plain dict; :func:`stage_settings` fills in defaults, refuses unknown keys
and checks every value against the schema, so the CLI refuses out-of-range settings as the
workflow does; :func:`check_setting` checks one value the same way where an algorithm takes a
setting as an argument.
"""

from __future__ import annotations

import copy
import functools
import json
import math
from importlib.resources import files
from numbers import Real
from typing import Any

from waistmodel.errors import InputError

__all__ = [
    "DEFAULTS",
    "SCHEMAS_DIR",
    "SCHEMA_PATH",
    "check_param",
    "check_setting",
    "config_problems",
    "normalise_config",
    "settings_digest",
    "stage_settings",
]

# the JSON schemas ship inside the package (workflow/schemas links here for the workflow)
SCHEMAS_DIR = files("waistmodel") / "schemas"
SCHEMA_PATH = SCHEMAS_DIR / "config.schema.json"


@functools.cache
def _schema() -> dict:
    return json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))


def _sections() -> dict[str, dict]:
    """The stage sections of the schema (the objects with settings of their own)."""
    return {k: v for k, v in _schema()["properties"].items() if v.get("type") == "object"}


DEFAULTS: dict[str, dict[str, Any]] = {
    section: {key: spec["default"] for key, spec in spec_section["properties"].items()}
    for section, spec_section in _sections().items()
}
"""Every stage's default settings, generated from the schema's defaults."""


def _allowed(spec: dict) -> str:
    """A schema property's allowed values in words: ``a number >= 0 and <= 1``."""
    if "enum" in spec:
        return "one of " + ", ".join(map(str, spec["enum"]))
    kinds = spec.get("type")
    kinds = [kinds] if isinstance(kinds, str) else list(kinds or [])
    if "string" in kinds:
        return "a non-empty string"
    if "array" in kinds:
        return f"a list of {spec.get('minItems', 0)} non-empty strings"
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


def _fits(spec: dict, value: Any) -> bool:
    """Whether ``value`` meets a schema property (numbers: finite, within its bounds)."""
    if "enum" in spec:
        return value in spec["enum"]
    kinds = spec.get("type")
    kinds = [kinds] if isinstance(kinds, str) else list(kinds or [])
    if value is None:
        return "null" in kinds
    if "string" in kinds:  # names and topics (non-empty)
        return isinstance(value, str) and len(value) >= spec.get("minLength", 0)
    if "array" in kinds:  # a list of strings of a fixed length (the ROS 2 joint names)
        return (
            isinstance(value, list)
            and spec.get("minItems", 0) <= len(value) <= spec.get("maxItems", len(value))
            and all(_fits(spec.get("items", {}), item) for item in value)
        )
    if isinstance(value, bool) or not isinstance(value, Real):
        return False
    if "integer" in kinds and "number" not in kinds and int(value) != value:
        return False
    if not math.isfinite(value):
        return False
    checks = (
        ("minimum", lambda b: value >= b),
        ("exclusiveMinimum", lambda b: value > b),
        ("maximum", lambda b: value <= b),
        ("exclusiveMaximum", lambda b: value < b),
        ("multipleOf", lambda b: value % b == 0),
    )
    return all(test(spec[key]) for key, test in checks if key in spec)


def check_param(name: str, value: Any, unit: str = "", **spec: Any) -> Any:
    """Check one value against a schema-style ``spec`` (``type`` default "number", ``minimum``,
    ``exclusiveMinimum``, ``maximum``, ``exclusiveMaximum``, ``enum``); return it, or raise an
    InputError naming it, what is allowed and the value.

    >>> check_param("leg_length_mm", 900.0, "mm", exclusiveMinimum=0)
    900.0
    >>> check_param("leg_length_mm", -1, "mm", exclusiveMinimum=0)
    Traceback (most recent call last):
    ...
    waistmodel.errors.InputError: leg_length_mm must be a number > 0 (mm), got -1
    """
    spec.setdefault("type", "number")
    if not _fits(spec, value):
        raise InputError(
            f"{name} must be {_allowed(spec)}{f' ({unit})' if unit else ''}, got {value!r}"
        )
    return value


def check_setting(section: str, key: str, value: Any) -> Any:
    """Check one setting against the schema (``model.r2_min`` and so on); return it."""
    return check_param(f"{section}.{key}", value, **_sections()[section]["properties"][key])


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
    specs = _sections()[stage]["properties"]
    problems = [
        f"{key}: {value!r} is not allowed; use {_allowed(specs[key])}"
        for key, value in merged.items()
        if not _fits(specs[key], value)
    ]
    if problems:
        raise InputError(f"{stage} settings out of range: {'; '.join(problems)}")
    return merged


def settings_digest(settings: dict[str, Any]) -> str:
    """A short stable digest of a settings dict, for provenance."""
    import hashlib

    text = json.dumps(settings, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------- the workflow's whole config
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
                elif "array" in allowed and isinstance(parsed, list):
                    values[key] = parsed
    return config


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
